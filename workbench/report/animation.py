"""The robot moving, as a small GIF (Agg frames assembled with Pillow), for slides.

The robot is drawn from the model's optional ``link_points`` (q -> (dim, n_points): the
base, each joint and the tool) as a stick figure — in the plane for a planar model, as a
3-D projection for a spatial one. A model without it (only ``fk``, the tool position) is
shown honestly as the tool: a moving dot and its trace. The scene (obstacles, waypoints,
contact surface) comes from the problem, drawn as in the ``ee_path`` plot. The arm's
capsules move with it, each a line as thick as the capsule (round ends: a stadium in the
plane, about the capsule's silhouette in 3-D): the collision model's when one is given, else,
for a URDF arm, the capsules :func:`~workbench.collision.geometry.collision_model` builds from
its URDF with the default spec (the same geometry a task with obstacles would check).

The view is framed on what moves and what it must miss (:func:`gif_view`): the axis limits
are the bounding box of every frame's link points and capsules, the tool's trace and the
obstacles (half-spaces excepted: unbounded), padded by ``PAD`` of the largest span on each
side, at one scale on every axis (a 3-D box aspect of the spans, not a cube). A 3-D camera
looks across the tool's sweep: its azimuth is perpendicular to the principal horizontal
direction of the trace, from the side of the robot's base away from the obstacles' centre
(the arm in front, what it passes behind), ``ELEV`` degrees above the horizon.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from .scene import (capsule_extent_points, draw_scene_2d, draw_scene_3d, link_capsules_at,
                    obstacle_shapes, points_at, points_per_meter, scene_points, tool_positions)
from .styling import _stride, style

log = logging.getLogger(__name__)

MAX_FRAMES = 60
MIN_FRAME_S = 0.02        # browsers slow down GIF frames shorter than 20 ms
PAD = 0.06                # of the largest span, on each side of the framed box
ELEV = 20.0               # degrees: the 3-D camera's height above the horizon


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


CAPSULE_COLOR = "#4f7cac"       # the arm's capsules: apart from the grey obstacles
CAPSULE_ALPHA = 0.45


def default_capsules(model, problem=None):
    """The link capsules of a URDF arm that has no collision model in its problem: the
    :func:`~workbench.collision.geometry.collision_model` of its URDF with the default spec
    (no self pairs), or None (not a URDF model, no links with geometry, a URDF that cannot
    be read)."""
    src = getattr(model, "source", None) or {}
    if not src.get("urdf"):
        return None
    try:
        from ..collision.geometry import collision_model
        from ..collision.setup import DEFAULTS
        return collision_model(model, {**DEFAULTS, "self": False}, urdf_path=src["urdf"],
                               problem_dir=getattr(problem, "base_dir", None))
    except Exception as exc:                   # noqa: BLE001 - the GIF goes without them
        log.debug("no default capsules for the animation: %s", exc)
        return None


def frame_box(pts: np.ndarray, pad: float = PAD) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) (dim,): the bounding box of pts (dim, n), widened by ``pad`` times its
    largest span on every side (a flat scene keeps some depth)."""
    pts = np.asarray(pts, float)
    pts = pts[:, np.all(np.isfinite(pts), axis=0)]
    if pts.size == 0:
        return -np.ones(pts.shape[0]), np.ones(pts.shape[0])
    lo, hi = pts.min(axis=1), pts.max(axis=1)
    m = pad * max(float(np.max(hi - lo)), 1e-3)
    return lo - m, hi + m


def camera_azimuth(trace: np.ndarray, base=None, obstacles=None, default: float = -60.0) -> float:
    """Azimuth (degrees, matplotlib's: the camera at (cos a, sin a) from the centre) across
    the tool's sweep: perpendicular to the principal direction of the trace's x–y points
    (3, n), on the side of ``base`` (3,) away from the centre of ``obstacles`` (3, m); without
    obstacles, the perpendicular nearer ``default``. ``default`` when the trace does not move
    sideways."""
    xy = np.asarray(trace, float)[:2]
    xy = xy[:, np.all(np.isfinite(xy), axis=0)]
    if xy.shape[1] < 2:
        return default
    c = xy - xy.mean(axis=1, keepdims=True)
    u, s, _ = np.linalg.svd(c, full_matrices=False)
    if s[0] < 1e-6:
        return default
    d = u[:, 0]
    n = np.array([-d[1], d[0]])
    if obstacles is not None and np.size(obstacles) and base is not None:
        away = np.asarray(base, float)[:2] - np.asarray(obstacles, float)[:2].mean(axis=1)
        flip = float(n @ away) < 0
    else:
        a = math.radians(default)
        flip = float(n @ [math.cos(a), math.sin(a)]) < 0
    if flip:
        n = -n
    return math.degrees(math.atan2(n[1], n[0]))


