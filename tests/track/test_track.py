"""Tracking simulation: plant, controllers (pd, computed torque, QP, TVLQR), Jᵀ force read-back.

Oracles: exact computed torque tracks the two-link swing-up to < 1e-4 rad; the press holds
40 N ± 5 % under the QP tracker with a Jᵀ estimate within 2 %, and the QP's force limit
is what keeps the force under 60 N; TVLQR keeps the cart-pole on its plan with a 5 % mass
error; the tracking error grows with the model error.
"""
from __future__ import annotations

import json

import casadi as ca
import numpy as np
import pytest

import workbench as wb
from workbench.checks import evaluate_checks
from workbench.plan import plan
from workbench.problem import problem_from_dict
from workbench.track import CONTROLLERS, Plant, Surface, Tracked, force_polytope, track
from workbench.compute.buffered import NumFn
from workbench.trajectory import Trajectory


def _load(problems_dir, name, **overrides):
    return wb.load_problem(problems_dir / f"{name}.yaml", overrides=overrides)


@pytest.fixture(scope="module")
def swingup_plan(problems_dir):
    p = plan(_load(problems_dir, "two_link_swingup"))
    assert p.success
    return p


@pytest.fixture(scope="module")
def press_plan(problems_dir):
    p = plan(_load(problems_dir, "two_link_press"))
    assert p.success
    return p


def _err(tr: Tracked) -> float:
    T = tr.trajectory
    return float(np.max(np.abs(T.q - T.extra["q_ref"])))


# ---------------------------------------------------------------------------------------
# API and plumbing
def test_registry_names_every_controller():
    assert set(CONTROLLERS) == {"pd", "computed_torque", "qp", "tvlqr", "mpc"}


def test_tracked_trajectory_has_the_logged_series(problems_dir, press_plan):
    prob = _load(problems_dir, "two_link_press")
    tr = track(prob, press_plan.trajectory)
    T = tr.trajectory
    K = T.t.size
    # 2 s of reference and the default 0.5 s settle, at 1 kHz
    assert K == 2501 and np.allclose(np.diff(T.t), 1e-3)
    assert T.meta["settle_s"] == 0.5 and T.meta["reference_end"] == pytest.approx(2.0)
    for key in ("q_ref", "dq_ref", "tau_cmd", "tau_applied", "sv", "osqp_status"):
        assert key in T.extra and T.extra[key].shape[1] == K, key
    assert T.f_ee.shape == (2, K) and T.f_ee_hat.shape == (2, K)
    assert T.ddq.shape == (2, K) and np.allclose(T.tau, T.extra["tau_applied"])
    assert tr.f_ee is T.f_ee and tr.f_ee_hat is T.f_ee_hat
    st = tr.stats
    json.dumps(st)
    for key in ("wall_s", "tick_us_median", "tick_us_p99", "controller", "saturated_ticks",
                "osqp_not_solved_ticks"):
        assert key in st, key
    assert st["controller"] == "qp" and st["osqp_not_solved_ticks"] == 0
    assert set(np.unique(T.extra["osqp_status"])) <= {1.0, 2.0}


def test_progress_is_reported(problems_dir, swingup_plan):
    seen = []
    track(_load(problems_dir, "two_link_swingup"), swingup_plan.trajectory,
          progress=seen.append)
    assert seen[0] == 0.0 and seen[-1] == 1.0 and len(seen) > 10


def test_saturation_noise_and_seed(problems_dir, swingup_plan):
    prob = _load(problems_dir, "two_link_swingup", **{"limits.tau.max": 5.0,
                                                       "track.noise.q": 1e-3, "track.seed": 3})
    a = track(prob, swingup_plan.trajectory)
    b = track(prob, swingup_plan.trajectory)
    T = a.trajectory
    assert np.array_equal(T.q, b.trajectory.q)           # seeded
    assert a.stats["saturated_ticks"] > 0
    assert np.max(np.abs(T.extra["tau_applied"])) <= 5.0 + 1e-12
    assert np.max(np.abs(T.extra["tau_cmd"])) > 5.0
    c = track(_load(problems_dir, "two_link_swingup", **{"limits.tau.max": 5.0,
                                                          "track.noise.q": 1e-3,
                                                          "track.seed": 4}),
              swingup_plan.trajectory)
    assert not np.array_equal(T.q, c.trajectory.q)


