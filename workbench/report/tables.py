"""The lower half of ``report.html`` as tables with units: the plan's solver statistics,
the retiming, the tracking run, the stage times, the run itself, and one ``<details>``
block with the raw problem (as written and resolved) and ``metrics.json``."""
from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from ..text import readable
from .markup import _json, _yaml, esc


def _fmt(v) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (list, tuple)):
        return ", ".join(_fmt(x) for x in v) if v else "none"
    if isinstance(v, Mapping):
        return ", ".join(f"{k} {_fmt(x)}" for k, x in v.items()) if v else "none"
    return readable(v)


def _num_attr(v) -> str:
    """`` class="num"`` for a number (right-aligned, tabular figures), else nothing."""
    return ' class="num"' if isinstance(v, (int, float, np.number)) and not isinstance(
        v, (bool, np.bool_)) else ""


def quantity_table(rows, cls="grid narrow qty") -> str:
    """rows: (quantity, value, unit); rows whose value is None are left out. ``cls``: the
    table's class attribute."""
    body = "".join(f"<tr><th>{esc(q)}</th><td{_num_attr(v)}>{esc(_fmt(v))}</td>"
                   f"<td class=\"unit\">{esc(u)}</td></tr>" for q, v, u in rows if v is not None)
    if not body:
        return '<p class="muted">none</p>'
    return (f'<table class="{cls}"><thead><tr><th>quantity</th><th>value</th>'
            f'<th class="unit">unit</th></tr></thead><tbody>{body}</tbody></table>')


def plan_table(info: Mapping) -> str:
    stats = info.get("stats") if isinstance(info.get("stats"), Mapping) else {}
    wall = sum(float(v) for k, v in stats.items() if k.startswith("t_wall_nlp")
               and isinstance(v, (int, float))) or None
    viol = info.get("violations")
    rows = [
        ("transcription", info.get("method"), ""),
        ("solver", info.get("solver") or stats.get("solver"), ""),
        ("status", info.get("status"), ""),
        ("success", info.get("success"), ""),
        ("iterations", info.get("iterations"), ""),
        ("objective", info.get("objective"), "(problem units)"),
        ("duration T", info.get("T"), "s"),
        ("intervals", info.get("intervals"), ""),
        ("variables", stats.get("n_variables"), ""),
        ("constraints", stats.get("n_constraints"), ""),
        ("build time", info.get("build_s"), "s"),
        ("solve time", info.get("solve_s"), "s"),
        ("time in the NLP functions", wall, "s"),
        ("max collocation defect", info.get("max_defect"), "(state units)"),
        ("max residual", info.get("max_residual"), "(dynamics units)"),
        ("max bound violation", info.get("max_bound_violation"), "(limit units)"),
        ("violations", viol if viol is not None else None, ""),
        ("mesh refinement passes", info.get("refine_passes"), ""),
        ("return status", stats.get("return_status"), ""),
    ]
    return quantity_table(rows)


def retime_table(trajs, phase, metrics: Mapping) -> str | None:
    sub = metrics.get("retime") if isinstance(metrics.get("retime"), Mapping) else {}
    st = sub.get("stats") if isinstance(sub.get("stats"), Mapping) else {}
    plan, ret = trajs.get("plan"), trajs.get("retimed")
    if ret is None and not sub:
        return None
    rows = [("method", sub.get("method") or st.get("method"), ""),
            ("path", st.get("path"), ""),
            ("constraints", st.get("constraints"), ""),
            ("margin (fraction of each limit)", st.get("margin"), "× limit"),
            ("gridpoints (asked / used)",
             f"{st.get('gridpoints')} / {st.get('gridpoints_used', st.get('gridpoints'))}"
             if st.get("gridpoints") is not None else None, ""),
            ("plan duration", plan.duration if plan is not None else None, "s"),
            ("retimed duration", ret.duration if ret is not None else sub.get("duration"), "s")]
    if plan is not None and ret is not None and ret.duration > 0:
        rows.append(("plan / retimed duration", plan.duration / ret.duration, ""))
    rows += [("solve time", sub.get("solve_s"), "s"), ("total time", sub.get("total_s"), "s")]
    for k, v in (sub.get("max_violation") or {}).items():
        rows.append((f"max {k} violation (dense check)", 100.0 * float(v), "% of the limit"))
    for k, v in (st.get("max_ratio") or {}).items():
        rows.append((f"peak {k} / limit", v, ""))
    if phase and phase.get("s") is not None:
        s = np.asarray(phase["s"], float)
        act = phase.get("active")
        if act is not None and len(act) == s.size and s.size > 1:
            share: dict[str, float] = {}
            for a, d in zip(act[:-1], np.diff(s)):
                key = str(a) if str(a) else "none"
                share[key] = share.get(key, 0.0) + float(d)
            total = float(s[-1] - s[0]) or 1.0
            rows.append(("active constraint (share of path)", ", ".join(
                f"{k}: {100 * v / total:.0f}%" for k, v in
                sorted(share.items(), key=lambda kv: -kv[1])), ""))
    if st.get("toppra_return_code"):
        rows.append(("toppra", str(st["toppra_return_code"]).strip("<>"), ""))
    return quantity_table(rows)


