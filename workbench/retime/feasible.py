"""Which path speeds each grid point admits, and what to say where none does.

At a grid point every row  −lim ≤ A u + B x + C ≤ lim  of :class:`.constraints.PathConstraints`
with A ≠ 0 bounds u = s̈ on both sides for a given x = ṡ²; the feasible set is the x for
which those u ranges overlap (a 2-variable LP per point, solved at every point at once:
:func:`feasible_sets`).  Its upper end is the maximum velocity curve; an empty set, or an
end speed outside it, is an :class:`InfeasiblePathError` naming the grid point and the limit
(:func:`raise_if_infeasible`).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..errors import InfeasiblePathError
from .constraints import PathConstraints, describe_point


@dataclass
class FeasibleSets:
    """Per grid point, the squared velocities x for which some u satisfies every row.

    ``lo, hi`` (n,): the interval [lo, hi] (the maximum velocity curve is √hi), ``hi_by``
    (n,) names what bounds hi; ``empty`` (n,) bool; ``why`` (n,) names the culprit where empty.
    """

    lo: np.ndarray
    hi: np.ndarray
    hi_by: np.ndarray
    empty: np.ndarray
    why: np.ndarray


def _row_bounds(pc: PathConstraints, sl, tol: float):
    """Per point of ``sl`` and row: u ∈ [gL − h x, gU − h x] (rows with A ≠ 0), the x bounds
    [dnz, upz] of rows with A = 0, and ``badz``: a row with A = B = 0 over its limit."""
    A, B, C = pc.A[sl], pc.B[sl], pc.C[sl]
    L = pc.lim[None, :]
    zero = np.abs(A) <= tol * np.maximum(1.0, np.abs(B))
    Ai = np.where(zero, 1.0, A)
    h = np.where(zero, 0.0, B / Ai)
    sL = np.sign(Ai) * L
    gU = np.where(zero, np.inf, (sL - C) / Ai)
    gL = np.where(zero, -np.inf, (-sL - C) / Ai)
    if not zero.any():              # the common case: every row bounds u
        n, m = A.shape
        return (zero, h, gU, gL, np.full((n, m), np.inf), np.full((n, m), -np.inf),
                np.zeros(n, bool))
    # rows with A = 0:  −lim − C ≤ B x ≤ lim − C
    with np.errstate(divide="ignore", invalid="ignore"):
        Bz = np.where(zero, B, 0.0)
        upz = np.where(zero & (Bz > 0), (L - C) / np.where(Bz > 0, Bz, 1.0),
                       np.where(zero & (Bz < 0), (-L - C) / np.where(Bz < 0, Bz, 1.0), np.inf))
        dnz = np.where(zero & (Bz > 0), (-L - C) / np.where(Bz > 0, Bz, 1.0),
                       np.where(zero & (Bz < 0), (L - C) / np.where(Bz < 0, Bz, 1.0), -np.inf))
    badz = (zero & (Bz == 0) & (np.abs(C) > L)).any(axis=1)
    return zero, h, gU, gL, upz, dnz, badz


def _pairwise(h, gU, gL, tol: float):
    """Exact x range from every pair of rows (p, q): (h_p − h_q) x ≤ gU_p − gL_q.

    Returns hi, lo, the pair index (p·m + q) bounding hi, and ``bad`` (parallel rows whose
    u ranges never meet).  O(m²) a point: the reference for :func:`_active_pair`.
    """
    nb = h.shape[0]
    k = h[:, :, None] - h[:, None, :]                          # (nb, p, q)
    with np.errstate(invalid="ignore"):
        r = gU[:, :, None] - gL[:, None, :]
    kpos, kneg = k > tol, k < -tol
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = r / np.where(kpos | kneg, k, 1.0)
    upf = np.where(kpos, ratio, np.inf).reshape(nb, -1)
    dnf = np.where(kneg, ratio, -np.inf).reshape(nb, -1)
    bad = (~kpos & ~kneg & (r < 0)).reshape(nb, -1).any(axis=1)
    ipair = np.argmin(upf, axis=1)
    return upf[np.arange(nb), ipair], dnf.max(axis=1), ipair, bad


def _active_pair(h, gU, gL, x_hi, x_lo, tol: float, iters: int):
    """The ends of {x : max_p (gL_p − h_p x) ≤ min_q (gU_q − h_q x)} ∩ [x_lo, x_hi].

    φ(x) = min_q U_q(x) − max_p L_p(x) is concave and piecewise linear, and every pair's
    line U_q − L_p lies above it; so stepping from the right (left) end to the root of the
    line of the pair active there never passes the largest (smallest) root and reaches it
    in a few steps (O(m) a step instead of O(m²) for all pairs).  Returns hi, lo, the
    (p, q) of hi's binding pair (−1: hi = x_hi), ``empty`` and ``ok`` (False where the
    steps did not settle: the caller falls back to :func:`_pairwise` there).
    """
    nb, m = h.shape
    hmask_hi = np.where(np.isfinite(gU), h, -np.inf)     # rows with A = 0 bound no u
    hmask_lo = np.where(np.isfinite(gL), h, np.inf)
    empty = np.zeros(nb, bool)
    ok = np.ones(nb, bool)
    bind = np.full((nb, 2), -1)

    def phi(x, idx):
        with np.errstate(invalid="ignore"):
            U = gU[idx] - h[idx] * x[:, None]
            Lw = gL[idx] - h[idx] * x[:, None]
        q = np.argmin(U, axis=1)
        p = np.argmax(Lw, axis=1)
        r = np.arange(idx.size)
        u, lw = U[r, q], Lw[r, p]
        return u - lw, p, q, 1e-9 * np.maximum(1.0, np.maximum(np.abs(u), np.abs(lw)))

    out = []
    for side in (1, -1):           # 1: the largest root, from x_hi; −1: the smallest, from x_lo
        x = (x_hi if side == 1 else x_lo).astype(float).copy()
        # an infinite end: start at the root of the steepest pair (above every root)
        inf = ~np.isfinite(x)
        if np.any(inf):
            i = np.flatnonzero(inf)
            q = np.argmax(hmask_hi[i], axis=1)
            p = np.argmin(hmask_lo[i], axis=1)
            s = h[i, q] - h[i, p]
            with np.errstate(divide="ignore", invalid="ignore"):
                root = (gU[i, q] - gL[i, p]) / s
            x[i] = np.where(s > tol, root, np.inf)
            flat = ~(s > tol)
            if np.any(flat):       # all rows parallel: u ranges meet for all x or for none
                j = i[flat]
                empty[j] |= np.min(gU[j], axis=1) < np.max(gL[j], axis=1)
        act = np.flatnonzero(np.isfinite(x) & ~empty)
        moved = np.zeros(nb, bool)
        for _ in range(iters):
            if act.size == 0:
                break
            f, p, q, ftol = phi(x[act], act)
            done = f >= -ftol
            if side == 1:
                bind[act[done & moved[act]], 0] = p[done & moved[act]]
                bind[act[done & moved[act]], 1] = q[done & moved[act]]
            keep = ~done
            act, p, q, f, ftol = act[keep], p[keep], q[keep], f[keep], ftol[keep]
            s = side * (h[act, q] - h[act, p])          # the line rises towards the root
            # a pair that does not rise towards the other end: no root that way (empty), or
            # a tie at a kink picked the wrong pair; the exact pairwise answer decides
            dead = ~(s > tol)
            ok[act[dead]] = False
            act, p, q, s = act[~dead], p[~dead], q[~dead], s[~dead]
            with np.errstate(divide="ignore", invalid="ignore"):
                xn = (gU[act, q] - gL[act, p]) / (side * s)
            stuck = ~(side * (x[act] - xn) > 0)          # no progress: ties at a kink
            ok[act[stuck]] = False
            act, xn = act[~stuck], xn[~stuck]
            x[act] = xn
            moved[act] = True
        ok[act] = False
        out.append(x)
    hi, lo = out
    empty |= _is_empty(lo, hi)
    return hi, lo, bind, empty, ok


def _start_sets(pc: PathConstraints, tol: float):
    """lo, hi, hi_by from the speed limits and the rows with A = 0 (which bound x alone),
    and the rows' u bounds (zero, h, gU, gL, badz; None without rows)."""
    n = pc.n
    lo = np.zeros(n)
    hi = pc.x_max.astype(float).copy()
    vj = np.argmax(pc.vel, axis=1) if pc.vel.size else np.zeros(n, int)
    hi_by = np.where(np.isfinite(hi), np.array(pc.vel_names, dtype=object)[vj], "").astype(object)
    if pc.m == 0:
        return lo, hi, hi_by, None
    zero, h, gU, gL, upz, dnz, badz = _row_bounds(pc, slice(0, n), tol)
    iz = np.argmin(upz, axis=1)
    hz = upz[np.arange(n), iz]
    by_zero = hz < hi
    hi_by[by_zero] = np.array(pc.names, dtype=object)[iz[by_zero]]
    return (np.maximum(lo, dnz.max(axis=1)), np.minimum(hi, hz), hi_by,
            (zero, h, gU, gL, badz))


