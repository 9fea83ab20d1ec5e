"""The retime stage (workbench.retime.stage) against its oracles: the trapezoidal profile,
the minimum-time plan, toppra vs the OCP, jerk limits, and the limits re-checked by inverse
dynamics on dense samples."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import workbench as wb
from workbench.errors import ConfigError, InfeasiblePathError
from workbench.problem import problem_from_dict
from workbench.retime import DENSE_FACTOR, TimeLaw, retime
from workbench.trajectory import Trajectory

ROOT = Path(__file__).resolve().parents[2]
METHODS = ["toppra", "ocp"]


from support import example_plan, two_link  # noqa: E402  (the shared two-link waypoint problem)


def dense_times(r: "wb.retime.Retimed") -> np.ndarray:
    tg = r.phase["t"]
    f = np.arange(DENSE_FACTOR) / DENSE_FACTOR
    return np.append((tg[:-1, None] + np.diff(tg)[:, None] * f).ravel(), tg[-1])


def recomputed_tau(model, traj: Trajectory, t) -> np.ndarray:
    """Actuator torque by the model's own (CasADi) inverse dynamics, independent of the stage."""
    s = traj.sample(t)
    if "f_env" in s.extra:
        return np.asarray(model.inverse_dynamics_ext(s.q, s.dq, s.ddq, s.extra["f_env"]))
    return np.asarray(model.inverse_dynamics(s.q, s.dq, s.ddq))


# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("goal,vmax,amax", [([2.0, -1.0], [2.0, 3.0], [5.0, 4.0]),     # cruise
                                            ([0.4, -0.2], [2.0, 3.0], [5.0, 4.0])])    # no cruise
def test_straight_line_is_the_trapezoid(method, goal, vmax, amax):
    p = problem_from_dict({
        "model": {"builtin": "two_link_planar"},
        "limits": {"dq": {"max": vmax}, "ddq": {"max": amax}},
        "task": {"start": {"q": [0.0, 0.0]}, "goal": {"q": goal}, "duration": 1.0},
        "retime": {"method": method, "path": "waypoints", "gridpoints": 1000,
                   "constraints": ["dq", "ddq"]}})
    d = np.abs(goal)                    # the line q = λ goal, λ in [0, 1]
    v, a = np.min(np.array(vmax) / d), np.min(np.array(amax) / d)
    T = 1 / v + v / a if v * v / a < 1 else 2 * np.sqrt(1 / a)
    r = retime(p)
    assert r.duration == pytest.approx(T, rel=1e-3)
    assert max(r.max_violation.values()) < 1e-6


@pytest.mark.xdist_group("example-arm3_min_time")
def test_arm3_toppra_matches_the_minimum_time_plan_and_the_ocp(problems_dir):
    p, _, pl = example_plan("arm3_min_time")    # shared with test_plan and test_checks
    assert pl.success
    r = retime(p, path=pl.trajectory)
    # the plan is optimal over all paths, toppra over this one: never much shorter
    assert -0.01 <= r.duration / pl.T - 1 <= 0.02
    p_ocp = wb.load_problem(problems_dir / "arm3_min_time.yaml", overrides={"retime.method": "ocp"})
    r_ocp = retime(p_ocp, path=pl.trajectory)
    assert r_ocp.duration == pytest.approx(r.duration, rel=0.01)
    model = p.build_model()
    for rr in (r, r_ocp):
        tau = recomputed_tau(model, rr.trajectory, dense_times(rr))
        assert np.max(np.abs(tau) / model.limits.tau_max[:, None]) <= 1.01


def test_jerk_limit_ocp_is_slower_and_keeps_its_jerk():
    G = 100                    # (200 took 3x as long; at 100 the limit binds the same way)
    free = retime(two_link("ocp", gridpoints=G))
    J = 50.0
    r = retime(two_link("ocp", constraints=("dq", "ddq", "tau", "dddq"), gridpoints=G,
                        limits={"dddq": {"max": J}}))
    assert r.stats["time_law"] == "c1_quadratic"
    assert r.duration > free.duration * 1.005
    assert r.stats["max_ratio"]["dddq"] == pytest.approx(1.0, abs=0.01)   # the limit binds
    assert r.max_violation["dddq"] < 1e-3
    # independently: finite differences of q̈ on samples 10× denser than the grid
    t = np.linspace(0, r.duration, 10 * G * 2)
    ddq = r.trajectory.sample(t).ddq
    jerk = np.diff(ddq, axis=1) / np.diff(t)
    assert np.max(np.abs(jerk)) <= J * 1.01


