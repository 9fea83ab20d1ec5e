"""Closed-form distances between a link capsule and an obstacle :class:`~.shapes.Shape`,
and between two link capsules, written with CasADi operations: the same code gives SX
expressions (the planner's constraint rows) and, with numbers, DM values.

A link capsule is the segment ``a``-``b`` (base frame) with radius ``r`` (a sphere when
``a = b``); ``p(t) = a + t (b - a)``, ``t`` in [0, 1]; ``clamp(x) = min(max(x, 0), 1)``.
``d`` below is the signed distance :func:`distance` returns (negative: overlap). Every row
compares a *squared* distance (or a linear one), so no sqrt is taken anywhere in the exact
rows, and rows stay informative inside the obstacle.

Exact pairs (equal to coal on separated random poses: worst 1e-15 m in 1000 per kind;
tests/collision asserts 1e-9):

* **sphere** (centre ``c``, radius ``R``): ``t* = clamp((c - a).(b - a) / |b - a|^2)``,
  ``D2 = |p(t*) - c|^2``. Row ``D2 >= (R + r + margin)^2``. ``d = sqrt(D2) - R - r``, also
  when overlapping (minus the exact penetration depth).
* **capsule** (``a2``-``b2``, ``R``), and self pairs (:func:`capsule_rows`): segment-segment
  distance (Ericson, Real-Time Collision Detection, 5.1.9). ``d1 = b - a``, ``d2 = b2 - a2``,
  ``w = a - a2``, ``A = d1.d1, E = d2.d2, B = d1.d2, C = d1.w, F = d2.w``, ``den = AE - B^2``:
  ``s = clamp((BF - CE) / den)``, or ``s = 0`` when ``den <= 1e-14 A E`` (parallel, by
  ``if_else``); ``t = clamp((B s + F) / E)``; then ``s = clamp((B t - C) / A)``, always (it
  only lowers a feasible pair's distance, and covers Ericson's branches for a clamped ``t``
  and for ``E = 0``); ``D2 = |w + s d1 - t d2|^2``, and the smaller of that and the same
  two steps started from ``s = 1`` (a feasible pair, so never below the true distance; for
  nearly parallel axes, whose distance runs linearly along their overlap, it covers the
  other end: without it the error there was ~ angle x length). With
  ``lb = (R + r + margin)^2`` the row
  is ``D2 - X2 max(1 - D2 / lb, 0) >= lb``, ``X2 = min(min(s, 1-s)^2 A, min(t, 1-t)^2 E)``
  (squared distance from the closest points to the nearer end): unchanged where
  ``D2 >= lb``, below ``lb`` wherever ``D2 < lb``, so exact; it gives crossed axes a
  gradient, which matters in the plane, where ``D2 = 0`` on an open set of poses (with
  ``lb = 0`` it refuses crossed axes). ``d = sqrt(D2) - R - r``: minus the penetration depth
  while the axes stay apart, ``-(R + r)`` when they cross (a negative value).
* **halfspace** (solid ``n.x <= offset``): two linear rows ``n.a - offset >= r + margin`` and
  ``n.b - offset >= r + margin``. ``d = min(n.a, n.b) - offset - r`` (overlap: minus the depth).
* **box** (``center``, ``R``, ``half``): in the box frame ``p(t) = al + be t`` with
  ``al = R^T (a - center)``, ``be = R^T (b - a)``; ``f(t) = sum_i max(|p_i(t)| - h_i, 0)^2`` is
  convex with a nondecreasing, piecewise-linear ``f'``, whose kinks are ``tau = (+-h_i - al_i) /
  be_i`` (clamped to [0, 1]). ``lo`` = the largest of {0, 1, taus} with ``f' <= 0`` (0 if none),
  ``hi`` = the smallest with ``f' >= 0`` (1 if none); ``f'`` is linear on [lo, hi], so
  ``t* = lo + (hi - lo) clamp(-f'(lo) / (f'(hi) - f'(lo)))`` is the exact minimiser and
  ``D2 = f(t*)`` the exact squared segment-box distance. When the segment meets the box
  (``f = 0`` on the chord) the row gets a negative term instead, ``m w``: ``m = min(max_i(
  |p_i(tc)| - h_i), 0)``, minus the depth of the chord's midpoint ``tc`` (slab test: ``tc``
  halves [max_i min(tau_i), min_i max(tau_i)] within [0, 1]; ``m = 0`` whenever apart,
  whatever ``tc``), and ``w = min_i min(h_i - min(p_i(0), p_i(1)), h_i + max(p_i(0), p_i(1)))``,
  the shortest move along a box axis that takes the whole segment out (> 0 when ``m < 0``).
  ``m`` alone is flat for a link through a thin wall (the midpoint sits on the wall's
  mid-plane), ``w`` never is. Row ``D2 + m w >= (r + margin)^2``: exact.
  ``d = sign(g) sqrt(|g|) - r``: exact when the axis misses the box (overlap: minus the
  penetration depth), ``-sqrt(|m| w) - r`` when it meets it (a negative value).

Conservative pair:

* **cylinder** (``center``, ``R``, axis = its z, ``radius``, half length ``H``): an exact
  segment-cylinder distance needs the roots of a quartic (the radial part is the norm of a
  moving 2-D point), so the capsule is covered by balls: radius ``r`` at ``a`` and ``b`` (the
  caps) and ``n = pieces`` balls at the midpoints ``c_k = p((k + 1/2) / n)`` of ``n`` equal
  pieces, radius ``rho = sqrt(r^2 + (L/2n)^2)`` (``L = |b - a|``: each holds every disc of the
  capsule's cylinder over its piece). By default ``n`` is the fewest pieces with
  ``rho - r <= COVER_TOL`` (5 mm), at most ``MAX_PIECES`` (16), from the axis length (of SX
  ends: at the zero of their symbols; a link's capsule is rigid). Each ball is checked against the exact signed
  point-cylinder distance of its centre, ``q = R^T (x - center)``,
  ``e = (|q_xy| - radius, |q_z| - H)``, ``sd = |max(e, 0)| + min(max(e), 0)`` (inside: the
  depth below the nearest of side and caps), with both norms smoothed,
  ``|v| -> sqrt(|v|^2 + EPS^2)``: no sqrt at 0, finite gradients on the axis, and ``sd`` is
  overstated by at most ``2 EPS``. Rows ``sd_eps(c_j) - rho_j >= margin + 2 EPS`` (``n + 2``
  rows); ``d = min_j(sd_eps(c_j) - rho_j) - 2 EPS`` is what the rows constrain
  (``d >= margin`` <=> ``g >= lb``). Bound, tested against coal:
  ``d <= d_true <= d + sqrt(r^2 + (L/2n)^2) - r + 2 EPS`` (:func:`cover_bound`; the ``rho``
  expression carries ``+ TINY`` under its sqrt, 1e-9 m more, conservative). A sphere link
  (``a = b``) is exact up to ``2 EPS``, inside too.

Guards: squared lengths are divided with ``fmax(., TINY)`` (``TINY = 1e-18`` m^2): a segment
shorter than 1e-9 m is read at some point of it (error below 1e-9 m). Nearly parallel capsules
(angle ``theta`` below 1e-7) take the parallel branch: off by at most ``(theta L)^2 / (2 D)``
(measured 1e-16 on random poses), and by at most ``theta L < 1e-7 L`` only where the axes
also nearly cross (``D`` ~ 0: a deep overlap for any radius); measured in
tests/collision against a long-double search.

Sizes, SX instructions of one pair with symbolic ends and a rotated obstacle
(:func:`instruction_counts`): halfspace 2 rows 23; sphere 1 row 46; capsule 1 row 107; self
pair 1 row 137; box 1 row 443; cylinder ``n + 2`` rows, about 108 + 43 n (n = 4: 281; a
0.3 m link of radius 0.05 m gets n = 7: 9 rows, 409).

:func:`distance` and :func:`capsule_distance` evaluate the same SX graph vectorised over
samples (numpy statements generated from its instruction list,
:mod:`workbench.compute.numpy_source`).
"""
from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from workbench.compute.numpy_source import vectorize

