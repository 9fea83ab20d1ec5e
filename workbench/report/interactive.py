"""The report's interactive time plots (vendored uPlot, ``static/uPlot.iife.min.js``, inline in
the page): joint positions, velocities and actuator inputs of each trajectory against their
limits, and the clearance of the closest pairs against the margin. Drag to zoom, wheel to
zoom about the cursor, shift-drag (or the middle button) to pan, double-click to reset; the
legend shows each series' value (the joint, its limit) under the cursor.

:func:`plot_data` returns ``{"trajectories": {name: {"t": [...], "q": [[...] per joint],
"dq", "tau"}}, "joints": [...], "actuators": [...], "limits": {"q": [[lo, hi]], "dq":
[max], "tau": [max]}, "clearance": {"t": [...], "pairs": {"a – b": [...]}, "margin": m}}``,
each series at most :data:`MAX_POINTS` samples; :func:`plots_section` writes the section.
The static PNGs of the plots stay (``plots/``, print).
"""
from __future__ import annotations

import math

import numpy as np

from .markup import esc, script_json
from .styling import _actuator_names, _joint_name

MAX_POINTS = 600

__all__ = ["plot_data", "plots_section", "MAX_POINTS"]


def _idx(n: int, keep: int | None = None) -> np.ndarray:
    if n <= MAX_POINTS:
        return np.arange(n)
    idx = np.linspace(0, n - 1, MAX_POINTS).round().astype(int)
    if keep is not None:
        idx = np.union1d(idx, [keep])
    return np.unique(idx)


def _num(x, digits=6):
    """Finite floats to ``digits`` significant digits, None elsewhere (JSON has no NaN)."""
    out = []
    for v in np.asarray(x, float).reshape(-1):
        out.append(float(f"{v:.{digits}g}") if math.isfinite(v) else None)
    return out


def _lim(vals, n):
    vals = [] if vals is None else list(np.asarray(vals, float).reshape(-1))
    return [(float(v) if math.isfinite(v) else None) for v in vals[:n]] + [None] * (n - len(vals))


def plot_data(trajs, model, limits=None, clearance=None) -> dict | None:
    """The plots' data (see the module docstring), None without a trajectory.
    ``clearance``: ``{"series": {"a – b": (t, d)}, "margin": m}`` (the verdict's, measured
    once by the checks)."""
    trajs = {k: v for k, v in (trajs or {}).items() if v is not None
             and k in ("plan", "retimed", "tracked")}
    if not trajs:
        return None
    nq = int(model.nq)
    out = {"trajectories": {}, "joints": [_joint_name(model, i) for i in range(nq)],
           "actuators": list(_actuator_names(model)), "limits": {}}
    for name, tr in trajs.items():
        t = np.asarray(tr.t, float)
        idx = _idx(t.size)
        rec = {"t": _num(t[idx], 8)}
        for key in ("q", "dq", "tau"):
            a = getattr(tr, key, None)
            if a is None:
                continue
            a = np.asarray(a, float)
            if a.ndim != 2 or a.shape[1] != t.size:
                continue
            rec[key] = [_num(row[idx]) for row in a]
        out["trajectories"][name] = rec
    if limits is not None:
        lo, hi = _lim(getattr(limits, "q_lower", None), nq), _lim(getattr(limits, "q_upper", None), nq)
        out["limits"] = {"q": [[a, b] for a, b in zip(lo, hi)],
                         "dq": _lim(getattr(limits, "dq_max", None), nq),
                         "tau": _lim(getattr(limits, "tau_max", None), int(model.nu))}
    series = (clearance or {}).get("series") or {}
    if series:
        ts = np.unique(np.concatenate([np.asarray(t, float) for t, _ in series.values()]))
        idx = _idx(ts.size)
        grid = ts[idx]
        pairs = {}
        for k, (t, d) in series.items():
            t, d = np.asarray(t, float), np.asarray(d, float)
            pairs[str(k)] = _num(np.interp(grid, t, d, left=np.nan, right=np.nan))
        out["clearance"] = {"t": _num(grid, 8), "pairs": pairs,
                            "margin": float((clearance or {}).get("margin", 0.0) or 0.0)}
    return out


def plots_section(data: dict | None, uplot_js: str, uplot_css: str, plots_js: str) -> str:
    """``<section id="iplots">``: a trajectory selector, the charts and the scripts."""
    if not data:
        return ""
    payload = script_json(data)
    names = list(data["trajectories"])
    opts = "".join(f'<option value="{esc(n)}"{" selected" if n == names[-1] else ""}>'
                   f"{esc(n)}</option>" for n in names)
    return f"""<section id="iplots"><h2>Interactive plots</h2>
<p class="muted">Drag to zoom, wheel to zoom about the cursor, shift-drag to pan, double-click
to reset; the legend gives each value under the cursor, click a name to hide it. Dashed: the
limits (q lower/upper, ±q̇ max, ±τ max), the clearance margin.</p>
<p><label>trajectory <select id="ip-traj">{opts}</select></label></p>
<div id="ip-charts"></div>
<style>{uplot_css}</style>
<script id="ip-data" type="application/json">{payload}</script>
<script>/*! uPlot 1.6.32, (c) 2022 Leon Sorokin, MIT licence (workbench/report/static/uPlot.LICENSE) */
{uplot_js}</script>
<script>{plots_js}</script>
</section>"""


def interactive_section(problem, model, trajs, limits=None) -> str:
    """The section for a run: its trajectories, ``limits`` (the problem's bounds), and the
    clearance verdict's series where the checks measured them (``problem.collision()
    .last_verdict``)."""
    import re

    from .scene3d import static_text
    col = problem.collision() if problem is not None and hasattr(problem, "collision") else None
    clearance = getattr(col, "last_verdict", None) if col is not None else None
    data = plot_data(trajs, model, limits, clearance)
    if data is None:
        return ""
    lib = re.sub(r"^/\*!.*?\*/", "", static_text("uPlot.iife.min.js"), count=1, flags=re.S)
    return plots_section(data, lib, static_text("uPlot.min.css"), static_text("plots.js"))
