"""The explicit form's Jacobian and Lagrangian Hessian assembled from per-point blocks
(workbench/plan/derivatives.py: explicit_derivatives) or, for multiple shooting, from
per-interval blocks (interval_derivatives). Oracle: CasADi's own derivatives of the same
NLP's expanded SX graph, at random points and multipliers."""
from __future__ import annotations

import contextlib
import time

import casadi as ca
import numpy as np
import pytest

from workbench.plan import OCP, Built, make_transcription
from workbench.plan import derivatives as D
from workbench.plan.nlp import TranscribedNLP
from workbench.problem import problem_from_dict

from support import needs_compiler  # noqa: E402


def _problem(method="hermite_simpson", N=12, objective=None, limits=None, duration=2.0):
    return problem_from_dict({
        "model": {"builtin": "two_link_planar"},
        "limits": limits or {"tau": {"max": 20.0}},
        "task": {"start": {"q": [-np.pi / 2, 0.0], "dq": [0.0, 0.0]},
                 "goal": {"q": [np.pi / 2, 0.0], "dq": [0.0, 0.0]}, "duration": duration,
                 "objective": objective or {"effort": 1.0}},
        "plan": {"method": method, "intervals": N, "dynamics": "explicit",
                 "options": {"tol": 1e-8}}})


def _nlp(pr, dense_rows=()):
    ocp = OCP(pr, pr.build_model())
    return TranscribedNLP(ocp, make_transcription(pr.plan), ocp.initial_mesh(pr.plan.intervals),
                          implicit=False, assemble=True, dense_rows=dense_rows)


def _reference(nlp):
    F = ca.Function("F", [nlp.w], [nlp.J, nlp.g]).expand()
    w = ca.SX.sym("w", nlp.w.shape[0])
    f, g = F(w)
    sig, lam = ca.SX.sym("s"), ca.SX.sym("l", nlp.g.shape[0])
    return (ca.Function("j", [w], [g, ca.jacobian(g, w)]),
            ca.Function("h", [w, sig, lam], [ca.triu(ca.hessian(sig * f + ca.dot(lam, g), w)[0])]),
            ca.Function("gf", [w], [ca.gradient(f, w)]))


@pytest.mark.parametrize("method, objective, limits", [
    ("hermite_simpson", None, None),
    ("trapezoidal", None, None),
    ("radau", None, None),                                      # τ at the start extrapolated
    ("hermite_simpson", {"effort": 1.0, "energy": 0.5}, None),  # a running cost in q̇ and τ
    ("hermite_simpson", None, {"tau": {"max": 20.0}, "ddq": {"max": 30.0}}),   # rows of q̈
    ("multiple_shooting", None, None),                          # per-interval blocks
    ("multiple_shooting", {"effort": 1.0, "energy": 0.5}, None),
    ("multiple_shooting", None, {"tau": {"max": 20.0}, "ddq": {"max": 30.0}}),
])
def test_assembled_derivatives_equal_casadis(method, objective, limits):
    nlp = _nlp(_problem(method, objective=objective, limits=limits))
    _check_against_casadi(nlp)


@pytest.mark.parametrize("method", ["multiple_shooting", "hermite_simpson"])
def test_multiple_shootings_blocks_read_the_contact_force(method):
    """With a contact force f_env(t) (linear in each interval, as the RK4 steps read it) the
    per-interval blocks equal CasADi's own derivatives too; so do collocation's per-point
    blocks (the force at each point a number)."""
    from workbench.problem import load_problem
    pr = load_problem("problems/two_link_press.yaml")
    raw = pr.raw
    pr = problem_from_dict({**raw, "plan": {"method": method, "intervals": 12,
                                            "dynamics": "explicit"}}, path=pr._path)
    nlp = _nlp(pr)
    assert nlp.ne and np.any(np.asarray(nlp.E) != 0)
    _check_against_casadi(nlp)


def _check_against_casadi(nlp):
    d = D.assembled_derivatives(nlp)
    assert d is not None and nlp.g_oracle is not None
    jr, hr, gr = _reference(nlp)
    rng = np.random.default_rng(3)
    for _ in range(3):
        w = rng.normal(size=nlp.w.shape[0])
        lam = rng.normal(size=nlp.g.shape[0])
        g_ref, J_ref = jr(w)
        g, J = d["jac_g"](w, [])
        assert float(ca.mmax(ca.fabs(J - J_ref))) <= 1e-12 * max(1.0, float(ca.mmax(ca.fabs(J_ref))))
        assert np.allclose(np.array(g), np.array(g_ref), rtol=0, atol=1e-12)
        g_o = ca.Function("go", [nlp.w], [nlp.g_oracle])(w)
        assert np.allclose(np.array(g_o), np.array(g_ref), rtol=0, atol=1e-12)
        H_ref = hr(w, 0.7, lam)
        H = d["hess_lag"](w, [], 0.7, lam)
        assert float(ca.mmax(ca.fabs(H - H_ref))) <= 1e-11 * max(1.0, float(ca.mmax(ca.fabs(H_ref))))
        assert np.allclose(np.array(d["grad_f"](w, [])[1]), np.array(gr(w)), atol=1e-12)


