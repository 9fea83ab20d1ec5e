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
"""
from __future__ import annotations

import math
from typing import Callable

import casadi as ca
import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Polygon

# -- styles -----------------------------------------------------------------------------
STYLES = {
    "plan": dict(color="#1f77b4", ls="--", lw=1.6, label="plan"),
    "retimed": dict(color="#ff7f0e", ls="-.", lw=1.6, label="retimed"),
    "tracked": dict(color="#2ca02c", ls="-", lw=1.3, label="tracked"),
}
_EXTRA_COLORS = ["#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"]
LIMIT_COLOR = "#d62728"
MAX_POINTS = 4000          # plotted samples per series (a 1 kHz simulation is decimated)

WHY_EMPTY = {
    "joints": "no trajectory",
    "torques": "no trajectory carries joint torques",
    "phase": "no trajectory",
    "ee_path": "the model has no tool (end-effector) position",
    "velocity_profile": "no phase plane: the run has no toppra retiming",
    "tracking": "no tracked trajectory with a reference",
    "ee_force": "no trajectory carries a nonzero tool force",
}


def style(name: str, i: int = 0) -> dict:
    """Line style of the trajectory ``name`` (plan dashed, retimed dash-dot, tracked solid)."""
    if name in STYLES:
        return dict(STYLES[name])
    return dict(color=_EXTRA_COLORS[i % len(_EXTRA_COLORS)], ls=":", lw=1.4, label=name)


def _styled(trajs: dict):
    """(name, traj, style) for the non-empty trajectories, in a stable order."""
    order = {"plan": 0, "retimed": 1, "tracked": 2}
    names = sorted((n for n, t in trajs.items() if t is not None and len(t) > 0),
                   key=lambda n: (order.get(n, 3), n))
    return [(n, trajs[n], style(n, i)) for i, n in enumerate(names)]


def _stride(K: int) -> int:
    return max(1, int(math.ceil(K / MAX_POINTS)))


def _new_figure(nrows: int, ncols: int, width: float, row_height: float, *, sharex=False,
                squeeze=False, max_height: float = 16.0, **kw):
    height = min(max_height, 0.8 + row_height * nrows)
    fig = Figure(figsize=(width, height), layout="constrained", **kw)
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=squeeze)
    return fig, axes


def _limits(model, limits=None):
    return limits if limits is not None else getattr(model, "limits", None)


def _unit(model, i: int) -> str:
    types = getattr(model, "joint_types", None) or []
    return "m" if i < len(types) and types[i] == "prismatic" else "rad"


def _joint_name(model, i: int) -> str:
    names = getattr(model, "joint_names", None) or []
    return names[i] if i < len(names) else f"q{i + 1}"


def _actuator_names(model) -> list[str]:
    """One label per actuator: the joint its column of B drives, else u_j."""
    nu = int(getattr(model, "nu", 0))
    B = getattr(model, "B", None)
    out = []
    for j in range(nu):
        label = f"u{j + 1}"
        if B is not None:
            col = np.abs(np.asarray(B)[:, j])
            if np.count_nonzero(col) == 1:
                label = _joint_name(model, int(np.argmax(col)))
        out.append(label)
    return out


def _band(ax, lo=None, hi=None, *, orient="h", label=None, reach=math.inf):
    """Shade what lies beyond the limits [lo, hi] (finite ones only), keeping the view on
    the data but widening it so a limit is in sight — unless it lies more than ``reach``
    data spans away (then the view stays on the data and the limit is off-scale)."""
    get, set_ = (ax.get_ylim, ax.set_ylim) if orient == "h" else (ax.get_xlim, ax.set_xlim)
    a, b = get()
    span = max(b - a, 1e-9)
    lo = lo if lo is not None and np.isfinite(lo) and lo > a - reach * span else None
    hi = hi if hi is not None and np.isfinite(hi) and hi < b + reach * span else None
    finite = [v for v in (lo, hi) if v is not None]
    if not finite:
        return False
    a = min(a, min(finite) - 0.05 * span) if lo is not None and np.isfinite(lo) else a
    b = max(b, max(finite) + 0.05 * span) if hi is not None and np.isfinite(hi) else b
    span = b - a
    a, b = a - 0.02 * span, b + 0.02 * span
    span_fn = ax.axhspan if orient == "h" else ax.axvspan
    line_fn = ax.axhline if orient == "h" else ax.axvline
    first = True
    if lo is not None and np.isfinite(lo):
        span_fn(a - span, lo, color=LIMIT_COLOR, alpha=0.10, lw=0)
        line_fn(lo, color=LIMIT_COLOR, lw=0.9, label=label if first else None)
        first = False
    if hi is not None and np.isfinite(hi):
        span_fn(hi, b + span, color=LIMIT_COLOR, alpha=0.10, lw=0)
        line_fn(hi, color=LIMIT_COLOR, lw=0.9, label=label if first else None)
    set_(a, b)
    return True


def _legend(fig, axes_flat, extra_handles=(), loc="outside lower center", ncol=None):
    """One legend for the figure, from the labelled artists of all axes."""
    seen, handles, labels = set(), [], []
    for ax in axes_flat:
        for h, l in zip(*ax.get_legend_handles_labels()):
            if l and not l.startswith("_") and l not in seen:
                seen.add(l)
                handles.append(h)
                labels.append(l)
    for h in extra_handles:
        if h.get_label() not in seen:
            seen.add(h.get_label())
            handles.append(h)
            labels.append(h.get_label())
    if handles:
        fig.legend(handles, labels, loc=loc, ncol=ncol or min(len(handles), 6), frameon=False,
                   fontsize="small")


def _title(fig, text, problem=None):
    name = getattr(problem, "name", None) if problem is not None else None
    fig.suptitle(f"{text} — {name}" if name else text, fontsize="medium", fontweight="bold")


# -- forward kinematics -----------------------------------------------------------------
def tool_positions(model, q: np.ndarray) -> np.ndarray | None:
    """(dim, K) tool positions fk(q) for q (nq, K), or None when the model has no tool."""
    fk = getattr(model, "fk", None)
    if fk is None:
        return None
    q = np.asarray(q, float).reshape(getattr(model, "nq", q.shape[0]), -1)
    try:
        out = fk.map(q.shape[1])(q)
    except AttributeError:      # a plain Python callable
        out = np.column_stack([np.asarray(fk(q[:, k]), float).reshape(-1)
                               for k in range(q.shape[1])])
    return np.asarray(out, float).reshape(-1, q.shape[1])


def link_points(model, q: np.ndarray) -> np.ndarray | None:
    """(K, dim, n_points) joint and tool positions along the chain for q (nq, K), from the
    model's optional ``link_points`` (q -> (dim, n_points)); None where it has none."""
    lp = getattr(model, "link_points", None)
    if lp is None:
        return None
    q = np.asarray(q, float).reshape(getattr(model, "nq", q.shape[0]), -1)
    if isinstance(lp, ca.Function) and q.shape[1] > 1:
        out = np.asarray(lp.map(q.shape[1])(q), float)     # (dim, n_points * K)
        return out.reshape(out.shape[0], q.shape[1], -1).transpose(1, 0, 2)
    pts = []
    for k in range(q.shape[1]):
        p = np.asarray(lp(q[:, k]), float)
        if p.ndim == 1:
            p = p.reshape(-1, 1)
        if p.shape[0] not in (2, 3) and p.shape[1] in (2, 3):
            p = p.T
        pts.append(p)
    return np.stack(pts)


