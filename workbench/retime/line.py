"""Jerk-limited retiming of a straight joint-space line: one axis, solved exactly by ruckig.

On a path p(s) = p0 + d (s − s0) (p' = d constant, p'' = p''' = 0, e.g. the spline through
start and goal alone) every joint moves as q_j = p0_j + d_j s, so

    |q̇_j| = |d_j| ṡ,   |q̈_j| = |d_j| s̈,   |q⃛_j| = |d_j| s⃛

and the per-joint limits v_j, a_j, j_j (margin applied) are the limits of one axis s:

    ṡ ≤ min_j v_j / |d_j|,   |s̈| ≤ min_j a_j / |d_j|,   |s⃛| ≤ min_j j_j / |d_j|.

The time-optimal motion of that axis from (s0, ṡ_start, s̈ = 0) to (s1, ṡ_end, s̈ = 0) is
the one ruckig computes (a few µs, at most seven phases of constant jerk; the same as
ruckig's phase-synchronised multi-joint answer on the line).  It is exact in continuous
time: no grid, no rows, so it is the duration the path-following OCP approximates, and
rest-to-rest it starts and ends with s̈ = 0 and |s⃛| ≤ the jerk limit everywhere.  Limits
ruckig does not know (torque rows, forces on the tool) are checked on the grid after the
solve; the caller solves the OCP where they are exceeded (:func:`solve_line`).
"""
from __future__ import annotations

import numpy as np

#: p' may vary by this much (relative to max |p'|) and p'' be this small (× the path's
#: length over max |p'|) for the path to count as a straight line
LINE_RTOL = 1e-9


def line_direction(path, s: np.ndarray) -> np.ndarray | None:
    """d (nq,) when p(s) = p0 + d (s − s0) on the grid s (N+1,) and between its points (p''
    and p''' vanish there, checked at the grid and the interval midpoints), else None."""
    s = np.asarray(s, float)
    pts = np.sort(np.concatenate([s, 0.5 * (s[:-1] + s[1:])]))
    _, dp, ddp = path.derivs(pts)
    d = dp[:, :1]
    scale = float(np.max(np.abs(d)))
    if scale <= 0:
        return None
    length = float(s[-1] - s[0])
    if (np.max(np.abs(dp - d)) > LINE_RTOL * scale
            or np.max(np.abs(ddp)) * length > LINE_RTOL * scale):
        return None
    if np.max(np.abs(path.third(pts))) * length ** 2 > LINE_RTOL * scale:
        return None
    return d[:, 0].copy()


def axis_limits(d: np.ndarray, limits, which, margin: float) -> tuple[float, float, float]:
    """(ṡ, s̈, s⃛) limits of the line p0 + d s from the joint limits named in ``which``
    (margin × limit; an unnamed or infinite one bounds nothing: inf)."""
    move = np.abs(d) > 0
    out = []
    for name, lim in (("dq", limits.dq_max), ("ddq", limits.ddq_max), ("dddq", limits.dddq_max)):
        if name not in which:
            out.append(np.inf)
            continue
        L = margin * np.asarray(lim, float)
        out.append(float(np.min(L[move] / np.abs(d[move]), initial=np.inf)))
    return out[0], out[1], out[2]


class JerkSegmentsLaw:
    """A time law of phases of constant path jerk: s(t) with s⃛ = j_k on [t_k, t_{k+1}).

    ``t`` (K+1,) phase boundaries from 0; ``p``, ``v``, ``a`` (K+1,) s, ṡ, s̈ at them; ``j``
    (K,).  On the grid ``s`` (N+1,) it offers what the stage reads from a :class:`TimeLaw`:
    ``t_grid`` (the times the motion passes the grid points), ``x`` = ṡ², ``u`` = s̈ there
    (N+1,), ``duration`` and :meth:`eval`.
    """

    kind = "jerk_segments"

    def __init__(self, s_grid, t, p, v, a, j):
        self.s = np.asarray(s_grid, float)
        self._t, self._p, self._v, self._a = (np.asarray(x, float) for x in (t, p, v, a))
        self._j = np.asarray(j, float)
        self.t_grid = self._times_at(self.s)
        _, sd, sdd, _ = self.eval(self.t_grid)
        self.x, self.u = sd ** 2, sdd

    @property
    def duration(self) -> float:
        return float(self._t[-1])

    @property
    def sd(self) -> np.ndarray:
        return np.sqrt(self.x)

    def eval(self, t):
        """(s, ṡ, s̈, s⃛) at the times t (n,), clipped to [0, duration]."""
        t = np.clip(np.asarray(t, float), 0.0, self._t[-1])
        k = np.clip(np.searchsorted(self._t, t, side="right") - 1, 0, self._j.size - 1)
        h = t - self._t[k]
        jk, ak, vk = self._j[k], self._a[k], self._v[k]
        s = self._p[k] + h * (vk + h * (ak / 2 + h * jk / 6))
        sd = np.maximum(vk + h * (ak + h * jk / 2), 0.0)
        return s, sd, ak + h * jk, jk.copy()

    def _times_at(self, s_q):
        """t where s(t) = s_q (s nondecreasing): bisection on the phases, to 1e-14 of T."""
        s_q = np.asarray(s_q, float)
        lo, hi = np.zeros(s_q.size), np.full(s_q.size, self._t[-1])
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            below = self.eval(mid)[0] < s_q
            lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
        out = 0.5 * (lo + hi)
        out[0], out[-1] = 0.0, self._t[-1]
        return out


def solve_line(d, s, sd_start: float, sd_end: float, vmax: float, amax: float,
               jmax: float):
    """The time-optimal jerk-limited motion along the line (see the module docstring), as a
    :class:`JerkSegmentsLaw` on the grid s, or (None, why) when ruckig is not installed or
    has no answer.  Returns (law | None, stats dict)."""
    try:
        from ruckig import InputParameter, Result, Ruckig, Trajectory
    except ImportError:
        return None, {"line": "ruckig not installed"}
    big = 1e12                      # ruckig needs finite limits: an unlimited one as huge
    inp = InputParameter(1)
    inp.current_position, inp.target_position = [float(s[0])], [float(s[-1])]
    inp.current_velocity, inp.target_velocity = [float(sd_start)], [float(sd_end)]
    inp.current_acceleration, inp.target_acceleration = [0.0], [0.0]
    inp.max_velocity = [min(vmax, big)]
    inp.max_acceleration = [min(amax, big)]
    inp.max_jerk = [min(jmax, big)]
    traj = Trajectory(1)
    res = Ruckig(1).calculate(inp, traj)
    if res not in (Result.Working, Result.Finished):
        return None, {"line": f"ruckig: {res}"}
    prof = traj.profiles[0][0]
    if prof.brake.duration > 0 or getattr(prof, "accel", prof.brake).duration > 0:
        return None, {"line": "ruckig needs a braking pre-phase (start outside the limits)"}
    t = np.concatenate([[0.0], np.cumsum(prof.t)])
    law = JerkSegmentsLaw(s, t, prof.p, prof.v, prof.a, prof.j)
    return law, {"line": "straight line: ruckig (one axis)", "axis_limits":
                 [float(vmax), float(amax), float(jmax)]}
