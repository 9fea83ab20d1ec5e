"""The verdicts: measured value, limit, where and when, pass/fail, and 'not evaluated'."""
from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

import workbench as wb
from workbench.checks import evaluate_checks
from workbench.plan import plan
from workbench.problem import problem_from_dict
from workbench.track import Tracked, track
from workbench.trajectory import Trajectory

from support import EXAMPLES, example_param, example_plan  # noqa: E402

RAW = {"model": {"builtin": "two_link_planar"},
       "limits": {"tau": {"max": [40.0, 20.0]}, "ee_force": {"max": 60.0}},
       "task": {"start": {"q": [0.0, 0.5]}, "goal": {"q": [0.5, 0.5]}, "duration": 1.0},
       "track": {"controller": "pd", "trajectory": "plan"},
       "checks": {"max_tracking_error": 0.02, "max_tau_ratio": 1.0, "max_ee_force": 60.0,
                  "max_defect": 1e-6}}


def _tracked(K=11):
    t = np.linspace(0.0, 1.0, K)
    q_ref = np.zeros((2, K))
    q = q_ref.copy()
    q[1, 7] = 0.03                                   # theta2 off by 0.03 at t = 0.7
    tau = np.zeros((2, K))
    tau[1, 3] = -30.0                                # 1.5 × the 20 N·m limit at t = 0.3
    f = np.zeros((2, K))
    f[:, 5] = [30.0, 40.0]                           # |f| = 50 at t = 0.5
    fh = f.copy()
    fh[:, 6] = [0.0, 65.0]                           # the estimate reads 65 at t = 0.6
    T = Trajectory(t, q, np.zeros((2, K)), np.zeros((2, K)), tau, f_ee=f, f_ee_hat=fh,
                   extra={"q_ref": q_ref, "tau_cmd": tau, "sv": np.ones((2, K))})
    return Tracked(T, {}, "pd")


def test_values_limits_where_and_when():
    prob = problem_from_dict(RAW)
    c = evaluate_checks(prob, plan=SimpleNamespace(max_defect=2e-7, status="ok"),
                        tracked=_tracked())
    assert list(c) == ["max_tracking_error", "max_tau_ratio", "max_ee_force", "max_defect",
                       "min_position_margin", "max_dq_ratio", "min_clearance"]
    for name in ("min_position_margin", "max_dq_ratio", "min_clearance"):   # no such limits
        assert c[name]["checked"] is False and c[name]["passed"], name
        assert c[name]["detail"].startswith("not checked"), name
    e = c["max_tracking_error"]
    assert e["value"] == pytest.approx(0.03) and e["limit"] == 0.02 and not e["passed"]
    assert e["where"] == "theta2" and e["when"] == pytest.approx(0.7)
    r = c["max_tau_ratio"]
    assert r["value"] == pytest.approx(1.5) and r["where"] == "theta2" and not r["passed"]
    assert r["when"] == pytest.approx(0.3)
    f = c["max_ee_force"]
    assert f["value"] == pytest.approx(65.0) and not f["passed"]
    assert f["where"] == "tool force (J^T estimate)"
    assert f["when"] == pytest.approx(0.6) and "50" in f["detail"]
    d = c["max_defect"]
    assert d["value"] == pytest.approx(2e-7) and d["passed"]
    json.dumps(c)


def test_named_checks_and_the_models_limits_are_reported():
    raw = dict(RAW, checks={"max_tau_ratio": 2.0})
    c = evaluate_checks(problem_from_dict(raw), tracked=_tracked())
    # the named check at its limit; the tool force limit the model has, at that limit; the
    # limits the model does not have listed as not checked
    assert list(c) == ["max_tau_ratio", "max_ee_force", "min_position_margin", "max_dq_ratio",
                       "min_clearance"]
    assert c["max_tau_ratio"]["passed"] and c["max_tau_ratio"]["limit"] == 2.0
    assert c["max_ee_force"]["limit"] == 60.0 and c["max_ee_force"]["checked"]
    assert not any(c[k]["checked"] for k in ("min_position_margin", "max_dq_ratio",
                                             "min_clearance"))
    # without a checks: section the model's limits are checked all the same
    c = evaluate_checks(problem_from_dict({k: v for k, v in RAW.items() if k != "checks"}),
                        tracked=_tracked())
    assert c["max_tau_ratio"]["limit"] == 1.0 and not c["max_tau_ratio"]["passed"]
    assert "checked by default" in c["max_tau_ratio"]["detail"]


