"""Symbolic (CasADi SX) building blocks of the spatial rigid-body algorithms in :mod:`.chain`:
placement stages, motion/force/inertia transforms, motion subspaces.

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

import casadi as ca
import numpy as np

from .bodies import Chain, Joint, _skew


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