# -- scene: obstacles, waypoints, contact surface ---------------------------------------
def _task(problem):
    return getattr(problem, "task", None) if problem is not None else None


def scene_points(problem, model, dim: int) -> np.ndarray:
    """(dim, n) points the scene must show (obstacle extents, waypoints, contact points)."""
    task = _task(problem)
    pts = []
    if task is None:
        return np.zeros((dim, 0))
    for ob in getattr(task, "obstacles", []) or []:
        b = ob.ball
        c = np.asarray(b.center, float)
        if c.size == dim:
            for s in (-1, 1):
                for i in range(dim):
                    e = np.zeros(dim)
                    e[i] = s * b.radius
                    pts.append(c + e)
    for wp in getattr(task, "waypoints", []) or []:
        p = _waypoint_position(wp, model)
        if p is not None and p.size == dim:
            pts.append(p)
    contact = getattr(task, "contact", None)
    if contact is not None:
        pts.append(np.asarray(contact.surface.point, float)[:dim])
        if contact.press is not None and contact.press.at is not None:
            pts.append(np.asarray(contact.press.at, float)[:dim])
    return np.array(pts, float).T.reshape(dim, -1) if pts else np.zeros((dim, 0))


def _waypoint_position(wp, model):
    if getattr(wp, "ee", None) is not None:
        return np.asarray(wp.ee, float)
    if getattr(wp, "q", None) is not None:
        q = np.asarray(wp.q, float).reshape(-1, 1)
        if q.shape[0] == getattr(model, "nq", -1):
            p = tool_positions(model, q)
            return None if p is None else p[:, 0]
    return None


