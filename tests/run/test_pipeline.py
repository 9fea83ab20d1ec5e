"""`workbench run` end to end: every shipped example, run folders, the index, failures."""
from __future__ import annotations

import json
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

import workbench as wb
from workbench.cli import main
from workbench.results import list_runs

ROOT = Path(__file__).resolve().parents[2]
PROBLEMS = ROOT / "problems"
EXAMPLES = sorted(p.name for p in PROBLEMS.glob("*.yaml"))


def _only_run_dir(out: Path, problem: str) -> Path:
    dirs = [d for d in (out / problem).iterdir() if d.is_dir()]
    assert len(dirs) == 1, dirs
    return dirs[0]


@pytest.mark.parametrize("name", EXAMPLES)
def test_example_runs_end_to_end_and_passes(name, tmp_path, capsys):
    """Every example of the spec runs through `workbench run` and passes its own checks."""
    code = main(["run", str(PROBLEMS / name), "--out", str(tmp_path), "--quiet"])
    captured = capsys.readouterr()
    run_dir = _only_run_dir(tmp_path, Path(name).stem)
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert code == 0, (captured.out, captured.err, metrics.get("error"), metrics.get("checks"))
    assert metrics["status"] == "passed"
    prob = wb.load_problem(PROBLEMS / name)
    expected = ["problem.yaml", "plan.npz", "plan.csv", "metrics.json", "report.html"]
    if prob.retime is not None:
        expected += ["retimed.npz", "retimed.csv", "phase.npz"]
    if prob.track is not None:
        expected += ["tracked.npz", "tracked.csv"]
    if prob.report is not None and prob.report.animation:
        expected.append("animation.gif")
    for f in expected:
        assert (run_dir / f).exists(), f"{f} missing in {run_dir}"
    for plot in prob.report.plots:
        assert list((run_dir / "plots").glob(f"{plot}.*")), f"plot {plot} missing"
    for key in ("versions", "machine", "times", "plan", "checks"):
        assert key in metrics
    for pkg in ("casadi", "ipopt", "toppra", "osqp", "numpy"):
        assert pkg in metrics["versions"]
    assert not "report_error" in metrics, metrics.get("report_traceback")
    # the index has the run, and `runs` lists it
    rows = list_runs(tmp_path)
    assert [r["run_id"] for r in rows] == [run_dir.name]


