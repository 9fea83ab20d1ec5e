"""Sweeps follow their neighbours: which points of a sweep ended in another basin.

Neighbouring points of a sweep solve nearly the same problem, so their optima should vary
smoothly along each axis. Two flags, per point:

- ``trend``: along a numeric axis, the point's plan objective is off the straight line
  through its two neighbours by more than :data:`TREND_RTOL` of that line's value (a point
  whose objective jumps away from both of its neighbours);
- ``basin``: continuation along the axis — the point's problem re-planned from each
  neighbour's saved solution (``plan_solution.npz`` as ``plan.guess``, plan only, in this
  process) reaches a lower objective than the point itself did: its own run fell into a
  worse local optimum, and the better one is named.

``follow(records, keys)`` returns one dict per case id: ``{"trend": bool, "basin": None |
{"from": case id, "objective": J}, "note": str}``. An improved point's solution is kept
(``workdir/<case id>.npz``) and passed on to its own neighbours, until nothing improves;
at most :data:`MAX_RESOLVES` re-plans are made (trend-flagged points first).
"""
from __future__ import annotations

import math
from pathlib import Path

from ..errors import WorkbenchError

TREND_RTOL = 0.05
BASIN_RTOL = 1e-4
MAX_RESOLVES = 60


def _objective(rec: dict) -> float:
    m = rec.get("metrics") or {}
    plan = m.get("plan") if isinstance(m.get("plan"), dict) else {}
    v = plan.get("objective", m.get("objective", m.get("plan_objective")))
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def _numeric(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def lines(records: list[dict], keys: list[str]) -> list[list[dict]]:
    """The sweep's lines: for each axis, the points that share every other key, in order."""
    out = []
    for k in keys:
        others = [o for o in keys if o != k]
        groups: dict[tuple, list[dict]] = {}
        for r in records:
            pt = r.get("point", {})
            groups.setdefault(tuple(repr(pt.get(o)) for o in others), []).append(r)
        for g in groups.values():
            if len(g) < 2:
                continue
            if all(_numeric(r.get("point", {}).get(k)) for r in g):
                g = sorted(g, key=lambda r: r["point"][k])
            out.append([{"axis": k, **r} for r in g])
    return out


def follow(records: list[dict], keys: list[str], problem_path, base_overrides: dict,
           resolve: bool = True, workdir=None) -> dict[str, dict]:
    flags = {r["case_id"]: {"trend": False, "basin": None, "note": ""} for r in records
             if "case_id" in r}
    lns = lines(records, keys)
    # 1. the trend along numeric axes
    for ln in lns:
        k = ln[0]["axis"]
        if not all(_numeric(r["point"].get(k)) for r in ln):
            continue
        for a, b, c in zip(ln, ln[1:], ln[2:]):
            ja, jb, jc = _objective(a), _objective(b), _objective(c)
            if not all(math.isfinite(j) for j in (ja, jb, jc)):
                continue
            xa, xb, xc = (float(r["point"][k]) for r in (a, b, c))
            if xc == xa:
                continue
            pred = ja + (jc - ja) * (xb - xa) / (xc - xa)
            if abs(jb - pred) > TREND_RTOL * max(abs(pred), 1e-12) and (
                    (jb - ja) * (jb - jc) > 0):          # above or below both neighbours
                f = flags[b["case_id"]]
                f["trend"] = True
                f["note"] = (f"objective {jb:.6g} breaks the trend along {k} "
                             f"(neighbours {ja:.6g}, {jc:.6g})")
    if not resolve:
        return flags
    # 2. continuation: each point re-planned from its neighbours' solutions, an improved
    #    point's solution passed on along the line, until nothing improves
    pairs = []
    for ln in lns:
        for a, b in zip(ln, ln[1:]):
            pairs += [(a, b), (b, a)]            # (target, source)
    flagged = {cid for cid, f in flags.items() if f["trend"]}
    pairs.sort(key=lambda p: (p[0]["case_id"] not in flagged, p[0]["case_id"]))
    objs = {r["case_id"]: _objective(r) for r in records if "case_id" in r}
    sols = {r["case_id"]: Path(r.get("run_dir") or "") / "plan_solution.npz"
            for r in records if "case_id" in r}
    tried: set[tuple[str, float]] = set()
    done, changed = 0, True
    while changed and done < MAX_RESOLVES:
        changed = False
        for target, source in pairs:
            if done >= MAX_RESOLVES:
                break
            t, src = target["case_id"], source["case_id"]
            if not (math.isfinite(objs[src]) and sols[src].is_file()) or (t, objs[src]) in tried:
                continue
            tried.add((t, objs[src]))
            keep = (Path(workdir) / f"{t}.npz") if workdir is not None else None
            jw = _replan(problem_path, {**base_overrides, **_point_overrides(target)},
                         sols[src], keep)
            done += 1
            jt = objs[t]
            if jw is not None and (not math.isfinite(jt)
                                   or jw < jt - BASIN_RTOL * max(1.0, abs(jt))):
                flags[t]["basin"] = {"from": src, "objective": jw}
                objs[t] = jw
                if keep is not None and keep.is_file():
                    sols[t] = keep
                changed = True
    for cid, f in flags.items():
        if f["basin"] is not None:
            f["note"] = ((f["note"] + "; ") if f["note"] else "") + (
                f"another basin: re-planned from {f['basin']['from']}'s solution it reaches "
                f"{f['basin']['objective']:.6g}")
    return flags


def _point_overrides(rec: dict) -> dict:
    return {k: v for k, v in (rec.get("overrides") or rec.get("point") or {}).items()}


def _replan(problem_path, overrides: dict, guess_file: Path, keep: Path | None = None
            ) -> float | None:
    from ..plan import plan
    from ..problem import load_problem
    try:
        prob = load_problem(problem_path, overrides={**overrides, "plan.guess": str(guess_file),
                                                     "report": None})
        p = plan(prob)
        if p.success and keep is not None:
            keep.parent.mkdir(parents=True, exist_ok=True)
            p.save(keep)
    except (WorkbenchError, ValueError, RuntimeError, OSError):
        return None
    return float(p.objective) if p.success else None