def draw_scene_2d(ax, problem, model, bounds):
    """Obstacles (circles), waypoints (with their tolerance), the contact surface (a line
    with the solid side hatched) and the press point, on a planar axis. ``bounds``:
    (xmin, xmax, ymin, ymax) the scene should cover."""
    task = _task(problem)
    if task is None:
        return
    for k, ob in enumerate(getattr(task, "obstacles", []) or []):
        b = ob.ball
        if len(b.center) != 2:
            continue
        ax.add_patch(Circle(b.center, b.radius, facecolor="#7f7f7f", alpha=0.35,
                            edgecolor="#404040", lw=1.0, label="obstacle" if k == 0 else None))
    for k, wp in enumerate(getattr(task, "waypoints", []) or []):
        p = _waypoint_position(wp, model)
        if p is None or p.size != 2:
            continue
        ax.plot(p[0], p[1], marker="D", ms=7, color="#9467bd", ls="none",
                label="waypoint" if k == 0 else None, zorder=5)
        ax.annotate(f"t={wp.t:g}", p, textcoords="offset points", xytext=(6, 6),
                    fontsize="x-small", color="#9467bd")
        if wp.tol > 0:
            ax.add_patch(Circle(p, wp.tol, fill=False, ls=":", edgecolor="#9467bd"))
    contact = getattr(task, "contact", None)
    if contact is not None and len(contact.surface.point) == 2:
        p0 = np.asarray(contact.surface.point, float)
        n = np.asarray(contact.surface.normal, float)
        tng = np.array([-n[1], n[0]])
        xmin, xmax, ymin, ymax = bounds
        corners = np.array([[xmin, ymin], [xmin, ymax], [xmax, ymin], [xmax, ymax]])
        along = (corners - p0) @ tng
        a0, a1 = along.min(), along.max()
        size = max(xmax - xmin, ymax - ymin)
        depth = 0.06 * size
        line = np.array([p0 + a0 * tng, p0 + a1 * tng])
        solid = np.array([p0 + a0 * tng, p0 + a1 * tng, p0 + a1 * tng - depth * n,
                          p0 + a0 * tng - depth * n])
        ax.add_patch(Polygon(solid, closed=True, facecolor="#c7a27c", alpha=0.5,
                             hatch="///", edgecolor="#8c6d4f", lw=0))
        ax.plot(line[:, 0], line[:, 1], color="#8c6d4f", lw=2, label="contact surface")
        press = contact.press
        if press is not None and press.at is not None:
            at = np.asarray(press.at, float)
            ax.plot(at[0], at[1], marker="v", ms=9, color="#d62728", ls="none",
                    label=f"press {press.force:g} N, t∈[{press.start:g}, {press.end:g}] s",
                    zorder=6)


def _sphere(ax, center, r, **kw):
    u, v = np.mgrid[0:2 * np.pi:16j, 0:np.pi:9j]
    ax.plot_wireframe(center[0] + r * np.cos(u) * np.sin(v), center[1] + r * np.sin(u) * np.sin(v),
                      center[2] + r * np.cos(v), **kw)


