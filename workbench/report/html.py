"""``report.html``: one self-contained design-review page, and :func:`make_report`.

The page holds everything inline — CSS in a ``<style>`` block, every image a base64 data
URI, no script, no external link — so it can be mailed, archived or opened offline.
Sections follow the pipeline: summary, problem (as written and as resolved), model
(dimensions, limits, equations of motion), plan solver statistics, retiming, trajectories,
checks (green/red), plots, animation, all metrics.
"""
from __future__ import annotations

import base64
import datetime as _dt
import html as _html
import io
import json
import logging
import time
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np
from matplotlib.figure import Figure

from ..text import readable
from . import animation as _animation
from . import plots as _plots

log = logging.getLogger(__name__)

PNG_DPI = 100
WIDE_INCHES = 8.0      # a figure wider than this spans both columns of the plot grid


# -- small formatting helpers -----------------------------------------------------------
def esc(x) -> str:
    return _html.escape(str(x), quote=True)


def data_uri(data: bytes, mime: str) -> str:
    return f"data:{mime};base64," + base64.b64encode(data).decode("ascii")


def figure_png(fig: Figure, dpi: int = PNG_DPI, **kw) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, **kw)
    return buf.getvalue()


def _kv_table(d: Mapping, order: Iterable[str] = (), cls: str = "kv") -> str:
    if not d:
        return '<p class="muted">none</p>'
    keys = [k for k in order if k in d] + [k for k in d if k not in set(order)]
    rows = []
    for k in keys:
        v = d[k]
        if isinstance(v, Mapping):
            cell = _kv_table(v, cls="kv inner") if len(v) <= 40 else f"<pre>{esc(_json(v))}</pre>"
        elif isinstance(v, str) and ("\n" in v or len(v) > 160):
            cell = f"<pre>{esc(v)}</pre>"
        else:
            cell = esc(readable(v))
        rows.append(f"<tr><th>{esc(k)}</th><td>{cell}</td></tr>")
    return f'<table class="{cls}">' + "".join(rows) + "</table>"


def _json(v) -> str:
    return json.dumps(v, indent=2, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o))


def _yaml(v) -> str:
    import yaml

    from ..plain import to_plain
    return yaml.safe_dump(to_plain(v), sort_keys=False, default_flow_style=None, width=100)


# -- equations of motion ----------------------------------------------------------------
STANDARD_FORM = (r"$M(q)\,\ddot{q} + C(q,\dot{q})\,\dot{q} + g(q) + \partial F/\partial\dot{q}"
                 r" = B\,u + J(q)^{T} f_{env}$")


def mathtext_png(tex: str, fontsize: int = 15) -> bytes | None:
    """A LaTeX line rendered with matplotlib's mathtext, or None if mathtext can't parse it."""
    s = tex.strip()
    if not s:
        return None
    if not (s.startswith("$") and s.endswith("$")):
        s = f"${s}$"
    try:
        fig = Figure(figsize=(0.01, 0.01))
        fig.text(0, 0, s, fontsize=fontsize)
        return figure_png(fig, dpi=100, bbox_inches="tight", pad_inches=0.04, transparent=True)
    except Exception:           # mathtext covers a subset of LaTeX; the source is shown too
        return None


def split_latex(line: str, width: int = 150) -> list[str]:
    """Break a long equation at top-level `` + `` / `` - `` / `` = `` (outside braces and
    \\left…\\right) into pieces of about ``width`` characters of source, for display as
    continued lines (mathtext has no multi-line environments)."""
    cuts, depth, i = [], 0, 0
    while i < len(line):
        if line.startswith("\\left", i):
            depth += 1
            i += 5
            continue
        if line.startswith("\\right", i):
            depth -= 1
            i += 6
            continue
        c = line[i]
        if c == "{":
            depth += 1
        elif c == "}":
            depth -= 1
        elif depth == 0 and c in "+-=" and i > 0 and line[i - 1] == " " and line[i + 1:i + 2] == " ":
            cuts.append(i)
        i += 1
    pieces, start, last = [], 0, 0
    for c in cuts + [len(line)]:
        if c - start > width and last > start:
            pieces.append(line[start:last].strip())
            start = last
        last = c
    pieces.append(line[start:].strip())
    return [p for p in pieces if p]


