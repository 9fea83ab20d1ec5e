"""The retimed samples against their own derivatives and against pinocchio's inverse
dynamics, and the dense check's refinement (an excess is refined away or reported in
``Retimed.dense_excess``), on example-robot-data's double pendulum (tests/data/robots,
unedited, limits from the problem) and on a shipped arm."""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

import workbench as wb
from workbench.retime import DENSE_FACTOR, retime
from workbench.retime.path import TrajectoryPath

pin = pytest.importorskip("pinocchio")

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data"

from support import example_plan  # noqa: E402


@lru_cache(maxsize=None)
def planned(name: str):
    """(problem, model, plan) of tests/data/<name>.yaml, planned once per process."""
    from workbench.plan import plan
    prob = wb.load_problem(DATA / f"{name}.yaml")
    model = prob.build_model()
    return prob, model, plan(prob, model=model)


def pin_model(urdf: Path):
    return pin.buildModelFromUrdf(str(urdf))


def rnea(pm, q, dq, ddq) -> np.ndarray:
    """pinocchio's τ = M q̈ + C q̇ + g at every column, plus the URDF's viscous damping
    (pinocchio's RNEA leaves ``model.damping`` out; the workbench model has it)."""
    data = pm.createData()
    tau = np.column_stack([pin.rnea(pm, data, q[:, k], dq[:, k], ddq[:, k])
                           for k in range(q.shape[1])])
    return tau + np.asarray(pm.damping)[:, None] * dq


def secant(t, v) -> np.ndarray:
    """d v / dt of samples: central between the neighbours, one-sided at the ends."""
    out = np.empty_like(v)
    out[:, 1:-1] = (v[:, 2:] - v[:, :-2]) / (t[2:] - t[:-2])
    out[:, 0] = (v[:, 1] - v[:, 0]) / (t[1] - t[0])
    out[:, -1] = (v[:, -1] - v[:, -2]) / (t[-1] - t[-2])
    return out