def test_missing_inputs_are_not_evaluated():
    c = evaluate_checks(problem_from_dict(RAW), plan=None, tracked=None)
    named = [k for k, v in RAW["checks"].items()]
    for name in named:
        v = c[name]
        assert v["passed"] is False and math.isnan(v["value"]), name
        assert v["detail"].startswith("not evaluated"), name
    for name in set(c) - set(named):            # the defaults have nothing to judge
        assert c[name]["checked"] is False and c[name]["passed"], name


def test_no_tool_force_is_not_evaluated():
    tr = _tracked()
    tr.trajectory.f_ee = tr.trajectory.f_ee_hat = None
    c = evaluate_checks(problem_from_dict(RAW), tracked=tr)["max_ee_force"]
    assert not c["passed"] and "tool" in c["detail"]


def test_near_singular_jacobian_is_flagged():
    tr = _tracked()
    tr.trajectory.extra["sv"][1, 4] = 1e-4
    c = evaluate_checks(problem_from_dict(RAW), tracked=tr)["max_ee_force"]
    assert "near-singular" in c["detail"]


def test_diverged_simulation_fails():
    tr = _tracked()
    tr.trajectory.q[0, 5:] = np.nan
    c = evaluate_checks(problem_from_dict(RAW), tracked=tr)["max_tracking_error"]
    assert not c["passed"] and "diverged" in c["detail"]




@pytest.mark.parametrize("name", [example_param(n) for n in EXAMPLES])
def test_every_example_passes_its_own_checks(name):
    """plan -> (retime) -> track -> checks, on each example as shipped (the plan shared
    with tests/plan/test_plan.py::test_every_example_plans)."""
    prob, model, p = example_plan(name)
    ref = p.trajectory
    if prob.track.trajectory == "retimed":
        from workbench.retime import retime
        ref = retime(prob, model=model, path=p.trajectory).trajectory
    tr = track(prob, ref, model=model)
    checks = evaluate_checks(prob, plan=p, tracked=tr, model=model, retimed=(
        ref if prob.track.trajectory == "retimed" else None))
    assert set(checks) >= {k for k, v in prob.checks.model_dump().items() if v is not None}
    failed = {k: v for k, v in checks.items() if not v["passed"]}
    assert not failed, failed


def _settled(final_err, growing: bool):
    """2 s of motion and 1 s of settle at 10 Hz; theta1's error at the end is final_err."""
    t = np.linspace(0.0, 3.0, 31)
    K = t.size
    q_ref = np.zeros((2, K))
    q = q_ref.copy()
    q[1, 15] = 0.04                                  # the largest error, mid-motion
    q[0, :] = np.linspace(0, 1, K) * final_err if growing else final_err
    T = Trajectory(t, q, np.zeros((2, K)), np.zeros((2, K)), np.zeros((2, K)),
                   extra={"q_ref": q_ref, "tau_cmd": np.zeros((2, K))},
                   meta={"settle_s": 1.0, "reference_end": 2.0})
    return Tracked(T, {}, "pd")


def test_final_error_at_the_end_of_the_settle():
    raw = dict(RAW, checks={"max_tracking_error": 0.05, "max_final_error": 0.01})
    prob = problem_from_dict(raw)
    c = evaluate_checks(prob, tracked=_settled(0.02, growing=True))
    # the named checks first, then the model's limits (the tau and tool force ones)
    assert list(c)[:2] == ["max_tracking_error", "max_final_error"]
    f = c["max_final_error"]
    assert f["value"] == pytest.approx(0.02) and f["limit"] == 0.01 and not f["passed"]
    assert f["where"] == "theta1" and f["when"] == pytest.approx(3.0)
    assert "still growing" in f["detail"] and "1 s holding" in f["detail"]
    assert c["max_tracking_error"]["value"] == pytest.approx(0.04)
    ok = evaluate_checks(prob, tracked=_settled(0.005, growing=False))["max_final_error"]
    assert ok["passed"] and "still growing" not in ok["detail"]
    json.dumps(c)


