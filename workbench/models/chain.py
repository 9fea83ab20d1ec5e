"""Serial (and tree) kinematic chains with spatial rigid-body algorithms in CasADi SX.

pinocchio's PyPI wheel has no CasADi bindings, so the symbolic dynamics are built here,
following Featherstone, *Rigid Body Dynamics Algorithms* (2008), in body-local frames.

Conventions
-----------
* A **placement** ``(R, p)`` of a child frame in its parent frame maps child coordinates to
  parent coordinates: ``x_parent = R x_child + p`` (pinocchio's ``SE3``, ``liMi``).
* Each moving joint ``i`` has a fixed placement ``(R0, p0)`` in its parent body's frame and a
  joint motion ``(Rj(q_i), pj(q_i))``: revolute ``Rj = rot(a, q_i), pj = 0``, prismatic
  ``Rj = I, pj = a q_i``.  Body ``i``'s frame is the joint frame after the motion, so
  ``λ(i)M_i = (R0, p0) ∘ (Rj, pj)``.
* Spatial **motion** vectors are ``(ω, v)``: angular velocity and the linear velocity of the
  point at the frame origin; spatial **force** vectors are ``(n, f)``: moment about the frame
  origin and force.  The motion subspace of joint ``i`` is ``S_i = (a, 0)`` (revolute) or
  ``(0, a)`` (prismatic), ``a`` the unit axis in the joint frame.
* Transforms (frame ``λ`` to child ``i`` with placement ``(R, p)``):
      motion, parent → child:   ω_i = Rᵀ ω_λ,   v_i = Rᵀ (v_λ + ω_λ × p)
      force,  child → parent:   f_λ = R f_i,    n_λ = R n_i + p × f_λ
  Each is applied in two stages (the numeric placement, then the joint motion), which keeps
  the expression graphs sparse: numeric rotations are sparsified, joint rotations about a
  coordinate axis have 5 nonzeros.
* A **spatial inertia** about the body origin is kept in 10-parameter form
  ``(m, h = m c, Ī = I_c − m [c]×[c]×)``:  ``I (ω, v) = (Ī ω + h × v,  m v − h × ω)``.

Fixed joints are merged into their parent body (inertia added, frames remembered), so the
generalized coordinates are the moving joints only.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import casadi as ca
import numpy as np

from ..errors import ConfigError
from .model import Limits, Model

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")
_MOVING = ("revolute", "continuous", "prismatic")


# ----------------------------------------------------------------------------------------
# numeric helpers
# ----------------------------------------------------------------------------------------
def _skew(v) -> np.ndarray:
    """[v]× so that [v]× w = v × w.  (3, 3)"""
    x, y, z = np.asarray(v, float).reshape(3)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _clean(a, tol: float = 1e-14) -> np.ndarray:
    """Round entries within ``tol`` of 0 or ±1 (rpy round-off) so they vanish from graphs."""
    a = np.array(a, dtype=float, copy=True)
    a[np.abs(a) < tol] = 0.0
    a[np.abs(a - 1.0) < tol] = 1.0
    a[np.abs(a + 1.0) < tol] = -1.0
    return a


def _rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll).  (3, 3)"""
    cr, sr, cp, sp, cy, sy = (np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch),
                              np.cos(yaw), np.sin(yaw))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