def test_stored_acceleration_and_torque_are_those_of_the_stored_motion():
    """Falling from upright the path leaves rest with p' = 0 and s̈ ~ 10⁴ on grid intervals
    shorter than a sample period: q̈ at the instant t = 0 is 0 while the stored velocities
    say −561 and 1051 rad/s².  The stored q̈ is d(q̇)/dt of the stored q̇, ends included,
    and the stored τ the inverse dynamics of the stored (q, q̇, q̈), by the model's own and
    by pinocchio's."""
    prob, model, pl = planned("double_pendulum_drop")
    r = retime(prob, model=model, path=pl.trajectory)
    tr = r.trajectory
    fd = secant(tr.t, tr.dq)
    scale = np.max(np.abs(fd))
    assert scale > 100.0                                  # the motion does accelerate hard
    assert np.max(np.abs(tr.ddq - fd)) <= 1e-9 * scale
    assert np.allclose(tr.ddq[:, 0], fd[:, 0], rtol=1e-9, atol=1e-9)        # at t = 0 too
    assert np.abs(tr.ddq[:, 0]).max() > 100.0
    # np.gradient agrees where the samples are equally spaced (all but the last one, at T)
    g = np.gradient(tr.dq, tr.t, axis=1)
    assert np.max(np.abs(tr.ddq[:, :-2] - g[:, :-2])) <= 1e-6 * scale
    own = np.asarray(model.inverse_dynamics.map(tr.t.size)(tr.q, tr.dq, tr.ddq))
    assert np.allclose(tr.tau, own, rtol=1e-9, atol=1e-9)
    oracle = rnea(pin_model(DATA / "robots" / "double_pendulum.urdf"), tr.q, tr.dq, tr.ddq)
    assert np.allclose(tr.tau, oracle, rtol=1e-7, atol=1e-9)
    # the dense sampler gives the same values at the sample times
    s = tr.sample(tr.t[:50])
    assert np.allclose(s.ddq, tr.ddq[:, :50], rtol=1e-9, atol=1e-9 * scale)
    assert np.allclose(s.tau, tr.tau[:, :50], rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("name", ["double_pendulum_drop", "double_pendulum_swingup"])
def test_dense_check_excess_is_refined_away(name):
    """Both problems exceeded the torque limit between grid points (by 164 % and 4.6 %);
    the stage refines until every limit holds within 1 % at every instant, checked here by
    pinocchio along the time law at DENSE_FACTOR × 4 instants per grid interval."""
    prob, model, pl = planned(name)
    r = retime(prob, model=model, path=pl.trajectory)
    assert r.dense_excess == []
    assert max(r.max_violation.values()) <= 0.01
    law = r.law
    tg = law.t_grid
    f = np.arange(4 * DENSE_FACTOR) / (4 * DENSE_FACTOR)
    t = np.append((tg[:-1, None] + np.diff(tg)[:, None] * f).ravel(), tg[-1])
    s, sd, sdd, _ = law.eval(t)
    p, dp, ddp = TrajectoryPath(pl.trajectory).derivs(s)
    tau = rnea(pin_model(DATA / "robots" / "double_pendulum.urdf"), p, dp * sd, dp * sdd + ddp * sd**2)
    lim = prob.retime.margin * np.asarray(model.limits.tau_max, float)[:, None]
    assert np.max(np.abs(tau) / lim) <= 1.01


def test_an_excess_left_over_is_reported_with_limit_joint_time_and_size(monkeypatch):
    """Without the refinement passes the drop keeps a 1.4 % torque excess: it is in
    ``dense_excess`` (the pipeline fails the run on it), never a silent pass."""
    from workbench.retime import stage
    monkeypatch.setattr(stage, "REFINE_PASSES", 0)
    monkeypatch.setattr(stage, "BACKOFF_PASSES", 0)
    prob, model, pl = planned("double_pendulum_drop")
    r = retime(prob, model=model, path=pl.trajectory)
    assert r.dense_excess, r.max_violation
    worst = r.dense_excess[0]
    assert set(worst) == {"limit", "joint", "t", "excess"}
    assert worst["limit"] == "tau" and worst["joint"] in model.joint_names
    assert 0.0 <= worst["t"] <= r.duration
    assert worst["excess"] == pytest.approx(r.max_violation["tau"])
    assert all(e["excess"] > stage.DENSE_TOLERANCE for e in r.dense_excess)


@pytest.mark.xdist_group("example-arm3_min_time")
@pytest.mark.parametrize("case", ["double_pendulum_swingup", "arm3_min_time"])
def test_pinocchio_on_the_stored_samples_keeps_the_limit(case):
    """pinocchio's RNEA of the stored (q, q̇, d(q̇)/dt) stays within margin × τ_max (× 1.01):
    the tracker is fed what the limits were checked on."""
    if case == "arm3_min_time":
        prob, model, pl = example_plan(case)
        urdf = ROOT / "problems" / "robots" / "arm3.urdf"
    else:
        prob, model, pl = planned(case)
        urdf = DATA / "robots" / "double_pendulum.urdf"
    r = retime(prob, model=model, path=pl.trajectory)
    tr = r.trajectory
    tau = rnea(pin_model(urdf), tr.q, tr.dq, np.gradient(tr.dq, tr.t, axis=1))
    lim = prob.retime.margin * np.asarray(model.limits.tau_max, float)[:, None]
    assert np.max(np.abs(tau) / lim) <= 1.01


def test_a_re_solve_that_fails_keeps_the_last_solution_and_reports_its_excess(monkeypatch):
    from workbench.errors import InfeasiblePathError
    from workbench.retime import stage
    calls = []
    real = stage.raise_if_infeasible

    def second_fails(*a, **k):
        calls.append(1)
        if len(calls) > 1:
            raise InfeasiblePathError("path infeasible at grid point 3 (made up)")
        return real(*a, **k)

    monkeypatch.setattr(stage, "raise_if_infeasible", second_fails)
    prob, model, pl = planned("double_pendulum_drop")
    r = retime(prob, model=model, path=pl.trajectory)
    assert len(calls) == 2
    assert "made up" in r.stats["dense_refine"]["stopped"]
    assert r.dense_excess and r.dense_excess[0]["limit"] == "tau"
    assert r.dense_excess[0]["excess"] == pytest.approx(r.max_violation["tau"])


def test_a_press_window_excess_is_backed_off(problems_dir):
    """two_link_press retimed (defaults: margin 1, every limit) on its planned path: the
    tool force steps on at the window's start and τ exceeded its limit by 117 % between grid
    points; the back-off at that interval's ends brings it within 1 %."""
    from workbench.plan import plan
    prob = wb.load_problem(problems_dir / "two_link_press.yaml")
    model = prob.build_model()
    r = retime(prob, model=model, path=plan(prob, model=model).trajectory)
    assert r.dense_excess == [] and max(r.max_violation.values()) <= 0.01
    assert r.stats["dense_refine"]["backed_off_points"] > 0
