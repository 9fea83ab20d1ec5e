"""The collision-free seed (plan/seed.py): RRT-Connect on the plan's own capsules, shortened
and timed; a start of plan.starts by default when the straight guess collides; and the
winner of the starts chosen after its passes.

The scene: the planar two-link arm whose straight joint motion from q = (0, 0) to (1.6, 0)
sweeps its links through a box (the clearance tests' problem).
"""
from __future__ import annotations

import copy
import types

import numpy as np
import pytest

from workbench.plan import seed as S
from workbench.plan.ocp import OCP
from workbench.problem import problem_from_dict

from support import BOX_BLOCK as BOX, BOX_ARM as RAW


def _ocp(raw=RAW):
    p = problem_from_dict(copy.deepcopy(raw))
    return p, OCP(p, p.build_model())


@pytest.fixture(scope="module")
def box_ocp():
    return _ocp()


def test_free_space_equals_the_plans_own_distances(box_ocp):
    _, ocp = box_ocp
    pc = ocp.plan_collision
    fs = S.FreeSpace(pc, slack=0.0)
    rng = np.random.default_rng(3)
    Q = rng.uniform(-2.5, 2.5, size=(2, 40))
    ref = pc.values(Q) - pc.planned[:, None]
    keep = [w for w in range(len(pc.pairs)) if w not in pc.skip]
    assert np.allclose(fs.margin_of(Q), ref[keep].min(axis=0) + 1e-9, atol=1e-12)
    assert S.line_collides(ocp)


def test_the_seed_is_clear_on_the_plans_geometry_and_the_exact_scene(box_ocp):
    from workbench.collision.verify import exact_scene
    p, ocp = box_ocp
    r = S.seed_path(ocp, seed=0, time_s=120.0)   # the node limit bounds it here
    qs, qg = np.array([0.0, 0.0]), np.array([1.6, 0.0])
    assert np.allclose(r.path[:, 0], qs) and np.allclose(r.path[:, -1], qg)
    assert r.path.shape[1] <= r.raw_waypoints          # shortcutting only removes
    tr = r.trajectory
    assert tr.t[0] == 0.0 and abs(tr.t[-1] - 2.0) < 1e-12      # timed to the duration
    assert np.allclose(tr.q[:, 0], qs) and np.allclose(tr.q[:, -1], qg)
    assert np.abs(tr.dq[:, [0, -1]]).max() < 0.05               # at rest at both ends
    fs = S.FreeSpace(ocp.plan_collision)
    assert fs.margin_of(tr.q).min() >= S.SLACK - 1e-6           # the planner's capsules
    sc = exact_scene(ocp.collision, ocp.model)                  # and the exact scene
    c = sc.clearance(tr.t, tr.q, 0.02)
    assert c.minimum.d_min >= 0.02
    # the straight guess goes through the box on both
    line = qs[:, None] + (qg - qs)[:, None] * np.linspace(0, 1, 50)[None, :]
    assert sc.clearance(np.linspace(0, 2, 50), line, 0.02).minimum.d_min < 0.0


def test_the_seed_is_bounded_and_says_why_it_refuses(box_ocp):
    _, ocp = box_ocp
    with pytest.raises(S.SeedRefused, match="node limit"):
        S.seed_path(ocp, max_nodes=4)
    with pytest.raises(S.SeedRefused, match="time budget"):
        S.seed_path(ocp, time_s=0.0)
    raw = copy.deepcopy(RAW)
    raw["task"]["waypoints"] = [{"t": 1.0, "q": [0.8, 0.5]}]
    with pytest.raises(S.SeedRefused, match="waypoints"):
        S.seed_path(_ocp(raw)[1])


def test_default_starts_add_the_seed_only_when_the_straight_guess_collides(monkeypatch):
    """plan.starts: auto is [linear, rest, seed] when the straight motion collides (the first
    solves only: the passes are not what this test is about), [linear, rest] when not."""
    from workbench.plan import multistart
    from workbench.plan.transcriptions import make_transcription
    seen = []

    def fake_solve_one(solver, problem, name, user_guess, seed, max_iter=None):
        seen.append(name)
        if name == "seed":                 # the guess is made, the NLP not solved
            g = multistart._guess_for(name, solver, problem, user_guess, seed)
            assert g is not None and g.meta["start"] == "seed"
        return ({"start": name, "objective": np.nan, "iterations": -1, "success": False,
                 "status": "not solved here", "seconds": 0.0}, None)

    monkeypatch.setattr(multistart, "_solve_one", fake_solve_one)
    monkeypatch.setattr(multistart, "ESCALATE", 2)
    monkeypatch.setattr(multistart.PlanSolver, "solve",
                        lambda self, g=None, **k: types.SimpleNamespace())
    for raw, want in ((RAW, ["linear", "rest", "seed"]), (_clear_raw(), ["linear", "rest"])):
        p, ocp = _ocp(raw)
        seen.clear()
        spec = p.plan
        out = multistart.first_solve(p, ocp, make_transcription(spec), ocp.initial_mesh(4),
                                     spec, None)
        assert seen == want
        assert [r["start"] for r in out.starts] == want


