"""Problem files: every example loads; the spec's defaults; scalar-or-list broadcasting;
paths relative to the file; overrides; and errors that name the key path, the value and
what was expected."""
from __future__ import annotations

import copy
import shutil
from pathlib import Path

import numpy as np
import pytest

import workbench as wb
from workbench.errors import ConfigError, ExpressionError
from workbench.problem import (Problem, apply_overrides, load_problem, parse_set_args,
                               problem_from_dict, yaml_load)

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
ARM3 = PROBLEMS / "robots" / "arm3.urdf"
HAVE_URDF = (Path(wb.__file__).parent / "models" / "urdf.py").exists()
needs_urdf = pytest.mark.skipif(not HAVE_URDF, reason="workbench/models/urdf.py not written yet")

BASE = {"model": {"builtin": "two_link_planar"},
        "task": {"start": {"q": [0.0, 0.0]}, "goal": {"q": [1.0, 1.0]}, "duration": 2.0}}


def make(**sections) -> dict:
    """BASE with whole sections replaced (``task=...``) or merged (``task_goal={...}``)."""
    d = copy.deepcopy(BASE)
    for key, val in sections.items():
        node = d
        parts = key.split("__")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = val
    return d


# -- the examples -------------------------------------------------------------------------
EXAMPLES = sorted(PROBLEMS.glob("*.yaml"))


def test_there_are_examples():
    names = {p.stem for p in EXAMPLES}
    assert {"two_link_swingup", "cart_pole_swingup", "mass_spring_damper",
            "two_link_press", "arm3_min_time"} <= names


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_every_example_loads(path):
    raw = yaml_load(path.read_text())
    if "urdf" in raw["model"] and not HAVE_URDF:
        pytest.skip("needs the URDF reader (workbench/models/urdf.py)")
    prob = load_problem(path)
    assert isinstance(prob, Problem) and prob.name == path.stem and prob.path == path.resolve()
    model = prob.build_model()
    b = prob.bounds
    for arr in (b.q_lower, b.q_upper, b.dq_max, b.ddq_max, b.dddq_max):
        assert arr.shape == (model.nq,)
    assert b.tau_max.shape == (model.nu,)
    for st in (prob.task.start, prob.task.goal):
        for v in (st.q, st.dq):
            assert v is None or len(v) == model.nq
    assert model.limits is b
    assert prob.raw == raw


def test_example_numbers_arrive_as_written():
    p = load_problem(PROBLEMS / "two_link_swingup.yaml")
    assert p.task.goal.q == [1.5708, 0.0]
    np.testing.assert_array_equal(p.bounds.tau_max, [40.0, 40.0])
    np.testing.assert_array_equal(p.bounds.dq_max, [8.0, 8.0])
    assert p.retime.margin == 0.85 and p.retime.constraints == ["dq", "tau"]
    assert p.track.model_error.mass_scale == 1.1
    assert p.checks.max_defect == 1e-6
    press = load_problem(PROBLEMS / "two_link_press.yaml")
    assert press.task.contact.stiffness == 5.0e4 and isinstance(press.task.contact.stiffness, float)
    assert press.bounds.ee_force_max == 60.0
    cp = load_problem(PROBLEMS / "cart_pole_swingup.yaml")
    np.testing.assert_array_equal(cp.bounds.tau_max, [20.0])   # nu = 1: only the cart
    assert cp.track.controller == "tvlqr"


def test_yaml_1_2_floats():
    d = yaml_load("a: 5.0e4\nb: 1e-6\nc: 1.0e+3\nd: 3\ne: .inf\nf: '1e-6'")
    assert d == {"a": 5.0e4, "b": 1e-6, "c": 1e3, "d": 3, "e": float("inf"), "f": "1e-6"}
    assert isinstance(d["b"], float) and isinstance(d["d"], int)


