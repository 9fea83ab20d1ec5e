"""The top of ``report.html``: the worst margins as cards on a headroom scale, each with the
robot drawn at its instant, and the "What this verdict assumes" box.

Worst margins (:func:`worst_margins`), of the most faithful trajectory there is (tracked,
else retimed, else the plan), from ``metrics["margins"]`` and the checks:

==================  =====================================  ===========================
card                value                                  red / amber (else green)
==================  =====================================  ===========================
torque              peak |τ| / τ max, in %                 > 100 % / ≥ 90 %
speed               peak |q̇| / q̇ max, in %                 > 100 % / ≥ 90 %
position            least distance to a position limit     < 0 / < 10 % of the range
force               peak |f| / its limit, in %             > 100 % / ≥ 90 %
clearance           least clearance of a moving pair, mm   < the limit / < limit + 10 mm
==================  =====================================  ===========================

"Red" is beyond the limit, "amber" within 10 % of it (10 mm for a clearance), "grey" where
there is no limit or nothing was measured.
"""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np
from matplotlib.figure import Figure

from ..checks import TRAJ_ORDER  # the most faithful trajectory first
from ..text import readable
from .markup import data_uri, esc, figure_png

#: a ratio (τ, q̇, force to their limits) at or above this is amber, above 1 red
AMBER_RATIO = 0.9
#: a position margin below this fraction of the joint's range is amber, below 0 red
AMBER_POSITION = 0.10
#: a clearance less than this above its limit [m] is amber, below the limit red
AMBER_CLEARANCE_M = 0.010


def ratio_level(r) -> str:
    """"red" beyond the limit (r > 1), "amber" within 10 % of it, "green", or "grey" (None)."""
    if r is None or math.isnan(float(r)):
        return "grey"
    return "red" if r > 1.0 else "amber" if r >= AMBER_RATIO else "green"


def position_level(d, rng) -> str:
    """Distance ``d`` to the nearest position limit against the joint's range ``rng``."""
    if d is None:
        return "grey"
    if d < 0:
        return "red"
    if rng is not None and np.isfinite(rng) and rng > 0 and d < AMBER_POSITION * rng:
        return "amber"
    return "green"


def clearance_level(d, limit) -> str:
    """Clearance ``d`` [m] against its limit [m] (0 where none is given)."""
    if d is None or (isinstance(d, float) and math.isnan(d)):
        return "grey"
    limit = 0.0 if limit is None or not np.isfinite(limit) else float(limit)
    return "red" if d < limit else "amber" if d < limit + AMBER_CLEARANCE_M else "green"


def _num(v):
    return isinstance(v, (int, float, np.number)) and not isinstance(v, bool)


def _finite(v):
    return _num(v) and math.isfinite(float(v))


def _most_faithful(margins: Mapping):
    for name in TRAJ_ORDER:
        if isinstance(margins.get(name), Mapping):
            return name, margins[name]
    return None, None


def worst_margins(margins: Mapping | None, checks: Mapping | None) -> list[dict]:
    """The five worst-margin cards: ``[{"key", "title", "value" (text), "level"
    ("red"|"amber"|"green"|"grey"), "joint", "t" (s or None), "trajectory", "note"}]``
    (see the module's table). ``margins``: ``metrics["margins"]``; ``checks``: name ->
    verdict dict."""
    margins = margins or {}
    checks = checks or {}
    name, m = _most_faithful(margins)
    m = m or {}
    rows = {r.get("joint"): r for r in m.get("joints", []) or []}
    cards = []
    for key, title, what, kind in (("tau_ratio", "torque", "τ max", "torque"),
                                   ("dq_ratio", "speed", "q̇ max", "speed")):
        w = m.get(f"max_{key}")
        if isinstance(w, Mapping) and _finite(w.get("value")):
            r = float(w["value"])
            cards.append(dict(key=key, title=f"worst {title}", value=f"{100 * r:.1f} % of {what}",
                              level=ratio_level(r), joint=w.get("joint"), t=w.get("t"),
                              trajectory=name, note=f"headroom {100 * (1 - r):.1f} %"))
        else:
            cards.append(dict(key=key, title=f"worst {title}", value="no limit", level="grey",
                              joint=None, t=None, trajectory=name,
                              note=f"the model has no {kind} limits" if m else "not measured"))
    w = m.get("min_position_margin")
    if isinstance(w, Mapping) and _finite(w.get("value")):
        row = rows.get(w.get("joint"), {})
        lo, hi = row.get("q_lower"), row.get("q_upper")
        rng = (hi - lo) if _finite(lo) and _finite(hi) else None
        pct = row.get(f"to_{w.get('side')}_pct")
        unit = row.get("unit", "")
        d = float(w["value"])
        cards.append(dict(key="position", title="worst position margin",
                          value=f"{readable(d)} {unit}".strip(), level=position_level(d, rng),
                          joint=f"{w.get('joint')} ({w.get('side')})", t=w.get("t"),
                          trajectory=name,
                          note=("beyond the limit" if d < 0 else
                                f"{pct:.3g} % of the range" if _finite(pct) else "")))
    else:
        cards.append(dict(key="position", title="worst position margin", value="no limit",
                          level="grey", joint=None, t=None, trajectory=name,
                          note="no finite position limits" if m else "not measured"))
    cards.append(_force_card(checks))
    cards.append(_clearance_card(checks))
    return cards


