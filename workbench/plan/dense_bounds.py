"""Limits between the knots: find where the scheme's own interpolant leaves them, and hold
them there.

The NLP bounds q, q̇, q̈ and τ at its points only; between the points the interpolant
(Hermite–Simpson: q and q̇ cubic, q̈ and τ quadratic) can overshoot, far when a light joint
is almost free in the objective and its q̈ chatters from point to point.  After a solve,
:func:`dense_check` samples every interval finely (and locates each maximum between the
samples), for

  q        the position curve                  against [q_lower, q_upper]
  dq       the q̇ curve                          against ±dq_max
  dq_of_q  d/dt of the position curve (the path slope the retimer reads)  against ±dq_max
  ddq      the q̈ curve                          against ±ddq_max (where finite)
  tau      the τ curve                          against ±tau_max

and :func:`hold_bounds` (called by :func:`~.solve.plan`) re-solves with rows that hold
each offending interval, and the one either side of it, for that quantity and joint,
warm-started from the plan: a first pass when an excess is beyond :data:`BOUND_TOL`,
cutting every one above :data:`CUT_TOL`, then others while one is beyond
:data:`REPASS_TOL`, at most :data:`BOUND_PASSES`. Rows accumulate over the passes.

The rows are the curve's Bernstein coefficients (:func:`hull_degree`, :func:`row_coefficients`)
on the three thirds of the interval: linear in the interval's point values, and a
polynomial lies within the hull of its Bernstein coefficients, so with them inside the
limits the whole interval is, wherever its maximum moves (8 rows for Hermite–Simpson's
cubics). The rows were first the interpolant's value at the worst point and at 4 points of
each interval, an exchange method: each pass cut where the last one's maximum had moved to,
and 3-5 passes were the rule, most of the real-arms corpus' plan time (UR10 at N = 40: 150
of 269 iterations, SO-101: 685 of 754). With the hull rows the corpus plans in 1-3 passes
(UR10 183 iterations, SO-101 210) and holds the limits exactly where the rows are; the
objectives are up to 0.2 % higher (the point rows let 1e-4 of excess stand between them,
where the optimum rides a limit). A scheme whose curves have no Bernstein form of degree
≤ 6 falls back to the point rows.
Schemes whose interpolant is not linear in the point values (multiple shooting, which
integrates the model between the knots) split the offending intervals instead. Implicit
multiple shooting holds q and q̇ at its substep ends from the first solve on (they are
lifted variables: :meth:`~.nlp.TranscribedNLP._substep_bounds`), so that what is left
between them is small (``arm3_min_time``, N = 20: 2 % over q̇'s limit where it was 98 %).

A pass starts from the previous plan's primal values (its points, sampled onto the same
mesh), not from its multipliers: Ipopt's warm start with them (``warm_start_init_point``,
the previous pass's λ_x and λ_g with zeros for the new rows, bound pushes 1e-9) took more
iterations than the primal start on 4 of the 5 passes measured: the two-link swing-up
against q̇ ≤ 2.5, N = 10: 20 (primal) vs 47 (μ_init 1e-4) / 70 (1e-6); N = 30: 30 vs
39 / 54, then 31 vs 36 / 33; arm3_min_time (HS, N = 20): 36 vs 41 / 25; and with μ_init
0.1 / 0.01 on the two-link: 20 vs 27 / 27, 30 vs 36 / 39, 31 vs 52 / 46. The rows a pass
adds are violated at that start, so the barrier has to move away from the old active set.

Tolerance: :data:`BOUND_TOL` = 1e-3 of the limit (of the joint's range for q).  That is the
retimer's own position tolerance (``Q_OVERSHOOT_TOL``) and a tenth of the pipeline's dense
retime check, so a plan within it cannot trip either; below it the excess is of the order of
the scheme's interpolation error, and chasing it would change plans that are fine.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import casadi as ca
import numpy as np

from .layout import Block
from .transcriptions import Interp

if TYPE_CHECKING:
    from .nlp import TranscribedNLP
    from .ocp import OCP
    from .result import Plan

BOUND_TOL = 1e-3           # relative to the limit (to the range for q): passes or none
CUT_TOL = 1e-5             # once passes run, every excess above this gets its row
REPASS_TOL = 1e-4          # ... and another pass runs while one is above this
BOUND_PASSES = 5           # re-solves at most
SAMPLES = 48               # per interval, before each maximum is located between samples
KINDS = ("q", "dq", "dq_of_q", "ddq", "tau")
_LABEL = {"q": "q", "dq": "dq", "dq_of_q": "dq (slope of q)", "ddq": "ddq", "tau": "tau"}
_NODE_GAP = 1e-3           # a row this close to a point's own bounded variable is left out


class DenseRow(NamedTuple):
    """One constraint row on the interpolant's ``kind`` of joint ``index`` in ``interval``:
    its value at local time ``s`` (``hull`` 0), or a hull row (``hull`` ≥ 1,
    :func:`row_coefficients`; ``s`` only says where, for reading): a coefficient of the
    interval's curve in the Bernstein basis of degree :func:`hull_degree` on one of
    :data:`HULL_PIECES` pieces. A polynomial lies between the least and the largest of its
    Bernstein coefficients, and the outer ones are its values at the pieces' ends: all of
    them within the limits hold the whole interval within them, wherever its maximum
    moves."""

    kind: str
    index: int
    interval: int
    s: float
    hull: int = 0


@dataclass
class DenseViolation:
    kind: str
    index: int
    interval: int
    s: float
    t: float
    side: str
    excess: float               # beyond the limit, in the quantity's unit
    relative: float             # excess / scale (the limit; the range for q)

    def describe(self) -> str:
        return (f"{_LABEL[self.kind]}[{self.index}] {self.side} between knots at "
                f"t={self.t:.4g} s (by {self.excess:.3g}, {100 * self.relative:.2g} % of its limit)")


# ---------------------------------------------------------------------------------------
def _limits(ocp: "OCP"):
    """kind -> (lower (n,), upper (n,), scale (n,))."""
    lim = ocp.limits
    lo, hi = np.asarray(lim.q_lower, float), np.asarray(lim.q_upper, float)
    with np.errstate(invalid="ignore"):
        rng = hi - lo
    qscale = np.where(np.isfinite(rng) & (rng > 0), rng, np.maximum(1.0, np.nan_to_num(
        np.maximum(np.abs(lo), np.abs(hi)), nan=1.0, posinf=1.0)))

    def sym(v):
        v = np.asarray(v, float)
        return -v, v, np.where(np.isfinite(v) & (v > 0), v, 1.0)

    return {"q": (lo, hi, qscale), "dq": sym(lim.dq_max), "dq_of_q": sym(lim.dq_max),
            "ddq": sym(lim.ddq_max), "tau": sym(lim.tau_max)}


def _sample(dense, s: np.ndarray) -> dict:
    """kind -> (n, N, S) the interpolant at local times s of every interval."""
    tk, m, nq = dense.tk, dense.m, dense.nq
    N, S = tk.size - 1, s.size
    if hasattr(dense, "on_grid"):
        it = dense.on_grid(s, exact=True)     # kept on the interpolant for its next caller
        x, xd, u = it.x, it.xdot, it.u
    elif dense.scheme.vectorized_interpolant:
        sch = dense.scheme
        k = np.repeat(np.arange(N), S)
        ss = np.tile(s, N)
        h = np.diff(tk)[k]
        cols = k[None, :] * m + np.arange(m + 1)[:, None]
        it = sch.interpolate_many(ss, h, dense.X[:, cols], dense.F[:, cols], dense.U[:, cols])
        x, xd, u = it.x, it.xdot, it.u
    else:
        parts = [dense.interval(k, s) for k in range(N)]
        x = np.hstack([p.x for p in parts])
        xd = np.hstack([p.xdot for p in parts])
        u = np.hstack([p.u for p in parts])

    def r(a):
        return a.reshape(a.shape[0], N, S)

    return {"q": r(x[:nq]), "dq": r(x[nq:]), "dq_of_q": r(xd[:nq]), "ddq": r(xd[nq:]),
            "tau": r(u)}


def dense_check(dense, ocp: "OCP", tol: float = BOUND_TOL, samples: int = SAMPLES,
                T: float | None = None) -> list[DenseViolation]:
    """Every (quantity, joint, interval, side) whose interpolant leaves its limits by more
    than ``tol`` × the limit's scale, at its worst point, worst first. ``tol=0``: all.

    The candidates (every excess above min(tol, 0), located between the samples) are found
    once per interpolant and kept on it: the calls with other tolerances only filter them."""
    dense = getattr(dense, "dense", dense)          # a plan's _WithForce wraps it
    base = min(float(tol), 0.0)
    cache = dense.__dict__.setdefault("_dense_check_cache", {}) if hasattr(dense, "__dict__") else {}
    key = (int(samples), base, id(ocp))
    hit = cache.get(key)
    if hit is None or hit[0] is not ocp:
        hit = cache[key] = (ocp, _candidates(dense, ocp, base, int(samples)))
    found = [v for v, worst, scale in hit[1] if worst > tol * scale * 0.5 and v.relative > tol]
    found.sort(key=lambda v: -v.relative)
    return found


def _candidates(dense, ocp: "OCP", tol: float, samples: int) -> list:
    """(violation, its worst sample's excess, scale) for every (quantity, joint, interval,
    side) whose worst sample exceeds ``tol`` × scale / 2, in the order of the kinds."""
    tk = dense.tk
    s = np.linspace(0.0, 1.0, samples + 1)
    lims = _limits(ocp)
    if _clear(dense, s, lims, tol):
        return []
    vals = _sample(dense, s)
    found = []
    ds_step = s[1] - s[0]
    for kind in KINDS:
        lo, hi, scale = lims[kind]
        v = vals[kind]
        if not v.size:
            continue
        for side, sign, bound in (("upper", 1.0, hi), ("lower", -1.0, lo)):
            fin = np.isfinite(bound)
            if not np.any(fin):
                continue
            ex = sign * (v - bound[:, None, None])              # (n, N, S+1)
            ex[~fin] = -np.inf
            j = np.argmax(ex, axis=2)                           # (n, N)
            worst = np.take_along_axis(ex, j[..., None], axis=2)[..., 0]
            ii, kk = np.nonzero(worst > tol * scale[:, None] * 0.5)
            if not ii.size:
                continue
            jj = j[ii, kk]
            w = worst[ii, kk]
            s_best, e_best = s[jj].copy(), w.copy()
            # locate the max between samples (a parabola through the three around it)
            inner = (jj > 0) & (jj < samples)
            if np.any(inner):
                sel = np.flatnonzero(inner)
                i_, k_, j_ = ii[sel], kk[sel], jj[sel]
                y0, y1, y2 = ex[i_, k_, j_ - 1], ex[i_, k_, j_], ex[i_, k_, j_ + 1]
                den = y0 - 2 * y1 + y2
                ok = den < 0
                if np.any(ok):
                    sel, i_, k_, j_ = sel[ok], i_[ok], k_[ok], j_[ok]
                    d = 0.5 * (y0[ok] - y2[ok]) / den[ok]
                    s_new = np.clip(s[j_] + d * ds_step, s[j_ - 1], s[j_ + 1])
                    e_new = sign * (_at_many(dense, kind, i_, k_, s_new) - bound[i_])
                    better = e_new > e_best[sel]
                    s_best[sel[better]] = s_new[better]
                    e_best[sel[better]] = e_new[better]
            rel = e_best / scale[ii]
            keep = rel > tol
            h = tk[kk + 1] - tk[kk]
            t = tk[kk] + s_best * h
            for n in np.flatnonzero(keep):
                i, k = int(ii[n]), int(kk[n])
                found.append((DenseViolation(kind, i, k, float(s_best[n]), float(t[n]), side,
                                             float(e_best[n]), float(rel[n])),
                              float(w[n]), float(scale[i])))
    return found


#: the screen's margin, relative to the larger of a limit's scale and its value: far above
#: the rounding by which the fast samples differ from the scheme's own formula
_SCREEN_MARGIN = 1e-10


def _clear(dense, s, lims, tol: float) -> bool:
    """True when every sample of the interpolant (its fixed-weight form, ``on_grid``) is
    inside every limit by a margin: then the exact samples find no candidate either, and
    are not computed. False (look exactly) otherwise or where there is no such form."""
    if not hasattr(dense, "on_grid") or dense.tk.size < 2:
        return False
    from .interpolant import grid_coefficients
    if grid_coefficients(dense.scheme, s) is None:
        return False
    it = dense.on_grid(s)
    nq = dense.nq
    vals = {"q": it.x[:nq], "dq": it.x[nq:], "dq_of_q": it.xdot[:nq], "ddq": it.xdot[nq:],
            "tau": it.u}
    for kind in KINDS:
        lo, hi, scale = lims[kind]
        v = vals[kind]
        if not v.size:
            continue
        for sign, bound in ((1.0, hi), (-1.0, lo)):
            fin = np.isfinite(bound)
            if not np.any(fin):
                continue
            b, sc = bound[fin], scale[fin]
            ex = np.max(sign * (v[fin] - b[:, None]), axis=1)          # (n,)
            margin = _SCREEN_MARGIN * np.maximum(sc, np.abs(b))
            if np.any(ex > tol * sc * 0.5 - margin) or not np.all(np.isfinite(ex)):
                return False
    return True


def _at_many(dense, kind, i, k, s) -> np.ndarray:
    """The interpolant's ``kind`` of joint i[j] at local time s[j] of interval k[j]."""
    nq = dense.nq
    if getattr(dense, "_substep_nodes", None) is not None:
        it = dense.sample(k, s)               # multiple shooting: the integrated nodes, kept
    else:                                     # one point each, as the scheme gives it
        parts = [dense.interval(int(kk), np.array([ss])) for kk, ss in zip(k, s)]
        it = Interp(*(np.hstack([getattr(p, a) for p in parts]) for a in ("x", "xdot", "u")))
    cols = np.arange(len(s))
    if kind == "q":
        return it.x[i, cols]
    if kind == "dq":
        return it.x[nq + i, cols]
    if kind == "dq_of_q":
        return it.xdot[i, cols]
    if kind == "ddq":
        return it.xdot[nq + i, cols]
    return it.u[i, cols]


