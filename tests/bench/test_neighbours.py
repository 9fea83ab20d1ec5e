"""Sweeps follow their neighbours: a point stuck in a worse basin is flagged and its better
optimum (re-planned from a neighbour's solution) named; compare says when two runs ended in
different optima; a run's metrics and report show what the starts found."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from workbench.bench.neighbours import follow, lines
from workbench.bench.sweep import run_sweep
from workbench.cli import main

PROBLEM = """\
model: {builtin: two_link_planar}
limits: {dq: {max: 8.0}, tau: {max: 40.0}}
task:
  start: {q: [-1.5708, 0.0], dq: [0.0, 0.0]}
  goal: {q: [1.5708, 0.0], dq: [0.0, 0.0]}
  duration: 2.0
  objective: {effort: 1.0}
plan: {method: hermite_simpson, intervals: 30, starts: [linear]}
"""


def test_sweep_flags_points_in_another_basin(tmp_path):
    """Single linear starts: N = 30 and 60 land in the 73.4 basin, N = 100 in the 59.0 one;
    continuation from N = 100's solution carries the better optimum down the line."""
    f = tmp_path / "sw.yaml"
    f.write_text(PROBLEM)
    out = run_sweep(f, ["plan.intervals=30,60,100"], jobs=1, results_root=tmp_path / "r",
                    plots=False)
    meta = json.loads((out / "sweep.json").read_text())
    notes = meta["off_neighbours"]
    assert set(notes) == {"p0000", "p0001"}, notes
    assert "another basin" in notes["p0000"] and "59.0" in notes["p0000"]
    assert "breaks the trend" in notes["p0001"]
    md = (out / "sweep.md").read_text()
    assert "## Points off their neighbours" in md


def test_trend_and_lines_without_solving():
    recs = [{"case_id": f"p{i}", "point": {"x": x, "y": y},
             "metrics": {"plan": {"objective": j}}}
            for i, (x, y, j) in enumerate([(1, 0, 1.0), (2, 0, 5.0), (3, 0, 3.0),
                                           (1, 1, 1.0), (2, 1, 2.0), (3, 1, 3.0)])]
    assert len(lines(recs, ["x", "y"])) == 2 + 3
    flags = follow(recs, ["x", "y"], None, {}, resolve=False)
    assert [cid for cid, f in flags.items() if f["trend"]] == ["p1"]


def test_run_metrics_report_and_compare_show_the_optima(tmp_path, capsys):
    f = tmp_path / "p.yaml"
    f.write_text(PROBLEM.replace("starts: [linear]", "starts: 4")
                 + "report: {plots: [joints]}\n")
    out = tmp_path / "r"
    assert main(["run", str(f), "--out", str(out), "--set", "plan.intervals=40"]) == 0
    text = capsys.readouterr().out
    assert "starts   4 starts, 2 distinct optima; best" in text
    run = next((out / "p").iterdir())
    m = json.loads((run / "metrics.json").read_text())
    assert [r["start"] for r in m["plan"]["starts"]] == ["linear", "rest", "coarse", "mirror:0+"]
    objs = [o["objective"] for o in m["plan"]["optima"]]
    # the optima are of the first mesh; holding the limits between knots may add rows after
    assert len(objs) == 2 and objs[0] == pytest.approx(m["plan"]["objective"], rel=2e-3)
    assert (run / "optima.npz").exists() and (run / "plots" / "optima.png").exists()
    html = (run / "report.html").read_text()
    assert "distinct local optima" in html and "starts reaching it" in html
    # a single-start run says so, and compare tells the two optima apart
    assert main(["run", str(f), "--out", str(out), "--set", "plan.intervals=40",
                 "--set", "plan.starts=[linear]"]) == 0
    text = capsys.readouterr().out
    assert "one start (linear): other local optima not searched" in text
    runs = sorted(p.name for p in (out / "p").iterdir() if not p.name.startswith("."))
    assert main(["compare", runs[0], runs[1], "--out", str(out)]) == 0
    assert "ended in different local optima" in capsys.readouterr().out


def test_sweep_of_a_dotted_file_name_stays_in_its_folder(tmp_path):
    f = tmp_path / "....yaml"
    f.write_text(PROBLEM)
    out = run_sweep(f, ["plan.intervals=10,12"], jobs=1, results_root=tmp_path / "r",
                    plots=False, follow=False)
    assert out.resolve().is_relative_to((tmp_path / "r" / "sweep").resolve())
    assert out.parent.name == "problem"


def test_compare_lists_the_differing_settings_and_checks_not_asked(tmp_path, capsys):
    src = Path(__file__).resolve().parents[2] / "problems" / "mass_spring_damper.yaml"
    out = tmp_path / "r"
    assert main(["run", str(src), "--out", str(out), "--quiet"]) == 0
    assert main(["run", str(src), "--out", str(out), "--quiet", "--set", "plan.intervals=30",
                 "--set", "checks.max_defect=null"]) == 0
    capsys.readouterr()
    runs = sorted(p.name for p in (out / "mass_spring_damper").iterdir()
                  if not p.name.startswith("."))
    assert main(["compare", runs[0], runs[1], "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert ("not asked" in text or "not checked" in text) and "(FAIL)" not in text
    assert "settings that differ (" in text and "plan.intervals: 60 vs 30" in text
    assert "the same local optimum" in text


def test_sweep_prints_a_summary_and_its_default_front_is_input_against_objective(tmp_path,
                                                                               capsys):
    f = tmp_path / "sw.yaml"
    f.write_text(PROBLEM)
    # two keys (the front's default is the first swept one), the second at one value: two
    # points, each a process of its own, with the plots and the continuation
    assert main(["sweep", str(f), "--grid", "plan.intervals=10,12", "--grid",
                 "task.duration=2.0", "--out", str(tmp_path / "r"), "--jobs", "1"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("sweep: 2 point(s)") and "| intervals" not in out
    md = next((tmp_path / "r" / "sweep" / "sw").iterdir()) / "sweep.md"
    assert "## Pareto front: `plan.intervals` and `plan.objective`" in md.read_text()