def test_toppra_rejects_jerk_limits():
    with pytest.raises(ConfigError, match="dddq"):
        two_link("toppra", constraints=("dq", "dddq"))


@pytest.mark.parametrize("method", METHODS)
def test_torque_within_margin_on_dense_samples_with_a_tool_load(method):
    p = two_link(method, margin=0.85, task={"ee_load": {"force": [0.0, -15.0]}},
                 limits={"dq": {"max": 10.0}, "ddq": {"max": 100.0}, "tau": {"max": 40.0}})
    r = retime(p)
    model = p.build_model()
    t = dense_times(r)
    s = r.trajectory.sample(t)
    f_env = np.tile([[0.0], [15.0]], (1, t.size))            # the world pushes back on the tool
    assert np.allclose(s.extra["f_env"], f_env)
    tau = np.asarray(model.inverse_dynamics_ext(s.q, s.dq, s.ddq, f_env))
    ratio = np.abs(tau) / (0.85 * model.limits.tau_max[:, None])
    assert ratio.max() <= 1.01
    assert ratio.max() > 0.99                                  # torque is what limits it
    assert np.allclose(np.abs(s.dq) / (0.85 * model.limits.dq_max[:, None]) <= 1.01, True)
    assert r.trajectory.meta["margin"] == 0.85 and r.method == method


def test_damping_is_handled():
    p = two_link(params={"b1": 2.0, "b2": 1.5})
    r = retime(p)
    assert r.stats["damping"].startswith("tangent")
    model = p.build_model()
    tau = recomputed_tau(model, r.trajectory, dense_times(r))   # includes ∂F/∂q̇
    assert np.max(np.abs(tau) / model.limits.tau_max[:, None]) <= 1.01
    r_ocp = retime(two_link("ocp", params={"b1": 2.0, "b2": 1.5}))   # exact in ṡ
    assert r_ocp.duration == pytest.approx(r.duration, rel=0.01)
    assert r.duration > retime(two_link()).duration   # damping costs torque here


def test_phase_plane_data():
    r = retime(two_link(gridpoints=200))
    ph = r.phase
    n = 200
    assert ph["s"].shape == ph["mvc"].shape == ph["sd"].shape == ph["active"].shape == (n,)
    assert ph["K"].shape == (n, 2)
    x = ph["sd"] ** 2
    assert np.all(x >= ph["K"][:, 0] - 1e-6) and np.all(x <= ph["K"][:, 1] * (1 + 1e-6) + 1e-9)
    assert np.all(ph["sd"] <= ph["mvc"] * (1 + 1e-6) + 1e-9)
    names = {a for a in ph["active"] if a}
    assert names and all(a.split("[")[0] in ("dq", "ddq", "tau") for a in names)
    assert np.mean(ph["active"] != "") > 0.8            # time-optimal: some limit nearly everywhere
    assert ph["t"][-1] == pytest.approx(r.duration)
    import json
    json.dumps(r.stats)


def test_sampled_at_the_rate_and_consistent():
    p = two_link()
    r = retime(p, rate=500.0)
    t = r.trajectory.t
    assert t[0] == 0 and t[-1] == pytest.approx(r.duration)
    assert np.allclose(np.diff(t)[:-1], 1 / 500.0)
    q = r.trajectory.q
    assert np.allclose(q[:, 0], [-0.5, 0.3]) and np.allclose(q[:, -1], [1.5, -0.8])
    # q̇ integrates to q (the samples are one consistent motion)
    dq_num = np.gradient(q, t, axis=1)
    assert np.max(np.abs(dq_num[:, 2:-2] - r.trajectory.dq[:, 2:-2])) < 2e-2
    assert r.trajectory.tau.shape == (2, t.size)
    assert r.total_s >= r.solve_s > 0


def test_time_law_equals_toppra_const_accel_parametrizer():
    rng = np.random.default_rng(1)
    import toppra
    from toppra.parametrizer import ParametrizeConstAccel
    s = np.linspace(0, 1, 41)
    x = rng.uniform(0.5, 2.0, s.size)
    x[0] = 0.0
    path = toppra.SplineInterpolator(np.linspace(0, 1, 5), rng.normal(size=(5, 2)))
    ref = ParametrizeConstAccel(path, s, np.sqrt(x))
    law = TimeLaw(s, x, np.zeros(40))
    assert law.duration == pytest.approx(ref.duration, rel=1e-12)
    t = np.linspace(0, law.duration, 333)
    s_ref, sd_ref, _ = ref._eval_params(t)
    s_me, sd_me, _, _ = law.eval(t)
    assert np.allclose(s_me, s_ref, atol=1e-12) and np.allclose(sd_me, sd_ref, atol=1e-12)