def _at(dense, kind, i, k, s):
    it = dense.interval(int(k), np.array([s]))
    nq = dense.nq
    if kind == "q":
        return it.x[i, 0]
    if kind == "dq":
        return it.x[nq + i, 0]
    if kind == "dq_of_q":
        return it.xdot[i, 0]
    if kind == "ddq":
        return it.xdot[nq + i, 0]
    return it.u[i, 0]


def max_dense_violation(dense, ocp: "OCP") -> float:
    """The largest relative excess of :func:`dense_check` (0 when none)."""
    v = dense_check(dense, ocp, tol=0.0)
    return v[0].relative if v else 0.0


# ---------------------------------------------------------------------------------------
def interpolant_coefficients(scheme, s: float):
    """(a, b, c, d, e), each (m+1,), such that on an interval of length h with point values
    X, F (states, derivatives) and U (τ):  x(s) = X a + h F b,  ẋ(s) = X c / h + F d,
    u(s) = U e;  None when the scheme's interpolant is not of that form (multiple
    shooting integrates the model)."""
    cache = scheme.__dict__.setdefault("_dense_coefficients", {})
    key = float(s)
    if key not in cache:
        cache[key] = _coefficients(scheme, key)
    return cache[key]


def _coefficients(scheme, s: float):
    m = scheme.m
    I = np.eye(m + 1)
    Z = np.zeros((1, m + 1))
    E = np.zeros((0, m + 1))
    sv = np.array([float(s)])

    def ev(h, X, F, U):
        it = scheme.interpolate(sv, h, X, F, U, E, None)
        return float(it.x[0, 0]), float(it.xdot[0, 0]), float(it.u[0, 0])

    try:
        a, c, b, d, e = (np.zeros(m + 1) for _ in range(5))
        for r in range(m + 1):
            a[r], c[r], _ = ev(1.0, I[r:r + 1], Z, Z)
            b[r], d[r], _ = ev(1.0, Z, I[r:r + 1], Z)
            _, _, e[r] = ev(1.0, Z, Z, I[r:r + 1])
        rng = np.random.default_rng(0)
        X, F, U = (rng.standard_normal((1, m + 1)) for _ in range(3))
        for h in (0.37, 2.5):
            x, xd, u = ev(h, X, F, U)
            want = (X[0] @ a + h * F[0] @ b, X[0] @ c / h + F[0] @ d, U[0] @ e)
            if not np.allclose((x, xd, u), want, rtol=1e-9, atol=1e-9):
                return None
    except (TypeError, ValueError, AttributeError, IndexError):
        return None
    return a, b, c, d, e


