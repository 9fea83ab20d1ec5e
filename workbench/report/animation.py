"""The robot moving, as a small GIF (Agg frames assembled with Pillow).

The robot is drawn from the model's optional ``link_points`` (q -> (dim, n_points): the
base, each joint and the tool) as a stick figure — in the plane for a planar model, as a
3-D projection for a spatial one. A model without it (only ``fk``, the tool position) is
shown honestly as the tool: a moving dot and its trace. The scene (obstacles, waypoints,
contact surface) comes from the problem, drawn as in the ``ee_path`` plot. Given a collision
model, the arm's capsules move with it, each a translucent line as thick as the capsule
(round ends: a stadium in the plane, about the capsule's silhouette in 3-D).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from .scene import (LINK_COLOR, _equal_bounds, capsule_extent_points, draw_scene_2d, draw_scene_3d,
                    link_capsules_at, points_at, points_per_meter, scene_points, tool_positions)
from .styling import _stride, style

MAX_FRAMES = 60
MIN_FRAME_S = 0.02        # browsers slow down GIF frames shorter than 20 ms


def pick_trajectory(trajs: dict):
    """(name, trajectory) to animate: the tracked one, else the retimed, else the plan."""
    for name in ("tracked", "retimed", "plan"):
        traj = trajs.get(name)
        if traj is not None and len(traj) > 0:
            return name, traj
    for name, traj in trajs.items():
        if traj is not None and len(traj) > 0:
            return name, traj
    return None, None


def frame_times(t0: float, t1: float, max_frames: int = MAX_FRAMES) -> np.ndarray:
    """Frame times at a whole number of centiseconds apart (GIF's unit, so the animation
    plays in real time), at least 20 ms apart, at most ``max_frames`` of them, the last
    frame at t1."""
    T = max(t1 - t0, 0.0)
    if T <= 0:
        return np.array([t0])
    dt = max(MIN_FRAME_S, math.ceil(T / max(max_frames - 1, 1) / 0.01) * 0.01)
    times = t0 + dt * np.arange(int(math.floor(T / dt + 1e-9)) + 1)
    if times[-1] < t1 - 1e-9:
        times = np.r_[times, t1] if times.size < max_frames else np.r_[times[:-1], t1]
    return times
def _q_at(traj, times):
    """q (nq, n) at the given times, linear between samples (display only)."""
    return np.vstack([np.interp(times, traj.t, row) for row in traj.q])


def write_gif(path: str | Path, trajs: dict, model, *, problem=None, collision=None,
              max_frames: int = MAX_FRAMES, size_px: int = 420, dpi: int = 70) -> Path | None:
    """Write the animation to ``path`` and return it, or None when there is nothing to draw
    (no trajectory, or a model with neither ``link_points`` nor a tool position).
    ``collision``: a CollisionModel (``capsules`` q -> (A, B), ``radii``) whose capsules are
    drawn on every frame."""
    name, traj = pick_trajectory(trajs)
    if traj is None:
        return None
    times = frame_times(float(traj.t[0]), float(traj.t[-1]), max_frames)
    q = _q_at(traj, times)                                   # (nq, F)
    chain = points_at(model, q)                        # (F, dim, n_points) or None
    tool = tool_positions(model, q)                      # (dim, F) or None
    if chain is None and tool is None:
        return None
    if tool is None:
        tool = chain[:, :, -1].T
    dim = tool.shape[0]
    if dim not in (2, 3):
        return None
    # the whole path at full resolution for the trace, and the scene, set the view
    s = _stride(len(traj))
    trace = tool_positions(model, traj.q[:, ::s])
    if trace is None:
        trace = tool
    caps = link_capsules_at(collision, q)                # (A, B (F, 3, k), radii) or None
    pts = [trace, tool, scene_points(problem, model, dim,
                                     capsule_extent_points(*caps) if caps is not None else None)]
    if chain is not None:
        pts.append(chain.transpose(1, 0, 2).reshape(dim, -1))
    lo, hi = _equal_bounds(np.hstack(pts), pad=0.1)

    inch = size_px / dpi
    fig = Figure(figsize=(inch, inch), dpi=dpi, layout="constrained")
    canvas = FigureCanvasAgg(fig)
    if dim == 2:
        ax = fig.add_subplot()
        draw_scene_2d(ax, problem, model, (lo[0], hi[0], lo[1], hi[1]))
        ax.plot(trace[0], trace[1], color="#bbbbbb", lw=1.0, ls="--")
        path_line, = ax.plot([], [], color=style(name)["color"], lw=1.6)
        arm, = ax.plot([], [], "-o", color="#333333", lw=4, ms=6, mfc="#f0f0f0", mew=1.5)
        dot, = ax.plot([], [], "o", color="#d62728", ms=8)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("x [m]", fontsize="small")
        ax.set_ylabel("y [m]", fontsize="small")
        ax.tick_params(labelsize="x-small")
    else:
        ax = fig.add_subplot(projection="3d")
        draw_scene_3d(ax, problem, model, (lo, hi))
        ax.plot(trace[0], trace[1], trace[2], color="#bbbbbb", lw=1.0, ls="--")
        path_line, = ax.plot([], [], [], color=style(name)["color"], lw=1.6)
        arm, = ax.plot([], [], [], "-o", color="#333333", lw=3.5, ms=5, mfc="#f0f0f0")
        dot, = ax.plot([], [], [], "o", color="#d62728", ms=7)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=25, azim=-60)
        ax.tick_params(labelsize="x-small")
        for setter, axis in ((ax.set_xlabel, "x"), (ax.set_ylabel, "y"), (ax.set_zlabel, "z")):
            setter(f"{axis} [m]", fontsize="small", labelpad=-2)
    cap_lines = []
    if caps is not None:
        for _ in caps[2]:
            cap_lines += ax.plot(*([[]] * dim), color=LINK_COLOR, alpha=0.3, lw=1.0,
                                 solid_capstyle="round", zorder=2)
    title = fig.text(0.03, 0.985, "", ha="left", va="top",
                    fontsize="small", family="monospace",
                    bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="none", alpha=0.8))
    moving = cap_lines + [path_line, arm, dot, title]
    for a in moving:
        a.set_animated(True)
    # blitting: the static scene is rendered once, each frame only draws the moving artists
    canvas.draw()
    if cap_lines:                       # the layout is settled: a capsule's width in points
        ppm = points_per_meter(ax)
        for line, r in zip(cap_lines, caps[2]):
            line.set_linewidth(max(2.0 * r * ppm, 0.5))
    background = canvas.copy_from_bbox(fig.bbox)
    frames = []
    for k, t in enumerate(times):
        if dim == 2:
            path_line.set_data(tool[0, :k + 1], tool[1, :k + 1])
            dot.set_data([tool[0, k]], [tool[1, k]])
            if chain is not None:
                arm.set_data(chain[k, 0], chain[k, 1])
            for i, line in enumerate(cap_lines):
                line.set_data([caps[0][k, 0, i], caps[1][k, 0, i]],
                              [caps[0][k, 1, i], caps[1][k, 1, i]])
        else:
            path_line.set_data_3d(tool[0, :k + 1], tool[1, :k + 1], tool[2, :k + 1])
            dot.set_data_3d([tool[0, k]], [tool[1, k]], [tool[2, k]])
            if chain is not None:
                arm.set_data_3d(chain[k, 0], chain[k, 1], chain[k, 2])
            for i, line in enumerate(cap_lines):
                line.set_data_3d(*([caps[0][k, c, i], caps[1][k, c, i]] for c in range(3)))
        title.set_text(f"{name}  t = {t:5.2f} s")
        canvas.restore_region(background)
        for a in moving:
            ax.draw_artist(a)
        rgba = np.asarray(canvas.buffer_rgba())
        frames.append(Image.fromarray(rgba[..., :3].copy()))
    # one palette for all frames keeps the file small and the colours steady
    pal = frames[len(frames) // 2].quantize(colors=64, method=Image.Quantize.MEDIANCUT)
    frames = [f.quantize(palette=pal, dither=Image.Dither.NONE) for f in frames]
    dt_ms = (times[1] - times[0]) * 1000.0 if len(times) > 1 else 100.0
    durations = [int(round(dt_ms))] * len(frames)
    durations[-1] += 800                                   # a pause on the final pose
    path = Path(path)
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=durations, loop=0,
                   optimize=False, disposal=1)
    return path