@dataclass(frozen=True)
class Inertia:
    """Spatial inertia of a rigid body in its own frame.

    ``mass`` (kg), ``com`` (3,) centre of mass in the body frame (m), ``inertia`` (3, 3)
    rotational inertia about the centre of mass in body axes (kg m²).
    """

    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))

    def __post_init__(self):
        object.__setattr__(self, "mass", float(self.mass))
        object.__setattr__(self, "com", np.asarray(self.com, float).reshape(3))
        object.__setattr__(self, "inertia", np.asarray(self.inertia, float).reshape(3, 3))

    # 10-parameter form about the body origin
    @property
    def h(self) -> np.ndarray:
        """First moment m c.  (3,)"""
        return self.mass * self.com

    @property
    def Ibar(self) -> np.ndarray:
        """Rotational inertia about the frame origin, Ī = I_c − m [c]×[c]×.  (3, 3)"""
        S = _skew(self.com)
        return self.inertia - self.mass * S @ S

    @staticmethod
    def from_origin(m: float, h, Ibar) -> "Inertia":
        h = np.asarray(h, float).reshape(3)
        if m <= 0.0:
            return Inertia(0.0, np.zeros(3), np.asarray(Ibar, float))
        c = h / m
        S = _skew(c)
        return Inertia(m, c, np.asarray(Ibar, float) + m * S @ S)

    def scaled(self, k: float) -> "Inertia":
        """Mass and rotational inertia times ``k`` (centre of mass unchanged)."""
        return Inertia(k * self.mass, self.com, k * self.inertia)

    def expressed_in_parent(self, R, p) -> "Inertia":
        """The same body seen from a frame in which this frame has placement (R, p)."""
        R = np.asarray(R, float)
        p = np.asarray(p, float).reshape(3)
        m, hr = self.mass, R @ self.h
        Ib = R @ self.Ibar @ R.T
        P, H = _skew(p), _skew(hr)
        Ib = Ib - H @ P - P @ H - m * P @ P
        return Inertia.from_origin(m, hr + m * p, 0.5 * (Ib + Ib.T))

    def __add__(self, other: "Inertia") -> "Inertia":
        return Inertia.from_origin(self.mass + other.mass, self.h + other.h,
                                   self.Ibar + other.Ibar)


@dataclass
class Joint:
    """One joint of a chain and the body it carries.

    ``type``: revolute | continuous | prismatic | fixed.  ``axis`` (3,) in the joint frame.
    ``R`` (3, 3), ``p`` (3,): placement of the joint frame in the parent body frame
    (``x_parent = R x_joint + p``).  ``inertia``: the child body's spatial inertia in the
    joint/child frame.  ``parent``: index (into the list given to :class:`Chain`) of the
    parent joint, ``-1`` for the base, ``None`` for "the previous joint" (serial chain).
    ``child``: the child link's name (a frame for tips).  Limits: position ``lower``/``upper``,
    ``velocity``, ``effort`` (inf = unlimited).
    """

    name: str
    type: str = "revolute"
    axis: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    R: np.ndarray = field(default_factory=lambda: np.eye(3))
    p: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: Inertia = field(default_factory=Inertia)
    parent: int | None = None
    child: str | None = None
    lower: float = -np.inf
    upper: float = np.inf
    velocity: float = np.inf
    effort: float = np.inf

    def __post_init__(self):
        if self.type not in JOINT_TYPES:
            raise ConfigError(f"joint '{self.name}': unsupported type '{self.type}' "
                              f"(supported: {', '.join(JOINT_TYPES)})")
        a = np.asarray(self.axis, float).reshape(3)
        na = np.linalg.norm(a)
        if self.type != "fixed" and na < 1e-12:
            raise ConfigError(f"joint '{self.name}': zero axis")
        self.axis = _clean(a / na) if na > 0 else a
        self.R = _clean(np.asarray(self.R, float).reshape(3, 3))
        self.p = _clean(np.asarray(self.p, float).reshape(3))