from .shapes import Shape

#: smoothing length (m) of the norms in the cylinder rows (each overstates by <= EPS)
EPS = 1.0e-4
#: guard (m^2) for divisions by a squared length
TINY = 1.0e-18
#: relative threshold of Ericson's parallel branch (sin^2 of the angle between the axes)
PARALLEL = 1.0e-14
#: cover error (m) the automatic number of pieces aims at (cylinder obstacles)
COVER_TOL = 0.005
#: at most this many pieces (then the bound grows: :func:`cover_bound`)
MAX_PIECES = 16

_N_PARAMS = {"sphere": 4, "capsule": 7, "halfspace": 4, "box": 15, "cylinder": 14}
_K_EPS = {"cylinder": 2}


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
    """Squared distance between segments a1-b1 and a2-b2 (Ericson 5.1.9), and X2, the
    squared distance from the closest points to the nearest segment end (the smaller of the
    two: how far the segments are crossed, when they meet)."""
    d1, d2, w = b1 - a1, b2 - a2, a1 - a2
    A, E, B = ca.dot(d1, d1), ca.dot(d2, d2), ca.dot(d1, d2)
    C, F = ca.dot(d1, w), ca.dot(d2, w)
    den = A * E - B * B
    iE, iA = 1 / ca.fmax(E, TINY), 1 / ca.fmax(A, TINY)

    def pair(s):                        # t best for s, then s best for that t
        t = _clamp01((B * s + F) * iE)
        s = _clamp01((B * t - C) * iA)
        e = w + s * d1 - t * d2
        return ca.dot(e, e), s, t

    D2, s, t = pair(ca.if_else(den > PARALLEL * A * E,
                               _clamp01((B * F - C * E) / ca.fmax(den, TINY * TINY)), 0))
    # nearly parallel axes: the distance runs linearly along the overlap, so the start at
    # s = 0 can end at the wrong end of it; the start at s = 1 covers the other end (in any
    # other case it is a feasible pair, no closer than the exact one: the min is unchanged)
    u, v = ca.fmin(s, 1 - s), ca.fmin(t, 1 - t)
    return ca.fmin(D2, pair(1)[0]), ca.fmin(u * u * A, v * v * E)


