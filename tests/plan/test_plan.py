"""Oracles for the planner: analytic optima, convergence orders, agreement between
transcriptions and dynamics forms, bang-bang time, the spec's examples."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

import workbench as wb
from workbench.plan import TRANSCRIPTIONS, Plan, plan
from workbench.problem import problem_from_dict

from support import EXAMPLES, example_param, example_plan, needs_compiler  # noqa: E402

PROBLEMS = Path(__file__).resolve().parents[2] / "problems"
METHODS = sorted(TRANSCRIPTIONS)

# ---------------------------------------------------------------------------------------
# minimum-effort rest-to-rest of an undamped oscillator  ẍ + k x = u  (closed form:
# u*(t) = Bᵀ e^{Aᵀ(T−t)} W⁻¹ d,  J* = dᵀ W⁻¹ d,  W the controllability Gramian)
K_SPRING, T_OSC, X_GOAL = 40.0, 1.5, 0.5
_A = np.array([[0.0, 1.0], [-K_SPRING, 0.0]])
_B = np.array([[0.0], [1.0]])


def _gramian(t):
    n = 2
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n], M[:n, n:], M[n:, n:] = -_A, _B @ _B.T, _A.T
    E = sla.expm(M * t)
    return E[n:, n:].T @ E[:n, n:]


_D = np.array([X_GOAL, 0.0])
_LAM = np.linalg.solve(_gramian(T_OSC), _D)
J_STAR = float(_D @ _LAM)


def x_star(t):
    """(2, K) optimal state: x(t) = W(t) e^{Aᵀ(T−t)} λ."""
    return np.array([_gramian(tt) @ sla.expm(_A.T * (T_OSC - tt)) @ _LAM
                     for tt in np.atleast_1d(t)]).T


def oscillator(method, N, degree=3, dynamics="implicit", **plan_kw):
    return problem_from_dict({
        "model": {"lagrangian": {"coordinates": ["x"], "params": {"k": K_SPRING},
                                 "kinetic": "0.5*dx^2", "potential": "0.5*k*x^2"}},
        "task": {"start": {"q": [0.0], "dq": [0.0]}, "goal": {"q": [X_GOAL], "dq": [0.0]},
                 "duration": T_OSC, "objective": {"effort": 1.0}},
        "plan": {"method": method, "intervals": N, "degree": degree, "dynamics": dynamics,
                 "options": {"tol": 1e-12}, **plan_kw}})


@pytest.mark.parametrize("method,degree,Ns,order", [
    ("trapezoidal", 3, (16, 32), 2.0),
    ("hermite_simpson", 3, (16, 32), 4.0),
    ("radau", 2, (16, 32), 3.0),
    ("radau", 3, (8, 16), 5.0),
    ("radau", 4, (4, 8), 7.0),
    ("radau", 5, (4, 8), 9.0),
])
def test_convergence_order_to_analytic_optimum(method, degree, Ns, order):
    errs = []
    for N in Ns:
        p = plan(oscillator(method, N, degree))
        assert p.success, p.status
        errs.append(abs(p.objective - J_STAR))
    observed = math.log2(errs[0] / errs[1])
    assert abs(observed - order) <= 0.5, (errs, observed)
    # and the trajectory: knot states against the closed form
    traj = p.trajectory
    err_x = np.max(np.abs(np.vstack([traj.q, traj.dq]) - x_star(traj.t)))
    assert err_x < 0.05 * np.max(np.abs(x_star(traj.t))), err_x
    assert abs(p.objective - J_STAR) / J_STAR < 5e-2


@pytest.mark.parametrize("dynamics", ["implicit", "explicit"])
def test_multiple_shooting_reaches_analytic_optimum(dynamics):
    errs = []
    for N in (8, 16):
        p = plan(oscillator("multiple_shooting", N, dynamics=dynamics))
        assert p.success, p.status
        errs.append(abs(p.objective - J_STAR))
    assert errs[1] < errs[0] and errs[1] / J_STAR < 0.1
    traj = p.trajectory
    assert np.max(np.abs(traj.q - x_star(traj.t)[:1])) < 0.02


@pytest.mark.parametrize("method", METHODS)
def test_implicit_and_explicit_agree(method):
    a = plan(oscillator(method, 12, dynamics="implicit"))
    b = plan(oscillator(method, 12, dynamics="explicit"))
    assert a.success and b.success
    assert a.objective == pytest.approx(b.objective, rel=1e-8)


# ---------------------------------------------------------------------------------------
# the spec's swing-ups: every transcription, same guess, same objective (1e-3)
_FINE = {"trapezoidal": 300, "hermite_simpson": 60, "radau": 40, "multiple_shooting": 50}


@pytest.fixture(scope="module")
def swingup_refs():
    out = {}
    for name in ("two_link_swingup", "cart_pole_swingup"):
        pr = wb.load_problem(PROBLEMS / f"{name}.yaml", overrides={"plan.intervals": 120})
        ref = plan(pr)
        assert ref.success, (name, ref.status)
        out[name] = ref
    return out


@pytest.mark.parametrize("name", ["two_link_swingup", "cart_pole_swingup"])
@pytest.mark.parametrize("method", METHODS)
def test_transcriptions_agree_on_swingups(swingup_refs, name, method):
    ref = swingup_refs[name]
    ov = {"plan.method": method, "plan.intervals": _FINE[method]}
    if method == "multiple_shooting":
        ov["plan.substeps"] = 2
    pr = wb.load_problem(PROBLEMS / f"{name}.yaml", overrides=ov)
    p = plan(pr, guess=ref)
    assert p.success, (p.status, p.violations)
    assert p.objective == pytest.approx(ref.objective, rel=1e-3)
    if method in ("hermite_simpson", "radau"):
        pe = plan(wb.load_problem(PROBLEMS / f"{name}.yaml",
                                  overrides={**ov, "plan.dynamics": "explicit"}), guess=ref)
        assert pe.success
        assert pe.objective == pytest.approx(p.objective, rel=1e-6)


# ---------------------------------------------------------------------------------------
def double_integrator(method, N=20, distance=1.0, **task):
    return problem_from_dict({
        "model": {"lagrangian": {"coordinates": ["x"], "kinetic": "0.5*dx^2"}},
        "limits": {"tau": {"max": 1.0}},
        "task": {"start": {"q": [0.0], "dq": [0.0]}, "goal": {"q": [distance], "dq": [0.0]},
                 "duration": {"free": True, "min": 0.5, "max": 6.0, "guess": 3.0},
                 "objective": {"time": 1.0}, **task},
        "plan": {"method": method, "intervals": N, "substeps": 2}})


@pytest.mark.parametrize("method", METHODS)
def test_min_time_bang_bang(method):
    p = plan(double_integrator(method, N=40, distance=2.0))
    assert p.success, (p.status, p.violations)
    assert p.T == pytest.approx(2 * math.sqrt(2.0), rel=2e-3)
    tau = p.trajectory.tau[0]
    assert tau[1] == pytest.approx(1.0, abs=1e-3) and tau[-2] == pytest.approx(-1.0, abs=1e-3)


# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", [example_param(n) for n in EXAMPLES])
def test_every_example_plans(name):
    pr, _, p = example_plan(name)          # planned once, shared with test_checks, test_stage
    assert p.success, (p.status, p.violations)
    assert p.max_defect < 1e-6
    traj = p.trajectory
    assert traj.tau.shape == (pr.build_model().nu, traj.t.size)
    assert traj.ddq.shape == traj.q.shape
    if pr.build_model().has_tip:
        assert traj.extra["f_env"].shape == (pr.build_model().tip_dim, traj.t.size)


def _press(**goal):
    raw = wb.problem.yaml_load((PROBLEMS / "two_link_press.yaml").read_text())
    raw["task"]["goal"].update(goal)
    return problem_from_dict(raw, path=PROBLEMS / "two_link_press.yaml")


def test_press_contact_plan():
    pr = wb.load_problem(PROBLEMS / "two_link_press.yaml")
    p = plan(pr)
    assert p.success
    m = pr.build_model()
    traj = p.trajectory
    y = np.array(m.fk(traj.q)).reshape(2, -1)
    inside = (traj.t >= 1.2 - 1e-9) & (traj.t <= 2.0 + 1e-9)
    assert np.any(np.isclose(traj.t, 1.2)) and np.isclose(traj.t[-1], 2.0)   # knots on the window
    assert np.allclose(y[:, inside], np.array([[1.2], [0.0]]), atol=1e-7)
    assert np.all(y[1, ~inside] >= -1e-7)
    assert np.allclose(traj.extra["f_env"][:, inside], [[0.0], [40.0]])
    assert np.allclose(traj.extra["f_env"][:, ~inside], 0.0)


def test_redundant_goal_and_press_point_are_left_out():
    # the goal q that puts the tool at the press point (elbow up): fixes the same pose twice
    c2 = (1.2**2 - 2.0) / 2.0
    q2 = -math.acos(c2)
    q1 = -math.atan2(math.sin(q2), 1.0 + math.cos(q2))
    p = plan(_press(q=[q1, q2]))
    assert p.success, (p.status, p.violations)
    assert p.stats["dropped_constraints"]
    assert np.allclose(p.trajectory.q[:, -1], [q1, q2])


def test_failed_solve_is_a_value_with_named_violations():
    pr = wb.load_problem(PROBLEMS / "two_link_swingup.yaml",
                         overrides={"limits.tau.max": 2.0, "plan.intervals": 20})
    p = plan(pr)
    assert not p.success
    assert p.status != "Solve_Succeeded"
    assert p.violations and all("t=" in v for v in p.violations), p.violations
    p2 = plan(wb.load_problem(PROBLEMS / "two_link_swingup.yaml",
                              overrides={"plan.options": {"max_iter": 2}, "plan.intervals": 20}))
    assert p2.status == "Maximum_Iterations_Exceeded" and not p2.success


def test_save_load_and_warm_start(tmp_path):
    pr = wb.load_problem(PROBLEMS / "two_link_swingup.yaml", overrides={"plan.intervals": 40})
    p = plan(pr)
    f = p.save(tmp_path / "plan.npz")
    q = Plan.load(f)
    assert q.objective == pytest.approx(p.objective) and q.status == p.status
    np.testing.assert_allclose(q.trajectory.sample([0.3]).q, p.trajectory.sample([0.3]).q)
    w = plan(pr, guess=f)
    cold = sum(r["iterations"] for r in p.starts)     # every start of the cold solve
    assert w.success and w.iterations < cold and [r["start"] for r in w.starts] == ["user"]
    assert w.objective == pytest.approx(p.objective, rel=1e-6)
    pr2 = wb.load_problem(PROBLEMS / "two_link_swingup.yaml",
                          overrides={"plan.intervals": 40, "plan.guess": str(f)})
    assert plan(pr2).iterations < cold
    # a plain Trajectory (e.g. retimed) as the guess
    assert plan(pr, guess=p.trajectory).success


def test_mesh_refinement_meets_tolerance():
    pr = oscillator("hermite_simpson", 8, refine={"tol": 1e-5, "max_passes": 5})
    p = plan(pr)
    assert p.success and p.refine_passes >= 1
    assert p.max_residual <= 1e-5
    assert p.mesh.size > 9


@pytest.mark.parametrize("solver,options", [("fatrop", {}), ("sqp", {}),
                                            ("sqp", {"qpsol": "osqp"})])
def test_other_solvers(solver, options):
    ref = plan(oscillator("hermite_simpson", 10))
    p = plan(problem_from_dict({**oscillator("hermite_simpson", 10).raw,
                                "plan": {"method": "hermite_simpson", "intervals": 10,
                                         "solver": solver, "options": options}}))
    assert p.success, (p.status, p.violations)
    assert p.objective == pytest.approx(ref.objective, rel=1e-5)


def _two_link(**task):
    base = {"start": {"q": [-1.5708, 0.0], "dq": [0.0, 0.0]},
            "goal": {"q": [1.5708, 0.0], "dq": [0.0, 0.0]}, "duration": 2.0}
    base.update(task)
    return problem_from_dict({"model": {"builtin": "two_link_planar"},
                              "limits": {"tau": {"max": 40.0}}, "task": base,
                              "plan": {"intervals": 30}})


def test_waypoints_obstacle_and_terms():
    pr = _two_link(waypoints=[{"t": 0.7, "q": [0.0, 0.5]},
                              {"t": 1.4, "ee": [0.3, 1.5], "tol": 0.01}],
                   obstacles=[{"circle": {"center": [1.5, 0.0], "radius": 0.3}}],
                   objective={"effort": 1.0, "energy": 0.1, "smoothness": 1e-3})
    p = plan(pr)
    assert p.success, (p.status, p.violations)
    traj = p.trajectory
    m = pr.build_model()
    k = int(np.argmin(np.abs(traj.t - 0.7)))
    assert traj.t[k] == pytest.approx(0.7) and np.allclose(traj.q[:, k], [0.0, 0.5])
    k = int(np.argmin(np.abs(traj.t - 1.4)))
    assert np.all(np.abs(np.array(m.fk(traj.q[:, k])).ravel() - [0.3, 1.5]) <= 0.01 + 1e-7)
    P = np.array(m.fk(traj.q)).reshape(2, -1)
    assert np.all(np.linalg.norm(P - np.array([[1.5], [0.0]]), axis=0) >= 0.3 - 1e-6)


def test_ee_load_and_progress():
    calls = []
    pr = _two_link(ee_load={"force": [0.0, -5.0]})
    p = plan(pr, progress=lambda k, f, inf: calls.append((k, f, inf)))
    assert p.success and calls and calls[0][0] == 0
    assert np.allclose(p.trajectory.extra["f_env"], [[0.0], [5.0]])
    # the world pushing up on the tool lowers the torque needed to hold the arm up
    plain = plan(_two_link())
    assert p.objective < plain.objective


def test_error_estimates_present():
    p = plan(oscillator("trapezoidal", 10))
    assert p.max_defect < 1e-9
    assert p.max_residual > 0 and np.isfinite(p.max_bound_violation)
    assert p.interval_errors.shape == (10,)
    d = p.trajectory.sample(np.linspace(0, T_OSC, 7))
    assert d.q.shape == (1, 7) and d.tau.shape == (1, 7)


def test_keyboard_interrupt_in_progress_stops_the_solve_and_is_raised():
    calls = []

    def progress(k, f, inf):
        calls.append(k)
        if k >= 2:
            raise KeyboardInterrupt

    pr = _two_link()
    with pytest.raises(KeyboardInterrupt):
        plan(pr, progress=progress)
    assert calls[-1] == 2                     # the solver stopped at once
    # any other error from the callback comes back too, and the next solve is clean
    with pytest.raises(ZeroDivisionError):
        plan(pr, progress=lambda k, f, inf: 1 / 0)
    assert plan(pr, progress=lambda k, f, inf: None).success


def test_ctrl_c_during_a_solve_raises_keyboard_interrupt():
    import os
    import signal
    import threading

    from workbench.plan import OCP, Built, make_transcription
    pr = problem_from_dict({**_two_link().raw,
                            "plan": {"intervals": 2000, "options": {"tol": 1e-14,
                                                                    "max_iter": 100000}}})
    ocp = OCP(pr, pr.build_model())
    built = Built(ocp, make_transcription(pr.plan), ocp.initial_mesh(2000), pr.plan)
    timer = threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            built.solve()
    finally:
        timer.cancel()


def test_compiled_point_functions_give_the_same_plan(tmp_path, monkeypatch):
    needs_compiler()
    monkeypatch.setenv("WORKBENCH_CACHE", str(tmp_path))
    for dyn in ("implicit", "explicit"):
        base = {**_two_link().raw, "plan": {"intervals": 30, "dynamics": dyn}}
        ref = plan(problem_from_dict({**base, "plan": {**base["plan"],
                                                       "options": {"compile": False}}}))
        p = plan(problem_from_dict({**base, "plan": {**base["plan"],
                                                     "options": {"compile": True}}}))
        assert p.stats["compiled"] and not ref.stats["compiled"]
        assert p.success and p.objective == pytest.approx(ref.objective, rel=1e-8)
        assert p.iterations == ref.iterations
    assert list((tmp_path / "codegen").glob("*.so"))       # the cache holds the libraries


def test_compile_failure_falls_back_to_the_interpreter(tmp_path, monkeypatch):
    from workbench.compute import codegen
    monkeypatch.setenv("WORKBENCH_CACHE", str(tmp_path))
    monkeypatch.setattr(codegen, "compiler", lambda: "/bin/false")
    pr = problem_from_dict({**_two_link().raw,
                            "plan": {"intervals": 20, "options": {"compile": True}}})
    with pytest.warns(RuntimeWarning, match="compiling"):
        p = plan(pr)
    assert p.success and p.stats["compiled"] == []


def test_a_large_library_compiles_unoptimised_unless_compile_is_true(tmp_path, monkeypatch):
    """Beyond codegen.MAX_OPTIMIZED instructions a planner library compiles with -O0 (a
    6-joint arm's explicit dynamics with their derivatives: 81 s at -O1, 6 s at -O0), with
    ``compile: true`` at -O1 however large; below it at -O1. The plan is the same."""
    from workbench.compute import codegen
    needs_compiler()
    monkeypatch.setenv("WORKBENCH_CACHE", str(tmp_path))
    seen = []
    real = codegen.compile_library
    monkeypatch.setattr(codegen, "compile_library",
                        lambda name, funcs, flags=("-O1",), extra_c="":
                        seen.append((name, tuple(flags))) or real(name, funcs, flags, extra_c))
    monkeypatch.setattr(codegen, "_loaded", {})
    monkeypatch.setattr(codegen, "MAX_OPTIMIZED", 1)         # every library is "large"
    base = {**_two_link().raw, "plan": {"intervals": 30, "dynamics": "explicit"}}
    plans = {}
    for comp in ("auto", True):
        seen.clear()
        plans[comp] = plan(problem_from_dict({**base, "plan": {**base["plan"],
                                                               "options": {"compile": comp}}}))
        assert seen, comp
        want = ("-O1",) if comp is True else ("-O0",)
        assert all(f == want for _, f in seen), (comp, seen)
    assert plans["auto"].success and plans[True].success
    assert plans["auto"].objective == pytest.approx(plans[True].objective, rel=1e-8)


# ---------------------------------------------------------------------------------------
# fatrop on the stage-wise layout (StageLayout): Riccati over the N stages, same optimum
@pytest.mark.parametrize("method", METHODS)
def test_fatrop_stagewise_reaches_ipopts_objective(method):
    raw = _two_link().raw
    base = {"method": method, "intervals": 20, "substeps": 2}
    ref = plan(problem_from_dict({**raw, "plan": base}))
    p = plan(problem_from_dict({**raw, "plan": {**base, "solver": "fatrop"}}))
    assert ref.success and p.success, (p.status, p.violations)
    assert p.status == "Solve_Succeeded"
    assert p.objective == pytest.approx(ref.objective, rel=1e-6)
    assert p.max_defect < 1e-6
    st = p.stats["stage_structure"]
    # the state: q, dq, ddq, tau at the knot (multiple shooting: ddq is its own stage's input)
    assert st["N"] == 20 and st["nx"] == (6 if method == "multiple_shooting" else 8)
    np.testing.assert_allclose(p.trajectory.q, ref.trajectory.q, atol=1e-4)


def test_fatrop_free_time_and_explicit_dynamics():
    ref = plan(double_integrator("hermite_simpson", N=20, distance=2.0))
    p = plan(problem_from_dict({**double_integrator("hermite_simpson").raw,
                                "task": double_integrator("hermite_simpson", distance=2.0).raw["task"],
                                "plan": {"method": "hermite_simpson", "intervals": 20,
                                         "solver": "fatrop"}}))
    assert p.success, (p.status, p.violations)
    assert p.T == pytest.approx(ref.T, rel=1e-6)
    # explicit dynamics (the swing-ups have several local optima there, and the two
    # solvers' paths may end in different ones: the oscillator has one)
    for method in METHODS:
        a = plan(oscillator(method, 12, dynamics="explicit"))
        b = plan(oscillator(method, 12, dynamics="explicit", solver="fatrop"))
        assert b.success, (method, b.status)
        assert b.objective == pytest.approx(a.objective, rel=1e-6), method


def test_fatrop_status_is_a_string_and_layout_options_are_refused():
    from workbench.errors import ConfigError
    raw = _two_link().raw
    p = plan(problem_from_dict({**raw, "plan": {"intervals": 10, "solver": "fatrop",
                                                "options": {"max_iter": 2}}}))
    assert not p.success and isinstance(p.status, str) and not p.status.isdigit()
    with pytest.raises(ConfigError, match="stage layout"):
        plan(problem_from_dict({**raw, "plan": {"intervals": 10, "solver": "fatrop",
                                                "options": {"nx": [1]}}}))


def test_sqp_reaches_ipopts_objective_on_a_swingup():
    # exact Hessian convexified per block (eigen-clip) and qrqp, from the linear guess
    pr = wb.load_problem(PROBLEMS / "cart_pole_swingup.yaml", overrides={"plan.intervals": 20})
    ref = plan(pr)
    p = plan(wb.load_problem(PROBLEMS / "cart_pole_swingup.yaml",
                             overrides={"plan.intervals": 20, "plan.solver": "sqp"}))
    assert p.success, (p.status, p.violations)
    assert p.objective == pytest.approx(ref.objective, rel=1e-4)


@pytest.mark.parametrize("name,method", [("two_link_press", "hermite_simpson"),
                                         ("two_link_swingup", "radau"),
                                         ("arm3_min_time", "trapezoidal"),
                                         ("two_link_press", "multiple_shooting"),
                                         ("arm3_min_time", "multiple_shooting")])
def test_assembled_derivatives_equal_casadis(name, method, problems_dir):
    """The Jacobian and Lagrangian Hessian assembled from compiled per-point blocks are
    CasADi's own derivatives of the same NLP (press forces, free time, every scheme)."""
    import casadi as ca
    from workbench.plan import OCP, Built, make_transcription
    needs_compiler()
    pr = wb.load_problem(problems_dir / f"{name}.yaml",
                         overrides={"plan.intervals": 6, "plan.method": method,
                                    "plan.options": "{compile: true}"})
    ocp = OCP(pr, pr.build_model())
    built = Built(ocp, make_transcription(pr.plan), ocp.initial_mesh(6), pr.plan)
    nlp = built.nlp
    d = nlp.assembled_derivatives()
    assert d is not None
    rng = np.random.default_rng(1)
    nx, ng = nlp.w.shape[0], nlp.g.shape[0]
    x, lg, lf = rng.normal(size=nx), rng.normal(size=ng), 0.7
    # the reference: CasADi's derivatives of the same NLP with nothing compiled
    from workbench.plan import Transcribed
    ref = Transcribed(ocp, make_transcription(pr.plan), ocp.initial_mesh(6), compile=False)
    assert not ref.compiled and ref.w.shape == nlp.w.shape and ref.g.shape == nlp.g.shape
    lam_f, lam_g = ca.MX.sym("lf"), ca.MX.sym("lg", ng)
    J_ref = ca.Function("j", [ref.w], [ca.jacobian(ref.g, ref.w)])(x)
    H_ref = ca.Function("h", [ref.w, lam_f, lam_g], [ca.triu(ca.hessian(
        lam_f * ref.J + ca.dot(lam_g, ref.g), ref.w)[0])])(x, lf, lg)
    g, J = d["jac_g"](x, [])
    H = d["hess_lag"](x, [], lf, lg)
    assert np.allclose(np.asarray(g).ravel(), np.asarray(nlp.g_function()(x)).ravel(), atol=1e-12)
    assert np.allclose(np.asarray(ca.densify(J)), np.asarray(ca.densify(J_ref)), atol=1e-9)
    assert np.allclose(np.asarray(ca.densify(H)), np.asarray(ca.densify(H_ref)), atol=1e-9)
    p = built.solve()
    assert p.success


def test_without_assembled_derivatives_the_residual_is_rebuilt_with_its_own(problems_dir,
                                                                           monkeypatch):
    """Where the blocks cannot be built, CasADi's derivatives take over (and need the compiled
    residual's second derivatives, compiled then)."""
    from workbench.plan import OCP, Built, make_transcription
    from workbench.plan import derivatives
    needs_compiler()

    def broken(nlp, blk):
        raise RuntimeError("no blocks today")

    pr = wb.load_problem(problems_dir / "two_link_swingup.yaml",
                         overrides={"plan.intervals": 10, "plan.options": "{compile: true}"})
    ocp = OCP(pr, pr.build_model())
    ok = Built(ocp, make_transcription(pr.plan), ocp.initial_mesh(10), pr.plan).solve()
    monkeypatch.setattr(derivatives, "assemble", broken)
    built = Built(ocp, make_transcription(pr.plan), ocp.initial_mesh(10), pr.plan)
    assert not built.nlp.assemble and built.nlp.compiled
    p = built.solve()
    assert p.success and p.objective == pytest.approx(ok.objective, rel=1e-8)


def test_unknown_fatrop_option_is_a_config_error_naming_it():
    from workbench.errors import ConfigError
    with pytest.raises(ConfigError, match="plan.options.*fatrop has no option 'foo'"):
        plan(problem_from_dict({**_two_link().raw, "plan": {"intervals": 10, "solver": "fatrop",
                                                            "options": {"foo": 1}}}))


@pytest.mark.parametrize("method", ["trapezoidal", "hermite_simpson", "radau"])
def test_vectorized_dense_interpolant_equals_the_per_interval_one(method):
    """All samples at once (gathered interval values) = one interval at a time."""
    p = plan(problem_from_dict({**_two_link().raw, "plan": {"intervals": 12, "method": method}}))
    dense = p.trajectory.dense
    t = np.concatenate([np.linspace(0, p.T, 333), p.trajectory.t])   # knots included
    fast = dense(t)
    inner = getattr(dense, "dense", dense)         # the interpolant under a force wrapper
    inner.scheme.vectorized_interpolant = False
    try:
        slow = dense(t)
    finally:
        del inner.scheme.vectorized_interpolant
    for k in ("q", "dq", "ddq", "tau"):
        assert np.allclose(fast[k], slow[k], rtol=1e-12, atol=1e-12), k


def test_energy_eps_is_passed_to_the_nlp_not_read_by_the_ocp():
    """``plan.options.energy_eps`` is a method option: the solver object hands it to the
    transcribed NLP (the OCP holds the problem only); built here, not solved."""
    from workbench.plan import OCP, PlanSolver, make_transcription
    pr = problem_from_dict({**_two_link().raw,
                            "plan": {"intervals": 4, "options": {"energy_eps": 0.25}}})
    ocp = OCP(pr, pr.build_model())
    assert not hasattr(ocp, "energy_eps")
    built = PlanSolver(ocp, make_transcription(pr.plan), ocp.initial_mesh(4), pr.plan)
    assert built.nlp.energy_eps == 0.25 and built.tr is built.nlp
    pr0 = problem_from_dict({**_two_link().raw, "plan": {"intervals": 4}})
    assert PlanSolver(ocp, make_transcription(pr0.plan), ocp.initial_mesh(4),
                      pr0.plan).nlp.energy_eps == 0.1


@pytest.mark.parametrize("dynamics", ["implicit", "explicit"])
def test_the_plan_reads_the_solvers_own_constraint_values(dynamics):
    """PlanSolver.solve hands the solver's g at its answer to the Plan instead of evaluating
    it again: the same values, so the same defects and diagnostics."""
    from workbench.plan import OCP, PlanSolver, make_transcription
    pr = problem_from_dict({
        "model": {"builtin": "two_link_planar"}, "limits": {"tau": {"max": 20.0}},
        "task": {"start": {"q": [-1.5708, 0.0], "dq": [0.0, 0.0]},
                 "goal": {"q": [-1.0, -0.4], "dq": [0.0, 0.0]}, "duration": 1.0,
                 "objective": {"effort": 1.0}},
        "plan": {"method": "hermite_simpson", "intervals": 10, "dynamics": dynamics}})
    ocp = OCP(pr, pr.build_model())
    ps = PlanSolver(ocp, make_transcription(pr.plan), ocp.initial_mesh(10), pr.plan)
    p = ps.solve()
    w = ps.last_w
    again = ps._make_plan(w, p.objective, p.status, p.success, p.iterations, p.solve_s,
                          dict(p.stats), None)                 # g evaluated here
    assert p.success
    assert p.max_defect == again.max_defect
    assert p.violations == again.violations
    sol = ps.solver(x0=w, lbx=ps.nlp.lbx, ubx=ps.nlp.ubx, lbg=ps.nlp.lbg, ubg=ps.nlp.ubg)
    np.testing.assert_array_equal(np.array(sol["g"]).ravel(),
                                  ps._constraint_values(np.array(sol["x"]).ravel()))


@pytest.mark.parametrize("substeps", [1, 3])
def test_multiple_shootings_stage_residuals_are_placed_per_stage(substeps, problems_dir):
    """Implicit multiple shooting's residual rows at the lifted RK4 stages get per-stage
    blocks (q, q̇ from the knot or Z, q̈ from Z, τ linear between the knots), like the
    points' rows: the assembled Jacobian and Hessian equal CasADi's own derivatives of the
    same NLP (nothing compiled; a press force, linear between the knots too)."""
    import casadi as ca

    from workbench.plan import OCP, Built, make_transcription
    from workbench.plan import derivatives
    pr = wb.load_problem(problems_dir / "two_link_press.yaml",
                         overrides={"plan.intervals": 5, "plan.method": "multiple_shooting",
                                    "plan.substeps": substeps})
    ocp = OCP(pr, pr.build_model())
    built = Built(ocp, make_transcription(pr.plan), ocp.initial_mesh(5), pr.plan)
    nlp = built.nlp
    st = derivatives._residual_stages(nlp)
    assert st is not None and st["n"] == 5 * 4 * substeps and not nlp.compiled
    d = nlp.assembled_derivatives()
    rng = np.random.default_rng(2)
    x, lg = rng.normal(size=nlp.w.shape[0]), rng.normal(size=nlp.g.shape[0])
    lam_f, lam_g = ca.MX.sym("lf"), ca.MX.sym("lg", nlp.g.shape[0])
    J_ref = ca.Function("j", [nlp.w], [ca.jacobian(nlp.g, nlp.w)])(x)
    H_ref = ca.Function("h", [nlp.w, lam_f, lam_g], [ca.triu(ca.hessian(
        lam_f * nlp.J + ca.dot(lam_g, nlp.g), nlp.w)[0])])(x, 0.7, lg)
    g, J = d["jac_g"](x, [])
    H = d["hess_lag"](x, [], 0.7, lg)
    assert np.allclose(np.asarray(ca.densify(J)), np.asarray(ca.densify(J_ref)), atol=1e-9)
    assert np.allclose(np.asarray(ca.densify(H)), np.asarray(ca.densify(H_ref)), atol=1e-9)
    assert built.solve().success
