"""Where the retime OCP enforces jerk limits, and the path derivatives there.

Along q = p(s) the joint jerk is  q⃛ = p' s⃛ + 3 p'' ṡ s̈ + p''' ṡ³.  The OCP bounds it at both
ends of every grid interval, at fractions of every interval (ṡ grows from 0 near rest, so the
jerk varies inside an interval) and on both sides of every knot of a planned path that falls
inside an interval (its third derivative jumps there).
"""
from __future__ import annotations

import numpy as np

from .path import GeometricPath

#: where inside each grid interval the jerk rows also hold (fractions of the interval)
JERK_FRACTIONS = tuple(np.arange(1, 8) / 8)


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
