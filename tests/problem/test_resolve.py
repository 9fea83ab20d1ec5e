"""Resolution against the model: scalars broadcast to every joint (or actuator), the model
is built once and carries the resolved limits, and the checks that need the model."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

import workbench as wb
from workbench.errors import ConfigError
from workbench.problem import problem_from_dict

PROBLEMS = Path(__file__).resolve().parents[2] / "problems"

from support import BASE, make  # noqa: E402


def _swingup_raw():
    return yaml.safe_load((PROBLEMS / "two_link_swingup.yaml").read_text())


# -- broadcasting ----------------------------------------------------------------------------
def test_a_scalar_means_the_same_for_every_joint():
    p = problem_from_dict(make(
        limits={"q": {"lower": -3, "upper": 3.0}, "dq": {"max": 5}, "ddq": {"max": 20},
                "dddq": {"max": 400}, "tau": {"max": 10}},
        task__start={"q": 0.5, "dq": 0}, track={"gains": {"kp": 100, "kd": [10, 20]}}))
    b = p.bounds
    assert b.q_lower.tolist() == [-3.0, -3.0] and b.q_upper.tolist() == [3.0, 3.0]
    assert b.dq_max.tolist() == [5.0, 5.0] and b.ddq_max.tolist() == [20.0, 20.0]
    assert b.dddq_max.tolist() == [400.0, 400.0] and b.tau_max.tolist() == [10.0, 10.0]
    assert p.task.start.q == [0.5, 0.5] and p.task.start.dq == [0.0, 0.0]
    assert p.track.gains.kp == [100.0, 100.0] and p.track.gains.kd == [10.0, 20.0]


def test_tau_broadcasts_to_the_actuators():
    p = problem_from_dict({"model": {"builtin": "acrobot"}, "limits": {"tau": {"max": 5}},
                           "task": {"duration": 1.0}})
    assert p.bounds.tau_max.tolist() == [5.0]


def test_waypoint_q_broadcasts():
    p = problem_from_dict(make(task__waypoints=[{"t": 1.0, "q": 0.2}]))
    assert p.task.waypoints[0].q == [0.2, 0.2]


# -- the resolved model ----------------------------------------------------------------------
def test_build_model_is_cached_and_carries_the_limits():
    p = problem_from_dict(make(limits={"tau": {"max": 7}}))
    m = p.build_model()
    assert m is p.build_model()
    assert m.limits.tau_max.tolist() == [7.0, 7.0]
    q = problem_from_dict(BASE)
    # the same model spec shares the compiled Functions; limits stay per problem
    assert q.build_model().M is m.M
    assert q.build_model().limits.tau_max.tolist() == [np.inf, np.inf]


def test_build_model_rejects_unknown_keys_in_a_dict():
    with pytest.raises(ConfigError, match=r"^model: unknown key 'parms'"):
        wb.build_model({"builtin": "pendulum", "parms": {"m": 2}})
    with pytest.raises(ConfigError, match=r"^model\.lagrangian: unknown key 'kinetc'"):
        wb.build_model({"lagrangian": {"coordinates": ["x"], "kinetic": "dx^2", "kinetc": "1"}})


def test_build_model_lagrangian_potential_defaults_to_zero():
    m = wb.build_model({"lagrangian": {"coordinates": ["x"], "kinetic": "0.5*dx^2"}})
    assert float(m.g([3.0])) == 0.0


def test_build_model_resolves_a_relative_urdf_against_base_dir():
    m = wb.build_model({"urdf": "robots/arm3.urdf", "tip": "tool0"}, base_dir=PROBLEMS)
    assert m.nq == 3 and m.tip_dim == 3


# -- checks found in review ------------------------------------------------------------------
def test_checks_that_judge_tracking_need_a_track_section():
    raw = _swingup_raw()
    raw.pop("track")
    with pytest.raises(ConfigError, match=r"checks: max_tracking_error, max_tau_ratio judge a tracking run"):
        problem_from_dict(raw)


def test_jerk_constraint_needs_a_jerk_limit():
    raw = _swingup_raw()
    raw["retime"] = {"method": "ocp", "constraints": ["dq", "tau", "dddq"]}
    with pytest.raises(ConfigError, match=r"retime.constraints: constraint 'dddq' has no finite limit"):
        problem_from_dict(raw)
