"""The collision examples in problems/collision/ (not planned here: a UR5 and a Panda plan
takes a minute or more; `workbench run` on them is in the README with its figures) load,
build their link geometry and pairs, and their straight joint-space motion goes through an
obstacle, which is why they are examples."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from workbench.plan.ocp import OCP
from workbench.problem import load_problem

DIR = Path(__file__).resolve().parents[2] / "problems" / "collision"


# capsule pairs, less the base's obstacle pairs (fixed to the base: the same distance at
# every q)
@pytest.mark.parametrize("name,pairs,self_pairs", [("ur5_table_edge", 27, 20),
                                                   ("panda_shelf", 60, 0)])
def test_collision_example_loads_and_its_straight_motion_collides(name, pairs, self_pairs):
    pr = load_problem(DIR / f"{name}.yaml")
    ocp = OCP(pr, pr.build_model())
    pc = ocp.plan_collision
    assert pc is not None
    assert len(pc.pairs) == pairs and sum(p.kind == "self" for p in pc.pairs) == self_pairs
    q0, q1 = (np.asarray(getattr(pr.task, w).q, float) for w in ("start", "goal"))
    s = np.linspace(0.0, 1.0, 200)
    Q = q0[:, None] + (q1 - q0)[:, None] * s[None, :]
    d = pc.values(Q)
    obstacle = [w for w, p in enumerate(pc.pairs) if p.kind == "obstacle"]
    assert d[obstacle].min() < 0.0                  # a link goes through an obstacle
    # clear at both ends: by the margin, or (a capsule looser than its mesh there) by what
    # the plan keeps for that pair
    ends = d[obstacle][:, [0, -1]].min(axis=1)
    assert np.all(ends >= np.minimum(pc.margin, pc.planned[obstacle]) - 1e-9)
