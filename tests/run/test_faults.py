"""Hostile names and run-time faults: run folders stay inside the results root, terminal
output is escaped, SIGTERM and a full disk end a run like Ctrl-C (folder FAILED, indexed),
a damaged index is moved aside and rebuilt from the run folders, paths in the index work
from any folder."""
from __future__ import annotations

import errno
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

import workbench as wb
from workbench.cli import main
from workbench.results import (INDEX_NAME, RunFolder, find_run, index_add, list_runs,
                               rebuild_index, run_folders, safe_name)
from workbench.text import safe

ROOT = Path(__file__).resolve().parents[2]
PROBLEMS = ROOT / "problems"
MSD = PROBLEMS / "mass_spring_damper.yaml"
FAST = ["--set", "plan.intervals=30", "--set", "report=null"]


def _cli() -> list[str]:
    exe = Path(sys.executable).parent / "workbench"
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "workbench.cli"]


def _only_run_dir(out: Path) -> Path:
    dirs = run_folders(out)
    assert len(dirs) == 1, dirs
    return dirs[0]


# ---------------------------------------------------------------------------------------
# names
@pytest.mark.parametrize("name, slug", [
    ("..", "problem"), (".", "problem"), ("", "problem"), ("...", "problem"),
    ("a/b", "a_b"), ("../../etc", "_.._etc"), ("\x1b[31mred", "_31mred"),
    ("two_link-swingup.v2", "two_link-swingup.v2"), (".hidden", "hidden"),
    ("a\nb\x00c", "a_b_c"), ("x" * 300, "x" * 100), ("ü", "problem")])
def test_safe_name(name, slug):
    assert safe_name(name) == slug
    assert "/" not in slug and slug not in (".", "..") and not slug.startswith(".")


@pytest.mark.parametrize("fname", ["...yaml", "..yaml", "\x1b]0;pwned\x07\x1b[2J.yaml"])
def test_run_folder_of_a_hostile_file_name_stays_in_the_results_root(fname, tmp_path, capsys):
    work = tmp_path / "work"
    work.mkdir()
    prob = work / fname
    prob.write_text(MSD.read_text())
    out = work / "results"
    assert main(["run", str(prob), "--out", str(out), *FAST]) == 0
    captured = capsys.readouterr()
    run_dir = _only_run_dir(out)
    assert run_dir.parent.parent == out                      # results/<slug>/<run-id>
    assert run_dir.parent.name not in (".", "..") and not run_dir.parent.name.startswith(".")
    assert set(os.listdir(work)) == {fname, "results"}       # nothing written beside it
    assert sorted(p.name for p in out.iterdir() if p.is_file())[0].startswith(INDEX_NAME)
    assert "\x1b" not in captured.out + captured.err and "\x07" not in captured.out
    assert main(["runs", "--out", str(out)]) == 0
    listing = capsys.readouterr().out
    assert run_dir.name in listing and "\x1b" not in listing and "\x07" not in listing


def test_safe_escapes_control_characters():
    assert safe("a\x1b[2Jb\x9b") == "a\\x1b[2Jb\\x9b"
    assert safe("one\ntwo", lines=True) == "one\ntwo" and safe("one\ntwo") == "one\\ntwo"


