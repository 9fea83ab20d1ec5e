"""The sections of ``report.html`` between its summary and its plots: model, problem, plan,
retiming, trajectories and checks, each as an HTML fragment."""
from __future__ import annotations

from typing import Mapping

import numpy as np

from ..text import readable
from .markup import _equations_html, _kv_table, esc
from .pairs import clearance_pairs_html
from .tables import (plan_table, raw_details, retime_table, run_table, stage_times_table,
                     task_table, track_table)
from .styling import _actuator_names, _joint_name, _styled


def _limits_of(problem, model):
    if problem is not None:
        try:
            return problem.bounds
        except Exception:       # an unresolved problem: the model's own limits
            pass
    return getattr(model, "limits", None)


def _limits_table(model, lim) -> str:
    if lim is None:
        return ""
    nq = int(model.nq)
    types = getattr(model, "joint_types", None) or ["revolute"] * nq
    act = _actuator_names(model)
    head = ("<tr><th>joint</th><th>type</th><th class=\"unit\">unit u</th><th>q lower [u]</th>"
            "<th>q upper [u]</th><th>|q̇| max [u/s]</th><th>|q̈| max [u/s²]</th>"
            "<th>|q⃛| max [u/s³]</th></tr>")
    rows = []
    for i in range(nq):
        rows.append("<tr>" + "".join(f"<td>{esc(x)}</td>" for x in (
            _joint_name(model, i), types[i] if i < len(types) else "",
            "m" if i < len(types) and types[i] == "prismatic" else "rad", readable(lim.q_lower[i]),
            readable(lim.q_upper[i]), readable(lim.dq_max[i]), readable(lim.ddq_max[i]),
            readable(lim.dddq_max[i]))) + "</tr>")
    out = f'<table class="grid"><thead>{head}</thead><tbody>{"".join(rows)}</tbody></table>'
    arow = "".join(f"<tr><td>{esc(act[j] if j < len(act) else j)}</td><td>{readable(lim.tau_max[j])}"
                   f"</td><td class=\"unit\">{_actuator_unit(model, j)}</td></tr>"
                   for j in range(len(lim.tau_max)))
    out += ('<table class="grid narrow"><thead><tr><th>actuator</th><th>|τ| max</th>'
            f'<th class="unit">unit</th></tr></thead><tbody>{arow}</tbody></table>')
    if np.isfinite(lim.ee_force_max):
        out += f"<p>Tool force limit |f| ≤ {esc(readable(lim.ee_force_max))} N</p>"
    elif getattr(model, "tip_dim", 0):
        out += '<p class="muted">No tool force limit.</p>'

    return out


def _actuator_unit(model, j) -> str:
    B = getattr(model, "B", None)
    types = getattr(model, "joint_types", None) or []
    try:
        i = int(np.argmax(np.abs(np.asarray(B, float))[:, j]))
    except Exception:  # noqa: BLE001 - no B: a joint per actuator
        i = j
    return "N" if i < len(types) and types[i] == "prismatic" else "N·m"


def _model_section(model, lim) -> str:
    info = {
        "name": getattr(model, "name", "?"),
        "nq (coordinates)": model.nq,
        "nu (actuators)": getattr(model, "nu", None),
        "joints": ", ".join(getattr(model, "joint_names", []) or []),
        "joint types": ", ".join(getattr(model, "joint_types", []) or []),
        "tool dimension": getattr(model, "tip_dim", None) or "no tool",
        "source": ", ".join(f"{k}: {v}" for k, v in (getattr(model, "source", {}) or {}).items())
        if isinstance(getattr(model, "source", None), Mapping) else str(getattr(model, "source", "")),
    }
    params = getattr(model, "params", None)
    if params:
        info["parameters"] = ", ".join(f"{k} = {readable(v)}" for k, v in params.items())
    return (f'<div class="cols"><div>{_kv_table(info)}</div><div>'
            f'<h3>Limits</h3>{_limits_table(model, lim)}</div></div>'
            f"<h3>Equations of motion</h3>{_equations_html(model)}")


def _problem_section(problem) -> str:
    if problem is None:
        return '<p class="muted">no problem given</p>'
    out = []
    path = getattr(problem, "path", None)
    if path is not None:
        out.append(f"<p>File: <code>{esc(path)}</code></p>")
    try:
        out.append(task_table(problem))
    except Exception as exc:  # noqa: BLE001 - the raw file is in the details block below
        out.append(f'<p class="muted">(task summary unavailable: {esc(exc)})</p>')
    out.append('<p class="muted">The file itself, as written and resolved, is in '
               '<a href="#raw">the raw data</a> at the end.</p>')
    return "".join(out)


_PLAN_ORDER = ("method", "solver", "status", "success", "iterations", "objective", "duration",
               "intervals", "n_vars", "n_constraints", "build_s", "solve_s", "max_defect")


