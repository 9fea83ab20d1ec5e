"""A verdict that is what it says (issue 25): every limit the model has is checked unless the
file turns it off; what cannot be checked is listed as not checked, never a 0 PASS; the
clearance headline is the closest moving pair; a retime excess fails; what the verdict
rests on is listed (metrics["assumptions"], the CLI's `assumes` lines)."""
from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import workbench as wb
from workbench.checks import evaluate_checks
from workbench.cli import _starts_line, main
from workbench.errors import ConfigError
from workbench.problem import problem_from_dict, yaml_load
from workbench.trajectory import Trajectory

PROBLEMS = Path(__file__).resolve().parents[2] / "problems"

LIMITED = {"model": {"builtin": "two_link_planar"},
           "limits": {"q": {"lower": [-1.0, -2.0], "upper": [1.0, 2.0]}, "dq": {"max": [2.0, 4.0]},
                      "tau": {"max": [40.0, 20.0]}},
           "task": {"start": {"q": [0.0, 0.5]}, "goal": {"q": [0.5, 0.5]}, "duration": 1.0}}


def _plan_of(K=21, q1=0.5, dq2=1.0, tau1=10.0):
    t = np.linspace(0.0, 1.0, K)
    q = np.vstack([np.full(K, q1), np.full(K, 0.5)])
    dq = np.vstack([np.zeros(K), np.full(K, dq2)])
    tau = np.vstack([np.full(K, tau1), np.zeros(K)])
    return SimpleNamespace(trajectory=Trajectory(t, q, dq, np.zeros((2, K)), tau),
                           max_defect=1e-9, status="ok")


def test_the_models_limits_are_checked_by_default():
    c = evaluate_checks(problem_from_dict(LIMITED), plan=_plan_of())
    pm, dq, tau = c["min_position_margin"], c["max_dq_ratio"], c["max_tau_ratio"]
    assert pm["checked"] and pm["limit"] == 0.0 and pm["value"] == pytest.approx(0.5)
    assert dq["checked"] and dq["limit"] == 1.0 and dq["value"] == pytest.approx(0.25)
    assert tau["checked"] and tau["limit"] == 1.0 and tau["value"] == pytest.approx(0.25)
    assert "checked by default" in pm["detail"]
    # nothing to keep clear: listed, not checked
    cl = c["min_clearance"]
    assert cl["checked"] is False and cl["passed"] and math.isnan(cl["value"])
    # a default check fails like a named one
    bad = evaluate_checks(problem_from_dict(LIMITED), plan=_plan_of(q1=1.2, dq2=5.0))
    assert not bad["min_position_margin"]["passed"] and not bad["max_dq_ratio"]["passed"]
    json.dumps(c)


def test_a_check_the_file_turns_off_is_listed_as_not_checked():
    text = ("model: {builtin: two_link_planar}\n"
            "limits: {q: {lower: -1.0, upper: 1.0}, dq: {max: 2.0}, tau: {max: 40.0}}\n"
            "task: {start: {q: [0.0, 0.5]}, goal: {q: [0.5, 0.5]}, duration: 1.0}\n"
            "checks: {max_dq_ratio: off, min_position_margin: null, max_defect: 1.0e-6}\n")
    prob = problem_from_dict(yaml_load(text))
    c = evaluate_checks(prob, plan=_plan_of(q1=1.2, dq2=5.0))    # both would fail
    for name in ("max_dq_ratio", "min_position_margin"):
        assert c[name]["checked"] is False and c[name]["passed"], name
        assert c[name]["detail"] == f"not checked: turned off by the file (checks.{name}: off)"
    assert c["max_tau_ratio"]["checked"] and c["max_defect"]["checked"]
    with pytest.raises(ConfigError, match="checks.max_dq_ratio"):
        problem_from_dict(yaml_load(text.replace("max_dq_ratio: off", "max_dq_ratio: true")))


def test_no_speed_limit_is_not_checked_never_a_zero_pass():
    raw = dict(LIMITED, limits={"tau": {"max": 40.0}}, checks={"max_dq_ratio": 1.0})
    c = evaluate_checks(problem_from_dict(raw), plan=_plan_of())["max_dq_ratio"]
    assert c["checked"] is False and math.isnan(c["value"])
    assert c["detail"] == "not checked: the model has no speed limits"


