"""The `workbench` command: validate, model, run's exit codes, runs/compare/report."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from workbench.cli import main

ROOT = Path(__file__).resolve().parents[2]
PROBLEMS = ROOT / "problems"


def test_validate_ok(capsys):
    assert main(["validate", str(PROBLEMS / "two_link_swingup.yaml")]) == 0
    out = capsys.readouterr().out
    assert "ok:" in out and "nq=2" in out and "retime" in out


def test_validate_bad_key_exits_2(tmp_path, capsys):
    f = tmp_path / "bad.yaml"
    f.write_text("model: {builtin: pendulum}\ntask: {duration: 1.0, goal: {dqq: [0]}}\n")
    assert main(["validate", str(f)]) == 2
    err = capsys.readouterr().err
    assert "task.goal: unknown key 'dqq'" in err
    assert "Traceback" not in err


def test_validate_set_override_is_checked(capsys):
    code = main(["validate", str(PROBLEMS / "two_link_swingup.yaml"), "--set", "plan.intervals=-3"])
    assert code == 2
    assert "plan.intervals" in capsys.readouterr().err


def test_model_prints_terms(capsys):
    assert main(["model", str(PROBLEMS / "two_link_swingup.yaml"), "--q", "0.3 0.2"]) == 0
    out = capsys.readouterr().out
    for word in ("nq      2", "theta1, theta2", "M(q) =", "C(q, dq) =", "g(q) ="):
        assert word in out
    assert "2.6467" in out          # M11 = a + 2b cos(0.2) of the two-link arm


def test_model_latex_from_energies(capsys):
    assert main(["model", str(PROBLEMS / "mass_spring_damper.yaml"), "--latex"]) == 0
    out = capsys.readouterr().out
    assert "equations of motion" in out and "\\tau_{x}" in out and "k x" in out


def test_console_script_runs():
    exe = Path(sys.executable).parent / "workbench"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "workbench.cli"]
    r = subprocess.run(cmd + ["validate", str(PROBLEMS / "cart_pole_swingup.yaml")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "cart_pole" in r.stdout


def test_missing_file_exits_2(capsys):
    assert main(["validate", "no/such/file.yaml"]) == 2
    assert "not found" in capsys.readouterr().err


def test_validate_a_folder_validates_each_file(tmp_path, capsys):
    assert main(["validate", str(PROBLEMS)]) == 0
    out = capsys.readouterr().out
    assert "is a folder: validating its" in out
    assert "ok: " in out and "two_link_swingup.yaml" in out and "mass_spring_damper.yaml" in out
    (tmp_path / "good.yaml").write_text((PROBLEMS / "mass_spring_damper.yaml").read_text())
    (tmp_path / "bad.yaml").write_text("model: {builtin: pendulum}\ntask: {duraton: 1}\n")
    assert main(["validate", str(tmp_path)]) == 2
    cap = capsys.readouterr()
    assert "ok: " in cap.out and "good.yaml" in cap.out
    assert "bad.yaml: task: unknown key 'duraton'; did you mean 'duration'?" in cap.err
    assert "1 of 2 file(s) invalid" in cap.err and "not found" not in cap.err


def test_run_of_a_folder_says_it_is_a_folder(capsys):
    assert main(["run", str(PROBLEMS), "--no-save"]) == 2
    err = capsys.readouterr().err
    assert "is a folder, not a problem file" in err and "not found" not in err


def test_a_long_duration_is_blamed_on_the_duration(capsys):
    assert main(["validate", str(PROBLEMS / "two_link_swingup.yaml"),
                 "--set", "task.duration=2000"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: task.duration: track.rate x (task duration + settle) = "
                          "1000 Hz x (2000 + 0.5) s = 2,000,500 is over the limit 1,000,000")
    assert main(["validate", str(PROBLEMS / "two_link_swingup.yaml"),
                 "--set", "track.rate=1e7"]) == 2
    assert capsys.readouterr().err.startswith("error: track.rate: ")


# -- compare ------------------------------------------------------------------------------
def _fake_run(root: Path, problem: str, run_id: str, nq: int, tau_max: float,
              extra_yaml: str = "") -> Path:
    """A run folder as `run` leaves it, small: problem.yaml, metrics.json, tracked.npz."""
    import json

    import numpy as np

    from workbench.trajectory import Trajectory
    d = root / problem / run_id
    d.mkdir(parents=True)
    text = (PROBLEMS / f"{problem}.yaml").read_text() + extra_yaml
    (d / "problem.yaml").write_text(text)
    (d / "metrics.json").write_text(json.dumps({
        "problem": problem, "status": "passed",
        "plan": {"method": "hermite_simpson", "success": True, "objective": 1.0 + nq},
        "checks": {"max_tau_ratio": {"value": 0.5, "limit": 1.0, "passed": True}}}))
    t = np.linspace(0, 1, 21)
    q = np.vstack([np.sin(t + k) for k in range(nq)])
    Trajectory(t, q, np.gradient(q, t, axis=1), tau=0.5 * tau_max * q).save(d / "tracked.npz")
    return d


def test_compare_of_different_problems_warns_and_draws_what_it_can(tmp_path, capsys,
                                                                   saved_figures):
    a = _fake_run(tmp_path, "mass_spring_damper", "20260101T000000-000-aaaa", 1, 30.0)
    b = _fake_run(tmp_path, "two_link_press", "20260101T000001-000-bbbb", 2, 80.0)
    assert main(["compare", str(a), str(b), "--out", str(tmp_path)]) == 0
    cap = capsys.readouterr()
    assert "IndexError" not in cap.err
    assert "warning: the runs are of different problems" in cap.err
    assert "mass_spring_damper" in cap.err and "two_link_press" in cap.err
    assert "different joints" in cap.err and "has 1 (x)" in cap.err
    # settings one per line, each short, not one 2 kB line
    lines = cap.out.split("settings that differ (")[1].splitlines()
    assert len(lines) > 5 and max(len(ln) for ln in lines) < 200
    assert any(ln.startswith("  model.builtin: - vs two_link_planar") for ln in lines)
    # both runs' τ limits drawn on the first torque row: ±30 and ±80
    fig = saved_figures[-1]
    tau_ax = fig.axes[1]
    levels = {round(abs(ln.get_ydata()[0]), 6) for ln in tau_ax.lines if ln.get_linestyle() == ":"}
    assert {30.0, 80.0} <= levels
    assert "B only" in fig.axes[2].get_ylabel()


def test_compare_draws_both_runs_tau_limits_of_one_problem(tmp_path, capsys, saved_figures):
    a = _fake_run(tmp_path, "two_link_press", "20260101T000000-000-aaaa", 2, 80.0)
    b = _fake_run(tmp_path, "two_link_press", "20260101T000001-000-bbbb", 2, 50.0,
                  extra_yaml="")
    text = (b / "problem.yaml").read_text().replace("tau: {max: 80", "tau: {max: 50")
    (b / "problem.yaml").write_text(text)
    assert main(["compare", str(a), str(b), "--out", str(tmp_path)]) == 0
    cap = capsys.readouterr()
    assert "different problems" not in cap.err
    levels = {round(abs(ln.get_ydata()[0]), 6) for ln in saved_figures[-1].axes[1].lines
              if ln.get_linestyle() == ":"}
    assert {50.0, 80.0} <= levels, levels
    assert "limits.tau.max: 80 vs 50" in cap.out


def test_a_closed_output_pipe_exits_quietly():
    exe = Path(sys.executable).parent / "workbench"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "workbench.cli"]
    proc = subprocess.Popen(cmd + ["model", str(PROBLEMS / "two_link_swingup.yaml")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()          # the reader went away (`| head -1` after its line)
    err = proc.stderr.read().decode()
    proc.wait(timeout=60)
    assert "Broken pipe" not in err and "error" not in err and "Exception" not in err, err
    assert proc.returncode == 141


def test_validate_lists_the_checks_stage_without_a_checks_section(tmp_path, capsys):
    # the checks stage runs whatever the file says: every limit the model has is checked
    p = tmp_path / "p.yaml"
    p.write_text("model: {builtin: pendulum}\n"
                 "task: {start: {q: [0.0]}, goal: {q: [1.0]}, duration: 1.0}\n")
    assert main(["validate", str(p)]) == 0
    assert "plan -> checks" in capsys.readouterr().out


def test_a_workbench_error_is_printed_without_its_class_name(monkeypatch, capsys):
    from workbench import cli
    from workbench.errors import SolverError

    def boom(args):
        raise SolverError("plan failed: Infeasible_Problem_Detected")
    monkeypatch.setattr(cli, "cmd_validate", boom)
    code = main(["validate", str(PROBLEMS / "two_link_swingup.yaml")])
    err = capsys.readouterr().err
    assert code == 2 and "plan failed: Infeasible_Problem_Detected" in err
    assert "SolverError" not in err
