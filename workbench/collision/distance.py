"""Closed-form distances between a link capsule and an obstacle :class:`~.shapes.Shape`,
and between two link capsules, written with CasADi operations: the same code gives SX
expressions (the planner's constraint rows) and, with numbers, DM values.

A link capsule is the segment ``a``-``b`` (base frame) with radius ``r`` (a sphere when
``a = b``). ``p(t) = a + t (b - a)``, ``t`` in [0, 1]; ``clamp`` is ``min(max(x, 0), 1)``.

Formulas, per obstacle kind (``d`` = signed distance; negative = overlap):

* **sphere** (centre ``c``, radius ``R``), exact: ``t* = clamp((c - a).(b - a) / |b - a|^2)``,
  ``D2 = |p(t*) - c|^2``, ``d = sqrt(D2) - R - r``. Row ``D2 >= (R + r + margin)^2``.
  Overlap: ``d = sqrt(D2) - R - r`` is minus the exact penetration depth.
* **capsule** (``a2``-``b2``, ``R``) and self pairs, exact: segment-segment distance
  (Ericson, Real-Time Collision Detection, 5.1.9): with ``d1 = b - a``, ``d2 = b2 - a2``,
  ``w = a - a2``, ``A = d1.d1, E = d2.d2, B = d1.d2, C = d1.w, F = d2.w``, ``den = AE - B^2``:
  ``s = clamp((BF - CE) / den)`` (``s = 0`` when ``den <= 1e-14 A E``, the parallel case, by
  ``if_else``), ``t = clamp((B s + F) / E)``, then ``s = clamp((B t - C) / A)`` (always
  recomputed: that only lowers the distance of a feasible pair, and covers Ericson's branches
  for ``t`` clamped and for ``E = 0``), ``D2 = |w + s d1 - t d2|^2``, ``d = sqrt(D2) - R - r``.
  Row ``D2 >= (R + r + margin)^2``. Overlap: ``d = sqrt(D2) - R - r``, minus the penetration
  depth unless the two axes themselves cross (then it is ``-(R + r)``, less deep than the true
  depth, which the plan never needs: any overlap is infeasible).
* **halfspace** (solid ``n.x <= offset``), exact and linear: rows ``n.a - offset`` and
  ``n.b - offset >= r + margin``; ``d = min(n.a, n.b) - offset - r`` (overlap: minus the exact
  penetration depth).
* **box** (``center``, ``R``, ``half``) and **cylinder** (``center``, ``R``, axis = own z,
  ``radius``, half length ``H``), *conservative*: an exact segment-box (or -cylinder) distance
  has no compact closed form (the closest feature can be any of 12 edges, 6 faces or the
  segment's ends, and inside the solid it is a 1-D min of a max), so the capsule is covered by
  balls: radius ``r`` at ``a`` and at ``b``, and ``n = pieces`` balls at the midpoints
  ``c_k = p((k + 1/2) / n)`` of ``n`` equal pieces with radius ``rho = sqrt(r^2 + (L/2n)^2)``
  (``L = |b - a|``; a ball at the piece's midpoint holds every disc of the capsule's cylinder
  over that piece, the end balls hold the caps). Each ball is checked against the exact signed
  point distance of its centre:
    - box: ``q = R^T (x - center)``, ``e = |q| - half`` (per axis),
      ``sd(x) = |max(e, 0)| + min(max_i e_i, 0)`` (inside: ``max_i e_i``, the depth below the
      nearest face, a nonzero unit gradient);
    - cylinder: ``q = R^T (x - center)``, ``e = (|q_xy| - radius, |q_z| - H)``, same ``sd``.
  The norms are smoothed, ``|v| -> sqrt(|v|^2 + EPS^2)`` (never a sqrt at 0, so every point
  inside has finite, nonzero gradients), which overestimates ``sd`` by at most ``EPS`` per norm
  (box 1, cylinder 2). Row ``sd_eps(c_j) - rho_j >= margin + k EPS`` (``k`` = 1 box, 2
  cylinder); ``d = min_j (sd_eps(c_j) - rho_j) - k EPS`` is the value the plan constrains.
  Bound (separated case): ``d <= d_true <= d + sqrt(r^2 + (L/2n)^2) - r + 2 EPS``
  (:func:`cover_bound`); the ``rho`` expression carries ``+ TINY`` under its sqrt (<= 1e-9 m
  more, conservative). With ``a = b`` (a sphere link) the pieces add nothing and the form is
  exact up to ``k EPS``. Overlap: ``d < 0``; for a sphere link whose centre is inside a box,
  ``d + k EPS`` is minus the exact penetration depth of that ball.

Guards: squared lengths are divided with ``fmax(., TINY)`` (``TINY = 1e-18`` m^2): a segment
shorter than 1e-9 m is read at some point of it, a distance error below 1e-9 m. Near-parallel
capsules (``sin^2`` of the angle below 1e-14) use the parallel branch, which can overstate the
distance by at most ``L * 1e-7`` (a 1 m link: 0.1 um).

Sizes (SX instructions, one link capsule with symbolic ends against a rotated obstacle, from
:func:`instruction_counts`): halfspace 2 rows, ~15 instructions; sphere 1 row, ~30; capsule
1 row, ~75; box ``pieces + 2`` rows, ~40 per row; cylinder ~40 per row.

:func:`distance` and :func:`capsule_distance` evaluate the same SX graph vectorised over
samples (numpy source generated from the instruction list, :mod:`workbench.compute.numpy_source`).
"""
from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from workbench.compute.numpy_source import vectorize