def test_plant_tick_matches_a_fine_integration():
    """The RK4 tick against scipy's DOP853 on the pendulum with a constant torque."""
    from scipy.integrate import solve_ivp
    m = wb.build_model({"builtin": "pendulum"})
    pl = Plant(m, 1e-3, 4)
    x = np.array([0.7, -0.3])
    xn = pl.num(x, [0.4], np.zeros(m.tip_dim))[0].copy()
    f = lambda t, y: [y[1], float(m.forward_dynamics(y[0], y[1], 0.4))]   # noqa: E731
    ref = solve_ivp(f, (0, 1e-3), x, method="DOP853", rtol=1e-13, atol=1e-13).y[:, -1]
    assert np.allclose(xn, ref, atol=1e-12)


def test_contact_force_is_spring_damper_at_the_tool():
    m = wb.build_model({"builtin": "two_link_planar"})
    srf = Surface(np.zeros(2), np.array([0.0, 1.0]), 5e4, 500.0)
    q, dq = ca.SX.sym("q", 2), ca.SX.sym("dq", 2)
    fc = ca.Function("fc", [q, dq], [srf.force_expr(m, q, dq)])
    # tool at (1.2, -0.001) pointing down: penetration 1 mm; moving down at 0.01 m/s
    qv = np.array([0.0, 0.0])
    qv[0] = -np.arcsin(0.0005)                      # both links along x, tip y = -0.001
    qv[1] = 0.0
    tip = np.asarray(m.fk(qv)).ravel()
    J = np.asarray(m.J(qv))
    dqv = np.linalg.lstsq(J, [0.0, -0.01], rcond=None)[0]
    d = -tip[1]
    f = np.asarray(fc(qv, dqv)).ravel()
    v = J @ dqv
    assert np.allclose(f, [0.0, 5e4 * d + 500.0 * -v[1]], rtol=1e-12)
    assert np.allclose(np.asarray(fc(np.array([0.3, 0.0]), dqv)).ravel(), 0.0)   # above


def test_force_polytopes_lie_inside_the_ball():
    for dim in (1, 2, 3):
        G, c = force_polytope(dim)
        assert np.allclose(np.linalg.norm(G, axis=1), 1.0)
        rng = np.random.default_rng(dim)
        for _ in range(200):                           # points on the polytope's boundary
            v = rng.normal(size=dim)
            v /= np.linalg.norm(v)
            r = np.min(c / np.maximum(G @ v, 1e-12))
            assert r <= 1.0 + 1e-9
    G, c = force_polytope(2)
    assert np.isclose(c, np.cos(np.pi / 8))


def test_numfn_binds_buffers():
    x = ca.SX.sym("x", 3)
    fn = NumFn(ca.Function("f", [x], [ca.diag(x), ca.sum1(x)]))
    M, s = fn(np.array([1.0, 2.0, 3.0]))
    assert np.allclose(M.reshape(3, 3, order="F"), np.diag([1, 2, 3])) and s[0] == 6.0


def test_compiled_function_matches_the_vm(tmp_path, monkeypatch):
    monkeypatch.setenv("WORKBENCH_CACHE", str(tmp_path))
    m = wb.build_model({"builtin": "two_link_planar"})
    q = ca.SX.sym("q", 2)
    f = ca.Function("Mf", [q], [m.M(q)])
    from workbench.compute import codegen
    if codegen.compiler() is None:
        pytest.skip("no C compiler here")
    a, b = NumFn(f), NumFn(f, compile=True)
    assert list((tmp_path / "codegen").glob("*.so")), "nothing was compiled"
    v = np.array([0.3, -0.4])
    assert np.allclose(a(v)[0], b(v)[0], rtol=1e-14)


# ---------------------------------------------------------------------------------------
# oracles
@pytest.mark.parametrize("which", ["retimed", "plan"])
def test_computed_torque_exact_model_tracks_swingup_below_1e_4(problems_dir, swingup_plan,
                                                                which):
    """The file tracks the retimed trajectory (bang-bang accelerations of ~460 rad/s² in
    the first 20 ms); the plan is checked too."""
    prob = _load(problems_dir, "two_link_swingup", **{"track.model_error.mass_scale": 1.0})
    ref = swingup_plan.trajectory
    if which == "retimed":
        from workbench.retime import retime
        ref = retime(prob, model=prob.build_model(), path=ref).trajectory
    tr = track(prob, ref, controller="computed_torque")
    assert _err(tr) < 1e-4
    assert tr.stats["saturated_ticks"] == 0


