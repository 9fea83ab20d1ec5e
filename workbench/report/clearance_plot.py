"""The clearance over time: the signed distance of the pairs that come closest (a link and an
obstacle, or two links), against the margin the plan keeps. Matplotlib's object-oriented
API on Agg figures, as the rest of :mod:`workbench.report`.

``series``: ``{(a, b): (t, d)}`` (or ``{"a – b": (t, d)}``), ``t`` the sample times (s) and
``d`` the signed distance (m, negative: penetration) of the pair named ``a`` and ``b`` on
them: the ``series`` of :func:`workbench.collision.verify.clearance_verdict` (measured once
by the checks, drawn here without measuring again), or ``Clearance.series(n=3)``.

The y axis is zoomed on the margin band: from below the lowest minimum (or zero) to a few
margins above the closest pair's minimum, so a 1 cm band is not squashed by a pair 0.5 m
away; pairs excluded from the verdict (within the margin at the start or the goal) are
named beneath the axis, never drawn as if they were violated.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np
from matplotlib.figure import Figure

from .styling import LIMIT_COLOR, _legend, _title, MAX_POINTS

PAIR_COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf",
               "#bcbd22"]
PENETRATION_COLOR = LIMIT_COLOR


def pair_label(a: str, b: str) -> str:
    """How a pair is named in the legend: ``a – b``."""
    return f"{a} – {b}"


def _shown(t: np.ndarray, d: np.ndarray, k: int) -> np.ndarray:
    """The indices drawn: every sample up to :data:`MAX_POINTS`, else a stride that keeps
    the minimum ``k`` and the last sample."""
    s = max(1, int(np.ceil(t.size / MAX_POINTS)))
    if s == 1:
        return np.arange(t.size)
    return np.unique(np.r_[np.arange(0, t.size, s), k, t.size - 1])


#: the y axis reaches this many margins above the closest pair's minimum
ZOOM_MARGINS = 4.0
EXCLUDED_COLOR = "#9e9e9e"


def _pair_key(key) -> tuple:
    """(a, b) of a series key: a tuple, or a string "a – b"."""
    if isinstance(key, str):
        a, sep, b = key.partition(" – ")
        return (a, b) if sep else (key, "")
    return tuple(key)


def y_range(dmins, margin: float, d_all=None) -> tuple[float, float]:
    """(low, high) of the clearance axis: half a unit below the lowest minimum (or zero) to
    :data:`ZOOM_MARGINS` units above the closest pair's minimum, no higher than half a unit
    above the largest distance drawn (``d_all``); the unit is the margin (a tenth of the
    largest distance drawn without one), so the margin band takes a visible part."""
    lo_min = min(dmins) if dmins else 0.0
    top = max(d_all) if d_all else lo_min
    unit = margin if margin > 0 else max(1e-3, 0.1 * (top - min(0.0, lo_min)))
    low = min(0.0, lo_min) - 0.5 * unit
    high = min(max(margin, lo_min) + ZOOM_MARGINS * unit, top + 0.5 * unit)
    return low, max(high, margin + unit)


def plot_clearance(ax, series: Mapping, margin: float, title=None, *, legend: bool = True,
                   excluded=()):
    """Draw the clearance of each pair on ``ax``: one line per pair, labelled ``a – b``; its
    minimum marked (a dot, annotated with value and time); the margin as a dashed line;
    where a pair goes below zero (penetration) the area between its line and zero shaded,
    and the region below zero tinted; the y range from :func:`y_range`. ``excluded``:
    records (a, b, why, min) of pairs the verdict leaves out, named in grey beneath the
    axis. Returns {(a, b): (t_min, d_min)} of the minima."""
    minima = {}
    dmins = []
    d_all = []
    for i, (key, (t, d)) in enumerate(series.items()):
        a, b = _pair_key(key)
        t = np.asarray(t, float).reshape(-1)
        d = np.asarray(d, float).reshape(-1)
        if t.size != d.size:
            raise ValueError(f"clearance series {pair_label(a, b)}: {t.size} times but "
                             f"{d.size} distances")
        if t.size == 0 or not np.isfinite(d).any():
            continue
        color = PAIR_COLORS[i % len(PAIR_COLORS)]
        k = int(np.nanargmin(d))
        idx = _shown(t, d, k)
        ax.plot(t[idx], d[idx], color=color, lw=1.4, label=pair_label(a, b))
        ax.scatter([t[k]], [d[k]], s=30, color=color, edgecolor="k", lw=0.6, zorder=4)
        ax.annotate(f"min {d[k]:.3g} m\nt = {t[k]:.3g} s", (t[k], d[k]),
                    textcoords="offset points", xytext=(6, -14 if d[k] >= margin else 6),
                    fontsize="x-small", color=color)
        if np.any(d < 0):
            ax.fill_between(t[idx], d[idx], 0.0, where=d[idx] < 0, interpolate=True,
                            color=PENETRATION_COLOR, alpha=0.35, lw=0)
        minima[(a, b)] = (float(t[k]), float(d[k]))
        dmins.append(float(d[k]))
        d_all.append(float(np.nanmax(d)))
    ax.axhline(margin, color=LIMIT_COLOR, ls="--", lw=1.0, label=f"margin {margin:g} m")
    low, high = y_range(dmins, float(margin), d_all)
    if min(dmins, default=0.0) < 0:
        ax.axhspan(low - (high - low), 0.0, color=PENETRATION_COLOR, alpha=0.08, lw=0,
                   label="penetration (d < 0)")
    ax.set_ylim(low, high)
    ex = [e for e in excluded]
    if ex:
        ax.text(0.0, -0.16, "excluded (within the margin at the start or the goal; not "
                "checked): " + "; ".join(f"{e[0]} – {e[1]} ({e[3] * 1e3:.1f} mm)" for e in ex),
                transform=ax.transAxes, fontsize="x-small", color=EXCLUDED_COLOR,
                va="top", ha="left", wrap=True)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("clearance d [m]")
    ax.grid(True, alpha=0.3)
    if title:
        ax.set_title(title, fontsize="small")
    if legend:
        ax.legend(fontsize="x-small", frameon=False, loc="best")
    return minima


def clearance_figure(series: Mapping, margin: float, *, title: str | None = None,
                     problem=None, excluded=()) -> Figure:
    """A figure of :func:`plot_clearance` (not registered with pyplot), its legend below."""
    fig = Figure(figsize=(7.5, 3.8), layout="constrained")
    ax = fig.subplots()
    plot_clearance(ax, series, margin, legend=False, excluded=excluded)
    _title(fig, title or "Clearance of the closest pairs", problem)
    _legend(fig, [ax], ncol=min(len(series) + 1, 4))
    return fig


def clearance_series(clearance, n: int = 3) -> dict:
    """``{(a, b): (t, d)}`` of the ``n`` closest pairs of an exact ``Clearance``
    (:mod:`workbench.collision.exact`: ``series(n)`` gives the distances, ``t`` the
    times); the verdict of :func:`~workbench.collision.verify.clearance_verdict` gives its
    ``series`` (measured once there); a dict already in that form is returned as it is."""
    if isinstance(clearance, Mapping):
        if "series" in clearance and "pairs" in clearance:
            return {_pair_key(k): v for k, v in dict(clearance["series"]).items()}
        return dict(clearance)
    t = np.asarray(clearance.t, float)
    out = {}
    for pair, d in clearance.series(n=n).items():
        out[pair] = d if isinstance(d, tuple) else (t, np.asarray(d, float))
    return out


def clearance(trajs: Mapping, model, *, clearance=None, clearance_margin=None, problem=None,
              n_pairs: int = 3, **_) -> Figure | None:
    """The report plot (signature of :data:`workbench.report.plots.PLOT_FUNCTIONS`):
    context ``clearance``, an exact ``Clearance`` (or a ``{(a, b): (t, d)}`` dict);
    the margin: ``clearance_margin`` (m), else the Clearance's ``margin``, else
    ``problem.checks.min_clearance``, else 0. None without clearance data."""
    if clearance is None:
        return None
    series = clearance_series(clearance, n_pairs)
    if not series:
        return None
    excluded = []
    if isinstance(clearance, Mapping) and "pairs" in clearance:
        excluded = [(r["a"], r["b"], r.get("why", ""), float(r["min"]))
                    for r in clearance["pairs"] if r.get("status") == "excluded"]
    margin = clearance_margin
    if margin is None:
        margin = getattr(clearance, "margin", None)
    if margin is None:
        checks = getattr(problem, "checks", None) if problem is not None else None
        margin = getattr(checks, "min_clearance", None) if checks is not None else None
    return clearance_figure(series, 0.0 if margin is None else float(margin), problem=problem,
                            excluded=excluded)
