"""Hostile and broken input at load time (issue 16): bounded reading, the limits table,
--allow-large, and the docs that list every limit."""
from __future__ import annotations

import time
from pathlib import Path

import pytest

from workbench.cli import main
from workbench.errors import ConfigError
from workbench import limits
from workbench.problem import load_problem, problem_from_dict, yaml_load
from workbench.limits import ENV_ALLOW, LIMITS

ROOT = Path(__file__).resolve().parents[2]
PEND = ("model: {builtin: pendulum}\n"
        "task: {start: {q: [0.0], dq: [0.0]}, goal: {q: [3.14159], dq: [0.0]}, duration: 2.0}\n")


@pytest.fixture(autouse=True)
def _no_allow_large(monkeypatch):
    monkeypatch.setenv(ENV_ALLOW, "0")      # restored after each test, also after --allow-large
    for lim in LIMITS.values():
        monkeypatch.delenv(lim.env, raising=False)


def test_50_mb_file_is_refused_before_reading(tmp_path, capsys):
    p = tmp_path / "big.yaml"
    with open(p, "w") as fh:
        fh.write(PEND + "junk:\n")
        line = "  - " + "x" * 60 + "\n"
        fh.write(line * (50_000_000 // len(line)))
    t = time.perf_counter()
    assert main(["validate", str(p)]) == 2
    assert time.perf_counter() - t < 2.0
    err = capsys.readouterr().err
    assert "over the limit 1,000,000" in err and "--allow-large" in err


def _bomb(depth=7, width=10) -> str:
    lines = ["      - &l0 [" + ",".join(["0.0"] * width) + "]"]
    lines += [f"      - &l{k} [" + ",".join([f"*l{k - 1}"] * width) + "]"
              for k in range(1, depth)]
    return ("model: {builtin: pendulum}\ntask:\n  duration: 2.0\n  start:\n    q:\n"
            + "\n".join(lines) + "\n")


def test_alias_bomb_is_refused_in_under_two_seconds(tmp_path, capsys):
    p = tmp_path / "bomb.yaml"
    p.write_text(_bomb())                         # 10**7 leaves once expanded
    t = time.perf_counter()
    assert main(["validate", str(p)]) == 2
    assert time.perf_counter() - t < 2.0
    err = capsys.readouterr().err
    assert "task.start.q" in err and "alias bomb" in err


def test_shared_aliases_within_the_bound_are_fine():
    data = yaml_load("a: &a [1, 2, 3]\nb: *a\nc: {x: &s 1.0e3, y: *s}")
    assert data == {"a": [1, 2, 3], "b": [1, 2, 3], "c": {"x": 1000.0, "y": 1000.0}}


def test_duplicate_keys_name_both_lines():
    with pytest.raises(ConfigError, match=r"^plan: duplicate key 'method' \(lines 2 and 3\)"):
        yaml_load("plan:\n  method: radau\n  method: trapezoidal\n")
    with pytest.raises(ConfigError, match=r"a\.b: duplicate key 'c' \(line 1, columns 9 and 15"):
        yaml_load("a: {b: {c: 1, c: 2}}")


def test_set_values_are_read_with_the_same_bounds():
    with pytest.raises(ConfigError, match="duplicate key 'x'"):
        load_problem(ROOT / "problems" / "mass_spring_damper.yaml",
                     {"plan.options": "{x: 1, x: 2}"})


def _prob(**sections):
    raw = yaml_load(PEND)
    raw.update(sections)
    return problem_from_dict(raw, resolve=False)


@pytest.mark.parametrize("sections, pattern", [
    ({"plan": {"intervals": 100000}}, r"plan\.intervals: .*100,000 is over the limit 5,000 "
                                      r"\(about 3\.5 GB"),
    ({"plan": {"refine": {"tol": 0}}}, r"plan\.refine\.tol: tol must be > 0"),
    ({"plan": {"refine": {"tol": -1e-6}}}, r"plan\.refine\.tol: tol must be > 0"),
    ({"plan": {"refine": {"tol": 1e-300}}}, r"plan\.refine\.tol: .* under the limit 1e-12"),
    ({"plan": {"intervals": 300, "refine": {"max_intervals": 200}}},
     r"plan\.refine\.max_intervals: plan\.intervals = 300 is more"),
    ({"retime": {"gridpoints": 50000}}, r"retime\.gridpoints: .* over the limit 10,000"),
    ({"track": {"rate": 1e9}}, r"track\.rate: .*1e\+09 Hz x \(?2 .* over the limit 1,000,000 "
                               r"\(about .* [GT]B"),
    ({"track": {"rate": 1e-6}}, r"track\.rate: 1e-06 Hz gives .* at least 10"),
    ({"track": {"seed": -3}}, r"track\.seed: "),
    ({"track": {"controller": "pd", "gains": {"kd": [1, -2]}}},
     r"track\.gains\.kd: gains must be >= 0 .* at index 1"),
    ({"track": {"gains": {"kp": 0}}}, r"track: gains\.kp must be > 0 for computed_torque"),
])
def test_bounds_at_load(sections, pattern):
    with pytest.raises(ConfigError, match=pattern):
        _prob(**sections)


def test_free_time_tracking_counts_the_longest_and_the_shortest_motion():
    with pytest.raises(ConfigError, match=r"1e\+06( \+ [0-9.]+\))? s"):
        _prob(task={"duration": {"free": True, "min": 1, "max": 1e6}}, track={"rate": 1000})
    with pytest.raises(ConfigError, match="at least 10"):
        _prob(task={"duration": {"free": True, "min": 0.01, "max": 2}}, track={"rate": 100})


def test_allow_large_and_a_single_setting_lift_a_limit(monkeypatch):
    with pytest.raises(ConfigError):
        _prob(plan={"intervals": 6000})
    monkeypatch.setenv("WORKBENCH_LIMIT_PLAN_INTERVALS", "7000")
    assert _prob(plan={"intervals": 6000}).plan.intervals == 6000
    monkeypatch.delenv("WORKBENCH_LIMIT_PLAN_INTERVALS")
    limits.set_allow_large()
    assert _prob(plan={"intervals": 200000}).plan.intervals == 200000
    # what is never allowed stays refused
    with pytest.raises(ConfigError, match="tol must be > 0"):
        _prob(plan={"refine": {"tol": 0}})
    with pytest.raises(ConfigError, match="at least 10"):
        _prob(track={"rate": 1e-6})


def test_cli_allow_large_flag(tmp_path, capsys):
    p = tmp_path / "p.yaml"
    p.write_text(PEND + "plan: {intervals: 6000}\n")
    assert main(["validate", str(p)]) == 2
    assert "--allow-large" in capsys.readouterr().err
    assert main(["validate", str(p), "--allow-large"]) == 0


def test_sweep_grid_size_is_capped():
    from workbench.bench.sweep import parse_grid
    t = time.perf_counter()
    with pytest.raises(ConfigError, match=r"--grid: task\.duration: a linspace of count = "
                                          r"1,000,000 is over the limit 1,000"):
        parse_grid(["task.duration=1:2:1000000"])
    with pytest.raises(ConfigError, match=r"points of the sweep \(a: 40 x b: 40\) = 1,600"):
        parse_grid(["a=0:1:40", "b=0:1:40"])
    assert time.perf_counter() - t < 1.0
    assert len(parse_grid(["a=0:1:30", "b=0:1:30"])) == 2


def test_suite_grid_size_is_capped(tmp_path):
    from workbench.bench.suite import load_suite
    (tmp_path / "p.yaml").write_text(PEND)
    s = tmp_path / "s.yaml"
    s.write_text("problems: [p.yaml]\ngrid: {a: [" + ",".join(map(str, range(50))) + "], "
                 "b: [" + ",".join(map(str, range(50))) + "]}\n")
    with pytest.raises(ConfigError, match=r"grid: cases of the suite .* = 2,500 is over"):
        load_suite(s)
    s.write_text("description: &d [" + ",".join(["x"] * 10) + "]\n"
                 + "".join(f"d{k}: &d{k} [" + ",".join([f"*{'d' if k == 0 else f'd{k - 1}'}"] * 10)
                           + "]\n" for k in range(6)) + "problems: [p.yaml]\n")
    t = time.perf_counter()
    with pytest.raises(ConfigError, match="alias bomb"):
        load_suite(s)
    assert time.perf_counter() - t < 2.0


def test_every_limit_is_documented():
    text = (ROOT / "docs" / "limits.md").read_text()
    for key, lim in LIMITS.items():
        assert f"`{key}`" in text, key
        assert lim.env in text, lim.env
    assert "--allow-large" in text and ENV_ALLOW in text
