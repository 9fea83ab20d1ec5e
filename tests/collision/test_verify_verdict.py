"""The clearance verdict (workbench/collision/verify.py): per-pair records with fixed and
excluded pairs apart, the series measured once and drawn by the report without measuring
again, the plan's samples reused, and a refusal that names its cause."""
from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from workbench.collision import exact as exact_mod
from workbench.collision import verify
from workbench.problem import problem_from_dict

ROOT = Path(__file__).resolve().parents[2]
START = [0.9, 0.5, 0.0, -2.0, 0.0, 2.5, 0.785]
GOAL = [-0.9, 0.5, 0.0, -2.0, 0.0, 2.5, 0.785]


def _problem(**collision):
    raw = {"model": {"urdf": str(ROOT / "robots" / "panda.urdf"), "tip": "panda_hand_tcp",
                     "lock": {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0},
                     "collision": {"min_distance": 0.01, "self": True, **collision}},
           "task": {"start": {"q": START, "dq": 0.0}, "goal": {"q": GOAL, "dq": 0.0},
                    "duration": 2.0,
                    "obstacles": [
                        {"name": "divider", "box": {"center": [0.5, 0.0, 0.9],
                                                    "size": [0.4, 0.03, 0.1]}},
                        {"name": "table", "half_space": {"point": [0.0, 0.0, 0.0],
                                                         "normal": [0.0, 0.0, 1.0]}}]},
           "plan": {"method": "hermite_simpson", "intervals": 10}}
    p = problem_from_dict(raw, path=ROOT / "problems" / "collision" / "x.yaml")
    return p, p.build_model()


def _traj(n=400):
    t = np.linspace(0, 2.0, n)
    s = 0.5 - 0.5 * np.cos(np.pi * t / 2.0)
    q = np.asarray(START)[:, None] + (np.asarray(GOAL) - np.asarray(START))[:, None] * s
    q[1] -= 0.3 * np.sin(np.pi * t / 2.0)
    return SimpleNamespace(t=t, q=q)


@pytest.fixture(scope="module")
def verdict():
    p, m = _problem()
    v = verify.clearance_verdict({"retimed": _traj()}, p, m)
    return p, m, v


def test_pairs_fixed_apart_and_the_headline_a_moving_pair(verdict):
    p, m, v = verdict
    pairs = v["pairs"]
    assert [r["min"] for r in pairs] == sorted(r["min"] for r in pairs)
    keys = {"a", "b", "kind", "status", "min", "t", "trajectory", "margin", "why"}
    assert all(keys <= set(r) for r in pairs)
    by = {(r["a"], r["b"]): r for r in pairs}
    base = by[("panda_link0", "table")]           # the base on its table: fixed
    assert base["status"] == "fixed" and base["why"]
    assert all(r["why"] == "" for r in pairs if r["status"] == "moving")
    moving = [r for r in pairs if r["status"] == "moving"]
    assert moving and not v["where"].startswith("panda_link0 – table")
    assert v["value"] <= min(r["min"] for r in moving) + 1e-12
    assert base["min"] < min(r["min"] for r in moving)  # would have been the headline


def test_excluded_pairs_are_marked_with_why(verdict, monkeypatch):
    _, _, v = verdict
    p, m = _problem()
    col = p.collision()
    a, b = next((r["a"], r["b"]) for r in v["pairs"] if r["kind"] == "self")
    col._touching = {frozenset((a, b))}
    v2 = verify.clearance_verdict({"retimed": _traj()}, p, m)
    (r,) = [r for r in v2["pairs"] if (r["a"], r["b"]) == (a, b)]
    assert r["status"] == "excluded" and "start or the goal" in r["why"]
    assert f"{a} – {b}" not in v2["series"]


