"""One function per plot of the report (matplotlib, object-oriented API, Agg only).

Every plot function has the signature ``f(trajs, model, **context) -> Figure | None``:

* ``trajs``: ``{"plan": Trajectory, "retimed": Trajectory, "tracked": Trajectory}`` (any
  subset, any other names too); plots overlay them where a reader compares them.
* ``model``: the :class:`~workbench.models.model.Model` (``nq``, ``nu``, ``joint_names``,
  ``joint_types``, ``limits``, ``fk``; optionally ``link_points``: q -> (dim, n_points)).
* context, all optional: ``problem`` (Problem), ``phase`` (toppra's phase plane: ``s``
  (N+1,), ``K`` (N+1, 2) controllable sets of ṡ², ``mvc`` (N+1,) maximum velocity curve of
  ṡ, ``sd`` (N+1,) chosen ṡ, ``active`` (N+1,) labels like ``"tau[0]"``), ``limits``
  (Limits; default ``model.limits``). Unknown context keys are ignored.

A function returns ``None`` when it has nothing to show (no tool force, no phase plane...);
:data:`WHY_EMPTY` says why, for the report. Figures are ``matplotlib.figure.Figure``
objects not registered with pyplot, so nothing opens a window and nothing needs closing.

The plots are written in :mod:`.joint_plots` (joints, torques, phase, velocity_profile) and
:mod:`.task_plots` (ee_path, tracking, ee_force), on the shared helpers of :mod:`.styling`
and :mod:`.scene` (forward kinematics, obstacles, waypoints, contact); this module gathers
them in :data:`PLOT_FUNCTIONS`.
"""
from __future__ import annotations

from typing import Callable

import numpy as np
from matplotlib.figure import Figure

from ..choices import PLOTS, check_registry
from . import clearance_plot as _clearance_plot
from .joint_plots import joints, optima, phase, torques, velocity_profile  # noqa: F401
from .mpc_plot import mpc_timing  # noqa: F401  drawn when the run tracked with mpc (html.py)
from .scene import draw_scene_2d, draw_scene_3d, points_at, scene_points, tool_positions
from .styling import LIMIT_COLOR, MAX_POINTS, STYLES, WHY_EMPTY, style
from .task_plots import ee_force, ee_path, tracking

__all__ = ["PLOT_FUNCTIONS", "WHY_EMPTY", "STYLES", "LIMIT_COLOR", "MAX_POINTS", "style",
           "joints", "torques", "phase", "velocity_profile", "ee_path", "tracking", "ee_force",
           "compare_plot", "tool_positions", "points_at", "scene_points", "draw_scene_2d",
           "draw_scene_3d", "mpc_timing"]

PLOT_FUNCTIONS: dict[str, Callable[..., Figure | None]] = {
    "joints": joints,
    "torques": torques,
    "phase": phase,
    "ee_path": ee_path,
    "velocity_profile": velocity_profile,
    "tracking": tracking,
    "ee_force": ee_force,
    "clearance": _clearance_plot.clearance,
}
check_registry("report.plots", PLOT_FUNCTIONS, PLOTS)


def compare_plot(trajs: dict, out_path, model=None, limits=None, title=None) -> "Path":
    """Overlay of q and τ of several runs (label -> Trajectory), written to ``out_path``:
    joint names and units from ``model``, the position and torque limits drawn when
    ``limits`` (a Limits) is given."""
    from pathlib import Path

    from matplotlib.figure import Figure

    from .styling import _joint_name, _unit
    trajs = {k: v for k, v in trajs.items() if v is not None}
    nq = max((t.q.shape[0] for t in trajs.values()), default=1)
    fig = Figure(figsize=(10, 2.4 * nq + 1), constrained_layout=True)
    axes = fig.subplots(nq, 2, squeeze=False)
    for label, traj in trajs.items():
        for i in range(traj.q.shape[0]):
            axes[i, 0].plot(traj.t, traj.q[i], label=label)
            if traj.tau is not None and i < traj.tau.shape[0]:
                axes[i, 1].plot(traj.t, traj.tau[i], label=label)
    for i in range(nq):
        name = _joint_name(model, i) if model is not None else f"q[{i}]"
        u = _unit(model, i) if model is not None else "rad or m"
        axes[i, 0].set_ylabel(f"{name}\nq [{u}]")
        axes[i, 1].set_ylabel(f"τ [{'N' if u == 'm' else 'N·m' if u == 'rad' else '-'}]")
        if limits is not None:
            for v in (limits.q_lower[i], limits.q_upper[i]):
                if np.isfinite(v):
                    axes[i, 0].axhline(v, color=LIMIT_COLOR, lw=0.8, ls=":")
            if i < len(limits.tau_max) and np.isfinite(limits.tau_max[i]):
                for v in (-limits.tau_max[i], limits.tau_max[i]):
                    axes[i, 1].axhline(v, color=LIMIT_COLOR, lw=0.8, ls=":")
        for ax in axes[i]:
            ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    axes[0, 0].set_title("joint positions", fontsize="small")
    axes[0, 1].set_title("actuator torques (dotted: limits)", fontsize="small")
    fig.suptitle(title or "Runs compared: " + " vs ".join(trajs), fontsize="medium")
    axes[0, 0].legend(fontsize=7)
    out_path = Path(out_path)
    fig.savefig(out_path, dpi=90)
    return out_path
