"""A suite's ``expect``: a case that ends otherwise by design (SQP timing out on arm3) is
reported as expected, with the suite's reason, and ``bench`` exits 0 for it; a case that
ends otherwise than expected (or not expected at all) still fails the run."""
from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from workbench.bench import load_suite
from workbench.cli import main
from workbench.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
MSD = ROOT / "problems" / "mass_spring_damper.yaml"


def _suite(tmp_path: Path, body: str, name: str = "s", timeout_s: float = 120) -> Path:
    p = tmp_path / f"{name}.yaml"
    p.write_text(textwrap.dedent(f"""\
        name: {name}
        repeats: 1
        warmup: 0
        timeout_s: {timeout_s}
        """) + textwrap.dedent(body).replace("MSD", str(MSD)))
    return p


def test_the_shipped_solvers_suite_expects_only_sqp_on_arm3_to_time_out():
    s = load_suite(ROOT / "problems" / "bench" / "solvers.yaml")
    expected = [(c["problem"], c["params"]["plan.solver"], c["expected"]["status"])
                for c in s.cases() if c.get("expected")]
    assert expected == [("arm3_min_time", "sqp", "timeout")]
    why = next(c["expected"]["why"] for c in s.cases() if c.get("expected"))
    assert "60 s" in why and "SQP" in why


def test_an_expected_timeout_passes_the_run_and_says_why(tmp_path, capsys):
    suite = _suite(tmp_path, """\
        grid: {plan.intervals: [8]}
        problems:
          - file: MSD
            expect: [{plan.intervals: 8, status: timeout, why: "too slow by design"}]
        """, timeout_s=0.2)
    assert main(["bench", str(suite), "--out", str(tmp_path), "--jobs", "1"]) == 0
    cap = capsys.readouterr()
    assert "timeout, as the suite expects: too slow by design" in cap.err
    assert "did not run" not in cap.err
    summary = next((tmp_path / "bench" / "s").glob("*/summary.md")).read_text()
    assert "timeout (expected)" in summary and "(expected: too slow by design)" in summary
    # the same timeout, not expected: the run fails
    unexpected = _suite(tmp_path, """\
        grid: {plan.intervals: [8]}
        problems: [{file: MSD}]
        """, name="u", timeout_s=0.2)
    assert main(["bench", str(unexpected), "--out", str(tmp_path), "--jobs", "1"]) == 1
    assert "1 of 1 did not run (1 timeout)" in capsys.readouterr().err


def test_an_error_where_a_timeout_is_expected_fails(tmp_path, capsys):
    suite = _suite(tmp_path, """\
        grid: {plan.method: [radau], plan.intervals: [8]}
        overrides: {plan.degree: 9}
        expect: [{status: timeout, why: "slow"}]
        problems: [{file: MSD}]
        """, name="e")
    assert main(["bench", str(suite), "--out", str(tmp_path), "--jobs", "1"]) == 1
    err = capsys.readouterr().err
    assert "1 of 1 did not run (1 error)" in err
    summary = next((tmp_path / "bench" / "e").glob("*/summary.md")).read_text()
    assert "the suite expects timeout here: slow" in summary


@pytest.mark.parametrize("entry, match", [
    ("{status: timeout}", r"problems\[0\]\.expect\[0\]\.why: say why"),
    ("{status: timeout, why: ''}", r"problems\[0\]\.expect\[0\]\.why"),
    ("{status: late, why: x}", r"problems\[0\]\.expect\[0\]\.status: expected a status of "
                               r"timeout, error, crashed, failed, got 'late'"),
    ("{plan.solvr: sqp, status: timeout, why: x}",
     r"problems\[0\]\.expect\[0\]: 'plan.solvr' is not a grid key; did you mean 'plan.solver'"),
])
def test_expect_entries_are_checked_at_load(tmp_path, entry, match):
    suite = _suite(tmp_path, f"""\
        grid: {{plan.solver: [ipopt, sqp]}}
        problems:
          - file: MSD
            expect: [{entry}]
        """)
    with pytest.raises(ConfigError, match=match):
        load_suite(suite)


def test_many_excludes_cost_a_look_up_per_point_not_a_scan():
    import time

    from workbench.bench.suite import suite_from_dict
    raw = {"name": "q", "grid": {"plan.intervals": list(range(1, 1001))},
           "exclude": [{"plan.intervals": i} for i in range(500, 20_500)] +
                      [{"plan.intervals": 7.0}, {"plan.intervals": 9, "plan.solver": "sqp"}],
           "problems": [{"file": str(MSD)}]}
    t0 = time.perf_counter()
    s = suite_from_dict(raw)
    cases = s.cases()
    took = time.perf_counter() - t0
    got = [c["params"]["plan.intervals"] for c in cases]
    assert got == [i for i in range(1, 500) if i != 7]     # 7.0 drops 7; the two-key entry none
    assert took < 5.0, took                                 # a scan: ~30 s under load
