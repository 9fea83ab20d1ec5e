"""MPC tracking (workbench.track.mpc): the receding-horizon QP on the plan's dynamics.

Oracles: with no model error MPC follows a dynamically consistent reference to the
reference's own accuracy; its QP keeps every planned torque inside τ_max when the reference
asks for more (and tracks better than the unconstrained law clipped); the warm start is the
previous plan shifted by one tick and saves QP iterations; the cart-pole (underactuated) is
tracked; the solve times reach Tracked.stats.
"""
from __future__ import annotations

import numpy as np
import pytest

import workbench as wb
from workbench.errors import ConfigError
from workbench.problem import problem_from_dict
from workbench.track import CONTROLLERS, track
from workbench.track import simulate as S
from workbench.track.mpc import MPCTracker, resolve_timing
from workbench.trajectory import Trajectory


def _two_link(tau_max=40.0, mpc=None, mass_scale=1.0, duration=1.0, rate=1000.0):
    raw = {"model": {"builtin": "two_link_planar"},
           "limits": {"tau": {"max": tau_max}},
           "task": {"start": {"q": [-1.0, 0.2]}, "goal": {"q": [0.6, -0.4]},
                    "duration": duration},
           "track": {"controller": "mpc", "trajectory": "plan", "rate": rate, "settle": 0.2,
                     "model_error": {"mass_scale": mass_scale}, "mpc": mpc or {}}}
    return problem_from_dict(raw)