def _clear_raw():
    raw = copy.deepcopy(RAW)
    raw["task"]["obstacles"] = [{"name": "far",
                                 "box": {"center": [-1.5, -1.5], "size": [0.2, 0.2]}}]
    return raw


class _FakePlan:
    def __init__(self, obj, success=True):
        self.objective, self.success, self.iterations = obj, success, 10
        self.solve_s, self.build_s, self.stats = 1.0, 0.5, {}
        self.best_start = ""


def test_the_winner_is_chosen_after_the_passes(monkeypatch):
    """Start a is better on its first solve (1.0) but its passes raise it to 3.0; b (2.0)
    stays at 2.5: b wins, and the records compare the objectives after the passes."""
    from workbench.plan import solve
    after = {1.0: _FakePlan(3.0), 2.0: _FakePlan(2.5), 4.0: _FakePlan(4.5)}

    def fake_passes(cand, *a, **k):
        out = after[cand.objective]
        out.iterations = cand.iterations + 7
        return out

    monkeypatch.setattr(solve, "_passes", fake_passes)
    records = [{"start": n, "objective": o, "success": True} for n, o in
               (("a", 1.0), ("b", 2.0), ("c", 4.0))]
    optima = [{"objective": o, "best_start": n, "starts": [n]} for n, o in
              (("a", 1.0), ("b", 2.0), ("c", 4.0))]
    found = [records, optima, "a"]
    cands = [("a", _FakePlan(1.0)), ("b", _FakePlan(2.0)), ("c", _FakePlan(4.0))]
    best = solve._passed_winner(cands, found, None, None, None, None, 5, first_s=3.0)
    assert best.best_start == "b" and best.objective == 2.5
    assert records[0]["passed_objective"] == 3.0 and records[1]["passed_objective"] == 2.5
    assert records[0]["pass_iterations"] == 7
    assert "not_passed" in records[2]            # 4.0 before its passes: no better than 2.5
    assert optima[1]["passed_objective"] == 2.5
    assert best.solve_s == 3.0 + 0.0 + 0.0       # the fakes' passes took no time


def test_a_pair_closer_than_planned_plus_slack_at_an_end_keeps_what_it_has_there():
    """A ledge 22 mm below the first link at the start (margin 20 mm, planned 20.5 mm, the
    seed's slack 5 mm more): the start is not refused, and the seed leaves it."""
    raw = copy.deepcopy(RAW)
    raw["task"]["obstacles"] = [BOX, {"name": "ledge",
                                      "box": {"center": [0.5, -0.122], "size": [0.2, 0.1]}}]
    _, ocp = _ocp(raw)
    fs = S.FreeSpace(ocp.plan_collision)
    start = np.array([[0.0], [0.0]])
    d = ocp.plan_collision.values(start)[:, 0]
    assert 0.0205 < d.min() < 0.0205 + S.SLACK              # closer than planned + slack
    assert fs.free(start)[0]
    r = S.seed_path(ocp, time_s=120.0)
    assert np.allclose(r.path[:, 0], [0.0, 0.0])


def test_a_refused_seed_as_the_only_start_falls_back_to_the_linear_guess_and_says_so():
    from workbench.plan import plan
    raw = copy.deepcopy(RAW)
    raw["task"]["waypoints"] = [{"t": 1.0, "q": [0.8, 1.2]}]
    raw["plan"].update(starts=["seed"], intervals=10)
    r = plan(problem_from_dict(raw))
    (rec,) = r.starts
    assert rec["start"] == "seed"
    assert "refused: the seed does not pass through joint-space waypoints" in rec["status"]
    assert "linear guess instead" in rec["status"]


def test_the_starts_line_compares_objectives_after_the_passes():
    """The CLI's starts line: the winner's objective after its passes beside the others'
    after theirs, an optimum not passed said so, a refused seed's reason named."""
    from workbench.cli import _starts_line
    p = types.SimpleNamespace(objective=624.4, best_start="rest", starts=[
        {"start": "linear", "objective": 595.5, "success": True, "passed": True,
         "passed_objective": 640.2, "passed_success": True},
        {"start": "rest", "objective": 610.0, "success": True, "passed": True,
         "passed_objective": 624.4, "passed_success": True},
        {"start": "mirror:0+", "objective": 700.0, "success": True},
        {"start": "seed", "objective": float("nan"), "success": False,
         "status": "refused: no free path within the seed's node limit (4000 nodes)"}],
        optima=[{"objective": 595.5, "count": 1, "starts": ["linear"], "passed_objective": 640.2},
                {"objective": 610.0, "count": 1, "starts": ["rest"], "passed_objective": 624.4},
                {"objective": 700.0, "count": 1, "starts": ["mirror:0+"]}])
    line = _starts_line(p)
    assert "best 624.4 from rest after its passes" in line
    assert "others after theirs 640.2 from linear" in line and "595.5" not in line
    assert "first solve only (not passed) 700" in line
    assert "seed: refused: no free path within the seed's node limit" in line
