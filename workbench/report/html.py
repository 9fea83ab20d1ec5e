"""``report.html``: one self-contained design-review page, and :func:`make_report`.

The page holds everything inline — CSS in a ``<style>`` block, every image a base64 data
URI, the 3-D scene's scripts (vendored three.js, :mod:`.scene3d`) inline, no external link —
so it can be mailed, archived or opened offline.
Sections: summary (the worst margins on a green/amber/red headroom scale, each with the
robot at its instant; the run's cards), "what this verdict assumes" (``metrics
["assumptions"]``), checks (green/red; grey "NOT CHECKED" for a limit no check covers, "not
evaluated" where the run stopped before them; the clearance of each link pair), margins to the limits (per trajectory and joint), plots, animation, then the problem (a
task table), model (dimensions, limits with units, equations of motion), plan solver
statistics, retiming, trajectories, and the run (stage times, tracking) with the raw
problem file and metrics.json in one ``<details>`` block.
"""
from __future__ import annotations

import datetime as _dt
import logging
import time
from pathlib import Path
from typing import Iterable, Mapping

from . import animation as _animation
from . import plots as _plots
from . import interactive as _interactive
from . import scene3d as _scene3d
from .markup import PNG_DPI, data_uri, esc, figure_png
from .styling import mark_check_times
from .margins import margins_section
from .sections import (_checks_section, _limits_of, _model_section, _plan_section,
                       _problem_section, _retime_section, _run_section, _trajectories_section,
                       asked_checks, checks_summary, not_checked_count)
from .summary import assumptions_html, cards_html, worst_margins

log = logging.getLogger(__name__)