def supports_rows(scheme) -> bool:
    return interpolant_coefficients(scheme, 0.3) is not None


HULL_DEGREES = (2, 3, 4, 5, 6)   # tried in turn: the least that represents the interpolant


def hull_degree(scheme) -> int:
    """The least Bernstein degree n that represents every curve of the scheme's interpolant
    exactly (its coefficients are polynomials in s of degree ≤ n; Hermite–Simpson: 3), or
    0 when none of :data:`HULL_DEGREES` does (or the interpolant takes no rows)."""
    cache = scheme.__dict__.setdefault("_hull", {})
    if "degree" not in cache:
        cache["degree"] = 0
        if supports_rows(scheme):
            for n in HULL_DEGREES:
                B = _bernstein_on(scheme, n, 0.0, 1.0)
                if all(np.allclose(_bernstein_basis(n, st) @ B[c],
                                   interpolant_coefficients(scheme, st)[c], rtol=1e-9,
                                   atol=1e-9)
                       for st in (0.137, 0.61, 0.93) for c in range(5)):
                    cache["degree"] = n
                    break
    return cache["degree"]


def _bernstein_basis(n: int, s) -> np.ndarray:
    """The degree-n Bernstein polynomials at s: (len(s), n+1), or (n+1,) for a scalar s."""
    s = np.asarray(s, float)
    k = np.arange(n + 1)
    comb = np.array([math.comb(n, i) for i in k], float)
    return comb * s[..., None] ** k * (1.0 - s[..., None]) ** (n - k)


