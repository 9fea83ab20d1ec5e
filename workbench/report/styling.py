"""Styles and the figure and axes helpers every plot of :mod:`.plots` uses."""
from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from ..text import safe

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
    "clearance": "no link geometry, or no exact clearance measured",
    "velocity_profile": "no phase plane: the run has no toppra retiming",
    "tracking": "no tracked trajectory with a reference",
    "ee_force": "no trajectory carries a nonzero tool force",
    "optima": "the starts found one local optimum (or the plan had one start)",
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


def time_axis(items) -> tuple[dict, str]:
    """(name -> time scale, x label) for overlaid trajectories (``_styled`` items): every
    trajectory against time in seconds (scale 1), the axis every check's ``when`` and every
    other plot is read in, so that "t = 0.518 s" of a check can be found on any plot. A
    retimed trajectory shorter than the plan ends earlier on the same axis."""
    return {n: 1.0 for n, _, _ in items}, "t [s]"


#: the colour of a check's time marker: failed, passed, not checked
CHECK_COLORS = {"fail": "#c62828", "pass": "#5f6b7a", "na": "#9aa5b1"}


def check_times(checks) -> list[tuple[float, str, str]]:
    """(t [s], check name, "pass" | "fail" | "na") of each check whose ``when`` is a finite
    time, sorted by time (``checks``: name -> verdict dict, as in ``metrics["checks"]``)."""
    out = []
    for name, c in (checks or {}).items():
        if not hasattr(c, "get"):
            continue
        when = c.get("when")
        if isinstance(when, bool) or not isinstance(when, (int, float, np.number)):
            continue
        if not np.isfinite(when):
            continue
        passed = c.get("passed")
        kind = ("na" if passed is None or c.get("checked", True) is False
                else "pass" if passed else "fail")
        out.append((float(when), safe(name), kind))
    return sorted(out)


def mark_check_times(axes, checks, *, label_axis=None) -> list:
    """A thin vertical line at each check's time on every axis of ``axes`` (a time axis in
    seconds), red where the check failed, grey otherwise; the check names written, small,
    at the top of ``label_axis`` (default the first axis), checks within 2 % of the span of
    each other on one label. Returns the proxy handle for a legend (one entry, "check
    time"), or [] without any."""
    marks = check_times(checks)
    axes = [ax for ax in axes if ax is not None]
    if not marks or not axes:
        return []
    for ax in axes:
        lo, hi = ax.get_xlim()
        for t, _, kind in marks:
            ax.axvline(t, color=CHECK_COLORS[kind], lw=0.9, ls=(0, (1, 2)), alpha=0.9,
                       zorder=1.5)
        ax.set_xlim(min(lo, min(m[0] for m in marks)), max(hi, max(m[0] for m in marks)))
    top = label_axis if label_axis is not None else axes[0]
    lo, hi = top.get_xlim()
    tol = 0.02 * max(hi - lo, 1e-9)
    groups: list[list] = []
    for m in marks:
        if groups and m[0] - groups[-1][0][0] <= tol:
            groups[-1].append(m)
        else:
            groups.append([m])
    for g in groups:
        kind = "fail" if any(m[2] == "fail" for m in g) else g[0][2]
        t = g[0][0]
        # downwards from the top, beside the line: on its right, on its left near the end
        side = "bottom" if t > lo + 0.92 * (hi - lo) else "top"
        top.text(t, 0.97, ", ".join(m[1] for m in g), rotation=90, rotation_mode="anchor",
                 ha="right", va=side, fontsize=6.5, color=CHECK_COLORS[kind],
                 transform=top.get_xaxis_transform(), clip_on=False, zorder=6)
    from matplotlib.lines import Line2D
    return [Line2D([], [], color=CHECK_COLORS["pass"], lw=0.9, ls=(0, (1, 2)),
                   label="check at its time (red: failed)")]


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
    """The unit of coordinate i (:attr:`Model.coordinate_units`; rad for a stand-in model)."""
    units = getattr(model, "coordinate_units", None)
    return units[i] if units is not None and i < len(units) else "rad"


def _joint_name(model, i: int) -> str:
    names = getattr(model, "joint_names", None) or []
    return safe(names[i]) if i < len(names) else f"q{i + 1}"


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


def declutter_texts(fig, axes) -> int:
    """Hide the text labels (``ax.texts``, annotations) of each axis that overlap a label
    drawn before them on the same axis, after a layout pass of ``fig`` (so the sizes are
    those of the saved figure). Returns how many were hidden."""
    fig.draw_without_rendering()
    renderer = _renderer(fig)
    hidden = 0
    for ax in axes:
        kept = []
        for txt in list(ax.texts):
            if not txt.get_visible() or not txt.get_text().strip():
                continue
            bb = _text_extent(ax, txt, renderer)
            if any(bb.overlaps(k) for k in kept):
                txt.set_visible(False)
                hidden += 1
            else:
                kept.append(bb)
    return hidden


def _text_extent(ax, txt, renderer):
    """The window extent of a text of ``ax``; of a 3-D axis' text at its projected
    position (a Text3D keeps its 2-D position only while it is drawn)."""
    if not hasattr(txt, "get_position_3d") or not hasattr(ax, "get_proj"):
        return txt.get_window_extent(renderer)
    from matplotlib import cbook
    from mpl_toolkits.mplot3d import proj3d
    x, y, _ = proj3d.proj_transform(*txt.get_position_3d(), ax.get_proj())
    with cbook._setattr_cm(txt, _x=x, _y=y):
        return txt.get_window_extent(renderer)


def _renderer(fig):
    """A renderer of ``fig`` for measuring text (an Agg canvas attached where the figure
    has none that renders)."""
    if not hasattr(fig.canvas, "get_renderer"):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        FigureCanvasAgg(fig)
    return fig.canvas.get_renderer()


def _legend(fig, axes_flat, extra_handles=(), loc="outside lower center", ncol=None):
    """One legend for the figure, from the labelled artists of all axes: as many columns
    (at most ``ncol``, default 6) as fit in the figure's width, so it is never clipped at
    its edges; long labels get one column each."""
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
    if not handles:
        return None
    labels = [safe(lb) for lb in labels]            # a user's name: no raw control bytes
    renderer = _renderer(fig)
    room = 0.97 * fig.bbox.width
    n = max(1, min(len(handles), ncol or 6))
    while True:
        leg = fig.legend(handles, labels, loc=loc, ncol=n, frameon=False, fontsize="small")
        if n == 1 or leg.get_window_extent(renderer).width <= room:
            return leg
        leg.remove()
        n -= 1


def plain(text) -> str:
    """A user string (a problem, joint or obstacle name) for a figure: control characters
    written as ``\\xNN`` (:func:`workbench.text.safe`), so that matplotlib never receives
    (nor warns with) a raw escape byte."""
    return safe(text)


def _title(fig, text, problem=None):
    name = getattr(problem, "name", None) if problem is not None else None
    text = plain(f"{text} — {name}" if name else text)
    fig.suptitle(text, fontsize="medium", fontweight="bold")