class Chain:
    """A kinematic tree of moving joints (fixed joints merged into their parents).

    After construction: ``joints`` (moving joints, topological order), ``parents`` (index of
    each joint's parent body, ``-1`` = base), ``n`` (= nq) and ``frames``: name →
    ``(body, R, p)``, the placement of a named frame in body ``body``'s frame
    (``body = -1``: base).  Frames are the joint names and the child link names, and
    ``base_name`` for the base.
    """

    def __init__(self, joints: Sequence[Joint], base_name: str = "base"):
        self.base_name = base_name
        self.joints: list[Joint] = []
        self.parents: list[int] = []
        self.frames: dict[str, tuple[int, np.ndarray, np.ndarray]] = {
            base_name: (-1, np.eye(3), np.zeros(3))}
        self.base_inertia = Inertia()        # mass merged into the base (not dynamic)
        # where the child frame of each *given* joint lives: (body, R, p)
        where: list[tuple[int, np.ndarray, np.ndarray]] = []
        for k, jt in enumerate(joints):
            par = (k - 1) if jt.parent is None else int(jt.parent)
            if par >= k or par < -1:
                raise ConfigError(f"joint '{jt.name}': parent index {par} must be in [-1, {k})")
            body, Rb, pb = (-1, np.eye(3), np.zeros(3)) if par < 0 else where[par]
            # placement of this joint frame in the moving body `body`
            Rk, pk = _clean(Rb @ jt.R), _clean(Rb @ jt.p + pb)
            if jt.type == "fixed":
                where.append((body, Rk, pk))
                inert = jt.inertia.expressed_in_parent(Rk, pk)
                if body < 0:
                    self.base_inertia = self.base_inertia + inert
                else:
                    old = self.joints[body]
                    self.joints[body] = Joint(old.name, old.type, old.axis, old.R, old.p,
                                              old.inertia + inert, old.parent, old.child,
                                              old.lower, old.upper, old.velocity, old.effort)
            else:
                self.joints.append(Joint(jt.name, jt.type, jt.axis, Rk, pk, jt.inertia, body,
                                         jt.child, jt.lower, jt.upper, jt.velocity,
                                         jt.effort))
                self.parents.append(body)
                where.append((len(self.joints) - 1, np.eye(3), np.zeros(3)))
            b, Rf, pf = where[-1]
            self.frames.setdefault(jt.name, (b, Rf, pf))
            if jt.child:
                self.frames.setdefault(jt.child, (b, Rf, pf))
        self.n = len(self.joints)

    def frame(self, name: str) -> tuple[int, np.ndarray, np.ndarray]:
        if name not in self.frames:
            few = ", ".join(list(self.frames)[:12])
            raise ConfigError(f"unknown frame '{name}' (available: {few}"
                              f"{', ...' if len(self.frames) > 12 else ''})")
        return self.frames[name]

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.joints]

    @property
    def joint_types(self) -> list[str]:
        return [j.type for j in self.joints]

    def limits(self) -> Limits:
        """Limits from the joints (continuous: ±inf position); ddq, dddq unlimited."""
        lo = np.array([(-np.inf if j.type == "continuous" else j.lower) for j in self.joints])
        hi = np.array([(np.inf if j.type == "continuous" else j.upper) for j in self.joints])
        inf = np.full(self.n, np.inf)
        return Limits(lo, hi, np.array([j.velocity for j in self.joints], float),
                      inf.copy(), inf.copy(), np.array([j.effort for j in self.joints], float))

    def scaled(self, k: float) -> "Chain":
        """The same chain with every mass and rotational inertia times ``k``."""
        js = [Joint(j.name, j.type, j.axis, j.R, j.p, j.inertia.scaled(k), j.parent, j.child,
                    j.lower, j.upper, j.velocity, j.effort) for j in self.joints]
        c = Chain(js, self.base_name)
        c.frames = dict(self.frames)
        c.base_inertia = self.base_inertia.scaled(k)
        return c

    def __repr__(self) -> str:
        return f"<Chain n={self.n} joints={self.joint_names}>"


# ----------------------------------------------------------------------------------------
# symbolic building blocks (SX, 3-vectors as (3, 1))
# ----------------------------------------------------------------------------------------
def _sxv(v) -> ca.SX:
    return ca.SX(ca.DM(np.asarray(v, float).reshape(3, 1)))


def _dm(A) -> ca.DM:
    """Numeric matrix as a DM with its zeros structural (no graph nodes for them)."""
    A = ca.DM(np.asarray(A, float))
    return ca.sparsify(A)


def _cross(a: ca.SX, b: ca.SX) -> ca.SX:
    # (3,) a × b; SX drops products with constant 0 on the fly
    return ca.vertcat(a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                      a[0] * b[1] - a[1] * b[0])


def _sx_skew(v: ca.SX) -> ca.SX:
    z = 0
    return ca.vertcat(ca.horzcat(z, -v[2], v[1]), ca.horzcat(v[2], z, -v[0]),
                      ca.horzcat(-v[1], v[0], z))


