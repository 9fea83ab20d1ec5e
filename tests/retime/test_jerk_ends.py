"""Jerk-limited retime (issue 30): rest to rest means s̈ = 0 (so q̈ = 0) at both ends and the
jerk limit holds there too; on a straight joint-space line the duration is the exact line
optimum (ruckig on one axis with the tightest scaled limits), computed in milliseconds."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from workbench.problem import problem_from_dict
from workbench.retime import retime
from workbench.retime.path import waypoint_path
from workbench.retime.timelaw import joint_motion

from support import two_link  # noqa: E402

ruckig = pytest.importorskip("ruckig")
ROOT = Path(__file__).resolve().parents[2]


def line_optimum(q0, q1, v, a, j) -> float:
    """ruckig's time-optimal rest-to-rest motion of λ ∈ [0, 1] on q = q0 + λ (q1 − q0)."""
    D = np.abs(np.asarray(q1, float) - np.asarray(q0, float))
    mv = D > 0
    inp = ruckig.InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [1.0]
    inp.current_velocity = inp.target_velocity = [0.0]
    inp.current_acceleration = inp.target_acceleration = [0.0]
    inp.max_velocity = [float(np.min(np.asarray(v, float)[mv] / D[mv]))]
    inp.max_acceleration = [float(np.min(np.asarray(a, float)[mv] / D[mv]))]
    inp.max_jerk = [float(np.min(np.asarray(j, float)[mv] / D[mv]))]
    tr = ruckig.Trajectory(1)
    assert ruckig.Ruckig(1).calculate(inp, tr) in (ruckig.Result.Working, ruckig.Result.Finished)
    return tr.duration


def ends_hold(prob, r, J):
    """q̈ of the time law at both ends, and max |q̈(t)| / (J t) over the first and last 20 ms
    (from rest, |q̈(t)| ≤ J t is the jerk limit across the end, the rest state included)."""
    path = waypoint_path(prob, prob.build_model())
    T = r.duration
    h = np.linspace(1e-6, 0.02, 400)
    out = []
    for t in (h, T - h):
        s, sd, sdd, sddd = r.law.eval(t)
        _, _, ddq, _ = joint_motion(path, s, sd, sdd, sddd)
        out.append(np.max(np.abs(ddq) / (np.asarray(J, float)[:, None] * h[None, :])))
    s, sd, sdd, _ = r.law.eval(np.array([0.0, T]))
    _, _, ddq_end, _ = joint_motion(path, s, sd, sdd)
    return np.max(np.abs(ddq_end)), max(out)


PANDA_DDQ = [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]
PANDA_DDDQ = [750.0, 375.0, 500.0, 625.0, 750.0, 1000.0, 1000.0]


def panda_line(q0, q1, N=100):
    return problem_from_dict({
        "model": {"urdf": str(ROOT / "robots" / "panda.urdf"), "tip": "panda_hand_tcp",
                  "lock": {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}},
        "limits": {"ddq": {"max": PANDA_DDQ}, "dddq": {"max": PANDA_DDDQ}},
        "task": {"start": {"q": q0}, "goal": {"q": q1}, "duration": 2.0},
        "retime": {"method": "ocp", "path": "waypoints", "gridpoints": N,
                   "constraints": ["dq", "ddq", "dddq"]}})


@pytest.mark.parametrize("q0,q1", [
    ([0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8], [1.5, 0.3, 0.5, -1.2, 0.6, 2.2, -0.3]),
    ([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8], [0.2, -0.2, 0.1, -2.0, 0.1, 2.1, 0.9])])