def _starts_table(plan_info) -> str:
    """What the starts found: the distinct local optima, or that there was one start."""
    starts = plan_info.get("starts") or []
    optima = plan_info.get("optima") or []
    if len(starts) <= 1:
        which = starts[0]["start"] if starts else "linear"
        return (f'<p class="muted">one start ({esc(which)}): other local optima were not '
                "searched; <code>plan.starts: 8</code> tries a family of starts</p>")
    failed = sum(1 for r in starts if not r.get("success"))
    head = (f"<p>{len(starts)} starts, {len(optima)} distinct local "
            f"optim{'um' if len(optima) == 1 else 'a'}"
            + (f", {failed} start{'s' if failed != 1 else ''} failed" if failed else "")
            + f"; the plan is the best, from <code>{esc(plan_info.get('best_start'))}</code>.</p>")
    rows = "".join(
        f"<tr><td>{esc(readable(o.get('objective')))}</td><td>{o.get('count')}</td>"
        f"<td>{esc(o.get('best_start'))}</td><td>{o.get('iterations')}</td>"
        f"<td>{esc(', '.join(o.get('starts', [])[:8]))}</td></tr>" for o in optima)
    return (head + "<table><tr><th>objective</th><th>starts reaching it</th>"
            "<th>first start</th><th>its iterations</th><th>starts</th></tr>" + rows + "</table>")


def _plan_section(plan_info) -> str:
    if not plan_info:
        return '<p class="muted">no plan statistics</p>'
    status = plan_info.get("status")
    ok = plan_info.get("success")
    badge = ""
    if ok is not None or status is not None:
        good = bool(ok) if ok is not None else str(status).lower().startswith(("solve_succeeded", "success", "optimal"))
        badge = (f'<p><span class="badge {"pass" if good else "fail"}">'
                 f'{esc(status if status is not None else ("success" if good else "failed"))}</span></p>')
    return badge + plan_table(plan_info) + _starts_table(plan_info)


def _retime_section(trajs, phase, metrics) -> str:
    table = retime_table(trajs, phase, metrics if isinstance(metrics, Mapping) else {})
    if table is None:
        return '<p class="muted">no retiming stage</p>'
    return table


def _run_section(problem, metrics) -> str:
    """The run: what and where, the stage times, the tracking run, warnings, and the raw
    problem and metrics.json in one ``<details>`` block."""
    metrics = metrics if isinstance(metrics, Mapping) else {}
    out = ['<div class="cols"><div><h3>Run</h3>' + run_table(metrics) + "</div><div>"]
    st = stage_times_table(metrics)
    out.append("<h3>Stage times</h3>" + (st or '<p class="muted">no stage times</p>'))
    out.append("</div></div>")
    tt = track_table(metrics)
    if tt:
        out.append("<h3>Tracking simulation</h3>" + tt)
    warns = metrics.get("warnings") or []
    if warns:
        out.append("<h3>Warnings</h3><ul>" + "".join(f"<li>{esc(w)}</li>" for w in warns)
                   + "</ul>")
    out.append('<div id="raw">' + raw_details(problem, metrics) + "</div>")
    return "".join(out)


def _ratio(arr, lim):
    if arr is None or lim is None:
        return None
    lim = np.asarray(lim, float).reshape(-1, 1)
    if lim.shape[0] != arr.shape[0] or not np.isfinite(lim).any():
        return None
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.abs(arr) / np.where(np.isfinite(lim), lim, np.nan)
    return float(np.nanmax(r)) if np.isfinite(r).any() else None


def _trajectories_section(trajs, lim) -> str:
    head = ("<tr><th>trajectory</th><th>samples</th><th>duration [s]</th><th>max |q̇|/q̇ max</th>"
            "<th>max |τ|/τ max</th><th>max |f| [N]</th></tr>")
    rows = []
    for name, traj, _ in _styled(trajs):
        tau = traj.extra.get("tau_applied", traj.tau)
        f = traj.f_ee if traj.f_ee is not None else traj.f_ee_hat
        fmax = float(np.max(np.linalg.norm(f, axis=0))) if f is not None else None
        rows.append("<tr>" + "".join(f"<td>{esc(x)}</td>" for x in (
            name, len(traj), readable(traj.duration),
            readable(_ratio(traj.dq, getattr(lim, "dq_max", None))),
            readable(_ratio(tau, getattr(lim, "tau_max", None))), readable(fmax))) + "</tr>")
    if not rows:
        return '<p class="muted">no trajectories</p>'
    return f'<table class="grid"><thead>{head}</thead><tbody>{"".join(rows)}</tbody></table>'


def not_checked(c) -> bool:
    """Whether a verdict is "not checked" (``checked: False``: a limit no check covers; its
    ``passed`` True only so that it never fails a run)."""
    return isinstance(c, Mapping) and c.get("checked", True) is False


def checks_summary(checks: Mapping) -> tuple[int, int, int]:
    """(passed, failed, not evaluated); a check with ``checked: False`` is none of them
    (:func:`not_checked_count`)."""
    p = f = n = 0
    for c in (checks or {}).values():
        if not_checked(c):
            continue
        v = c.get("passed") if isinstance(c, Mapping) else None
        if v is None:
            n += 1
        elif v:
            p += 1
        else:
            f += 1
    return p, f, n