from .shapes import Shape

#: smoothing length (m) of the norms in the box and cylinder rows (each overstates by <= EPS)
EPS = 1.0e-4
#: guard (m^2) for divisions by a squared length
TINY = 1.0e-18
#: relative threshold of Ericson's parallel branch (sin^2 of the angle between the axes)
PARALLEL = 1.0e-14
#: balls covering the cylinder part of a capsule against a box or a cylinder (default)
DEFAULT_PIECES = 4

_N_PARAMS = {"sphere": 4, "capsule": 7, "halfspace": 4, "box": 15, "cylinder": 14}
_K_EPS = {"box": 1, "cylinder": 2}


# -- the pieces -----------------------------------------------------------------------------
def _col(x):
    """SX/MX as they are; numbers as a DM column."""
    if isinstance(x, (ca.SX, ca.MX)):
        return x
    return ca.DM(np.asarray(x, float).reshape(-1, 1))


def _clamp01(x):
    return ca.fmin(ca.fmax(x, 0), 1)


def _seg_point_sq(a, b, c):
    """Squared distance from point ``c`` to segment a-b (clamped projection)."""
    d = b - a
    t = _clamp01(ca.dot(c - a, d) / ca.fmax(ca.dot(d, d), TINY))
    e = a + t * d - c
    return ca.dot(e, e)


def _seg_seg_sq(a1, b1, a2, b2):
    """Squared distance between segments a1-b1 and a2-b2 (Ericson 5.1.9)."""
    d1, d2, w = b1 - a1, b2 - a2, a1 - a2
    A, E, B = ca.dot(d1, d1), ca.dot(d2, d2), ca.dot(d1, d2)
    C, F = ca.dot(d1, w), ca.dot(d2, w)
    den = A * E - B * B
    s = ca.if_else(den > PARALLEL * A * E,
                   _clamp01((B * F - C * E) / ca.fmax(den, TINY * TINY)), 0)
    t = _clamp01((B * s + F) / ca.fmax(E, TINY))
    s = _clamp01((B * t - C) / ca.fmax(A, TINY))
    e = w + s * d1 - t * d2
    return ca.dot(e, e)


def _vmax3(e):
    return ca.fmax(ca.fmax(e[0], e[1]), e[2])


def _sd_box(x, center, R, half):
    """Signed point-box distance with the outside norm smoothed (overstates by <= EPS)."""
    q = ca.mtimes(R.T, x - center)
    e = ca.fabs(q) - half
    o = ca.fmax(e, 0)
    return ca.sqrt(ca.dot(o, o) + EPS ** 2) + ca.fmin(_vmax3(e), 0)


def _sd_cylinder(x, center, R, radius, H):
    """Signed point-cylinder distance, both norms smoothed (overstates by <= 2 EPS)."""
    q = ca.mtimes(R.T, x - center)
    er = ca.sqrt(q[0] * q[0] + q[1] * q[1] + EPS ** 2) - radius
    ez = ca.fabs(q[2]) - H
    o1, o2 = ca.fmax(er, 0), ca.fmax(ez, 0)
    return ca.sqrt(o1 * o1 + o2 * o2 + EPS ** 2) + ca.fmin(ca.fmax(er, ez), 0)


def _cover(a, b, r, pieces):
    """Ball centres and radii covering the capsule: ends with r, piece midpoints with rho."""
    d = b - a
    rho = ca.sqrt(r * r + ca.dot(d, d) / (4.0 * pieces * pieces) + TINY)
    centres = [a, b] + [a + ((k + 0.5) / pieces) * d for k in range(pieces)]
    radii = [r, r] + [rho] * pieces
    return centres, radii