def _check_card(checks, key):
    c = checks.get(key)
    if not isinstance(c, Mapping):
        return None
    if c.get("checked", True) is False or c.get("passed") is None:
        return None
    return c


def _force_card(checks) -> dict:
    c = _check_card(checks, "max_ee_force")
    if c is None or not _finite(c.get("value")) or not _finite(c.get("limit")) or not (
            float(c["limit"]) > 0):
        return dict(key="force", title="worst tool force", value="not checked", level="grey",
                    joint=None, t=None, trajectory=None, note="no tool-force check")
    r = float(c["value"]) / float(c["limit"])
    return dict(key="force", title="worst tool force", value=f"{100 * r:.1f} % of the limit",
                level=ratio_level(r), joint=c.get("where") or "tool",
                t=c.get("when") if _finite(c.get("when")) else None, trajectory=None,
                note=f"{readable(float(c['value']))} N of {readable(float(c['limit']))} N")


def _clearance_card(checks) -> dict:
    c = _check_card(checks, "min_clearance")
    if c is None or not _num(c.get("value")) or (isinstance(c.get("value"), float)
                                                  and math.isnan(c["value"])):
        return dict(key="clearance", title="least clearance", value="not checked", level="grey",
                    joint=None, t=None, trajectory=None, note="no clearance check")
    d = float(c["value"])
    limit = float(c["limit"]) if _finite(c.get("limit")) else 0.0
    where, traj = c.get("where"), None
    moving = [p for p in (c.get("pairs") or []) if isinstance(p, Mapping)
              and p.get("status", "moving") == "moving" and _finite(p.get("min"))]
    if moving:                       # the headline pair's record: its trajectory and time
        p = min(moving, key=lambda r: float(r["min"]))
        if abs(float(p["min"]) - d) <= 1e-9 + 1e-6 * abs(d):
            where, traj = f"{p.get('a')} – {p.get('b')}", p.get("trajectory")
    return dict(key="clearance", title="least clearance",
                value=f"{1000 * d:.1f} mm" if math.isfinite(d) else readable(d),
                level=clearance_level(d, limit), joint=where,
                t=c.get("when") if _finite(c.get("when")) else None, trajectory=traj,
                note=f"limit {1000 * limit:.1f} mm")


# -- the robot at an instant ------------------------------------------------------------
def pose_png(model, traj, t: float, *, problem=None, collision=None, size=(2.2, 1.7)) -> bytes | None:
    """A small PNG of the robot at time ``t`` of ``traj``: its stick figure (the model's
    ``link_points``) and, where ``collision`` is given, its capsules, with the scene's
    obstacles; a planar robot in its x–y plane, a spatial one in the side (x–z) view. None
    where the model gives no joint positions."""
    from .scene import (_draw_scene_projection, _equal_bounds, capsule_extent_points,
                        draw_link_capsules, draw_scene_2d, link_capsules_at, points_at)
    if traj is None or t is None or getattr(model, "link_points", None) is None:
        return None
    q = traj.sample(np.array([float(t)])).q
    pts = points_at(model, q)
    if pts is None:
        return None
    P = pts[0]                                     # (dim, n_points)
    dim = P.shape[0]
    a, b = (0, 1) if dim == 2 else (0, 2)
    caps = link_capsules_at(collision, q)
    allp = [P]
    if caps is not None:
        allp.append(capsule_extent_points(caps[0][0], caps[1][0], caps[2])[:dim])
    lo, hi = _equal_bounds(np.hstack(allp), pad=0.15)
    fig = Figure(figsize=size)          # a fixed frame: no layout pass (half the time)
    ax = fig.add_axes((0.03, 0.03, 0.94, 0.84))
    if dim == 2:
        draw_scene_2d(ax, problem, model, (lo[0], hi[0], lo[1], hi[1]))
    else:
        _draw_scene_projection(ax, problem, model, (a, b), (lo, hi))
    if caps is not None:
        draw_link_capsules(ax, caps[0][0], caps[1][0], caps[2], axes_ij=(a, b), alpha=0.3)
    ax.plot(P[a], P[b], "-o", color="#1d2a3a", lw=2.0, ms=3)
    ax.set_xlim(lo[a], hi[a])
    ax.set_ylim(lo[b], hi[b])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xticks([])
    ax.set_yticks([])
    for tx in ax.texts:                # obstacle names: unreadable at this size
        tx.set_visible(False)
    ax.set_title(f"t = {float(t):.3g} s" + ("" if dim == 2 else "  (side view x–z)"),
                 fontsize=7)
    png = figure_png(fig, dpi=100)
    fig.clear()
    return png