def _symmetrize(A: ca.SX) -> ca.SX:
    """Use the upper triangle for both halves (one graph node per pair)."""
    B = ca.SX(3, 3)
    for i in range(3):
        for j in range(3):
            B[i, j] = A[min(i, j), max(i, j)]
    return B


def _axis_rotation(axis: np.ndarray, c: ca.SX, s: ca.SX) -> ca.SX:
    """rot(a, θ) from c = cos θ, s = sin θ (Rodrigues).  (3, 3); sparse for coordinate axes."""
    k = np.flatnonzero(np.abs(axis) > 0)
    if k.size == 1:
        k = int(k[0])
        s = s if axis[k] > 0 else -s
        i, j = (k + 1) % 3, (k + 2) % 3
        R = ca.SX(3, 3)
        R[k, k] = 1
        R[i, i] = c
        R[j, j] = c
        R[j, i] = s
        R[i, j] = -s
        return R
    a = ca.DM(axis.reshape(3, 1))
    K = ca.DM(_skew(axis))
    return c * ca.DM.eye(3) + s * K + (1 - c) * ca.mtimes(a, a.T)


class _Stage:
    """One placement (R, p) with either part possibly absent (identity / zero)."""

    __slots__ = ("R", "RT", "p")

    def __init__(self, R=None, p=None):
        self.R = R
        self.RT = None if R is None else R.T
        self.p = p

    # motion, parent → child: ω' = Rᵀ ω, v' = Rᵀ (v + ω × p)
    def motion_in(self, w, v):
        if self.p is not None:
            v = v + _cross(w, self.p)
        if self.R is not None:
            w, v = ca.mtimes(self.RT, w), ca.mtimes(self.RT, v)
        return w, v

    # force, child → parent: f' = R f, n' = R n + p × f'
    def force_out(self, n, f):
        if self.R is not None:
            n, f = ca.mtimes(self.R, n), ca.mtimes(self.R, f)
        if self.p is not None:
            n = n + _cross(self.p, f)
        return n, f

    # point, child → parent: x' = R x + p
    def point_out(self, x):
        if self.R is not None:
            x = ca.mtimes(self.R, x)
        return x if self.p is None else x + self.p

    def rot_out(self, A):
        return A if self.R is None else ca.mtimes(self.R, A)

    # inertia (m, h, Ī), child → parent:
    #   h' = R h + m p,  Ī' = R Ī Rᵀ − [Rh]×[p]× − [p]×[Rh]× − m [p]×[p]×
    def inertia_out(self, m, h, Ib):
        if self.R is not None:
            h = ca.mtimes(self.R, h)
            Ib = _symmetrize(ca.mtimes(ca.mtimes(self.R, Ib), self.RT))
        if self.p is not None:
            P, H = _sx_skew(self.p), _sx_skew(h)
            Ib = _symmetrize(Ib - ca.mtimes(H, P) - ca.mtimes(P, H) - m * ca.mtimes(P, P))
            h = h + m * self.p
        return m, h, Ib


def _stages(chain: Chain, q: ca.SX) -> list[tuple[_Stage, _Stage]]:
    """Per joint: (numeric placement stage, joint motion stage in q_i)."""
    out = []
    for i, jt in enumerate(chain.joints):
        R0 = None if np.allclose(jt.R, np.eye(3), atol=0, rtol=0) else _dm(jt.R)
        p0 = None if not np.any(jt.p) else _sxv(jt.p)
        if jt.type == "prismatic":
            js = _Stage(None, _sxv(jt.axis) * q[i])
        else:
            js = _Stage(_axis_rotation(jt.axis, ca.cos(q[i]), ca.sin(q[i])), None)
        out.append((_Stage(R0, p0), js))
    return out


def _subspace(jt: Joint) -> tuple[np.ndarray | None, np.ndarray | None]:
    """S = (S_ω, S_v) for a joint; None marks a zero part."""
    return (None, jt.axis) if jt.type == "prismatic" else (jt.axis, None)


