"""Tasks no stage can meet are refused before that stage, naming the key and what to change
(issue 12): a joint that must move further than its speed (and acceleration) limit allows in
the time given (checked before the plan is built), and a reference too fast for the tracker's
rate (checked before the simulation). Against closed forms; and the bound is tight: just
above it the task is planned, and at the suggested rate the tracker follows."""
from __future__ import annotations

import numpy as np
import pytest

import workbench as wb
from workbench.plan import plan
from workbench.track import track
from support import make
from workbench.problem import problem_from_dict
from workbench.trajectory import Trajectory


def _task(T, dq=1.0, ddq=None, waypoints=None, duration=None):
    lim = {"dq": {"max": dq}, "tau": {"max": 200.0}}
    if ddq is not None:
        lim["ddq"] = {"max": ddq}
    task = {"start": {"q": [0.0, 0.0], "dq": 0.0}, "goal": {"q": [3.0, 0.5], "dq": 0.0},
            "duration": duration if duration is not None else T}
    if waypoints:
        task["waypoints"] = waypoints
    return problem_from_dict(make(limits=lim, task=task,
                                  plan={"method": "hermite_simpson", "intervals": 30}))


def _refusal(problem) -> str:
    with pytest.raises(wb.ConfigError) as exc:
        plan(problem)
    return str(exc.value)


def test_speed_limit_too_low_for_the_duration():
    msg = _refusal(_task(2.0))                      # 3 rad at 1 rad/s needs 3 s
    assert msg.startswith("task.duration: joint 'theta1' must move 3 rad")
    assert "needs at least 3 s" in msg and "raise task.duration to at least 3.03 s" in msg


def test_rest_to_rest_with_an_acceleration_limit():
    # d = 3 > v²/a = 0.5: T = d/v + v/a = 3.5 s (accelerate, cruise, brake)
    msg = _refusal(_task(3.2, ddq=2.0))
    assert "|ddq| <= 2" in msg and "needs at least 3.5 s" in msg
    # d = 3 < v²/a with v = 10: bang-bang, T = 2 sqrt(d/a) = 2.449 s
    msg = _refusal(_task(2.3, dq=10.0, ddq=2.0))
    assert "needs at least 2.449 s" in msg


def test_a_waypoint_too_early_and_a_free_duration_too_short():
    msg = _refusal(_task(5.0, waypoints=[{"t": 1.0, "q": [2.0, 0.2]}]))
    assert msg.startswith("task.waypoints:") and "between t = 0 s and t = 1 s" in msg
    msg = _refusal(_task(None, duration={"free": True, "min": 0.5, "max": 2.5, "guess": 2.0}))
    assert msg.startswith("task.duration.max:") and "raise task.duration.max" in msg


def test_just_above_the_bound_the_task_is_planned():
    p = plan(_task(3.5 * 1.05, ddq=2.0))
    assert p.success
    assert np.abs(p.trajectory.dq).max() <= 1.0 + 1e-6


def _fast_reference(duration):
    """A quintic rest-to-rest of 3 rad on the two-link arm in ``duration`` s."""
    t = np.linspace(0, duration, 201)
    s = t / duration
    p = 10 * s**3 - 15 * s**4 + 6 * s**5
    dp = (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    ddp = (60 * s - 180 * s**2 + 120 * s**3) / duration**2
    d = np.array([3.0, 1.0])[:, None]
    return Trajectory(t, d * p, d * dp, d * ddp, None)


def test_a_reference_too_fast_for_the_rate_is_refused_and_the_suggested_rate_tracks():
    # peak speed 1.875 d / T = 281 rad/s: 0.279 rad over the tick at its peak, 1 kHz
    ref = _fast_reference(0.02)
    prob = problem_from_dict(make(track={"controller": "computed_torque", "rate": 1000,
                                         "settle": 0.0}))
    with pytest.raises(wb.ConfigError) as exc:
        track(prob, ref)
    msg = str(exc.value)
    assert msg.startswith("track.rate: the reference moves joint 'theta1' by 0.279 rad in one tick")
    rate = float(msg.split("Raise track.rate to at least ")[1].split(" Hz")[0])
    assert rate == pytest.approx(1000 * 0.2794 / 0.02, rel=0.01)
    fast = problem_from_dict(make(track={"controller": "computed_torque", "rate": rate,
                                         "settle": 0.0}))
    out = track(fast, ref)
    err = np.abs(out.trajectory.q - out.trajectory.extra["q_ref"]).max()
    assert err < 0.02


def _holding(tau_max, retime=True):
    from workbench.plan.guess import check_holdable
    from workbench.plan.ocp import OCP
    d = make(limits={"tau": {"max": list(tau_max)}},
             task={"start": {"q": [0.3, 0.2], "dq": 0.0}, "goal": {"q": [1.0, 1.0], "dq": 0.0},
                   "duration": 2.0})
    if retime:
        d["retime"] = {"path": "plan", "constraints": ["dq", "tau"], "margin": 0.85}
        d["limits"]["dq"] = {"max": 5.0}
    prob = problem_from_dict(d)
    check_holdable(OCP(prob, prob.build_model().friction_reserve()))


def test_an_end_pose_the_margined_torque_cannot_hold_is_refused():
    m = wb.build_model({"builtin": "two_link_planar"})
    g = np.max([np.abs(np.asarray(m.g(q)).ravel()) for q in ([0.3, 0.2], [1.0, 1.0])], axis=0)
    _holding(g / 0.85 * 1.02)                          # holds: nothing raised
    with pytest.raises(wb.ConfigError, match=r"^retime\.margin: holding task\.(start|goal)\.q "
                                             r"at rest needs .*raise retime\.margin"):
        _holding(g / 0.85 * 0.98)
    _holding(g * 1.02, retime=False)                   # no retime: the plan's own limit
    with pytest.raises(wb.ConfigError, match=r"^limits\.tau\.max: holding"):
        _holding(g * 0.98, retime=False)
