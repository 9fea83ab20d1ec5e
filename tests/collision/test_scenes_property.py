"""Issue 17's acceptance on random scenes (benchmarks/collision_scenes.py): the scene
generator's own promises, and on one planned UR3 scene: a plan that reports success keeps
every obstacle at its margin on coal's exact geometry (an oracle independent of the
project's exact check: its own obstacles, its own distance loop, no pruning)."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

cs = pytest.importorskip("collision_scenes")
pytest.importorskip("coal")
pytest.importorskip("pinocchio")


@pytest.fixture(scope="module")
def ur3():
    pr = cs.probe_problem("ur3", 10)
    return pr, cs.Oracle("ur3", fallback=pr.collision().links)


def test_oracle_obstacles_agree_with_project_shapes(ur3):
    """The oracle's obstacles (built from the dicts) and the project's (Shape, through
    ExactScene) give one distance: the rpy, axis, size and half-space conventions agree."""
    from workbench.collision.exact import ExactScene
    from workbench.problem import problem_from_dict
    pr, oracle = ur3
    rng = np.random.default_rng(3)
    sc = cs.make_scene("ur3", 0, 5, oracle=oracle, N=10)
    obs = [cs._random_obstacle(rng, k, rng.uniform(-0.4, 0.4, 3), 0.08) for k in cs.KINDS]
    obs = [dict(o, name=f"o{i}") for i, o in enumerate(obs)]
    obs.append({"name": "floor", "half_space": {"point": [0.0, 0.0, -0.12],
                                                "normal": [0.0, 0.0, 1.0]}})
    d = cs.scene_dict("ur3", sc.q_start, sc.q_goal, sc.duration, obs, False, 10)
    prob = problem_from_dict(d, name="t", path=cs.HERE / "t.yaml")
    col = prob.collision()
    es = ExactScene(col.links, col.obstacles, prob.build_model())
    Q = np.column_stack([sc.q_start, sc.q_goal, 0.5 * (np.array(sc.q_start) + sc.q_goal)])
    c = es.clearance(np.arange(3.0), Q)
    D, _ = oracle.distances(Q, obs)
    for o, ob in enumerate(obs):       # convex pieces: penetration depths agree too
        proj = min(p.d_min for p in c.pairs if p.b == ob["name"])
        assert D[o].min() == pytest.approx(proj, abs=1e-6), ob


def test_generator_reproducible_and_clear_at_the_ends(ur3):
    from workbench.collision.exact import ExactScene
    _, oracle = ur3
    scenes = [cs.make_scene("ur3", k, 7, oracle=oracle, N=10) for k in range(4)]
    again = cs.make_scene("ur3", 2, 7, oracle=oracle, N=10)
    assert again.q_start == scenes[2].q_start and again.obstacles == scenes[2].obstacles
    other = cs.make_scene("ur3", 2, 8, oracle=oracle, N=10)
    assert other.q_start != scenes[2].q_start
    for sc in scenes:
        assert 1 <= len(sc.obstacles) <= 4
        prob = cs.scene_problem(sc, 10)
        col = prob.collision()
        lo, hi = cs._ranges(prob.bounds)
        for q in (sc.q_start, sc.q_goal):
            f = (np.asarray(q) - lo) / (hi - lo)
            assert np.all((f >= 0.2 - 1e-12) & (f <= 0.8 + 1e-12))
        # the project's exact check: every obstacle clear at the start and the goal
        es = ExactScene(col.links, col.obstacles, prob.build_model())
        c = es.clearance(np.array([0.0, sc.duration]), np.column_stack([sc.q_start, sc.q_goal]))
        d = min(p.d_min for p in c.pairs if p.kind == "obstacle")
        assert d >= sc.margin + cs.END_SLACK - 1e-9
    # most scenes cut the straight motion (the interesting case)
    assert sum(sc.interesting for sc in scenes) >= 3


@pytest.fixture(scope="module")
def planned(ur3):
    _, oracle = ur3
    sc = cs.make_scene("ur3", 1, 0, oracle=oracle, N=10)
    return sc, cs.run_scene(sc, 10, 50, oracle, keep_plan=True)


@pytest.mark.slow
def test_success_clears_every_obstacle_on_the_plans_own_samples(planned):
    """On the dense samples the project checks (verify.plan_samples, PLAN_SAMPLES a interval):
    success => the oracle's clearance >= margin - verify.EXACT_TOL."""
    from workbench.collision.verify import EXACT_TOL
    sc, r = planned
    assert sc.interesting                   # the straight motion cuts an obstacle
    assert r["status"] != "refused", r["error"]
    assert np.isfinite(r["oracle"]) and np.isfinite(r["oracle_own"])
    assert r["success"], r
    assert r["oracle_own"] >= sc.margin - EXACT_TOL, r


@pytest.mark.slow
def test_success_clears_every_obstacle_between_the_samples(planned):
    """On 50 samples an interval (not the plan's own): the plan keeps its capsules
    plan.clearance.CUSHION beyond the margin, so the true distance between its samples
    stays above the margin itself (at 16 samples and no cushion it dipped 0.25 mm below
    on this scene)."""
    sc, r = planned
    assert r["success"], r
    assert r["oracle"] >= sc.margin - 1e-6, r
