"""The exact verdict on clearance: true distances (coal, :mod:`.exact`) on the dense samples of
each trajectory the run made (the plan, the retimed motion, the tracked run), and the
tool point's distance to each obstacle.

:func:`verify_plan` runs after planning: a plan whose links' true geometry comes closer than
``model.collision.min_distance`` to an obstacle (or to another link) on its dense samples
is not a success, whatever its capsules say (the capsules bound the true geometry when they
come from the URDF; a user's capsule need not); its violation (:func:`refusal`) names the
pair, the distance and the cause (a pair the planner dropped, fitted capsules overlapping at
the start or goal, a capsule of the file). A fixed pair never refuses a plan.

:func:`clearance_verdict` is the ``min_clearance`` check over every trajectory: one record
per pair (status "moving"; "fixed": a link rigid to the base against an obstacle, or two such
links; "excluded": within the margin at the start or the goal), the headline over the moving
pairs only, and the series the report draws, measured once (:func:`measure` keeps each set of
samples' Clearance, so the plan's dense samples checked by :func:`verify_plan` are not
measured again).
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .exact import Clearance
    from .setup import Collision

#: samples per interval of the plan's dense check (the planner's own dense clearance uses
#: the same count, so both look at the same times)
PLAN_SAMPLES = 64
#: samples of a dense callable's motion in the min_clearance verdict, at most about this
#: many (a retimed motion sampled at the tracking rate has thousands of intervals)
DENSE_TOTAL = 20_000
#: m: the exact distance may fall this far below the margin before the plan fails (numbers:
#: the planner keeps its capsules :data:`~workbench.plan.clearance.CUSHION` beyond the
#: margin, and they enclose the true geometry)
EXACT_TOL = 1e-5


def exact_scene(col: "Collision | None", model):
    """The :class:`~.exact.ExactScene` of a problem's collision setup (built once), or None
    without link geometry."""
    if col is None or col.links is None:
        return None
    sc = getattr(col, "_scene", None)
    if sc is None:
        from .exact import ExactScene

        sc = ExactScene(col.links, col.obstacles, model)
        col._scene = sc
    return sc


def end_q(task, where: str, nq: int) -> np.ndarray | None:
    """The q (nq,) the task fixes at ``where`` ("start" | "goal"; one number: every joint),
    or None when it fixes none there or it is not nq finite numbers."""
    q = getattr(task, where).q
    if q is None:
        return None
    q = np.asarray(q, float).reshape(-1)
    q = np.full(nq, q[0]) if q.size == 1 else q
    return q if q.size == nq and np.all(np.isfinite(q)) else None


def touching_at_ends(col: "Collision", model) -> set:
    """Link pairs whose true geometry is already within the margin at the start or the goal
    (a fixed q: the plan cannot keep them apart; their links touch by construction, as
    neighbours through a short link do). The verdicts leave them out and say so."""
    sc = exact_scene(col, model)
    if sc is None:
        return set()
    cached = getattr(col, "_touching", None)
    if cached is not None:
        return cached
    ends = [q for q in (end_q(col.task, w, model.nq) for w in ("start", "goal"))
            if q is not None]
    out = set()
    if ends:
        c = sc.clearance(np.arange(len(ends), dtype=float), np.column_stack(ends), col.margin)
        out = {frozenset((p.a, p.b)) for p in c.pairs
               if p.kind == "self" and p.d_min < col.margin}
    col._touching = out
    return out


def fixed_links(col: "Collision") -> set:
    """Links whose pose does not depend on q (:attr:`CollisionModel.fixed_links`)."""
    return set(col.links.fixed_links)


def pair_status(p, col: "Collision", skip: set, fixed: set | None = None) -> tuple[str, str]:
    """(status, why) of a measured pair: "fixed" (a fixed link and an obstacle, or two fixed
    links: q cannot change their distance), "excluded" (in ``skip``: their true geometry is
    within the margin at the start or the goal), else "moving"."""
    fixed = fixed_links(col) if fixed is None else fixed
    if (p.a in fixed and (p.kind != "self" or p.b in fixed)):
        return "fixed", ("rigid to the base: its distance does not depend on q"
                         if p.kind != "self" else "both links rigid to the base")
    if frozenset((p.a, p.b)) in skip:
        return "excluded", ("their true geometry is within the margin at the start or the "
                            "goal already (a fixed q the plan cannot change)")
    return "moving", ""


def _worst(c: "Clearance", skip: set, col: "Collision | None" = None):
    """The closest moving pair of ``c`` (neither excluded nor fixed), or None."""
    fixed = fixed_links(col) if col is not None and col.links is not None else set()
    kept = [p for p in c.pairs if pair_status(p, col, skip, fixed)[0] == "moving"]
    return min(kept, key=lambda p: p.d_min) if kept else None


def _key(t, q) -> tuple:
    t = np.ascontiguousarray(t, float)
    q = np.ascontiguousarray(q, float)
    return (t.shape, q.shape, hash(t.tobytes()), hash(q.tobytes()))


def measure(col: "Collision", model, t, q, prior=None) -> "Clearance":
    """``ExactScene.clearance`` of the samples (t, q), measured once per collision setup:
    the same samples again (the plan's dense samples, checked by :func:`verify_plan` and
    by the verdict) give the Clearance already measured. ``prior``: the Clearance of a
    motion close to this one (see ``ExactScene.clearance``)."""
    sc = exact_scene(col, model)
    memo = getattr(col, "_measured", None)
    if memo is None:
        memo = col._measured = {}
    k = _key(t, q)
    c = memo.get(k)
    if c is None:
        c = sc.clearance(t, q, col.margin, prior=prior)
        memo[k] = c
        col.measure_queries = getattr(col, "measure_queries", 0) + c.queries
    return c


def plan_samples(plan, per_interval: int = PLAN_SAMPLES):
    """(t, q) on the plan's dense interpolant: the knots and ``per_interval`` points inside
    each interval."""
    t = _dense_times(np.asarray(plan.mesh, float), per_interval)
    return t, np.asarray(plan.trajectory.dense(t)["q"], float)


def verify_plan(plan, col: "Collision | None", model) -> "Clearance | None":
    """Measure the plan's true clearance; mark it failed (``success`` False, a violation
    naming the pair, where and when, and why the plan's rows did not hold it) when a moving
    pair comes below the margin (a fixed pair, e.g. the base on its table, never refuses a
    plan). Returns the Clearance."""
    sc = exact_scene(col, model)
    if sc is None or plan is None or not plan.success:
        return None
    t, q = plan_samples(plan)
    c = measure(col, model, t, q)
    skip = touching_at_ends(col, model)
    m = _worst(c, skip, col)
    plan.stats["exact_clearance"] = _summary(c, m, skip, col)
    if m is not None and m.d_min < col.margin - EXACT_TOL:
        plan.success = False
        plan.status = "Clearance_Not_Held"
        plan.violations = list(plan.violations) + [refusal(col, model, m)]
    return c


def refusal(col: "Collision", model, m) -> str:
    """The violation of a plan whose pair ``m`` (a PairClearance) came within the margin:
    the pair, the distance, when, and the cause: a pair the planner left out of its rows
    (``Collision.dropped_pairs``), fitted capsules that overlap at the start or goal, a
    capsule of ``model.collision.links`` (only when the file gives one for these links),
    else capsules that do not bound the true geometry there."""
    head = (f"{m.a} – {m.b} comes within {m.d_min * 1e3:.2f} mm "
            f"({'of each other' if m.kind == 'self' else 'of the obstacle'}) at "
            f"t = {m.t_at:.4g} s on the true geometry, below model.collision.min_distance = "
            f"{col.margin * 1e3:g} mm")
    pair = frozenset((m.a, m.b))
    for dp in getattr(col, "dropped_pairs", None) or []:
        if frozenset((dp.get("a"), dp.get("b"))) == pair:
            why = dp.get("why") or "no reason given"
            return (f"{head}: the planner left this pair out of its rows ({why}), so nothing "
                    "in the plan kept it apart")
    cm = col.links
    if m.kind == "self" and cm is not None:
        names = cm.names
        try:
            i, j = names.index(m.a), names.index(m.b)
        except ValueError:
            i = j = None
        for w in ("start", "goal") if i is not None and col.task is not None else ():
            qw = end_q(col.task, w, model.nq)
            if qw is None:             # an end the task leaves free: the other may be fixed
                continue
            d = cm.self_distance(qw, i, j)
            if d < col.margin:
                return (f"{head}: their fitted capsules overlap at the {w} ({d * 1e3:.2f} mm "
                        "apart) where the meshes do not, so the planner could not keep this "
                        "pair apart with them; give these links tighter capsules "
                        "(model.collision.links) or ignore the pair (model.collision.ignore)")
    user = set((col.spec or {}).get("links") or {})
    if {m.a, m.b} & user:
        which = ", ".join(sorted({m.a, m.b} & user))
        return (f"{head}: the plan's capsules do not bound that geometry (the capsule of "
                f"{which} in model.collision.links too small?)")
    return (f"{head}: the plan's capsules (fitted to the meshes) do not bound that geometry "
            "there")


def _summary(c: "Clearance", m, skip, col: "Collision | None" = None) -> dict:
    """``plan.stats["exact_clearance"]``: the closest moving pair (pair, distance, t), the
    pairs left out, the fixed pairs' distances, the coal queries made."""
    out = {"pairs": len(c.pairs), "complete": bool(getattr(c, "complete", True)),
           "touching_at_ends": sorted(" – ".join(sorted(s)) for s in skip),
           "queries": int(getattr(c, "queries", 0)),
           "hull_queries": int(getattr(c, "hull_queries", 0))}
    if col is not None and col.links is not None:
        fixed = fixed_links(col)
        out["fixed"] = [{"pair": f"{p.a} – {p.b}", "distance": float(p.d_min)}
                        for p in c.pairs if pair_status(p, col, skip, fixed)[0] == "fixed"]
    if m is not None:
        out.update(pair=f"{m.a} – {m.b}", distance=float(m.d_min), t=float(m.t_at))
    return out


