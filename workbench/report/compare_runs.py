"""The overlay figure of ``workbench compare``: q and τ of each run, with each run's limits.

``runs`` is a list of dicts, one per run: ``label`` (str), ``traj`` (Trajectory or None),
``model`` (Model or None: joint names and units), ``limits`` (Limits or None). Row i shows
joint i of every run that has one (runs of different joint counts: the extra rows show the
longer run alone, and its y label says whose joint it is: runs are tagged A, B, ... in
the legend). Each run's position and τ limits
are dotted lines in that run's colour (drawn once when the runs' limits are equal), so the
τ limits of both runs are on the page, not only the first run's.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..text import safe
from .styling import _joint_name

COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2"]


def _name(run: dict, i: int) -> str:
    return _joint_name(run.get("model"), i)


def _unit(run: dict, i: int) -> str:
    units = getattr(run.get("model"), "coordinate_units", None)
    return units[i] if units is not None and i < len(units) else "rad or m"


def _nq(run: dict) -> int:
    t = run.get("traj")
    return int(t.q.shape[0]) if t is not None else 0


def _limit_values(lim, i: int, which: str) -> tuple:
    if lim is None:
        return ()
    if which == "q":
        lo, up = getattr(lim, "q_lower", None), getattr(lim, "q_upper", None)
        vals = [] if lo is None or i >= len(lo) else [float(lo[i]), float(up[i])]
    else:
        tm = getattr(lim, "tau_max", None)
        vals = [] if tm is None or i >= len(tm) else [-float(tm[i]), float(tm[i])]
    return tuple(v for v in vals if np.isfinite(v))


def compare_runs_plot(runs: list[dict], out_path, title: str | None = None) -> Path:
    """Write the overlay of ``runs`` (see the module docstring) to ``out_path``."""
    runs = [dict(r, tag=chr(ord("A") + k)) for k, r in enumerate(runs)
            if r.get("traj") is not None]
    nq = max((_nq(r) for r in runs), default=1) or 1
    fig = Figure(figsize=(10, 2.4 * nq + 1.2), constrained_layout=True)
    axes = fig.subplots(nq, 2, squeeze=False)
    for k, run in enumerate(runs):
        color = COLORS[k % len(COLORS)]
        traj = run["traj"]
        for i in range(_nq(run)):
            axes[i, 0].plot(traj.t, traj.q[i], color=color,
                            label=f"{run['tag']}: {safe(run['label'])}")
            if traj.tau is not None and i < traj.tau.shape[0]:
                axes[i, 1].plot(traj.t, traj.tau[i], color=color)
    for i in range(nq):
        have = [r for r in runs if i < _nq(r)]
        names = list(dict.fromkeys(_name(r, i) for r in have))
        units = list(dict.fromkeys(_unit(r, i) for r in have))
        if len(names) == 1:
            name = names[0]
        else:
            name = " / ".join(f"{r['tag']}: {_name(r, i)}" for r in have)
        if len(have) < len(runs):
            name += f" ({', '.join(r['tag'] for r in have)} only)"
        u = units[0] if len(units) == 1 else " or ".join(units)
        tu = {"m": "N", "rad": "N·m"}.get(u, "-")
        axes[i, 0].set_ylabel(f"{name}\nq [{u}]", fontsize="small")
        axes[i, 1].set_ylabel(f"τ [{tu}]")
        for col, which in ((0, "q"), (1, "tau")):
            drawn = set()
            for k, run in enumerate(runs):
                if i >= _nq(run):
                    continue
                vals = _limit_values(run.get("limits"), i, which)
                if not vals or vals in drawn:
                    continue
                drawn.add(vals)
                for v in vals:
                    axes[i, col].axhline(v, color=COLORS[k % len(COLORS)], lw=0.9, ls=":")
        for ax in axes[i]:
            ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    axes[0, 0].set_title("joint positions (dotted: each run's limits, in its colour)",
                         fontsize="small")
    axes[0, 1].set_title("actuator torques (dotted: each run's τ limits, in its colour)",
                         fontsize="small")
    fig.suptitle(safe(title) if title else "Runs compared: "
                 + " vs ".join(safe(r["label"]) for r in runs), fontsize="medium")
    if runs:
        axes[0, 0].legend(fontsize=7)
    out_path = Path(out_path)
    fig.savefig(out_path, dpi=90)
    return out_path
