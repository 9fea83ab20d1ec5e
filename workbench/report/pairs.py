"""The clearance of each link pair, as tables of ``report.html``, from
``checks["min_clearance"]["pairs"]``: records ``{"a", "b", "kind" ("obstacle" | "self" |
"tool" | "contact"), "status" ("moving" | "fixed" | "excluded"), "min" (m, signed), "t" (s),
"trajectory" ("plan" | "retimed" | "tracked"), "margin" (m, the pair's design margin),
"why"}``.

* moving pairs, closest first: minimum [mm], the trajectory and time it occurs at, the
  design margin and the headroom min − margin [mm], coloured on the headroom scale of
  :mod:`.summary` (the :data:`SHOWN` closest in the table, the others folded below it);
* fixed pairs (both bodies rigid to the base, or a fixed link against an obstacle: their
  distance cannot change) in a separate small table, never the headline;
* excluded pairs listed with why they were left out.
"""
from __future__ import annotations

import math
from typing import Mapping

from ..text import readable
from .markup import esc
from .summary import clearance_level

LEVEL_ROW = {"red": "fail", "amber": "warn", "green": "pass", "grey": "na"}
#: the closest moving pairs shown in the table; the others in a <details> block below it
SHOWN = 10


def _mm(v) -> str:
    try:
        v = float(v)
    except (TypeError, ValueError):
        return "—"
    return readable(v) if not math.isfinite(v) else f"{1000 * v:.1f}"


def _pair(r) -> str:
    return f"{r.get('a', '?')} – {r.get('b', '?')}"


def pairs_of(checks: Mapping | None) -> list[dict]:
    """The per-pair records of the clearance check (empty where it has none)."""
    c = (checks or {}).get("min_clearance")
    pairs = c.get("pairs") if isinstance(c, Mapping) else None
    return [p for p in (pairs or []) if isinstance(p, Mapping)]


def clearance_pairs_html(checks: Mapping | None) -> str:
    """The moving, fixed and excluded pairs' tables (nothing without per-pair records)."""
    pairs = pairs_of(checks)
    if not pairs:
        return ""
    moving = [p for p in pairs if p.get("status", "moving") == "moving"]
    fixed = [p for p in pairs if p.get("status") == "fixed"]
    excluded = [p for p in pairs if p.get("status") == "excluded"]
    out = ['<h3 id="clearance-pairs">Clearance per pair</h3>']
    if moving:
        rows = []
        for p in sorted(moving, key=lambda r: _key(r.get("min"))):
            d, m = p.get("min"), p.get("margin")
            level = clearance_level(_float(d), _float(m))
            head = (_float(d) - _float(m)) if _finite(d) and _finite(m) else None
            t = p.get("t")
            rows.append(f'<tr class="{LEVEL_ROW[level]}"><td>{esc(_pair(p))}</td>'
                        f'<td>{esc(p.get("kind", ""))}</td><td class="num">{_mm(d)}</td>'
                        f'<td>{esc(p.get("trajectory", ""))}</td>'
                        f'<td class="num">{esc(readable(_float(t))) if _finite(t) else "—"}</td>'
                        f'<td class="num">{_mm(m)}</td><td class="num">{_mm(head)}</td></tr>')
        head = ('<table class="grid narrow pairs moving"><thead><tr><th>pair</th>'
                "<th>kind</th><th>minimum [mm]</th><th>trajectory</th><th>when [s]</th>"
                "<th>design margin [mm]</th><th>headroom [mm]</th></tr></thead><tbody>")
        out.append(head + "".join(rows[:SHOWN]) + "</tbody></table>")
        if len(rows) > SHOWN:
            out.append(f"<details><summary>{len(rows) - SHOWN} more moving pair"
                       f"{'s' if len(rows) - SHOWN != 1 else ''}, farther apart</summary>"
                       + head.replace("pairs moving", "pairs moving more")
                       + "".join(rows[SHOWN:]) + "</tbody></table></details>")
    else:
        out.append('<p class="muted">no moving pair was measured</p>')
    if fixed:
        rows = "".join(f'<tr class="na"><td>{esc(_pair(p))}</td><td>{esc(p.get("kind", ""))}'
                       f'</td><td class="num">{_mm(p.get("min"))}</td>'
                       f'<td class="detail">{esc(p.get("why") or "")}</td></tr>' for p in fixed)
        out.append('<h3>Fixed pairs</h3><p class="muted">fixed: cannot move relative to each '
                   "other (both rigid to the base, or a fixed link against the scene): their "
                   "distance is the same throughout, not part of the clearance verdict.</p>"
                   '<table class="grid narrow pairs fixed"><thead><tr><th>pair</th><th>kind'
                   "</th><th>distance [mm]</th><th>why</th></tr></thead><tbody>" + rows
                   + "</tbody></table>")
    if excluded:
        items = "".join(f'<li><b>{esc(_pair(p))}</b> ({esc(p.get("kind", ""))}): excluded — '
                        f'{esc(p.get("why") or "no reason given")}</li>' for p in excluded)
        out.append(f'<h3>Excluded pairs</h3><ul class="pairs excluded">{items}</ul>')
    return "".join(out)


def _float(v):
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def _finite(v) -> bool:
    return math.isfinite(_float(v))


def _key(v):
    f = _float(v)
    return f if not math.isnan(f) else math.inf