def _S_times(S, x) -> tuple[ca.SX, ca.SX]:
    """S x for a scalar x: ((3,), (3,)) motion."""
    Sw, Sv = S
    z = ca.SX.zeros(3, 1)
    return (z if Sw is None else _sxv(Sw) * x), (z if Sv is None else _sxv(Sv) * x)


def _S_dot(S, n, f) -> ca.SX:
    """Sᵀ (n, f), a scalar."""
    Sw, Sv = S
    out = 0
    if Sw is not None:
        out = out + ca.dot(_sxv(Sw), n)
    if Sv is not None:
        out = out + ca.dot(_sxv(Sv), f)
    return out


def _apply_inertia(I, w, v):
    """(Ī ω + h × v,  m v − h × ω) for I = (m, h, Ī): a (3,), (3,) force."""
    m, h, Ib = I
    return ca.mtimes(Ib, w) + _cross(h, v), m * v - _cross(h, w)


def _body_inertias(chain: Chain):
    return [(jt.inertia.mass, _sxv(jt.inertia.h), ca.SX(_dm(jt.inertia.Ibar)))
            for jt in chain.joints]


def _is_zero(x) -> bool:
    if x is None:
        return True
    if isinstance(x, (int, float)):
        return x == 0
    x = ca.SX(x)
    return x.is_zero() or (x.is_constant() and not np.any(np.array(ca.DM(x))))


# ----------------------------------------------------------------------------------------
# algorithms
# ----------------------------------------------------------------------------------------
def _rnea(chain: Chain, stages, dq, ddq, gravity) -> ca.SX:
    n = chain.n
    zero = ca.SX.zeros(3, 1)
    use_dq = not _is_zero(dq)
    use_ddq = not _is_zero(ddq)
    w = [None] * n       # (3,) angular velocity of body i in frame i
    v = [None] * n       # (3,) linear velocity of frame i's origin, frame i
    aw = [None] * n      # (3,) angular acceleration (spatial), frame i
    al = [None] * n      # (3,) linear spatial acceleration, frame i (includes −gravity)
    nf = [None] * n      # (3,) moment about origin i of the force on body i from λ(i)
    ff = [None] * n      # (3,) force
    inert = _body_inertias(chain)
    a0 = -_sxv(gravity)  # base acceleration (0, −g): gravity as a fictitious acceleration
    for i, jt in enumerate(chain.joints):
        lam = chain.parents[i]
        S = _subspace(jt)
        st0, stj = stages[i]
        # v_i = iXλ v_λ + S q̇_i
        if lam < 0:
            wp, vp, awp, alp = zero, zero, zero, a0
        else:
            wp, vp, awp, alp = w[lam], v[lam], aw[lam], al[lam]
        if use_dq:
            wi, vi = stj.motion_in(*st0.motion_in(wp, vp))
            sw, sv = _S_times(S, dq[i])
            vJw, vJv = sw, sv
            # c_i = v_i × S q̇_i = (ω × S_ω q̇, ω × S_v q̇ + v × S_ω q̇)  (with v_i before S q̇)
            cw = _cross(wi, vJw)
            cv = _cross(wi, vJv) + _cross(vi, vJw)
            wi, vi = wi + vJw, vi + vJv
        else:
            wi = vi = zero
        awi, ali = stj.motion_in(*st0.motion_in(awp, alp))
        if use_ddq:
            sw, sv = _S_times(S, ddq[i])
            awi, ali = awi + sw, ali + sv
        if use_dq:
            awi, ali = awi + cw, ali + cv
        w[i], v[i], aw[i], al[i] = wi, vi, awi, ali
        # f_i = I_i a_i + v_i ×* I_i v_i
        ni, fi = _apply_inertia(inert[i], awi, ali)
        if use_dq:
            Lw, Lv = _apply_inertia(inert[i], wi, vi)
            ni = ni + _cross(wi, Lw) + _cross(vi, Lv)
            fi = fi + _cross(wi, Lv)
        nf[i], ff[i] = ni, fi
    tau = [None] * n
    for i in range(n - 1, -1, -1):
        jt = chain.joints[i]
        tau[i] = _S_dot(_subspace(jt), nf[i], ff[i])
        lam = chain.parents[i]
        if lam >= 0:
            st0, stj = stages[i]
            ni, fi = st0.force_out(*stj.force_out(nf[i], ff[i]))
            nf[lam], ff[lam] = nf[lam] + ni, ff[lam] + fi
    return ca.vertcat(*tau) if n else ca.SX(0, 1)