def test_qp_without_active_limits_applies_computed_torque(problems_dir, swingup_plan):
    # the plan rides its speed limit (8 rad/s), where the QP's speed rows act: lifted here
    prob = _load(problems_dir, "two_link_swingup", **{"track.model_error.mass_scale": 1.0,
                                                      "limits.dq.max": 100.0})
    ct = track(prob, swingup_plan.trajectory, controller="computed_torque")
    qp = track(prob, swingup_plan.trajectory, controller="qp")
    assert np.max(np.abs(qp.trajectory.extra["tau_cmd"] - ct.trajectory.extra["tau_cmd"])) < 1e-2
    assert _err(qp) < 1e-4


def test_exact_model_jt_estimate_equals_true_force(problems_dir, press_plan):
    prob = _load(problems_dir, "two_link_press", **{"track.model_error.mass_scale": 1.0})
    T = track(prob, press_plan.trajectory, controller="computed_torque").trajectory
    assert np.max(np.abs(T.f_ee_hat - T.f_ee)) < 1e-6 * max(1.0, np.abs(T.f_ee).max())


def _press_window(prob, T, settle=0.1):
    press = prob.task.contact.press
    return (T.t >= press.start + settle) & (T.t <= press.end)


def test_press_holds_40N_with_the_qp_tracker(problems_dir, press_plan):
    """40 N ± 5 % in the press window (after 0.1 s: the plan's force steps, a compliant
    plate cannot), and the Jᵀ read-back within 2 % of the true force."""
    prob = _load(problems_dir, "two_link_press")
    tr = track(prob, press_plan.trajectory)
    T = tr.trajectory
    w = _press_window(prob, T)
    fn = T.f_ee[1, w]
    assert np.all(np.abs(fn - 40.0) <= 0.05 * 40.0), (fn.min(), fn.max())
    rel = np.linalg.norm(T.f_ee_hat[:, w] - T.f_ee[:, w], axis=0) / np.linalg.norm(
        T.f_ee[:, w], axis=0)
    assert rel.max() < 0.02, rel.max()
    assert np.linalg.norm(T.f_ee, axis=0).max() <= 60.0


@pytest.mark.parametrize("gains", [(200.0, 30.0), (500.0, 45.0)])
def test_force_limit_is_enforced_by_the_qp_not_only_checked(problems_dir, press_plan, gains):
    """A PD tracker that exceeds 60 N on the press is caught by the check; the QP tracker
    with the same gains is not, and without its force-limit rows the QP exceeds 60 N too."""
    kp, kd = gains
    ov = {"track.gains.kp": kp, "track.gains.kd": kd}
    prob = _load(problems_dir, "two_link_press", **ov)
    pd = track(prob, press_plan.trajectory, controller="pd")
    chk = evaluate_checks(prob, plan=press_plan, tracked=pd)["max_ee_force"]
    assert not chk["passed"] and chk["value"] > 60.0
    qp = track(prob, press_plan.trajectory, controller="qp")
    chk = evaluate_checks(prob, plan=press_plan, tracked=qp)["max_ee_force"]
    assert chk["passed"], chk
    raw = prob.raw
    del raw["limits"]["ee_force"]
    unlimited = problem_from_dict(raw, path=problems_dir / "two_link_press.yaml")
    qp_free = track(unlimited, press_plan.trajectory, controller="qp")
    assert not qp_free.stats["force_limit_rows"]
    assert np.linalg.norm(qp_free.trajectory.f_ee, axis=0).max() > 60.0


@pytest.mark.parametrize("scale", [0.95, 1.05])
def test_tvlqr_keeps_cart_pole_on_plan_with_mass_error(problems_dir, scale):
    prob = _load(problems_dir, "cart_pole_swingup", **{"track.model_error.mass_scale": scale})
    p = plan(prob)
    tr = track(prob, p.trajectory)
    assert tr.stats["controller"] == "tvlqr"
    assert _err(tr) < 0.05


def test_tvlqr_without_model_error_is_tight(problems_dir):
    prob = _load(problems_dir, "cart_pole_swingup")
    tr = track(prob, plan(prob).trajectory)
    assert _err(tr) < 5e-3


@pytest.mark.parametrize("controller", ["computed_torque", "pd", "qp"])
def test_tracking_error_grows_with_model_error(problems_dir, swingup_plan, controller):
    errs = []
    for s in (1.05, 1.1, 1.2):
        prob = _load(problems_dir, "two_link_swingup", **{"track.model_error.mass_scale": s})
        errs.append(_err(track(prob, swingup_plan.trajectory, controller=controller)))
    assert errs[0] < errs[1] < errs[2], errs


