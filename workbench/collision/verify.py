"""The exact verdict on clearance: true distances (coal, :mod:`.exact`) on the dense samples of
each trajectory the run made (the plan, the retimed motion, the tracked run), and the
tool point's distance to each obstacle.

:func:`verify_plan` runs after planning: a plan whose links' true geometry comes closer than
``model.collision.min_distance`` to an obstacle (or to another link) on its dense samples
is not a success, whatever its capsules say (the capsules bound the true geometry when they
come from the URDF; a user's capsule need not). :func:`clearance_verdict` is the
``min_clearance`` check over every trajectory.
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
    nq, task = model.nq, col.task
    ends = []
    for w in ("start", "goal"):
        q = getattr(task, w).q
        if q is None:
            continue
        q = np.asarray(q, float).reshape(-1)
        q = np.full(nq, q[0]) if q.size == 1 else q
        if q.size == nq and np.all(np.isfinite(q)):
            ends.append(q)
    out = set()
    if ends:
        c = sc.clearance(np.arange(len(ends), dtype=float), np.column_stack(ends), col.margin)
        out = {frozenset((p.a, p.b)) for p in c.pairs
               if p.kind == "self" and p.d_min < col.margin}
    col._touching = out
    return out


def _worst(c: "Clearance", skip: set):
    kept = [p for p in c.pairs if frozenset((p.a, p.b)) not in skip]
    return min(kept, key=lambda p: p.d_min) if kept else None


def plan_samples(plan, per_interval: int = PLAN_SAMPLES):
    """(t, q) on the plan's dense interpolant: the knots and ``per_interval`` points inside
    each interval."""
    t = _dense_times(np.asarray(plan.mesh, float), per_interval)
    return t, np.asarray(plan.trajectory.dense(t)["q"], float)


def verify_plan(plan, col: "Collision | None", model) -> "Clearance | None":
    """Measure the plan's true clearance; mark it failed (``success`` False, a violation
    naming the pair, where and when) when below the margin. Returns the Clearance."""
    sc = exact_scene(col, model)
    if sc is None or plan is None or not plan.success:
        return None
    t, q = plan_samples(plan)
    c = sc.clearance(t, q, col.margin)
    skip = touching_at_ends(col, model)
    m = _worst(c, skip)
    plan.stats["exact_clearance"] = _summary(c, m, skip)
    if m is not None and m.d_min < col.margin - EXACT_TOL:
        plan.success = False
        plan.status = "Clearance_Not_Held"
        plan.violations = list(plan.violations) + [
            f"the links' true geometry comes within {m.d_min:.4g} m of each other or of an "
            f"obstacle ({m.a} – {m.b} at t = {m.t_at:.4g} s; model.collision.min_distance = "
            f"{col.margin:g} m): the plan's capsules do not bound that geometry "
            "(a model.collision.links capsule too small?)"]
    return c


def _summary(c: "Clearance", m, skip) -> dict:
    out = {"pairs": len(c.pairs), "complete": bool(getattr(c, "complete", True)),
           "touching_at_ends": sorted(" – ".join(sorted(s)) for s in skip)}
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


def clearance_verdict(trajs: dict, problem, model) -> dict | None:
    """The ``min_clearance`` verdict over every trajectory (plan on its dense samples,
    retimed, tracked): the links' true distance per pair (when the problem has link
    geometry) and the tool point's distance to each obstacle. None when neither applies
    (the caller then falls back to the contact surface alone)."""
    col = problem.collision() if hasattr(problem, "collision") else None
    if col is None or not col.obstacles and col.links is None:
        return None
    sc = exact_scene(col, model)
    skip = touching_at_ends(col, model) if sc is not None else set()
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
            c = sc.clearance(t, q, col.margin)
            results[name] = c
            m = _worst(c, skip)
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
    if not cands:
        return None
    col.last_clearances = results        # for the report's clearance plot
    v, where, name, t_at = min(cands, key=lambda x: x[0])
    detail = "; ".join(parts) + ("" if sc is not None else " (the tool point; no link geometry)")
    if skip:
        detail += (". Left out (their true geometry is within the margin at the start or the "
                   "goal already): " + ", ".join(" – ".join(sorted(s)) for s in sorted(skip, key=sorted)))
    if sc is not None and results:
        last = results.get("tracked") or results.get("retimed") or results.get("plan")
        worst = sorted((pc for pc in last.pairs if frozenset((pc.a, pc.b)) not in skip),
                       key=lambda pc: pc.d_min)[:3]
        detail += ". Closest pairs (" + ("tracked" if "tracked" in results else
                                         "retimed" if "retimed" in results else "plan") + "): "
        detail += ", ".join(f"{pc.a} – {pc.b} {pc.d_min:.3g} m at {pc.t_at:.3g} s" for pc in worst)
    return {"value": v, "where": where if sc is None else f"{where} ({name})", "t": t_at,
            "detail": detail,
            "clearances": results}
