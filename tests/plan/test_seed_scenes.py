"""benchmarks/collision_scenes.py --targets (issue 26): its named scenes are what they say
(the straight motion through an obstacle on the plan's geometry, a seed found among them),
and its peer (OMPL RRTConnect + simplify +
toppra) returns a motion clear of the obstacles on the oracle's geometry."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def scenes():
    import collision_scenes as C
    return C, dict(C.named_scenes(0))


def test_the_named_scenes_block_the_straight_motion_and_have_a_seed(scenes):
    from workbench.plan import seed as S
    from workbench.plan.ocp import OCP
    from workbench.problem import problem_from_dict
    C, sc = scenes
    assert {"panda bin", "panda gate", "panda shelf", "ur5 pole", "ur5 fold (self)"} <= set(sc)
    for name in ("panda bin", "ur5 pole"):
        pr = problem_from_dict(sc[name], path=C.HERE / "scene.yaml")
        ocp = OCP(pr, pr.build_model().friction_reserve())
        assert S.line_collides(ocp), name
        r = S.seed_path(ocp, time_s=120.0)
        assert S.FreeSpace(ocp.plan_collision).margin_of(r.trajectory.q).min() >= S.SLACK - 1e-6


def test_the_peer_returns_a_clear_motion_and_its_figures(scenes):
    pytest.importorskip("ompl")
    C, sc = scenes
    d = sc["ur5 pole"]
    oracle = C.Oracle("ur5", (), fallback=C.probe_problem("ur5").collision().links)
    r = C.peer(d, oracle, budget_s=30.0)
    assert r["peer_solved"]
    assert r["peer_clearance"] > 0.0      # clear (its spline need not keep the margin)
    assert r["peer_T"] > 0 and np.isfinite(r["peer_effort"]) and r["peer_tau_ratio"] > 0
