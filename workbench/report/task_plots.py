"""The task-space plots: the tool's path with its scene, tracking errors and the tool force."""
from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from .scene import (_draw_scene_projection, _equal_bounds, _task, capsule_extent_points,
                    draw_link_capsules, draw_scene_2d, draw_scene_3d, link_capsules_at, points_at,
                    scene_points, tool_positions)
from .styling import (LIMIT_COLOR, _band, _joint_name, _legend, _limits, _new_figure, _stride,
                      _styled, _title, _unit, declutter_texts, mark_check_times)


def ee_path(trajs: dict, model, *, problem=None, collision=None, **_) -> Figure | None:
    """The tool's path in the workspace (fk of each trajectory), with the obstacles,
    waypoints, contact surface and press point; the robot's start and end poses faint
    where the model gives its joint positions (``link_points``), and its collision capsules
    at those poses where ``collision`` (a CollisionModel: ``capsules`` q -> (A, B),
    ``radii``) is given. A spatial tool is shown in 3-D and in its top (x–y) and side (x–z)
    views."""
    items = _styled(trajs)
    if not items or getattr(model, "fk", None) is None:
        return None
    paths = []
    for name, traj, st in items:
        s = _stride(len(traj))
        idx = np.r_[np.arange(0, len(traj), s), len(traj) - 1]
        p = tool_positions(model, traj.q[:, idx])
        if p is not None:
            paths.append((name, traj, st, p))
    if not paths:
        return None
    dim = paths[0][3].shape[0]
    poses = []
    ref = paths[0][1]
    lp = points_at(model, ref.q[:, [0, -1]])
    if lp is not None and lp.shape[1] == dim:
        poses = [("start", lp[0]), ("end", lp[1])]
    caps = link_capsules_at(collision, ref.q[:, [0, -1]])      # (A, B (2, 3, k), radii)
    cap_pts = capsule_extent_points(*caps) if caps is not None else None
    allpts = np.hstack([p for *_, p in paths] + [scene_points(problem, model, dim, cap_pts)]
                       + [pp for _, pp in poses])
    lo, hi = _equal_bounds(allpts)
    if dim == 2:
        fig = Figure(figsize=(7.5, 6.6), layout="constrained")
        ax = fig.subplots()
        for label, pts in poses:
            ax.plot(pts[0], pts[1], "-o", color="#555555", alpha=0.35 if label == "start" else 0.6,
                    lw=3, ms=4, label=f"robot at {label}", zorder=1)
        draw_scene_2d(ax, problem, model, (lo[0], hi[0], lo[1], hi[1]))
        if caps is not None:
            for j, label in enumerate(("start", "end")):
                draw_link_capsules(ax, caps[0][j], caps[1][j], caps[2],
                                   alpha=0.15 if j == 0 else 0.25,
                                   label="link capsules" if j == 0 else None)
        for name, traj, st, p in paths:
            ax.plot(p[0], p[1], **st, zorder=3)
            ax.plot(p[0, 0], p[1, 0], "o", color=st["color"], mfc="none", ms=7)
            ax.plot(p[0, -1], p[1, -1], "x", color=st["color"], ms=8)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.grid(True, alpha=0.3)
        axes_for_legend = [ax]
    else:
        fig = Figure(figsize=(13.0, 4.8), layout="constrained")
        # the 3-D view, a gap for its z labels, the top and the side view
        gs = fig.add_gridspec(1, 4, width_ratios=[1.4, 0.12, 1, 1])
        ax3 = fig.add_subplot(gs[0, 0], projection="3d")
        axt = fig.add_subplot(gs[0, 2])
        axs = fig.add_subplot(gs[0, 3])
        for label, pts in poses:
            ax3.plot(*pts, "-o", color="#555555", alpha=0.5, lw=2.5, ms=3,
                     label=f"robot at {label}")
            axt.plot(pts[0], pts[1], "-o", color="#555555", alpha=0.4, lw=2.5, ms=3)
            axs.plot(pts[0], pts[2], "-o", color="#555555", alpha=0.4, lw=2.5, ms=3)
        draw_scene_3d(ax3, problem, model, (lo, hi))
        _draw_scene_projection(axt, problem, model, (0, 1), (lo, hi))
        _draw_scene_projection(axs, problem, model, (0, 2), (lo, hi))
        if caps is not None:
            for j in range(2):
                alpha = 0.15 if j == 0 else 0.25
                draw_link_capsules(ax3, caps[0][j], caps[1][j], caps[2], alpha=alpha,
                                   label="link capsules" if j == 0 else None)
                for ax, ij in ((axt, (0, 1)), (axs, (0, 2))):
                    draw_link_capsules(ax, caps[0][j], caps[1][j], caps[2], axes_ij=ij,
                                       alpha=alpha)
        for name, traj, st, p in paths:
            ax3.plot(p[0], p[1], p[2], **st)
            ax3.scatter(*p[:, 0], marker="o", color=st["color"], s=20)
            for ax, (a, b) in ((axt, (0, 1)), (axs, (0, 2))):
                ax.plot(p[a], p[b], **st)
                ax.plot(p[a, 0], p[b, 0], "o", color=st["color"], mfc="none", ms=6)
                ax.plot(p[a, -1], p[b, -1], "x", color=st["color"], ms=7)
        ax3.set_xlim(lo[0], hi[0])
        ax3.set_ylim(lo[1], hi[1])
        ax3.set_zlim(lo[2], hi[2])
        ax3.set_box_aspect((1, 1, 1), zoom=0.8)    # its tick labels inside its slot
        ax3.set_xlabel("x [m]")
        ax3.set_ylabel("y [m]")
        ax3.set_zlabel("z [m]", labelpad=2)
        ax3.tick_params(labelsize="x-small")
        for ax, (a, b), title in ((axt, (0, 1), "top view"), (axs, (0, 2), "side view")):
            ax.set_xlim(lo[a], hi[a])
            ax.set_ylim(lo[b], hi[b])
            ax.set_aspect("equal", adjustable="box")
            ax.set_xlabel("xyz"[a] + " [m]")
            ax.set_ylabel("xyz"[b] + " [m]")
            ax.set_title(title, fontsize="small")
            ax.grid(True, alpha=0.3)
        axes_for_legend = [ax3, axt, axs]
        # a 3-D axis' tight box (its panes and labels beyond its slot) is not one the
        # constrained layout can fit: left out of it, so the 2-D views' titles get their
        # room under the figure's title
        ax3.set_in_layout(False)
    _title(fig, "Tool path in the workspace", problem)
    marks = [Line2D([], [], marker="o", mfc="none", color="k", ls="none", label="start"),
             Line2D([], [], marker="x", color="k", ls="none", label="end")]
    _legend(fig, axes_for_legend, marks, ncol=4)
    declutter_texts(fig, axes_for_legend)        # obstacle names that overlap: the first kept
    return fig


