"""Solve the first mesh from every start of ``plan.starts`` and keep the best feasible one.

:func:`first_solve` is what :func:`~.solve.plan` calls for its first mesh: one start is
today's single solve; several are solved on one NLP built once per process (in this
process, on local worker processes, or on a Dask cluster), each result is kept as a record
(start, objective, iterations, status, seconds), the distinct local optima are counted,
and the best feasible start becomes the plan (built here from its decision vector, so
every diagnostic is the one a single solve computes). Refinement then follows the winner.
"""
from __future__ import annotations

import concurrent.futures as cf
import math
import multiprocessing as mp
import time

import numpy as np

from ..errors import ConfigError
from .solver import PlanSolver
from .starts import Ends, distinct_optima, parse_starts, start_trajectory

#: below this many starts the family is solved in this process (a worker process costs an
#: import of the package and a build of the NLP, more than a small problem's solve)
LOCAL_BELOW = 4


def _ends(ocp) -> Ends:
    from .guess import task_ends
    qs, qg, wps = task_ends(ocp)
    lim = ocp.limits
    return Ends(qs, qg, np.asarray(lim.q_lower, float), np.asarray(lim.q_upper, float),
                float(ocp.T_guess), int(ocp.nu), wps)


def _guess_for(name, solver, problem, user_guess, seed):
    """The guess a start hands to PlanSolver.solve (None = its linear guess)."""
    from .guess import toppra_guess
    head = name.partition(":")[0]
    if head == "user":
        return user_guess
    if head == "toppra":
        g, _ = toppra_guess(problem, solver.ocp.model)
        return g
    if head == "seed":
        from .seed import seed_path
        r = seed_path(solver.ocp, seed=seed)
        solver.last_seed = r
        return r.trajectory
    if head == "coarse":
        spec = solver.spec
        n = max(4, spec.intervals // 4)
        cs = spec.model_copy(update={"intervals": n})
        coarse = PlanSolver(solver.ocp, solver.scheme, solver.ocp.initial_mesh(n), cs)
        p = coarse.solve(None)
        return p if p.success else None
    return start_trajectory(name, _ends(solver.ocp), seed)


def _solve_one(solver, problem, name, user_guess, seed, max_iter=None) -> tuple[dict, object]:
    from .seed import SeedRefused
    t0 = time.perf_counter()
    extra = {}
    try:
        g = _guess_for(name, solver, problem, user_guess, seed)
        if name == "seed":
            r = solver.last_seed
            extra["seed"] = {"nodes": int(r.nodes), "seconds": float(r.seconds),
                             "waypoints": int(r.path.shape[1]),
                             "raw_waypoints": int(r.raw_waypoints)}
        p = solver.solve(g, max_iter=max_iter) if max_iter is not None else solver.solve(g)
    except ConfigError:
        raise
    except SeedRefused as exc:            # no seed: the start is refused, the others stand
        rec = {"start": name, "objective": math.nan, "iterations": -1, "success": False,
               "status": f"refused: {exc}", "seconds": time.perf_counter() - t0}
        return rec, None
    except Exception as exc:              # one start failing is a result, not a crash
        rec = {"start": name, "objective": math.nan, "iterations": -1, "success": False,
               "status": f"error: {type(exc).__name__}: {str(exc)[:200]}",
               "seconds": time.perf_counter() - t0}
        return rec, None
    rec = {"start": name, "objective": float(p.objective), "iterations": int(p.iterations),
           "success": bool(p.success), "status": p.status,
           "seconds": time.perf_counter() - t0,
           "t": np.asarray(p.trajectory.t), "q": np.asarray(p.trajectory.q), **extra}
    return rec, p


#: with the links' clearance and ``plan.starts: auto``, when both default starts fail, the
#: further starts of ``plan.starts: ESCALATE`` are tried in turn until one succeeds
ESCALATE = 8
#: a later start (with the links' clearance) stops after BUDGET_FACTOR x the iterations of
#: the fastest successful start so far + BUDGET_EXTRA
BUDGET_FACTOR, BUDGET_EXTRA = 1, 100
#: the passes (limits between the knots, clearance) run for at most this many of the best
#: distinct optima of the first solves; the winner is chosen after them (.solve)
PASS_BEST = 2


def _budget(records: list[dict]) -> int | None:
    done = [r["iterations"] for r in records if r.get("success") and r["iterations"] >= 0]
    return BUDGET_FACTOR * min(done) + BUDGET_EXTRA if done else None


def _worker(problem, names, user_guess, seed):
    """Solve ``names`` in a fresh process: the NLP built once, one record and the decision
    vector per start (the caller rebuilds the winner's Plan from it)."""
    from .ocp import OCP
    from .transcriptions import make_transcription
    model = problem.build_model()
    spec = problem.plan
    ocp = OCP(problem, model)
    solver = PlanSolver(ocp, make_transcription(spec), ocp.initial_mesh(spec.intervals), spec)
    out = []
    for name in names:
        rec, p = _solve_one(solver, problem, name, user_guess, seed)
        if p is not None:
            rec["w"] = np.asarray(solver.last_w, float)
        out.append(rec)
    return out


def _portable(problem):
    """A copy of the problem that pickles (the built model stays behind)."""
    cp = problem.model_copy(deep=True)
    cp._model = None
    cp._name, cp._path, cp._raw = problem._name, problem._path, problem._raw
    cp._bounds = problem._bounds
    return cp


def plan_workers(requested: int, n_starts: int, notes: list[str] | None = None) -> int:
    """Processes that solve ``n_starts`` starts at once: ``plan.workers`` (0: one below
    :data:`LOCAL_BELOW` starts, else one per start), at most the usable cores (each solve is
    one thread: more only queue for the same cores) and at most ``n_starts``; a line in
    ``notes`` says when ``plan.workers`` was cut to the cores."""
    from .. import environment
    cores = environment.usable_cores()
    n = int(requested or 0)
    if n <= 0:
        return 1 if n_starts < LOCAL_BELOW else max(1, min(n_starts, cores))
    if n > cores:
        if notes is not None:
            notes.append(f"plan.workers {n} is more than the {cores} usable core(s); "
                         f"{min(cores, n_starts)} process(es) solved the starts")
        n = cores
    return max(1, min(n, n_starts))


def _chunks(names: list[str], k: int) -> list[list[str]]:
    return [c for c in (names[i::k] for i in range(k)) if c]


def first_solve(problem, ocp, scheme, mesh, spec, guess, progress=None, dask=None):
    """The first mesh's Plan: from the one start, or the best of ``plan.starts``; the
    Plan's ``starts`` (records) and ``optima`` (distinct local optima) say what was found."""
    from .guess import check_holdable, check_reachable
    check_reachable(ocp)                  # a task no plan can meet is refused here
    check_holdable(ocp)
    rng = np.asarray(ocp.limits.q_upper, float) - np.asarray(ocp.limits.q_lower, float)
    given = getattr(spec, "starts", "auto")
    names = parse_starts(given, ocp.nq, guess is not None,
                         spec.guess if spec.guess in ("linear", "toppra") else "linear",
                         ranges=rng)
    auto = given in (None, "auto") and names == ["linear", "rest"]
    seed = int(getattr(spec, "seed", 0) or 0)
    if auto and getattr(ocp, "plan_collision", None) is not None:
        from .seed import line_collides
        if line_collides(ocp):
            # the straight guess goes through an obstacle (or a link): a collision-free
            # path from the sampling planner is a third start (see .seed), last, so that
            # the others' iterations bound it (the budget)
            names = names + ["seed"]
    # with the links' clearance, a later start may spend thousands of iterations failing
    # to leave an obstacle the straight guess goes through: it is stopped at a budget
    budget = len(names) > 1 and getattr(ocp, "plan_collision", None) is not None
    solver = PlanSolver(ocp, scheme, mesh, spec, progress, budget=budget)
    if len(names) == 1:
        from .seed import SeedRefused
        refused = None
        try:
            g = guess if names[0] == "user" else _guess_for(names[0], solver, problem, guess,
                                                            seed)
        except SeedRefused as exc:           # no seed: the linear guess instead, said so
            g, refused = None, f"refused: {exc}; solved from the linear guess instead"
        p = solver.solve(g)
        rec = {"start": names[0], "objective": float(p.objective),
               "iterations": int(p.iterations), "success": bool(p.success),
               "status": p.status if refused is None else f"{p.status} ({refused})",
               "seconds": p.solve_s}
        p.starts = [rec]
        p.optima = [{"objective": rec["objective"], "count": 1, "starts": [names[0]],
                     "best_start": names[0], "iterations": rec["iterations"]}] if p.success else []
        p.best_start = names[0]
        return p
    t0 = time.perf_counter()
    worker_notes: list[str] = []
    workers = plan_workers(int(getattr(spec, "workers", 0) or 0), len(names), worker_notes)
    records: list[dict] = []
    plans: dict[str, object] = {}
    if dask is None and workers <= 1:
        for name in names:
            rec, p = _solve_one(solver, problem, name, guess, seed,
                                max_iter=_budget(records) if budget else None)
            records.append(rec)
            if p is not None:
                plans[name] = p
        if budget and auto and not any(r["success"] for r in records):  # linear, rest, seed
            # both straight starts failed to leave the obstacles they go through: the
            # next ones of the family (coarse, mirrors, detours) until one succeeds
            more = [n for n in parse_starts(ESCALATE, ocp.nq, False, ranges=rng) if n not in names]
            for name in more:
                rec, p = _solve_one(solver, problem, name, guess, seed)
                rec["status"] = rec["status"] + " (tried: the default starts failed)"
                records.append(rec)
                names = names + [name]
                if p is not None:
                    plans[name] = p
                if rec["success"]:
                    break
    else:
        chunks = _chunks(names, workers if dask is None else len(names))
        port = _portable(problem)
        if dask is not None:
            from distributed import Client
            own = not hasattr(dask, "submit")      # an address: this call's own client
            client = Client(dask) if own else dask
            futs = [client.submit(_worker, port, c, guess, seed, pure=False) for c in chunks[1:]]
        else:
            ex = cf.ProcessPoolExecutor(max_workers=len(chunks) - 1,
                                        mp_context=mp.get_context("spawn"))
            futs = [ex.submit(_worker, port, c, guess, seed) for c in chunks[1:]]
        try:
            for name in chunks[0]:                 # this process takes the first share
                rec, p = _solve_one(solver, problem, name, guess, seed)
                records.append(rec)
                if p is not None:
                    plans[name] = p
            for f, chunk in zip(futs, chunks[1:]):
                try:
                    records.extend(f.result())
                except Exception:       # a lost worker (e.g. a script without a __main__
                    for name in chunk:  # guard under spawn): its starts are solved here
                        rec, p = _solve_one(solver, problem, name, guess, seed)
                        rec["status"] = rec["status"] + " (worker lost; solved in process)"
                        records.append(rec)
                        if p is not None:
                            plans[name] = p
        finally:
            if dask is None:
                ex.shutdown(wait=True, cancel_futures=True)
            elif own:
                client.close()
    order = {n: i for i, n in enumerate(names)}
    records.sort(key=lambda r: order.get(r["start"], len(order)))
    optima = distinct_optima(records)
    if optima:
        # the best optimum; of the starts that reached it, the first in the family's order
        # (so that equal optima reached by several starts give the same plan every time)
        won = set(optima[0]["starts"])
        best = next(r for r in records if r["start"] in won)
    else:
        best = next((r for r in records if r["start"] in plans or "w" in r), records[0])
    name = best["start"]
    if name in plans:
        result = plans[name]
    elif "w" in best:
        result = solver.from_solution(best["w"], best["objective"], best["status"],
                                      best["success"], best["iterations"], best["seconds"])
    else:                                     # nothing ran to a result: one plain solve
        result = solver.solve(None)
    # the best few distinct optima, each from the first start that reached it: plan() runs
    # their passes and chooses after them (see .solve._passed_winner)
    cands = [(name, result)]
    for o in optima[1:PASS_BEST]:
        r = next(x for x in records if x["start"] == o["best_start"])
        if r["start"] in plans:
            cands.append((r["start"], plans[r["start"]]))
        elif "w" in r:
            cands.append((r["start"], solver.from_solution(
                r["w"], r["objective"], r["status"], r["success"], r["iterations"],
                r["seconds"])))
    for o in optima[PASS_BEST:]:
        r = next(x for x in records if x["start"] == o["best_start"])
        r["not_passed"] = (f"only the best {PASS_BEST} distinct optima of the first solves "
                           "are passed")
    for r in records:
        r.pop("w", None)
    result.starts = [{k: v for k, v in r.items() if k not in ("q", "t")} for r in records]
    if worker_notes and result.starts:
        result.starts[0]["note"] = "; ".join(worker_notes)
    result.optima = optima
    result.best_start = name
    result.solve_s = time.perf_counter() - t0
    result.candidates = cands if optima else []
    return result