def test_nonzero_end_velocities_along_the_path():
    # a straight line: the end velocities must be along it
    p = problem_from_dict({
        "model": {"builtin": "two_link_planar"},
        "limits": {"dq": {"max": [2.0, 3.0]}, "ddq": {"max": [5.0, 4.0]}},
        "task": {"start": {"q": [0.0, 0.0], "dq": [0.4, -0.2]},
                 "goal": {"q": [2.0, -1.0], "dq": [1.0, -0.5]}, "duration": 2.0},
        "retime": {"path": "waypoints", "gridpoints": 400, "constraints": ["dq", "ddq"]}})
    r = retime(p)
    assert np.allclose(r.trajectory.dq[:, 0], [0.4, -0.2], atol=1e-6)
    assert np.allclose(r.trajectory.dq[:, -1], [1.0, -0.5], atol=1e-6)
    assert r.stats["sd_start"] > 0 and r.stats["sd_end"] > 0


def test_start_velocity_beyond_the_limit_names_grid_point_and_constraint():
    # within the joint limit (2 rad/s) but beyond margin × limit (1 rad/s)
    p = two_link(margin=0.5, task={"start": {"q": [0.0, 0.0], "dq": [1.5, -0.75]},
                                   "goal": {"q": [2.0, -1.0], "dq": [0, 0]}, "waypoints": []})
    with pytest.raises(InfeasiblePathError, match=r"grid point 0 .*dq\[0\]"):
        retime(p)


def test_holding_the_start_against_gravity_beyond_the_torque_limit():
    p = two_link(limits={"tau": {"max": 10.0}},
                 task={"start": {"q": [0.0, 0.0], "dq": [0, 0]}, "waypoints": []})
    with pytest.raises(InfeasiblePathError, match=r"grid point 0 .*tau\[0\]"):
        retime(p)


def test_force_beyond_the_torque_limit_mid_path_names_the_grid_point():
    # two decoupled unit masses; only y moves, so along the path nothing can balance a push on x
    p = problem_from_dict({
        "model": {"lagrangian": {"coordinates": ["x", "y"], "kinetic": "0.5*dx^2 + 0.5*dy^2",
                                 "potential": "0", "tip": ["x", "y"]}},
        "limits": {"tau": {"max": 5.0}, "dq": {"max": 2.0}},
        "task": {"start": {"q": [0.0, 0.0]}, "goal": {"q": [0.0, 1.0]}, "duration": 1.0,
                 "ee_load": {"t": [0.0, 0.4, 0.5, 0.6, 1.0],
                             "force": [[0, 0], [0, 0], [20.0, 0], [0, 0], [0, 0]]}},
        "retime": {"path": "waypoints", "gridpoints": 101, "constraints": ["dq", "tau"]}})
    with pytest.raises(InfeasiblePathError) as exc:
        retime(p)
    msg = str(exc.value)
    assert "tau[0]" in msg
    i = int(msg.split("grid point ")[1].split()[0])
    assert 40 < i < 50          # the load exceeds 5 N from t = 0.41 s on (s = t here)


def test_underactuated_models_refuse_torque_limits():
    raw = {
        "model": {"builtin": "acrobot"}, "limits": {"tau": {"max": 10.0}, "dq": {"max": 3.0}},
        "task": {"start": {"q": [0.0, 0.0]}, "goal": {"q": [0.5, 0.5]}, "duration": 1.0},
        "retime": {"path": "waypoints", "constraints": ["dq", "tau"]}}
    # refused when the file loads (before planning) ...
    with pytest.raises(ConfigError, match="retime.*underactuated"):
        problem_from_dict(raw)
    # ... and by the retimer itself when it is handed such a model anyway
    p = problem_from_dict({**raw, "retime": None})
    p.retime = type(_stage_spec())(path="waypoints", constraints=["dq", "tau"])
    with pytest.raises(ConfigError, match="fully actuated"):
        retime(p)


def _stage_spec():
    return two_link().retime