def test_tracking_error_grows_with_payload(problems_dir, swingup_plan):
    errs = []
    for mass in (0.1, 0.3, 0.6):
        prob = _load(problems_dir, "two_link_swingup",
                     **{"track.model_error": {"payload": {"mass": mass, "com": [0.05, 0.0]}}})
        errs.append(_err(track(prob, swingup_plan.trajectory)))
    assert errs[0] < errs[1] < errs[2], errs


def test_ee_load_is_felt_and_read_back():
    """A constant load on a static arm: the tool feels −ee_load, and computed torque with
    the load fed forward holds the pose."""
    raw = {"model": {"builtin": "two_link_planar"},
           "limits": {"tau": {"max": 200.0}},
           "task": {"start": {"q": [0.3, 0.8], "dq": [0, 0]},
                    "goal": {"q": [0.3, 0.8], "dq": [0, 0]}, "duration": 0.5,
                    "ee_load": {"force": [0.0, -20.0]}},
           "track": {"controller": "computed_torque", "trajectory": "plan"}}
    prob = problem_from_dict(raw)
    m = prob.build_model()
    K = 11
    t = np.linspace(0, 0.5, K)
    q = np.tile([[0.3], [0.8]], K)
    z = np.zeros((2, K))
    f = np.tile([[0.0], [20.0]], K)       # the world pushes the tool with −ee_load
    tau = np.stack([np.asarray(m.inverse_dynamics_ext(q[:, k], z[:, k], z[:, k], f[:, k])).ravel()
                    for k in range(K)], 1)
    ref = Trajectory(t, q, z, z, tau, extra={"f_env": f})
    T = track(prob, ref).trajectory
    assert np.allclose(T.f_ee, f[:, :1], atol=1e-12)
    assert np.allclose(T.f_ee_hat, T.f_ee, atol=1e-6)
    assert np.max(np.abs(T.q - q[:, :1])) < 1e-9


# -- settle: the final reference held after it ends ----------------------------------------
def test_settle_holds_the_final_reference(problems_dir, swingup_plan):
    ref = swingup_plan.trajectory
    t_end = float(ref.t[-1])
    none = track(_load(problems_dir, "two_link_swingup", **{"track.settle": 0.0}), ref)
    T0 = none.trajectory
    assert T0.t[-1] == pytest.approx(t_end) and T0.meta["settle_s"] == 0.0
    prob = _load(problems_dir, "two_link_swingup", **{"track.settle": 0.3})
    tr = track(prob, ref)
    T = tr.trajectory
    assert T.t.size == T0.t.size + 300 and T.t[-1] == pytest.approx(t_end + 0.3)
    assert np.allclose(np.diff(T.t), 1e-3) and tr.stats["settle_s"] == 0.3
    after = T.t > t_end + 1e-9
    q_end = ref.sample(np.array([t_end])).q[:, 0]
    assert np.allclose(T.extra["q_ref"][:, after], q_end[:, None], atol=0)
    assert np.all(T.extra["dq_ref"][:, after] == 0.0)
    # the motion part is the same simulation as without the settle
    n = T0.t.size
    np.testing.assert_array_equal(T.q[:, :n], T0.q)
    # the holding torque: gravity at the final pose (the controller's model, plus feedback)
    m = prob.build_model()
    g_end = np.asarray(m.g(q_end)).ravel()
    assert np.allclose(T.extra["tau_cmd"][:, -1], g_end, atol=2.0)
    # with the 10 % mass error the end-of-motion error decays while the pose is held
    err = np.abs(T.q - T.extra["q_ref"]).max(axis=0)
    assert err[-1] < 0.5 * err[n - 1], (err[n - 1], err[-1])
    assert tr.stats["final_error"] == pytest.approx(err[-1])


def test_settle_is_bounded():
    from workbench.errors import ConfigError
    raw = {"model": {"builtin": "two_link_planar"},
           "task": {"start": {"q": [0.0, 0.0]}, "goal": {"q": [0.1, 0.0]}, "duration": 1.0},
           "track": {"settle": -0.1}}
    with pytest.raises(ConfigError, match="settle"):
        problem_from_dict(raw)
    raw["track"]["settle"] = 1e9
    with pytest.raises(ConfigError, match="settle"):
        problem_from_dict(raw)
    raw["track"] = {}
    assert problem_from_dict(raw).track.settle == 0.5


