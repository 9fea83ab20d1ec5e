"""The joint-space plots: joints, torques, phase portraits and toppra's velocity profile."""
from __future__ import annotations

import math

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from .styling import (LIMIT_COLOR, _actuator_names, _band, _joint_name, _legend, _limits,
                      _new_figure, _stride, _styled, _title, _unit, mark_check_times, time_axis)


def joints(trajs: dict, model, *, limits=None, problem=None, checks=None, **_) -> Figure | None:
    """q and q̇ of every joint against time [s], one row per joint, the trajectories
    overlaid, the region beyond each joint's position and speed limit shaded red, the
    retimer's speed margin (``retime.margin`` × q̇ max, where ``dq`` is among
    ``retime.constraints``) dashed, and a marker at each check's time (``checks``)."""
    items = _styled(trajs)
    if not items:
        return None
    lim = _limits(model, limits)
    nq = int(model.nq)
    scale, xlabel = time_axis(items)
    dq_margin = _retime_margin(problem, "dq")
    fig, axes = _new_figure(nq, 2, 10.0 if nq <= 3 else 12.0, 1.9, sharex="col",
                            max_height=18)
    for i in range(nq):
        axq, axd = axes[i]
        for name, traj, st in items:
            s = _stride(len(traj))
            x = traj.t[::s] / scale[name]
            axq.plot(x, traj.q[i, ::s], **st)
            axd.plot(x, traj.dq[i, ::s], **st)
        u = _unit(model, i)
        axq.set_ylabel(f"{_joint_name(model, i)}\nq [{u}]")
        axd.set_ylabel(f"q̇ [{u}/s]")
        if lim is not None:
            _band(axq, lim.q_lower[i], lim.q_upper[i], label="limit")
            _band(axd, -lim.dq_max[i], lim.dq_max[i], label="limit")
            _margin_lines(axd, dq_margin, lim.dq_max[i], "q̇ max")
        for ax in (axq, axd):
            ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel(xlabel)
    axes[-1, 1].set_xlabel(xlabel)
    axes[0, 0].set_title("position", fontsize="small")
    axes[0, 1].set_title("velocity", fontsize="small")
    marks = mark_check_times(axes.ravel(), checks, label_axis=axes[0, 0])
    _title(fig, "Joint positions and velocities", problem)
    _legend(fig, axes.ravel(), marks)
    return fig


def _margin_lines(ax, margin, limit, what):
    """The retimer's margin ± ``margin`` × ``limit`` as dashed lines (nothing where either
    is None or the limit is infinite)."""
    if margin is None or limit is None or not np.isfinite(limit):
        return
    for sign in (-1, 1):
        ax.axhline(sign * margin * limit, color=LIMIT_COLOR, lw=0.9, ls=(0, (4, 3)),
                   alpha=0.8, label=f"retime margin {margin:g} × {what}" if sign > 0 else None)


def _torque_series(name, traj):
    """[(label suffix, (nu, K) array, is_applied)] the trajectory shows."""
    out = []
    cmd = traj.extra.get("tau_cmd")
    app = traj.extra.get("tau_applied")
    if cmd is not None:
        out.append(("commanded", cmd, False))
    if app is not None:
        out.append(("applied", app, True))
    if not out and traj.tau is not None:
        out.append(("", traj.tau, name == "tracked"))
    return out


def torques(trajs: dict, model, *, limits=None, problem=None, checks=None, **_) -> Figure | None:
    """Actuator inputs against time [s], one panel per actuator (one column up to three
    actuators, two columns of a wide figure beyond): the planned and retimed τ, the
    tracking controller's commanded τ and the applied (saturated) τ, with ±τ_max, the
    retimer's torque margin (``retime.margin`` × τ max, where ``tau`` is among
    ``retime.constraints``) and a marker at each check's time (``checks``)."""
    items = [(n, traj, st, _torque_series(n, traj)) for n, traj, st in _styled(trajs)]
    items = [it for it in items if it[3]]
    if not items:
        return None
    lim = _limits(model, limits)
    nu = max(s[1].shape[0] for it in items for s in it[3])
    labels = _actuator_names(model)
    scale, xlabel = time_axis([it[:3] for it in items])
    margin = _retime_margin(problem, "tau")
    ncols = 1 if nu <= 3 else 2
    nrows = int(math.ceil(nu / ncols))
    fig, grid = _new_figure(nrows, ncols, 7.5 if ncols == 1 else 12.0, 2.0 if ncols == 1
                            else 2.3, sharex=True)
    flat = grid.ravel()
    for ax in flat[nu:]:
        ax.set_visible(False)
    axes = flat[:nu].reshape(-1, 1)
    for j in range(nu):
        ax = axes[j, 0]
        for name, traj, st, series in items:
            s = _stride(len(traj))
            x = traj.t[::s] / scale[name]
            for suffix, arr, applied in series:
                if j >= arr.shape[0]:
                    continue
                kw = dict(st)
                kw["label"] = f"{name} {suffix}".strip()
                if suffix == "commanded":
                    kw.update(ls=":", lw=1.1, color="#17becf")
                elif suffix == "applied" or applied:
                    kw.update(ls="-")
                ax.plot(x, arr[j, ::s], **kw)
        if lim is not None and j < len(lim.tau_max):
            _band(ax, -lim.tau_max[j], lim.tau_max[j], label="limit")
            _margin_lines(ax, margin, lim.tau_max[j], "τ max")
        unit = "N" if j < len(labels) and _is_prismatic_actuator(model, j) else "N·m"
        ax.set_ylabel(f"{labels[j] if j < len(labels) else f'u{j + 1}'}\nτ [{unit}]")
        ax.grid(True, alpha=0.3)
    for c in range(min(ncols, nu)):
        last = flat[max(range(c, nu, ncols))]     # the bottom panel of each column
        last.set_xlabel(xlabel)
        last.xaxis.set_tick_params(labelbottom=True)
    marks = mark_check_times(list(axes[:, 0]), checks)
    _title(fig, "Actuator torques", problem)
    _legend(fig, axes.ravel(), marks)
    return fig