@dataclass
class GifView:
    """What one animation draws: the trajectory ``name`` at the frame ``times`` (F,); the
    chain's points ``chain`` (F, dim, n_points) or None; the tool ``tool`` (dim, F) and its
    whole ``trace`` (dim, n); the capsules ``caps`` = (A, B (F, 3, k), radii (k,)) or None;
    the framed box ``lo``, ``hi`` (dim,) and, in 3-D, the camera ``azim`` (degrees)."""

    name: str
    times: np.ndarray
    chain: np.ndarray | None
    tool: np.ndarray
    trace: np.ndarray
    caps: tuple | None
    lo: np.ndarray
    hi: np.ndarray
    azim: float = -60.0

    @property
    def dim(self) -> int:
        return int(self.tool.shape[0])


def _obstacle_points(problem) -> np.ndarray:
    """(3, m) extent points of the task's bounded obstacles (half-spaces left out)."""
    task = getattr(problem, "task", None) if problem is not None else None
    if task is None:
        return np.zeros((3, 0))
    pts = [s.extent_points() for s in obstacle_shapes(task) if s.kind != "halfspace"]
    return np.hstack(pts) if pts else np.zeros((3, 0))


def gif_view(trajs: dict, model, *, problem=None, collision=None,
             max_frames: int = MAX_FRAMES) -> GifView | None:
    """The animation's frames and framing (see the module docstring), or None when there is
    nothing to draw (no trajectory, or a model with neither ``link_points`` nor a tool)."""
    name, traj = pick_trajectory(trajs)
    if traj is None:
        return None
    times = frame_times(float(traj.t[0]), float(traj.t[-1]), max_frames)
    q = _q_at(traj, times)                                   # (nq, F)
    chain = points_at(model, q)                              # (F, dim, n_points) or None
    tool = tool_positions(model, q)                          # (dim, F) or None
    if chain is None and tool is None:
        return None
    if tool is None:
        tool = chain[:, :, -1].T
    dim = tool.shape[0]
    if dim not in (2, 3):
        return None
    s = _stride(len(traj))
    trace = tool_positions(model, traj.q[:, ::s])
    if trace is None:
        trace = tool
    if collision is None and dim == 3:
        collision = default_capsules(model, problem)
    try:
        caps = link_capsules_at(collision, q)                # (A, B (F, 3, k), radii) or None
    except Exception as exc:                   # noqa: BLE001 - the GIF goes without them
        log.debug("no capsules in the animation: %s", exc)
        caps = None
    pts = [trace, tool, scene_points(problem, model, dim,
                                     capsule_extent_points(*caps) if caps is not None else None)]
    if chain is not None:
        pts.append(chain.transpose(1, 0, 2).reshape(dim, -1))
    lo, hi = frame_box(np.hstack(pts))
    azim = -60.0
    if dim == 3:
        base = chain[0, :, 0] if chain is not None else None
        azim = camera_azimuth(trace, base, _obstacle_points(problem))
    return GifView(name, times, chain, tool, trace, caps, lo, hi, azim)


def _fit_aspect(lo, hi, lo_ratio: float = 0.6, hi_ratio: float = 1.4):
    """A planar box (lo, hi) grown along x or y to a height/width ratio within
    [lo_ratio, hi_ratio], and that ratio (the figure's)."""
    lo, hi = np.array(lo, float), np.array(hi, float)
    w, h = hi - lo
    r = h / w
    rc = min(max(r, lo_ratio), hi_ratio)
    if r < rc:
        g = 0.5 * (rc * w - h)
        lo[1], hi[1] = lo[1] - g, hi[1] + g
    elif r > rc:
        g = 0.5 * (h / rc - w)
        lo[0], hi[0] = lo[0] - g, hi[0] + g
    return lo, hi, rc