def not_checked_count(checks: Mapping) -> int:
    """How many of ``checks`` are "not checked"."""
    return sum(1 for c in (checks or {}).values() if not_checked(c))


#: the unit of each check's value and limit (and whether the limit is a maximum or a minimum)
CHECK_UNITS = {"max_tracking_error": "rad or m", "max_final_error": "rad or m",
               "max_tau_ratio": "(ratio)", "max_ee_force": "N", "max_defect": "",
               "min_position_margin": "rad or m", "max_dq_ratio": "(ratio)",
               "press_force_tolerance": "N", "min_clearance": "m"}


#: a check's detail longer than this is cut at a word, the rest folded in a <details>
DETAIL_SHOWN = 240


def _detail_html(detail) -> str:
    """A check's detail text, escaped; past :data:`DETAIL_SHOWN` characters folded."""
    if detail is None:
        return ""
    text = readable(detail) if not isinstance(detail, str) else detail
    if len(text) <= DETAIL_SHOWN + 40:
        return esc(text)
    cut = text.rfind(" ", 0, DETAIL_SHOWN)
    cut = cut if cut > DETAIL_SHOWN // 2 else DETAIL_SHOWN
    return (f"{esc(text[:cut])} <details class=\"more\"><summary>… the rest</summary>"
            f"{esc(text[cut:])}</details>")


def asked_checks(problem) -> dict:
    """name -> limit of the checks the problem file names (in the order they are evaluated)."""
    spec = getattr(problem, "checks", None) if problem is not None else None
    if spec is None:
        return {}
    from ..checks import CHECKS
    return {n: getattr(spec, n) for n in CHECKS if getattr(spec, n, None) is not None}


def _checks_section(checks, asked=(), metrics=None, plan_info=None) -> str:
    if not checks and asked:
        metrics = metrics or {}
        plan_info = plan_info or {}
        if plan_info.get("success") is False:
            why = f"the plan failed ({plan_info.get('status', '?')})"
        elif metrics.get("error"):
            why = f"the run stopped before them ({metrics['error']})"
        else:
            why = "the run did not reach the checks stage"
        rows = "".join(f'<tr class="na"><td><b>{esc(n)}</b></td><td class="num">'
                       f'{"≥" if n.startswith("min_") else "≤"} {esc(readable(lim))} '
                       f'{esc(CHECK_UNITS.get(n, ""))}</td>'
                       '<td class="verdict">not evaluated</td></tr>' for n, lim in asked.items())
        return (f'<p class="error">The problem asks for {len(asked)} check'
                f'{"s" if len(asked) != 1 else ""}; they were not evaluated because '
                f"{esc(why)}.</p>"
                '<table class="grid narrow checks"><thead><tr><th>check</th><th>limit</th>'
                f"<th>verdict</th></tr></thead><tbody>{rows}</tbody></table>")
    if not checks:
        return '<p class="muted">no checks were asked for</p>'
    head = ("<tr><th>check</th><th>value</th><th>limit</th><th class=\"unit\">unit</th>"
            "<th>verdict</th><th>where</th><th>when</th><th>detail</th></tr>")
    rows = []
    for name, c in checks.items():
        c = c if isinstance(c, Mapping) else {"value": c}
        passed = c.get("passed")
        if not_checked(c):
            cls, verdict = "nc", "NOT CHECKED"
        else:
            cls, verdict = ("na", "not evaluated") if passed is None else (
                ("pass", "✔ pass") if passed else ("fail", "✘ FAIL"))
        when = c.get("when")
        if isinstance(when, (int, float, np.floating)) and np.isfinite(when):
            when = f"t = {readable(when)} s"
        else:
            when = "—" if when is None or isinstance(when, (int, float, np.floating)) else readable(when)
        value = "—" if cls == "nc" else readable(c.get("value"))
        lim = c.get("limit")
        limit_text = ("—" if cls == "nc" and not (isinstance(lim, (int, float)) and np.isfinite(lim))
                      else f'{"≥" if name.startswith("min_") else "≤"} {esc(readable(lim))}')
        rows.append(f'<tr class="{cls}"><td><b>{esc(name)}</b></td><td class="num">'
                    f'{esc(value)}</td><td class="num">'
                    f'{limit_text}</td>'
                    f'<td class="unit">{esc(CHECK_UNITS.get(name, ""))}</td>'
                    f'<td class="verdict">{verdict}</td><td>{esc(readable(c.get("where")))}</td>'
                    f'<td class="when">{esc(when)}</td><td class="detail">'
                    f'{_detail_html(c.get("detail"))}</td></tr>')
    return (f'<table class="grid checks"><thead>{head}</thead><tbody>{"".join(rows)}</tbody>'
            "</table>" + clearance_pairs_html(checks))
