"""The MPC tracker's solve time per tick against its period (the real-time factor)."""
from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from .styling import LIMIT_COLOR, _legend, _title

SOLVE_COLOR = "#2ca02c"
CPU_COLOR = "#7f7f7f"


def _series(traj, key):
    v = traj.extra.get(key)
    return None if v is None else np.asarray(v, float).reshape(-1)


def mpc_timing(trajs: dict, model, *, problem=None, **_) -> Figure | None:
    """The solve time of every MPC tick (``tracked.extra["mpc_solve_us"]``, µs, wall clock;
    the thread's CPU time ``mpc_solve_cpu_us`` beside it) against the tick period
    (``mpc_period_us``): left, the time series over t [s]; right, the histogram, with the
    median and the p99 marked. A tick above the period is one a real controller at that
    rate would have missed. None where the tracked run has no MPC ticks."""
    traj = trajs.get("tracked")
    if traj is None or len(traj) == 0:
        return None
    wall = _series(traj, "mpc_solve_us")
    if wall is None:
        return None
    at = np.isfinite(wall)
    if not at.any():
        return None
    t, w = traj.t[at], wall[at]
    cpu = _series(traj, "mpc_solve_cpu_us")
    cpu = cpu[at] if cpu is not None else None
    per = _series(traj, "mpc_period_us")
    period = float(np.nanmedian(per[at])) if per is not None and np.isfinite(per[at]).any() \
        else float(np.median(np.diff(t)) * 1e6) if t.size > 1 else float("nan")
    w, period = w / 1e3, period / 1e3                      # ms
    cpu = cpu / 1e3 if cpu is not None else None
    med, p99, mx = float(np.median(w)), float(np.percentile(w, 99)), float(w.max())
    late = int(np.sum(w > period)) if np.isfinite(period) else 0
    fig = Figure(figsize=(11.0, 4.2), layout="constrained")
    ax, axh = fig.subplots(1, 2, width_ratios=[2.2, 1])
    dist = getattr(getattr(problem, "track", None), "disturbance", None)
    if dist is not None:
        ax.axvspan(float(dist.start), float(dist.start + dist.duration), color="#9aa5b1",
                   alpha=0.25, lw=0, label="push (track.disturbance)")
    ax.plot(t, w, ".", color=SOLVE_COLOR, ms=3, label="solve (wall clock)", zorder=3)
    if cpu is not None and np.isfinite(cpu).any():
        ax.plot(t, cpu, "_", color=CPU_COLOR, ms=4, alpha=0.8, label="solve (thread CPU)",
                zorder=2)
    top = max(mx, period) if np.isfinite(period) else mx
    if np.isfinite(period):
        ax.axhline(period, color=LIMIT_COLOR, lw=1.0, label=f"tick period {period:.3g} ms")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("solve time per MPC tick [ms]")
    ax.set_ylim(0, top * 1.1)
    ax.grid(True, alpha=0.3)
    axh.hist(w, bins=np.linspace(0.0, top * 1.02, 41), color=SOLVE_COLOR, alpha=0.75)
    for v, ls, name in ((med, "--", "median"), (p99, ":", "p99")):
        axh.axvline(v, color="k", lw=1.0, ls=ls, label=f"{name} {v:.3g} ms")
    if np.isfinite(period):
        axh.axvline(period, color=LIMIT_COLOR, lw=1.0)
    axh.set_xlabel("solve time [ms]")
    axh.set_ylabel("MPC ticks")
    axh.grid(True, alpha=0.3)
    head = f"{w.size} solves, max {mx:.3g} ms"
    if np.isfinite(period):
        head += f"\np99 / period {p99 / period:.2f}, {late} late"
    axh.set_title(head, fontsize="small")
    _title(fig, "MPC solve time per tick against its period", problem)
    _legend(fig, [ax, axh], ncol=5)
    return fig