def draw_scene_3d(ax, problem, model, bounds):
    """The same scene on a 3-D axis: obstacles as wire spheres, the surface as a plane."""
    task = _task(problem)
    if task is None:
        return
    for k, ob in enumerate(getattr(task, "obstacles", []) or []):
        b = ob.ball
        if len(b.center) == 3:
            _sphere(ax, np.asarray(b.center, float), b.radius, color="#7f7f7f", lw=0.5,
                    alpha=0.6, label="obstacle" if k == 0 else None)
    for k, wp in enumerate(getattr(task, "waypoints", []) or []):
        p = _waypoint_position(wp, model)
        if p is not None and p.size == 3:
            ax.scatter(*p, marker="D", s=36, color="#9467bd",
                       label="waypoint" if k == 0 else None)
    contact = getattr(task, "contact", None)
    if contact is not None and len(contact.surface.point) == 3:
        p0 = np.asarray(contact.surface.point, float)
        n = np.asarray(contact.surface.normal, float)
        a = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
        a /= np.linalg.norm(a)
        b = np.cross(n, a)
        lo, hi = np.asarray(bounds[0]), np.asarray(bounds[1])
        c = 0.5 * (lo + hi)
        c = c - np.dot(c - p0, n) * n            # centre projected onto the plane
        h = 0.6 * float(np.max(hi - lo))
        g = np.linspace(-h, h, 2)
        A, Bm = np.meshgrid(g, g)
        P = c[:, None, None] + a[:, None, None] * A + b[:, None, None] * Bm
        ax.plot_surface(P[0], P[1], P[2], color="#c7a27c", alpha=0.35, lw=0)
        press = contact.press
        if press is not None and press.at is not None:
            ax.scatter(*np.asarray(press.at, float), marker="v", s=50, color="#d62728",
                       label=f"press {press.force:g} N")


# -- the plots --------------------------------------------------------------------------
def joints(trajs: dict, model, *, limits=None, problem=None, **_) -> Figure | None:
    """q and q̇ of every joint against time, one row per joint, the trajectories overlaid,
    the region beyond each joint's position and speed limit shaded red."""
    items = _styled(trajs)
    if not items:
        return None
    lim = _limits(model, limits)
    nq = int(model.nq)
    fig, axes = _new_figure(nq, 2, 10.0, 1.9, sharex="col", max_height=18)
    for i in range(nq):
        axq, axd = axes[i]
        for name, tr, st in items:
            s = _stride(len(tr))
            axq.plot(tr.t[::s], tr.q[i, ::s], **st)
            axd.plot(tr.t[::s], tr.dq[i, ::s], **st)
        u = _unit(model, i)
        axq.set_ylabel(f"{_joint_name(model, i)}\nq [{u}]")
        axd.set_ylabel(f"q̇ [{u}/s]")
        if lim is not None:
            _band(axq, lim.q_lower[i], lim.q_upper[i], label="limit")
            _band(axd, -lim.dq_max[i], lim.dq_max[i], label="limit")
        for ax in (axq, axd):
            ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    axes[-1, 1].set_xlabel("t [s]")
    axes[0, 0].set_title("position", fontsize="small")
    axes[0, 1].set_title("velocity", fontsize="small")
    _title(fig, "Joint positions and velocities", problem)
    _legend(fig, axes.ravel())
    return fig


def _torque_series(name, tr):
    """[(label suffix, (nu, K) array, is_applied)] the trajectory shows."""
    out = []
    cmd = tr.extra.get("tau_cmd")
    app = tr.extra.get("tau_applied")
    if cmd is not None:
        out.append(("commanded", cmd, False))
    if app is not None:
        out.append(("applied", app, True))
    if not out and tr.tau is not None:
        out.append(("", tr.tau, name == "tracked"))
    return out


def torques(trajs: dict, model, *, limits=None, problem=None, **_) -> Figure | None:
    """Actuator inputs against time, one row per actuator: the planned and retimed τ, the
    tracking controller's commanded τ and the applied (saturated) τ, with ±τ_max."""
    items = [(n, tr, st, _torque_series(n, tr)) for n, tr, st in _styled(trajs)]
    items = [it for it in items if it[3]]
    if not items:
        return None
    lim = _limits(model, limits)
    nu = max(s[1].shape[0] for it in items for s in it[3])
    labels = _actuator_names(model)
    fig, axes = _new_figure(nu, 1, 7.5, 2.0, sharex=True)
    for j in range(nu):
        ax = axes[j, 0]
        for name, tr, st, series in items:
            s = _stride(len(tr))
            for suffix, arr, applied in series:
                if j >= arr.shape[0]:
                    continue
                kw = dict(st)
                kw["label"] = f"{name} {suffix}".strip()
                if suffix == "commanded":
                    kw.update(ls=":", lw=1.1, color="#17becf")
                elif suffix == "applied" or applied:
                    kw.update(ls="-")
                ax.plot(tr.t[::s], arr[j, ::s], **kw)
        if lim is not None and j < len(lim.tau_max):
            _band(ax, -lim.tau_max[j], lim.tau_max[j], label="limit")
        unit = "N" if j < len(labels) and _is_prismatic_actuator(model, j) else "N·m"
        ax.set_ylabel(f"{labels[j] if j < len(labels) else f'u{j + 1}'}\nτ [{unit}]")
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    _title(fig, "Actuator torques", problem)
    _legend(fig, axes.ravel())
    return fig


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
        for name, tr, st in items:
            s = _stride(len(tr))
            ax.plot(tr.q[i, ::s], tr.dq[i, ::s], **st)
            ax.plot(tr.q[i, 0], tr.dq[i, 0], "o", color=st["color"], ms=5, mfc="none")
            ax.plot(tr.q[i, -1], tr.dq[i, -1], "x", color=st["color"], ms=6)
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