def _sets(pc: PathConstraints, lo, hi, hi_by, empty) -> FeasibleSets:
    why = np.full(pc.n, "", dtype=object)
    for j in np.flatnonzero(empty):
        why[j] = _explain_empty(pc, j, lo[j], hi[j], hi_by[j])
    return FeasibleSets(lo, hi, hi_by, empty, why)


def _is_empty(lo, hi):
    return lo > hi * (1 + 1e-9) + 1e-12


def feasible_sets(pc: PathConstraints, tol: float = 1e-12) -> FeasibleSets:
    """Solve the 2-variable LP  max / min x  s.t. rows, 0 ≤ x ≤ x_max  at every point at once.

    Row k, −lim ≤ A u + B x + C ≤ lim with A ≠ 0, bounds u on both sides:
    gL_k − h_k x ≤ u ≤ gU_k − h_k x  (h = B/A, gU|gL = (±sign(A) lim − C)/A).  Some u exists
    iff every pair (p, q) has (h_p − h_q) x ≤ gU_p − gL_q; a row with A = 0 bounds x directly.
    The ends are found by :func:`_active_pair` (a few O(m) steps a point), with the O(m²)
    pairwise solution where those steps do not settle.
    """
    lo, hi, hi_by, rows = _start_sets(pc, tol)
    if rows is None:
        return _sets(pc, lo, hi, hi_by, np.zeros(pc.n, bool))
    zero, h, gU, gL, badz = rows
    if np.all(zero):
        return _sets(pc, lo, hi, hi_by, badz | _is_empty(lo, hi))
    m = pc.m
    pair_names = _pair_names(tuple(pc.names))
    xh, xl, bind, emp, ok = _active_pair(h, gU, gL, hi, lo, tol, iters=4 * m + 4)
    pb = bind[:, 0] >= 0
    hi_by[pb] = pair_names[bind[pb, 0] * m + bind[pb, 1]]
    if not np.all(ok):                      # the exact O(m²) answer where steps stalled
        j = np.flatnonzero(~ok)
        hp, dn, ipair, bad = _pairwise(h[j], gU[j], gL[j], tol)
        xh[j] = np.minimum(hi[j], hp)
        xl[j] = np.maximum(lo[j], dn)
        byp = hp < hi[j]
        hi_by[j[byp]] = pair_names[ipair[byp]]
        emp[j] = bad | _is_empty(xl[j], xh[j])
    return _sets(pc, np.maximum(lo, xl), np.minimum(hi, xh), hi_by, emp | badz)


