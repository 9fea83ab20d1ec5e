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
    assert err.startswith("error: task.duration: task.duration = 2000 s at track.rate = 1000 Hz")
    assert "2,000,500 is over the limit 1,000,000" in err
    assert main(["validate", str(PROBLEMS / "two_link_swingup.yaml"),
                 "--set", "track.rate=1e7"]) == 2
    assert capsys.readouterr().err.startswith("error: track.rate: ")