def test_panda_straight_line_is_the_exact_line_optimum_in_milliseconds(q0, q1):
    prob = panda_line(q0, q1)
    model = prob.build_model()
    retime(prob, model=model)           # (the first call builds the model's functions)
    r = retime(prob, model=model)
    L = model.limits
    T_star = line_optimum(q0, q1, L.dq_max, L.ddq_max, L.dddq_max)
    assert r.duration == pytest.approx(T_star, rel=5e-3)
    assert r.duration >= T_star * (1 - 1e-6)        # never shorter than any true motion
    assert r.solve_s < 0.05 and r.total_s < 0.5     # (the OCP took seconds)
    assert r.dense_excess == []
    assert r.stats["max_ratio"]["dddq"] <= 1.0 + 1e-6
    ddq0, ratio = ends_hold(prob, r, L.dddq_max)
    assert ddq0 < 1e-9 and ratio <= 1.0 + 1e-6


def test_the_ocp_on_a_line_is_never_shorter_than_the_line_optimum(monkeypatch):
    """The path-following OCP (as on a curved path; the line shortcut off): s̈ = 0 at the
    rest ends, so no motion shorter than every true jerk-limited one."""
    import workbench.retime.methods as methods
    monkeypatch.setattr(methods, "_run_line", lambda prob: (None, "off"), raising=False)
    J = [60.0, 60.0]
    p = problem_from_dict({
        "model": {"builtin": "two_link_planar"},
        "limits": {"dq": {"max": [2.0, 3.0]}, "ddq": {"max": [8.0, 8.0]}, "dddq": {"max": J}},
        "task": {"start": {"q": [0.0, 0.0]}, "goal": {"q": [1.0, -0.6]}, "duration": 1.0},
        "retime": {"method": "ocp", "path": "waypoints", "gridpoints": 100,
                   "constraints": ["dq", "ddq", "dddq"]}})
    r = retime(p)
    assert r.stats["time_law"] == "c1_quadratic"
    T_star = line_optimum([0, 0], [1.0, -0.6], [2, 3], [8, 8], J)
    # never shorter than a true motion; within 0.5 % of the optimum (the grid graded
    # towards the rest ends, jerk.rest_end_grid)
    assert T_star * (1 - 1e-3) <= r.duration <= T_star * 1.005
    ddq0, ratio = ends_hold(p, r, J)
    assert ddq0 < 1e-6 and ratio <= 1.01
    assert r.dense_excess == []
    # the jerk of the time law at the grid's times, the ends of the end phases included
    path = waypoint_path(p, p.build_model())
    s, sd, sdd, sddd = r.law.eval(r.law.t_grid)
    _, _, _, dddq = joint_motion(path, s, sd, sdd, sddd, want_jerk=True)
    assert np.max(np.abs(dddq) / np.asarray(J, float)[:, None]) <= 1.01


def test_a_curved_jerk_limited_path_leaves_and_reaches_rest_at_zero_acceleration():
    J = [50.0, 50.0]
    p = two_link("ocp", constraints=("dq", "ddq", "tau", "dddq"), gridpoints=60,
                 limits={"dddq": {"max": J}})
    r = retime(p)
    assert r.stats["time_law"] == "c1_quadratic"
    ddq0, ratio = ends_hold(p, r, J)
    assert ddq0 < 1e-6 and ratio <= 1.01
    assert r.stats["max_ratio"]["dddq"] <= 1.01
    assert not [e for e in r.dense_excess if e["limit"] == "jerk"]


def test_a_line_whose_torque_binds_goes_to_the_ocp():
    """ruckig knows no torques: where its motion leaves a torque row the OCP decides."""
    p = problem_from_dict({
        "model": {"builtin": "two_link_planar"},
        "limits": {"dq": {"max": [2.0, 3.0]}, "ddq": {"max": [8.0, 8.0]}, "dddq": {"max": 60.0},
                   "tau": {"max": 21.0}},
        "task": {"start": {"q": [0.0, 0.0]}, "goal": {"q": [1.0, -0.6]}, "duration": 1.0},
        "retime": {"method": "ocp", "path": "waypoints", "gridpoints": 40,
                   "constraints": ["dq", "ddq", "tau", "dddq"]}})
    r = retime(p)
    assert r.stats["time_law"] == "c1_quadratic"
    assert "leaves tau" in r.stats["line"]
    assert r.stats["max_ratio"]["tau"] <= 1.01
