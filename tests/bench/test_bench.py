"""Benchmark suites and sweeps: one runner, local processes or a Dask LocalCluster.

The tiny suite (tests/data/bench_tiny.yaml) plans the mass-spring-damper with two
transcriptions at two mesh sizes, plus a case that raises and one that exceeds its limit.
"""
from __future__ import annotations

import csv
import json
import math
import shutil
import textwrap
from pathlib import Path

import numpy as np
import pytest

from workbench.bench import comparable, execute_case, load_suite, parse_grid, run_suite, run_sweep
from workbench.bench.summary import (headline_markdown, load_records, performance_ratios,
                                     profile_curve, scaling_series)
from workbench.bench.sweep import pareto_front
from workbench.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "tests" / "data" / "bench_tiny.yaml"
MSD = ROOT / "problems" / "mass_spring_damper.yaml"


def _lines(path: Path) -> list[str]:
    return [ln for ln in path.read_text().splitlines() if ln.strip()]


def _by_id(out: Path) -> dict:
    return {r["case_id"]: r for r in load_records(out / "cases.jsonl")}


# the tests that read the one tiny-suite run (six cases, a process each) run on one xdist
# worker, so that it runs once
_ONE_SUITE = pytest.mark.xdist_group("bench_local_run")


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("bench")
    log: list[str] = []
    out = run_suite(TINY, jobs=2, results_root=root, log=log.append)
    return root, out, log


# ---------------------------------------------------------------------------------------
# the suite on local worker processes
@_ONE_SUITE
def test_tiny_suite_records_every_case(local_run):
    root, out, log = local_run
    assert out.parent == root / "bench" / "tiny"
    recs = list(_by_id(out).values())
    assert len(recs) == len(load_suite(TINY).cases()) == 6
    status = {(r["problem"], r["params"]["plan.method"], r["params"]["plan.intervals"]):
              r["status"] for r in recs}
    assert status.pop(("raises", "radau", 10)) == "error"
    assert status.pop(("too_slow", "trapezoidal", 10)) == "timeout"
    assert set(status.values()) == {"ok"}, status           # the rest went on
    for r in recs:
        if r["status"] == "ok":
            assert r["success"] and r["iterations"] > 0 and r["max_defect"] < 1e-6
            assert r["solve_s"] > 0 and r["build_s"] > 0 and math.isfinite(r["objective"])
            assert r["env_id"]
    err = next(r for r in recs if r["status"] == "error")
    assert "degree" in err["error"]
    assert "time limit" in next(r for r in recs if r["status"] == "timeout")["error"]
    assert len(log) == 1 + 6 and "6 case(s) to run" in log[0]


@_ONE_SUITE
def test_tiny_suite_writes_table_summary_and_plots(local_run):
    _, out, _ = local_run
    with open(out / "cases.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 6
    for col in ("plan.method", "plan.intervals", "status", "build_s", "solve_s", "iterations",
                "objective", "max_defect", "max_bound_violation", "success", "env_id"):
        assert col in rows[0]
    md = (out / "summary.md").read_text()
    assert "only comparable inside one suite run" in md
    assert "## Problem `mass_spring_damper`" in md and "## Problem `raises`" in md
    assert md.count("| **") >= 1                           # the best case in bold
    assert "**timeout**" in md and "**error**" in md
    assert headline_markdown(out / "summary.md").startswith("| method")
    for png in ("solve_time_vs_N.png", "performance_profile.png", "success_rate.png"):
        assert (out / png).stat().st_size > 1000, png
    env = json.loads((out / "env.json").read_text())
    (e,) = env.values()
    assert {"casadi", "numpy"} <= set(e["packages"]) and e["cpu"] and "blas" in e
    assert e["threads"].get("OMP_NUM_THREADS") == "1"


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=":0") as c:
        yield c


@_ONE_SUITE
def test_dask_local_cluster_gives_the_same_records(local_run, cluster):
    root, out, _ = local_run
    out_dask = run_suite(TINY, dask=cluster.scheduler_address, results_root=root)
    assert out_dask != out
    a, b = _by_id(out), _by_id(out_dask)
    assert a.keys() == b.keys()
    for cid in a:
        assert comparable(a[cid]) == comparable(b[cid]), cid
    assert json.loads((out_dask / "run.json").read_text())["dask"].startswith("inproc://")


@_ONE_SUITE
def test_resume_runs_nothing_the_second_time(local_run):
    root, out, _ = local_run
    before = _lines(out / "cases.jsonl")
    log: list[str] = []
    again = run_suite(TINY, jobs=2, results_root=root, resume=True, run_id=out.name,
                      log=log.append)
    assert again == out
    assert log == [log[0]] and "0 case(s) to run, 6 already recorded" in log[0]
    assert _lines(out / "cases.jsonl") == before