def _equal_bounds(pts: np.ndarray, pad: float = 0.08):
    """(lo, hi) (dim,) of a cube-ish box around pts (dim, n)."""
    lo, hi = np.nanmin(pts, axis=1), np.nanmax(pts, axis=1)
    span = max(float(np.max(hi - lo)), 1e-3)
    c = 0.5 * (lo + hi)
    half = 0.5 * span * (1 + 2 * pad)
    return c - half, c + half


def ee_path(trajs: dict, model, *, problem=None, **_) -> Figure | None:
    """The tool's path in the workspace (fk of each trajectory), with the obstacles,
    waypoints, contact surface and press point; the robot's start and end poses faint
    where the model gives its joint positions (``link_points``). A spatial tool is shown
    in 3-D and in its top (x–y) and side (x–z) views."""
    items = _styled(trajs)
    if not items or getattr(model, "fk", None) is None:
        return None
    paths = []
    for name, tr, st in items:
        s = _stride(len(tr))
        idx = np.r_[np.arange(0, len(tr), s), len(tr) - 1]
        p = tool_positions(model, tr.q[:, idx])
        if p is not None:
            paths.append((name, tr, st, p))
    if not paths:
        return None
    dim = paths[0][3].shape[0]
    poses = []
    ref = paths[0][1]
    lp = link_points(model, ref.q[:, [0, -1]])
    if lp is not None and lp.shape[1] == dim:
        poses = [("start", lp[0]), ("end", lp[1])]
    allpts = np.hstack([p for *_, p in paths] + [scene_points(problem, model, dim)]
                       + [pp for _, pp in poses])
    lo, hi = _equal_bounds(allpts)
    if dim == 2:
        fig = Figure(figsize=(7.5, 6.6), layout="constrained")
        ax = fig.subplots()
        for label, pts in poses:
            ax.plot(pts[0], pts[1], "-o", color="#555555", alpha=0.35 if label == "start" else 0.6,
                    lw=3, ms=4, label=f"robot at {label}", zorder=1)
        draw_scene_2d(ax, problem, model, (lo[0], hi[0], lo[1], hi[1]))
        for name, tr, st, p in paths:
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
        gs = fig.add_gridspec(1, 3, width_ratios=[1.25, 1, 1])
        ax3 = fig.add_subplot(gs[0, 0], projection="3d")
        axt = fig.add_subplot(gs[0, 1])
        axs = fig.add_subplot(gs[0, 2])
        for label, pts in poses:
            ax3.plot(*pts, "-o", color="#555555", alpha=0.5, lw=2.5, ms=3,
                     label=f"robot at {label}")
            axt.plot(pts[0], pts[1], "-o", color="#555555", alpha=0.4, lw=2.5, ms=3)
            axs.plot(pts[0], pts[2], "-o", color="#555555", alpha=0.4, lw=2.5, ms=3)
        draw_scene_3d(ax3, problem, model, (lo, hi))
        _draw_scene_projection(axt, problem, model, (0, 1))
        _draw_scene_projection(axs, problem, model, (0, 2))
        for name, tr, st, p in paths:
            ax3.plot(p[0], p[1], p[2], **st)
            ax3.scatter(*p[:, 0], marker="o", color=st["color"], s=20)
            for ax, (a, b) in ((axt, (0, 1)), (axs, (0, 2))):
                ax.plot(p[a], p[b], **st)
                ax.plot(p[a, 0], p[b, 0], "o", color=st["color"], mfc="none", ms=6)
                ax.plot(p[a, -1], p[b, -1], "x", color=st["color"], ms=7)
        ax3.set_xlim(lo[0], hi[0])
        ax3.set_ylim(lo[1], hi[1])
        ax3.set_zlim(lo[2], hi[2])
        ax3.set_box_aspect((1, 1, 1))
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
    _title(fig, "Tool path in the workspace", problem)
    marks = [Line2D([], [], marker="o", mfc="none", color="k", ls="none", label="start"),
             Line2D([], [], marker="x", color="k", ls="none", label="end")]
    _legend(fig, axes_for_legend, marks, ncol=4)
    return fig