def _composites(chain: Chain, stages):
    """Composite inertias I^c_i (m, h, Ī) of each subtree, in body i's frame."""
    Ic = _body_inertias(chain)
    for i in range(chain.n - 1, -1, -1):
        lam = chain.parents[i]
        if lam >= 0:
            st0, stj = stages[i]
            m, h, Ib = st0.inertia_out(*stj.inertia_out(*Ic[i]))
            ml, hl, Il = Ic[lam]
            Ic[lam] = (ml + m, hl + h, Il + Ib)
    return Ic


def _crba(chain: Chain, stages, Ic=None) -> ca.SX:
    n = chain.n
    Ic = _composites(chain, stages) if Ic is None else Ic
    M = ca.SX(n, n)
    for i, jt in enumerate(chain.joints):
        S = _subspace(jt)
        # F = I^c_i S_i, a force in frame i;  M_ii = S_iᵀ F
        Fn, Ff = _apply_inertia(Ic[i], *_S_times(S, 1.0))
        M[i, i] = _S_dot(S, Fn, Ff)
        j = i
        while chain.parents[j] >= 0:
            st0, stj = stages[j]
            Fn, Ff = st0.force_out(*stj.force_out(Fn, Ff))   # F ← λ(j)X*_j F
            j = chain.parents[j]
            Mij = _S_dot(_subspace(chain.joints[j]), Fn, Ff)
            M[i, j] = Mij
            M[j, i] = Mij
    return M


def _tip_pose(chain: Chain, stages, body: int, R_off, p_off):
    """Tool position (3,) and rotation (3, 3) in the base frame by a backward sweep.

    p = λ(b)M_b (… (R_off, p_off)): x ← R0 (Rj x + pj) + p0 up to the base.
    """
    p = _sxv(p_off)
    R = ca.SX(_dm(_clean(R_off)))
    b = body
    while b >= 0:
        st0, stj = stages[b]
        p = st0.point_out(stj.point_out(p))
        R = st0.rot_out(stj.rot_out(R))
        b = chain.parents[b]
    return p, R


def _total_first_moment(chain: Chain, stages, Ic):
    """Σ m_i p_com,i over the moving bodies (base frame), from the root subtrees' composites.

    (3,).  Mass merged into the base is left out (its potential energy is constant).
    """
    h = ca.SX.zeros(3, 1)
    for i in range(chain.n):
        if chain.parents[i] < 0:
            st0, stj = stages[i]
            _, hi, _ = st0.inertia_out(*stj.inertia_out(Ic[i][0], Ic[i][1], ca.SX.zeros(3, 3)))
            h = h + hi
    return h


# -- public functional API ---------------------------------------------------------------
def rnea(chain: Chain, q, dq, ddq, gravity=(0.0, 0.0, -9.81)) -> ca.SX:
    """Inverse dynamics τ = M(q) q̈ + C(q, q̇) q̇ + g(q) by the recursive Newton–Euler method.

    Forward:  v_i = iXλ v_λ + S_i q̇_i,
              a_i = iXλ a_λ + S_i q̈_i + v_i × S_i q̇_i,     a_0 = (0, −g_vec),
              f_i = I_i a_i + v_i ×* I_i v_i.
    Backward: τ_i = S_iᵀ f_i,   f_λ(i) += λX*_i f_i.
    ``q``, ``dq``, ``ddq``: (n,) SX (``dq``/``ddq`` may be 0).  Returns (n, 1) SX.
    """
    q = ca.SX(q)
    return _rnea(chain, _stages(chain, q), dq, ddq, np.asarray(gravity, float))


