"""Loading a problem file: every example loads, its numbers arrive as written, paths are
relative to the file, and a missing, empty or broken file is refused."""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from workbench.errors import ConfigError
from workbench.problem import Problem, load_problem, problem_from_dict, yaml_load

PROBLEMS = Path(__file__).resolve().parents[2] / "problems"


def _swingup_raw():
    return yaml.safe_load((PROBLEMS / "two_link_swingup.yaml").read_text())


# -- the examples -------------------------------------------------------------------------
EXAMPLES = sorted(PROBLEMS.glob("*.yaml"))


def test_there_are_examples():
    names = {p.stem for p in EXAMPLES}
    assert {"two_link_swingup", "cart_pole_swingup", "mass_spring_damper",
            "two_link_press", "arm3_min_time"} <= names


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_every_example_loads(path):
    raw = yaml_load(path.read_text())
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


# -- paths ------------------------------------------------------------------------------------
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


# -- file errors --------------------------------------------------------------------------------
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