def _quintic(prob, K=101) -> Trajectory:
    """A rest-to-rest quintic in joint space with its inverse-dynamics torques."""
    model = prob.build_model()
    q0, q1 = np.asarray(prob.task.start.q, float), np.asarray(prob.task.goal.q, float)
    T = float(prob.task.duration)
    t = np.linspace(0.0, T, K)
    s = t / T
    p = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
    dp = (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / T
    ddp = (60 * s - 180 * s ** 2 + 120 * s ** 3) / T ** 2
    d = (q1 - q0)[:, None]
    q, dq, ddq = q0[:, None] + d * p, d * dp, d * ddp
    tau = np.asarray(model.inverse_dynamics.map(K)(q, dq, ddq))
    return Trajectory(t, q, dq, ddq, tau, meta={"source": "plan"})


def _controller(prob, ref):
    """The MPC controller of ``prob`` built as track() builds it (for its internals)."""
    model = prob.build_model()
    rate = float(prob.track.rate)
    dt = 1.0 / rate
    settle = float(prob.track.settle)
    r = S.tick_reference(prob, ref, model, rate, None, settle=settle)
    rm = S.tick_reference(prob, ref, model, rate, None, shift=dt / 2, settle=settle)
    lim = prob.bounds if model.limits is None else model.limits
    ctx = S.TrackContext(prob, model, r, rm, dt, np.full(model.nq, 400.0),
                         np.full(model.nq, 40.0), lim, None, 4)
    return MPCTracker(ctx), r


def test_registered_and_schema():
    assert "mpc" in CONTROLLERS
    p = _two_link(mpc={"horizon": 20, "rate": 250})
    assert p.track.mpc.horizon == 20 and isinstance(p.track.mpc.horizon, int)
    assert resolve_timing(p.track.mpc, 1000.0) == (4, 1, 20)       # 4 ticks, 1 tick, 20
    p = _two_link(mpc={"horizon": 0.5, "rate": 100})
    assert resolve_timing(p.track.mpc, 1000.0) == (10, 2, 25)      # 0.5 s in 25 x 20 ms
    with pytest.raises(ConfigError, match="track.mpc.rate"):
        resolve_timing(_two_link(mpc={"rate": 300}).track.mpc, 1000.0)
    with pytest.raises(ConfigError, match="horizon"):
        _two_link(mpc={"horizon": "long"})
    with pytest.raises(ConfigError, match="weights"):
        _two_link(mpc={"weights": {"tau": 0}})


def test_oracle_no_model_error_follows_reference():
    """No model error, no noise: the tracking error is the reference's own (its torques are
    its inverse dynamics; the hold over 10 ms is in the MPC's model)."""
    prob = _two_link()
    ref = _quintic(prob)
    tr = track(prob, ref)
    T = tr.trajectory
    err = np.max(np.abs(T.q - T.extra["q_ref"]))
    assert err < 2e-3, err
    assert tr.stats["final_error"] < 1e-4
    st = tr.stats
    for k in ("mpc_solve_us_median", "mpc_solve_us_p99", "mpc_solve_us_max", "mpc_period_us",
              "mpc_rtf_p99", "mpc_ticks"):
        assert k in st and np.isfinite(st[k]), k
    assert st["mpc_period_us"] == pytest.approx(1e4)           # track.rate / 10
    assert st["mpc_ticks"] == (st["ticks"] - 1) // 10 + 1
    assert st["mpc_not_solved_ticks"] == 0


def test_torque_limits_are_hard_in_the_qp():
    """A reference that needs more than τ_max: every torque the QP plans stays inside the
    bound, and it tracks better than computed torque, whose command the plant clips."""
    prob = _two_link(tau_max=12.0, duration=0.6)
    ref = _quintic(prob)
    assert np.max(np.abs(ref.tau)) > 14.0                       # the reference saturates
    ctrl, r = _controller(prob, ref)
    worst = 0.0
    x = np.concatenate([r.q[:, 0], r.dq[:, 0]])
    for i in range(0, 40):
        ctrl._solve(i, x)
        worst = max(worst, float(np.max(np.abs(ctrl.plan_u))))
        x = ctrl.plan_x[1] if ctrl.s == 1 else x
    assert worst <= 12.0 * (1 + 1e-4), worst
    mpc = track(prob, ref)
    ct = track(prob, ref, controller="computed_torque")
    assert mpc.stats["saturated_ticks"] == 0 < ct.stats["saturated_ticks"]
    e_m = np.max(np.abs(mpc.trajectory.q - mpc.trajectory.extra["q_ref"]))
    e_c = np.max(np.abs(ct.trajectory.q - ct.trajectory.extra["q_ref"]))
    assert e_m < e_c, (e_m, e_c)


def test_warm_start_is_the_shifted_plan_and_saves_iterations():
    prob = _two_link(mpc={"horizon": 20})                      # step = one MPC tick
    ref = _quintic(prob)
    ctrl, r = _controller(prob, ref)
    assert ctrl.s == 1
    x = np.concatenate([r.q[:, 0], r.dq[:, 0]]) + 0.01
    ctrl._solve(0, x)
    z, y, u0 = ctrl._warm(1)
    np.testing.assert_allclose(u0, ctrl.plan_u[1])             # shifted by one interval
    dx1 = z[ctrl.ix[0]:ctrl.ix[0] + ctrl.nx]
    np.testing.assert_allclose(dx1 + ctrl.Xr[1], ctrl.plan_x[1], atol=1e-12)
    # where the torque bound's active set changes from tick to tick (the reference asks for
    # more than τ_max), the active-set solver restarted from the shifted plan and its
    # multipliers needs a fraction of the iterations of a cold start
    def iters(ws):
        p = _two_link(tau_max=12.0, duration=0.6, mass_scale=1.2,
                      mpc={"horizon": 20, "warm_start": ws, "solver": "qrqp"})
        return track(p, _quintic(p)).stats["mpc_qp_iter_median"]

    warm, cold = iters(True), iters(False)
    assert 2 * warm < cold, (warm, cold)


def test_state_bounds_soft_keep_speed_limit():
    """A q̇ limit just above the reference's peak speed holds in the tracked motion under
    model error (soft rows in the QP), where it is off it is exceeded more."""
    base = _two_link(mass_scale=1.3)
    ref = _quintic(base)
    peak = float(np.max(np.abs(ref.dq)))

    def run(mode):
        raw = {"model": {"builtin": "two_link_planar"},
               "limits": {"tau": {"max": 40.0}, "dq": {"max": peak * 1.01}},
               "task": {"start": {"q": [-1.0, 0.2]}, "goal": {"q": [0.6, -0.4]},
                        "duration": 1.0},
               "track": {"controller": "mpc", "trajectory": "plan", "rate": 1000,
                         "settle": 0.2, "model_error": {"mass_scale": 1.3},
                         "mpc": {"state_bounds": mode}}}
        T = track(problem_from_dict(raw), ref).trajectory
        return float(np.max(np.abs(T.dq)))

    on, off = run("soft"), run("off")
    assert on <= peak * 1.01 < off, (on, off, peak * 1.01)   # 0.986 and 1.041 × the limit


def test_iterations_relinearise():
    prob = _two_link(mass_scale=1.2, duration=0.5, mpc={"iterations": 3})
    ref = _quintic(prob)
    st = track(prob, ref).stats
    assert st["mpc_iterations"] == 3 and st["mpc_sqp_iter_median"] >= 2
    assert st["mpc_not_solved_ticks"] == 0


def test_osqp_solver_agrees_with_qrqp():
    prob = _two_link(mass_scale=1.1, mpc={"solver": "qrqp"})
    ref = _quintic(prob)
    a = track(prob, ref).trajectory
    b = track(_two_link(mass_scale=1.1), ref).trajectory               # osqp, the default
    assert np.max(np.abs(a.q - b.q)) < 1e-3


def test_cart_pole_underactuated(problems_dir):
    from workbench.plan import plan
    prob = wb.load_problem(problems_dir / "cart_pole_swingup.yaml",
                           overrides={"track.controller": "mpc",
                                      "track.model_error.mass_scale": 1.05})
    p = plan(prob)
    assert p.success
    tr = track(prob, p.trajectory)
    T = tr.trajectory
    assert np.max(np.abs(T.q - T.extra["q_ref"])) < 0.05
    assert np.max(np.abs(T.extra["tau_cmd"])) <= 20.0 * (1 + 1e-9)


def test_press_force_limit_rows(problems_dir):
    """two_link_press: the contact force rows keep the true and the Jᵀ-estimated tool force
    under the 60 N limit through the touch-down and the 40 N press (without them: 61-64 N
    at 1 kHz, 390 N at 100 Hz)."""
    from workbench.plan import plan
    prob = wb.load_problem(problems_dir / "two_link_press.yaml",
                           overrides={"track.controller": "mpc"})
    p = plan(prob)
    assert p.success
    tr = track(prob, p.trajectory)
    T = tr.trajectory
    assert tr.stats["mpc_rate_hz"] == 1000.0 and tr.stats["mpc_intervals"] == 20
    assert np.max(np.linalg.norm(T.f_ee, axis=0)) <= 60.0
    assert np.max(np.linalg.norm(T.f_ee_hat, axis=0)) <= 60.0
    inside = (T.t >= 1.4) & (T.t <= 2.0)
    np.testing.assert_allclose(np.linalg.norm(T.f_ee[:, inside], axis=0), 40.0, rtol=0.05)


def test_discrete_linearisation_is_the_rk4_jacobian():
    """The variational RK4 (x⁺, ∂x⁺/∂x, ∂x⁺/∂u at many points) equals CasADi's Jacobian of
    the same RK4 graph."""
    import casadi as ca
    from workbench.track.mpc import DiscreteLinearisation, rhs_jacobian
    m = _two_link().build_model()
    L = DiscreteLinearisation(m, 0.01, 4)
    rhs = rhs_jacobian(m)
    X, U, F0 = ca.MX.sym("x", 4), ca.MX.sym("u", 2), ca.MX.sym("f", 2)
    x, hs = X, 0.0025
    for _ in range(4):
        k1 = rhs(x, U, F0)[0]
        k2 = rhs(x + 0.5 * hs * k1, U, F0)[0]
        k3 = rhs(x + 0.5 * hs * k2, U, F0)[0]
        k4 = rhs(x + hs * k3, U, F0)[0]
        x = x + hs / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    Fn = ca.Function("F", [X, U, F0], [x, ca.jacobian(x, X), ca.jacobian(x, U)])
    rng = np.random.default_rng(1)
    Xs, Us, Fs = rng.standard_normal((4, 5)), 10 * rng.standard_normal((2, 5)), np.zeros((2, 5))
    a, A, B = L(Xs, Us, Fs)
    for i in range(5):
        xn, Ax, Bx = Fn(Xs[:, i], Us[:, i], Fs[:, i])
        np.testing.assert_allclose(a[i], np.asarray(xn).ravel(), atol=1e-12)
        np.testing.assert_allclose(A[i], np.asarray(Ax), atol=1e-12)
        np.testing.assert_allclose(B[i], np.asarray(Bx), atol=1e-12)


def _pushed(controller, force):
    raw = {"model": {"builtin": "two_link_planar"}, "limits": {"tau": {"max": 40.0}},
           "task": {"start": {"q": [-1.0, 0.2]}, "goal": {"q": [0.6, -0.4]}, "duration": 1.0},
           "track": {"controller": controller, "trajectory": "plan", "rate": 1000,
                     "settle": 0.3,
                     "disturbance": {"start": 0.4, "duration": 0.1, "force": force}}}
    return problem_from_dict(raw)


def test_push_disturbance():
    """A 30 N push on the tool for 0.1 s, felt by the plant only: computed torque asks for
    6x its torque limit and loses the arm (> 1 rad); MPC keeps τ inside the bound and the
    error smallest of the two."""
    p = _pushed("mpc", [0.0, -30.0])
    ref = _quintic(p)
    mpc = track(p, ref)
    ct = track(_pushed("computed_torque", [0.0, -30.0]), ref)
    assert mpc.stats["disturbance_ticks"] == 100
    e = {n: float(np.max(np.abs(t.trajectory.q - t.trajectory.extra["q_ref"])))
         for n, t in (("mpc", mpc), ("ct", ct))}
    assert 0.05 < e["mpc"] < e["ct"], e
    assert mpc.stats["saturated_ticks"] == 0 < ct.stats["saturated_ticks"]
    with pytest.raises(ConfigError, match="track.disturbance.force"):
        track(_pushed("mpc", [1.0, 0.0, 0.0]), ref)


# -- the shipped example: problems/panda_mpc_push.yaml -----------------------------------
def _panda_push(problems_dir, **overrides):
    return wb.load_problem(problems_dir / "panda_mpc_push.yaml",
                           overrides={"report": None, **overrides})


def test_panda_mpc_push_example_loads(problems_dir):
    """The example is the Panda (7 joints, fingers locked, tool panda_hand_tcp) tracked by
    MPC at 100 Hz over 0.5 s under a push and 20 % heavier links, every limit checked by
    name."""
    prob = _panda_push(problems_dir)
    model = prob.build_model()
    assert model.nq == model.nu == 7 and model.tip_dim == 3
    tr = prob.track
    assert tr.controller == "mpc" and tr.trajectory == "retimed"
    assert tr.model_error.mass_scale == 1.2
    assert tr.disturbance is not None and np.linalg.norm(tr.disturbance.force) > 0
    assert resolve_timing(tr.mpc, float(tr.rate)) == (10, 2, 25)     # 0.5 s in 25 x 20 ms
    named = {k for k, v in prob.checks.model_dump().items() if v is not None}
    assert {"max_tracking_error", "max_final_error", "max_tau_ratio", "max_dq_ratio",
            "min_position_margin", "max_defect"} <= named
    assert prob.checks.max_tau_ratio == 1.0 and prob.checks.max_dq_ratio == 1.0


@pytest.mark.slow
def test_panda_mpc_push_example_runs_and_passes(problems_dir):
    """plan -> retime -> MPC under the push -> checks: passed, every QP solved, τ inside its
    bound; computed torque on the same reference and plant strays further in the push."""
    res = wb.run(_panda_push(problems_dir))
    assert res.status == "passed", {k: v for k, v in res.checks.items() if not v["passed"]}
    st = res.track_result.stats
    assert st["controller"] == "mpc" and st["disturbance_ticks"] == 100
    assert st["mpc_not_solved_ticks"] == 0 and st["saturated_ticks"] == 0
    T = res.tracked
    e_mpc = float(np.max(np.abs(T.q - T.extra["q_ref"])))
    ct = track(_panda_push(problems_dir, **{"track.controller": "computed_torque"}),
               res.retimed, model=res.model)
    e_ct = float(np.max(np.abs(ct.trajectory.q - ct.trajectory.extra["q_ref"])))
    assert e_mpc < 0.5 * e_ct, (e_mpc, e_ct)


# -- the solve time per tick in the tracked trajectory and the report ---------------------
def test_solve_times_per_tick_reach_the_trajectory_and_the_report(tmp_path):
    """extra["mpc_solve_us"] holds each MPC tick's solve time (µs) at its plant tick, NaN
    between; its median is the stats' median; the report draws plots/mpc_timing.png for
    an mpc run (and not for computed torque)."""
    from matplotlib.figure import Figure

    from workbench.report import make_report
    from workbench.report.mpc_plot import mpc_timing
    prob = _two_link(duration=0.3, mpc={"horizon": 10})
    ref = _quintic(prob, K=31)
    tr = track(prob, ref)
    T, st = tr.trajectory, tr.stats
    w = T.extra["mpc_solve_us"][0]
    at = np.flatnonzero(np.isfinite(w))
    np.testing.assert_array_equal(at, np.arange(0, T.t.size, 10))      # every 10th tick
    assert at.size == st["mpc_ticks"]
    assert np.median(w[at]) == pytest.approx(st["mpc_solve_us_median"])
    assert np.all(np.isfinite(T.extra["mpc_solve_cpu_us"][0, at]))
    np.testing.assert_allclose(T.extra["mpc_period_us"][0, at], st["mpc_period_us"])
    model = prob.build_model()
    fig = mpc_timing({"tracked": T}, model, problem=prob)
    assert isinstance(fig, Figure)
    assert fig.axes[1].patches                                          # the histogram
    out = make_report(tmp_path / "mpc", problem=prob, model=model, trajs={"tracked": T},
                      plots=["tracking"], strict=True)
    assert "plots/mpc_timing.png" in out
    assert "mpc_timing" in out["report.html"].read_text()
    ct = track(prob, ref, controller="computed_torque").trajectory
    assert "mpc_solve_us" not in ct.extra and mpc_timing({"tracked": ct}, model) is None
    out = make_report(tmp_path / "ct", problem=prob, model=model, trajs={"tracked": ct},
                      plots=["tracking"], strict=True)
    assert "plots/mpc_timing.png" not in out


# -- benchmarks/mpc_bench.py case (c): a reference that saturates τ -----------------------
def test_bench_saturating_reference_mpc_keeps_tau_where_the_others_break_it():
    """The two-link plan retimed under 1.3 x τ_max and tracked under τ_max: the reference
    asks 1.3 x the motors' torque; MPC's command stays inside the bound with the smallest
    error, pd / computed torque / tvlqr command beyond it, and the verdict lines say so."""
    import importlib.util
    from pathlib import Path
    root = Path(__file__).resolve().parents[2]
    spec = importlib.util.spec_from_file_location("mpc_bench", root / "benchmarks" /
                                                  "mpc_bench.py")
    B = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(B)
    ref = B.saturating_reference(1.3)
    assert np.max(np.abs(ref.tau)) > 1.25 * 40.0
    cmp = {f"two_link_{c}_tau_x1.3": B.two_link(ref, c, mass_scale=1.0) for c in B.CONTROLLERS}
    f = {c: cmp[f"two_link_{c}_tau_x1.3"] for c in B.CONTROLLERS}
    assert f["mpc"]["tau_ratio"] <= 1 + 1e-6 and f["mpc"]["saturated_ticks"] == 0
    for c in ("pd", "computed_torque", "tvlqr"):
        assert f[c]["tau_ratio"] > 1.5, (c, f[c])
        assert f["mpc"]["max_error"] < 0.5 * f[c]["max_error"], (c, f[c], f["mpc"])
    assert f["mpc"]["max_error"] < f["qp"]["max_error"]
    (v,) = B.verdicts(cmp)
    assert v.startswith("two_link tau_x1.3: mpc error rank 1/5")
    assert "pd: breaks τ +" in v and "computed_torque: breaks τ +" in v
    assert "τ +" not in v.split("mpc: ")[-1]                 # MPC's own entry: τ kept


# -- what the warm start, the τ rows and the shift each do (each removed, the test sees it) --
@pytest.fixture(scope="module")
def bench():
    import importlib.util
    from pathlib import Path
    path = Path(__file__).resolve().parents[2] / "benchmarks" / "mpc_bench.py"
    spec = importlib.util.spec_from_file_location("mpc_bench_for_tests", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def saturating(bench):
    """(problem, reference): the two-link plan retimed under 1.3 x τ_max, tracked under
    τ_max with no model error (mpc_bench case (c))."""
    ref = bench.saturating_reference(1.3)
    prob = wb.load_problem(bench.ROOT / "problems" / "two_link_swingup.yaml",
                           overrides={"track.controller": "mpc", "report": None,
                                      "track.model_error.mass_scale": 1.0})
    return prob, ref


def _mpc_run(prob, ref, **mpc):
    p = prob.model_copy(update={"track": prob.track.model_copy(
        update={"mpc": prob.track.mpc.model_copy(update=mpc)})})
    tr = track(p, ref)
    T = tr.trajectory
    return float(np.max(np.abs(T.q - T.extra["q_ref"]))), tr.stats


def _open_tau_rows(monkeypatch):
    """The QP without its τ rows (bounds ±∞): the command is still clipped afterwards."""
    from workbench.track import mpc as M
    fill = M.MPCTracker._fill

    def no_tau_rows(self, i, e0, A=None, B=None, c=None):
        fill(self, i, e0, A, B, c)
        r0, n = self.tau_row0, self.N * self.nu
        self.l[r0:r0 + n] = -M.INF
        self.u[r0:r0 + n] = M.INF
    monkeypatch.setattr(M.MPCTracker, "_fill", no_tau_rows)


def test_tau_rows_hold_a_saturating_reference(saturating, monkeypatch):
    """On a reference that asks 1.3 x τ_max, the τ rows in the QP keep the error at 0.05 rad
    (the predicted torques inside the bound, the plan re-timed around them); the same QP
    without them, its command clipped, strays 0.23 rad."""
    prob, ref = saturating
    err, st = _mpc_run(prob, ref)
    assert err < 0.08 and st["mpc_not_solved_ticks"] == 0 and st["mpc_tau_bound_ticks"] >= 10
    _open_tau_rows(monkeypatch)
    err_open, _ = _mpc_run(prob, ref)
    assert err_open > 3 * err, (err_open, err)


def test_warm_start_removed_costs_iterations(saturating, monkeypatch):
    """qrqp from the shifted previous solution and its active set: ~1 iteration a tick on the
    saturating reference; with the warm start removed (``_warm`` gives nothing) ~18."""
    from workbench.track import mpc as M
    prob, ref = saturating
    _, warm = _mpc_run(prob, ref, solver="qrqp")
    monkeypatch.setattr(M.MPCTracker, "_warm", lambda self, i: None)
    _, cold = _mpc_run(prob, ref, solver="qrqp")
    # a warm start that fails is solved again cold (before: 75 ticks unsolved, 2.4 rad)
    assert warm["mpc_not_solved_ticks"] == cold["mpc_not_solved_ticks"] == 0
    assert warm["mpc_cold_retry_ticks"] > 0 == cold["mpc_cold_retry_ticks"]
    assert 5 * warm["mpc_qp_iter_median"] <= cold["mpc_qp_iter_median"], (warm, cold)


def _warm_is_shifted(ctrl, r):
    """The warm start of tick 1 after a solve at tick 0 is that solution one tick on."""
    x = np.concatenate([r.q[:, 0], r.dq[:, 0]]) + 0.01
    ctrl._solve(0, x)
    z, y, u0 = ctrl._warm(1)
    np.testing.assert_allclose(u0, ctrl.plan_u[1])
    np.testing.assert_allclose(z[ctrl.ix[0]:ctrl.ix[0] + ctrl.nx] + ctrl.Xr[1],
                               ctrl.plan_x[1], atol=1e-12)


def test_shift_removed_is_seen(saturating, monkeypatch):
    """Without the shift (``_shift`` the identity) the warm start is the previous solution
    at the previous tick's times: the check above fails, and on the saturating reference
    qrqp needs more iterations a tick (3.5 against 1)."""
    from workbench.track import mpc as M
    prob = _two_link(mpc={"horizon": 20})
    ctrl, r = _controller(prob, _quintic(prob))
    _warm_is_shifted(ctrl, r)
    sp_, ref = saturating
    _, shifted = _mpc_run(sp_, ref, solver="qrqp")
    monkeypatch.setattr(M.MPCTracker, "_shift", staticmethod(lambda Y, a: Y.copy()))
    ctrl, r = _controller(prob, _quintic(prob))
    with pytest.raises(AssertionError):
        _warm_is_shifted(ctrl, r)
    _, unshifted = _mpc_run(sp_, ref, solver="qrqp")
    assert shifted["mpc_qp_iter_median"] < unshifted["mpc_qp_iter_median"], (shifted,
                                                                               unshifted)


def test_unsolved_ticks_fall_back_to_the_lqr_law(monkeypatch):
    """Every QP from the 10th MPC tick on reported unsolved (warm and cold): the controller
    applies u_ref − K δx of the same linearisation (clipped) and keeps the arm on the
    reference under model error (the previous plan's first control, held open loop, let it
    fall)."""
    from workbench.track import mpc as M
    qp = M.MPCTracker._qp
    calls = {"n": 0}

    def failing(self, ws):
        calls["n"] += 1
        z, st, it = qp(self, ws)
        return (z, 0, it) if len(self.times) >= 10 else (z, st, it)
    monkeypatch.setattr(M.MPCTracker, "_qp", failing)
    prob = _two_link(mass_scale=1.2)
    tr = track(prob, _quintic(prob))
    st = tr.stats
    assert st["mpc_fallback_ticks"] == st["mpc_ticks"] - 10
    assert st["mpc_cold_retry_ticks"] == st["mpc_ticks"] - 10
    T = tr.trajectory
    assert np.max(np.abs(T.q - T.extra["q_ref"])) < 0.05
    assert st["final_error"] < 0.01