def _bernstein_on(scheme, n: int, lo: float, hi: float) -> list[np.ndarray]:
    """The degree-n Bernstein coefficients of the interpolant's curves on [lo, hi], per
    coefficient kind c of :func:`interpolant_coefficients` ((n+1, m+1) each): a fixed
    combination of the curves' values at lo + (hi − lo) i / n."""
    W = np.linalg.inv(_bernstein_basis(n, np.arange(n + 1) / n))
    nodes = [interpolant_coefficients(scheme, lo + (hi - lo) * i / n) for i in range(n + 1)]
    return [W @ np.array([np.asarray(nd[c], float) for nd in nodes]) for c in range(5)]


# the hull is taken on each third of the interval (its Bernstein coefficients on each, and
# the values between them): 8 rows for Hermite–Simpson's cubics, 9× closer to the curve
# than the whole interval's 2. Measured on the real-arms corpus (N = 40): SO-101's
# objective 0.036612 with one piece, 0.036448 with two, 0.036446 with three (the passes'
# point rows had left 1e-4 of excess between them: 0.036381); with two pieces the xArm7's
# retimed torque left its margin by 0.58 % between the retimer's grid points, with three
# by 0.09 %
HULL_PIECES = 3


def row_coefficients(scheme, row: DenseRow):
    """(a, b, c, d, e) of :func:`interpolant_coefficients` for one row: at ``row.s``, or the
    hull row ``row.hull`` = p n + j: the j-th Bernstein coefficient (degree n =
    :func:`hull_degree`) of the curve on piece p of :data:`HULL_PIECES` (j = 0: its value
    at the piece's start)."""
    if not row.hull:
        return interpolant_coefficients(scheme, row.s)
    cache = scheme.__dict__.setdefault("_hull", {})
    key = ("row", int(row.hull), HULL_PIECES)
    if key not in cache:
        n, P = hull_degree(scheme), HULL_PIECES
        p, j = divmod(int(row.hull), n)
        B = _bernstein_on(scheme, n, p / P, (p + 1) / P)
        cache[key] = tuple(B[c][j] for c in range(5))
    return cache[key]


