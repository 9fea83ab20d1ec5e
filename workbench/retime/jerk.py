"""Where the retime OCP enforces jerk limits, and the path derivatives there.

Along q = p(s) the joint jerk is  q⃛ = p' s⃛ + 3 p'' ṡ s̈ + p''' ṡ³.  The OCP bounds it at both
ends of every grid interval, at its midpoint (the jerk varies inside an interval) and on both
sides of every knot of a planned path that falls inside an interval (its third derivative
jumps there); the stage's dense check covers the rest.  Near a rest end, where ṡ grows from
0, the end interval is a phase of constant jerk and the grid is graded towards it
(:func:`rest_end_grid`).  (Seven fractions per interval gave the same durations on the Panda
lines and the two-link path, and the same jerk on the dense check, with a solve 1.7-2.7x as
long.)
"""
from __future__ import annotations

import numpy as np

from .path import GeometricPath

#: where inside each grid interval the jerk rows also hold (fractions of the interval)
JERK_FRACTIONS = (0.5,)


def jerk_rows(path: GeometricPath, s: np.ndarray, limit: np.ndarray) -> dict:
    """The jerk rows of :func:`.ocp_method.solve_ocp` on the grid ``s`` (N+1,).

    ``limit`` (nq,): the jerk limits, margin applied.  Returns {"lim": limit, "dp_l", "ddp_l",
    "dddp_l" (nq, N): p', p'', p''' just right of each interval's left end, "..._r" just left
    of its right end, "inner": [(interval index, offset into it, p', p'', p''') for each set
    of points inside the intervals]}.
    """
    eps = 1e-6 * np.diff(s)
    sl, sr = s[:-1] + eps, s[1:] - eps
    pl, pr = path.derivs(sl), path.derivs(sr)
    rows = {"lim": limit, "dp_l": pl[1], "ddp_l": pl[2], "dddp_l": path.third(sl),
            "dp_r": pr[1], "ddp_r": pr[2], "dddp_r": path.third(sr), "inner": []}
    N = s.size - 1
    delta = np.diff(s)
    for frac in JERK_FRACTIONS:
        si = s[:-1] + frac * delta
        pi = path.derivs(si)
        rows["inner"].append((np.arange(N), frac * delta, pi[1], pi[2], path.third(si)))
    knots = getattr(getattr(path, "traj", None), "t", None)
    if knots is None:
        return rows
    kn = np.asarray(knots, float)
    idx = np.clip(np.searchsorted(s, kn, side="right") - 1, 0, N - 1)
    sig = kn - s[idx]
    inside = (sig > 1e-9 * delta[idx]) & (sig < (1 - 1e-9) * delta[idx])
    idx, sig = idx[inside], sig[inside]
    if idx.size:
        for side in (-1.0, 1.0):
            e = side * 1e-7 * delta[idx]
            si = s[idx] + sig + e
            pi = path.derivs(si)
            h = 1e-7 * delta[idx]       # a one-sided third derivative on this side
            p2a = path.derivs(si + side * h)[2]
            p3 = (p2a - pi[2]) / (side * h)
            rows["inner"].append((idx, sig + e, pi[1], pi[2], p3))
    return rows


#: the grid's intervals next to a rest end grow by this factor from the jerk phase's length
REST_GRADING = 2.0


def rest_end_grid(model, path: GeometricPath, s: np.ndarray, which, margin: float,
                  rest: tuple[bool, bool]) -> np.ndarray:
    """The grid ``s`` with points added next to each rest end (``rest``: start, goal) for a
    jerk-limited time law: at s0 + Δ* r^k (k = 0, 1, ..., r = REST_GRADING) while below
    half the first interval, and mirrored at the goal.

    Δ* = a³ / (6 j²) is the path length a jerk-limited start covers while s̈ rises to its
    limit a (j, a: the tightest of the joint jerk and acceleration limits scaled by p' at the
    end, a also from the torque rows held at rest: (lim − |C|) / |A|).  The first interval
    is a phase of constant jerk (:mod:`.ocp_method`); beyond it s̈ is linear in s on each
    interval, which on a uniform grid would stand for the true s̈ ∝ s^(1/3) only coarsely.
    """
    from .constraints import build_constraints
    jl = margin * np.asarray(model.limits.dddq_max, float)
    if not any(rest) or s.size < 3 or not np.any(np.isfinite(jl)):
        return s
    ends = np.array([s[0], s[-1]])
    pc = build_constraints(model, path, ends, which, margin)
    dp = path.velocity(ends)
    add = []
    for e, (is_rest, sign) in enumerate(zip(rest, (1.0, -1.0))):
        if not is_rest:
            continue
        v = np.abs(dp[:, e])
        mv = v > 0
        j = float(np.min(jl[mv] / v[mv], initial=np.inf))
        a = np.inf
        if pc.m:
            A, C = np.abs(pc.A[e]), np.abs(pc.C[e])
            ok = A > 0
            a = float(np.min((pc.lim[ok] - C[ok]) / A[ok], initial=np.inf))
        if not (np.isfinite(a) and np.isfinite(j) and a > 0 and j > 0):
            continue
        first = (s[1] - s[0]) if e == 0 else (s[-1] - s[-2])
        d = a ** 3 / (6 * j ** 2)
        while d < 0.5 * first:
            add.append(ends[e] + sign * d)
            d *= REST_GRADING
    if not add:
        return s
    return np.unique(np.concatenate([s, add]))