def _dense_times(tk: np.ndarray, per_interval: int = PLAN_SAMPLES) -> np.ndarray:
    s = (np.arange(per_interval) + 0.5) / per_interval
    return np.sort(np.concatenate([tk, (tk[:-1, None] + np.diff(tk)[:, None] * s).reshape(-1)]))


def tool_distances(p: np.ndarray, shapes) -> list[np.ndarray]:
    """The tool point's (dim, n) distance to each shape, (n,) each."""
    from . import distance as dist

    n = p.shape[1]
    p3 = np.vstack([p, np.zeros((3 - p.shape[0], n))]) if p.shape[0] < 3 else p
    return [np.asarray(dist.distance(p3, p3, 0.0, sh), float).reshape(-1) for sh in shapes]


#: pairs in ``clearance_verdict(...)["series"]`` (the report's clearance plot)
SERIES_PAIRS = 3


def clearance_verdict(trajs: dict, problem, model) -> dict | None:
    """The ``min_clearance`` verdict over every trajectory (plan on its dense samples,
    retimed, tracked): the links' true distance per pair (when the problem has link
    geometry) and the tool point's distance to each obstacle. None when neither applies
    (the caller then falls back to the contact surface alone).

    Returns ``value``, ``where``, ``t``, ``detail`` (the minimum over the moving pairs and
    the tool point), ``pairs`` (one record per pair, its closest approach over the
    trajectories: a, b, kind, status "moving" | "fixed" | "excluded", min, t, trajectory,
    margin, why; sorted by min), ``series`` (``{"a – b": (t, d)}``: the closest moving pairs
    on the most faithful trajectory, measured once here for the report) and
    ``clearances`` ({trajectory: Clearance}). The plan's dense samples measured by
    :func:`verify_plan` are not measured again (:func:`measure`)."""
    col = problem.collision() if hasattr(problem, "collision") else None
    if col is None or not col.obstacles and col.links is None:
        return None
    sc = exact_scene(col, model)
    skip = touching_at_ends(col, model) if sc is not None else set()
    fixed = fixed_links(col) if sc is not None else set()
    cands, parts = [], []
    results = {}
    for name in ("plan", "retimed", "tracked"):
        tr = trajs.get(name)
        tr = getattr(tr, "trajectory", tr)      # a tracking result carries its trajectory
        if tr is None:
            continue
        if getattr(tr, "dense", None) is not None:        # a plan: its dense samples
            tk = np.asarray(tr.t, float)
            # PLAN_SAMPLES an interval of a plan's knots; of a finely sampled motion (the
            # retimed one, at the tracking rate) fewer, DENSE_TOTAL samples in all
            per = int(max(1, min(PLAN_SAMPLES, DENSE_TOTAL // max(tk.size, 1))))
            t = _dense_times(tk, per)
            q = np.asarray(tr.dense(t)["q"], float)
        else:
            t, q = np.asarray(tr.t, float), np.asarray(tr.q, float)
        if not np.all(np.isfinite(q)):
            cands.append((-math.inf, f"{name}: not finite", name, float(t[-1])))
            continue
        if sc is not None:
            # the retimed motion follows the plan's path, the tracked run the retimed
            # reference: the bounds of the one before carry over
            c = measure(col, model, t, q, prior=results.get(
                {"retimed": "plan", "tracked": "retimed"}.get(name, "")))
            results[name] = c
            m = _worst(c, skip, col)
            if m is not None:
                cands.append((float(m.d_min), f"{m.a} – {m.b}", name, float(m.t_at)))
                parts.append(f"{name}: {m.a} – {m.b} {m.d_min:.4g} m at t = {m.t_at:.4g} s")
        if col.obstacles and getattr(model, "fk", None) is not None:
            p = np.asarray(model.fk.map(q.shape[1])(q), float).reshape(-1, q.shape[1])
            for sh, d in zip(col.obstacles, tool_distances(p, col.obstacles)):
                k = int(np.nanargmin(d))
                what = sh.name if sc is None else f"tool – {sh.name}"
                cands.append((float(d[k]), what, name, float(t[k])))
                parts.append(f"{name}, {what}: {d[k]:.4g} m at t = {t[k]:.4g} s")
    if not cands and not results:
        return None
    col.last_clearances = results        # the Clearance per trajectory
    pairs = pair_table(results, col, skip, fixed)
    series = {}
    last_name = next((k for k in ("tracked", "retimed", "plan") if k in results), None)
    if last_name is not None:
        last = results[last_name]
        moving = [(p.a, p.b) for p in sorted(last.pairs, key=lambda p: p.d_min)
                  if pair_status(p, col, skip, fixed)[0] == "moving"][:SERIES_PAIRS]
        series = {f"{a} – {b}": tuv for (a, b), tuv in last.series(pairs=moving).items()}
    col.last_verdict = {"pairs": pairs, "series": series, "trajectory": last_name,
                        "margin": float(col.margin)}
    if cands:
        v, where, name, t_at = min(cands, key=lambda x: x[0])
    else:                                 # every pair fixed or excluded
        v, where, name, t_at = math.inf, "no moving pair", last_name, math.nan
    detail = "; ".join(parts) + ("" if sc is not None else " (the tool point; no link geometry)")
    if skip:
        detail += (". Left out (their true geometry is within the margin at the start or the "
                   "goal already): " + ", ".join(" – ".join(sorted(s)) for s in sorted(skip, key=sorted)))
    fixed_rows = [r for r in pairs if r["status"] == "fixed"]
    if fixed_rows:
        detail += (". Fixed (rigid to the base, not in the headline): "
                   + ", ".join(f"{r['a']} – {r['b']} {r['min']:.3g} m" for r in fixed_rows))
    if sc is not None and results:
        worst = [r for r in pairs if r["status"] == "moving"][:3]
        if worst:
            detail += ". Closest pairs: " + ", ".join(
                f"{r['a']} – {r['b']} {r['min']:.3g} m at {r['t']:.3g} s ({r['trajectory']})"
                for r in worst)
    return {"value": v, "where": where if sc is None else f"{where} ({name})", "t": t_at,
            "detail": detail, "pairs": pairs, "series": series,
            "clearances": results}


def pair_table(results: dict, col: "Collision", skip: set, fixed: set) -> list[dict]:
    """One record per pair over the trajectories measured (``results``: {name: Clearance}):
    its closest approach (the smallest ``d_min`` of any trajectory, which, where) and its
    status; sorted by ``min`` (contract: ``checks["min_clearance"]["pairs"]``)."""
    best = {}
    for name, c in results.items():
        for p in c.pairs:
            k = (p.a, p.b)
            if k not in best or p.d_min < best[k][0].d_min:
                best[k] = (p, name)
    out = []
    for (a, b), (p, name) in best.items():
        status, why = pair_status(p, col, skip, fixed)
        # exact: min is coal's smallest distance; else a lower bound (no sample skipped can
        # come closer), at most REL_TOL x (min - margin) below it
        out.append({"a": a, "b": b, "kind": p.kind, "status": status, "min": float(p.d_min),
                    "t": float(p.t_at), "trajectory": name, "margin": float(col.margin),
                    "why": why, "exact": bool(p.exact)})
    out.sort(key=lambda r: r["min"])
    return out