LINKS = {"model": {"builtin": "two_link_planar",
                   "collision": {"radius": 0.05, "min_distance": 0.02}},
         "limits": {"tau": {"max": 60.0}},
         "task": {"start": {"q": [0.0, 0.0], "dq": [0, 0]}, "goal": {"q": [1.6, 0.0], "dq": [0, 0]},
                  "duration": 2.0,
                  "obstacles": [{"name": "block", "box": {"center": [1.0, 0.9],
                                                           "size": [0.3, 0.3]}}]}}


def _held(q=(0.0, 0.0), K=5):
    t = np.linspace(0.0, 2.0, K)
    Q = np.repeat(np.asarray(q, float)[:, None], K, axis=1)
    z = np.zeros((2, K))
    return SimpleNamespace(trajectory=Trajectory(t, Q, z, z, z), max_defect=0.0, status="ok")


def test_min_clearance_is_checked_by_default_at_the_design_margin():
    prob = problem_from_dict(copy.deepcopy(LINKS))
    c = evaluate_checks(prob, plan=_held())["min_clearance"]
    assert c["checked"] and c["limit"] == 0.02 and c["value"] > 0.02 and c["passed"]


def test_the_clearance_headline_is_the_closest_moving_pair(monkeypatch):
    import workbench.collision.verify as verify
    pairs = [{"a": "base", "b": "table", "kind": "obstacle", "status": "fixed", "min": 0.01,
              "t": 0.0, "trajectory": "plan", "margin": 0.01, "why": "rigid to the base"},
             {"a": "hand", "b": "divider", "kind": "obstacle", "status": "moving",
              "min": 0.0104, "t": 2.65, "trajectory": "tracked", "margin": 0.01, "why": ""},
             {"a": "link1", "b": "link3", "kind": "self", "status": "excluded", "min": -0.02,
              "t": 0.0, "trajectory": "plan", "margin": 0.01, "why": "overlap at the start"}]
    monkeypatch.setattr(verify, "clearance_verdict", lambda *a, **k: {
        "value": -0.02, "where": "link1 – link3 (plan)", "t": 0.0, "detail": "d",
        "pairs": pairs})
    prob = problem_from_dict(copy.deepcopy(LINKS))
    c = evaluate_checks(prob, plan=_held())["min_clearance"]
    assert c["value"] == pytest.approx(0.0104) and c["where"] == "hand – divider (tracked)"
    assert c["when"] == pytest.approx(2.65) and c["limit"] == 0.02 and not c["passed"]
    assert c["pairs"] == pairs
    assert "base – table fixed" in c["detail"] and "link1 – link3 excluded" in c["detail"]
    # and the verdict says what it left out
    from workbench.assumptions import verdict_assumptions
    got = verdict_assumptions(prob, prob.build_model(),
                              SimpleNamespace(checks={"min_clearance": c}, plan=None,
                                              retime_result=None))
    texts = [a["text"] for a in got if a["kind"] == "clearance_pairs"]
    assert len(texts) == 2 and "base – table" in texts[0] and "overlap at the start" in texts[1]


def test_the_tool_force_says_which_force():
    from workbench.checks import check_ee_force
    K = 5
    f = np.zeros((2, K))
    f[1, 2] = 50.0
    tr = Trajectory(np.linspace(0, 1, K), np.zeros((2, K)), np.zeros((2, K)), f_ee=f,
                    f_ee_hat=0.5 * f)
    assert check_ee_force(60.0, tr)["where"] == "tool force (true)"
    tr.f_ee_hat = 2 * f
    assert check_ee_force(60.0, tr)["where"] == "tool force (J^T estimate)"


# -- the retime's dense check ------------------------------------------------------------
def test_a_dense_check_excess_is_a_failed_check():
    from workbench.pipeline import retime_dense_check
    r = SimpleNamespace(dense_excess=[{"limit": "tau", "joint": "joint1", "t": 0.012,
                                       "excess": 0.824}], max_violation={"tau": 0.824})
    c = retime_dense_check(r)
    assert c["passed"] is False and c["value"] == pytest.approx(0.824)
    assert c["where"] == "tau joint1" and c["when"] == pytest.approx(0.012)
    assert "tau of joint1 by 82.4 % at t = 0.012 s" in c["detail"]
    assert retime_dense_check(SimpleNamespace(dense_excess=[], max_violation={})) is None
    # a retimer that does not record its excess: from max_violation over the tolerance
    c = retime_dense_check(SimpleNamespace(max_violation={"tau": 0.824, "dq": 0.001}))
    assert c["where"] == "tau" and "dq" not in c["detail"] and not c["passed"]