def dense_row_blocks(nlp: "TranscribedNLP", Xi, Fi, TAUi, h, rows: list[DenseRow]) -> list[Block]:
    """One :class:`Block` per (quantity, joint): the interpolant's value at each row's
    point, between the limits (q's backed off like the knots': :func:`.nlp.q_backoff`); per
    interval (its rows read that interval's points only)."""
    from .nlp import q_backoff

    ocp, nq, m = nlp.ocp, nlp.nq, nlp.m
    lims = _limits(ocp)
    q_back = q_backoff(ocp.limits, ocp.task)        # the knots' back-off from q's limits
    groups: dict[tuple[str, int], list[DenseRow]] = {}
    for r in rows:
        groups.setdefault((r.kind, r.index), []).append(r)
    N = nlp.N
    idx = np.repeat(np.arange(N), m + 1)
    hrep = h[:, list(idx)] if N else h                 # (1, N (m+1)) each point's interval h
    ncol = N * (m + 1)
    out = []
    for (kind, i), rs in groups.items():
        n = len(rs)
        coef = {c: np.zeros((ncol, n)) for c in "abcde"}
        for j, r in enumerate(rs):
            co = row_coefficients(nlp.scheme, r)
            if co is None:
                raise ValueError(f"{nlp.scheme.name}: its interpolant takes no dense rows")
            sl = slice(r.interval * (m + 1), r.interval * (m + 1) + m + 1)
            for c, v in zip("abcde", co):
                coef[c][sl, j] = v

        def mul(row, c):
            return ca.mtimes(row, _sparse(coef[c]))

        if kind == "tau":
            expr = mul(TAUi[i, :], "e")
        else:
            row = i if kind in ("q", "dq_of_q") else nq + i
            Xr, Fr = Xi[row, :], Fi[row, :]
            if kind in ("q", "dq"):
                expr = mul(Xr, "a")
                if np.any(coef["b"]):
                    expr = expr + mul(Fr * hrep, "b")
            else:
                expr = mul(Fr, "d")
                if np.any(coef["c"]):
                    expr = expr + mul(Xr / hrep, "c")
        lo, hi, _ = lims[kind]
        if kind == "q":
            lo, hi = lo + q_back, hi - q_back
        b = Block(f"dense_{kind}{i}", expr, np.full((1, n), lo[i]), np.full((1, n), hi[i]),
                  [f"{_LABEL[kind]}[{i}] between knots"],
                  np.array([r.interval for r in rs]), "path", per_interval=True)
        b.dense = list(rs)
        out.append(b)
    return out


