"""Hostile problem files (tests/data/hostile/): each one is refused by `validate` and `run`
with exit 2, a message that names its key, no traceback, and nothing written outside the
run folder. The first line of each file says what the message must match:
``# expect: <regex>``."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from workbench.cli import main

HOSTILE = Path(__file__).resolve().parent / "data" / "hostile"
CASES = sorted(HOSTILE.glob("*.yaml"))


def _expect(path: Path) -> str:
    first = path.read_text(errors="replace").splitlines()[0]
    assert first.startswith("# expect: "), f"{path.name}: first line must say '# expect: ...'"
    return first[len("# expect: "):]


@pytest.mark.parametrize("path", CASES, ids=[p.stem for p in CASES])
def test_hostile_file_is_refused_by_validate(path, capsys):
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert re.search(_expect(path), err), err
    assert "Traceback" not in err


def test_catalogue_is_not_empty():
    assert len(CASES) >= 10


@pytest.mark.parametrize("name", ["options_jit_shell", "options_output_file"])
def test_run_never_executes_or_writes_through_solver_options(name, tmp_path):
    """The shell command in the file never runs, the output file is never written."""
    src = HOSTILE / f"{name}.yaml"
    work = tmp_path / "work"
    work.mkdir()
    prob = work / "p.yaml"
    prob.write_text(src.read_text())
    exe = Path(sys.executable).parent / "workbench"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "workbench.cli"]
    r = subprocess.run(cmd + ["run", str(prob), "--out", str(work / "results"), "--quiet"],
                       cwd=work, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert re.search(_expect(src), r.stderr)
    assert not (work / "PWNED").exists()
    assert not list(tmp_path.rglob("escaped.txt"))
    assert not (work / "results").exists() or not any((work / "results").rglob("plan.npz"))


def test_python_api_checks_options_too():
    """A spec mutated after loading is checked again when the solver is built."""
    import workbench as wb
    from workbench.errors import ConfigError
    from workbench.plan import plan
    prob = wb.load_problem(HOSTILE.parents[2] / "problems" / "mass_spring_damper.yaml")
    prob.plan.options = {"jit": True, "compiler": "shell"}
    with pytest.raises(ConfigError, match="'jit' is refused"):
        plan(prob)


# -- suites (tests/data/hostile/suites/): refused at load, exit 2, before any case runs ----
SUITES = sorted((HOSTILE / "suites").glob("*.yaml"))


@pytest.mark.parametrize("path", SUITES, ids=[p.stem for p in SUITES])
def test_hostile_suite_is_refused_at_load(path, tmp_path, capsys):
    assert main(["bench", str(path), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert re.search(_expect(path), err), err
    assert "Traceback" not in err and "root:" not in err and "daemon:" not in err
    assert not list(tmp_path.rglob("cases.jsonl"))          # no case ran


def test_a_file_of_another_kind_is_not_echoed(capsys):
    assert main(["validate", str(HOSTILE / "not_a_problem.yaml")]) == 2
    err = capsys.readouterr().err
    assert "root:" not in err and "daemon:" not in err and "unknown key" not in err


# -- links out of the problem's folder ----------------------------------------------------
def _secret(tmp_path: Path) -> Path:
    """A file elsewhere whose lines read as YAML keys (a stand-in for /etc/shadow)."""
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    f = elsewhere / "shadow"
    f.write_text("root:$6$secret:20228:0:99999:7:::\nalice:$6$hunter2:20228:0:99999:7:::\n")
    return f


def test_a_problem_file_linked_outside_its_folder_is_not_read(tmp_path, capsys):
    folder = tmp_path / "problems"
    folder.mkdir()
    link = folder / "p.yaml"
    link.symlink_to(_secret(tmp_path))
    assert main(["validate", str(link)]) == 2
    err = capsys.readouterr().err
    assert "symbolic link to a file outside its folder" in err
    assert "$6$" not in err and "hunter2" not in err and "root:" not in err
    # a link to a file beside it is followed
    (folder / "real.yaml").write_text((HOSTILE.parents[2] / "problems" /
                                       "mass_spring_damper.yaml").read_text())
    (folder / "alias.yaml").symlink_to("real.yaml")
    assert main(["validate", str(folder / "alias.yaml")]) == 0


def test_a_suite_case_linked_outside_is_refused_at_load(tmp_path, capsys):
    folder = tmp_path / "suite"
    folder.mkdir()
    (folder / "p.yaml").symlink_to(_secret(tmp_path))
    (folder / "s.yaml").write_text("name: s\nproblems: [{file: p.yaml}]\n")
    assert main(["bench", str(folder / "s.yaml"), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "symbolic link" in err and "hunter2" not in err and "root:" not in err
    assert not list((tmp_path / "out").rglob("cases.*"))


# -- --set ----------------------------------------------------------------------------------
MSD = HOSTILE.parents[2] / "problems" / "mass_spring_damper.yaml"


def test_a_huge_set_value_is_refused_with_a_short_message(capsys):
    value = "[" + ", ".join(["1.5"] * 24_000) + "]"            # about 120 kB
    assert main(["validate", str(MSD), "--set", f"task.start.q={value}"]) == 2
    err = capsys.readouterr().err
    assert "--set" in err and "characters long" in err and len(err) < 400, len(err)


def test_a_set_key_20000_levels_deep_is_a_clean_refusal(capsys):
    from workbench.errors import ConfigError
    from workbench.problem import apply_overrides
    key = ".".join(["a"] * 20_000)
    assert main(["validate", str(MSD), "--set", f"{key}=1"]) == 2
    err = capsys.readouterr().err
    assert "RecursionError" not in err and "unexpected" not in err and len(err) < 400
    with pytest.raises(ConfigError, match=r"characters"):
        apply_overrides({}, {key: 1})
    with pytest.raises(ConfigError, match=r"a key 4,000 levels deep"):
        apply_overrides({}, {".".join(["a"] * 4000): 1})


def test_a_long_value_in_a_message_is_cut(capsys):
    assert main(["validate", str(MSD), "--set", "plan.method=" + "x" * 9000]) == 2
    err = capsys.readouterr().err
    assert "plan.method" in err and len(err) < 600 and "characters in all" in err


# -- process counts -------------------------------------------------------------------------
def test_jobs_are_capped_at_the_cores_with_a_note(tmp_path):
    from workbench.bench.runner import local_jobs, usable_cores
    notes: list[str] = []
    assert local_jobs(10_000, notes.append) == usable_cores()
    assert notes and "more than the" in notes[0] and "usable core" in notes[0]
    notes.clear()
    assert local_jobs(1, notes.append) == 1 and not notes


def test_bench_and_sweep_jobs_10000_run_on_the_cores(tmp_path, capsys):
    import json

    from workbench.bench.runner import usable_cores
    suite = tmp_path / "s.yaml"
    suite.write_text(f"name: s\nrepeats: 1\nwarmup: 0\ntimeout_s: 0.1\n"
                     f"expect: [{{status: timeout, why: quick}}]\n"
                     f"problems: [{{file: {MSD}}}]\n")
    assert main(["bench", str(suite), "--out", str(tmp_path), "--jobs", "10000"]) == 0
    err = capsys.readouterr().err
    assert "note: --jobs 10000 is more than the" in err
    meta = json.loads(next((tmp_path / "bench" / "s").glob("*/run.json")).read_text())
    assert meta["jobs"] == usable_cores()
    code = main(["sweep", str(MSD), "--out", str(tmp_path), "--jobs", "10000", "--timeout",
                 "0.1", "--grid", "plan.intervals=8"])
    assert code == 1                                     # the point timed out: it did not run
    assert "note: --jobs 10000 is more than the" in capsys.readouterr().err


# -- run folders and the index ----------------------------------------------------------------
def _run_folder(root: Path, run_id: str) -> Path:
    """A small run folder as `run` leaves it: problem.yaml, metrics.json, tracked.npz."""
    import json

    import numpy as np

    from workbench.trajectory import Trajectory
    d = root / "mass_spring_damper" / run_id
    d.mkdir(parents=True)
    (d / "problem.yaml").write_text(MSD.read_text())
    (d / "metrics.json").write_text(json.dumps({"problem": "mass_spring_damper",
                                                "status": "passed", "plan": {}}))
    t = np.linspace(0, 1, 11)
    Trajectory(t, np.sin(t)[None], np.cos(t)[None], tau=np.ones((1, 11))).save(d / "tracked.npz")
    return d


def test_compare_does_not_open_a_trajectory_linked_out(tmp_path, capsys):
    a = _run_folder(tmp_path, "20260101T000000-000-aaaa")
    b = _run_folder(tmp_path, "20260101T000001-000-bbbb")
    (b / "tracked.npz").unlink()
    (b / "tracked.npz").symlink_to(_secret(tmp_path))
    assert main(["compare", str(a), str(b), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "tracked.npz is a symbolic link" in err and "hunter2" not in err


@pytest.mark.parametrize("text, match", [
    ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
    ('{"problem": ' + "9" * 5000 + "}", "not valid JSON"),
    ("[1, 2]", "expected a JSON mapping"),
])
def test_compare_refuses_a_broken_metrics_json_by_name(tmp_path, capsys, text, match):
    a = _run_folder(tmp_path, "20260101T000000-000-aaaa")
    b = _run_folder(tmp_path, "20260101T000001-000-bbbb")
    (b / "metrics.json").write_text(text)
    assert main(["compare", str(a), str(b), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "metrics.json" in err and match in err and "unexpected" not in err, err


def test_a_huge_sparse_metrics_json_is_not_read(tmp_path, capsys):
    a = _run_folder(tmp_path, "20260101T000000-000-aaaa")
    b = _run_folder(tmp_path, "20260101T000001-000-bbbb")
    with open(b / "metrics.json", "r+b") as fh:
        fh.truncate(3_000_000_000)                 # sparse: 3 GB that take no disk
    assert main(["compare", str(a), str(b), "--out", str(tmp_path)]) == 2
    assert "3,000,000,000 bytes, over the" in capsys.readouterr().err


def test_an_index_that_is_a_link_or_a_folder_is_not_opened(tmp_path, capsys):
    import sqlite3

    from workbench.results import INDEX_NAME, index_add
    other = tmp_path / "other.sqlite"
    with sqlite3.connect(other) as con:
        con.execute("CREATE TABLE t (x)")
    con.close()
    before = other.read_bytes()
    root = tmp_path / "results"
    d = _run_folder(root, "20260101T000000-000-aaaa")
    (root / INDEX_NAME).symlink_to(other)
    warnings: list[str] = []
    assert not index_add(root, d.name, "mass_spring_damper", d, "passed", {}, warn=warnings.append)
    assert warnings and "symbolic link" in warnings[0]
    assert other.read_bytes() == before
    assert main(["runs", "--out", str(root)]) == 2
    assert "symbolic link" in capsys.readouterr().err
    (root / INDEX_NAME).unlink()
    (root / INDEX_NAME).mkdir()
    assert main(["runs", "--out", str(root)]) == 2
    err = capsys.readouterr().err
    assert "not a file" in err and "OperationalError" not in err and "unexpected" not in err


def test_a_run_id_twice_and_a_linked_problem_folder_are_refused(tmp_path):
    from workbench.errors import ConfigError
    from workbench.results import RunFolder
    f = RunFolder.create(tmp_path, "p", "same")
    with pytest.raises(ConfigError, match="run id 'same' is taken"):
        RunFolder.create(tmp_path, "p", "same")          # while the first runs
    f.close("passed", {"status": "passed"})
    with pytest.raises(ConfigError, match="run id 'same' is taken"):
        RunFolder.create(tmp_path, "p", "same")          # once it is done
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (tmp_path / "q").symlink_to(elsewhere)
    with pytest.raises(ConfigError, match="is a symbolic link"):
        RunFolder.create(tmp_path, "q")
    assert not list(elsewhere.iterdir())


# -- Dask ---------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["closed port", "silent listener", "bad port"])
def test_an_unreachable_dask_scheduler_is_refused_within_seconds(kind, tmp_path, capsys):
    import socket
    import time
    pytest.importorskip("distributed")
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    if kind == "silent listener":
        sock.listen(5)              # accepts, never answers
    else:
        sock.close()                # nothing listens there
    address = f"tcp://127.0.0.1:{port}" if kind != "bad port" else "tcp://127.0.0.1:xx"
    suite = tmp_path / "s.yaml"
    suite.write_text(f"name: s\nrepeats: 1\nwarmup: 0\nproblems: [{{file: {MSD}}}]\n")
    t0 = time.monotonic()
    try:
        assert main(["bench", str(suite), "--dask", address, "--out", str(tmp_path)]) == 2
    finally:
        sock.close()
    took = time.monotonic() - t0
    err = capsys.readouterr().err
    assert "--dask: could not reach a Dask scheduler" in err and "unexpected" not in err, err
    assert took < 8.0, took


# -- control bytes in names (tests/data/hostile/valid/: files that load) --------------------
def test_model_prints_names_with_their_control_bytes_escaped(capsys):
    path = HOSTILE / "valid" / "names_terminal_escapes.yaml"
    assert main(["model", str(path)]) == 0
    out = capsys.readouterr().out
    assert "\x1b" not in out and "\x07" not in out
    assert "ball\\x1b]0;pwned\\x07\\x1b[2J" in out


def test_an_index_locked_by_another_process_is_waited_on_briefly(tmp_path, monkeypatch):
    import sqlite3
    import time

    from workbench import results
    root = tmp_path / "results"
    d = _run_folder(root, "20260101T000000-000-aaaa")
    results.rebuild_index(root)
    monkeypatch.setattr(results, "INDEX_WAIT_S", 1.0)
    holder = sqlite3.connect(root / results.INDEX_NAME, timeout=0.1)
    holder.execute("BEGIN EXCLUSIVE")              # another process writing, never done
    warnings: list[str] = []
    t0 = time.monotonic()
    try:
        ok = results.index_add(root, d.name, "mass_spring_damper", d, "passed", {},
                               warn=warnings.append)
    finally:
        holder.rollback()
        holder.close()
    took = time.monotonic() - t0
    assert not ok and warnings and "--rebuild-index" in warnings[-1]
    assert took < 6.0, took                          # was 20 tries of 30 s each


def test_plan_workers_are_capped_at_the_cores_with_a_note():
    from workbench.bench.runner import usable_cores
    from workbench.plan.multistart import plan_workers
    cores = usable_cores()
    notes: list[str] = []
    assert plan_workers(64, 100, notes) == cores
    assert notes == [f"plan.workers 64 is more than the {cores} usable core(s); {cores} "
                     "process(es) solved the starts"]
    notes.clear()
    assert plan_workers(64, 1, notes) == 1 and notes          # never more than the starts
    notes.clear()
    assert plan_workers(1, 100, notes) == 1 and not notes
    assert plan_workers(0, 100, notes) == min(100, cores) and not notes


def test_plan_workers_64_runs_on_the_cores_and_says_so(monkeypatch):
    import concurrent.futures as cf

    import workbench as wb
    from workbench import environment
    from workbench.plan import plan
    monkeypatch.setattr(environment, "usable_cores", lambda: 2)
    sizes = []
    real = cf.ProcessPoolExecutor

    def counting(*args, **kw):
        sizes.append(kw.get("max_workers"))
        return real(*args, **kw)
    monkeypatch.setattr(cf, "ProcessPoolExecutor", counting)
    prob = wb.load_problem(MSD, overrides={"plan.starts": 4, "plan.workers": 64,
                                           "plan.intervals": 20})
    p = plan(prob)
    assert sizes == [1]                        # this process and one worker: two cores
    assert "plan.workers 64 is more than the 2 usable core(s)" in p.starts[0]["note"]
