"""Styles and the figure and axes helpers every plot of :mod:`.plots` uses."""
from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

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


#: plan and retimed durations differing by more than this (relative) get normalised time
TIME_SPLIT = 0.01


def _reference_duration(name, traj) -> float:
    """The duration a trajectory's time is measured against: its own, or for a tracked one
    the end of the reference it followed (the settle after it runs past t/T = 1)."""
    T = float(traj.duration)
    if name == "tracked":
        end = traj.meta.get("reference_end")
        if end is None and traj.meta.get("settle_s") is not None:
            end = T - float(traj.meta["settle_s"])
        if end is not None and float(end) > 0:
            T = float(end) - float(traj.t[0])
    return T if T > 0 else 1.0


def time_axis(items) -> tuple[dict, str]:
    """(name -> time scale, x label) for overlaid trajectories (``_styled`` items).

    Where the plan and the retimed trajectory last differently (toppra or a time-optimal
    retiming shortens or stretches the same path) they are drawn against normalised time
    t / T, each against its own duration (a tracked one against its reference's): the same
    path then starts and ends at the same x, so the two can be compared point by point,
    where on a common time axis one would be squeezed into part of the other's span.
    Otherwise (one duration, the usual case) time stays in seconds."""
    T = {n: _reference_duration(n, tr) for n, tr, _ in items}
    if "plan" in T and "retimed" in T and abs(T["plan"] - T["retimed"]) > TIME_SPLIT * max(
            T["plan"], T["retimed"]):
        label = "t / T  (" + ", ".join(f"{n} T = {v:.3g} s" for n, v in T.items()) + ")"
        return T, label
    return {n: 1.0 for n in T}, "t [s]"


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