def test_series_measured_once_and_drawn_without_measuring(verdict, monkeypatch):
    from workbench.report import clearance_plot

    p, m, v = verdict
    ser = v["series"]
    assert 1 <= len(ser) <= verify.SERIES_PAIRS
    moving = [f"{r['a']} – {r['b']}" for r in v["pairs"] if r["status"] == "moving"]
    assert list(ser) == moving[:len(ser)]
    for key, (t, d) in ser.items():
        assert t.shape == d.shape and np.all(np.isfinite(d))
    # the report draws the verdict: no coal query at all
    monkeypatch.setattr(exact_mod.ExactScene, "_query",
                        lambda *a, **k: pytest.fail("the report measured again"))
    col = p.collision()
    assert col.last_verdict["series"] is ser
    fig = clearance_plot.clearance({}, m, clearance=col.last_verdict, clearance_margin=0.01)
    ax = fig.axes[0]
    labels = [ln.get_label() for ln in ax.get_lines()]
    assert moving[0] in labels


def test_the_axis_zooms_on_the_margin_band():
    from workbench.report import clearance_plot

    t = np.linspace(0, 1, 50)
    series = {"hand – wall": (t, 0.03 + 0.5 * t), "elbow – wall": (t, 0.2 + 0.3 * t)}
    fig = clearance_plot.clearance_figure(series, 0.01)
    lo, hi = fig.axes[0].get_ylim()
    assert lo < 0.0 and hi <= 0.03 + 5 * 0.01       # not 0 .. 0.5 m
    excl = [("upper_arm_link", "wrist_1_link", "why", -0.02)]
    fig = clearance_plot.clearance_figure(series, 0.01, excluded=excl)
    ax = fig.axes[0]
    assert all("upper_arm_link" not in ln.get_label() for ln in ax.get_lines())
    assert any("excluded" in tx.get_text() and "upper_arm_link" in tx.get_text()
               for tx in ax.texts)


def test_the_plan_samples_are_measured_once():
    p, m = _problem()
    col = p.collision()
    tr = _traj(200)
    c1 = verify.measure(col, m, tr.t, tr.q)
    q1 = col.measure_queries
    c2 = verify.measure(col, m, tr.t.copy(), tr.q.copy())
    assert c2 is c1 and col.measure_queries == q1


def test_refusal_names_the_dropped_pair_and_not_a_capsule_the_file_lacks():
    p, m = _problem()
    col = p.collision()
    pc = exact_mod.PairClearance("panda_link5", "panda_hand", "self", -0.004, 0.7, 10)
    col.dropped_pairs = [{"a": "panda_hand", "b": "panda_link5",
                          "why": "fitted capsules overlap at the goal"}]
    text = verify.refusal(col, m, pc)
    assert "panda_link5 – panda_hand" in text and "-4.00 mm" in text
    assert "left this pair out" in text and "overlap at the goal" in text
    assert "model.collision.links capsule too small" not in text
    col.dropped_pairs = []
    obs = exact_mod.PairClearance("panda_link5", "divider", "obstacle", 0.004, 0.7, 10)
    text = verify.refusal(col, m, obs)
    assert "panda_link5 – divider" in text and "model.collision.links" not in text
    p2, m2 = _problem(links={"panda_link5": {"capsule": {"radius": 0.05}}})
    text = verify.refusal(p2.collision(), m2, obs)
    assert "panda_link5 in model.collision.links" in text


def test_a_fixed_pair_does_not_refuse_the_plan(monkeypatch):
    p, m = _problem()
    col = p.collision()
    tr = _traj(50)

    class Plan:
        success, status, violations, stats = True, "Solve_Succeeded", [], {}

    # the plan's samples: the motion above; the base on the table is within the margin
    monkeypatch.setattr(verify, "plan_samples", lambda plan: (tr.t, tr.q))
    plan = Plan()
    c = verify.verify_plan(plan, col, m)
    base = [x for x in c.pairs if (x.a, x.b) == ("panda_link0", "table")][0]
    assert base.d_min < col.margin
    assert plan.success, plan.violations


def test_refusal_names_fitted_capsules_that_overlap_at_an_end(monkeypatch):
    p, m = _problem()
    col = p.collision()
    col.dropped_pairs = []
    monkeypatch.setattr(col.links, "self_distance", lambda q, i, j: -0.00665)
    pc = exact_mod.PairClearance("panda_link5", "panda_hand", "self", 0.004, 0.7, 10)
    text = verify.refusal(col, m, pc)
    assert "fitted capsules overlap at the start" in text and "-6.65 mm" in text
    assert "model.collision.links capsule too small" not in text
