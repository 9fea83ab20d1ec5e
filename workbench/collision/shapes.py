"""Shapes in the base frame: what an obstacle is, in one form for the planner's distance
formulas (:mod:`.distance`), the exact check (:mod:`.exact`, coal) and the drawings.

Every shape is 3-D. A planar model's obstacles (2-D centres and points) are lifted to the
plane z = 0: a circle is a sphere there, a rectangle a box of :data:`PLANAR_DEPTH` depth, a
half-plane a half-space with a normal in the plane; a capsule stays a capsule. A 3-D distance
between such a shape and a point or segment in z = 0 is the planar distance.

Conventions: ``R`` (3, 3) maps the shape's own axes to the base frame; ``half`` (3,) the box's
half extents along its own axes; a cylinder's axis is its own z; a half-space is the solid
``{x : n·x <= offset}`` (``n`` a unit normal pointing to the free side; ``offset = n·point``).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: depth (m) of the box a planar rectangle becomes: large against any arm, small enough
#: for coal's box-distance arithmetic to stay exact in double precision
PLANAR_DEPTH = 1.0e3

KINDS = ("sphere", "box", "capsule", "cylinder", "halfspace")


@dataclass(frozen=True)
class Shape:
    """One obstacle (or one piece of link geometry placed in the base frame).

    kind: one of :data:`KINDS`.
    sphere:    ``center``, ``radius``
    box:       ``center``, ``half`` (half extents), ``R``
    capsule:   ``a``, ``b`` (segment ends), ``radius``
    cylinder:  ``center``, ``R`` (its z is the axis), ``radius``, ``length`` (full)
    halfspace: ``normal`` (unit, to the free side), ``offset`` (n·x <= offset is solid)
    ``name``: how reports and messages call it (``obstacle 1`` unless the file names it).
    """

    kind: str
    name: str = ""
    center: np.ndarray = field(default_factory=lambda: np.zeros(3))
    radius: float = 0.0
    half: np.ndarray = field(default_factory=lambda: np.zeros(3))
    R: np.ndarray = field(default_factory=lambda: np.eye(3))
    a: np.ndarray = field(default_factory=lambda: np.zeros(3))
    b: np.ndarray = field(default_factory=lambda: np.zeros(3))
    length: float = 0.0
    normal: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    offset: float = 0.0

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"shape kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        for k in ("center", "half", "a", "b", "normal"):
            object.__setattr__(self, k, np.asarray(getattr(self, k), float).reshape(3))
        object.__setattr__(self, "R", np.asarray(self.R, float).reshape(3, 3))
        object.__setattr__(self, "radius", float(self.radius))
        object.__setattr__(self, "length", float(self.length))
        object.__setattr__(self, "offset", float(self.offset))

    # -- constructors ---------------------------------------------------------------
    @staticmethod
    def sphere(center, radius, name="") -> "Shape":
        return Shape("sphere", name, center=_lift(center), radius=radius)

    @staticmethod
    def box(center, size, R=None, name="") -> "Shape":
        """``size``: full edge lengths (2 for a planar rectangle, 3 in space)."""
        size = np.asarray(size, float).reshape(-1)
        if size.size == 2:
            size = np.array([size[0], size[1], 2 * PLANAR_DEPTH])
        return Shape("box", name, center=_lift(center), half=0.5 * size,
                     R=np.eye(3) if R is None else R)

    @staticmethod
    def capsule(a, b, radius, name="") -> "Shape":
        return Shape("capsule", name, a=_lift(a), b=_lift(b), radius=radius)

    @staticmethod
    def cylinder(center, axis, radius, length, name="") -> "Shape":
        return Shape("cylinder", name, center=_lift(center), R=frame_from_axis(axis),
                     radius=radius, length=length)

    @staticmethod
    def halfspace(point, normal, name="") -> "Shape":
        n = _lift(normal)
        n = n / np.linalg.norm(n)
        return Shape("halfspace", name, normal=n, offset=float(n @ _lift(point)))

    # -- views ----------------------------------------------------------------------
    def extent_points(self) -> np.ndarray:
        """(3, k) points whose bounding box holds the shape (a half-space: its plane's
        point nearest the origin), for plot limits."""
        if self.kind == "sphere":
            return self.center[:, None] + self.radius * np.hstack([np.eye(3), -np.eye(3)])
        if self.kind == "box":
            s = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1)
            h = self.half.copy()
            h[2] = min(h[2], 1.0)
            return self.center[:, None] + self.R @ (h[:, None] * s)
        if self.kind == "capsule":
            e = self.radius * np.hstack([np.eye(3), -np.eye(3)])
            return np.hstack([self.a[:, None] + e, self.b[:, None] + e])
        if self.kind == "cylinder":
            s = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1)
            h = np.array([self.radius, self.radius, 0.5 * self.length])
            return self.center[:, None] + self.R @ (h[:, None] * s)
        return (self.offset * self.normal)[:, None]


def _lift(v) -> np.ndarray:
    """A 2-D point or vector in the plane z = 0; a 3-D one as it is."""
    v = np.asarray(v, float).reshape(-1)
    if v.size == 2:
        return np.array([v[0], v[1], 0.0])
    if v.size != 3:
        raise ValueError(f"expected 2 or 3 numbers, got {v.size}")
    return v


def frame_from_axis(axis) -> np.ndarray:
    """A rotation whose z column is the unit ``axis`` (the other two any orthonormal pair)."""
    z = _lift(axis)
    nz = np.linalg.norm(z)
    if nz < 1e-12:
        raise ValueError("axis must not be zero")
    z = z / nz
    t = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(t, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def rotation_2d(angle: float) -> np.ndarray:
    """The rotation of the plane by ``angle`` (rad), as a 3-D rotation about z."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