def _reference(trajs, problem, tracked):
    """(q_ref, dq_ref) (nq, K) at the tracked trajectory's samples."""
    qr, dqr = tracked.extra.get("q_ref"), tracked.extra.get("dq_ref")
    if qr is not None:
        return qr, dqr
    name = getattr(getattr(problem, "track", None), "trajectory", None) if problem else None
    for cand in (name, "retimed", "plan"):
        if cand and cand in trajs and cand != "tracked" and trajs[cand] is not None:
            ref = trajs[cand].sample(tracked.t)
            return ref.q, ref.dq
    return None, None


def _check_limit(problem, key):
    checks = getattr(problem, "checks", None) if problem is not None else None
    v = getattr(checks, key, None) if checks is not None else None
    return float(v) if v is not None else None


def tracking(trajs: dict, model, *, problem=None, checks=None, **_) -> Figure | None:
    """Tracking errors of the simulated trajectory against time [s], q − q_ref and
    q̇ − q̇_ref per joint, with the tracking-error limit of the checks and a marker at each
    check's time (``checks``)."""
    traj = trajs.get("tracked")
    if traj is None or len(traj) == 0:
        return None
    qr, dqr = _reference(trajs, problem, traj)
    if qr is None:
        return None
    e = traj.q - qr
    ed = traj.dq - dqr if dqr is not None else None
    nq = e.shape[0]
    fig, axes = _new_figure(2 if ed is not None else 1, 1, 7.5, 2.4, sharex=True)
    s = _stride(len(traj))
    cmap = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf",
            "#bcbd22", "#7f7f7f", "#d62728"]
    ax = axes[0, 0]
    for i in range(nq):
        k = int(np.argmax(np.abs(e[i])))
        ax.plot(traj.t[::s], e[i, ::s], color=cmap[i % len(cmap)], lw=1.2,
                label=f"{_joint_name(model, i)} (max |e| {abs(e[i, k]):.2g} "
                      f"at t={traj.t[k]:.2f} s)")
    lim = _check_limit(problem, "max_tracking_error")
    if lim is not None:
        _band(ax, -lim, lim, label=f"check limit ±{lim:g}")
    ax.axhline(0, color="k", lw=0.6)
    units = {_unit(model, i) for i in range(nq)}
    ax.set_ylabel("q − q_ref [" + "/".join(sorted(units)) + "]")
    ax.grid(True, alpha=0.3)
    if ed is not None:
        axd = axes[1, 0]
        for i in range(nq):
            axd.plot(traj.t[::s], ed[i, ::s], color=cmap[i % len(cmap)], lw=1.0)
        axd.axhline(0, color="k", lw=0.6)
        axd.set_ylabel("q̇ − q̇_ref [" + "/".join(sorted(u + "/s" for u in units)) + "]")
        axd.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    marks = mark_check_times(list(axes[:, 0]), checks)
    ctrl = getattr(getattr(problem, "track", None), "controller", None) if problem else None
    _title(fig, "Tracking error" + (f" ({ctrl})" if ctrl else ""), problem)
    _legend(fig, [ax], marks, ncol=min(nq + 1, 3))
    return fig