def test_final_error_not_evaluated_or_diverged():
    prob = problem_from_dict(dict(RAW, checks={"max_final_error": 0.01}))
    c = evaluate_checks(prob, tracked=None)["max_final_error"]
    assert not c["passed"] and c["detail"].startswith("not evaluated")
    tr = _settled(0.0, growing=False)
    tr.trajectory.q[:, -3:] = np.nan
    c = evaluate_checks(prob, tracked=tr)["max_final_error"]
    assert not c["passed"] and "diverged" in c["detail"] and math.isinf(c["value"])


# -- margins and the checks that go with them ---------------------------------------------
from workbench.checks import margins  # noqa: E402

MRAW = {"model": {"builtin": "two_link_planar"},
        "limits": {"q": {"lower": [-1.0, -2.0], "upper": [1.0, 2.0]}, "dq": {"max": [2.0, 4.0]},
                   "tau": {"max": [40.0, 20.0]}},
        "task": {"start": {"q": [0.0, 0.5]}, "goal": {"q": [0.5, 0.5]}, "duration": 1.0,
                 "obstacles": [{"circle": {"center": [0.0, 3.0], "radius": 0.5}}],
                 "contact": {"surface": {"point": [0.0, -3.0], "normal": [0.0, 1.0]},
                             "press": {"start": 0.5, "end": 1.0, "force": 40.0}}},
        "checks": {"min_position_margin": 0.05, "max_dq_ratio": 1.0,
                   "press_force_tolerance": 5.0, "min_clearance": 0.1, "press_settle": 0.1}}


def _mtraj(K=101):
    """theta1 held at its lower limit for 0.3 s; theta2 at its speed limit for 0.2 s."""
    t = np.linspace(0.0, 1.0, K)
    q = np.zeros((2, K))
    q[0] = np.where((t >= 0.2) & (t <= 0.5), -0.995, 0.0)     # within 1 % of the range 2
    dq = np.zeros((2, K))
    dq[1] = np.where((t >= 0.6) & (t <= 0.8), -4.0, 0.0)
    tau = np.zeros((2, K))
    tau[0] = 10.0
    tau[1, 30] = 19.9
    f = np.zeros((2, K))
    f[1] = np.where(t >= 0.55, 40.0, 0.0)
    f[1, 80] = 43.0                                          # 3 N off at t = 0.8
    return Trajectory(t, q, dq, np.zeros((2, K)), tau, f_ee=f, f_ee_hat=f.copy())


def test_margins_per_joint():
    prob = problem_from_dict(MRAW)
    m = margins({"plan": _mtraj(), "retimed": None}, prob.build_model(), prob.bounds)
    assert list(m) == ["plan"]
    j1, j2 = m["plan"]["joints"]
    assert j1["joint"] == "theta1" and j1["unit"] == "rad"
    assert j1["to_lower"] == pytest.approx(0.005) and j1["to_lower_pct"] == pytest.approx(0.25)
    assert j1["to_lower_t"] == pytest.approx(0.2)
    assert j1["at_lower_s"] == pytest.approx(0.3, abs=0.011)
    assert j1["to_upper"] == pytest.approx(1.0) and j1["at_upper_s"] == 0.0
    assert j2["dq_ratio"] == pytest.approx(1.0) and j2["at_dq_s"] == pytest.approx(0.2, abs=0.011)
    assert j1["tau_rms"] == pytest.approx(10.0) and j1["tau_ratio"] == pytest.approx(0.25)
    assert j2["tau_ratio"] == pytest.approx(19.9 / 20) and j2["tau_ratio_t"] == pytest.approx(0.3)
    assert j2["at_tau_s"] > 0
    assert m["plan"]["min_position_margin"]["joint"] == "theta1"
    assert any("theta1 at its lower limit" in s for s in m["plan"]["limits_active"])
    json.dumps(m)


def test_position_margin_and_dq_ratio_checks():
    prob = problem_from_dict(MRAW)
    c = evaluate_checks(prob, plan=SimpleNamespace(trajectory=_mtraj()))
    pm = c["min_position_margin"]
    assert pm["value"] == pytest.approx(0.005) and pm["limit"] == 0.05 and not pm["passed"]
    assert pm["where"] == "theta1 (lower)" and pm["when"] == pytest.approx(0.2)
    assert "plan trajectory" in pm["detail"] and "%" in pm["detail"]
    dq = c["max_dq_ratio"]
    assert dq["value"] == pytest.approx(1.0) and dq["passed"] and dq["where"] == "theta2"
    assert dq["when"] == pytest.approx(0.6)
    # the tracked trajectory, where there is one, is what is judged
    tr = _mtraj()
    tr.q[0] = 0.0
    c = evaluate_checks(prob, plan=SimpleNamespace(trajectory=_mtraj()), tracked=tr)
    assert c["min_position_margin"]["passed"] and "tracked" in c["min_position_margin"]["detail"]
    json.dumps(c)


