"""The margins section of ``report.html``: how close each trajectory comes to each limit,
per joint (from ``metrics["margins"]``, see :func:`workbench.checks.margins`)."""
from __future__ import annotations

from typing import Mapping

from .markup import esc

#: a ratio at or above this, or a position margin at or below ``HOT_PCT`` % of the range,
#: is marked (the limit is active: within 1 % of it)
HOT_RATIO = 0.99
HOT_PCT = 1.0


def _num(v, fmt="{:.3g}") -> str:
    return "—" if v is None else fmt.format(v)


def _cell(text, hot=False, title="") -> str:
    cls = ' class="num hot"' if hot else ' class="num"'
    t = f' title="{esc(title)}"' if title else ""
    return f"<td{cls}{t}>{esc(text)}</td>"


def _ratio_cell(r, t):
    if r is None:
        return _cell("—")
    return _cell(f"{r:.3f}" + (f" @ {t:.3g} s" if t is not None else ""), r >= HOT_RATIO)


def _time_cell(s):
    return _cell("—" if s is None else ("0" if s == 0 else f"{s:.3g}"), bool(s))


def _pos_cell(row, side):
    d, pct, t = row.get(f"to_{side}"), row.get(f"to_{side}_pct"), row.get(f"to_{side}_t")
    if d is None:
        return _cell("— (no limit)")
    text = f"{d:.3g} {row.get('unit', '')}" + (f" ({pct:.3g} %)" if pct is not None else "")
    return _cell(text, pct is not None and pct <= HOT_PCT,
                 f"closest at t = {t:.4g} s" if t is not None else "")


HEAD = ("<tr><th rowspan=2>joint</th><th colspan=3>torque</th><th colspan=2>speed</th>"
        "<th colspan=2>lower position limit</th><th colspan=2>upper position limit</th></tr>"
        "<tr><th>peak |τ|/τ<sub>max</sub> @ t</th><th>RMS τ</th><th>at limit [s]</th>"
        "<th>peak |q̇|/q̇<sub>max</sub> @ t</th><th>at limit [s]</th>"
        "<th>min distance (% of range)</th><th>at limit [s]</th>"
        "<th>min distance (% of range)</th><th>at limit [s]</th></tr>")


def margins_table(m: Mapping) -> str:
    rows = []
    for r in m.get("joints", []):
        rows.append("<tr><td><b>" + esc(r.get("joint")) + "</b></td>"
                    + _ratio_cell(r.get("tau_ratio"), r.get("tau_ratio_t"))
                    + _cell(_num(r.get("tau_rms")) + (
                        (" N" if r.get("unit") == "m" else " N·m")
                        if r.get("tau_rms") is not None else ""))
                    + _time_cell(r.get("at_tau_s"))
                    + _ratio_cell(r.get("dq_ratio"), r.get("dq_ratio_t"))
                    + _time_cell(r.get("at_dq_s"))
                    + _pos_cell(r, "lower") + _time_cell(r.get("at_lower_s"))
                    + _pos_cell(r, "upper") + _time_cell(r.get("at_upper_s")) + "</tr>")
    return (f'<table class="grid margins"><thead>{HEAD}</thead><tbody>{"".join(rows)}'
            "</tbody></table>")


def margins_section(margins: Mapping | None) -> str:
    if not margins:
        return '<p class="muted">no trajectory to measure</p>'
    out = ['<p class="muted">How close each trajectory comes to each limit. “at limit”: the '
           "time within 1 % of it (of the range, for positions); marked cells are at a limit. "
           "Peak torque ratios use the commanded τ where the controller saturated; RMS the "
           "applied τ.</p>"]
    for name in ("plan", "retimed", "tracked"):
        m = margins.get(name)
        if not isinstance(m, Mapping):
            continue
        active = m.get("limits_active") or []
        note = (f'<p class="warnline"><b>Limits active:</b> {esc("; ".join(active))}</p>'
                if active else '<p class="muted">no limit is active (every one more than 1 % '
                               "away throughout)</p>")
        out.append(f"<h3>{esc(name)} <span class=\"muted\">(T = {m.get('duration', 0):.4g} s, "
                   f"{m.get('samples', '?')} samples)</span></h3>" + note + margins_table(m))
    return "".join(out)
