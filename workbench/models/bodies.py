"""A kinematic tree as data: :class:`Inertia` (a body), :class:`Joint` (a joint and the body it
carries) and :class:`Chain` (the moving joints, with fixed joints merged into their parents
and every named frame remembered).

Placements ``(R, p)`` map child coordinates to parent coordinates, ``x_parent = R x_child + p``
(pinocchio's ``SE3``); see :mod:`.spatial` for the conventions the algorithms use.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..errors import ConfigError
from .model import Limits

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")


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
    ``velocity``, ``effort`` (inf = unlimited).  Dissipation (URDF ``<dynamics>``):
    ``damping`` d (viscous, N·m·s/rad or N·s/m: F ∋ ½ d q̇²) and ``friction`` f_c (Coulomb,
    N·m or N: the friction force f_c sign(q̇)); both ≥ 0, 0 = none.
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
    damping: float = 0.0
    friction: float = 0.0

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
        for key in ("damping", "friction"):
            v = float(getattr(self, key))
            if not (np.isfinite(v) and v >= 0):
                raise ConfigError(f"joint '{self.name}': {key} must be a finite number >= 0, "
                                  f"got {v}")
            setattr(self, key, v)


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
                                              old.lower, old.upper, old.velocity, old.effort,
                                              old.damping, old.friction)
            else:
                self.joints.append(Joint(jt.name, jt.type, jt.axis, Rk, pk, jt.inertia, body,
                                         jt.child, jt.lower, jt.upper, jt.velocity,
                                         jt.effort, jt.damping, jt.friction))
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

    @property
    def damping(self) -> np.ndarray:
        """(n,) viscous coefficients d_i of the moving joints."""
        return np.array([j.damping for j in self.joints], float)

    @property
    def friction(self) -> np.ndarray:
        """(n,) Coulomb friction forces f_c,i of the moving joints."""
        return np.array([j.friction for j in self.joints], float)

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
                    j.lower, j.upper, j.velocity, j.effort, j.damping, j.friction)
              for j in self.joints]
        c = Chain(js, self.base_name)
        c.frames = dict(self.frames)
        c.base_inertia = self.base_inertia.scaled(k)
        return c

    def __repr__(self) -> str:
        return f"<Chain n={self.n} joints={self.joint_names}>"
