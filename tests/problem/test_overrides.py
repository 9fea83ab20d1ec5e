"""``--set`` overrides: values read as YAML (1.2 numbers), missing sections created, errors
named, the input left alone."""
from __future__ import annotations

import copy
from pathlib import Path

import pytest

import workbench as wb
from workbench.errors import ConfigError
from workbench.problem import (apply_overrides, load_problem, parse_set_args, problem_from_dict,
                               yaml_load)

PROBLEMS = Path(__file__).resolve().parents[2] / "problems"

BASE = {"model": {"builtin": "two_link_planar"},
        "task": {"start": {"q": [0.0, 0.0]}, "goal": {"q": [1.0, 1.0]}, "duration": 2.0}}


def test_yaml_1_2_floats():
    d = yaml_load("a: 5.0e4\nb: 1e-6\nc: 1.0e+3\nd: 3\ne: .inf\nf: '1e-6'")
    assert d == {"a": 5.0e4, "b": 1e-6, "c": 1e3, "d": 3, "e": float("inf"), "f": "1e-6"}
    assert isinstance(d["b"], float) and isinstance(d["d"], int)


def test_overrides_are_read_as_yaml():
    p = load_problem(PROBLEMS / "two_link_swingup.yaml", overrides={"plan.intervals": "200"})
    assert p.plan.intervals == 200 and isinstance(p.plan.intervals, int)
    assert p.raw["plan"]["intervals"] == 200
    p = wb.load_problem(PROBLEMS / "two_link_swingup.yaml",
                        overrides={"plan.intervals": 120, "plan.method": "trapezoidal",
                                   "task.goal.q": "[1.0, 0.5]", "retime.margin": "0.5",
                                   "checks.max_defect": "1e-7", "report.animation": "false"})
    assert (p.plan.intervals, p.plan.method) == (120, "trapezoidal")
    assert p.task.goal.q == [1.0, 0.5] and p.retime.margin == 0.5
    assert p.checks.max_defect == 1e-7 and p.report.animation is False


def test_override_creates_a_missing_section():
    p = problem_from_dict(BASE, overrides={"retime.margin": "0.85"})
    assert p.retime is not None and p.retime.margin == 0.85


def test_override_errors():
    with pytest.raises(ConfigError, match=r"plan: unknown key 'intervalz'"):
        problem_from_dict(BASE, overrides={"plan.intervalz": "3"})
    with pytest.raises(ConfigError, match=r"plan\.intervals: .*integer.*'many'"):
        problem_from_dict(BASE, overrides={"plan.intervals": "many"})
    with pytest.raises(ConfigError, match=r"--set: cannot set 'task.duration.free': "
                                          r"'task.duration' is not a mapping"):
        problem_from_dict(BASE, overrides={"task.duration.free": "true"})
    with pytest.raises(ConfigError, match="empty override key"):
        apply_overrides(BASE, {"": "1"})


def test_parse_set_args():
    assert parse_set_args(["plan.intervals=200", "a.b = x=y"]) == {"plan.intervals": "200",
                                                                    "a.b": "x=y"}
    with pytest.raises(ConfigError, match=r"--set: expected key=value, got 'plan.intervals'"):
        parse_set_args(["plan.intervals"])


def test_overrides_do_not_touch_the_input():
    raw = copy.deepcopy(BASE)
    problem_from_dict(raw, overrides={"plan.intervals": "10", "task.goal.q": "[0.5, 0.5]"})
    assert raw == BASE
