"""Solve a transcribed OCP with CasADi's nlpsol and return a :class:`~.result.Plan`.

    plan(problem)  ->  Plan(status, objective, iterations, build_s, solve_s, trajectory,
                            max_defect, max_residual, max_bound_violation, violations, ...)

Solvers are a registry (:data:`~.solvers.SOLVERS`): ``ipopt`` (exact Hessian, MUMPS),
``fatrop`` (on the stage-wise layout of :class:`~.stagewise.StageLayout`, its Riccati
recursion over the stages), ``sqp`` (sqpmethod, exact Hessian convexified per block,
qrqp; qpOASES or OSQP). ``plan.options`` go to the solver: prefix-free keys (``tol``,
``max_iter``, ``linear_solver``) to Ipopt / fatrop / sqpmethod, nlpsol's own keys
(``expand``, ...) to nlpsol, ``energy_eps`` to the transcribed NLP, ``compile`` (``auto``
| true | false) to the transcription: ``auto`` compiles the per-point Functions of a
large model (its dynamics, ~1000 SX instructions for a 7-joint arm) to C with their
derivatives, cached by a hash of the code (:mod:`.compiled`), and then builds the NLP
without ``expand``; small models stay one expanded SX graph.

After every solve the error estimates of :mod:`.diagnostics`. Mesh refinement
(:mod:`.mesh`) splits the intervals whose η_k exceeds ``refine.tol`` and re-solves,
warm-started from the interpolant, until none does (or ``max_passes``). Then the limits
between the knots (:mod:`.dense_bounds`): where the interpolant leaves them, a row at the
worst point and a warm-started re-solve, at most ``BOUND_PASSES`` times; none when it holds
them (the plan is then the first solve's).

With several starts (``plan.starts``) the passes run for the best few distinct optima of the
first solves (:data:`~.multistart.PASS_BEST`, in the order of their objectives, a start
left out once its first solve is no better than the best passed plan: passes only add rows)
and the winner is the best successful plan after its passes; each start's record says
whether it was passed and its objective after the passes, so the summary compares like
with like.
"""
from __future__ import annotations

import time

from .clearance import hold_clearance
from .dense_bounds import BOUND_PASSES, hold_bounds
from .guess import resolve_guess
from .mesh import refine_mesh
from .multistart import first_solve
from .ocp import OCP
from .result import Plan
from .solver import PlanSolver
from .transcriptions import make_transcription


def plan(problem, model=None, guess=None, progress=None, dask=None,
         bound_passes: int = BOUND_PASSES) -> Plan:
    """Plan the problem's task with its ``plan`` section; see the module docstring.

    ``guess``: None (``problem.plan.guess``: ``linear`` or a file), a Trajectory (e.g. a
    retimed one), a Plan, or a path to a saved Plan / Trajectory (``.npz``).
    ``progress(iteration, objective, inf_pr)`` is called once per solver iteration (of a
    single start). ``dask``: a scheduler address or Client for the starts of ``plan.starts``.
    ``bound_passes``: at most this many re-solves to hold the limits between the knots
    (:func:`.dense_bounds.hold_bounds`); 0 only checks (and reports) them.

    With several starts the winner is chosen after the passes (:func:`_passed_winner`).
    """
    model = model if model is not None else problem.build_model()
    model = model.friction_reserve()     # Coulomb friction as a torque reserve (see there)
    spec = problem.plan
    ocp = OCP(problem, model)
    scheme = make_transcription(spec)
    g = resolve_guess(problem, guess)
    mesh = ocp.initial_mesh(spec.intervals)
    result = first_solve(problem, ocp, scheme, mesh, spec, g, progress, dask)   # plan.starts
    found = [result.starts, result.optima, result.best_start]   # kept through the passes
    cands = list(getattr(result, "candidates", None) or [])
    if len(cands) > 1:
        result = _passed_winner(cands, found, ocp, scheme, spec, progress, int(bound_passes),
                                first_s=result.solve_s)
        found[2] = result.best_start
    else:
        result = _passes(result, ocp, scheme, spec, progress, int(bound_passes))
    result.starts, result.optima, result.best_start = found
    result.__dict__.pop("candidates", None)        # the other starts' Plans go
    if ocp.plan_collision is not None:
        from ..collision.verify import verify_plan

        pc = ocp.plan_collision
        result.stats["clearance_notes"] = list(pc.notes)
        t0 = time.perf_counter()
        verify_plan(result, ocp.collision, model)     # coal on the dense samples
        result.stats["exact_check_s"] = time.perf_counter() - t0
    return result