def test_free_time_keeps_casadis_derivatives():
    for method in ("hermite_simpson", "multiple_shooting"):
        pr = _problem(method, duration={"free": True, "min": 1.0, "max": 3.0})
        assert D.assembled_derivatives(_nlp(pr)) is None


def test_multiple_shooting_with_interval_blocks_reaches_the_same_optimum():
    """The per-interval blocks against CasADi's own derivatives in a solve: the same
    iterations and optimum (their build, 0.23 s against 1.3 s at N = 100, is measured in
    benchmarks/plan_bench.py, not here)."""
    pr = _problem("multiple_shooting", N=30)
    model = pr.build_model()
    plans = []
    for mode in ("interval", "casadi"):
        with D.casadis_own() if mode == "casadi" else contextlib.nullcontext():
            ocp = OCP(pr, model)
            b = Built(ocp, make_transcription(pr.plan), ocp.initial_mesh(30), pr.plan)
        assert (b.nlp.g_oracle is not None) == (mode == "interval")
        plans.append(b.solve())
    new, old = plans
    assert new.success and old.success
    assert new.iterations == old.iterations
    assert new.objective == pytest.approx(old.objective, rel=1e-9)


def test_the_assembled_build_is_faster_at_the_same_optimum():
    pr = _problem(N=100)
    model = pr.build_model()
    def build():
        c0 = time.process_time()
        ocp = OCP(pr, model)
        b = Built(ocp, make_transcription(pr.plan), ocp.initial_mesh(100), pr.plan)
        return b, time.process_time() - c0
    new, t_new = build()
    with D.casadis_own():
        old, t_old = build()
    assert new.nlp.g_oracle is not None and old.nlp.g_oracle is None
    p_new, p_old = new.solve(), old.solve()
    assert p_new.success and p_old.success
    assert p_new.iterations == p_old.iterations
    assert p_new.objective == pytest.approx(p_old.objective, rel=1e-9)
    # measured 0.07 s against 0.37 s of CPU (N = 100, a loaded 2-core machine)
    assert t_new < 0.5 * t_old, (t_new, t_old)


def test_multiple_shootings_stages_call_the_compiled_forward_dynamics():
    """Where the points' forward dynamics run compiled, explicit multiple shooting's RK4
    stages call the same compiled Function (an MX defect graph) instead of inlining its SX:
    the constraint values, the Jacobian and the Hessian equal those of the NLP with nothing
    compiled, and a solve reaches the same optimum in as many iterations."""
    needs_compiler()
    raw = _problem("multiple_shooting", N=8).raw
    plans, nlps = [], []
    for comp in (True, False):
        pr = problem_from_dict({**raw, "plan": {**raw["plan"], "options": {
            **raw["plan"]["options"], "compile": comp}}})
        ocp = OCP(pr, pr.build_model())
        b = Built(ocp, make_transcription(pr.plan), ocp.initial_mesh(8), pr.plan)
        nlps.append(b.nlp)
        plans.append(b.solve())
    fast, ref = nlps
    assert ref.ocp.dyn.fd_fn.name() in fast.compiled and not ref.compiled
    dfun = fast._defect_function(fast.ocp.dyn)
    assert dfun.is_a("MXFunction") and not ref._defect_function(ref.ocp.dyn).is_a("MXFunction")
    rng = np.random.default_rng(5)
    x, lam = rng.normal(size=fast.w.shape[0]) * 0.3, rng.normal(size=fast.g.shape[0])
    lf, lg = ca.MX.sym("lf"), ca.MX.sym("lg", fast.g.shape[0])
    for name, make in (
            ("g", lambda n: ca.Function("g", [n.w], [n.g])(x)),
            ("J", lambda n: ca.Function("j", [n.w], [ca.jacobian(n.g, n.w)])(x)),
            ("H", lambda n: ca.Function("h", [n.w, lf, lg], [ca.triu(ca.hessian(
                lf * n.J + ca.dot(lg, n.g), n.w)[0])])(x, 0.7, lam))):
        a, b = np.asarray(ca.densify(make(fast))), np.asarray(ca.densify(make(ref)))
        assert np.allclose(a, b, rtol=1e-10, atol=1e-10), name
    p_fast, p_ref = plans
    assert p_fast.success and p_ref.success
    assert p_fast.iterations == p_ref.iterations
    assert p_fast.objective == pytest.approx(p_ref.objective, rel=1e-9)