def test_press_force_tolerance():
    prob = problem_from_dict(MRAW)
    c = evaluate_checks(prob, tracked=_mtraj())["press_force_tolerance"]
    # from 0.5 + 0.1 s settling: the ramp at 0.55 s is not counted, the 3 N bump is
    assert c["value"] == pytest.approx(3.0) and c["passed"] and c["when"] == pytest.approx(0.8)
    raw = dict(MRAW, checks={"press_force_tolerance": 5.0, "press_settle": 0.0})
    c = evaluate_checks(problem_from_dict(raw), tracked=_mtraj())["press_force_tolerance"]
    assert c["value"] == pytest.approx(40.0) and not c["passed"]
    task = {k: v for k, v in MRAW["task"].items() if k != "contact"}
    c = evaluate_checks(problem_from_dict(dict(MRAW, task=task)),
                        tracked=_mtraj())["press_force_tolerance"]
    assert not c["passed"] and "not evaluated" in c["detail"]


def test_min_clearance_obstacles_and_surface():
    prob = problem_from_dict(MRAW)
    model = prob.build_model()
    tr = _mtraj()
    c = evaluate_checks(prob, tracked=tr)["min_clearance"]
    p = np.asarray(model.fk.map(tr.q.shape[1])(tr.q))
    d_obs = np.min(np.linalg.norm(p - np.array([[0.0], [3.0]]), axis=0)) - 0.5
    d_surf = np.min((p[1] + 3.0)[(tr.t < 0.4) | (tr.t > 1.1)])
    assert c["value"] == pytest.approx(min(d_obs, d_surf))
    assert c["where"] in ("obstacle 1", "contact surface") and "obstacle 1" in c["detail"]
    assert c["passed"] == (min(d_obs, d_surf) >= 0.1)
    # an obstacle on the tool's path fails it
    task = dict(MRAW["task"], obstacles=[{"circle": {"center": p[:, 50].tolist(), "radius": 0.2}}])
    c = evaluate_checks(problem_from_dict(dict(MRAW, task=task)), tracked=tr)["min_clearance"]
    assert c["value"] == pytest.approx(-0.2, abs=1e-6) and not c["passed"]
    k = int(np.argmin(np.abs(tr.t - c["when"])))
    assert c["where"] == "obstacle 1" and np.allclose(p[:, k], p[:, 50])   # the first such tick
    json.dumps(c)


def test_new_check_keys_are_in_the_schema():
    with pytest.raises(Exception):
        problem_from_dict(dict(MRAW, checks={"press_settle": -1.0}))
    assert problem_from_dict(MRAW).checks.min_clearance == 0.1


def test_min_clearance_a_press_to_the_end_holds_through_the_settle():
    prob = problem_from_dict(MRAW)
    model = prob.build_model()
    t = np.r_[np.linspace(0.0, 1.0, 101), 1.0 + np.linspace(0.01, 0.5, 50)]
    q = np.zeros((2, t.size))
    q[1] = 0.3 * np.clip(1 - t / 0.9, 0, None)     # the tool comes down onto y = 0 at 0.9 s
    z = np.zeros((2, t.size))
    held = Trajectory(t, q, z, z, z, meta={"reference_end": 1.0, "settle_s": 0.5})
    task = dict(MRAW["task"], obstacles=[],
                contact={"surface": {"point": [0.0, 0.0], "normal": [0.0, 1.0]},
                         "press": {"start": 0.9, "end": 1.0, "force": 40.0}})
    c = evaluate_checks(problem_from_dict(dict(MRAW, task=task)), tracked=held,
                        model=model)["min_clearance"]
    # the approach before 0.8 s counts; the settle after a press to the end does not
    assert c["value"] > 0 and c["when"] == pytest.approx(0.79, abs=0.011), c
    assert c["where"] == "contact surface"