def test_plan_path_needs_a_trajectory():
    p = problem_from_dict({
        "model": {"builtin": "two_link_planar"}, "limits": {"dq": {"max": 2.0}},
        "task": {"start": {"q": [0.0, 0.0]}, "goal": {"q": [0.5, 0.5]}, "duration": 1.0},
        "retime": {"path": "plan", "constraints": ["dq"]}})
    with pytest.raises(ConfigError, match="retime.path"):
        retime(p)


def test_plan_path_carries_the_plan_force_profile():
    """A planned trajectory's extra["f_env"] (e.g. a press window) is read at s = plan time."""
    from scipy.interpolate import CubicSpline
    tk = np.linspace(0, 2.0, 41)
    sp = CubicSpline([0, 1, 2], np.array([[1.5708, 0.8, 0.6], [-2.2143, -1.6, -1.2]]), axis=1,
                     bc_type="clamped")
    f = np.zeros((2, tk.size))
    f[1, tk >= 1.2] = 40.0                          # the plate pushes up on the tool
    traj = Trajectory(tk, sp(tk), sp(tk, 1), sp(tk, 2), extra={"f_env": f})
    p = problem_from_dict({
        "model": {"builtin": "two_link_planar"}, "limits": {"tau": {"max": 80.0}, "dq": {"max": 3.0}},
        "task": {"start": {"q": [1.5708, -2.2143], "dq": [0, 0]}, "goal": {"dq": [0, 0]},
                 "duration": 2.0},
        "retime": {"path": "plan", "gridpoints": 200, "constraints": ["dq", "tau"]}})
    r = retime(p, path=traj)
    model = p.build_model()
    end = r.trajectory.sample([r.duration])
    assert np.allclose(end.extra["f_env"][:, 0], [0.0, 40.0])
    q = end.q[:, 0]
    assert np.allclose(end.dq[:, 0], 0.0, atol=1e-9)
    # at rest: g − Jᵀ f + M q̈, q̈ the mean over the last sample period (q̇ → 0 from it)
    hold = (np.asarray(model.g(q)).ravel() - np.asarray(model.J(q)).T @ np.array([0.0, 40.0])
            + np.asarray(model.M(q)) @ end.ddq[:, 0])
    assert np.allclose(end.tau[:, 0], hold, atol=1e-6)
    tau = recomputed_tau(model, r.trajectory, dense_times(r))
    assert np.max(np.abs(tau) / 80.0) <= 1.01


def test_jerk_limit_holds_on_a_planned_path_whose_third_derivative_jumps():
    """The plan's q̈ has kinks at its knots: the jerk rows sit on both sides of each."""
    from workbench.plan import plan
    p = wb.load_problem(ROOT / "problems" / "two_link_swingup.yaml",
                     overrides={"retime.method": "ocp", "retime.constraints": "[dq, tau, dddq]",
                                "limits.dddq.max": 200, "plan.intervals": 40,
                                "retime.gridpoints": 200})
    pl = plan(p)
    r = retime(p, path=pl.trajectory)
    assert r.max_violation["dddq"] < 0.01


def test_check_samples_fill_every_grid_interval_to_the_dense_factor():
    from workbench.retime.timelaw import check_times
    r = retime(two_link(gridpoints=120))
    t_out = r.trajectory.t
    extra = check_times(r.law, t_out, DENSE_FACTOR)
    tg = r.law.t_grid
    allt = np.concatenate([t_out, extra])
    counts = np.bincount(np.clip(np.searchsorted(tg, allt, side="right") - 1, 0, tg.size - 2))
    assert counts.size == tg.size - 1 and counts.min() >= DENSE_FACTOR
    assert r.stats["dense_samples"] == allt.size
    assert allt.size < t_out.size + DENSE_FACTOR * (tg.size - 1) + 1   # output samples count


