"""Benchmark suites and design sweeps, on one runner (local processes or a Dask cluster).

    from workbench.bench import run_suite, run_sweep
    out = run_suite("problems/bench/solvers.yaml", jobs=2)          # results/bench/solvers/<id>/
    out = run_sweep("problems/two_link_swingup.yaml",
                    ["task.duration=0.8:2.0:7", "limits.tau.max=20,40,80"])

Every case (a suite case or a sweep point) runs in a fresh process with a time limit
(:mod:`.case`); :mod:`.runner` runs them on local worker processes or a Dask cluster with the
same records. The suite format is in :mod:`.suite`; tables and figures in :mod:`.summary` and
:mod:`.plots`. These functions never print: pass ``log`` for progress lines.
"""
from .runner import comparable, execute_case, publish, run_cases, run_suite
from .suite import Suite, load_suite
from .sweep import parse_grid, run_sweep

__all__ = ["run_suite", "run_sweep", "load_suite", "Suite", "run_cases", "execute_case",
           "comparable", "publish", "parse_grid"]
