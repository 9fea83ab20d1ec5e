"""Errors name the key path, the value and what was expected; several are all reported."""
from __future__ import annotations

import shutil

import pytest

from workbench.errors import ConfigError, ExpressionError
from workbench.problem import problem_from_dict


from support import make  # noqa: E402


ERRORS = {
    "unknown key": (make(task__goal={"q": [1, 1], "dqq": [0, 0]}),
                    r"^task\.goal: unknown key 'dqq'"),
    "unknown top-level key": (make(planner={}), r"^\(top level\): unknown key 'planner'"),
    "unknown key deep": (make(track={"gains": {"kp": 1, "ki": 2}}),
                         r"^track\.gains: unknown key 'ki'"),
    "unknown key in a list item": (make(task__waypoints=[{"t": 1, "q": 0, "dq": 0}]),
                                   r"^task\.waypoints\[0\]: unknown key 'dq'"),
    "wrong type int": (make(plan={"intervals": "many"}),
                       r"^plan\.intervals: .*valid integer.*'many'"),
    "bool is no integer": (make(plan={"intervals": True}),
                           r"^plan\.intervals: expected an integer, got True"),
    "fractional integer": (make(plan={"intervals": 50.5}), r"^plan\.intervals: .*integer.*50\.5"),
    "wrong type number": (make(task__duration="long"),
                          r"^task\.duration: expected a number .*got 'long'"),
    "wrong type list item": (make(task__start={"q": [0, "a"]}),
                             r"^task\.start\.q: expected a number, got 'a'"),
    "wrong type section": (make(limits=[1, 2]), r"^limits: .*valid dictionary.*\[1, 2\]"),
    "wrong enum": (make(plan={"method": "euler"}),
                   r"^plan\.method: .*'trapezoidal'.*'hermite_simpson'.*\(got 'euler'\)"),
    "infinite duration": (make(task__duration=float("inf")), r"^task\.duration: .*got inf"),
    "infinite start": (make(task__start={"q": [float("inf"), 0]}),
                       r"^task\.start\.q: expected a finite number, got inf"),
    "NaN": (make(limits={"tau": {"max": float("nan")}}), r"^limits\.tau\.max: .*NaN"),
    "negative duration": (make(task__duration=-1.0), r"^task\.duration: duration must be > 0, got -1"),
    "missing section": ({"model": {"builtin": "pendulum"}},
                        r"^\(top level\): missing required key 'task'"),
    "missing key": (make(task={"start": {"q": [0, 0]}}),
                    r"^task: missing required key 'duration'"),
    "start list too long": (make(task__start={"q": [0, 0, 0]}),
                            r"^task\.start\.q: expected 2 values \(one per joint, nq = 2\), got 3"),
    "goal dq too short": (make(task__goal={"dq": [0]}),
                          r"^task\.goal\.dq: expected 2 values \(one per joint, nq = 2\), got 1"),
    "limits list wrong length": (make(limits={"q": {"lower": [-1, -1, -1]}}),
                                 r"^limits\.q\.lower: expected 2 values .*nq = 2.*got 3"),
    "tau list is per actuator": ({"model": {"builtin": "cart_pole"},
                                  "limits": {"tau": {"max": [20, 20]}}, "task": {"duration": 1}},
                                 r"^limits\.tau\.max: expected 1 values \(one per actuator, nu = 1\), got 2"),
    "gains wrong length": (make(track={"gains": {"kp": [1, 2, 3]}}),
                           r"^track\.gains\.kp: expected 2 values"),
    "lower > upper": (make(limits={"q": {"lower": [-1, 2], "upper": [1, 1]}}),
                      r"^limits\.q: lower > upper for joint 1 \(theta2\): 2\.0 > 1\.0"),
    "start outside the limits": (make(limits={"q": {"lower": 0.5, "upper": 3}}),
                                 r"^task\.start\.q: q\[0\] = 0\.0 \(theta1\) is outside the limits \[0\.5, 3\.0\]"),
    "goal outside the limits": (make(limits={"q": {"lower": -1, "upper": [2, 0.5]}}),
                                r"^task\.goal\.q: q\[1\] = 1\.0 \(theta2\) is outside the limits \[-1\.0, 0\.5\]"),
    "goal faster than the limit": (make(limits={"dq": {"max": 1}}, task__goal={"dq": [0, 2]}),
                                   r"^task\.goal\.dq: dq\[1\] = 2\.0 exceeds the limit 1\.0"),
    "non-positive max": (make(limits={"dq": {"max": [1, 0]}}),
                         r"^limits\.dq\.max: max must be > 0, got 0\.0 at index 1"),
    "waypoint after the end": (make(task__waypoints=[{"t": 3.0, "q": 0}]),
                               r"^task\.waypoints\[0\]\.t: t = 3\.0 is outside \[0, 2\.0\]"),
    "waypoint ee wrong size": (make(task__waypoints=[{"t": 1.0, "ee": [1, 2, 3]}]),
                               r"^task\.waypoints\[0\]\.ee: expected 2 coordinates"),
    "unknown builtin": (make(model={"builtin": "three_link"}),
                        r"^model\.builtin: unknown builtin 'three_link'; known: .*two_link_planar"),
    "unknown builtin param": (make(model={"builtin": "two_link_planar", "params": {"m3": 1}}),
                              r"^model\.params: unknown parameter\(s\) \['m3'\] .*known: .*'m1'"),
    "bad builtin param": (make(model={"builtin": "two_link_planar", "params": {"m1": "heavy"}}),
                          r"^model\.params\.m1: expected a number, got 'heavy'"),
    "two model forms": (make(model={"builtin": "pendulum", "urdf": "x.urdf"}),
                        r"^model: exactly one of 'builtin', 'urdf', 'lagrangian' .*builtin, urdf"),
    "no model form": (make(model={}), r"^model: exactly one of .*got none"),
    "missing URDF": (make(model={"urdf": "robots/nope.urdf", "tip": "tool0"}),
                     r"^model\.urdf: URDF file not found: 'robots/nope\.urdf'"),
    "bad expression": (make(model={"lagrangian": {"coordinates": ["x"], "kinetic": "0.5*dx^2",
                                                  "potential": "__import__('os')"}},
                            task={"duration": 1.0}),
                       r"""^model\.lagrangian\.potential: .*"__import__\('os'\)\""""),
    "unknown name in expression": (make(model={"lagrangian": {"coordinates": ["x"], "kinetic": "0.5*m*dy^2",
                                                              "params": {"m": 1.0}}},
                                        task={"duration": 1.0}),
                                   r"^model\.lagrangian\.kinetic: unknown name 'dy' .*'dy'"),
    "lagrangian without kinetic": (make(model={"lagrangian": {"coordinates": ["x"]}}),
                                   r"^model\.lagrangian: missing required key 'kinetic'"),
    "underactuated with pd": ({"model": {"builtin": "cart_pole"}, "task": {"duration": 1.0},
                               "track": {"controller": "pd"}},
                              r"^track\.controller: controller 'pd' needs every joint driven"),
    "retimed without retime": (make(track={"trajectory": "retimed"}),
                               r"^track\.trajectory: 'retimed' needs a retime: section"),
    "margin out of range": (make(retime={"margin": 1.5}), r"^retime: margin must be in \(0, 1\], got 1\.5"),
    "ee force without a tool": ({"model": {"lagrangian": {"coordinates": ["x"], "kinetic": "dx^2"}},
                                 "limits": {"ee_force": {"max": 10}}, "task": {"duration": 1.0}},
                                r"^limits\.ee_force needs an end-effector"),
    "free duration order": (make(task__duration={"free": True, "min": 3, "max": 1}),
                            r"^task\.duration: min 3\.0 > max 1\.0"),
}