def _crossed(D2, X2, need):
    """The capsule row: D2, less X2 where D2 < need (so exact: rows with D2 >= need are
    unchanged, the others stay below need), which gives crossed axes (D2 = 0 on an open set
    of planar poses) a gradient: towards uncrossing at the nearer end."""
    return D2 - X2 * ca.fmax(1 - D2 / ca.fmax(need, TINY), 0)


def _seg_box_signed_sq(a, b, center, R, half):
    """Signed squared distance between segment a-b and a box: ``dist^2`` when apart (exact),
    ``-depth * w < 0`` when the segment meets the box (see the module docstring)."""
    al = ca.mtimes(R.T, a - center)            # p(t) = al + be t in the box frame
    be = ca.mtimes(R.T, b - a)
    al, be, h = [al[i] for i in range(3)], [be[i] for i in range(3)], [half[i] for i in range(3)]

    def slope(t):                              # f'(t) / 2, f(t) = sum max(|p_i| - h_i, 0)^2
        s = 0
        for i in range(3):
            x = al[i] + be[i] * t
            s = s + be[i] * (x - ca.fmin(ca.fmax(x, -h[i]), h[i]))
        return s

    # f' is nondecreasing and piecewise linear, with kinks where p_i(t) = +-h_i: bracket its
    # zero between the last kink with f' <= 0 and the first with f' >= 0 (0 and 1 included)
    taus, enter, leave = [], 0, 1
    for i in range(3):
        w = be[i] / ca.fmax(be[i] * be[i], TINY)
        up, down = (h[i] - al[i]) * w, (-h[i] - al[i]) * w
        taus += [_clamp01(up), _clamp01(down)]
        moving = be[i] * be[i] > TINY          # slab i bounds t (else it holds all or none)
        enter = ca.fmax(enter, ca.if_else(moving, ca.fmin(up, down), 0))
        leave = ca.fmin(leave, ca.if_else(moving, ca.fmax(up, down), 1))
    lo = ca.if_else(slope(1.0) <= 0, 1, 0)
    hi = ca.if_else(slope(0.0) >= 0, 0, 1)
    for tau in taus:
        d = slope(tau)
        lo = ca.fmax(lo, ca.if_else(d <= 0, tau, 0))
        hi = ca.fmin(hi, ca.if_else(d >= 0, tau, 1))
    s_lo, s_hi = slope(lo), slope(hi)
    t = lo + (hi - lo) * _clamp01(-s_lo / ca.fmax(s_hi - s_lo, TINY))
    out = 0
    for i in range(3):
        o = ca.fmax(ca.fabs(al[i] + be[i] * t) - h[i], 0)
        out = out + o * o
    # overlap: m = -(depth of the inside chord's midpoint) (slab test), 0 whenever apart
    # (every point of the segment is outside then, whatever tc is); times the face-axis
    # overlap w (the shortest move along a box axis that takes the whole segment out, > 0
    # when m < 0), whose gradient never vanishes: a link through a thin wall (m flat in the
    # wall's plane) is still pushed towards the nearest way out
    tc = _clamp01(0.5 * (enter + leave))
    e = [ca.fabs(al[i] + be[i] * tc) - h[i] for i in range(3)]
    m = ca.fmin(ca.fmax(ca.fmax(e[0], e[1]), e[2]), 0)
    w = None
    for i in range(3):
        p1 = al[i] + be[i]
        wi = ca.fmin(h[i] - ca.fmin(al[i], p1), h[i] + ca.fmax(al[i], p1))
        w = wi if w is None else ca.fmin(w, wi)
    return out + m * w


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