def test_error_messages_are_escaped(tmp_path, capsys):
    bad = tmp_path / "\x1b[31mbad.yaml"
    bad.write_text("model: {builtin: nope}\n")
    assert main(["validate", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "\x1b" not in err and "error:" in err


# ---------------------------------------------------------------------------------------
# SIGTERM and a full disk
def test_sigterm_mid_solve_leaves_an_indexed_failed_folder(tmp_path):
    out = tmp_path / "results"
    proc = subprocess.Popen(_cli() + ["run", str(PROBLEMS / "two_link_swingup.yaml"), "--out",
                                      str(out), "--set", "plan.intervals=400"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:        # wait until it is inside the solve
        if list(out.glob("*/.*.partial/problem.yaml")):
            break
        time.sleep(0.1)
    time.sleep(1.5)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert "terminated" in err and "Traceback" not in err
    assert not list(out.rglob("*.partial"))
    run_dir = _only_run_dir(out)
    assert (run_dir / "FAILED").read_text().startswith("terminated")
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert metrics["status"] == "interrupted" and "SIGTERM" in metrics["error"]
    rows = list_runs(out)
    assert [(r["run_id"], r["status"]) for r in rows] == [(run_dir.name, "interrupted")]


def test_sigterm_handler_is_restored_after_a_run():
    before = signal.getsignal(signal.SIGTERM)
    wb.run(wb.load_problem(MSD), overrides={"plan.intervals": 12, "track": "null",
                                            "checks": "null", "report": "null"})
    assert signal.getsignal(signal.SIGTERM) is before


def _enospc(*a, **k):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), "somewhere/plan.npz")


def test_disk_full_while_saving_is_an_error_that_keeps_the_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(RunFolder, "save_trajectory", _enospc)
    assert main(["run", str(MSD), "--out", str(tmp_path), *FAST]) == 2
    err = capsys.readouterr().err
    assert "could not be written" in err and "disk is full" in err
    assert "unexpected" not in err and "Traceback" not in err
    run_dir = _only_run_dir(tmp_path)
    assert "No space left" in (run_dir / "FAILED").read_text()
    assert (run_dir / "problem.yaml").exists()
    assert json.loads((run_dir / "metrics.json").read_text())["status"] == "error"
    assert list_runs(tmp_path)[0]["status"] == "error"


def test_disk_full_everywhere_still_exits_2_with_a_message(tmp_path, monkeypatch, capsys):
    """Not even metrics.json or FAILED can be written: exit 2, the folder renamed, no
    index row for an outcome that is not saved, and a message that says so."""
    monkeypatch.setattr(RunFolder, "save_trajectory", _enospc)
    monkeypatch.setattr(RunFolder, "write_json", _enospc)
    real = RunFolder.write_text
    monkeypatch.setattr(RunFolder, "write_text",
                        lambda self, n, t: real(self, n, t) if n == "problem.yaml"
                        else _enospc())
    assert main(["run", str(MSD), "--out", str(tmp_path), *FAST]) == 2
    err = capsys.readouterr().err
    assert "not saved" in err and "disk is full" in err and "Traceback" not in err
    assert not list(tmp_path.rglob("*.partial"))
    assert list_runs(tmp_path) == []


# ---------------------------------------------------------------------------------------
# the index
def _fake_runs(root: Path, n: int) -> list[str]:
    ids = []
    for i in range(n):
        rid = f"20250101T0000{i:02d}-000-ab{i:02d}"
        d = root / "msd" / rid
        d.mkdir(parents=True)
        metrics = {"problem": "msd", "run_id": rid, "status": "passed",
                   "created": f"2025-01-01T00:00:{i:02d}+00:00",
                   "plan": {"objective": float(i), "T": 1.0},
                   "checks": {"max_defect": {"passed": True, "value": 0.0}},
                   "padding": "x" * 3000}          # several pages in the database
        (d / "metrics.json").write_text(json.dumps(metrics))
        index_add(root, rid, "msd", d, "passed", metrics)
        ids.append(rid)
    failed = root / "msd" / "20250101T000100-000-ffff"
    failed.mkdir()
    (failed / "FAILED").write_text("terminated by signal 15 (SIGTERM)\n")
    return ids + [failed.name]


def test_garbage_index_is_moved_aside_and_rebuilt(tmp_path, capsys):
    ids = _fake_runs(tmp_path, 3)
    (tmp_path / INDEX_NAME).write_bytes(b"this is not a database" * 100)
    for f in tmp_path.glob(INDEX_NAME + "-*"):
        f.unlink()
    assert main(["run", str(MSD), "--out", str(tmp_path), *FAST]) == 0
    err = capsys.readouterr().err
    assert "damaged" in err and "rebuilt" in err
    assert list(tmp_path.glob(f"{INDEX_NAME}.corrupt-*"))
    rows = {r["run_id"]: r["status"] for r in list_runs(tmp_path)}
    assert set(ids) < set(rows) and len(rows) == len(ids) + 1
    assert rows[ids[-1]] == "error"                  # a folder with only FAILED


def test_damaged_page_is_detected_by_runs(tmp_path, capsys):
    ids = _fake_runs(tmp_path, 12)
    index = tmp_path / INDEX_NAME
    with sqlite3.connect(index) as con:            # everything in the main file
        con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        page = con.execute("PRAGMA page_size").fetchone()[0]
        pages = con.execute("PRAGMA page_count").fetchone()[0]
    con.close()
    assert pages > 4
    with open(index, "r+b") as fh:
        fh.seek(page * (pages // 2))
        fh.write(os.urandom(page))
    assert main(["runs", "--out", str(tmp_path), "--limit", "3"]) == 0
    captured = capsys.readouterr()
    assert "damaged" in captured.err
    assert len(list_runs(tmp_path, limit=100)) == len(ids)
    with sqlite3.connect(index) as con:
        assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    con.close()


def test_runs_rebuild_index_on_demand(tmp_path, capsys):
    ids = _fake_runs(tmp_path, 2)
    with sqlite3.connect(tmp_path / INDEX_NAME) as con:
        con.execute("DELETE FROM runs")
    con.close()
    assert list_runs(tmp_path) == []
    assert main(["runs", "--out", str(tmp_path), "--rebuild-index"]) == 0
    out = capsys.readouterr().out
    assert f"from {len(ids)} run folder(s)" in out
    assert {r["run_id"] for r in list_runs(tmp_path)} == set(ids)
    (tmp_path / INDEX_NAME).unlink()                 # a deleted index comes back too
    assert rebuild_index(tmp_path) == len(ids)


def test_an_index_that_cannot_be_written_changes_no_outcome(tmp_path, monkeypatch):
    import workbench.results as results

    def locked(*a, **k):
        raise sqlite3.OperationalError("attempt to write a readonly database")
    monkeypatch.setattr(results, "_connect", locked)
    res = wb.run(wb.load_problem(MSD), out=tmp_path,
                 overrides={"plan.intervals": 30, "report": "null"})
    assert res.status == "passed" and res.exit_code == 0
    assert any("not added to the index" in w for w in res.metrics["warnings"])
    assert (res.run_dir / "metrics.json").exists()


def test_index_paths_work_from_any_folder(tmp_path, monkeypatch, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    monkeypatch.chdir(a)
    for _ in range(2):
        assert main(["run", str(MSD), "--out", "results", "--quiet", *FAST]) == 0
    with sqlite3.connect(a / "results" / INDEX_NAME) as con:
        stored = [r[0] for r in con.execute("SELECT path FROM runs")]
    con.close()
    assert all(not Path(p).is_absolute() and not p.startswith("results") for p in stored)
    monkeypatch.chdir(b)
    root = str(a / "results")
    ids = [r["run_id"] for r in list_runs(root)]
    assert all(Path(r["path"]).is_dir() for r in list_runs(root))
    capsys.readouterr()
    assert main(["report", ids[0], "--out", root]) == 0
    assert main(["compare", ids[0], ids[1], "--out", root]) == 0
    assert find_run(root, ids[1][:-2]).name in ids


def test_quiet_prints_the_verdict_on_a_pass(tmp_path, capsys):
    assert main(["run", str(MSD), "--out", str(tmp_path), "--quiet", *FAST]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and out[0].startswith("passed: mass_spring_damper: all ")


def test_damage_found_only_when_writing_is_repaired_too(tmp_path, monkeypatch):
    """An INSERT that reports a malformed database: moved aside, rebuilt, the row added."""
    import workbench.results as results
    ids = _fake_runs(tmp_path, 2)
    real = results._open
    calls = {"n": 0}

    class Broken:
        def __init__(self, con):
            self.con = con

        def __enter__(self):
            return self

        def __exit__(self, *a):
            return False

        def execute(self, *a):
            raise sqlite3.DatabaseError("database disk image is malformed")

        def close(self):
            self.con.close()

    def flaky(root):
        calls["n"] += 1
        con = real(root)
        return Broken(con) if calls["n"] == 1 else con
    monkeypatch.setattr(results, "_open", flaky)
    d = tmp_path / "msd" / "20250102T000000-000-0000"
    d.mkdir()
    warnings: list[str] = []
    assert index_add(tmp_path, d.name, "msd", d, "passed", {"status": "passed"},
                     warn=warnings.append)
    assert any("damaged" in w for w in warnings)
    assert {r["run_id"] for r in list_runs(tmp_path)} == set(ids) | {d.name}