def _params(shape: Shape) -> np.ndarray:
    """The shape's numbers in the layout the cores read."""
    k = shape.kind
    if k == "sphere":
        return np.r_[shape.center, shape.radius]
    if k == "capsule":
        return np.r_[shape.a, shape.b, shape.radius]
    if k == "halfspace":
        return np.r_[shape.normal, shape.offset]
    if k == "box":
        return np.r_[shape.center, shape.R.flatten(order="F"), shape.half]
    return np.r_[shape.center, shape.R.flatten(order="F"), shape.radius, 0.5 * shape.length]


def _core(kind, a, b, r, P, pieces):
    """Row values v (list) for one kind; P the shape's parameters (DM or SX)."""
    if kind == "sphere":
        return [_seg_point_sq(a, b, P[0:3])]
    if kind == "capsule":
        return [_seg_seg_sq(a, b, P[0:3], P[3:6])]
    if kind == "halfspace":
        n = P[0:3]
        return [ca.dot(n, a) - P[3], ca.dot(n, b) - P[3]]
    R = ca.reshape(P[3:12], 3, 3)
    centres, radii = _cover(a, b, r, pieces)
    if kind == "box":
        return [_sd_box(c, P[0:3], R, P[12:15]) - rho for c, rho in zip(centres, radii)]
    return [_sd_cylinder(c, P[0:3], R, P[12], P[13]) - rho for c, rho in zip(centres, radii)]


def _sq_lb(s):
    return s * s if s > 0 else -np.inf


def _check_pieces(pieces):
    pieces = DEFAULT_PIECES if pieces is None else int(pieces)
    if pieces < 1:
        raise ValueError(f"pieces must be at least 1, got {pieces}")
    return pieces


# -- public ---------------------------------------------------------------------------------
def clearance_rows(a, b, r, shape: Shape, margin, pieces=None):
    """``(g, lb)``: ``g >= lb`` (every row) <=> the capsule (a, b, r) keeps at least
    ``margin`` from ``shape`` (exactly for sphere, capsule, halfspace; for box and cylinder a
    conservative cover, see the module docstring and :func:`cover_bound`).

    ``a``, ``b``: 3-vectors (SX for constraint rows, or numbers: then ``g`` is a DM);
    ``r``, ``margin``: floats; ``pieces``: balls along the axis for box / cylinder
    (default :data:`DEFAULT_PIECES`). ``g`` a column, ``lb`` a numpy vector of its length.
    """
    kind = shape.kind
    pieces = _check_pieces(pieces)
    r, margin = float(r), float(margin)
    v = _core(kind, _col(a), _col(b), r, ca.DM(_params(shape)), pieces)
    g = ca.vertcat(*v)
    if kind in ("sphere", "capsule"):
        lb = np.full(len(v), _sq_lb(shape.radius + r + margin))
    elif kind == "halfspace":
        lb = np.full(len(v), r + margin)
    else:
        lb = np.full(len(v), margin + _K_EPS[kind] * EPS)
    return g, lb


def capsule_rows(a1, b1, r1, a2, b2, r2, margin):
    """``(g, lb)`` for two link capsules (self-collision): exact, one row,
    ``|closest points|^2 >= (r1 + r2 + margin)^2``."""
    g = ca.vertcat(_seg_seg_sq(_col(a1), _col(b1), _col(a2), _col(b2)))
    return g, np.array([_sq_lb(float(r1) + float(r2) + float(margin))])


def cover_bound(length, radius, pieces=None, kind="box") -> float:
    """How much the box / cylinder form may understate the true distance (m), for a link
    capsule of axis length ``length`` and radius ``radius``: ``sqrt(r^2 + (L/2n)^2) - r``
    plus the smoothing ``k EPS`` (``k`` = 1 box, 2 cylinder). 0 for the exact kinds."""
    if kind not in _K_EPS:
        return 0.0
    n = _check_pieces(pieces)
    r, L = float(radius), float(length)
    return float(np.sqrt(r * r + (L / (2 * n)) ** 2 + TINY) - r + _K_EPS[kind] * EPS)


def pieces_for(length, radius, tol) -> int:
    """The fewest pieces whose cover error ``sqrt(r^2 + (L/2n)^2) - r`` is at most ``tol``
    (m, > 0; the smoothing ``EPS`` comes on top)."""
    L, r, tol = float(length), float(radius), float(tol)
    if tol <= 0:
        raise ValueError(f"tol must be positive, got {tol}")
    # (L/2n)^2 <= (r + tol)^2 - r^2
    half_piece = np.sqrt((r + tol) ** 2 - r * r)
    return max(1, int(np.ceil(L / (2 * half_piece) - 1e-12)))