def _core(kind, a, b, r, P, pieces, need=None):
    """Row values v (list) for one kind; P the shape's parameters (DM or SX); ``need`` the
    capsule row's bound (the rows), or None (the plain squared distance, for values)."""
    if kind == "sphere":
        return [_seg_point_sq(a, b, P[0:3])]
    if kind == "capsule":
        D2, X2 = _seg_seg_sq(a, b, P[0:3], P[3:6])
        return [D2 if need is None else _crossed(D2, X2, need)]
    if kind == "halfspace":
        n = P[0:3]
        return [ca.dot(n, a) - P[3], ca.dot(n, b) - P[3]]
    R = ca.reshape(P[3:12], 3, 3)
    if kind == "box":
        return [_seg_box_signed_sq(a, b, P[0:3], R, P[12:15])]
    centres, radii = _cover(a, b, r, pieces)
    return [_sd_cylinder(c, P[0:3], R, P[12], P[13]) - rho for c, rho in zip(centres, radii)]


def _sq_lb(s):
    """Bound of a squared-distance row for a needed distance s (none when s < 0)."""
    return s * s if s >= 0 else -np.inf


def _check_pieces(pieces):
    pieces = int(pieces)
    if pieces < 1:
        raise ValueError(f"pieces must be at least 1, got {pieces}")
    return pieces


def _auto_pieces(length, r) -> int:
    """Pieces for a cover error <= COVER_TOL, at most MAX_PIECES (1 for a sphere link)."""
    if not np.isfinite(length):
        return MAX_PIECES
    return min(pieces_for(length, r, COVER_TOL), MAX_PIECES)


