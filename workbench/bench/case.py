"""One benchmark case, in a fresh process: ``python -m workbench.bench.case SPEC.json OUT.json``.

The parent (:func:`workbench.bench.runner.execute_case`) writes the case spec, starts this
module under a time limit and reads the record it writes to ``OUT.json`` (a file, not
stdout, because solvers print to the C-level stdout). A case that raises still writes a
record, with ``status: error`` and the message; a case that dies writes none and the parent
records it as ``crashed``.

Stages (``spec["stage"]``):

- ``plan``: ``plan(problem)`` ``warmup`` times untimed, then ``repeats`` times (fewer, at
  least once, when they have taken ``repeat_budget_s``); records the median build and solve
  seconds, how many repeats were timed (``n_timed``) and the solver's figures of the last.
- ``retime``: plans once (untimed) for the path, then ``retime(problem, path=plan)`` as above.
- ``run``: one ordinary pipeline run, ``run(problem, out=results_root)`` (a sweep point).
- ``peers``: the peer ``bench.peer`` (the workbench, a plain CasADi script, rockit, Drake)
  on the problem, built once, solved ``warmup`` + ``repeats`` times
  (:mod:`workbench.bench.peers`).
- ``module:function``: ``function(problem, spec) -> dict`` of record fields (a custom body).

Override keys under ``bench.`` are the case's own settings (``spec["settings"]``), not
problem overrides.

The record's ``status`` is ``ok`` (the stage succeeded), ``failed`` (it returned an
unsuccessful outcome, e.g. a solver that did not converge) or ``error`` (it raised); the
parent adds ``timeout`` and ``crashed``.
"""
from __future__ import annotations

import importlib
import json
import math
import os
import statistics
import sys
import time
import traceback
from pathlib import Path

from ..environment import environment
from ..plain import to_plain


# ---------------------------------------------------------------------------------------
def _num(v):
    """A JSON-friendly number (numpy scalars -> float/int, NaN kept)."""
    if v is None:
        return None
    if isinstance(v, bool):
        return v
    try:
        import numpy as np
        if isinstance(v, np.generic):
            v = v.item()
    except ImportError:   # pragma: no cover
        pass
    if isinstance(v, (int, float)):
        return v
    try:
        return float(v)
    except (TypeError, ValueError):
        return None


def _median(xs):
    xs = [x for x in xs if x is not None]
    return statistics.median(xs) if xs else None


# ---------------------------------------------------------------------------------------
def _timed_repeats(fn, spec: dict):
    """Call fn() ``warmup`` times, then ``repeats`` times, or fewer (at least one) once the
    timed calls have taken ``repeat_budget_s``; return (warm-up outcomes, timed outcomes)."""
    warm = [fn() for _ in range(int(spec.get("warmup", 1)))]
    budget = spec.get("repeat_budget_s")
    timed, spent = [], 0.0
    for _ in range(max(1, int(spec.get("repeats", 1)))):
        t0 = time.perf_counter()
        timed.append(fn())
        spent += time.perf_counter() - t0
        if budget is not None and spent >= budget:
            break
    return warm, timed


def stage_plan(problem, spec: dict) -> dict:
    from workbench.plan import plan
    warm, timed = _timed_repeats(lambda: plan(problem), spec)
    last = timed[-1]
    solve = [_num(getattr(p, "solve_s", None)) for p in timed]
    build = [_num(getattr(p, "build_s", None)) for p in timed]
    iters = [getattr(p, "iterations", None) for p in timed]
    rec = {
        "success": bool(getattr(last, "success", False)),
        "solver_status": str(getattr(last, "status", "")),
        "iterations": _num(getattr(last, "iterations", None)),
        "objective": _num(getattr(last, "objective", None)),
        "max_defect": _num(getattr(last, "max_defect", None)),
        "max_bound_violation": _num(getattr(last, "max_bound_violation", None)),
        "T": _num(getattr(last, "T", None)),
        "repeats_agree": len({json.dumps(to_plain(i)) for i in iters}) == 1,
        "n_timed": len(timed),
        "build_s": _median(build),
        "build_s_cold": _num(getattr(warm[0], "build_s", None)) if warm else None,
        "solve_s": _median(solve),
        "solve_s_min": min((s for s in solve if s is not None), default=None),
        "solve_s_max": max((s for s in solve if s is not None), default=None),
        "structure": solver_structure(last),
    }
    rec["status"] = "ok" if rec["success"] else "failed"
    return rec


def solver_structure(p) -> str | None:
    """What structure the plan's solver was given, from its statistics: Fatrop the stages
    (``stage_structure``: N stages of nx states / nu inputs, the most path rows of a
    stage), Ipopt and SQP the whole sparse NLP (its size)."""
    st = getattr(p, "stats", None) or {}
    solver = (getattr(p, "scheme", None) or {}).get("solver")
    ss = st.get("stage_structure")
    if ss:
        return f"{ss['N']} stages, nx/nu {ss['nx']}/{ss['nu']}, ≤{ss['ng_max']} path rows"
    n, m = st.get("n_variables"), st.get("n_constraints")
    if n is None:
        return None
    what = {"ipopt": "whole sparse NLP (MUMPS on the KKT)",
            "sqp": "whole sparse NLP (a QP per step)"}.get(solver, "whole NLP")
    return f"{what}, {n} vars / {m} rows"