def crba(chain: Chain, q) -> ca.SX:
    """Joint-space inertia M(q) (n, n) by the composite-rigid-body algorithm.

    I^c_i = I_i + Σ_{j: λ(j)=i} iX*_j I^c_j jX_i;   F = I^c_i S_i,  M_ii = S_iᵀ F,
    then M_ij = M_ji = S_jᵀ (jX*_… F) for every ancestor j of i.
    """
    q = ca.SX(q)
    return _crba(chain, _stages(chain, q))


def generalized_gravity(chain: Chain, q, gravity=(0.0, 0.0, -9.81)) -> ca.SX:
    """g(q) = rnea(q, 0, 0).  (n, 1)"""
    return rnea(chain, q, 0, 0, gravity)


def frame_pose(chain: Chain, q, tip, offset=None) -> tuple[ca.SX, ca.SX]:
    """Position (3, 1) and rotation (3, 3) of a tool frame in the base frame.

    ``tip``: a frame name of the chain, or a body index (-1 = base).  ``offset``: an extra
    fixed placement in that frame, ``(R, p)`` or just ``p`` (3,).
    """
    body, R_off, p_off = _resolve_tip(chain, tip, offset)
    q = ca.SX(q)
    return _tip_pose(chain, _stages(chain, q), body, R_off, p_off)


def _resolve_tip(chain: Chain, tip, offset):
    if isinstance(tip, str):
        body, R_off, p_off = chain.frame(tip)
    else:
        body, R_off, p_off = int(tip), np.eye(3), np.zeros(3)
        if body < -1 or body >= chain.n:
            raise ConfigError(f"tip body index {body} out of range [-1, {chain.n})")
    if offset is not None:
        if isinstance(offset, tuple) and len(offset) == 2:
            Ro, po = np.asarray(offset[0], float), np.asarray(offset[1], float).reshape(3)
        else:
            Ro, po = np.eye(3), np.asarray(offset, float).reshape(3)
        R_off, p_off = R_off @ Ro, R_off @ po + p_off
    return body, np.asarray(R_off, float), np.asarray(p_off, float)


def chain_model(chain: Chain, name: str, joint_names: Sequence[str] | None = None,
                limits: Limits | None = None, tip=None, tip_offset=None,
                gravity=(0.0, 0.0, -9.81), damping=None, tip_axes: Sequence[int] | None = None,
                params: dict | None = None, source: dict | None = None,
                cse: bool = True) -> Model:
    """Build a :class:`Model` from a chain.

    M from CRBA; g = rnea(q, 0, 0); C from the Christoffel symbols of M (in Model);
    inverse dynamics (O(n)) = rnea(q, q̇, q̈) + ∂F/∂q̇ with ``ddq_sym``;
    tip = position of the tool frame (``tip`` frame name or body index, plus ``tip_offset``),
    tip_R its rotation; T = ½ q̇ᵀ M q̇; V = −g_vecᵀ Σ m_i p_com,i (moving bodies).

    ``gravity`` (3,) in the base frame.  ``damping``: viscous coefficients b (scalar or (n,)),
    ∂F/∂q̇ = b ⊙ q̇.  ``tip_axes``: keep only these base axes in the tool coordinates
    (e.g. (0, 1) for a planar arm: tip (2,), tip_R (2, 2), Model.gravity (2,)).
    ``cse``: run CasADi's common-subexpression elimination on the expressions.
    """
    n = chain.n
    if n == 0:
        raise ConfigError(f"model '{name}' has no moving joints")
    gravity = np.asarray(gravity, float).reshape(3)
    q = ca.SX.sym("q", n)
    dq = ca.SX.sym("dq", n)
    ddq = ca.SX.sym("ddq", n)
    st = _stages(chain, q)
    Ic = _composites(chain, st)
    M = _crba(chain, st, Ic)
    g = _rnea(chain, st, 0, 0, gravity)
    tau = _rnea(chain, st, dq, ddq, gravity)
    D = None
    if damping is not None:
        b = np.broadcast_to(np.asarray(damping, float), (n,))
        D = ca.DM(b) * dq
        tau = tau + D
    tip_p = tip_R = None
    if tip is not None:
        body, R_off, p_off = _resolve_tip(chain, tip, tip_offset)
        tip_p, tip_R = _tip_pose(chain, st, body, R_off, p_off)
    h = _total_first_moment(chain, st, Ic)
    V = -ca.dot(ca.DM(gravity), h)
    T = 0.5 * ca.dot(dq, ca.mtimes(M, dq))
    grav_out = gravity
    if tip_axes is not None:
        ax = [int(a) for a in tip_axes]
        if tip_p is not None:
            tip_p, tip_R = tip_p[ax], tip_R[ax, ax]
        grav_out = gravity[ax]
    if cse:
        M, g, tau = ca.cse(M), ca.cse(g), ca.cse(tau)
        if tip_p is not None:
            tip_p, tip_R = ca.cse(tip_p), ca.cse(tip_R)
    names = list(joint_names) if joint_names is not None else chain.joint_names
    return Model(name=name, q=q, dq=dq, M_expr=M, g_expr=g, damping_expr=D, C_expr=None,
                 tip_expr=tip_p, joint_names=names,
                 limits=limits if limits is not None else chain.limits(),
                 T_expr=T, V_expr=V, id_expr=tau, ddq_sym=ddq, gravity=grav_out,
                 tip_R_expr=tip_R, params=dict(params or {}), joint_types=chain.joint_types,
                 source=dict(source or {"chain": name}))


