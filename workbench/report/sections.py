"""The sections of ``report.html`` between its summary and its plots: model, problem, plan,
retiming, trajectories and checks, each as an HTML fragment."""
from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from ..text import readable
from .markup import _equations_html, _json, _kv_table, _yaml, esc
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
    head = ("<tr><th>joint</th><th>type</th><th>q lower</th><th>q upper</th><th>|q̇| max</th>"
            "<th>|q̈| max</th><th>|q⃛| max</th></tr>")
    rows = []
    for i in range(nq):
        rows.append("<tr>" + "".join(f"<td>{esc(x)}</td>" for x in (
            _joint_name(model, i), types[i] if i < len(types) else "", readable(lim.q_lower[i]),
            readable(lim.q_upper[i]), readable(lim.dq_max[i]), readable(lim.ddq_max[i]),
            readable(lim.dddq_max[i]))) + "</tr>")
    out = f'<table class="grid"><thead>{head}</thead><tbody>{"".join(rows)}</tbody></table>'
    arow = "".join(f"<tr><td>{esc(act[j] if j < len(act) else j)}</td><td>{readable(lim.tau_max[j])}"
                   "</td></tr>" for j in range(len(lim.tau_max)))
    out += ('<table class="grid narrow"><thead><tr><th>actuator</th><th>|τ| max</th></tr>'
            f"</thead><tbody>{arow}</tbody></table>")
    if np.isfinite(lim.ee_force_max):
        out += f"<p>Tool force limit |f| ≤ {esc(readable(lim.ee_force_max))} N</p>"
    elif getattr(model, "tip_dim", 0):
        out += '<p class="muted">No tool force limit.</p>'

    return out


def _model_section(model, lim) -> str:
    info = {
        "name": getattr(model, "name", "?"),
        "nq (coordinates)": model.nq,
        "nu (actuators)": getattr(model, "nu", None),
        "joints": ", ".join(getattr(model, "joint_names", []) or []),
        "joint types": ", ".join(getattr(model, "joint_types", []) or []),
        "tool dimension": getattr(model, "tip_dim", None) or "no tool",
        "source": _json(getattr(model, "source", {}) or {}),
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
        raw = problem.raw
        out.append(f"<h3>As written (overrides applied)</h3><pre class=\"yaml\">{esc(_yaml(raw))}</pre>")
    except Exception as exc:  # pragma: no cover - a Problem always has raw
        out.append(f'<p class="muted">(problem text unavailable: {esc(exc)})</p>')
    try:
        resolved = problem.model_dump(mode="python", exclude_none=True)
        out.append("<details><summary>Resolved (defaults filled in, per-joint lists broadcast)"
                   f"</summary><pre class=\"yaml\">{esc(_yaml(resolved))}</pre></details>")
    except Exception:
        pass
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
    flat = {k: v for k, v in plan_info.items() if not isinstance(v, (Mapping, list, tuple,
                                                                    np.ndarray)) or
            (isinstance(v, (list, tuple, np.ndarray)) and np.size(v) <= 12)}
    rest = {k: v for k, v in plan_info.items() if k not in flat}
    status = plan_info.get("status")
    ok = plan_info.get("success")
    badge = ""
    if ok is not None or status is not None:
        good = bool(ok) if ok is not None else str(status).lower().startswith(("solve_succeeded", "success", "optimal"))
        badge = (f'<p><span class="badge {"pass" if good else "fail"}">'
                 f'{esc(status if status is not None else ("success" if good else "failed"))}</span></p>')
    rest.pop("starts", None), rest.pop("optima", None)
    flat.pop("starts", None), flat.pop("optima", None)
    out = badge + _kv_table(flat, _PLAN_ORDER) + _starts_table(plan_info)
    if rest:
        out += "<details><summary>more solver output</summary><pre>" + esc(_json(rest)) + "</pre></details>"
    return out


def _retime_section(trajs, phase, metrics) -> str:
    rows: dict[str, Any] = {}
    sub = metrics.get("retime") if isinstance(metrics, Mapping) else None
    if isinstance(sub, Mapping):
        rows.update(sub)
    elif isinstance(metrics, Mapping):
        rows.update({k: v for k, v in metrics.items() if not isinstance(v, Mapping)
                     and ("retime" in k or "toppra" in k)})
    plan, ret = trajs.get("plan"), trajs.get("retimed")
    if plan is not None:
        rows.setdefault("plan duration [s]", plan.duration)
    if ret is not None:
        rows.setdefault("retimed duration [s]", ret.duration)
        if plan is not None and ret.duration > 0:
            rows.setdefault("plan / retimed time", plan.duration / ret.duration)
    if phase and phase.get("s") is not None:
        s = np.asarray(phase["s"], float)
        rows.setdefault("gridpoints", int(s.size))
        act = phase.get("active")
        if act is not None and len(act) == s.size and s.size > 1:
            ds = np.diff(s)
            share: dict[str, float] = {}
            for a, d in zip(act[:-1], ds):
                key = str(a) if str(a) else "none"
                share[key] = share.get(key, 0.0) + float(d)
            total = float(s[-1] - s[0]) or 1.0
            rows["active constraint (share of path)"] = ", ".join(
                f"{k}: {100 * v / total:.0f}%" for k, v in sorted(share.items(), key=lambda kv: -kv[1]))
    if ret is None and not rows:
        return '<p class="muted">no retiming stage</p>'
    return _kv_table(rows)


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


def checks_summary(checks: Mapping) -> tuple[int, int, int]:
    """(passed, failed, not evaluated)."""
    p = f = n = 0
    for c in (checks or {}).values():
        v = c.get("passed") if isinstance(c, Mapping) else None
        if v is None:
            n += 1
        elif v:
            p += 1
        else:
            f += 1
    return p, f, n


def _checks_section(checks) -> str:
    if not checks:
        return '<p class="muted">no checks were asked for</p>'
    head = ("<tr><th>check</th><th>value</th><th>limit</th><th>verdict</th><th>where</th>"
            "<th>when</th><th>detail</th></tr>")
    rows = []
    for name, c in checks.items():
        c = c if isinstance(c, Mapping) else {"value": c}
        passed = c.get("passed")
        cls, verdict = ("na", "not evaluated") if passed is None else (
            ("pass", "✔ pass") if passed else ("fail", "✘ FAIL"))
        when = c.get("when")
        if isinstance(when, (int, float, np.floating)) and np.isfinite(when):
            when = f"t = {readable(when)} s"
        else:
            when = "—" if when is None or isinstance(when, (int, float, np.floating)) else readable(when)
        rows.append(f'<tr class="{cls}"><td><b>{esc(name)}</b></td><td class="num">'
                    f'{esc(readable(c.get("value")))}</td><td class="num">{esc(readable(c.get("limit")))}</td>'
                    f'<td class="verdict">{verdict}</td><td>{esc(readable(c.get("where")))}</td>'
                    f'<td>{esc(when)}</td><td class="detail">{esc(readable(c.get("detail")) if c.get("detail") is not None else "")}</td></tr>')
    return f'<table class="grid checks"><thead>{head}</thead><tbody>{"".join(rows)}</tbody></table>'