def test_bad_file_exits_2_and_writes_no_folder(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("model: {builtin: two_link_planar}\ntask: {duration: 2.0, start: {q: [0, 0, 0]}}\n")
    out = tmp_path / "results"
    assert main(["run", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "task.start.q" in err and "expected 2 values" in err
    assert not out.exists() or not any(out.rglob("*.json"))


def test_keyboard_interrupt_mid_solve_leaves_failed_folder(tmp_path):
    prob = wb.load_problem(PROBLEMS / "two_link_swingup.yaml")

    def progress(event, **info):
        if event == "plan_iter" and info.get("iteration", 0) >= 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        wb.run(prob, out=tmp_path, progress=progress)
    run_dir = _only_run_dir(tmp_path, "two_link_swingup")
    assert not run_dir.name.endswith(".partial")
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert metrics["status"] == "interrupted"
    assert (run_dir / "FAILED").read_text().startswith("interrupted")
    assert (run_dir / "problem.yaml").exists()
    rows = list_runs(tmp_path)             # the index still opens
    assert rows and rows[0]["status"] == "interrupted"
    with sqlite3.connect(tmp_path / "index.sqlite") as con:
        assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"


def test_failed_solve_is_recorded_with_diagnostics(tmp_path):
    # 2 iterations cannot solve the swing-up: the run is an error (exit 2), folder kept
    # (no report: its 6 plots and equations took 10 of the 13 s; a failed run's report is
    # tests/report/test_report.py::test_a_failed_run_reports_its_error)
    prob = wb.load_problem(PROBLEMS / "two_link_swingup.yaml",
                           overrides={"plan.options": "{max_iter: 2}", "report": "null"})
    res = wb.run(prob, out=tmp_path)
    assert res.status == "error" and res.exit_code == 2
    assert "plan failed" in res.error
    metrics = json.loads((res.run_dir / "metrics.json").read_text())
    assert metrics["plan"]["success"] is False
    assert metrics["plan"]["status"]
    assert (res.run_dir / "plan.npz").exists() and (res.run_dir / "FAILED").exists()


def test_two_parallel_runs_both_land_in_the_index(tmp_path):
    exe = Path(sys.executable).parent / "workbench"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "workbench.cli"]
    procs = [subprocess.Popen(cmd + ["run", str(PROBLEMS / "mass_spring_damper.yaml"), "--out",
                                     str(tmp_path), "--quiet", "--set", "report=null"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    for p in procs:
        out, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
    rows = list_runs(tmp_path)
    assert len(rows) == 2 and len({r["run_id"] for r in rows}) == 2


def test_runs_compare_and_report_commands(tmp_path, capsys):
    for _ in range(2):
        assert main(["run", str(PROBLEMS / "mass_spring_damper.yaml"), "--out", str(tmp_path),
                     "--quiet", "--set", "plan.intervals=30", "--set", "report=null"]) == 0
    capsys.readouterr()
    assert main(["runs", "--out", str(tmp_path)]) == 0
    listing = capsys.readouterr().out
    ids = [r["run_id"] for r in list_runs(tmp_path)]
    assert all(i in listing for i in ids)
    assert main(["compare", ids[0], ids[1], "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "plan.objective" in out
    assert list((tmp_path / "compare").glob("*.png"))
    run_dir = Path(list_runs(tmp_path)[0]["path"])
    assert not (run_dir / "report.html").exists()       # report=null: `report` writes it
    assert main(["report", ids[0], "--out", str(tmp_path)]) == 0
    assert (run_dir / "report.html").exists()


def test_run_json_prints_metrics(tmp_path, capsys):
    code = main(["run", str(PROBLEMS / "mass_spring_damper.yaml"), "--no-save", "--json",
                 "--set", "plan.intervals=30"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["status"] == "passed" and "checks" in data


def test_toppra_guess_warm_starts_the_plan():
    prob = wb.load_problem(PROBLEMS / "two_link_swingup.yaml",
                           overrides={"plan.guess": "toppra", "track": "null", "retime": "null",
                                      "checks": "{max_defect: 1.0e-6}"})
    res = wb.run(prob)
    assert res.plan.success and res.passed
    assert res.metrics["plan_guess"].startswith("toppra along the waypoint spline")


def test_an_unexpected_exception_in_a_stage_is_recorded(tmp_path, monkeypatch):
    import workbench.track as track_mod

    def broken(*a, **k):
        raise KeyError("boom")

    monkeypatch.setattr(track_mod, "track", broken)
    res = wb.run(wb.load_problem(PROBLEMS / "mass_spring_damper.yaml"), out=tmp_path)
    assert res.status == "error" and res.exit_code == 2
    assert "track stage: KeyError" in res.error
    assert not list((tmp_path / "mass_spring_damper").glob(".*.partial"))
    assert (res.run_dir / "FAILED").exists() and (res.run_dir / "plan.npz").exists()
    assert list_runs(tmp_path)[0]["status"] == "error"


def test_run_applies_overrides_to_a_loaded_problem():
    prob = wb.load_problem(PROBLEMS / "mass_spring_damper.yaml")
    res = wb.run(prob, overrides={"plan.intervals": 12, "track": "null", "checks": "null"})
    assert res.plan.success and len(res.plan.mesh) == 13


def test_to_plain_converts_numpy_and_keeps_or_replaces_non_finite():
    from pathlib import Path

    import numpy as np

    from workbench.plain import to_plain
    d = {1: np.float64(2.5), "a": np.arange(2), "t": (np.bool_(True), Path("x/y")),
         "n": float("nan"), "i": float("inf"), "o": object}
    p = to_plain(d)
    assert p["1"] == 2.5 and type(p["1"]) is float and p["a"] == [0, 1]
    assert p["t"] == [True, "x/y"] and p["n"] != p["n"] and p["i"] == float("inf")
    assert p["o"] == str(object)
    s = to_plain(d, strict_json=True)
    assert s["n"] is None and s["i"] == "inf"