def _draw_scene_projection(ax, problem, model, axes_ij):
    """A 3-D scene projected onto the coordinate plane axes_ij (spheres become discs)."""
    task = _task(problem)
    if task is None:
        return
    a, b = axes_ij
    for ob in getattr(task, "obstacles", []) or []:
        ball = ob.ball
        if len(ball.center) == 3:
            ax.add_patch(Circle((ball.center[a], ball.center[b]), ball.radius,
                                facecolor="#7f7f7f", alpha=0.35, edgecolor="#404040"))
    for wp in getattr(task, "waypoints", []) or []:
        p = _waypoint_position(wp, model)
        if p is not None and p.size == 3:
            ax.plot(p[a], p[b], "D", color="#9467bd", ms=6)
    contact = getattr(task, "contact", None)
    if contact is not None and len(contact.surface.point) == 3:
        n = np.asarray(contact.surface.normal, float)
        p0 = np.asarray(contact.surface.point, float)
        if abs(n[3 - a - b]) > 0.99:       # the plane is seen edge-on only in other views
            return
        # the plane's trace in this view: points x with n·(x - p0) = 0 and the third
        # coordinate at p0's value
        t2 = np.array([-n[b], n[a]])
        if np.linalg.norm(t2) < 1e-9:
            return
        t2 /= np.linalg.norm(t2)
        c = np.array([p0[a], p0[b]])
        L = 10.0
        ax.plot([c[0] - L * t2[0], c[0] + L * t2[0]], [c[1] - L * t2[1], c[1] + L * t2[1]],
                color="#8c6d4f", lw=2)
        if contact.press is not None and contact.press.at is not None:
            at = contact.press.at
            ax.plot(at[a], at[b], "v", color="#d62728", ms=8)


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
    for i, c in enumerate(labels):
        axa.axvspan(edges[i], edges[i + 1], color=colors[c], lw=0)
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


def tracking(trajs: dict, model, *, problem=None, **_) -> Figure | None:
    """Tracking errors of the simulated trajectory, q − q_ref and q̇ − q̇_ref per joint, with
    the tracking-error limit of the checks."""
    tr = trajs.get("tracked")
    if tr is None or len(tr) == 0:
        return None
    qr, dqr = _reference(trajs, problem, tr)
    if qr is None:
        return None
    e = tr.q - qr
    ed = tr.dq - dqr if dqr is not None else None
    nq = e.shape[0]
    fig, axes = _new_figure(2 if ed is not None else 1, 1, 7.5, 2.4, sharex=True)
    s = _stride(len(tr))
    cmap = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf",
            "#bcbd22", "#7f7f7f", "#d62728"]
    ax = axes[0, 0]
    for i in range(nq):
        k = int(np.argmax(np.abs(e[i])))
        ax.plot(tr.t[::s], e[i, ::s], color=cmap[i % len(cmap)], lw=1.2,
                label=f"{_joint_name(model, i)} (max |e| {abs(e[i, k]):.2g} at t={tr.t[k]:.2f} s)")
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
            axd.plot(tr.t[::s], ed[i, ::s], color=cmap[i % len(cmap)], lw=1.0)
        axd.axhline(0, color="k", lw=0.6)
        axd.set_ylabel("q̇ − q̇_ref [" + "/".join(sorted(u + "/s" for u in units)) + "]")
        axd.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    ctrl = getattr(getattr(problem, "track", None), "controller", None) if problem else None
    _title(fig, "Tracking error" + (f" ({ctrl})" if ctrl else ""), problem)
    _legend(fig, [ax], ncol=min(nq + 1, 3))
    return fig