@needs_urdf
def test_urdf_limits_come_from_the_urdf_and_limits_override_them():
    p = load_problem(PROBLEMS / "arm3_min_time.yaml")
    np.testing.assert_array_equal(p.bounds.q_lower, [-3.0, -2.0, -2.6])
    np.testing.assert_array_equal(p.bounds.q_upper, [3.0, 2.0, 2.6])
    np.testing.assert_array_equal(p.bounds.dq_max, [3.0, 2.5, 3.5])
    np.testing.assert_array_equal(p.bounds.tau_max, [60.0, 80.0, 40.0])
    q = load_problem(PROBLEMS / "arm3_min_time.yaml",
                     overrides={"limits.q.lower": "-1.5", "limits.tau.max": "[50, 50, 50]"})
    np.testing.assert_array_equal(q.bounds.q_lower, [-1.5, -1.5, -1.5])
    np.testing.assert_array_equal(q.bounds.q_upper, [3.0, 2.0, 2.6])   # untouched
    np.testing.assert_array_equal(q.bounds.tau_max, [50.0, 50.0, 50.0])


# -- defaults -------------------------------------------------------------------------------
def test_defaults_of_the_spec():
    p = problem_from_dict(BASE)
    assert (p.plan.method, p.plan.intervals, p.plan.solver) == ("hermite_simpson", 50, "ipopt")
    assert (p.plan.dynamics, p.plan.guess, p.plan.degree, p.plan.refine) == ("implicit", "linear", 3, None)
    assert p.plan.options == {}
    # a missing stage is skipped
    assert p.retime is None and p.track is None and p.checks is None and p.report is None
    assert p.limits is None
    assert p.bounds.q_lower.tolist() == [-np.inf, -np.inf]
    assert p.bounds.tau_max.tolist() == [np.inf, np.inf]
    assert p.bounds.ee_force_max == np.inf
    # no objective: least effort; a given objective's missing weights are 0
    ob = p.task.objective
    assert (ob.effort, ob.time, ob.energy, ob.smoothness) == (1.0, 0.0, 0.0, 0.0)
    ob = problem_from_dict(make(task__objective={"time": 1.0})).task.objective
    assert (ob.effort, ob.time, ob.energy, ob.smoothness) == (0.0, 1.0, 0.0, 0.0)
    assert p.task.waypoints == [] and p.task.obstacles == []
    assert p.task.ee_load is None and p.task.contact is None
    assert not p.task.free_time and p.task.T_guess == 2.0


def test_stage_defaults():
    p = problem_from_dict(make(retime={}, track={}, checks={}, report={}))
    r = p.retime
    assert (r.method, r.path, r.gridpoints, r.margin) == ("toppra", "plan", 400, 1.0)
    assert r.constraints == ["dq", "ddq", "tau"]
    assert p.track.trajectory == "retimed"          # the retimed one when there is one
    assert p.track.rate == 1000.0 and p.track.model_error.mass_scale == 1.0
    assert p.track.model_error.payload is None and p.track.noise.q == 0.0
    assert p.checks.max_tracking_error is None
    assert "joints" in p.report.plots and p.report.formats == ["png"]
    assert problem_from_dict(make(track={})).track.trajectory == "plan"


def test_free_duration_defaults():
    p = problem_from_dict(make(task__duration={"free": True, "min": 0.5, "max": 4.0}))
    assert p.task.free_time and p.task.T_guess == 2.25 and p.task.T_max == 4.0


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