def feasible_sets_pairwise(pc: PathConstraints, tol: float = 1e-12) -> FeasibleSets:
    """:func:`feasible_sets` by every pair of rows at every point (the O(m²) reference)."""
    lo, hi, hi_by, rows = _start_sets(pc, tol)
    if rows is None:
        return _sets(pc, lo, hi, hi_by, np.zeros(pc.n, bool))
    zero, h, gU, gL, badz = rows
    hp, dn, ipair, bad = _pairwise(h, gU, gL, tol)
    byp = hp < hi
    hi_by[byp] = _pair_names(tuple(pc.names))[ipair[byp]]
    hi, lo = np.minimum(hi, hp), np.maximum(lo, dn)
    return _sets(pc, lo, hi, hi_by, bad | badz | _is_empty(lo, hi))


@lru_cache(maxsize=64)
def _pair_names(names: tuple) -> np.ndarray:
    """'a+b' (sorted; 'a' alone when a = b) for every ordered pair of row names."""
    return np.array(["+".join(sorted({a, b})) for a in names for b in names], dtype=object)


def _explain_empty(pc: PathConstraints, i: int, lo: float, hi: float, hi_by: str) -> str:
    """Why no (u, x) fits at grid point i: a row violated at rest, or conflicting rows."""
    static = np.abs(pc.C[i]) - pc.lim
    if pc.m and np.max(static) > 0:
        k = int(np.argmax(static))
        what = "gravity and the tool force" if pc.f is not None else "gravity"
        return (f"{pc.names[k]} = {pc.C[i, k]:.4g} from {what} alone, beyond its limit "
                f"{pc.lim[k]:.4g} (margin applied), and no speed or acceleration along the path "
                "can offset it there")
    return (f"no path acceleration satisfies every limit for ṡ² in [{lo:.4g}, {hi:.4g}] "
            f"(bounded by {hi_by or 'nothing'})")