def stage_retime(problem, spec: dict) -> dict:
    from workbench.plan import plan
    from workbench.retime import retime
    t0 = time.perf_counter()
    p = plan(problem)
    plan_s = time.perf_counter() - t0
    rec = {"plan_success": bool(getattr(p, "success", False)),
           "plan_objective": _num(getattr(p, "objective", None)), "plan_wall_s": plan_s}
    traj = getattr(p, "trajectory", None)
    if traj is None:
        rec.update(status="failed", success=False, error="the plan gave no trajectory to retime")
        return rec
    model = problem.build_model()
    warm, timed = _timed_repeats(lambda: retime(problem, model=model, path=traj), spec)
    last = timed[-1]
    viol = getattr(last, "max_violation", None) or {}
    viol = {str(k): _num(v) for k, v in dict(viol).items()}
    worst = max((v for v in viol.values() if v is not None), default=None)
    solve = [_num(getattr(r, "solve_s", None)) for r in timed]
    total = [_num(getattr(r, "total_s", None)) for r in timed]
    duration = _num(getattr(last, "duration", None))
    success = bool(getattr(last, "success", duration is not None and math.isfinite(duration)))
    rec.update({
        "success": success,
        "method": str(getattr(last, "method", "")),
        "duration": duration,
        "max_violation": worst,
        "violations": viol,
        "solve_s": _median(solve),
        "solve_s_min": min((s for s in solve if s is not None), default=None),
        "solve_s_max": max((s for s in solve if s is not None), default=None),
        "total_s": _median(total),
        "n_timed": len(timed),
    })
    rec["status"] = "ok" if success else "failed"
    return rec


def stage_run(problem, spec: dict) -> dict:
    """One ordinary pipeline run (a sweep point); it lands in the results index."""
    from workbench.pipeline import run
    root = spec.get("results_root")
    res = run(problem, out=Path(root) if root else None)
    status = str(getattr(res, "status", "error"))
    checks = getattr(res, "checks", None) or {}
    return {
        "status": status,
        "success": status != "error",
        "passed": bool(getattr(res, "passed", False)),
        "run_dir": str(res.run_dir) if getattr(res, "run_dir", None) else None,
        "metrics": to_plain(getattr(res, "metrics", None) or {}),
        "checks": to_plain(checks),
    }


def stage_peers(problem, spec: dict) -> dict:
    """The case's peer (``bench.peer``) on the problem: :mod:`workbench.bench.peers`."""
    from .peers import stage_peers as run
    return run(problem, spec)


STAGES = {"plan": stage_plan, "retime": stage_retime, "run": stage_run, "peers": stage_peers}
#: override keys under this prefix are the case's own settings (``spec["settings"]``), not
#: problem overrides: ``bench.peer`` names the peer of a ``peers`` case
SETTING_PREFIX = "bench."


def split_settings(overrides: dict) -> tuple[dict, dict]:
    """(problem overrides, case settings) of a case's overrides."""
    ov = {k: v for k, v in overrides.items() if not str(k).startswith(SETTING_PREFIX)}
    st = {k: v for k, v in overrides.items() if str(k).startswith(SETTING_PREFIX)}
    return ov, st


def _stage(name: str):
    if name in STAGES:
        return STAGES[name]
    mod, _, fn = name.partition(":")
    return getattr(importlib.import_module(mod), fn)


def run_case(spec: dict) -> dict:
    """Load the case's problem with its overrides and run its stage; never raises."""
    rec: dict = {}
    t0 = time.perf_counter()
    try:
        from workbench.problem import load_problem
        overrides, settings = split_settings(spec.get("overrides") or {})
        problem = load_problem(spec["path"], overrides=overrides)
        rec.update(_stage(spec["stage"])(problem, {**spec, "settings": settings}))
        rec.setdefault("status", "ok")
    except Exception as exc:   # a case that raises is a record, not a crash
        rec.update(status="error", success=False,
                   error=f"{type(exc).__name__}: {exc}".strip()[:2000],
                   traceback=traceback.format_exc(limit=8)[-4000:])
    rec["case_s"] = time.perf_counter() - t0
    rec["env"] = environment()
    return to_plain(rec)


def _exit_with_parent(parent: int) -> None:
    """End this process when the runner that started it dies (a killed runner must not
    leave solvers running): a daemon thread polls the parent id."""
    import threading

    def watch():
        while True:
            if os.getppid() != parent:
                os._exit(3)
            time.sleep(1.0)
    threading.Thread(target=watch, daemon=True, name="wb-parent-watch").start()


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parent = os.environ.get("WB_BENCH_PARENT")
    if parent and parent.isdigit():
        _exit_with_parent(int(parent))
    spec_path, out_path = Path(argv[0]), Path(argv[1])
    spec = json.loads(spec_path.read_text())
    rec = run_case(spec)
    tmp = out_path.with_suffix(".tmp")
    tmp.write_text(json.dumps(rec))
    tmp.replace(out_path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