def _sparse(A: np.ndarray) -> ca.DM:
    c, r = np.nonzero(A.T)                 # column-major: the order CasADi stores
    return ca.DM(ca.Sparsity.triplet(A.shape[0], A.shape[1], r.tolist(), c.tolist()),
                 A[r, c].tolist())


GRID = 4                   # rows per offending interval besides its worst point
SPREAD = 1                 # ... and in this many intervals either side of it


def rows_for(viol: list[DenseViolation], scheme, N: int, grid: int = GRID,
             spread: int = SPREAD) -> list[DenseRow]:
    """Rows for one pass, for each violation's quantity and joint, in its interval and the
    ``spread`` intervals either side (the maximum moves when it is cut off): where the
    scheme's curves have a Bernstein form (:func:`hull_degree`), its inner coefficients,
    which hold each of those intervals within the limits whole; else the interpolant at
    the worst point and at ``grid`` points spread over each interval, none that only
    repeats a point's own bounded variable (Hermite–Simpson's q̇ slope at a knot is q̇
    there; Radau's is not)."""
    out: dict[DenseRow, None] = {}
    n = hull_degree(scheme)
    if n:
        for v in viol:
            for k in range(max(0, v.interval - spread), min(N, v.interval + spread + 1)):
                for j in range(1, HULL_PIECES * n):
                    out[DenseRow(v.kind, v.index, k, j / (HULL_PIECES * n), j)] = None
                # the outer coefficients are the curve's values at the interval's ends:
                # bounded variables where they are a point's own (Hermite–Simpson), else
                # rows too (Radau's slope of q at the interval's start is no variable)
                for se in (0.0, 1.0):
                    if not _redundant(scheme, v.kind, se):
                        out[DenseRow(v.kind, v.index, k, se)] = None
        return list(out)
    sg = (np.arange(grid) + 0.5) / grid if grid else np.zeros(0)

    def add(kind, i, k, s):
        if 0 <= k < N and not _redundant(scheme, kind, s):
            out[DenseRow(kind, i, k, float(s))] = None

    for v in viol:
        add(v.kind, v.index, v.interval, v.s)
        for k in range(max(0, v.interval - spread), min(N, v.interval + spread + 1)):
            for s in sg:
                add(v.kind, v.index, k, s)
    return list(out)