def ee_force(trajs: dict, model, *, limits=None, problem=None, **_) -> Figure | None:
    """The force on the tool: the simulated contact force f_ee and its estimate f̂ = (Jᵀ)⁺ τ
    read back through the Jacobian transpose, magnitude against the limit, then per
    component; and σ_min(J), which says how well conditioned that estimate is."""
    lim = _limits(model, limits)
    fmax = getattr(lim, "ee_force_max", np.inf) if lim is not None else np.inf
    chk = _check_limit(problem, "max_ee_force")
    task = _task(problem)
    # a force that is zero throughout is worth a plot only where force is part of the task
    expected = (np.isfinite(fmax) or chk is not None or getattr(task, "contact", None) is not None
                or getattr(task, "ee_load", None) is not None)

    def carries(tr):
        fs = [f for f in (tr.f_ee, tr.f_ee_hat) if f is not None]
        return bool(fs) and (expected or any(np.any(np.abs(f) > 1e-9) for f in fs))
    items = [(n, tr, st) for n, tr, st in _styled(trajs) if carries(tr)]
    if not items:
        return None
    have_sv = any("sv" in tr.extra for _, tr, _ in items)
    dim = max((tr.f_ee if tr.f_ee is not None else tr.f_ee_hat).shape[0] for _, tr, _ in items)
    nrows = 2 + (1 if have_sv else 0)
    fig, axes = _new_figure(nrows, 1, 7.5, 2.3, sharex=True)
    axn, axc = axes[0, 0], axes[1, 0]
    comp_ls = ["-", "--", ":"]
    for name, tr, st in items:
        s = _stride(len(tr))
        for key, label, lw, alpha in (("f_ee", "true", 1.8, 1.0), ("f_ee_hat", "Jᵀ estimate", 1.1, 0.9)):
            f = getattr(tr, key)
            if f is None:
                continue
            kw = dict(st)
            kw.update(label=f"{name} {label}", lw=lw, alpha=alpha,
                      ls="-" if key == "f_ee" else "--", zorder=3 if key == "f_ee" else 2)
            if key == "f_ee_hat":
                kw["color"] = "#17becf" if name == "tracked" else kw["color"]
            axn.plot(tr.t[::s], np.linalg.norm(f[:, ::s], axis=0), **kw)
            for c in range(f.shape[0]):
                axc.plot(tr.t[::s], f[c, ::s], color=kw["color"], lw=lw * 0.8, alpha=alpha,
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
    axn.set_ylabel("|f| [N]")
    axc.set_ylabel("f components [N]")
    axc.axhline(0, color="k", lw=0.5)
    for ax in (axn, axc):
        ax.grid(True, alpha=0.3)
    axc.legend(fontsize="x-small", frameon=False, loc="best", ncol=min(dim, 3))
    if have_sv:
        axs = axes[2, 0]
        for name, tr, st in items:
            sv = tr.extra.get("sv")
            if sv is None:
                continue
            s = _stride(len(tr))
            axs.plot(tr.t[::s], np.min(sv[:, ::s], axis=0), color=st["color"], lw=1.2,
                     label=f"{name} σ_min(J)")
        axs.set_ylabel("σ_min(J) [m]")
        axs.set_ylim(bottom=0)
        axs.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    _title(fig, "Tool force: true and read back through Jᵀ", problem)
    _legend(fig, [axn] + ([axes[2, 0]] if have_sv else []), ncol=3)
    return fig


PLOT_FUNCTIONS: dict[str, Callable[..., Figure | None]] = {
    "joints": joints,
    "torques": torques,
    "phase": phase,
    "ee_path": ee_path,
    "velocity_profile": velocity_profile,
    "tracking": tracking,
    "ee_force": ee_force,
}


def compare_plot(trajs: dict, out_path) -> "Path":
    """Overlay of q and τ of several runs (label -> Trajectory), written to ``out_path``."""
    from pathlib import Path

    from matplotlib.figure import Figure
    trajs = {k: v for k, v in trajs.items() if v is not None}
    nq = max((t.q.shape[0] for t in trajs.values()), default=1)
    fig = Figure(figsize=(10, 2.4 * nq + 1), constrained_layout=True)
    axes = fig.subplots(nq, 2, squeeze=False)
    for label, tr in trajs.items():
        for i in range(tr.q.shape[0]):
            axes[i, 0].plot(tr.t, tr.q[i], label=label)
            if tr.tau is not None and i < tr.tau.shape[0]:
                axes[i, 1].plot(tr.t, tr.tau[i], label=label)
    for i in range(nq):
        axes[i, 0].set_ylabel(f"q[{i}]")
        axes[i, 1].set_ylabel(f"tau[{i}]")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=7)
    out_path = Path(out_path)
    fig.savefig(out_path, dpi=90)
    return out_path