def cards_html(cards, *, model=None, trajs=None, problem=None, collision=None) -> str:
    """The worst-margin cards (``worst_margins``), each coloured by its level, with its
    joint and time and the robot at that instant where the model can be drawn (once per
    trajectory and instant: cards at the same instant share the picture)."""
    trajs = trajs or {}
    out = []
    drawn = {}                                     # (id(traj), t) -> png bytes or None
    for c in cards:
        img = ""
        if c.get("t") is not None and model is not None:
            traj = trajs.get(c.get("trajectory")) if c.get("trajectory") else None
            if traj is None:
                traj = next((trajs[n] for n in TRAJ_ORDER if trajs.get(n) is not None), None)
            key = (id(traj), float(c["t"]))
            if key not in drawn:
                try:
                    drawn[key] = pose_png(model, traj, float(c["t"]), problem=problem,
                                          collision=collision)
                except Exception:  # noqa: BLE001 - the card stands without its picture
                    drawn[key] = None
            png = drawn[key]
            if png is not None:
                img = (f'<img class="pose" alt="the robot at t = {float(c["t"]):.4g} s" '
                       f'src="{data_uri(png, "image/png")}">')
        where = []
        if c.get("joint"):
            where.append(esc(c["joint"]))
        if c.get("t") is not None:
            where.append(f"t = {esc(readable(float(c['t'])))} s")
        if c.get("trajectory"):
            where.append(esc(c["trajectory"]))
        out.append(f'<div class="card worst {c["level"]}" data-key="{esc(c["key"])}">'
                   f'<div class="k">{esc(c["title"])}</div><div class="v">{esc(c["value"])}</div>'
                   f'<div class="where">{" · ".join(where) or "&nbsp;"}</div>'
                   f'<div class="note">{esc(c.get("note") or "")}</div>{img}</div>')
    return ('<h3>Worst margins</h3><p class="muted legend">green: 10 % or more headroom · '
            "amber: within 10 % of the limit (10 mm for a clearance) · red: beyond it · grey: "
            "no limit or not checked</p>"
            f'<div class="cards worst-margins">{"".join(out)}</div>')


# -- what the verdict assumes -------------------------------------------------------------
KIND_TITLES = {"geometry": "geometry", "locked_joints": "locked joints",
               "dissipation": "friction, damping, contact", "model_error": "model error",
               "retime": "retiming", "starts": "starts", "clearance_pairs": "clearance pairs",
               "not_checked": "not checked"}


def assumptions_html(metrics: Mapping | None) -> str:
    """The "What this verdict assumes" box: one item per ``metrics["assumptions"]`` entry
    (``{"kind", "text"}``), "nothing beyond the model as given" for an empty list, "not
    recorded" where the run kept none."""
    items = (metrics or {}).get("assumptions")
    head = '<section id="assumptions" class="assumes"><h2>What this verdict assumes</h2>'
    if items is None:
        return (head + '<p class="muted">not recorded for this run (its metrics.json has no '
                "assumptions)</p></section>")
    rows = []
    for a in items or []:
        if isinstance(a, Mapping):
            kind, text = str(a.get("kind", "")), a.get("text", "")
        else:
            kind, text = "", a
        rows.append(f'<li class="assumption" data-kind="{esc(kind)}"><span class="kind">'
                    f"{esc(KIND_TITLES.get(kind, kind) or 'note')}</span> {esc(text)}</li>")
    if not rows:
        return head + "<p>nothing beyond the model as given</p></section>"
    return head + f'<ul class="assumptions">{"".join(rows)}</ul></section>'
