"""Suites and sweeps under faults: torn records on --resume, custom stages refused without
--allow-custom-stages, exit codes (0 all ran, 1 one did not, 2 a bad file)."""
from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pytest

from workbench.bench import run_suite
from workbench.bench.runner import repair_jsonl
from workbench.bench.summary import load_records
from workbench.cli import main
from workbench.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
MSD = ROOT / "problems" / "mass_spring_damper.yaml"


def _suite(tmp_path: Path, body: str, name: str = "s") -> Path:
    p = tmp_path / f"{name}.yaml"
    p.write_text(textwrap.dedent(f"""\
        name: {name}
        repeats: 1
        warmup: 0
        timeout_s: 120
        problems:
          - file: {MSD}
        """) + textwrap.dedent(body))
    return p


def test_torn_last_record_is_dropped_on_resume(tmp_path):
    suite = _suite(tmp_path, "grid: {plan.intervals: [8, 10]}\n")
    out = run_suite(suite, jobs=2, results_root=tmp_path, plots=False)
    jsonl = out / "cases.jsonl"
    lines = jsonl.read_text().splitlines()
    assert len(lines) == 2 and jsonl.read_text().endswith("\n")
    torn_id = json.loads(lines[1])["case_id"]
    jsonl.write_text(lines[0] + "\n" + lines[1][: len(lines[1]) // 2])   # killed mid-write
    log: list[str] = []
    again = run_suite(suite, jobs=1, resume=True, results_root=tmp_path, log=log.append,
                      plots=False)
    assert again == out
    assert any("torn" in m for m in log)
    text = jsonl.read_text()
    assert text.endswith("\n") and len(text.splitlines()) == 2
    assert all(json.loads(ln) for ln in text.splitlines())        # every line whole
    assert {r["case_id"] for r in load_records(jsonl)} >= {torn_id}


def test_repair_jsonl_leaves_a_whole_file_alone(tmp_path):
    p = tmp_path / "cases.jsonl"
    p.write_text('{"a": 1}\n')
    assert not repair_jsonl(p)
    assert p.read_text() == '{"a": 1}\n'
    p.write_text('{"a": 1}\n{"b"')
    assert repair_jsonl(p) and p.read_text() == '{"a": 1}\n'


def test_custom_stage_is_refused_without_the_flag(tmp_path, monkeypatch, capsys):
    (tmp_path / "wb_custom_stage.py").write_text(
        "def go(problem, spec):\n"
        "    open('RAN', 'w').write('x')\n"
        "    return {'status': 'ok', 'success': True}\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))
    suite = _suite(tmp_path, "stage: wb_custom_stage:go\n")
    with pytest.raises(ConfigError, match="--allow-custom-stages"):
        run_suite(suite, results_root=tmp_path / "results")
    assert main(["bench", str(suite), "--out", str(tmp_path / "results")]) == 2
    err = capsys.readouterr().err
    assert "stage" in err and "--allow-custom-stages" in err
    assert not (tmp_path / "RAN").exists()
    assert main(["bench", str(suite), "--out", str(tmp_path / "results"),
                 "--allow-custom-stages", "--jobs", "1"]) == 0
    assert (tmp_path / "RAN").exists()


def test_bench_exit_codes(tmp_path, capsys):
    ok = _suite(tmp_path, "grid: {plan.intervals: [8]}\n", name="ok")
    assert main(["bench", str(ok), "--out", str(tmp_path), "--jobs", "1"]) == 0
    raises = _suite(tmp_path, "grid: {plan.method: [trapezoidal, radau], plan.intervals: [8]}\n"
                              "overrides: {plan.degree: 9}\n", name="raises")
    capsys.readouterr()
    assert main(["bench", str(raises), "--out", str(tmp_path), "--jobs", "2"]) == 1
    assert "did not run" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nproblems: []\n")
    assert main(["bench", str(bad), "--out", str(tmp_path)]) == 2


def test_sweep_exit_codes(tmp_path, capsys):
    base = ["sweep", str(MSD), "--out", str(tmp_path), "--jobs", "2", "--set", "track=null",
            "--set", "checks=null"]
    # (every point ran: 0, as test_neighbours' CLI sweep asserts)
    assert main(base + ["--grid", "plan.intervals=0,10"]) == 1      # one point invalid
    assert "1 of 2 did not run" in capsys.readouterr().err
    assert main(base + ["--grid", "plan.intervals=0,-1"]) == 2       # none valid