def gif_figure(view: GifView, problem=None, model=None, *, size_px: int = 420, dpi: int = 70):
    """The animation's figure, its static scene drawn and its moving artists empty:
    (fig, canvas, ax, artists) with artists = {"path", "arm", "dot", "title", "caps"}."""
    dim, name, trace = view.dim, view.name, view.trace
    lo, hi = view.lo, view.hi
    inch = size_px / dpi
    if dim == 2:
        lo, hi, ratio = _fit_aspect(lo, hi)
        fig = Figure(figsize=(inch, inch * ratio), dpi=dpi, layout="constrained")
    else:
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
        ax.set_aspect("equal", adjustable="box")
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("x [m]", fontsize="small")
        ax.set_ylabel("y [m]", fontsize="small")
        ax.tick_params(labelsize="x-small")
    else:
        ax = fig.add_subplot(projection="3d")
        draw_scene_3d(ax, problem, model, (lo, hi))
        ax.plot(trace[0], trace[1], trace[2], color="#bbbbbb", lw=1.0, ls="--")
        path_line, = ax.plot([], [], [], color=style(name)["color"], lw=1.6)
        arm, = ax.plot([], [], [], "-o", color="#333333", lw=2.5, ms=4, mfc="#f0f0f0")
        dot, = ax.plot([], [], [], "o", color="#d62728", ms=6)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(tuple(hi - lo), zoom=1.1)       # one scale on every axis
        ax.view_init(elev=ELEV, azim=view.azim)
        ax.tick_params(labelsize="x-small", pad=0)
        for setter, axis in ((ax.set_xlabel, "x"), (ax.set_ylabel, "y"), (ax.set_zlabel, "z")):
            setter(f"{axis} [m]", fontsize="x-small", labelpad=-4)
        for pane in (ax.xaxis.pane, ax.yaxis.pane, ax.zaxis.pane):
            pane.set_alpha(0.15)
    cap_lines = []
    if view.caps is not None:
        for _ in view.caps[2]:
            cap_lines += ax.plot(*([[]] * dim), color=CAPSULE_COLOR, alpha=CAPSULE_ALPHA, lw=1.0,
                                 solid_capstyle="round", zorder=2)
    title = fig.text(0.03, 0.985, "", ha="left", va="top",
                     fontsize="small", family="monospace",
                     bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="none", alpha=0.8))
    return fig, canvas, ax, {"path": path_line, "arm": arm, "dot": dot, "title": title,
                             "caps": cap_lines}


def write_gif(path: str | Path, trajs: dict, model, *, problem=None, collision=None,
              max_frames: int = MAX_FRAMES, size_px: int = 420, dpi: int = 70) -> Path | None:
    """Write the animation to ``path`` and return it, or None when there is nothing to draw
    (no trajectory, or a model with neither ``link_points`` nor a tool position).
    ``collision``: a CollisionModel (``capsules`` q -> (A, B), ``radii``) whose capsules are
    drawn on every frame (a URDF arm without one: :func:`default_capsules`)."""
    view = gif_view(trajs, model, problem=problem, collision=collision, max_frames=max_frames)
    if view is None:
        return None
    fig, canvas, ax, art = gif_figure(view, problem, model, size_px=size_px, dpi=dpi)
    dim, tool, chain, caps = view.dim, view.tool, view.chain, view.caps
    cap_lines = art["caps"]
    path_line, arm, dot, title = art["path"], art["arm"], art["dot"], art["title"]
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
    for k, t in enumerate(view.times):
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
        title.set_text(f"{view.name}  t = {t:5.2f} s")
        canvas.restore_region(background)
        for a in moving:
            ax.draw_artist(a)
        rgba = np.asarray(canvas.buffer_rgba())
        frames.append(Image.fromarray(rgba[..., :3].copy()))
    # one palette for all frames keeps the file small and the colours steady
    pal = frames[len(frames) // 2].quantize(colors=64, method=Image.Quantize.MEDIANCUT)
    frames = [f.quantize(palette=pal, dither=Image.Dither.NONE) for f in frames]
    times = view.times
    dt_ms = (times[1] - times[0]) * 1000.0 if len(times) > 1 else 100.0
    durations = [int(round(dt_ms))] * len(frames)
    durations[-1] += 800                                   # a pause on the final pose
    path = Path(path)
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=durations, loop=0,
                   optimize=False, disposal=1)
    return path