def ee_force(trajs: dict, model, *, limits=None, problem=None, checks=None,
             **_) -> Figure | None:
    """The force on the tool against time [s]: the simulated contact force f_ee and its
    estimate f̂ = (Jᵀ)⁺ τ read back through the Jacobian transpose, magnitude against the
    limit, then per component; and σ_min(J), which says how well conditioned that estimate
    is; a marker at each check's time (``checks``)."""
    lim = _limits(model, limits)
    fmax = getattr(lim, "ee_force_max", np.inf) if lim is not None else np.inf
    chk = _check_limit(problem, "max_ee_force")
    task = _task(problem)
    # a force that is zero throughout is worth a plot only where force is part of the task
    expected = (np.isfinite(fmax) or chk is not None or getattr(task, "contact", None) is not None
                or getattr(task, "ee_load", None) is not None)

    def carries(traj):
        fs = [f for f in (traj.f_ee, traj.f_ee_hat) if f is not None]
        return bool(fs) and (expected or any(np.any(np.abs(f) > 1e-9) for f in fs))
    items = [(n, traj, st) for n, traj, st in _styled(trajs) if carries(traj)]
    if not items:
        return None
    have_sv = any("sv" in traj.extra for _, traj, _ in items)
    dim = max((traj.f_ee if traj.f_ee is not None else traj.f_ee_hat).shape[0]
              for _, traj, _ in items)
    nrows = 2 + (1 if have_sv else 0)
    fig, axes = _new_figure(nrows, 1, 7.5, 2.3, sharex=True)
    axn, axc = axes[0, 0], axes[1, 0]
    comp_ls = ["-", "--", ":"]
    for name, traj, st in items:
        s = _stride(len(traj))
        for key, label, lw, alpha in (("f_ee", "true", 1.8, 1.0), ("f_ee_hat", "Jᵀ estimate", 1.1, 0.9)):
            f = getattr(traj, key)
            if f is None:
                continue
            kw = dict(st)
            kw.update(label=f"{name} {label}", lw=lw, alpha=alpha,
                      ls="-" if key == "f_ee" else "--", zorder=3 if key == "f_ee" else 2)
            if key == "f_ee_hat":
                kw["color"] = "#17becf" if name == "tracked" else kw["color"]
            axn.plot(traj.t[::s], np.linalg.norm(f[:, ::s], axis=0), **kw)
            for c in range(f.shape[0]):
                axc.plot(traj.t[::s], f[c, ::s], color=kw["color"], lw=lw * 0.8, alpha=alpha,
                         zorder=kw["zorder"],
                         ls=comp_ls[c % 3] if key == "f_ee" else (0, (1, 1.5)),
                         label=f"{name} {label} {'xyz'[c]}" if c < 3 else None)
    limit = fmax if np.isfinite(fmax) else chk
    if limit is not None and np.isfinite(limit):
        axn.axhline(limit, color=LIMIT_COLOR, lw=1.0, label=f"limit {limit:g} N")
        a, b = axn.get_ylim()
        axn.axhspan(limit, max(b, 1.08 * limit), color=LIMIT_COLOR, alpha=0.1, lw=0)
        axn.set_ylim(0, max(b, 1.08 * limit))
    press = getattr(getattr(_task(problem), "contact", None), "press", None)
    if press is not None:
        axn.hlines(press.force, press.start, press.end, color="#7f7f7f", lw=1.0, ls=":",
                   label=f"press target {press.force:g} N")
        settle = getattr(getattr(problem, "checks", None), "press_settle", None)
        settle = 0.1 if settle is None else float(settle)
        for k, ax in enumerate(axes[:, 0]):
            ax.axvspan(press.start, press.end, color="#9aa5b1", alpha=0.16, lw=0, zorder=0,
                       label="press window" if k == 0 else None)
            if 0 < settle < press.end - press.start:
                ax.axvspan(press.start, press.start + settle, color="#9aa5b1", alpha=0.14,
                           lw=0, zorder=0, hatch="//",
                           label=f"settling (press_settle {settle:g} s)" if k == 0 else None)
    axn.set_ylabel("|f| [N]")
    axc.set_ylabel("f components [N]")
    axc.axhline(0, color="k", lw=0.5)
    for ax in (axn, axc):
        ax.grid(True, alpha=0.3)
    axc.legend(fontsize="x-small", frameon=False, loc="best", ncol=min(dim, 3))
    if have_sv:
        axs = axes[2, 0]
        for name, traj, st in items:
            sv = traj.extra.get("sv")
            if sv is None:
                continue
            s = _stride(len(traj))
            axs.plot(traj.t[::s], np.min(sv[:, ::s], axis=0), color=st["color"], lw=1.2,
                     label=f"{name} σ_min(J)")
        axs.set_ylabel("σ_min(J) [m]")
        axs.set_ylim(bottom=0)
        axs.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    marks = mark_check_times(list(axes[:, 0]), checks)
    _title(fig, "Tool force: true and read back through Jᵀ", problem)
    _legend(fig, [axn] + ([axes[2, 0]] if have_sv else []), marks, ncol=3)
    return fig