def _passed_winner(cands, found, ocp, scheme, spec, progress, bound_passes,
                   first_s: float = 0.0) -> Plan:
    """The passes (:func:`_passes`) of the best starts, in the order of their first solve's
    objective; the winner is the best successful plan after its passes (ties: the first in
    that order). A start whose first solve is already no better than the best passed plan
    so far is not passed (its passes only add rows: its objective can only rise); each
    record says what was done (``passed``, ``passed_objective``, ``passed_success``,
    ``pass_iterations``, or ``not_passed``). The winner's ``solve_s`` / ``build_s`` are the
    whole work: every start's first solve (``first_s``) and every start's passes."""
    records, optima, _ = found
    by_name = {r["start"]: r for r in records}
    best, best_name = None, None
    pass_s = pass_b = best_b0 = 0.0
    for k, (name, cand) in enumerate(cands):
        if best is not None and best.success and cand.objective >= best.objective:
            for nm, c in cands[k:]:
                by_name.get(nm, {})["not_passed"] = (
                    f"its first solve's objective {c.objective:.6g} is already no better "
                    f"than {best.objective:.6g}, the best after its passes")
            break
        first_it, s0, b0 = int(cand.iterations), float(cand.solve_s), float(cand.build_s)
        p = _passes(cand, ocp, scheme, spec, progress, bound_passes)
        pass_s += float(p.solve_s) - s0
        pass_b += float(p.build_s) - b0
        by_name.get(name, {}).update(
            passed=True, passed_objective=float(p.objective), passed_success=bool(p.success),
            pass_iterations=int(p.iterations) - first_it)
        if best is None or (p.success and (not best.success or p.objective < best.objective)):
            best, best_name, best_b0 = p, name, b0
    for o in optima:
        r = by_name.get(o.get("best_start"), {})
        if r.get("passed"):
            o["passed_objective"] = r["passed_objective"]
            o["passed_success"] = r["passed_success"]
    best.solve_s = float(first_s) + pass_s
    best.build_s = best_b0 + pass_b
    best.stats["winner"] = {"start": best_name, "chosen": "after the passes",
                            "passed": sum(1 for r in records if r.get("passed")),
                            "pass_seconds": pass_s}
    best.best_start = best_name
    return best


def _passes(result: Plan, ocp, scheme, spec, progress, bound_passes: int) -> Plan:
    """Mesh refinement, the links' clearance and the limits between the knots after the
    first solve of one start (see the module docstring)."""
    passes = 0
    build_s, solve_s = result.build_s, result.solve_s
    ref = spec.refine
    if ref is not None and result.success:
        while passes < ref.max_passes:
            new_t = refine_mesh(result.mesh, result.interval_errors, ref.tol, float(scheme.order))
            if new_t is None:
                break
            cap = int(getattr(ref, "max_intervals", 0) or 0)
            if cap and new_t.size - 1 > cap:
                # the mesh stops growing at plan.refine.max_intervals: say so, keep the plan
                result.violations = list(result.violations) + [
                    f"mesh refinement stopped: {new_t.size - 1} intervals would exceed "
                    f"plan.refine.max_intervals = {cap} (the error estimate "
                    f"{result.max_residual:.3g} is above refine.tol = {ref.tol:g})"]
                break
            # keep the event times as knots: refine only splits intervals, so they stay
            new_mesh = (new_t - new_t[0]) / (new_t[-1] - new_t[0])
            nxt = PlanSolver(ocp, scheme, new_mesh, spec, progress).solve(result)
            passes += 1
            build_s += nxt.build_s
            solve_s += nxt.solve_s
            if not nxt.success:
                result = nxt
                break
            result = nxt
    result.refine_passes = passes
    result.build_s, result.solve_s = build_s, solve_s
    clear_rows: list = []
    if result.success and ocp.plan_collision is not None:
        # the links' clearance on the dense samples (see .clearance), and the limits between
        # the knots with it (see .dense_bounds), in one exchange: rows where the plan's
        # geometry comes too close or its interpolant leaves a limit, pairs dropped by the
        # first-pass bound given rows when they come close after all
        def resolve_c(mesh_f, rows, warm):
            return PlanSolver(ocp, scheme, mesh_f, spec, progress, dense_rows=rows).solve(warm)

        result, clear_rows = hold_clearance(result, resolve_c, ocp, scheme,
                                            bound_passes=int(bound_passes))
    if result.success and "bound_passes" not in result.stats:
        # the limits between the knots (see .dense_bounds): nothing to do, nothing re-solved,
        # when the interpolant holds them already
        # (warm-started from the plan's points; Ipopt's warm start with the multipliers
        # took as many iterations or more on the arms of issue 12: the rows it adds are
        # violated at that start). With clearance rows (a scheme without rows between the
        # knots: multiple shooting splits intervals) those at every point are kept.
        every = [r for r in clear_rows if r.interval < 0]

        def resolve(mesh_f, rows, warm):
            return PlanSolver(ocp, scheme, mesh_f, spec, progress,
                              dense_rows=list(rows) + every).solve(warm)

        kept = {k: v for k, v in result.stats.items() if k.startswith(("clearance", "plan_clearance"))}
        result = hold_bounds(result, resolve, ocp, scheme, max_passes=int(bound_passes))
        for k, v in kept.items():           # a bound pass's plan has its own stats
            result.stats.setdefault(k, v)
    return result


Built = PlanSolver        # the name workbench.plan has exported