def test_a_retime_excess_fails_the_run(monkeypatch):
    import workbench.retime as retime_mod
    real = retime_mod.retime

    def over(*a, **k):
        r = real(*a, **k)
        r.dense_excess = [{"limit": "tau", "joint": "theta1", "t": 0.01, "excess": 0.824}]
        return r

    monkeypatch.setattr(retime_mod, "retime", over)
    prob = wb.load_problem(PROBLEMS / "two_link_swingup.yaml",
                           overrides={"track": "null", "report": "null", "plan.intervals": 40,
                                      "checks": "{max_defect: 1.0e-6}"})
    res = wb.run(prob)
    assert res.status == "failed" and list(res.failed_checks) == ["retime_dense_check"]
    assert any(a["kind"] == "retime" and "82.4 %" in a["text"]
               for a in res.metrics["assumptions"])


# -- what the verdict rests on -------------------------------------------------------------
def test_verdict_assumptions_list_what_the_verdict_rests_on(monkeypatch):
    raw = dict(copy.deepcopy(LIMITED), track={"controller": "pd", "trajectory": "plan",
                                              "model_error": {"mass_scale": 1.1}},
               checks={"max_dq_ratio": "off"})
    prob = problem_from_dict(raw)
    model = prob.build_model()
    plan = SimpleNamespace(starts=[{"start": "linear", "success": True, "status": "ok"},
                                   {"start": "mid", "success": False,
                                    "status": "Infeasible_Problem_Detected"}])
    checks = evaluate_checks(prob, plan=_plan_of(), model=model)
    checks.pop("min_clearance")
    res = SimpleNamespace(plan=plan, retime_result=None, checks=checks)
    links = SimpleNamespace(fallback_links=["link1", "link2"], notes=[])
    notes = ["link1: collision mesh m.stl not found; using a fallback capsule",
             "link2: no <collision> element (mass 1 kg); using a capsule"]
    monkeypatch.setattr(type(prob), "collision", lambda self: SimpleNamespace(
        links=links, obstacles=[], margin=0.01, tool_margin=0.01, notes=notes))
    from workbench.assumptions import verdict_assumptions
    got = verdict_assumptions(prob, model, res)
    kinds = [a["kind"] for a in got]
    assert kinds == ["geometry", "model_error", "starts", "not_checked"], got
    geo, err, starts, off = (a["text"] for a in got)
    assert "link1, link2" in geo and "not on the true geometry" in geo
    assert "x1.1" in err and "mid failed: Infeasible_Problem_Detected" in starts
    assert off.startswith("max_dq_ratio is not checked") and "turned off" in off


def test_run_stores_assumptions_and_the_cli_prints_them(tmp_path, capsys):
    code = main(["run", str(PROBLEMS / "mass_spring_damper.yaml"), "--no-save",
                 "--set", "plan.intervals=30", "--set", "report=null"])
    out = capsys.readouterr().out
    assert code == 0
    assert "assumes  the tracking plant is the controller's own model" in out
    lines = {ln.split()[0]: ln for ln in out.splitlines() if ln.strip()}
    assert "not checked" in lines["max_dq_ratio"] and "no speed limits" in lines["max_dq_ratio"]
    # the status counts checked verdicts only
    assert "all 3 checks passed, 3 not checked" in out


def test_a_refusal_inside_a_stage_names_its_key_not_its_class(monkeypatch):
    import workbench.track as track_mod

    def refuse(*a, **k):
        raise ConfigError("must be in (0, 1], got 2", "retime.margin")

    monkeypatch.setattr(track_mod, "track", refuse)
    res = wb.run(wb.load_problem(PROBLEMS / "mass_spring_damper.yaml",
                                 overrides={"plan.intervals": 30, "report": "null"}))
    assert res.status == "error"
    assert res.error == "track stage: retime.margin: must be in (0, 1], got 2"


def test_one_distinct_optimum_is_singular():
    p = SimpleNamespace(objective=1.0, best_start="linear",
                        starts=[{"start": "linear", "success": True, "objective": 1.0,
                                 "status": "ok"},
                                {"start": "mid", "success": True, "objective": 1.0,
                                 "status": "ok"}],
                        optima=[{"objective": 1.0, "count": 2, "starts": ["linear", "mid"]}])
    line = _starts_line(p)
    assert "1 distinct optimum" in line and "optima" not in line


def test_a_plan_on_its_speed_limit_within_the_solvers_tolerance_passes_and_says_so():
    c = evaluate_checks(problem_from_dict(LIMITED), plan=_plan_of(dq2=4.0 * (1 + 9e-9)))
    dq = c["max_dq_ratio"]
    assert dq["passed"] and "within the solver's tolerance" in dq["detail"]
    over = evaluate_checks(problem_from_dict(LIMITED), plan=_plan_of(dq2=4.0 * (1 + 1.6e-4)))
    assert not over["max_dq_ratio"]["passed"]


