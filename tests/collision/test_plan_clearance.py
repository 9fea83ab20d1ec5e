"""Whole-arm clearance in the plan (issue 17): the links' rows keep a planar arm out of a box
its tool-only plan sweeps through; the exact check fails a plan whose capsules clear but
whose true geometry does not; bad collision input names its key."""
from __future__ import annotations

import copy

import numpy as np
import pytest

from workbench.errors import ConfigError
from workbench.plan import plan
from workbench.plan.clearance import dense_clearance
from workbench.plan.ocp import OCP
from workbench.problem import problem_from_dict

from support import BOX_BLOCK as BOX, BOX_ARM as RAW


def _raw(**model):
    d = copy.deepcopy(RAW)
    d["model"]["collision"].update(model)
    return d


@pytest.fixture(scope="module")
def with_links():
    p = problem_from_dict(_raw())
    return p, plan(p)


def test_link_rows_keep_the_arm_out_of_a_box_the_tool_only_plan_sweeps_through(with_links):
    p, r = with_links
    assert r.success, r.violations
    pc = OCP(p, p.build_model()).plan_collision
    # the plan's own geometry on the dense samples, and coal's on the same samples
    _, d, _ = dense_clearance(r, pc)
    assert d.min() >= 0.02 - 2e-4
    ex = r.stats["exact_clearance"]
    assert ex["distance"] >= 0.02 - 2e-4 and ex["pair"].endswith("block")
    # the same task without the links' geometry keeps only the tool out: a link goes through
    raw = copy.deepcopy(RAW)
    raw["model"].pop("collision")
    r0 = plan(problem_from_dict(raw))
    assert r0.success
    _, d0, _ = dense_clearance(r0, pc)
    assert d0.min() < -0.05


def test_a_capsule_smaller_than_the_true_geometry_fails_the_exact_check(with_links):
    """The plan keeps thin capsules clear; coal, on the links' real (here: the thicker
    capsules of model.collision.radius), finds them too close: the plan is not a success."""
    from workbench.collision.verify import verify_plan

    p, r = with_links
    thick = problem_from_dict(_raw(radius=0.3))
    col = thick.collision()
    r2 = copy.copy(r)
    r2.stats, r2.violations = dict(r.stats), list(r.violations)
    c = verify_plan(r2, col, thick.build_model())
    assert c is not None and c.minimum.d_min < col.margin
    assert not r2.success and r2.status == "Clearance_Not_Held"
    assert "block" in r2.violations[-1]


def test_start_inside_an_obstacle_is_refused_naming_the_key():
    raw = _raw()
    raw["task"]["obstacles"] = [{"name": "post", "circle": {"center": [0.5, 0.0], "radius": 0.1}}]
    with pytest.raises(ConfigError, match=r"task.start.q.*link1.*post"):
        plan(problem_from_dict(raw))