def _axis_length(a, b) -> float:
    """|b - a| as a number: of numbers directly (the largest over samples), of SX / MX at
    the zero of their symbols (a link's capsule is rigid: its length is the same at every
    q; were it not, the rows stay conservative, only the bound is the one of that length)."""
    if isinstance(a, (ca.SX, ca.MX)) or isinstance(b, (ca.SX, ca.MX)):
        d = _col(b) - _col(a)
        dd = ca.dot(d, d)
        syms = ca.symvar(dd)
        f = ca.Function("axis_length2", syms, [dd])
        v = f.call([ca.DM.zeros(x.sparsity()) for x in syms])[0]
        return float(np.sqrt(max(float(v), 0.0)))
    d = np.asarray(b, float).reshape(3, -1) - np.asarray(a, float).reshape(3, -1)
    return float(np.max(np.linalg.norm(d, axis=0))) if d.size else 0.0


def _pieces(pieces, kind, a, b, r) -> int:
    if pieces is not None:
        pieces = _check_pieces(pieces)
    if kind not in _K_EPS:
        return 0
    return _auto_pieces(_axis_length(a, b), r) if pieces is None else pieces


# -- public ---------------------------------------------------------------------------------
def clearance_rows(a, b, r, shape: Shape, margin, pieces=None):
    """``(g, lb)``: ``g >= lb`` (every row) <=> the capsule (a, b, r) keeps at least
    ``margin`` from ``shape``: exactly for sphere, capsule, halfspace and box; for a cylinder
    a conservative cover (never claims clearance that is not there, see the module docstring
    and :func:`cover_bound`).

    ``a``, ``b``: 3-vectors (SX for constraint rows, or numbers: then ``g`` is a DM);
    ``r``, ``margin``: floats; ``pieces``: balls along the axis for a cylinder (default: the
    fewest for a cover error <= :data:`COVER_TOL`, at most :data:`MAX_PIECES`, from the
    axis length, see :func:`cover_bound`; other kinds ignore it). ``g`` a column, ``lb`` a numpy vector of
    its length (``-inf`` where ``r + radius + margin < 0`` leaves nothing to keep).
    Rows per kind: halfspace 2, sphere / capsule / box 1, cylinder ``pieces + 2``.
    """
    kind = shape.kind
    r, margin = float(r), float(margin)
    pieces = _pieces(pieces, kind, a, b, r)
    n = {"halfspace": 2, "cylinder": pieces + 2}.get(kind, 1)
    if kind in ("sphere", "capsule"):
        lb = np.full(n, _sq_lb(shape.radius + r + margin))
    elif kind == "box":
        lb = np.full(n, _sq_lb(r + margin))
    elif kind == "halfspace":
        lb = np.full(n, r + margin)
    else:
        lb = np.full(n, margin + _K_EPS[kind] * EPS)
    g = _rows_function(kind, pieces)(_col(a), _col(b), r, _params(shape), float(lb[0]))
    return g, lb


def capsule_rows(a1, b1, r1, a2, b2, r2, margin):
    """``(g, lb)`` for two link capsules (self-collision): exact, one row,
    ``|closest points|^2 >= (r1 + r2 + margin)^2`` (with the crossing term of the module
    docstring, which changes no row's verdict)."""
    lb = np.array([_sq_lb(float(r1) + float(r2) + float(margin))])
    P = ca.vertcat(_col(a2), _col(b2), 0)
    g = _rows_function("capsule", 0)(_col(a1), _col(b1), 0, P, float(lb[0]))
    return g, lb