def _equations_html(model) -> str:
    parts = []
    latex = getattr(model, "latex", None)
    if latex:
        lines = [ln.strip() for ln in latex.replace("\\\\\n", "\\\\").split("\\\\") if ln.strip()]
        rendered, ok = [], True
        for ln in lines:
            pieces = split_latex(ln)
            imgs = [mathtext_png(p) for p in pieces]
            ok = ok and all(img is not None for img in imgs)
            rendered.append((ln, pieces, imgs))
        if ok:
            blocks = []
            for ln, pieces, imgs in rendered:
                blocks.append('<div class="eqline">' + "".join(
                    f'<img class="eq{" cont" if k else ""}" alt="{esc(p)}" '
                    f'src="{data_uri(img, "image/png")}">'
                    for k, (p, img) in enumerate(zip(pieces, imgs))) + "</div>")
            parts.append('<div class="eqs">' + "".join(blocks) + "</div>")
        parts.append("<details" + ("" if ok else " open") +
                     "><summary>LaTeX source (derived with sympy from the energies)</summary>"
                     f"<pre class=\"tex\">{esc(latex)}</pre></details>")
    else:
        img = mathtext_png(STANDARD_FORM)
        if img is not None:
            parts.append(f'<div class="eqs"><img class="eq" alt="standard form" '
                         f'src="{data_uri(img, "image/png")}"></div>')
        else:
            parts.append("<pre>M(q) q̈ + C(q, q̇) q̇ + g(q) + ∂F/∂q̇ = B u + J(q)ᵀ f_env</pre>")
        src = getattr(model, "source", {}) or {}
        how = ("serial-chain algorithms (RNEA / CRBA)" if ("urdf" in src or "chain" in src
               or src.get("builtin") == "n_link_planar") else "the Euler–Lagrange equations")
        parts.append(f'<p class="muted">The terms are CasADi expressions built by {esc(how)};'
                     " this model was not written as energies, so no symbolic form is printed."
                     "</p>")
    B = getattr(model, "B", None)
    if B is not None and not (B.shape[0] == B.shape[1] and np.allclose(B, np.eye(B.shape[0]))):
        rows = "".join("<tr>" + "".join(f"<td>{readable(x)}</td>" for x in row) + "</tr>"
                       for row in np.asarray(B))
        parts.append(f'<p>Input matrix B (nq × nu, underactuated when nu &lt; nq):</p>'
                     f'<table class="matrix">{rows}</table>')
    return "".join(parts)