# -- paths ------------------------------------------------------------------------------------
@needs_urdf
def test_paths_are_relative_to_the_problem_file(tmp_path, monkeypatch, problems_dir):
    (tmp_path / "robots").mkdir()
    shutil.copy(problems_dir / "robots" / "arm3.urdf", tmp_path / "robots" / "arm3.urdf")
    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / "old.npz").write_bytes(b"")
    prob = tmp_path / "p.yaml"
    prob.write_text("model: {urdf: robots/arm3.urdf, tip: tool0}\n"
                    "task: {duration: 1.0}\n"
                    "plan: {guess: runs/old.npz}\n")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    p = load_problem(prob)
    assert Path(p.model.urdf) == (tmp_path / "robots" / "arm3.urdf").resolve()
    assert Path(p.plan.guess) == (tmp_path / "runs" / "old.npz").resolve()
    assert p.build_model().nq == 3
    assert p.base_dir == tmp_path.resolve()
    assert p.raw["model"]["urdf"] == "robots/arm3.urdf"      # what the file said
    # a relative path given to load_problem works from the current folder
    monkeypatch.chdir(tmp_path)
    assert load_problem("p.yaml").build_model().nq == 3


def test_guess_keywords_are_not_paths():
    for g in ("linear", "toppra"):
        assert problem_from_dict(make(plan={"guess": g})).plan.guess == g


# -- overrides -------------------------------------------------------------------------------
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


# -- errors: path, value, what was expected ---------------------------------------------------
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


@needs_urdf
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


@needs_urdf
def test_unreadable_urdf(tmp_path):
    (tmp_path / "bad.urdf").write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(ConfigError, match=r"^model\.urdf: cannot read URDF"):
        problem_from_dict({"model": {"urdf": "bad.urdf", "tip": "a"}, "task": {"duration": 1}},
                          path=tmp_path / "p.yaml")


def test_file_errors(tmp_path):
    with pytest.raises(ConfigError, match="problem file not found: .*missing.yaml"):
        load_problem(tmp_path / "missing.yaml")
    (tmp_path / "empty.yaml").write_text("")
    with pytest.raises(ConfigError, match="the file is empty"):
        load_problem(tmp_path / "empty.yaml")
    (tmp_path / "bad.yaml").write_text("model: {builtin: [\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_problem(tmp_path / "bad.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="a problem file is a mapping of sections, got list"):
        load_problem(tmp_path / "list.yaml")
    (tmp_path / "typo.yaml").write_text("model: {builtin: pendulum}\ntask:\n  duration: 1.0\n"
                                        "  goal: {q: [1.0], dqq: [0.0]}\n")
    with pytest.raises(ConfigError, match=r"^task\.goal: unknown key 'dqq'"):
        load_problem(tmp_path / "typo.yaml")


def test_several_errors_are_all_reported():
    with pytest.raises(ConfigError) as err:
        problem_from_dict(make(plan={"intervals": 0, "methd": "x"}))
    assert len(err.value.errors) == 2
    text = str(err.value)
    assert "plan: unknown key 'methd'" in text and "plan.intervals:" in text


def test_errors_are_value_errors_and_expression_errors_are_config_errors():
    assert issubclass(ConfigError, ValueError) and issubclass(ExpressionError, ConfigError)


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


@needs_urdf
def test_build_model_resolves_a_relative_urdf_against_base_dir():
    m = wb.build_model({"urdf": "robots/arm3.urdf", "tip": "tool0"}, base_dir=PROBLEMS)
    assert m.nq == 3 and m.tip_dim == 3


# -- checks found in review ------------------------------------------------------------------
def _swingup_raw():
    from pathlib import Path
    import yaml
    return yaml.safe_load((Path(__file__).resolve().parents[1] / "problems" /
                           "two_link_swingup.yaml").read_text())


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


def test_guess_file_must_exist_and_override_paths_are_relative_to_cwd(tmp_path, monkeypatch):
    raw = _swingup_raw()
    with pytest.raises(ConfigError, match=r"plan.guess: expected 'linear', 'toppra' or the path"):
        problem_from_dict(raw, overrides={"plan.guess": "lineer"})
    f = tmp_path / "saved.npz"
    f.write_bytes(b"")
    monkeypatch.chdir(tmp_path)
    p = problem_from_dict(raw, path=tmp_path / "elsewhere" / "p.yaml",
                          overrides={"plan.guess": "saved.npz"})
    assert p.plan.guess == str(f)