def _retime_margin(problem, which: str):
    """The retimer's margin on the limit ``which`` ("dq", "ddq" or "tau"): ``retime.margin``
    where it is < 1 and ``which`` is among ``retime.constraints`` (the retimed trajectory
    was held to that fraction of the limit); else None."""
    rt = getattr(problem, "retime", None) if problem is not None else None
    m = getattr(rt, "margin", None)
    if m is None or not 0 < float(m) < 1 or which not in (getattr(rt, "constraints", None) or ()):
        return None
    return float(m)


def _is_prismatic_actuator(model, j):
    B = getattr(model, "B", None)
    if B is None:
        return False
    col = np.abs(np.asarray(B)[:, j])
    i = int(np.argmax(col))
    return _unit(model, i) == "m"


def phase(trajs: dict, model, *, limits=None, problem=None, **_) -> Figure | None:
    """Phase portraits q̇ against q, one panel per joint, start (○) and end (×) marked,
    the position and speed limits shaded."""
    items = _styled(trajs)
    if not items:
        return None
    lim = _limits(model, limits)
    nq = int(model.nq)
    ncols = min(nq, 3)
    nrows = int(math.ceil(nq / ncols))
    fig, axes = _new_figure(nrows, ncols, 4.0 * ncols + 0.6, 3.3)
    flat = axes.ravel()
    for i in range(nq):
        ax = flat[i]
        for name, traj, st in items:
            s = _stride(len(traj))
            ax.plot(traj.q[i, ::s], traj.dq[i, ::s], **st)
            ax.plot(traj.q[i, 0], traj.dq[i, 0], "o", color=st["color"], ms=5, mfc="none")
            ax.plot(traj.q[i, -1], traj.dq[i, -1], "x", color=st["color"], ms=6)
        u = _unit(model, i)
        ax.set_xlabel(f"{_joint_name(model, i)} q [{u}]")
        ax.set_ylabel(f"q̇ [{u}/s]")
        if lim is not None:
            # a phase portrait keeps to its data: a limit far away would flatten it
            _band(ax, -lim.dq_max[i], lim.dq_max[i], label="limit", reach=0.6)
            _band(ax, lim.q_lower[i], lim.q_upper[i], orient="v", label="limit", reach=0.6)
        ax.grid(True, alpha=0.3)
    for ax in flat[nq:]:
        ax.set_visible(False)
    _title(fig, "Phase portraits", problem)
    marks = [Line2D([], [], marker="o", mfc="none", color="k", ls="none", label="start"),
             Line2D([], [], marker="x", color="k", ls="none", label="end")]
    _legend(fig, flat[:nq], marks)
    return fig


def _active_family(label: str) -> str:
    label = (label or "").strip()
    return label if label else "none"