# -- sections ---------------------------------------------------------------------------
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
    act = _plots._actuator_names(model)
    head = ("<tr><th>joint</th><th>type</th><th>q lower</th><th>q upper</th><th>|q̇| max</th>"
            "<th>|q̈| max</th><th>|q⃛| max</th></tr>")
    rows = []
    for i in range(nq):
        rows.append("<tr>" + "".join(f"<td>{esc(x)}</td>" for x in (
            _plots._joint_name(model, i), types[i] if i < len(types) else "", readable(lim.q_lower[i]),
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
    out = badge + _kv_table(flat, _PLAN_ORDER)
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
    for name, tr, _ in _plots._styled(trajs):
        tau = tr.extra.get("tau_applied", tr.tau)
        f = tr.f_ee if tr.f_ee is not None else tr.f_ee_hat
        fmax = float(np.max(np.linalg.norm(f, axis=0))) if f is not None else None
        rows.append("<tr>" + "".join(f"<td>{esc(x)}</td>" for x in (
            name, len(tr), readable(tr.duration), readable(_ratio(tr.dq, getattr(lim, "dq_max", None))),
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


CSS = """
:root { --fg:#1d2330; --muted:#667085; --line:#d7dce3; --bg:#f6f7f9; --card:#fff;
        --pass:#1a7f37; --passbg:#e6f4ea; --fail:#c62828; --failbg:#fdecea; --accent:#1f5fa8; }
* { box-sizing: border-box; }
body { margin:0; background:var(--bg); color:var(--fg);
       font: 15px/1.45 system-ui, -apple-system, "Segoe UI", "DejaVu Sans", Roboto, sans-serif; }
header { background:#1d2a3a; color:#fff; padding:22px 32px 16px; }
header h1 { margin:0 0 4px; font-size:24px; }
header .sub { color:#c9d3df; font-size:14px; }
nav { background:#26374b; padding:6px 32px; position:sticky; top:0; z-index:2; }
nav a { color:#dfe7f0; text-decoration:none; margin-right:18px; font-size:14px; }
nav a:hover { text-decoration:underline; }
main { max-width:1320px; margin:0 auto; padding:8px 24px 48px; }
section { background:var(--card); border:1px solid var(--line); border-radius:8px;
          padding:14px 22px 18px; margin:18px 0; }
h2 { margin:4px 0 12px; font-size:19px; color:var(--accent); border-bottom:1px solid var(--line);
     padding-bottom:6px; }
h3 { margin:14px 0 8px; font-size:16px; }
.muted { color:var(--muted); }
code, pre { font-family: ui-monospace, "DejaVu Sans Mono", Menlo, Consolas, monospace; font-size:13px; }
pre { background:#f3f5f8; border:1px solid var(--line); border-radius:6px; padding:10px 12px;
      overflow:auto; max-height:480px; white-space:pre; }
pre.tex { white-space:pre-wrap; word-break:break-word; }
table { border-collapse:collapse; margin:6px 0 10px; }
table.grid { width:100%; }
table.grid.narrow { width:auto; min-width:260px; }
table.grid th, table.grid td { border:1px solid var(--line); padding:5px 9px; text-align:left;
                               vertical-align:top; }
table.grid thead th { background:#eef1f5; font-weight:600; }
table.grid tbody tr:nth-child(even) { background:#fafbfc; }
table.kv th { text-align:left; padding:3px 14px 3px 0; color:var(--muted); font-weight:500;
              vertical-align:top; white-space:nowrap; }
table.kv td { padding:3px 0; vertical-align:top; }
table.kv.inner th { font-size:13px; }
table.matrix td { border:1px solid var(--line); padding:3px 10px; text-align:right; }
td.num { text-align:right; font-variant-numeric: tabular-nums; white-space:nowrap; }
tr.pass td { background:var(--passbg) !important; }
tr.fail td { background:var(--failbg) !important; }
tr.pass td.verdict { color:var(--pass); font-weight:700; }
tr.fail td.verdict { color:var(--fail); font-weight:700; }
tr.na td.verdict { color:var(--muted); }
td.detail { font-size:13px; color:#3b4556; }
.badge { display:inline-block; padding:3px 12px; border-radius:12px; font-weight:700; font-size:14px; }
.badge.pass { background:var(--passbg); color:var(--pass); border:1px solid #a8d5b5; }
.badge.fail { background:var(--failbg); color:var(--fail); border:1px solid #f1b0aa; }
.badge.na { background:#eef1f5; color:var(--muted); border:1px solid var(--line); }
.error { background:var(--failbg); border:1px solid #f1b0aa; color:#7a1c1c; border-radius:6px;
         padding:10px 14px; margin:8px 0 14px; }
.cards { display:flex; flex-wrap:wrap; gap:12px; }
.card { border:1px solid var(--line); border-radius:8px; padding:10px 16px; min-width:150px; background:#fbfcfd; }
.card .k { color:var(--muted); font-size:12px; text-transform:uppercase; letter-spacing:.04em; }
.card .v { font-size:20px; font-weight:650; }
.cols { display:grid; grid-template-columns: minmax(280px, 1fr) minmax(360px, 1.4fr); gap:24px; }
.eqs { display:flex; flex-direction:column; gap:10px; padding:8px 4px; overflow-x:auto; }
.eqline { display:flex; flex-direction:column; gap:2px; }
img.eq { max-width:none; height:auto; align-self:flex-start; }
img.eq.cont { margin-left:48px; }
.plots { display:grid; grid-template-columns: repeat(auto-fill, minmax(480px, 1fr)); gap:16px;
         align-items:start; grid-auto-flow: row dense; }
.plots figure.wide { grid-column: 1 / -1; }
.plots figure.wide img { max-width:1100px; margin:0 auto; }
figure { margin:0; border:1px solid var(--line); border-radius:8px; padding:8px; background:#fff; }
figure img { width:100%; height:auto; display:block; }
figcaption { font-size:13px; color:var(--muted); padding:6px 4px 0; }
figure.anim { max-width:480px; }
details summary { cursor:pointer; color:var(--accent); margin:6px 0; }
footer { color:var(--muted); font-size:12px; text-align:center; padding:10px; }
@media (max-width: 900px) { .cols { grid-template-columns: 1fr; } .plots { grid-template-columns: 1fr; } }
"""


def _status_html(metrics: Mapping) -> str:
    """The run's status, and the error that stopped it, if any (the report is also written
    after a failed stage, for the review of what went wrong)."""
    status, error = metrics.get("status"), metrics.get("error")
    out = ""
    if status is not None:
        cls = {"passed": "pass", "failed": "fail", "error": "fail"}.get(str(status), "na")
        out += f'<p>Run status: <span class="badge {cls}">{esc(status)}</span></p>'
    if error:
        out += f'<div class="error"><b>Error:</b> {esc(error)}'
        tb = metrics.get("traceback")
        if tb:
            out += f"<details><summary>traceback</summary><pre>{esc(tb)}</pre></details>"
        out += "</div>"
    if metrics.get("report_error"):
        out += f'<div class="error"><b>Report error:</b> {esc(metrics["report_error"])}</div>'
    return out


def render_html(*, problem, model, trajs, plan_info, checks, phase, metrics, figures,
                skipped, animation_gif: bytes | None, created: str | None = None) -> str:
    """The page. ``figures``: [(name, caption, png bytes, wide)]; ``skipped``: {name: why}."""
    name = getattr(problem, "name", None) or getattr(model, "name", "run")
    lim = _limits_of(problem, model)
    p, f, n = checks_summary(checks)
    if not checks:
        verdict = '<span class="badge na">no checks</span>'
    elif f:
        verdict = f'<span class="badge fail">{f} of {p + f + n} checks FAILED</span>'
    else:
        verdict = f'<span class="badge pass">all {p} checks passed</span>' + (
            f' <span class="badge na">{n} not evaluated</span>' if n else "")
    metrics = metrics or {}
    created = created or str(metrics.get("created") or _dt.datetime.now().strftime("%Y-%m-%d %H:%M"))
    if metrics.get("run_id"):
        created += f" · run {metrics['run_id']}"
    cards = [("model", getattr(model, "name", "?")), ("nq / nu", f"{model.nq} / {model.nu}")]
    if plan_info:
        cards.append(("plan", f"{plan_info.get('method', '?')} · {plan_info.get('status', '?')}"))
    for key in ("plan", "retimed", "tracked"):
        tr = trajs.get(key)
        if tr is not None:
            cards.append((f"{key} duration", f"{tr.duration:.3f} s"))
    cards_html = "".join(f'<div class="card"><div class="k">{esc(k)}</div><div class="v">'
                         f'{esc(v)}</div></div>' for k, v in cards)

    figs = []
    for fname, caption, png, wide in figures:
        cls = ' class="wide"' if wide else ""
        figs.append(f'<figure id="plot-{esc(fname)}"{cls}><img alt="{esc(fname)} plot" '
                    f'src="{data_uri(png, "image/png")}"><figcaption><b>{esc(fname)}</b> — '
                    f"{esc(caption)}</figcaption></figure>")
    skipped_html = ""
    if skipped:
        skipped_html = ('<p class="muted">Not shown: ' + "; ".join(
            f"<b>{esc(k)}</b> ({esc(v)})" for k, v in skipped.items()) + "</p>")
    plots_html = (f'<div class="plots">{"".join(figs)}</div>' if figs
                  else '<p class="muted">no plots</p>') + skipped_html
    anim_html = ""
    if animation_gif is not None:
        anim_html = ('<section id="animation"><h2>Animation</h2><figure class="anim">'
                     f'<img alt="robot animation" src="{data_uri(animation_gif, "image/gif")}">'
                     "<figcaption>the robot following the "
                     f"{esc(_animation.pick_trajectory(trajs)[0])} trajectory (stick figure where "
                     "the model gives its joint positions, else the tool and its trace)"
                     "</figcaption></figure></section>")
    nav = [("summary", "Summary"), ("checks", "Checks"), ("plots", "Plots")]
    if anim_html:
        nav.append(("animation", "Animation"))
    nav += [("problem", "Problem"), ("model", "Model"), ("plan", "Plan"), ("retime", "Retime"),
            ("trajectories", "Trajectories"), ("metrics", "Metrics")]
    nav_html = "".join(f'<a href="#{a}">{esc(t)}</a>' for a, t in nav)
    metrics_html = _kv_table(metrics or {})
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>Design review — {esc(name)}</title>
<style>{CSS}</style></head>
<body>
<header><h1>Design review — {esc(name)}</h1>
<div class="sub">workbench report · {esc(created)} · {verdict}</div></header>
<nav>{nav_html}</nav>
<main>
<section id="summary"><h2>Summary</h2>{_status_html(metrics or {})}<div class="cards">{cards_html}</div></section>
<section id="checks"><h2>Checks</h2><p>{verdict}</p>{_checks_section(checks)}</section>
<section id="plots"><h2>Plots</h2>{plots_html}</section>
{anim_html}
<section id="problem"><h2>Problem</h2>{_problem_section(problem)}</section>
<section id="model"><h2>Model</h2>{_model_section(model, lim)}</section>
<section id="plan"><h2>Plan — solver statistics</h2>{_plan_section(plan_info)}</section>
<section id="retime"><h2>Retime</h2>{_retime_section(trajs, phase, metrics or {})}</section>
<section id="trajectories"><h2>Trajectories</h2>{_trajectories_section(trajs, lim)}</section>
<section id="metrics"><h2>Metrics</h2>{metrics_html}</section>
</main>
<footer>generated by workbench · self-contained file: no scripts, no external resources</footer>
</body></html>
"""


CAPTIONS = {
    "joints": "joint positions and velocities; red: beyond the limits",
    "torques": "actuator inputs against ±τ max (tracked: commanded and applied)",
    "phase": "q̇ against q per joint; ○ start, × end",
    "ee_path": "the tool's path with obstacles, waypoints and the contact surface",
    "velocity_profile": "toppra phase plane: controllable sets, maximum velocity curve, "
                        "the chosen ṡ coloured by the active constraint",
    "tracking": "tracking error of the simulation against its reference",
    "ee_force": "simulated tool force and its Jᵀ estimate against the limit",
}


def make_report(out_dir: str | Path, *, problem=None, model, trajs: Mapping, plan_info=None,
                checks=None, phase=None, metrics=None, plots: Iterable[str] | None = None,
                formats: Iterable[str] = ("png",), animation: bool = False,
                strict: bool = False) -> dict[str, Path]:
    """Write the plots, the animation and ``report.html`` under ``out_dir``.

    Files: ``plots/<name>.<fmt>`` for each plot that has something to show and each
    format; ``animation.gif`` when ``animation``; ``report.html`` (self-contained).
    Returns ``{relative path: absolute Path}`` of everything written, e.g.
    ``{"plots/joints.png": ..., "animation.gif": ..., "report.html": ...}``.

    A plot that raises is left out and named on the page (logged as a warning) so one bad
    plot doesn't cost the whole report; ``strict=True`` re-raises instead (tests).
    """
    t_start = time.perf_counter()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    trajs = {k: v for k, v in dict(trajs or {}).items() if v is not None}
    plot_names = list(_plots.PLOT_FUNCTIONS) if plots is None else list(plots)
    formats = [f.lower().lstrip(".") for f in formats] or ["png"]
    lim = _limits_of(problem, model)
    ctx = dict(problem=problem, phase=phase, limits=lim)
    written: dict[str, Path] = {}
    figures, skipped = [], {}
    plot_dir = out_dir / "plots"
    for pname in plot_names:
        fn = _plots.PLOT_FUNCTIONS.get(pname)
        if fn is None:
            skipped[pname] = "unknown plot"
            continue
        try:
            fig = fn(trajs, model, **ctx)
        except Exception as exc:
            if strict:
                raise
            log.warning("plot %s failed: %s", pname, exc, exc_info=True)
            skipped[pname] = f"failed: {type(exc).__name__}: {exc}"
            continue
        if fig is None:
            skipped[pname] = _plots.WHY_EMPTY.get(pname, "nothing to show")
            continue
        plot_dir.mkdir(exist_ok=True)
        png = None
        for fmt_ in formats:
            path = plot_dir / f"{pname}.{fmt_}"
            fig.savefig(path, format=fmt_, dpi=PNG_DPI)
            written[f"plots/{pname}.{fmt_}"] = path
            if fmt_ == "png":
                png = path.read_bytes()
        if png is None:
            png = figure_png(fig)
        wide = fig.get_size_inches()[0] > WIDE_INCHES
        figures.append((pname, CAPTIONS.get(pname, ""), png, wide))
        fig.clear()
    gif_bytes = None
    if animation:
        try:
            gif = _animation.write_gif(out_dir / "animation.gif", trajs, model, problem=problem)
        except Exception as exc:
            if strict:
                raise
            log.warning("animation failed: %s", exc, exc_info=True)
            gif = None
        if gif is not None:
            written["animation.gif"] = gif
            gif_bytes = gif.read_bytes()
    page = render_html(problem=problem, model=model, trajs=trajs, plan_info=plan_info or {},
                       checks=checks or {}, phase=phase, metrics=metrics or {},
                       figures=figures, skipped=skipped, animation_gif=gif_bytes)
    report = out_dir / "report.html"
    report.write_text(page, encoding="utf-8")
    written["report.html"] = report
    log.info("report written to %s in %.2f s", report, time.perf_counter() - t_start)
    return written