def cover_bound(length, radius, pieces=None, kind="cylinder") -> float:
    """How much the cylinder cover may understate the true distance (m), for a link capsule
    of axis length ``length`` and radius ``radius`` with ``pieces`` balls (None: the number
    :func:`clearance_rows` picks): ``sqrt(r^2 + (L/2n)^2 + TINY) - r + 2 EPS``; with the
    automatic count at most ``COVER_TOL + 2 EPS`` while ``MAX_PIECES`` suffice.
    0 for the exact kinds."""
    if kind not in _K_EPS:
        return 0.0
    r, L = float(radius), float(length)
    n = _auto_pieces(L, r) if pieces is None else _check_pieces(pieces)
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
def _rows_function(kind, pieces):
    """The rows of one kind as a Function (a, b, r, P) -> g: built once, then called on SX,
    MX or numbers (an SX call expands the graph, folding the shape's constants)."""
    a, b, r, need = ca.SX.sym("a", 3), ca.SX.sym("b", 3), ca.SX.sym("r"), ca.SX.sym("lb")
    P = ca.SX.sym("P", _N_PARAMS[kind])
    g = ca.vertcat(*_core(kind, a, b, r, P, pieces, need))
    return ca.Function(f"rows_{kind}", [a, b, r, P, need], [g])


@lru_cache(maxsize=None)
def _distance_function(kind, pieces):
    """The distance value of one kind as a Function (a, b, r, P) -> d."""
    a, b, r = ca.SX.sym("a", 3), ca.SX.sym("b", 3), ca.SX.sym("r")
    P = ca.SX.sym("P", _N_PARAMS[kind])
    v = _core(kind, a, b, r, P, pieces)
    if kind == "sphere":
        d = ca.sqrt(v[0]) - P[3] - r
    elif kind == "capsule":
        d = ca.sqrt(v[0]) - P[6] - r
    elif kind == "halfspace":
        d = ca.fmin(v[0], v[1]) - r
    elif kind == "box":
        d = ca.sign(v[0]) * ca.sqrt(ca.fabs(v[0])) - r
    else:
        m = v[0]
        for x in v[1:]:
            m = ca.fmin(m, x)
        d = m - _K_EPS[kind] * EPS
    return ca.Function(f"distance_{kind}", [a, b, r, P], [d])


@lru_cache(maxsize=None)
def _vectorised(kind, pieces):
    """The numpy twin of :func:`_distance_function` (its instruction list as numpy rows)."""
    return vectorize(_distance_function(kind, pieces))


def _as_samples(x):
    x = np.asarray(x, float)
    if x.ndim == 1:
        return x.reshape(3, 1), True
    if x.ndim != 2 or x.shape[0] != 3:
        raise ValueError(f"expected a 3-vector or a (3, n) array, got shape {x.shape}")
    return x, False


def distance(a, b, r, shape: Shape, pieces=None):
    """Signed distance (m) the plan's geometry implies between the capsule (a, b, r) and
    ``shape``: exact for sphere / capsule / halfspace / box when apart, the conservative cover
    value for a cylinder; in every case ``d >= margin`` <=> :func:`clearance_rows` holds.
    Overlap: negative (which value, per kind: the module docstring).
    ``a``, ``b``: 3-vectors (a float back) or (3, n) arrays (an (n,) array back; one of them
    may be a 3-vector). ``pieces`` as in :func:`clearance_rows` (None: the same automatic
    count, from the axis length, the largest over the samples)."""
    A, one_a = _as_samples(a)
    B, one_b = _as_samples(b)
    key = (shape.kind, _pieces(pieces, shape.kind, A, B, float(r)))
    if one_a and one_b:                       # one sample: CasADi's own evaluation
        return float(_distance_function(*key)(A, B, float(r), _params(shape)))
    return _vectorised(*key)(A, B, np.array([float(r)]), _params(shape))[0][0]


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
    if o1 and o2 and o3 and o4:
        return float(_distance_function("capsule", 0)(A1, B1, float(r1), P))
    return _vectorised("capsule", 0)(A1, B1, np.array([float(r1)]), P)[0][0]


def instruction_counts(pieces=4) -> dict:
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