def raise_if_infeasible(pc: PathConstraints, fs: FeasibleSets, sd_start: float, sd_end: float,
                        time_label: str) -> None:
    """InfeasiblePathError for the first grid point with no feasible velocity, or for an end
    velocity outside the feasible set there."""
    bad = np.flatnonzero(fs.empty)
    if bad.size:
        i = int(bad[0])
        more = f" ({bad.size} grid points in all)" if bad.size > 1 else ""
        raise InfeasiblePathError(f"path infeasible at {describe_point(pc, i, time_label)}: "
                                  f"{fs.why[i]}{more}")
    for i, sd, name in ((0, sd_start, "start"), (pc.n - 1, sd_end, "goal")):
        x = sd * sd
        if sd == 0.0 and pc.m:
            # at rest at an end the pose is held (before the start, after the goal): u = 0
            over = np.abs(pc.C[i]) - pc.lim
            if np.max(over) > 0:
                k = int(np.argmax(over))
                what = "gravity and the tool force" if pc.f is not None else "gravity"
                raise InfeasiblePathError(
                    f"path infeasible at its {name}, {describe_point(pc, i, time_label)}: "
                    f"holding the {name} pose at rest needs {pc.names[k]} = {pc.C[i, k]:.4g} "
                    f"({what} alone), beyond its limit {pc.lim[k]:.4g} (margin applied)")
        if x > fs.hi[i] * (1 + 1e-6) + 1e-12:
            raise InfeasiblePathError(
                f"path infeasible at its {name}, {describe_point(pc, i, time_label)}: the "
                f"{name} velocity needs ṡ = {sd:.6g} but {fs.hi_by[i] or 'the limits'} allow(s) "
                f"at most ṡ = {np.sqrt(fs.hi[i]):.6g}")
        if x < fs.lo[i] * (1 - 1e-6) - 1e-12:
            raise InfeasiblePathError(
                f"path infeasible at its {name}, {describe_point(pc, i, time_label)}: the "
                f"{name} velocity ṡ = {sd:.6g} is below the slowest feasible ṡ = "
                f"{np.sqrt(fs.lo[i]):.6g}")