@_ONE_SUITE
def test_resume_runs_only_the_missing_cases(local_run):
    root, out, _ = local_run
    part = out.parent / "99999999T000000Z-resume"     # sorts last: the default to resume
    shutil.copytree(out, part)
    kept = _lines(part / "cases.jsonl")[:-2]
    (part / "cases.jsonl").write_text("\n".join(kept) + "\n")
    log: list[str] = []
    again = run_suite(TINY, jobs=2, results_root=root, resume=True, log=log.append)
    assert again == part
    assert "2 case(s) to run, 4 already recorded" in log[0] and len(log) == 3
    assert len(_by_id(part)) == 6


def test_a_crashed_case_is_recorded(tmp_path, monkeypatch):
    (tmp_path / "wb_fake_stage.py").write_text("import os\ndef die(problem, spec):\n"
                                               "    os._exit(3)\n")
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))
    rec = execute_case({"case_id": "x", "problem": "msd", "path": str(MSD),
                        "stage": "wb_fake_stage:die", "overrides": {}, "timeout_s": 60})
    assert rec["status"] == "crashed" and "code 3" in rec["error"]


# ---------------------------------------------------------------------------------------
# sweeps
def test_sweep_over_two_keys_writes_the_full_product(tmp_path):
    # the table is what this test reads: no plots, no continuation (tested beside it)
    out = run_sweep(MSD, ["task.duration=1.2,1.5", "limits.tau.max=20:30:2"], jobs=2,
                    results_root=tmp_path, plots=False, follow=False)
    assert out.parent == tmp_path / "sweep" / "mass_spring_damper"
    with open(out / "sweep.csv") as fh:
        rows = list(csv.DictReader(fh))
    got = {(float(r["task.duration"]), float(r["limits.tau.max"])) for r in rows}
    assert len(rows) == 4 and got == {(1.2, 20.0), (1.2, 30.0), (1.5, 20.0), (1.5, 30.0)}
    for r in rows:
        assert r["status"] in ("passed", "failed"), r          # every point ran
        assert r["run_dir"] and Path(r["run_dir"]).is_dir()   # an ordinary run folder
        assert Path(r["run_dir"]).parent.parent == tmp_path
    assert (tmp_path / "index.sqlite").is_file()
    assert "task.duration" in (out / "sweep.md").read_text()


def test_sweep_on_dask_matches_local(tmp_path, cluster):
    grid = ["task.duration=1.2,1.5"]
    kw = dict(results_root=tmp_path, plots=False)
    tables = []
    for where in ({"jobs": 2}, {"dask": cluster.scheduler_address}):
        out = run_sweep(MSD, grid, **where, **kw)
        with open(out / "sweep.csv") as fh:
            rows = list(csv.DictReader(fh))
        tables.append([{k: v for k, v in r.items() if k != "run_dir" and not k.startswith(
            "times.") and not k.endswith("_s")} for r in rows])
    assert len(tables[0]) == 2 and tables[0] == tables[1]


def test_sweep_point_that_does_not_validate_is_recorded(tmp_path):
    out = run_sweep(MSD, ["plan.intervals=0,10"], jobs=1, results_root=tmp_path,
                    overrides={"track": "null", "checks": "null"}, plots=False)
    rows = list(csv.DictReader(open(out / "sweep.csv")))
    assert [r["status"] for r in rows] == ["error", "passed"]
    with pytest.raises(ConfigError):
        run_sweep(MSD, ["plan.intervals=0,-1"], results_root=tmp_path)


@pytest.mark.parametrize("item, key, values", [
    ("task.duration=0.8:2.0:7", "task.duration", ["0.8", "1", "1.2", "1.4", "1.6", "1.8", "2"]),
    ("model.params.m2=0.5,1,2", "model.params.m2", ["0.5", "1", "2"]),
    ("task.goal.q=[0,1],[1, 1]", "task.goal.q", ["[0,1]", "[1, 1]"]),
    ("plan.solver=ipopt", "plan.solver", ["ipopt"]),
])
def test_parse_grid(item, key, values):
    assert parse_grid([item]) == [(key, values)]


@pytest.mark.parametrize("items", [[], ["nokey"], ["a=1", "a=2"], ["a=1,,2"], ["=1"]])
def test_parse_grid_rejects(items):
    with pytest.raises(ConfigError):
        parse_grid(items)