@pytest.mark.parametrize("method", METHODS)
def test_speed_limits_hold_inside_the_grid_intervals_of_a_planned_path(method, monkeypatch,
                                                                       problems_dir):
    """From rest |p'| rises steeply between the first grid points: bounding ṡ² only at the
    grid let ṡ |p'| overshoot by 4 % in between; the rows at thirds of the intervals keep it
    to 0.2-0.5 %, and both methods still agree.  Without those rows the stage's refinement
    (grid points added where the dense check finds the excess) brings it within 1 %; without
    either the excess is reported in ``dense_excess``."""
    from workbench.plan import plan
    from workbench.retime import constraints as cons
    over = {"retime.constraints": "[dq, tau]", "retime.gridpoints": 100, "plan.intervals": 40}
    pl = plan(wb.load_problem(problems_dir / "two_link_swingup.yaml", overrides=over))
    p = wb.load_problem(problems_dir / "two_link_swingup.yaml",
                        overrides={**over, "retime.method": method})
    r = retime(p, path=pl.trajectory)
    assert r.max_violation["dq"] < 0.006
    monkeypatch.setattr(cons, "INNER_FRACTIONS", ())
    r1 = retime(p, path=pl.trajectory)      # the dense check's refinement catches it instead
    assert r1.max_violation["dq"] <= 0.01 and r1.stats["dense_refine"]["passes"] >= 1
    assert not r1.dense_excess
    from workbench.retime import stage
    monkeypatch.setattr(stage, "REFINE_PASSES", 0)
    monkeypatch.setattr(stage, "BACKOFF_PASSES", 0)
    r0 = retime(p, path=pl.trajectory)
    assert r0.max_violation["dq"] > 0.02
    assert r0.duration < r.duration < 1.01 * r0.duration
    assert r0.dense_excess[0]["limit"] == "dq"
    assert r0.dense_excess[0]["excess"] == pytest.approx(r0.max_violation["dq"])


def test_position_overshoot_names_the_joint_and_sample():
    from types import SimpleNamespace

    from workbench.retime.constraints import position_overshoot
    model = SimpleNamespace(limits=SimpleNamespace(q_lower=np.array([-1.0, -2.0]),
                                                   q_upper=np.array([1.0, 2.0])))
    q = np.zeros((2, 50))
    assert position_overshoot(model, q) == (0.0, 0, 0)
    q[1, 17] = -2.04                                # 0.04 past a range of 4: 1 %
    q[0, 30] = 1.01                                 # 0.01 past a range of 2: 0.5 %
    over, j, i = position_overshoot(model, q)
    assert over == pytest.approx(0.01) and (j, i) == (1, 17)


def _swingup_plan(problems_dir, **over):
    from workbench.plan import plan
    over = {"retime.constraints": "[dq, tau]", "retime.margin": 0.85, "plan.intervals": 40,
            **over}
    p = wb.load_problem(problems_dir / "two_link_swingup.yaml", overrides=over)
    return p, plan(p)


def test_a_plans_own_position_excursion_is_retimed_and_reported_not_refused(problems_dir):
    """A plan riding a position limit overshoots it between its knots; the retimer keeps
    that path (the planner's verified output) and reports the excursion."""
    from dataclasses import replace as dc_replace
    p, pl = _swingup_plan(problems_dir)
    model = p.build_model()
    tr = pl.trajectory
    t = np.linspace(tr.t[0], tr.t[-1], 4001)
    q = tr.sample(t).q
    # the joint whose interpolant rises most above its highest knot (a knot-only bound)
    excess = q.max(axis=1) - tr.q.max(axis=1)
    j = int(np.argmax(excess))
    hi = float(tr.q[j].max())                 # the knots stay inside, the interpolant not
    assert excess[j] > 1e-6
    lim = model.limits
    upper = np.array(lim.q_upper, float)
    upper[j] = hi
    tight = model.with_limits(dc_replace(lim, q_upper=upper))
    r = retime(p, model=tight, path=tr)
    assert 0 < r.max_violation["q"] < 1e-2
    assert f"q[{j}]" in r.stats["q_excursion"] and "upper" in r.stats["q_excursion"]
    # a trajectory that is not the planner's is still refused beyond the tolerance
    other = Trajectory(tr.t, tr.q, tr.dq, ddq=tr.ddq, tau=tr.tau, meta={"source": "user"})
    other.dense = tr.dense
    upper[j] = hi - 0.05
    with pytest.raises(InfeasiblePathError, match=rf"q\[{j}\]"):
        retime(p, model=model.with_limits(dc_replace(lim, q_upper=upper.copy())), path=other)


def test_planned_path_respects_every_limit_on_the_dense_check(problems_dir):
    """The plan's knots are grid points (p'' jumps there) and the speed rows sit at nine
    fractions of every interval: every limit holds on the dense samples to 0.1 %."""
    for method in METHODS:
        p, pl = _swingup_plan(problems_dir, **{"retime.method": method,
                                                "retime.gridpoints": 400})
        r = retime(p, path=pl.trajectory)
        assert max(r.max_violation.values()) <= 1e-3, (method, r.max_violation)
        knots = pl.trajectory.t[1:-1]
        assert np.all(np.isin(knots, r.phase["s"]))
        assert r.stats["gridpoints_used"] == r.phase["s"].size > 400