def n_link_planar(n: int, masses, lengths, lcs=None, inertias=None, g: float = 9.81,
                  damping=None, name: str | None = None) -> Model:
    """A planar n-link arm in the x–y plane, revolute joints about z, gravity along −y.

    θ_i is link i's angle relative to link i−1 (θ_1 from the +x axis); link i has length l_i,
    mass m_i, centre of mass at lc_i along it (default l_i/2) and inertia I_i about its
    centre of mass and the z axis (default the rod's m_i l_i²/12).  Tip = end of the last
    link, (x, y) = Σ_i l_i (cos Σ_{k≤i} θ_k, sin Σ_{k≤i} θ_k); tip_R the 2×2 rotation of the
    last link; Model.gravity = (0, −g).  Joint names theta1..thetan.
    """
    n = int(n)
    if n < 1:
        raise ConfigError(f"n_link_planar needs n >= 1, got {n}")

    def vec(x, what):
        a = np.broadcast_to(np.asarray(x, float), (n,)).copy() if np.ndim(x) == 0 else \
            np.asarray(x, float).reshape(-1)
        if a.size != n:
            raise ConfigError(f"n_link_planar: {what} has {a.size} entries for n = {n}")
        return a

    m = vec(masses, "masses")
    ls = vec(lengths, "lengths")
    lc = ls / 2 if lcs is None else vec(lcs, "lcs")
    Iz = m * ls ** 2 / 12 if inertias is None else vec(inertias, "inertias")
    joints = []
    for i in range(n):
        inert = Inertia(m[i], [lc[i], 0.0, 0.0], np.diag([0.0, Iz[i], Iz[i]]))
        joints.append(Joint(f"theta{i + 1}", "revolute", [0, 0, 1], np.eye(3),
                            [0.0 if i == 0 else ls[i - 1], 0.0, 0.0], inert,
                            child=f"link{i + 1}"))
    chain = Chain(joints)
    params = {"n": n, "masses": m.tolist(), "lengths": ls.tolist(), "lcs": lc.tolist(),
              "inertias": Iz.tolist(), "g": float(g)}
    if damping is not None:
        params["damping"] = np.broadcast_to(np.asarray(damping, float), (n,)).tolist()
    return chain_model(chain, name or f"planar_{n}link", tip=n - 1,
                       tip_offset=[ls[-1], 0.0, 0.0], gravity=[0.0, -float(g), 0.0],
                       damping=damping, tip_axes=(0, 1), params=params,
                       source={"builtin": "n_link_planar", "n": n})
