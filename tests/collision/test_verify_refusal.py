"""The plan's refusal names fitted capsules that overlap at the goal when the start is free
(the goal was not looked at when the task left the start's q free)."""
from __future__ import annotations

from types import SimpleNamespace as NS

from workbench.collision.verify import refusal


def test_overlap_at_the_goal_is_named_when_the_start_is_free():
    cm = NS(names=["forearm", "wrist_2"], self_distance=lambda q, i, j: -0.004)
    task = NS(start=NS(q=None), goal=NS(q=[0.1, 0.2]))
    col = NS(margin=0.01, dropped_pairs=[], links=cm, task=task, spec={})
    m = NS(a="forearm", b="wrist_2", kind="self", d_min=0.002, t_at=1.0)
    msg = refusal(col, NS(nq=2), m)
    assert "overlap at the goal" in msg, msg