def track_table(metrics: Mapping) -> str | None:
    sub = metrics.get("track") if isinstance(metrics.get("track"), Mapping) else None
    if not sub:
        return None
    st = sub.get("stats") if isinstance(sub.get("stats"), Mapping) else {}
    rows = [("controller", sub.get("controller"), ""), ("reference", sub.get("reference"), ""),
            ("rate", st.get("rate_hz"), "Hz"), ("ticks", st.get("ticks"), ""),
            ("settle after the reference", st.get("settle_s"), "s"),
            ("plant mass scale", st.get("mass_scale"), "× model"),
            ("plant substeps", st.get("plant_substeps"), "per tick"),
            ("controller tick, median", st.get("tick_us_median"), "µs"),
            ("controller tick, 99th percentile", st.get("tick_us_p99"), "µs"),
            ("loop time per tick", st.get("loop_us_per_tick"), "µs"),
            ("saturated ticks", st.get("saturated_ticks"), ""),
            ("QP not solved / inaccurate", f"{st.get('osqp_not_solved_ticks')} / "
             f"{st.get('osqp_inaccurate_ticks')}" if "osqp_not_solved_ticks" in st else None,
             "ticks"),
            ("diverged", st.get("diverged"), ""),
            ("final error", st.get("final_error"), "rad or m"),
            ("wall time", st.get("wall_s"), "s")]
    return quantity_table(rows)


def stage_times_table(metrics: Mapping) -> str | None:
    times = metrics.get("times")
    if not isinstance(times, Mapping) or not times:
        return None
    total = sum(float(v) for v in times.values() if isinstance(v, (int, float))) or 1.0
    body = "".join(f"<tr><th>{esc(k)}</th><td class=\"num\">{float(v):.3f}</td>"
                   f"<td class=\"num\">{100 * float(v) / total:.0f} %</td></tr>"
                   for k, v in times.items() if isinstance(v, (int, float)))
    body += (f"<tr><th>total</th><td class=\"num\"><b>{total:.3f}</b></td>"
             "<td class=\"num\">100 %</td></tr>")
    return ('<table class="grid narrow qty"><thead><tr><th>stage</th><th>time [s]</th>'
            f"<th>share</th></tr></thead><tbody>{body}</tbody></table>")


def run_table(metrics: Mapping) -> str:
    vers = metrics.get("versions") if isinstance(metrics.get("versions"), Mapping) else {}
    rows = [("problem", metrics.get("problem"), ""), ("run", metrics.get("run_id"), ""),
            ("created", metrics.get("created"), "UTC"), ("source", metrics.get("source"), ""),
            ("status", metrics.get("status"), ""), ("stages", metrics.get("stages"), ""),
            ("host", metrics.get("host"), ""), ("cpu", metrics.get("cpu"), ""),
            ("cpus (affinity)", metrics.get("cpu_affinity") or metrics.get("cpu_count"), ""),
            ("python", metrics.get("python"), ""),
            ("versions", ", ".join(f"{k} {v}" for k, v in vers.items()) if vers else None, "")]
    return quantity_table(rows)


def raw_details(problem, metrics: Mapping) -> str:
    """One ``<details>`` block: the problem as written and resolved, and metrics.json."""
    parts = []
    if problem is not None:
        try:
            parts.append("<h3>Problem, as written (overrides applied)</h3>"
                         f'<pre class="yaml">{esc(_yaml(problem.raw))}</pre>')
        except Exception:  # noqa: BLE001 - a Problem always has raw
            pass
        try:
            resolved = problem.model_dump(mode="python", exclude_none=True)
            parts.append("<h3>Problem, resolved (defaults filled in, per-joint lists "
                         f'broadcast)</h3><pre class="yaml">{esc(_yaml(resolved))}</pre>')
        except Exception:  # noqa: BLE001
            pass
    if metrics:
        parts.append(f'<h3>metrics.json</h3><pre class="json">{esc(_json(dict(metrics)))}</pre>')
    if not parts:
        return ""
    return ('<details class="raw"><summary>Raw data: the problem file (as written and resolved) '
            "and metrics.json</summary>" + "".join(parts) + "</details>")


def task_table(problem) -> str:
    """The task in a few rows: start, goal, duration, objective, what the scene holds."""
    task = getattr(problem, "task", None)
    if task is None:
        return ""
    dur = task.duration
    if getattr(dur, "free", False):
        dur_txt, dur_unit = f"free in [{dur.min:g}, {dur.max:g}] (guess {dur.guess:g})", "s"
    else:
        dur_txt, dur_unit = readable(dur), "s"
    obj = task.objective
    weights = {k: getattr(obj, k) for k in ("time", "effort", "energy", "smoothness")
               if getattr(obj, k, 0)}
    rows: list[tuple[str, Any, str]] = [
        ("start q", task.start.q, "rad or m"), ("start q̇", task.start.dq, "rad/s or m/s"),
        ("goal q", task.goal.q, "rad or m"), ("goal q̇", task.goal.dq, "rad/s or m/s"),
        ("duration", dur_txt, dur_unit), ("objective weights", weights or None, ""),
        ("waypoints", len(task.waypoints) or None, ""),
        ("obstacles", len(task.obstacles) or None, "")]
    if task.contact is not None:
        c = task.contact
        rows.append(("contact surface", f"point {c.surface.point}, normal {c.surface.normal}",
                     "m"))
        rows.append(("contact stiffness / damping", f"{c.stiffness:g} / {c.damping:g}",
                     "N/m / N·s/m"))
        if c.press is not None:
            rows.append(("press", f"{c.press.force:g} N from {c.press.start:g} to "
                                  f"{c.press.end:g} s" + (f" at {c.press.at}" if c.press.at else ""),
                         ""))
    stages = [n for n in ("retime", "track", "checks", "report") if getattr(problem, n, None)
              is not None]
    rows.append(("plan", f"{problem.plan.method}, {problem.plan.intervals} intervals"
                 if hasattr(problem.plan, "intervals") else problem.plan.method, ""))
    rows.append(("stages after the plan", stages or None, ""))
    return quantity_table(rows)