def _redundant(scheme, kind: str, s: float) -> bool:
    """The row at s would be (nearly) one point's own variable, bounded already."""
    co = interpolant_coefficients(scheme, s)
    if co is None:
        return False
    a, b, c, d, e = co
    main = {"q": a, "dq": a, "dq_of_q": d, "ddq": d, "tau": e}[kind]
    rest = {"q": b, "dq": b, "dq_of_q": c, "ddq": c, "tau": np.zeros(0)}[kind]
    j = int(np.argmax(np.abs(main)))
    off = np.delete(main, j)
    return bool(abs(main[j] - 1.0) < _NODE_GAP and np.all(np.abs(off) < _NODE_GAP)
                and np.all(np.abs(rest) < _NODE_GAP))


def split_mesh(tk: np.ndarray, viol: list[DenseViolation]) -> np.ndarray:
    """The knot times with every offending interval halved."""
    bad = sorted({v.interval for v in viol})
    mids = [(tk[k] + tk[k + 1]) / 2 for k in bad]
    return np.sort(np.concatenate([tk, mids]))


def hold_bounds(result: "Plan", resolve, ocp: "OCP", scheme, max_passes: int = BOUND_PASSES,
                tol: float = BOUND_TOL, cut: float = CUT_TOL) -> "Plan":
    """Re-solve ``result`` until its interpolant holds the limits between the knots (see the
    module docstring). ``resolve(mesh_fractions, rows, warm)`` builds and solves one pass.
    Records ``bound_passes``, ``dense_violation`` (the final largest relative excess) and,
    when some excess is left, names it in ``violations``."""
    viol = bound_violations_of(result, ocp, tol, cut)
    passes, rows, note = 0, [], None
    build_s, solve_s = result.build_s, result.solve_s
    first_iters = int(result.iterations)
    iters = []
    by_rows = supports_rows(scheme) if viol else False     # only when passes run
    while viol and passes < max_passes:
        if by_rows:
            new = new_bound_rows(viol, scheme, result, rows)
            if not new:
                break
            rows = rows + new
            tk = result.mesh
        else:
            big = [v for v in viol if v.relative > tol]
            if not big:
                break
            tk = split_mesh(result.mesh, big)
        mesh = (tk - tk[0]) / (tk[-1] - tk[0])
        nxt = resolve(mesh, rows, result)
        passes += 1
        build_s += nxt.build_s
        solve_s += nxt.solve_s
        iters.append(int(nxt.iterations))
        if not nxt.success:
            note = (f"a bound pass failed ({nxt.status}); the plan is the one before it")
            break
        result = nxt
        # another pass only while something is still beyond the tolerance (it then cuts
        # every excess above ``cut`` again); below it, the excess left is of the order of
        # the scheme's interpolation error (see the module docstring)
        viol = bound_violations_of(result, ocp, REPASS_TOL, cut)
    result.build_s, result.solve_s = build_s, solve_s
    # iterations: the whole work (the first solve's and every pass's), as build_s, solve_s
    result.iterations = first_iters + sum(iters)
    record_bounds(result, ocp, passes, rows, first_iters, iters, note, tol)
    return result