@pytest.mark.parametrize("case", list(ERRORS))
def test_error_messages(case):
    raw, pattern = ERRORS[case]
    with pytest.raises(ConfigError, match=pattern):
        problem_from_dict(raw)


@pytest.mark.parametrize("model, pattern", [
    ({"tip": "tool9"}, r"^model\.tip: unknown tip frame 'tool9' .*tool0"),
    ({}, r"^model\.tip: a URDF model needs 'tip'"),
    ({"tip": "tool0", "base": "nowhere"}, r"^model\.base: unknown base link 'nowhere'"),
    ({"tip": "tool0", "lock": {"wrist": 0.0}}, r"^model\.lock: .*unknown joint 'wrist'"),
    ({"tip": "tool0", "gravity": [0, -9.81]}, r"^model: gravity needs 3 numbers, got 2"),
    ({"tip": "tool0", "params": {"m": 1}}, r"^model: 'params' goes with 'builtin'"),
])
def test_urdf_errors(tmp_path, model, pattern, problems_dir):
    shutil.copy(problems_dir / "robots" / "arm3.urdf", tmp_path / "arm3.urdf")
    path = tmp_path / "p.yaml"
    path.write_text("task: {duration: 1.0}\n")
    raw = {"model": {"urdf": "arm3.urdf", **model}, "task": {"duration": 1.0}}
    with pytest.raises(ConfigError, match=pattern):
        problem_from_dict(raw, path=path)


def test_unreadable_urdf(tmp_path):
    (tmp_path / "bad.urdf").write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(ConfigError, match=r"^model\.urdf: cannot read URDF"):
        problem_from_dict({"model": {"urdf": "bad.urdf", "tip": "a"}, "task": {"duration": 1}},
                          path=tmp_path / "p.yaml")


def test_several_errors_are_all_reported():
    with pytest.raises(ConfigError) as err:
        problem_from_dict(make(plan={"intervals": 0, "methd": "x"}))
    assert len(err.value.errors) == 2
    text = str(err.value)
    assert "plan: unknown key 'methd'" in text and "plan.intervals:" in text


def test_errors_are_value_errors_and_expression_errors_are_config_errors():
    assert issubclass(ConfigError, ValueError) and issubclass(ExpressionError, ConfigError)
