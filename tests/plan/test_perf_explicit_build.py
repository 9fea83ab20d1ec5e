"""The explicit form's Jacobian and Lagrangian Hessian assembled from per-point blocks
(workbench/plan/derivatives.py: explicit_derivatives). Oracle: CasADi's own derivatives of
the same NLP's expanded SX graph, at random points and multipliers."""
from __future__ import annotations

import time

import casadi as ca
import numpy as np
import pytest

from workbench.plan import OCP, Built, make_transcription
from workbench.plan import derivatives as D
from workbench.plan.nlp import TranscribedNLP
from workbench.problem import problem_from_dict


def _problem(method="hermite_simpson", N=12, objective=None, limits=None, duration=2.0):
    return problem_from_dict({
        "model": {"builtin": "two_link_planar"},
        "limits": limits or {"tau": {"max": 20.0}},
        "task": {"start": {"q": [-np.pi / 2, 0.0], "dq": [0.0, 0.0]},
                 "goal": {"q": [np.pi / 2, 0.0], "dq": [0.0, 0.0]}, "duration": duration,
                 "objective": objective or {"effort": 1.0}},
        "plan": {"method": method, "intervals": N, "dynamics": "explicit",
                 "options": {"tol": 1e-8}}})


def _nlp(pr):
    ocp = OCP(pr, pr.build_model())
    return TranscribedNLP(ocp, make_transcription(pr.plan), ocp.initial_mesh(pr.plan.intervals),
                          implicit=False, assemble=True)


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
])
def test_assembled_derivatives_equal_casadis(method, objective, limits):
    nlp = _nlp(_problem(method, objective=objective, limits=limits))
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


def test_free_time_and_multiple_shooting_keep_casadis_derivatives():
    pr = _problem(duration={"free": True, "min": 1.0, "max": 3.0})
    assert D.assembled_derivatives(_nlp(pr)) is None
    assert D.assembled_derivatives(_nlp(_problem("multiple_shooting"))) is None


def test_the_assembled_build_is_faster_at_the_same_optimum():
    pr = _problem(N=100)
    model = pr.build_model()
    real = D.explicit_derivatives

    def build():
        c0 = time.process_time()
        ocp = OCP(pr, model)
        b = Built(ocp, make_transcription(pr.plan), ocp.initial_mesh(100), pr.plan)
        return b, time.process_time() - c0
    try:
        new, t_new = build()
        D.explicit_derivatives = lambda nlp: None          # CasADi's own derivatives
        old, t_old = build()
    finally:
        D.explicit_derivatives = real
    assert new.nlp.g_oracle is not None and old.nlp.g_oracle is None
    p_new, p_old = new.solve(), old.solve()
    assert p_new.success and p_old.success
    assert p_new.iterations == p_old.iterations
    assert p_new.objective == pytest.approx(p_old.objective, rel=1e-9)
    # measured 0.07 s against 0.37 s of CPU (N = 100, a loaded 2-core machine)
    assert t_new < 0.5 * t_old, (t_new, t_old)
