"""The peer comparison (workbench/bench/peers.py, problems/bench/peers.yaml): the workbench, a
plain CasADi Opti script and the optional peers on the same problem, the same optimum
checked; a peer whose package is missing is skipped with one line, not a failure.

Oracles: benchmarks/plain_casadi_hs.py (the hand-written two-link script) for the plain
peer's objective; the workbench's own optimum for the peers (rockit, Drake), which are
tested only where they are installed.
"""
from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from workbench.bench import load_suite, run_suite
from workbench.bench import peers
from workbench.bench.case import run_case, split_settings
from workbench.bench.summary import load_records
from workbench.errors import ConfigError
from workbench.problem import load_problem

ROOT = Path(__file__).resolve().parents[2]
TWO_LINK = ROOT / "problems" / "bench" / "two_link_peers.yaml"


def _case(peer, N=20, **kw):
    spec = {"path": str(TWO_LINK), "stage": "peers", "repeats": 1, "warmup": 1,
            "overrides": {"bench.peer": peer, "plan.intervals": N}, **kw}
    return run_case(spec)


def test_shipped_peer_suite_expands():
    s = load_suite(ROOT / "problems" / "bench" / "peers.yaml")
    assert s.stage == "peers"
    assert [c["params"]["bench.peer"] for c in s.cases()] == list(peers.PEERS)
    assert split_settings({"bench.peer": "x", "plan.intervals": 5}) == (
        {"plan.intervals": 5}, {"bench.peer": "x"})


def test_a_missing_peer_is_skipped_with_one_line(tmp_path, monkeypatch, capsys):
    real = peers.missing
    monkeypatch.setattr(peers, "missing", lambda p: "nopkg is not installed (pip install "
                        "nopkg)" if p == "rockit_ms" else real(p))
    suite = tmp_path / "peers.yaml"
    suite.write_text(textwrap.dedent(f"""\
        stage: peers
        repeats: 1
        warmup: 1
        overrides: {{plan.intervals: 20}}
        grid: {{bench.peer: [workbench, plain_casadi, rockit_ms]}}
        problems: [{{file: {TWO_LINK}, name: tl}}]
        """))
    from workbench.cli import main
    rc = main(["bench", str(suite), "--jobs", "1", "--out", str(tmp_path / "res")])
    assert rc == 0                                     # a skipped peer is not a failure
    err = capsys.readouterr().err
    assert "skipped: tl peer rockit_ms: nopkg is not installed (pip install nopkg)" in err
    out = next((tmp_path / "res" / "bench" / "peers").iterdir())
    recs = {r["peer"]: r for r in load_records(out / "cases.jsonl")}
    assert set(recs) == {"workbench", "plain_casadi"}
    assert all(r["status"] == "ok" for r in recs.values())
    # the same optimum from the same guess: the two Hermite-Simpson NLPs are the same
    assert recs["plain_casadi"]["objective"] == pytest.approx(recs["workbench"]["objective"],
                                                              rel=1e-6)
    md = (out / "summary.md").read_text()
    assert "## Peers: the same optimum, time ratios" in md
    assert "| rockit_ms | skipped |" in md and "nopkg is not installed" in md
    assert "| plain_casadi | ok |" in md and "yes (0.00 %)" in md


def test_the_case_itself_says_when_its_peer_is_missing(monkeypatch):
    monkeypatch.setattr(peers, "REQUIRES", {**peers.REQUIRES, "drake_dircol": "no_such_mod_x"})
    monkeypatch.setattr(peers, "PACKAGE", {**peers.PACKAGE, "no_such_mod_x": "drake"})
    rec = _case("drake_dircol")
    assert rec["status"] == "skipped"
    assert "no_such_mod_x is not installed (pip install drake" in rec["error"]


def test_plain_peer_matches_the_hand_written_script():
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "plain_casadi_hs.py"),
                          "40", "linear"], capture_output=True, text=True, check=True)
    obj = float(out.stdout.split()[1])
    rec = _case("plain_casadi", N=40)
    assert rec["status"] == "ok"
    assert rec["objective"] == pytest.approx(obj, rel=1e-7)
    assert rec["solve_s"] > 0 and rec["cold_s"] >= rec["build_s"] > 0


def test_an_unknown_peer_and_an_unstated_task_name_the_key(tmp_path):
    rec = _case("acados")
    assert rec["status"] == "error" and "unknown peer 'acados'" in rec["error"]
    p = load_problem(TWO_LINK, overrides={"task.duration": {"free": True, "min": 1.0,
                                                             "max": 3.0}})
    with pytest.raises(ConfigError, match="task.duration"):
        peers.Task(p, p.build_model())


@pytest.mark.slow
def test_rockit_peer_reaches_the_same_optimum():
    # at N = 100, the suite's mesh (at N = 40 rockit's multiple shooting lands in the 70.3
    # basin from the same guess: a local optimum, which the summary flags)
    pytest.importorskip("rockit")
    ref = _case("plain_casadi", N=100, warmup=0)["objective"]
    rec = _case("rockit_ms", N=100, warmup=0)
    assert rec["status"] == "ok", rec.get("error")
    assert rec["objective"] == pytest.approx(ref, rel=peers.OBJECTIVE_RTOL)
    assert rec["cold_s"] is None and rec["peer_version"]


@pytest.mark.slow
def test_drake_peer_reaches_the_same_optimum():
    # at N = 100, the suite's mesh (at N = 50 Drake lands in the 70.1 basin from the same
    # guess; at N = 20 its trapezoidal running cost is 2.3 % off, at N = 100 0.1 %)
    pytest.importorskip("pydrake")
    ref = _case("plain_casadi", N=100, warmup=0)["objective"]
    rec = _case("drake_dircol", N=100, warmup=0)
    assert rec["status"] == "ok", rec.get("error")
    assert rec["objective"] == pytest.approx(ref, rel=peers.OBJECTIVE_RTOL)