WIDE_INCHES = 8.0      # a figure wider than this spans both columns of the plot grid
#: time plots (x in seconds) whose function draws no check markers: marked here
MARK_AFTER = ("clearance",)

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
tr.nc td { background:#eef1f5 !important; color:var(--muted); }
tr.nc td.verdict { color:#5f6b7a; font-weight:700; }
tr.warn td { background:#fff6e5 !important; }
.assumes { border-left:5px solid #d9a441; }
.assumes ul { margin:4px 0; padding-left:20px; }
.assumes li { margin:3px 0; }
.assumes .kind { display:inline-block; min-width:120px; color:#8a4b00; font-weight:650;
                 font-size:13px; }
.cards.worst-margins { flex-wrap:wrap; }
.card.worst { flex:1 1 170px; min-width:170px; max-width:250px; border-width:2px; }
.card.worst.green { border-color:#a8d5b5; background:var(--passbg); }
.card.worst.amber { border-color:#f3d19e; background:#fff6e5; }
.card.worst.red { border-color:#f1b0aa; background:var(--failbg); }
.card.worst.grey { border-color:var(--line); background:#f3f5f8; color:var(--muted); }
.card.worst .v { font-size:18px; }
.card.worst .where, .card.worst .note { font-size:12px; color:#3b4556; }
.card.worst img.pose { display:block; width:100%; max-width:220px; height:auto; margin-top:6px;
                       border:1px solid var(--line); border-radius:4px; background:#fff; }
td.detail { font-size:13px; color:#3b4556; }
td.detail details.more summary { display:inline; font-size:12px; }
table.checks td.when { white-space:nowrap; }
td.hot { background:#fff1d6; color:#8a4b00; font-weight:650; }
.warnline { background:#fff6e5; border:1px solid #f3d19e; border-radius:6px; padding:6px 10px; }
table.margins th { font-size:13px; }
table.margins thead th { text-align:center; }
table.grid td.unit, table.grid th.unit { color:var(--muted); white-space:nowrap; }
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
table.qty th { text-align:left; font-weight:500; color:#3b4556; background:#fbfcfd; }
table.qty thead th { font-weight:600; background:#eef1f5; }
details.raw { margin-top:14px; border-top:1px solid var(--line); padding-top:6px; }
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
                skipped, animation_gif: bytes | None, created: str | None = None,
                collision=None) -> str:
    """The page. ``figures``: [(name, caption, png bytes, wide)]; ``skipped``: {name: why};
    ``collision``: the links' CollisionModel (the robot's capsules on the worst-margin
    cards), if any."""
    margins = (metrics or {}).get("margins") or _margins_of(trajs, model, problem)
    name = getattr(problem, "name", None) or getattr(model, "name", "run")
    lim = _limits_of(problem, model)
    p, f, n = checks_summary(checks)
    asked = asked_checks(problem)
    metrics = metrics or {}
    if not checks and asked:
        verdict = (f'<span class="badge fail">{len(asked)} check'
                   f'{"s" if len(asked) != 1 else ""} not evaluated</span>')
    elif not checks:
        verdict = '<span class="badge na">no checks</span>'
    elif f:
        verdict = f'<span class="badge fail">{f} of {p + f + n} checks FAILED</span>'
    elif not p and not n:
        verdict = '<span class="badge na">no check evaluated</span>'
    else:
        verdict = f'<span class="badge pass">all {p} checks passed</span>' + (
            f' <span class="badge na">{n} not evaluated</span>' if n else "")
    nc = not_checked_count(checks)
    if nc:
        verdict += f' <span class="badge na">{nc} not checked</span>'
    metrics = metrics or {}
    created = created or str(metrics.get("created") or _dt.datetime.now().strftime("%Y-%m-%d %H:%M"))
    if metrics.get("run_id"):
        created += f" · run {metrics['run_id']}"
    cards = [("model", getattr(model, "name", "?")), ("nq / nu", f"{model.nq} / {model.nu}")]
    if plan_info:
        cards.append(("plan", f"{plan_info.get('method', '?')} · {plan_info.get('status', '?')}"))
    for key in ("plan", "retimed", "tracked"):
        traj = trajs.get(key)
        if traj is not None:
            cards.append((f"{key} duration", f"{traj.duration:.3f} s"))
    run_cards = "".join(f'<div class="card"><div class="k">{esc(k)}</div><div class="v">'
                         f'{esc(v)}</div></div>' for k, v in cards)
    worst = worst_margins(margins, checks)
    worst_html = cards_html(worst, model=model, trajs=trajs,
                             problem=problem, collision=collision)
    try:
        scene3d_html = _scene3d.scene_section(_scene3d.scene_data(
            problem, model, trajs, checks, collision=collision, margins_cards=worst))
    except Exception as exc:  # noqa: BLE001 - the page says why the scene is missing
        log.warning("3-D scene failed: %s", exc, exc_info=True)
        scene3d_html = (f'<section id="scene3d"><h2>3-D scene</h2><p class="error">not drawn: '
                        f'{esc(type(exc).__name__)}: {esc(exc)}</p></section>')
    try:
        iplots_html = _interactive.interactive_section(problem, model, trajs, lim)
    except Exception as exc:  # noqa: BLE001 - the static plots stay; the page says why
        log.warning("interactive plots failed: %s", exc, exc_info=True)
        iplots_html = (f'<section id="iplots"><h2>Interactive plots</h2><p class="error">not '
                       f'drawn: {esc(type(exc).__name__)}: {esc(exc)}</p></section>')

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
                     f"{esc(_animation.pick_trajectory(trajs)[0])} trajectory (its link capsules, "
                     "from the collision model or the URDF's default capsules, and its joint "
                     "chain where the model gives them, else the tool and its trace)"
                     "</figcaption></figure></section>")
    nav = [("summary", "Summary"), ("assumptions", "Assumes"), ("checks", "Checks"),
           ("margins", "Margins")]
    if scene3d_html:
        nav.append(("scene3d", "3-D"))
    nav.append(("plots", "Plots"))
    if iplots_html:
        nav.append(("iplots", "Zoom plots"))
    if anim_html:
        nav.append(("animation", "Animation"))
    nav += [("problem", "Problem"), ("model", "Model"), ("plan", "Plan"), ("retime", "Retime"),
            ("trajectories", "Trajectories"), ("metrics", "Run"), ("raw", "Raw data")]
    nav_html = "".join(f'<a href="#{a}">{esc(t)}</a>' for a, t in nav)
    metrics_html = _run_section(problem, metrics or {})
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>Design review — {esc(name)}</title>
<style>{CSS}{_scene3d.SCENE_CSS}</style></head>
<body>
<header><h1>Design review — {esc(name)}</h1>
<div class="sub">workbench report · {esc(created)} · {verdict}</div></header>
<nav>{nav_html}</nav>
<main>
<section id="summary"><h2>Summary</h2>{_status_html(metrics or {})}{worst_html}<h3>Run</h3><div class="cards">{run_cards}</div></section>
{assumptions_html(metrics)}
<section id="checks"><h2>Checks</h2><p>{verdict}</p>{_checks_section(checks, asked, metrics, plan_info)}</section>
<section id="margins"><h2>Margins to the limits</h2>{margins_section(margins)}</section>
{scene3d_html}
<section id="plots"><h2>Plots</h2>{plots_html}</section>
{iplots_html}
{anim_html}
<section id="problem"><h2>Problem</h2>{_problem_section(problem)}</section>
<section id="model"><h2>Model</h2>{_model_section(model, lim)}</section>
<section id="plan"><h2>Plan — solver statistics</h2>{_plan_section(plan_info)}</section>
<section id="retime"><h2>Retime</h2>{_retime_section(trajs, phase, metrics or {})}</section>
<section id="trajectories"><h2>Trajectories</h2>{_trajectories_section(trajs, lim)}</section>
<section id="metrics"><h2>Run, stage times and raw data</h2>{metrics_html}</section>
</main>
<footer>generated by workbench · self-contained file: no external resources</footer>
</body></html>
"""


def _margins_of(trajs, model, problem):
    """The margins of ``trajs`` where the metrics carry none (a report made from Python)."""
    from ..checks import margins
    try:
        return margins(trajs, model, _limits_of(problem, model))
    except Exception as exc:  # noqa: BLE001 - a summary; the page says why it is missing
        log.warning("margins failed: %s", exc, exc_info=True)
        return {}


CAPTIONS = {
    "joints": "joint positions and velocities; red: beyond the limits",
    "torques": "actuator inputs against ±τ max (tracked: commanded and applied)",
    "phase": "q̇ against q per joint; ○ start, × end",
    "ee_path": "the tool's path with obstacles, waypoints and the contact surface",
    "clearance": "the distance (coal) over time of the link pairs that come closest, on the "
                 "links' collision geometry, and the margin",
    "velocity_profile": "toppra phase plane: controllable sets, maximum velocity curve, "
                        "the chosen ṡ coloured by the active constraint",
    "tracking": "tracking error of the simulation against its reference",
    "ee_force": "simulated tool force and its Jᵀ estimate against the limit",
    "mpc_timing": "the MPC's solve time per tick (wall clock; thread CPU grey) against the "
                  "tick period, over time and as a histogram",
    "optima": "the joint paths of the distinct local optima the starts reached; the plan "
              "is the best (solid)",
}


def clearance_caption(metrics: Mapping | None, collision_model=None) -> str:
    """The clearance plot's caption: the exact (coal) distance of the links' geometry where
    every link has its own; where some are fallback capsules (``metrics["assumptions"]``
    has a "geometry" entry, or ``collision_model.fallback_links`` names links), it says the
    distance is measured on those capsules, never "the true geometry"."""
    fallback = list(getattr(collision_model, "fallback_links", None) or [])
    geometry = [a for a in ((metrics or {}).get("assumptions") or [])
                if isinstance(a, Mapping) and a.get("kind") == "geometry"]
    if fallback:
        names = ", ".join(fallback[:6]) + (f" and {len(fallback) - 6} more"
                                           if len(fallback) > 6 else "")
        return ("the distance (coal) over time of the link pairs that come closest, and the "
                f"margin; measured on fallback capsules for {len(fallback)} "
                f"link{'s' if len(fallback) != 1 else ''} ({names}), not on their true "
                "geometry (see what this verdict assumes)")
    if geometry:
        return ("the distance (coal) over time of the link pairs that come closest, and the "
                "margin; measured on the collision geometry as built, with the stand-ins "
                "listed under what this verdict assumes (geometry), not the true geometry")
    if collision_model is not None:
        return ("the exact (coal) distance over time of the link pairs that come closest, "
                "on the links' own collision geometry, and the margin")
    return CAPTIONS["clearance"]


def make_report(out_dir: str | Path, *, problem=None, model, trajs: Mapping, plan_info=None,
                checks=None, phase=None, metrics=None, plots: Iterable[str] | None = None,
                formats: Iterable[str] = ("png",), animation: bool = False,
                strict: bool = False, optima=None) -> dict[str, Path]:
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
    if optima is not None and len(optima) > 1 and "optima" not in plot_names:
        plot_names.append("optima")           # the starts found other optima: show them
    formats = [f.lower().lstrip(".") for f in formats] or ["png"]
    lim = _limits_of(problem, model)
    ctx = dict(problem=problem, phase=phase, limits=lim, checks=checks or {})
    if optima is not None:
        ctx["optima"] = optima
    col = problem.collision() if hasattr(problem, "collision") else None
    if col is not None and col.links is not None:
        ctx["collision"] = col.links
        # the verdict's series and pair table (measured once by the checks), else a Clearance
        last = getattr(col, "last_clearances", None) or {}
        best = (getattr(col, "last_verdict", None) or last.get("tracked")
                or last.get("retimed") or last.get("plan"))
        if best is not None:
            ctx["clearance"] = best
            ctx["clearance_margin"] = col.margin
        if "clearance" not in plot_names:
            plot_names.append("clearance")     # the links' clearance: always shown
    # the MPC solve time per tick: drawn when the run tracked with mpc (not a plot one asks for)
    tracked = trajs.get("tracked")
    if tracked is not None and "mpc_solve_us" in tracked.extra and "mpc_timing" not in plot_names:
        plot_names.append("mpc_timing")
    written: dict[str, Path] = {}
    figures, skipped = [], {}
    plot_dir = out_dir / "plots"
    for pname in plot_names:
        # "optima" is drawn only when the starts found several (not a plot one asks for)
        fn = (_plots.optima if pname == "optima" else _plots.mpc_timing if pname == "mpc_timing"
              else _plots.PLOT_FUNCTIONS.get(pname))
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
        if pname in MARK_AFTER:           # a time plot that draws no check markers itself
            mark_check_times([ax for ax in fig.axes if ax.get_visible()], checks)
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
        caption = (clearance_caption(metrics, ctx.get("collision")) if pname == "clearance"
                   else CAPTIONS.get(pname, ""))
        figures.append((pname, caption, png, wide))
        fig.clear()
    gif_bytes = None
    if animation:
        try:
            gif = _animation.write_gif(out_dir / "animation.gif", trajs, model, problem=problem,
                                       collision=ctx.get("collision"))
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
                       figures=figures, skipped=skipped, animation_gif=gif_bytes,
                       collision=ctx.get("collision"))
    report = out_dir / "report.html"
    report.write_text(page, encoding="utf-8")
    written["report.html"] = report
    log.info("report written to %s in %.2f s", report, time.perf_counter() - t_start)
    return written
