"""Capsules fitted to a link's collision mesh: a few capsules whose union holds every
triangle, so the distance the planner computes from them is a lower bound of the mesh's.

The fit (:func:`fit_capsules`), in the mesh's own frame:

* **one capsule per group of triangles.** For a direction u, the capsule of smallest radius
  around the group's vertices with its axis along u: the minimum enclosing circle (Welzl) of
  the vertices projected on the plane normal to u gives the axis line and the radius r; with
  t_i a vertex's axial coordinate and d_i its distance from the line, the segment is
  [t0, t1], t1 = max_i(t_i - sqrt(r^2 - d_i^2)), t0 = min_i(t_i + sqrt(r^2 - d_i^2)) (a
  sphere at the middle when t0 > t1; a radius 1.08-1.45 times that shortens the segment).
  A capsule is convex, so holding a triangle's three vertices it holds the triangle. Of
  those along the group's three principal directions, the one nearest the group's convex
  hull (:func:`hull_gap`, the Hausdorff distance by support functions) is kept and refined
  by a Nelder-Mead search over its segment ends (the radius always the least that holds
  the vertices).
* **splits.** Starting from one group (all triangles), the piece with the largest
  over-estimate is split by a plane normal to one of its principal directions, at one of
  :data:`SPLIT_FRACTIONS` of the range of its triangle centroids' coordinates (each
  triangle goes to the side of its centroid); the split whose two candidate capsules (along
  each side's principal direction) leave the union's surface nearest the mesh is taken
  and its two capsules fitted as above, until ``max_pieces`` pieces or an over-estimate
  below ``tol``. Of the fits found (1, 2, ... pieces), the one
  with the fewest pieces whose over-estimate (to the mesh) is within :data:`MIN_GAIN` of the
  best is kept, or the one capsule of :func:`~.geometry.enclosing_capsule` (principal axis
  through the centroid) where that fits better.

**Over-estimate** e (what :attr:`Fit.over` reports): the largest distance from a point of the
union's surface (each capsule's surface outside the others) to the mesh surface, sampled on
a grid of :data:`SAMPLE_H` (the final figure; the search uses a coarser grid), ranked by
their distance to samples of the mesh surface :data:`CLOUD_H` apart, and the worst measured
exactly (point-triangle distances): the true largest distance is at most about
``SAMPLE_H / sqrt(2)`` more (the distance is 1-Lipschitz). For any shape outside the union,
``d_capsules <= d_mesh <= d_capsules + e`` (up to the sampling step: the distance is
1-Lipschitz).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

#: the fit's version: a shipped fit (:func:`shipped_fits`) of another version is not used
FIT_VERSION = 3
#: stop splitting once the over-estimate is below this (m)
FIT_TOL = 0.004
#: a split is kept when it lowers the link's over-estimate by at least this (m)
MIN_GAIN = 0.002
#: most capsules per mesh, :func:`fit_capsules` default (the model's: ``model.collision.pieces``)
MAX_PIECES = 3
#: where a piece may be split: at these fractions of the range of its triangles' centroids
#: along each of its principal directions
SPLIT_FRACTIONS = (0.12, 0.22, 0.35, 0.5, 0.65, 0.78, 0.88)
#: grid step (m) of the surface samples for the reported over-estimate
SAMPLE_H = 0.004
#: ... and during the search
SEARCH_H = 0.006
#: spacing (m) of the mesh surface's samples for the approximate distances (the worst
#: capsule samples by them are then measured exactly against the triangles)
CLOUD_H = 0.008
#: relative round-off room of the radius (plus 1e-12 of the mesh's extent)
ROUND = 1e-12


@dataclass
class Fit:
    """``capsules``: [(a (3,), b (3,), r)] in the mesh frame; ``over``: the union's
    over-estimate (m, see the module docstring); ``single``: the one-capsule fit's
    over-estimate (what :func:`fit_capsules` started from); ``groups``: each capsule's
    triangle indices."""

    capsules: list
    over: float
    single: float
    groups: list = field(default_factory=list)


# -- geometry of one group -------------------------------------------------------------------
def _circle2(a, b):
    cx, cy = 0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])
    return (cx, cy), math.hypot(a[0] - cx, a[1] - cy)


def _circle3(a, b, c):
    ax, ay = a
    bx, by = b
    cx, cy = c
    d = 2.0 * (ax * (by - cy) + bx * (cy - ay) + cx * (ay - by))
    if abs(d) < 1e-300:
        # collinear: the circle of the farthest two
        return max((_circle2(*p) for p in ((a, b), (a, c), (b, c))), key=lambda t: t[1])
    a2, b2, c2 = ax * ax + ay * ay, bx * bx + by * by, cx * cx + cy * cy
    ux = (a2 * (by - cy) + b2 * (cy - ay) + c2 * (ay - by)) / d
    uy = (a2 * (cx - bx) + b2 * (ax - cx) + c2 * (bx - ax)) / d
    return (ux, uy), max(math.hypot(ax - ux, ay - uy), math.hypot(bx - ux, by - uy),
                         math.hypot(cx - ux, cy - uy))


def min_circle(P) -> tuple[np.ndarray, float]:
    """The smallest circle (centre (2,), radius) holding the 2-D points ``P`` (n, 2)
    (Welzl's algorithm, iterative, on the points' convex hull)."""
    P = np.asarray(P, float).reshape(-1, 2)
    if P.shape[0] >= 8:
        try:
            from scipy.spatial import ConvexHull
            P = P[ConvexHull(P).vertices]
        except Exception:  # noqa: BLE001 - degenerate (collinear) sets: all points
            pass
    P = P[np.random.default_rng(0).permutation(P.shape[0])]
    pts = [tuple(p) for p in P.tolist()]
    n = len(pts)
    if n == 1:
        return np.array(pts[0]), 0.0
    eps = 1e-12 * max(float(np.ptp(P, axis=0).max()), 1e-300)

    def inside(c, r, p):
        return math.hypot(p[0] - c[0], p[1] - c[1]) <= r + eps

    c, r = _circle2(pts[0], pts[1])
    for i in range(2, n):
        if inside(c, r, pts[i]):
            continue
        c, r = pts[i], 0.0
        for j in range(i):
            if inside(c, r, pts[j]):
                continue
            c, r = _circle2(pts[i], pts[j])
            for k in range(j):
                if not inside(c, r, pts[k]):
                    c, r = _circle3(pts[i], pts[j], pts[k])
    return np.array(c, float), float(r)


def _perp(u):
    t = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(u, t)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(u, e1)


def capsule_along(V, u, scale=None) -> tuple[np.ndarray, np.ndarray, float]:
    """The capsule (a, b, r) of least radius along the unit direction ``u`` holding every
    point of ``V`` (n, 3) (see the module docstring)."""
    V = np.asarray(V, float).reshape(-1, 3)
    u = np.asarray(u, float) / np.linalg.norm(u)
    e1, e2 = _perp(u)
    c2, _ = min_circle(np.column_stack([V @ e1, V @ e2]))
    o = c2[0] * e1 + c2[1] * e2
    t = V @ u
    radial = V - np.outer(t, u) - o
    d = np.linalg.norm(radial, axis=1)
    ext = float(np.max(np.abs(V))) if scale is None else scale
    r = float(d.max()) * (1 + ROUND) + ROUND * max(ext, 1e-300)
    s = np.sqrt(np.maximum(r * r - d * d, 0.0))
    t1, t0 = float(np.max(t - s)), float(np.min(t + s))
    if t0 > t1:
        p = o + 0.5 * (t0 + t1) * u
        return p.copy(), p.copy(), r
    return o + t0 * u, o + t1 * u, r


def volume(cap) -> float:
    a, b, r = cap
    return float(np.pi * r * r * np.linalg.norm(np.asarray(b) - np.asarray(a))
                 + 4.0 / 3.0 * np.pi * r ** 3)


def _principal(V):
    X = V - V.mean(axis=0)
    if V.shape[0] < 2 or not np.any(X):
        return np.eye(3)
    _, _, Wt = np.linalg.svd(X, full_matrices=False)
    W = np.eye(3)
    W[:Wt.shape[0]] = Wt
    if Wt.shape[0] < 3:
        W[2] = np.cross(W[0], W[1])
    return W


def _dir(angles):
    th, ph = angles
    return np.array([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)])


def best_capsule(V, scale=None, refine=True):
    """The least-volume capsule holding ``V`` (n, 3) of those along its principal directions,
    each refined (``refine``) by a Nelder-Mead search over the direction."""
    V = np.unique(np.asarray(V, float).reshape(-1, 3), axis=0)
    if V.shape[0] > 12:
        try:
            from scipy.spatial import ConvexHull
            V = V[ConvexHull(V).vertices]
        except Exception:  # noqa: BLE001 - flat or degenerate sets: all points
            pass
    best = None
    for u in _principal(V):
        cap = capsule_along(V, u, scale)
        if refine and V.shape[0] > 2:
            from scipy.optimize import minimize
            th0 = [np.arccos(np.clip(u[2], -1, 1)), np.arctan2(u[1], u[0])]
            res = minimize(lambda x: volume(capsule_along(V, _dir(x), scale)), th0,
                           method="Nelder-Mead",
                           options={"xatol": 1e-3, "fatol": 1e-9, "maxiter": 60})
            c2 = capsule_along(V, _dir(res.x), scale)
            if volume(c2) < volume(cap):
                cap = c2
        if best is None or volume(cap) < volume(best):
            best = cap
    return best


# -- the over-estimate -------------------------------------------------------------------------
def _fib_sphere(n):
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    th = np.pi * (1 + 5 ** 0.5) * k
    rho = np.sqrt(1 - z * z)
    return np.column_stack([rho * np.cos(th), rho * np.sin(th), z])


def capsule_surface(cap, h) -> np.ndarray:
    """Points (n, 3) on the surface of the capsule ``cap``, about ``h`` apart."""
    a, b, r = (np.asarray(cap[0], float), np.asarray(cap[1], float), float(cap[2]))
    L = float(np.linalg.norm(b - a))
    if r <= 0:
        return np.array([a, b])
    nsph = max(12, int(np.ceil(4 * np.pi * r * r / (h * h))))
    S = _fib_sphere(nsph) * r
    if L <= 1e-12:
        return a + S
    u = (b - a) / L
    e1, e2 = _perp(u)
    out = [a + S[S @ u <= 0], b + S[S @ u >= 0]]
    nr = max(8, int(np.ceil(2 * np.pi * r / h)))
    na = max(2, int(np.ceil(L / h)) + 1)
    ang = np.linspace(0, 2 * np.pi, nr, endpoint=False)
    ring = r * (np.outer(np.cos(ang), e1) + np.outer(np.sin(ang), e2))
    ts = np.linspace(0.0, L, na)
    out.append((a + ts[:, None, None] * u + ring[None]).reshape(-1, 3))
    return np.vstack(out)


def _capsule_sd(X, cap):
    a, b, r = (np.asarray(cap[0], float), np.asarray(cap[1], float), float(cap[2]))
    d = b - a
    L2 = float(d @ d)
    t = np.zeros(len(X)) if L2 <= 0 else np.clip((X - a) @ d / L2, 0.0, 1.0)
    return np.linalg.norm(X - (a + t[:, None] * d), axis=1) - r


def point_triangle_distance(X, T) -> np.ndarray:
    """Distances (n,) from the points ``X`` (n, 3) to the nearest of the triangles ``T``
    (m, 3, 3): the distance to the plane where the point's projection falls inside the
    triangle (all three edge tests n.((B - A) x (P - A)) >= 0 alike), else the nearest of the
    three edges (segments). A degenerate triangle is its edges."""
    X = np.asarray(X, float)
    T = np.asarray(T, float)
    A, B, C = T[:, 0], T[:, 1], T[:, 2]
    n = np.cross(B - A, C - A)
    nn = np.linalg.norm(n, axis=1)
    flat = nn <= 1e-300
    n = n / np.where(flat, 1.0, nn)[:, None]
    best = np.full(X.shape[0], np.inf)

    def seg(P, P0, P1):
        E = P1 - P0
        L2 = np.maximum((E * E).sum(-1), 1e-300)
        s = np.clip(((P - P0) * E).sum(-1) / L2, 0.0, 1.0)
        return np.linalg.norm(P - (P0 + s[..., None] * E), axis=-1)

    for k0 in range(0, X.shape[0], 128):
        P = X[k0:k0 + 128, None, :]
        h = ((P - A) * n).sum(-1)
        Pp = P - h[..., None] * n
        inside = ~flat
        for P0, P1 in ((A, B), (B, C), (C, A)):
            inside = inside & ((np.cross(P1 - P0, Pp - P0) * n).sum(-1) >= 0)
        d = np.minimum(np.minimum(seg(P, A, B), seg(P, B, C)), seg(P, C, A))
        d = np.where(inside, np.abs(h), d)
        best[k0:k0 + 128] = d.min(axis=1)
    return best


class _Surface:
    """The mesh surface as samples about ``h`` apart (its vertices, points along its edges and
    inside its faces; a KD-tree: an approximate distance, at most about ``h`` over) and as
    triangles (exact distances)."""

    def __init__(self, V, F, h):
        from scipy.spatial import cKDTree
        self.T = V[F]
        A, B, C = self.T[:, 0], self.T[:, 1], self.T[:, 2]
        pts = [V]
        for P0, P1 in ((A, B), (B, C), (C, A)):
            L = np.linalg.norm(P1 - P0, axis=1)
            m = np.ceil(L / h).astype(int)
            for mm in np.unique(m[m > 1]):
                sel = m == mm
                s = np.arange(1, mm) / mm
                pts.append((P0[sel, None] + s[None, :, None] * (P1 - P0)[sel, None])
                           .reshape(-1, 3))
        area = 0.5 * np.linalg.norm(np.cross(B - A, C - A), axis=1)
        cnt = np.ceil(area / (0.5 * h * h)).astype(int)
        for cc in np.unique(cnt[cnt > 1]):
            sel = cnt == cc
            k = np.arange(cc) + 0.5
            u, v = (k / cc) % 1.0, (k * 0.6180339887498949) % 1.0     # a 2-D lattice
            flip = u + v > 1
            u, v = np.where(flip, 1 - u, u), np.where(flip, 1 - v, v)
            pts.append((A[sel, None] + u[None, :, None] * (B - A)[sel, None]
                        + v[None, :, None] * (C - A)[sel, None]).reshape(-1, 3))
        self.P = np.vstack(pts)
        self.tree = cKDTree(self.P)
        self.h = h

    def approx(self, X, eps=0.0):
        return self.tree.query(X, eps=eps)[0]

    def exact(self, X):
        return point_triangle_distance(X, self.T)


def _outside_others(X, caps, k):
    keep = np.ones(len(X), bool)
    for j, c in enumerate(caps):
        if j != k:
            keep &= _capsule_sd(X, c) > -1e-9
    return X[keep]


def over_estimate(caps, surf: _Surface, h, exact=False, top=96) -> tuple[float, list]:
    """(the union's over-estimate, each capsule's), sampled at step ``h``; ``exact``: the
    ``top`` worst samples of each capsule re-measured against the triangles."""
    per = []
    for k, c in enumerate(caps):
        X = _outside_others(capsule_surface(c, h), caps, k)
        if X.shape[0] == 0:
            per.append(0.0)
            continue
        d = surf.approx(X, eps=0.5)
        if exact:
            idx = np.argsort(d)[-top:]
            d = surf.exact(X[idx])
        per.append(float(d.max()))
    return (max(per) if per else 0.0), per


# -- the fit -------------------------------------------------------------------------------
#: unit directions of the support-function comparison (the search's error)
_DIRS = None


def _dirs():
    global _DIRS
    if _DIRS is None:
        _DIRS = _fib_sphere(200)
    return _DIRS


def hull_gap(cap, Vh) -> float:
    """The Hausdorff distance from the capsule ``cap`` to the convex hull of the points
    ``Vh`` (n, 3) it holds: max over unit n of h_C(n) - h_H(n), the support functions
    h_C(n) = max(a.n, b.n) + r and h_H(n) = max_i v_i.n (the two are convex, H inside C),
    over 200 directions (the search's error of one piece)."""
    N = _dirs()
    a, b, r = cap
    hc = np.maximum(N @ np.asarray(a, float), N @ np.asarray(b, float)) + r
    return float(np.max(hc - (N @ Vh.T).max(axis=1)))


def _seg_radius(V, a, b):
    d = b - a
    L2 = float(d @ d)
    t = np.zeros(len(V)) if L2 <= 1e-24 else np.clip((V - a) @ d / L2, 0.0, 1.0)
    return float(np.max(np.linalg.norm(V - (a + t[:, None] * d), axis=1)))


def _hull(V):
    V = np.asarray(V, float).reshape(-1, 3)
    if V.shape[0] > 12:
        try:
            from scipy.spatial import ConvexHull
            return V[ConvexHull(V).vertices]
        except Exception:  # noqa: BLE001 - flat or degenerate sets: all points
            pass
    return V


def _on_axis(Vh, u, factors=(1.0,)):
    """Capsules along ``u`` holding ``Vh``: the axis through the centre of the projections'
    least circle, radius that circle's times each of ``factors``, the shortest segment for
    each."""
    e1, e2 = _perp(u)
    c2, r0 = min_circle(np.column_stack([Vh @ e1, Vh @ e2]))
    o = c2[0] * e1 + c2[1] * e2
    t = Vh @ u
    d = np.linalg.norm(Vh - np.outer(t, u) - o, axis=1)
    out = []
    for f in factors:
        r = max(float(d.max()), r0 * f)
        s = np.sqrt(np.maximum(r * r - d * d, 0.0))
        t1, t0 = float(np.max(t - s)), float(np.min(t + s))
        if t0 > t1:
            p = o + 0.5 * (t0 + t1) * u
            out.append((p.copy(), p.copy(), r))
        else:
            out.append((o + t0 * u, o + t1 * u, r))
    return out


def fit_piece(Vh, scale, refine=True):
    """The capsule holding ``Vh`` (hull points, n x 3) nearest their hull (:func:`hull_gap`):
    along each principal direction with radii 1-1.45 times the least one, then (``refine``)
    a Nelder-Mead search over its segment ends (a, b) with the least radius holding ``Vh``."""
    pad = lambda r: r * (1 + ROUND) + ROUND * scale          # noqa: E731
    best, bc = None, np.inf
    for u in _principal(Vh):
        for cap in _on_axis(Vh, u, (1.0, 1.08, 1.18, 1.3, 1.45)):
            g = hull_gap(cap, Vh)
            if g < bc:
                best, bc = cap, g
    if refine and Vh.shape[0] > 2:
        from scipy.optimize import minimize

        def capsule(x):
            return x[:3], x[3:], _seg_radius(Vh, x[:3], x[3:])

        x0 = np.concatenate([best[0], best[1]])
        step = 0.2 * max(best[2], 1e-3)
        simplex = np.vstack([x0] + [x0 + step * np.eye(6)[k] for k in range(6)])
        res = minimize(lambda x: hull_gap(capsule(x), Vh), x0, method="Nelder-Mead",
                       options={"initial_simplex": simplex, "maxfev": 240, "xatol": 1e-5,
                                "fatol": 1e-6})
        if res.fun < bc:
            best = capsule(res.x)
    a, b, r = best
    return np.asarray(a, float), np.asarray(b, float), pad(_seg_radius(Vh, np.asarray(a),
                                                                      np.asarray(b)))


def _coarse_surface(cap, n_ring=20, n_ax=12, n_sph=120):
    """About 300 points on a capsule's surface (the split search's grid)."""
    a, b, r = np.asarray(cap[0], float), np.asarray(cap[1], float), float(cap[2])
    S = _fib_sphere(n_sph)
    d = b - a
    L = float(np.linalg.norm(d))
    if L <= 1e-12:
        return a + r * S
    u = d / L
    e1, e2 = _perp(u)
    ang = np.linspace(0, 2 * np.pi, n_ring, endpoint=False)
    ts = np.linspace(0.0, 1.0, n_ax)
    ring = r * (np.outer(np.cos(ang), e1) + np.outer(np.sin(ang), e2))
    cyl = (a + ts[:, None, None] * d + ring[None]).reshape(-1, 3)
    up = S @ u
    return np.vstack([cyl, a + r * S[up <= 0], b + r * S[up >= 0]])


def _split_error(caps, surf):
    """The union's over-estimate on the coarse grids (approximate distances)."""
    return max([0.0] + [_split_error_one(caps, k, surf) for k in range(len(caps))])


def _split_error_one(caps, k, surf):
    """Capsule k's part of :func:`_split_error` (its coarse grid outside the others)."""
    X = _outside_others(_coarse_surface(caps[k]), caps, k)
    return float(surf.tree.query(X, eps=1.0)[0].max()) if X.shape[0] else 0.0


def fit_capsules(V, F, max_pieces: int = MAX_PIECES, tol: float = FIT_TOL) -> Fit:
    """Capsules (at most ``max_pieces``) holding every triangle of the mesh (V (n, 3)
    vertices, F (m, 3) vertex indices), see the module docstring."""
    V = np.asarray(V, float).reshape(-1, 3)
    F = np.asarray(F, int).reshape(-1, 3)
    if F.shape[0] == 0:
        F = np.arange(V.shape[0])[:, None].repeat(3, axis=1)      # a point cloud
    scale = float(np.max(np.abs(V))) if V.size else 1.0
    cent = V[F].mean(axis=1)

    def piece(group):
        Vh = _hull(V[np.unique(F[group])])
        cap = fit_piece(Vh, scale, True)
        return cap, hull_gap(cap, Vh)

    def quick(group):
        """A candidate's capsule: along the group's first principal direction, the
        radius factor nearest its vertices' hull."""
        Vg = V[np.unique(F[group])]
        caps_u = _on_axis(Vg, _principal(Vg)[0], (1.0, 1.18, 1.45))
        return min(caps_u, key=lambda c: hull_gap(c, Vg))

    surf = _Surface(V, F, CLOUD_H)
    c0, g0 = piece(np.arange(F.shape[0]))
    state = ([np.arange(F.shape[0])], [c0], [g0])
    seen = [state]
    while len(state[1]) < max(1, int(max_pieces)) and _split_error(state[1], surf) > tol:
        groups, caps, gaps = state
        k = 0 if len(caps) == 1 else int(np.argmax([_split_error_one(caps, j, surf)
                                                    for j in range(len(caps))]))
        g = groups[k]
        if g.size < 2:
            break
        best = None
        for u in _principal(cent[g]):
            x = cent[g] @ u
            lo_x, hi_x = float(x.min()), float(x.max())
            for cut in dict.fromkeys(lo_x + f * (hi_x - lo_x) for f in SPLIT_FRACTIONS):
                lo, hi = g[x <= cut], g[x > cut]
                if lo.size == 0 or hi.size == 0:
                    continue
                c_lo, c_hi = quick(lo), quick(hi)
                trial = caps[:k] + [c_lo, c_hi] + caps[k + 1:]
                score = (round(_split_error(trial, surf), 4), volume(c_lo) + volume(c_hi))
                if best is None or score < best[0]:
                    best = (score, lo, hi)
        if best is None:
            break
        _, lo, hi = best
        (c_lo, e_lo), (c_hi, e_hi) = piece(lo), piece(hi)
        state = (groups[:k] + [lo, hi] + groups[k + 1:], caps[:k] + [c_lo, c_hi] + caps[k + 1:],
                 gaps[:k] + [e_lo, e_hi] + gaps[k + 1:])
        seen.append(state)
    # the fewest pieces within MIN_GAIN of the best over-estimate (to the mesh) found
    overs = ([0.0] if len(seen) == 1 else
             [over_estimate(st[1], surf, SEARCH_H)[0] for st in seen])
    top = min(overs)
    groups, caps, _ = next(st for st, o in zip(seen, overs) if o <= top + MIN_GAIN)
    over, _ = over_estimate(caps, surf, SAMPLE_H, exact=True)
    from .geometry import enclosing_capsule
    one = enclosing_capsule(V)
    single, _ = over_estimate([one], surf, SAMPLE_H, exact=True)
    if single < over:               # the principal-axis capsule fits better: keep it
        caps, over, groups = [one], single, [np.arange(F.shape[0])]
    return Fit(caps, over, single, groups)


def mesh_arrays(mesh) -> tuple[np.ndarray, np.ndarray]:
    """(V (n, 3), F (m, 3)) of a coal BVH mesh."""
    V = np.array(mesh.vertices(), float).reshape(-1, 3)
    F = np.array([[t[0], t[1], t[2]] for t in (mesh.tri_indices(i)
                                                for i in range(mesh.num_tris))], int)
    return V, F.reshape(-1, 3)


def shipped_fits(root, pieces=(1, 2)) -> dict:
    """The fits of every ``*.stl`` under ``root`` (scale 1, each of ``pieces``), as the JSON
    table :data:`workbench.collision.geometry.SHIPPED_FITS` holds: ``{"fits": [{"path"
    (relative to root), "sha1", "scale", "pieces", "version", "capsules" [[a, b, r]],
    "over", "single"}]}``. Written with
    ``json.dump(shipped_fits(root), open(root / "capsule_fits.json", "w"))``."""
    import hashlib
    from pathlib import Path

    import coal
    out = []
    for f in sorted(Path(root).rglob("*.stl")):
        mesh = coal.MeshLoader().load(str(f), np.ones(3))
        V, F = mesh_arrays(mesh)
        for k in pieces:
            ft = fit_capsules(V, F, max_pieces=k)
            out.append({"path": str(f.relative_to(root)),
                        "sha1": hashlib.sha1(f.read_bytes()).hexdigest(),
                        "scale": [1.0, 1.0, 1.0], "pieces": int(k), "version": FIT_VERSION,
                        "capsules": [[np.asarray(a).tolist(), np.asarray(b).tolist(), float(r)]
                                     for a, b, r in ft.capsules],
                        "over": float(ft.over), "single": float(ft.single)})
    return {"fits": out}


__all__ = ["FIT_TOL", "Fit", "MAX_PIECES", "best_capsule", "capsule_along", "capsule_surface",
           "fit_capsules", "mesh_arrays", "shipped_fits", "min_circle", "over_estimate",
           "point_triangle_distance"]