def velocity_profile(trajs: dict, model, *, phase=None, problem=None, **_) -> Figure | None:
    """toppra's phase plane ṡ(s): the controllable sets (shaded), the maximum velocity curve
    and the chosen profile, each piece coloured by the constraint active there; below it a
    strip showing which constraint is active along the path."""
    if not phase or phase.get("s") is None or phase.get("sd") is None:
        return None
    s = np.asarray(phase["s"], float).reshape(-1)
    sd = np.asarray(phase["sd"], float).reshape(-1)
    if s.size < 2 or sd.size != s.size:
        return None
    fig = Figure(figsize=(7.5, 5.4), layout="constrained")
    ax, axa = fig.subplots(2, 1, sharex=True, height_ratios=[5, 1])
    K = phase.get("K")
    top = float(np.nanmax(sd)) if np.isfinite(sd).any() else 1.0
    if K is not None:
        K = np.asarray(K, float).reshape(-1, 2)
        if K.shape[0] == s.size:
            lo = np.sqrt(np.clip(K[:, 0], 0, None))
            hi = np.sqrt(np.clip(K[:, 1], 0, None))
            ok = np.isfinite(lo) & np.isfinite(hi)
            ax.fill_between(s, np.where(ok, lo, np.nan), np.where(ok, hi, np.nan),
                            color="#aec7e8", alpha=0.6, lw=0, label="controllable sets",
                            step=None)
            if ok.any():
                top = max(top, float(np.nanmax(hi[ok])))
    mvc = phase.get("mvc")
    if mvc is not None:
        mvc = np.asarray(mvc, float).reshape(-1)
        if mvc.size == s.size:
            fin = np.isfinite(mvc)
            if fin.any():
                cap = 1.5 * max(top, 1e-9)
                shown = np.where(fin, np.minimum(mvc, cap), cap)
                ax.plot(s, shown, color="k", lw=1.2, ls="--", label="max velocity curve")
                top = max(top, float(np.nanmax(shown)))
    active = phase.get("active")
    labels = [_active_family(str(a)) for a in (active if active is not None else [""] * s.size)]
    if len(labels) != s.size:
        labels = (labels + ["none"] * s.size)[: s.size]
    cats = sorted(set(labels), key=lambda c: (c == "none", c))
    palette = ["#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf",
               "#bcbd22", "#1f77b4"]
    colors = {c: ("#7f7f7f" if c == "none" else palette[i % len(palette)])
              for i, c in enumerate(cats)}
    segs = np.stack([np.column_stack([s[:-1], sd[:-1]]), np.column_stack([s[1:], sd[1:]])], axis=1)
    seg_colors = [colors[labels[i]] for i in range(s.size - 1)]
    ax.add_collection(LineCollection(segs, colors=seg_colors, linewidths=2.4, zorder=4))
    ax.set_xlim(s[0], s[-1])
    ax.set_ylim(0, 1.08 * max(top, 1e-9))
    ax.set_ylabel("ṡ [1/s]")
    ax.grid(True, alpha=0.3)
    # the active-constraint strip
    edges = np.r_[s[0], 0.5 * (s[1:] + s[:-1]), s[-1]]
    # one span per run of grid points with the same active constraint (a span per point
    # drew hundreds of patches: most of the plot's time)
    starts = [0] + [i for i in range(1, len(labels)) if labels[i] != labels[i - 1]]
    for a, b in zip(starts, starts[1:] + [len(labels)]):
        axa.axvspan(edges[a], edges[b], color=colors[labels[a]], lw=0)
    axa.set_yticks([])
    axa.set_ylabel("active", fontsize="small")
    axa.set_xlabel("s (path parameter)")
    T = None
    if "retimed" in trajs and trajs["retimed"] is not None:
        T = trajs["retimed"].duration
    _title(fig, "Time-optimal retiming: phase plane"
           + (f" (T = {T:.3f} s)" if T is not None else ""), problem)
    handles = [Line2D([], [], color=colors[c], lw=3, label=f"profile, {c} active"
                      if c != "none" else "profile, no constraint active") for c in cats]
    _legend(fig, [ax], handles, ncol=3)
    return fig


def optima(trajs: dict, model, *, optima=None, problem=None, **_) -> Figure | None:
    """The joint paths of the distinct local optima that ``plan.starts`` found (best first,
    labelled with objective and how many starts reached it); nothing with fewer than two."""
    if not optima or len(optima) < 2:
        return None
    nq = int(model.nq)
    fig, axes = _new_figure(nq, 1, 10.0, 1.7, sharex="col", max_height=18)
    axes = np.asarray(axes).reshape(nq, -1)[:, 0]
    for k, o in enumerate(optima[:8]):
        t, q = np.asarray(o["t"]), np.asarray(o["q"])
        label = (f"J = {o['objective']:.5g} ({o['count']} start{'s' if o['count'] != 1 else ''}"
                 f", {o['best_start']})" + (" - the plan" if k == 0 else ""))
        for i in range(nq):
            axes[i].plot(t, q[i], lw=2.0 if k == 0 else 1.2, ls="-" if k == 0 else "--",
                         label=label if i == 0 else None)
    for i in range(nq):
        axes[i].set_ylabel(f"{_joint_name(model, i)}\nq [{_unit(model, i)}]")
        axes[i].grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    _title(fig, "Distinct local optima found by the starts", problem)
    _legend(fig, list(axes))
    return fig