@pytest.mark.parametrize("model", [
    {"builtin": "two_link_planar"},
    {"builtin": "cart_pole", "params": {"mc": 1.0, "mp": 0.3, "l": 0.5}},
])
def test_the_points_blocks_run_compiled_where_they_pay(monkeypatch, model):
    """Where a solve evaluates enough of them (codegen.MIN_MAPPED: instructions times
    points), the explicit form's per-point blocks run compiled (one library per model,
    whatever N), with CasADi's own values; two models' libraries of the same Function names
    live side by side in one process."""
    needs_compiler()
    from workbench.compute import codegen
    monkeypatch.setattr(codegen, "MIN_MAPPED", 0)
    raw = _problem().raw
    if model["builtin"] == "cart_pole":
        raw = {**raw, "model": model, "limits": {"tau": {"max": 20.0}},
               "task": {**raw["task"], "start": {"q": [0.0, 0.0], "dq": [0.0, 0.0]},
                        "goal": {"q": [0.5, np.pi], "dq": [0.0, 0.0]}}}
    nlp = _nlp(problem_from_dict(raw))
    _check_against_casadi(nlp)
    assert {"point_jac_nz", "point_hess_nz", "point_ddq"} <= set(nlp.compiled)
    assert nlp.ocp.dyn.fd_fn.name() not in nlp.compiled      # the dynamics stay in SX


def test_compiled_points_reach_the_same_optimum(monkeypatch):
    """A solve with the points' blocks compiled against one without: the same iterations
    and optimum; below codegen.MIN_MAPPED (a short horizon) nothing is compiled."""
    needs_compiler()
    from workbench.compute import codegen
    pr = _problem(N=30)
    model = pr.build_model()
    plans = []
    for floor in (0, 10**9):
        monkeypatch.setattr(codegen, "MIN_MAPPED", floor)
        ocp = OCP(pr, model)
        b = Built(ocp, make_transcription(pr.plan), ocp.initial_mesh(30), pr.plan)
        assert ("point_jac_nz" in b.nlp.compiled) == (floor == 0)
        plans.append(b.solve())
    fast, ref = plans
    assert fast.success and ref.success
    assert fast.stats["compiled"] and not ref.stats["compiled"]
    assert fast.iterations == ref.iterations
    assert fast.objective == pytest.approx(ref.objective, rel=1e-9)
    assert np.allclose(fast.points["tau"], ref.points["tau"], atol=1e-7)


def test_rows_between_the_knots_keep_the_points_blocks():
    """A bound pass's rows on the interpolant between the knots (q̇ and q̈ curves, hull and
    point rows) read the points' q̈ linearly too: the per-point blocks still apply, with
    CasADi's own values."""
    from workbench.plan.dense_bounds import DenseRow
    rows = [DenseRow("dq", 0, 2, 0.3), DenseRow("dq", 1, 5, 0.0, 1), DenseRow("ddq", 0, 7, 0.5),
            DenseRow("q", 1, 3, 0.6), DenseRow("tau", 0, 4, 0.25)]
    pr = _problem(limits={"tau": {"max": 20.0}, "dq": {"max": 4.0}, "ddq": {"max": 30.0}})
    nlp = _nlp(pr, dense_rows=rows)
    assert any(b.name.startswith("dense_") for b in nlp.blocks)
    _check_against_casadi(nlp)


def test_large_dynamics_are_not_compiled_for_the_points_of_the_explicit_form(problems_dir):
    """A URDF arm's forward dynamics (above codegen.MIN_INSTRUCTIONS) in the explicit
    collocation form: the solver takes the per-point blocks, so the dynamics get no library
    of their own with derivatives (a 6-joint arm's took 54-81 s of gcc at -O1); values
    equal CasADi's own."""
    from workbench.compute import codegen
    from workbench.problem import load_problem
    pr = load_problem(problems_dir / "arm3_min_time.yaml")
    pr = problem_from_dict({**pr.raw, "task": {**pr.raw["task"], "duration": 1.0},
                            "plan": {"method": "hermite_simpson", "intervals": 6,
                                     "dynamics": "explicit"}}, path=pr._path)
    ocp = OCP(pr, pr.build_model())
    assert codegen.worth_compiling(ocp.dyn.fd_fn)
    nlp = TranscribedNLP(ocp, make_transcription(pr.plan), ocp.initial_mesh(6),
                         implicit=False, assemble=True)
    assert nlp.points_assembled and ocp.dyn.fd_fn.name() not in nlp.compiled
    _check_against_casadi(nlp)


def test_the_points_functions_are_built_once_per_model():
    """The per-point Functions depend on the model and the layout's rows alone: a second
    NLP of the same model (another N, as a bound pass or another plan() builds) reuses
    them from the model's Dynamics, and its derivatives are still CasADi's own."""
    pr = _problem(N=12)
    model = pr.build_model()
    first = OCP(pr, model)
    a = TranscribedNLP(first, make_transcription(pr.plan), first.initial_mesh(12),
                       implicit=False, assemble=True)
    assert D.assembled_derivatives(a) is not None
    memo = dict(first.dyn._per_point)
    second = OCP(pr, model)
    b = TranscribedNLP(second, make_transcription(pr.plan), second.initial_mesh(20),
                       implicit=False, assemble=True)
    assert second.dyn is first.dyn
    _check_against_casadi(b)
    assert [k[0] for k in memo] == ["ddq"]               # the symbolic blocks, uncompiled
    assert all(second.dyn._per_point[k] is memo[k] for k in memo)
