"""The clearance rows' Jacobian and Lagrangian Hessian, built for one sample and placed
(plan/derivatives.local_derivatives), are CasADi's own derivatives of the same NLP: rows at
every point and between the knots, implicit and explicit dynamics, a fixed and a free final
time (where the between-knot rows read T)."""
from __future__ import annotations

import copy

import casadi as ca
import numpy as np
import pytest

from workbench.plan.clearance import ClearRow
from workbench.plan.derivatives import _scatter, local_blocks
from workbench.plan.nlp import TranscribedNLP
from workbench.plan.ocp import OCP
from workbench.plan.transcriptions import make_transcription
from workbench.problem import problem_from_dict

RAW = {"model": {"builtin": "two_link_planar",
                 "collision": {"radius": 0.05, "min_distance": 0.02}},
       "limits": {"tau": {"max": 60.0}},
       "task": {"start": {"q": [0.0, 0.0], "dq": [0, 0]}, "goal": {"q": [1.6, 0.0], "dq": [0, 0]},
                "duration": 2.0,
                "obstacles": [{"name": "block", "box": {"center": [1.0, 0.9], "size": [0.3, 0.3],
                                                        "angle": 0.3}},
                              {"name": "ball", "circle": {"center": [-0.6, 1.2], "radius": 0.2}}]},
       "plan": {"method": "hermite_simpson", "intervals": 6}}


def _nlp(dynamics, free_time, method="hermite_simpson"):
    raw = copy.deepcopy(RAW)
    raw["plan"]["dynamics"] = dynamics
    raw["plan"]["method"] = method
    if free_time:
        raw["task"]["duration"] = {"free": True, "guess": 2.0, "min": 0.5, "max": 4.0}
        raw["task"]["objective"] = {"effort": 1.0, "time": 1.0}
    pr = problem_from_dict(raw)
    ocp = OCP(pr, pr.build_model())
    pc = ocp.plan_collision
    rows = [ClearRow(w, -1, 0.0) for w in range(len(pc.pairs)) if w not in pc.skip]
    rows += [ClearRow(0, k, s) for k in (0, 2, 5) for s in (0.2, 0.7)]
    rows += [ClearRow(1, 3, 0.4)]
    sch = make_transcription(pr.plan)
    return TranscribedNLP(ocp, sch, ocp.initial_mesh(6), implicit=dynamics == "implicit",
                          compile=False, assemble=True, dense_rows=rows)


@pytest.mark.parametrize("dynamics,free_time,method", [
    ("implicit", False, "hermite_simpson"), ("implicit", True, "hermite_simpson"),
    ("explicit", False, "hermite_simpson"), ("implicit", False, "radau")])
def test_placed_clearance_derivatives_equal_casadis(dynamics, free_time, method):
    nlp = _nlp(dynamics, free_time, method)
    locs = local_blocks(nlp)
    assert {b.name for b in locs} >= {"clearance", "clearance_between_0", "clearance_between_1"}
    d = nlp.assembled_derivatives()
    assert d is not None
    rng = np.random.default_rng(3)
    nx, ng = nlp.w.shape[0], nlp.g.shape[0]
    x = nlp.pack(nlp_guess(nlp)) + 0.05 * rng.normal(size=nx)
    lg, lf = rng.normal(size=ng), 0.7
    lam_f, lam_g = ca.MX.sym("lf"), ca.MX.sym("lg", ng)
    J_ref = ca.Function("j", [nlp.w], [ca.jacobian(nlp.g, nlp.w)])(x)
    H_ref = ca.Function("h", [nlp.w, lam_f, lam_g], [ca.triu(ca.hessian(
        lam_f * nlp.J + ca.dot(lam_g, nlp.g), nlp.w)[0])])(x, lf, lg)
    g, J = d["jac_g"](x, [])
    H = d["hess_lag"](x, [], lf, lg)
    assert np.allclose(np.asarray(g).ravel(), np.asarray(nlp.g_function()(x)).ravel(), atol=1e-12)
    # the clearance rows are nonzero where they should be (the check below is not vacuous)
    rows = np.concatenate([np.arange(b.offset, b.offset + b.size) for b in locs])
    Jd = np.asarray(ca.densify(J))
    assert np.abs(Jd[rows]).sum() > 1.0
    assert np.allclose(Jd, np.asarray(ca.densify(J_ref)), atol=1e-9)
    assert np.allclose(np.asarray(ca.densify(H)), np.asarray(ca.densify(H_ref)), atol=1e-9)


def nlp_guess(nlp):
    from workbench.plan.guess import linear_guess
    return linear_guess(nlp)[0]


def test_scatter_sums_entries_at_one_place():
    v = ca.MX.sym("v", 4)
    M = _scatter(np.array([0, 2, 0, 1]), np.array([1, 0, 1, 1]), v, 3, 2)
    f = ca.Function("f", [v], [ca.densify(M)])
    out = np.asarray(f([1.0, 2.0, 3.0, 4.0]))
    assert np.array_equal(out, np.array([[0.0, 4.0], [0.0, 4.0], [2.0, 0.0]]))