def test_urdf_damping_in_plan_model_and_plant_tracks_and_settles():
    """The Panda (URDF damping 0.003 N·m·s/rad a joint): controller model and plant both carry
    D q̇; a short move is tracked and the held end pose settles."""
    from pathlib import Path
    urdf = Path(__file__).resolve().parents[2] / "robots" / "panda.urdf"
    q0 = [0.0, -0.6, 0.0, -2.2, 0.0, 1.6, 0.8]
    q1 = [0.2, -0.5, 0.1, -2.0, 0.1, 1.7, 0.6]
    raw = {"model": {"urdf": str(urdf), "tip": "panda_hand_tcp",
                     "lock": {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}},
           "task": {"start": {"q": q0}, "goal": {"q": q1}, "duration": 0.4},
           "track": {"controller": "computed_torque", "settle": 0.3,
                     "model_error": {"mass_scale": 1.05}}}
    prob = problem_from_dict(raw)
    m = prob.build_model()
    assert np.allclose(np.asarray(m.damping(np.ones(7))).ravel(), 0.003)
    K = 41
    t = np.linspace(0, 0.4, K)
    s = t / 0.4
    p, dp = 10 * s**3 - 15 * s**4 + 6 * s**5, (30 * s**2 - 60 * s**3 + 30 * s**4) / 0.4
    ddp = (60 * s - 180 * s**2 + 120 * s**3) / 0.16
    d = np.subtract(q1, q0)[:, None]
    q, dq, ddq = np.asarray(q0)[:, None] + d * p, d * dp, d * ddp
    tau = np.asarray(m.inverse_dynamics.map(K)(q, dq, ddq))
    tr = track(prob, Trajectory(t, q, dq, ddq, tau))
    assert not tr.stats["diverged"] and tr.stats["plant_substeps"] == 4
    err = np.abs(tr.trajectory.q - tr.trajectory.extra["q_ref"]).max(axis=0)
    assert err.max() < 1e-2
    # held, computed torque without integral action settles at the static offset
    # e = M̂⁻¹ (g − ĝ) / kp: the plant's gravity is 5 % larger than the model's
    qe = np.asarray(q1, float)
    e_ss = np.linalg.solve(np.asarray(m.M(qe)), 0.05 * np.asarray(m.g(qe)).ravel()) / 400.0
    e_end = tr.trajectory.extra["q_ref"][:, -1] - tr.trajectory.q[:, -1]
    np.testing.assert_allclose(e_end, e_ss, atol=0.05 * np.abs(e_ss).max())
    assert tr.stats["final_error"] == pytest.approx(np.abs(e_end).max())


def test_stiff_urdf_damping_raises_the_plant_substeps():
    """xArm7: d = 2 N·m·s/rad on a 1e-4 kg·m² wrist is λ ≈ 1.5e4 s⁻¹, beyond RK4 at 4
    substeps of a 1 kHz tick; the RK4 plant (friction off) takes enough substeps to stay
    stable, the stick-slip plant (with the URDF's friction: damping implicit) needs none."""
    from pathlib import Path
    from workbench.models.urdf import load_urdf
    from workbench.track.simulate import DAMPING_H_LAMBDA, stable_substeps
    urdf = Path(__file__).resolve().parents[2] / "robots" / "example-robot-data" / "xarm7.urdf"
    m = load_urdf(urdf, "link_eef", friction=False)
    qs = np.array([[0.0, 0.3, 0.0, 0.8, 0.0, 0.5, 0.0]]).T
    n = stable_substeps(m, 1e-3, qs)
    assert n > 4
    plant = Plant(m, 1e-3, 4, q_samples=qs)
    assert plant.substeps == n
    M = np.asarray(m.M(qs[:, 0]))
    lam = np.linalg.eigvals(np.linalg.solve(M, m.viscous_matrix)).real.max()
    assert 1e-3 / n * lam <= DAMPING_H_LAMBDA
    x = np.concatenate([qs[:, 0], np.full(7, 0.5)])
    for _ in range(200):                             # unforced: the energy only decays
        x = np.asarray(plant.fn(x, np.asarray(m.g(x[:7])).ravel(), np.zeros(3))[0]).ravel()
    assert np.all(np.isfinite(x)) and np.abs(x[7:]).max() < 0.25     # from 0.5 rad/s
    mf = load_urdf(urdf, "link_eef")
    slip = Plant(mf, 1e-3, 4, q_samples=qs)
    assert slip.stick_slip and slip.substeps == 4
    x = np.concatenate([qs[:, 0], np.full(7, 0.5)])
    for _ in range(200):
        x = np.asarray(slip.fn(x, np.asarray(mf.g(x[:7])).ravel(), np.zeros(3))[0]).ravel()
    assert np.all(np.isfinite(x)) and np.abs(x[7:]).max() < 0.1