@lru_cache(maxsize=None)
def _distance_function(kind, pieces):
    """Vectorised numpy twin of the distance value for one kind: (a, b, r, P) -> d."""
    a, b, r = ca.SX.sym("a", 3), ca.SX.sym("b", 3), ca.SX.sym("r")
    P = ca.SX.sym("P", _N_PARAMS[kind])
    v = _core(kind, a, b, r, P, pieces)
    if kind == "sphere":
        d = ca.sqrt(v[0]) - P[3] - r
    elif kind == "capsule":
        d = ca.sqrt(v[0]) - P[6] - r
    elif kind == "halfspace":
        d = ca.fmin(v[0], v[1]) - r
    else:
        m = v[0]
        for x in v[1:]:
            m = ca.fmin(m, x)
        d = m - _K_EPS[kind] * EPS
    f = ca.Function(f"distance_{kind}", [a, b, r, P], [d])
    return f, vectorize(f)


def _as_samples(x):
    x = np.asarray(x, float)
    if x.ndim == 1:
        return x.reshape(3, 1), True
    if x.ndim != 2 or x.shape[0] != 3:
        raise ValueError(f"expected a 3-vector or a (3, n) array, got shape {x.shape}")
    return x, False


def distance(a, b, r, shape: Shape, pieces=None):
    """Signed distance (m) the plan's geometry implies between the capsule (a, b, r) and
    ``shape``: exact for sphere / capsule / halfspace, the conservative cover value for box /
    cylinder (what :func:`clearance_rows` constrains: ``d >= margin`` <=> ``g >= lb``).
    ``a``, ``b``: 3-vectors (a float back) or (3, n) arrays (an (n,) array back)."""
    pieces = _check_pieces(pieces)
    A, one_a = _as_samples(a)
    B, one_b = _as_samples(b)
    _, fast = _distance_function(shape.kind, pieces if shape.kind in _K_EPS else 0)
    d = fast(A, B, np.array([float(r)]), _params(shape))[0][0]
    return float(d[0]) if (one_a and one_b) else d


def capsule_distance(a1, b1, r1, a2, b2, r2):
    """Signed distance (m) between two capsules (exact; when their axes cross, ``-(r1+r2)``,
    see the module docstring). 3-vectors give a float, (3, n) arrays an (n,) array."""
    A1, o1 = _as_samples(a1)
    B1, o2 = _as_samples(b1)
    A2, o3 = _as_samples(a2)
    B2, o4 = _as_samples(b2)
    n = max(x.shape[1] for x in (A1, B1, A2, B2))
    P = np.vstack([np.broadcast_to(A2, (3, n)), np.broadcast_to(B2, (3, n)),
                   np.full((1, n), float(r2))])
    _, fast = _distance_function("capsule", 0)
    d = fast(A1, B1, np.array([float(r1)]), P)[0][0]
    return float(d[0]) if (o1 and o2 and o3 and o4) else d


def instruction_counts(pieces=None) -> dict:
    """SX instructions of :func:`clearance_rows` per kind (symbolic ends, a rotated shape):
    {kind: (rows, instructions)}; and ``"self"`` for :func:`capsule_rows`."""
    a, b = ca.SX.sym("a", 3), ca.SX.sym("b", 3)
    Rz = np.array([[0.6, -0.8, 0.0], [0.8, 0.6, 0.0], [0.0, 0.0, 1.0]])
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, 0.6, -0.8], [0.0, 0.8, 0.6]])
    shapes = {"sphere": Shape.sphere([1, 2, 3], 0.5),
              "capsule": Shape.capsule([1, 2, 3], [2, 1, 3], 0.2),
              "halfspace": Shape.halfspace([0, 0, 1], [1, 2, 3]),
              "box": Shape.box([1, 2, 3], [1, 2, 3], R=Rz @ Rx),
              "cylinder": Shape.cylinder([1, 2, 3], [1, 2, 3], 0.3, 1.0)}
    out = {}
    for kind, s in shapes.items():
        g, _ = clearance_rows(a, b, 0.05, s, 0.01, pieces=pieces)
        out[kind] = (g.numel(), ca.Function("f", [a, b], [g]).n_instructions())
    a2, b2 = ca.SX.sym("a2", 3), ca.SX.sym("b2", 3)
    g, _ = capsule_rows(a, b, 0.05, a2, b2, 0.05, 0.01)
    out["self"] = (1, ca.Function("f", [a, b, a2, b2], [g]).n_instructions())
    return out