def test_a_plan_on_a_position_limit_stays_inside_it():
    """The elbow of the swing-up rides its ±0.3 rad limit: the plan's interpolant (what the
    retimer and the tracker follow) stays inside it, not 1e-4 rad past it, so a position check
    at margin 0 judges the motion, not the solver's tolerance."""
    from workbench.plan import plan
    from workbench.plan.nlp import Q_BACKOFF, q_backoff
    raw = {"model": {"builtin": "two_link_planar"},
           "limits": {"q": {"lower": [-3.2, -0.3], "upper": [3.2, 0.3]}, "tau": {"max": 40.0}},
           "task": {"start": {"q": [-1.5708, 0.0], "dq": [0, 0]},
                    "goal": {"q": [1.5708, 0.0], "dq": [0, 0]}, "duration": 2.0,
                    "objective": {"effort": 1.0}},
           "plan": {"method": "hermite_simpson", "intervals": 40}}
    prob = problem_from_dict(raw)
    p = plan(prob)
    assert p.success
    tr = p.trajectory
    t = np.linspace(tr.t[0], tr.t[-1], 4001)
    q = np.asarray(tr.dense(t)["q"])
    assert (q[1] + 0.3).min() >= 0.0 and (0.3 - q[1]).min() > 0.2
    c = evaluate_checks(prob, plan=p)["min_position_margin"]
    assert c["checked"] and c["passed"] and c["where"] == "theta2 (lower)"
    # the back-off: a fraction of the range, never past the task's own start or goal
    np.testing.assert_allclose(q_backoff(prob.bounds, prob.task), Q_BACKOFF * np.array([6.4, 0.6]))
    at_limit = problem_from_dict(dict(raw, task=dict(raw["task"], start={"q": [-1.5708, -0.3]})))
    assert q_backoff(at_limit.bounds, at_limit.task)[1] == 0.0


def test_a_failed_ratio_shows_the_digits_that_tell_it_from_its_limit():
    from workbench.cli import _checks_table
    checks = {"max_dq_ratio": {"value": 1.0001576802745942, "limit": 1.0, "passed": False,
                               "where": "waist", "when": 0.037, "detail": "", "checked": True}}
    row = _checks_table(checks).splitlines()[-1].split()
    assert row[:4] == ["max_dq_ratio", "1.00016", "1", "FAIL"]


def test_a_force_limit_without_a_tracking_run_is_listed_as_not_checked():
    from workbench.assumptions import verdict_assumptions
    prob = wb.load_problem(PROBLEMS / "two_link_press.yaml",
                           overrides={"track": "null", "checks": "{max_defect: 1.0e-6}"})
    c = evaluate_checks(prob, plan=_plan_of(q1=0.5))
    assert c["max_ee_force"]["checked"] is False and c["max_ee_force"]["limit"] != 60.0
    got = verdict_assumptions(prob, prob.build_model(),
                              SimpleNamespace(checks=c, plan=None, retime_result=None))
    assert [a["text"] for a in got if a["kind"] == "not_checked"] == [
        "max_ee_force is not checked although the model has that limit: no tracking "
        "simulation measures the tool force"]


def test_a_push_on_the_tool_is_an_assumption_of_the_tracking_verdict():
    from types import SimpleNamespace

    from workbench.assumptions import _model_error
    from workbench.problem import load_problem
    p = load_problem(PROBLEMS / "panda_mpc_push.yaml")
    texts = _model_error(p)
    assert any("track.disturbance" in t and "push" in t for t in texts), texts
    assert any("x1.2" in t for t in texts)
    q = SimpleNamespace(track=SimpleNamespace(model_error=None, disturbance=None))
    assert not any("disturbance" in t for t in _model_error(q))


def test_a_starts_record_note_is_an_assumption():
    from types import SimpleNamespace

    from workbench.assumptions import _starts
    res = SimpleNamespace(plan=SimpleNamespace(starts=[
        {"start": "linear", "success": True, "note": "plan.workers 64 is more than the 2 usable "
                                                      "core(s); 2 process(es) solved the starts"},
        {"start": "seed", "success": False, "status": "refused: no path in 5 s"}]))
    got = _starts(res)
    assert any("plan.workers 64" in t for t in got)
    assert any("seed failed: refused: no path" in t for t in got)