def bound_violations_of(result: "Plan", ocp: "OCP", tol: float = BOUND_TOL,
                        cut: float = CUT_TOL) -> list:
    """The plan's excesses between the knots that need a pass: none when nothing exceeds
    ``tol`` and q nowhere leaves its limits; else every one above ``cut`` (a pass cuts them
    all) and every excess of a position limit. A position limit is held outright: the knots
    and the rows keep :func:`.nlp.q_backoff` inside it, so the retimed and tracked motions,
    which follow the plan a hair off, stay inside the limits themselves."""
    dense = _dense_of(result)
    viol = dense_check(dense, ocp, tol)
    q_out = [v for v in dense_check(dense, ocp, 0.0) if v.kind == "q"]
    if not viol and not q_out:
        return []
    got = dense_check(dense, ocp, cut)
    return got + [v for v in q_out if v not in got]


def new_bound_rows(viol: list, scheme, result: "Plan", have: list) -> list[DenseRow]:
    """The rows for ``viol`` (:func:`rows_for`) not among ``have``."""
    old = set(have)
    return [r for r in rows_for(viol, scheme, result.mesh.size - 1) if r not in old]


def record_bounds(result: "Plan", ocp: "OCP", passes: int, rows: list, first_iters: int,
                  iters: list, note, tol: float = BOUND_TOL) -> None:
    """The bound passes' record on ``result``: ``bound_passes``, ``dense_violation`` and the
    stats; an excess left above ``tol`` named in ``violations``."""
    dense = _dense_of(result)
    viol = [v for v in dense_check(dense, ocp, tol) if v.relative > tol]
    left = dense_check(dense, ocp, 0.0)
    result.stats["first_iterations"] = first_iters
    result.bound_passes = passes
    result.dense_violation = left[0].relative if left else 0.0
    result.stats["bound_passes"] = passes
    result.stats["bound_rows"] = len(rows)
    result.stats["bound_pass_iterations"] = list(iters)
    result.stats["dense_violation"] = result.dense_violation
    if viol:
        result.violations = list(result.violations) + [
            f"limits not held between knots after {passes} bound passes: "
            + "; ".join(v.describe() for v in viol[:3])]
    if note:
        result.violations = list(result.violations) + [note]


def _dense_of(plan: "Plan"):
    d = plan.trajectory.dense
    return getattr(d, "dense", d)           # _WithForce wraps the interpolant


__all__ = ["BOUND_TOL", "BOUND_PASSES", "DenseRow", "DenseViolation", "bound_violations_of",
           "dense_check", "hold_bounds", "new_bound_rows", "record_bounds",
           "interpolant_coefficients", "dense_row_blocks", "max_dense_violation"]