@pytest.mark.parametrize("patch, key", [
    ({"links": {"link9": {"capsule": {"radius": 0.1}}}}, "model.collision.links"),
    ({"ignore": [["link1"]]}, "model.collision.ignore"),
    ({"min_distance": -0.1}, "model.collision.min_distance"),
])
def test_bad_collision_input_names_its_key(patch, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        problem_from_dict(_raw(**patch))


@pytest.mark.parametrize("ob, key", [
    ({"box": {"center": [1.0, 0.9, 0.0], "size": [0.3, 0.3]}}, "task.obstacles"),
    ({"box": {"center": [1.0, 0.9], "size": [0.3, -0.3]}}, "task.obstacles"),
    ({"cylinder": {"center": [1.0, 0.9], "axis": [0, 1], "radius": 0.1, "length": 1}},
     "task.obstacles"),
    ({"half_space": {"point": [0.0, 0.0], "normal": [0.0, 0.0]}}, "task.obstacles"),
    ({"box": {"center": [1.0, 0.9], "size": [0.3, 0.3]}, "sphere": {"center": [0, 0, 0],
                                                                  "radius": 1}}, "task.obstacles"),
])
def test_bad_obstacles_name_their_key(ob, key):
    raw = copy.deepcopy(RAW)
    raw["task"]["obstacles"] = [ob]
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        problem_from_dict(raw)


def test_obstacle_shapes_of_every_kind():
    raw = copy.deepcopy(RAW)
    raw["model"] = {"builtin": "two_link_planar"}
    raw["task"]["obstacles"] = [
        {"circle": {"center": [1.5, 1.5], "radius": 0.1}},
        {"box": {"center": [1.5, -1.5], "size": [0.2, 0.4], "angle": 0.3}},
        {"capsule": {"a": [-1.5, 1.0], "b": [-1.5, 1.5], "radius": 0.05}},
        {"half_space": {"point": [0.0, -1.9], "normal": [0.0, 1.0]}, "name": "floor"}]
    p = problem_from_dict(raw)
    shapes = p.task.obstacle_shapes()
    assert [s.kind for s in shapes] == ["sphere", "box", "capsule", "halfspace"]
    assert shapes[3].name == "floor" and shapes[0].name == "obstacle 1"
    assert np.allclose(shapes[1].half[:2], [0.1, 0.2])
    # a builtin model without model.collision keeps only its tool point out (as before)
    assert p.collision().links is None


def test_the_run_checks_the_links_true_clearance_and_draws_it(tmp_path):
    """Plan, retime, track: min_clearance (checked by default at model.collision.min_distance:
    the problem has link geometry) measures every trajectory with coal; the report shows the
    closest pairs over time."""
    import workbench as wb

    raw = copy.deepcopy(RAW)
    raw["retime"] = {"path": "plan", "constraints": ["tau"], "margin": 0.85}
    raw["track"] = {"trajectory": "retimed", "controller": "computed_torque", "rate": 1000,
                    "gains": {"kp": 400.0, "kd": 40.0}}
    raw["report"] = {"plots": ["ee_path"]}
    r = wb.run(problem_from_dict(raw, name="box"), out=tmp_path)
    c = r.checks["min_clearance"]
    assert c["limit"] == 0.02 and c["passed"], c
    assert "block" in c["where"] and "plan" in c["detail"] and "tracked" in c["detail"]
    run_dir = next(d for d in (tmp_path / "box").iterdir() if d.is_dir())
    assert (run_dir / "plots" / "clearance.png").stat().st_size > 1000


def test_a_stagewise_solver_refuses_clearance_rows_naming_the_key():
    raw = copy.deepcopy(RAW)
    raw["plan"]["solver"] = "fatrop"
    with pytest.raises(ConfigError, match=r"plan\.solver.*clearance"):
        plan(problem_from_dict(raw))


def test_a_problem_with_collision_geometry_copies_and_pickles():
    """The starts' worker processes get a pickled copy: the built geometry stays behind and
    is rebuilt there."""
    import pickle

    from workbench.plan.multistart import _portable

    p = problem_from_dict(_raw())
    assert p.collision().links is not None
    cp = pickle.loads(pickle.dumps(_portable(p)))
    assert cp.collision().links is not None and cp.collision() is not p.collision()


def _loose_capsule_problem(off):
    """The test arm's base box (0.2 x 0.16 x 0.1) and a ball ``off`` m from its long side:
    the capsule that encloses the box reaches 1.43 cm further out there."""
    from pathlib import Path
    data = Path(__file__).resolve().parents[1] / "data" / "collision"
    a, b = np.array([0.08801116, 0.244008, 0.03]), np.array([0.21233292, 0.08734292, 0.03])
    u = (b - a) / np.linalg.norm(b - a)
    centre = (a + b) / 2 + np.array([-u[1], u[0], 0.0]) * (0.08 + 0.02 + off)
    return problem_from_dict({
        "model": {"urdf": str(data / "arm.urdf"), "tip": "tcp", "base": "mount",
                  "collision": {"package_dirs": [str(data / "pkgs")], "min_distance": 0.01}},
        "task": {"start": {"q": [0.3, 0.4, 0.3, 0.0, 0.0], "dq": 0.0},
                 "goal": {"q": [-0.3, 0.6, 0.2, 0.2, 0.0], "dq": 0.0}, "duration": 2.0,
                 "obstacles": [{"name": "ball", "sphere": {"center": centre.tolist(),
                                                           "radius": 0.02}}]},
        "plan": {"method": "hermite_simpson", "intervals": 6}})


@pytest.mark.parametrize("off", [0.015, 0.005])
def test_the_base_near_an_obstacle_is_a_fixed_pair_not_planned_nor_refused(off):
    """The base box (rigid to the base: the same distance at every q) 15 mm or 5 mm from
    the ball (its enclosing capsule 0.7 mm / inside the margin): nothing the plan does
    changes it, so the pair gets no rows and no start check (it was refused at 5 mm),
    recorded in Collision.fixed_pairs with a note."""
    p = _loose_capsule_problem(off)
    pc = OCP(p, p.build_model()).plan_collision
    assert not any(pr.label == "base_link – ball" for pr in pc.pairs)
    assert [(r["a"], r["b"]) for r in p.collision().fixed_pairs] == [("base_link", "ball")]
    assert any(n.startswith("base_link is fixed to the base") for n in pc.notes)


def test_a_later_start_is_stopped_at_its_iteration_budget(monkeypatch):
    """With the links' clearance, the second start of plan.starts stops after
    BUDGET_FACTOR x the first's iterations + BUDGET_EXTRA (here 0 x + 3): recorded as such,
    and the plan is the first start's."""
    from workbench.plan import multistart, seed
    monkeypatch.setattr(multistart, "BUDGET_FACTOR", 0)
    monkeypatch.setattr(multistart, "BUDGET_EXTRA", 3)
    monkeypatch.setattr(seed, "line_collides", lambda ocp: False)   # the two default starts
    raw = _raw()
    raw["plan"]["intervals"] = 10
    r = plan(problem_from_dict(raw))
    assert r.success, r.violations
    first, second = r.starts
    assert first["success"] and first["iterations"] > 3
    assert second["status"] == "Iteration_Budget_Exceeded" and second["iterations"] <= 4
    assert r.best_start == first["start"]


def test_when_both_default_starts_fail_the_next_starts_are_tried(monkeypatch):
    """plan.starts: auto with the links' clearance: linear and rest failing (forced here),
    the family's next start (coarse) is solved and wins; the records say why it ran."""
    from workbench.plan import multistart
    real = multistart._solve_one

    def failing(solver, problem, name, user_guess, seed, max_iter=None):
        rec, p = real(solver, problem, name, user_guess, seed, max_iter)
        if name in ("linear", "rest"):
            rec.update(success=False, status="Forced_Failure")
            return rec, None
        return rec, p

    monkeypatch.setattr(multistart, "_solve_one", failing)
    from workbench.plan import seed
    monkeypatch.setattr(seed, "line_collides", lambda ocp: False)   # no seed start here
    raw = _raw()
    raw["plan"]["intervals"] = 10
    r = plan(problem_from_dict(raw))
    assert r.success, r.violations
    assert [s["start"] for s in r.starts] == ["linear", "rest", "coarse"]
    assert r.best_start == "coarse"
    assert r.starts[2]["status"].endswith("(tried: the default starts failed)")


def test_hold_clearance_without_pairs_returns_the_plan_and_no_rows():
    from types import SimpleNamespace

    from workbench.plan.clearance import hold_clearance
    plan_ = object()
    assert hold_clearance(plan_, None, SimpleNamespace(plan_collision=None)) == (plan_, [])


def test_a_clearance_pass_that_fails_warm_is_solved_again_from_the_guess():
    """A pass started from a plan deep inside a pair it adds may fail there (Ipopt:
    Infeasible_Problem_Detected on a UR5 fold): hold_clearance solves the same pass once
    more from the problem's guess (warm None) and goes on from that plan."""
    from workbench.plan.clearance import hold_clearance
    raw = copy.deepcopy(RAW)
    raw["model"].pop("collision")
    through = plan(problem_from_dict(raw))          # the tool-only plan: a link goes through
    p = problem_from_dict(_raw())
    ocp = OCP(p, p.build_model())
    calls = []

    def resolve(mesh_f, rows, warm):
        calls.append("warm" if warm is not None else "guess")
        out = copy.copy(through)
        out.stats = dict(through.stats)
        out.violations = []
        if warm is not None:
            out.success, out.status = False, "Infeasible_Problem_Detected"
        return out

    r, rows = hold_clearance(through, resolve, ocp, None, max_passes=1)
    assert calls == ["warm", "guess"] and rows
    assert not any("pass failed" in v for v in r.violations)