# ---------------------------------------------------------------------------------------
# suite files
def test_shipped_suites_expand_to_their_grids():
    s = load_suite(ROOT / "problems" / "bench" / "solvers.yaml")
    assert len(s.problems) == 5
    assert {c["params"]["plan.solver"] for c in s.cases()} == {"ipopt", "fatrop", "sqp"}
    t = load_suite(ROOT / "problems" / "bench" / "transcriptions.yaml")
    assert {c["params"]["plan.method"] for c in t.cases()} == {
        "trapezoidal", "hermite_simpson", "radau", "multiple_shooting"}
    assert {c["params"]["plan.dynamics"] for c in t.cases()} == {"explicit", "implicit"}
    ns = sorted({c["params"]["plan.intervals"] for c in t.cases()})
    assert ns[0] == 25 and ns[-1] == 400
    r = load_suite(ROOT / "problems" / "bench" / "retime.yaml")
    assert r.stage == "retime"
    assert {c["params"]["retime.method"] for c in r.cases()} == {"toppra", "ocp"}
    for suite in (s, t, r):
        ids = [c["case_id"] for c in suite.cases()]
        assert len(set(ids)) == len(ids)


def _suite(tmp_path, text):
    p = tmp_path / "s.yaml"
    p.write_text(textwrap.dedent(text).replace("MSD", str(MSD)))
    return p


@pytest.mark.parametrize("text, where", [
    ("problems: [{file: MSD}]\nrepeat: 3\n", "unknown key 'repeat'"),
    ("problems: [{file: nothere.yaml}]\n", "problem file not found"),
    ("problems: [{file: MSD, overide: {}}]\n", "unknown key 'overide'"),
    ("problems: [{file: MSD}]\ngrid: {plan.solver: [ipopt]}\ncompare: plan.method\n",
     "not a grid key"),
    ("problems: [{file: MSD}, {file: MSD}]\n", "distinct"),
    ("problems: [{file: MSD}]\nstage: tracking\n", "stage"),
    ("problems: [{file: MSD}]\ngrid: {plan.solver: [ipopt]}\nexclude: [{plan.solver: ipopt}]\n",
     "no case"),
])
def test_suite_errors_name_the_key(tmp_path, text, where):
    with pytest.raises(ConfigError, match=where):
        load_suite(_suite(tmp_path, text))


def test_excludes_and_problem_grids(tmp_path):
    s = load_suite(_suite(tmp_path, """
        grid: {plan.method: [trapezoidal, radau], plan.intervals: [10, 20]}
        exclude: [{plan.method: radau, plan.intervals: 20}]
        problems:
          - {file: MSD}
          - {file: MSD, name: coarse, grid: {plan.intervals: [5]}, timeout_s: 7}
        """))
    cases = s.cases()
    pts = [(c["problem"], c["params"]["plan.method"], c["params"]["plan.intervals"])
           for c in cases]
    assert pts == [("mass_spring_damper", "trapezoidal", 10), ("mass_spring_damper",
                   "trapezoidal", 20), ("mass_spring_damper", "radau", 10),
                   ("coarse", "trapezoidal", 5), ("coarse", "radau", 5)]
    assert [c["timeout_s"] for c in cases][-1] == 7
    assert load_suite(s.path).cases()[0]["case_id"] == cases[0]["case_id"]   # stable ids


# ---------------------------------------------------------------------------------------
# the analysis, against hand-computed answers
def _rec(problem, solver, n, t, ok=True):
    return {"problem": problem, "params": {"plan.solver": solver, "plan.intervals": n},
            "status": "ok" if ok else "failed", "solve_s": t}


def test_performance_profile_dolan_more():
    recs = [_rec("a", "x", 10, 1.0), _rec("a", "y", 10, 2.0),
            _rec("b", "x", 10, 3.0), _rec("b", "y", 10, 1.5),
            _rec("c", "x", 10, 1.0), _rec("c", "y", 10, 9.0, ok=False)]
    values, r = performance_ratios(recs, "plan.solver")
    assert values == ["x", "y"]
    np.testing.assert_allclose(r, [[1, 2], [2, 1], [1, np.inf]])
    taus, rho = profile_curve(r)
    at = {float(t): tuple(row) for t, row in zip(taus, rho)}
    assert at[1.0] == pytest.approx((2 / 3, 1 / 3))
    assert at[2.0] == pytest.approx((1.0, 2 / 3))      # y failed on c: never within tau


def test_scaling_slope():
    recs = [_rec("a", "x", n, 1e-4 * n ** 2) for n in (25, 50, 100, 200)]
    ((prob, _, N, t, slope),) = scaling_series(recs, "plan.intervals")
    assert prob == "a" and len(N) == 4 and slope == pytest.approx(2.0)


def test_pareto_front_minimizes_both():
    rows = [{"x": 1, "y": 5}, {"x": 2, "y": 3}, {"x": 2, "y": 4}, {"x": 3, "y": 3},
            {"x": 4, "y": 1}, {"x": 5, "y": None}]
    assert [(r["x"], r["y"]) for r in pareto_front(rows, "x", "y")] == [(1, 5), (2, 3), (4, 1)]
