"""Fatrop's stage layout with the minimal state (:class:`workbench.plan.stagewise.StageLayout`):
the end knot's state is the interval's own end state Φ_k (its last defect rows solved), only
the rest that the interval reads is copied. Oracle: Ipopt on the plain layout."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from workbench.plan import OCP, PlanSolver, make_transcription
from workbench.plan.diagnostics import worst_violations
from workbench.plan.nlp import TranscribedNLP
from workbench.problem import problem_from_dict

N = 8
NQ = 2


def two_link(method, dynamics, solver="ipopt", **plan):
    """Two-link arm, rest to rest over a short motion near hanging (one optimum), minimum
    effort."""
    return problem_from_dict({
        "model": {"builtin": "two_link_planar"}, "limits": {"tau": {"max": 40.0}},
        "task": {"start": {"q": [-1.5708, 0.0], "dq": [0.0, 0.0]},
                 "goal": {"q": [-1.0, -0.4], "dq": [0.0, 0.0]}, "duration": 1.0,
                 "objective": {"effort": 1.0}},
        "plan": {"method": method, "intervals": N, "dynamics": dynamics, "substeps": 1,
                 "solver": solver, "options": {"tol": 1e-10, "compile": False}, **plan}})


def min_time(method, dynamics, solver="ipopt"):
    return problem_from_dict({
        "model": {"lagrangian": {"coordinates": ["x"], "kinetic": "0.5*dx^2"}},
        "limits": {"tau": {"max": 1.0}},
        "task": {"start": {"q": [0.0], "dq": [0.0]}, "goal": {"q": [1.0], "dq": [0.0]},
                 "duration": {"free": True, "min": 0.5, "max": 6.0, "guess": 3.0},
                 "objective": {"time": 1.0, "effort": 0.1}},
        "plan": {"method": method, "intervals": 10, "dynamics": dynamics, "substeps": 1,
                 "solver": solver, "options": {"tol": 1e-10, "compile": False}}})


def solver_of(pr):
    ocp = OCP(pr, pr.build_model())
    return PlanSolver(ocp, make_transcription(pr.plan), ocp.initial_mesh(pr.plan.intervals),
                      pr.plan)


def expected_structure(method, implicit, nq, free=False, nz=0):
    """nx/nu the minimal layout gives, from its definition (not from a run): the state is
    q, q̇, τ (and q̈ where the next interval's collocation rows read it), T when free; the
    input: each interior point's variables, the stage variables, the copies (τ; q̈ in
    implicit collocation, q̇ in explicit collocation) and, in implicit multiple shooting, the
    knot's own q̈. In implicit collocation an interior point's q, q̇ are solved out (its q̈
    and τ remain inputs), in implicit multiple shooting the lifted stage states."""
    nv = (4 if implicit else 3) * nq
    m = {"trapezoidal": 1, "hermite_simpson": 2, "radau": 3, "multiple_shooting": 1}[method]
    if method == "multiple_shooting":
        # implicit: of the lifted RK4 variables (S substeps: 3 S stage states, S - 1
        # substep ends, 4 S stage q̈) the stage states are solved out
        S = (nz // nq + 2) // 12 if implicit else 0
        nx, nu = 3 * nq, (nq + 4 * S * nq + (S - 1) * 2 * nq if implicit else 0) + nq
    else:
        nx, nu = nv, (m - 1) * (nv - (2 * nq if implicit else 0)) + 2 * nq
    return nx + int(free), nu


CASES = [(m, d) for m in ("trapezoidal", "hermite_simpson", "radau", "multiple_shooting")
         for d in ("implicit", "explicit")]


@pytest.mark.parametrize("method,dynamics", CASES)
def test_fatrop_minimal_layout_reaches_ipopts_optimum(method, dynamics):
    ref = solver_of(two_link(method, dynamics)).solve()
    fs = solver_of(two_link(method, dynamics, "fatrop"))
    p = fs.solve()
    assert ref.success and p.success, (p.status, p.violations)
    assert p.objective == pytest.approx(ref.objective, rel=1e-6)
    np.testing.assert_allclose(p.trajectory.q, ref.trajectory.q, atol=1e-6)
    np.testing.assert_allclose(p.trajectory.tau, ref.trajectory.tau, atol=1e-5)
    ss = p.stats["stage_structure"]
    nz = fs.nlp.layout.nz
    assert (ss["nx"], ss["nu"]) == expected_structure(method, dynamics == "implicit", NQ, nz=nz)
    # the plain diagnostics read the solution: defects ~0
    assert p.max_defect < 1e-8


def test_explicit_multiple_shooting_is_six_by_two():
    ss = solver_of(two_link("multiple_shooting", "explicit", "fatrop")).solve().stats
    assert (ss["stage_structure"]["nx"], ss["stage_structure"]["nu"]) == (6, 2)


@pytest.mark.parametrize("method,dynamics", [("hermite_simpson", "implicit"),
                                             ("radau", "explicit"),
                                             ("multiple_shooting", "explicit"),
                                             ("multiple_shooting", "implicit")])
def test_free_final_time(method, dynamics):
    ref = solver_of(min_time(method, dynamics)).solve()
    fs = solver_of(min_time(method, dynamics, "fatrop"))
    p = fs.solve()
    assert ref.success and p.success, (p.status, p.violations)
    assert p.T == pytest.approx(ref.T, rel=1e-6)
    assert p.objective == pytest.approx(ref.objective, rel=1e-6)
    ss = p.stats["stage_structure"]
    assert (ss["nx"], ss["nu"]) == expected_structure(method, dynamics == "implicit", 1,
                                                      free=True, nz=fs.nlp.layout.nz)


def _nlps(method, dynamics, free=False):
    pr = min_time(method, dynamics) if free else two_link(method, dynamics)
    ocp = OCP(pr, pr.build_model())
    sch = make_transcription(pr.plan)
    mesh = ocp.initial_mesh(pr.plan.intervals)
    imp = dynamics == "implicit"
    return (TranscribedNLP(ocp, sch, mesh, implicit=imp, compile=False),
            TranscribedNLP(ocp, sch, mesh, implicit=imp, compile=False, stagewise=True))


@pytest.mark.parametrize("method,dynamics,free", [("hermite_simpson", "implicit", False),
                                                  ("trapezoidal", "explicit", True),
                                                  ("multiple_shooting", "explicit", True),
                                                  ("multiple_shooting", "implicit", False)])
def test_maps_and_the_dynamics_rows_factor(method, dynamics, free):
    plain, st = _nlps(method, dynamics, free)
    sl = st.stage
    n = plain.w.shape[0]
    rng = np.random.default_rng(3)
    w = 0.1 * rng.standard_normal(n)
    if free:
        w[-1] = 2.0
    # a vector of the stage layout's: the interior states solved out read from the rest
    w = sl.from_stage_x(sl.to_stage_x(w))
    ws = sl.to_stage_x(w)
    np.testing.assert_array_equal(sl.from_stage_x(ws), w)
    assert sl.n == sum(sl.nx) + sum(sl.nu)
    g = rng.standard_normal(plain.g.shape[0])
    kept = sl.gpos >= 0                        # the interior defect rows: solved out
    np.testing.assert_array_equal(sl.from_stage_g(sl.to_stage_g(g))[kept], g[kept])
    assert not np.any(sl.from_stage_g(sl.to_stage_g(g))[~kept])
    # every stage row is a plain row, a dynamics row or an interior state's bound, each once
    # (a solved end defect row is its dynamics row)
    mapped = np.concatenate([sl.gpos[kept], sl.held_rows])
    assert np.unique(mapped).size == mapped.size
    rows = np.concatenate([mapped, sl.gap_rows])
    assert set(rows.tolist()) == set(range(sl.n_g))
    # the plain g through the stage NLP is the stage g mapped back
    gp = np.array(ca.Function("g", [plain.w], [plain.g])(w)).ravel()
    gs = np.array(ca.Function("g", [sl.x], [sl.g])(ws)).ravel()
    np.testing.assert_allclose(np.array(st.g_function()(w)).ravel(), sl.from_stage_g(gs),
                               atol=1e-12)
    # the last defect rows: plain d_g = A (v_{k+1} - Φ_k), the stage's dynamics rows
    blk = next(b for b in plain.blocks if b.name == "defect")
    nx, m = 2 * plain.nq, plain.m
    h = (w[-1] if free else plain.ocp.T_guess) * np.diff(plain.mesh)
    for k in range(plain.N):
        r = blk.offset + k * blk.expr.shape[0] + (m - 1) * nx + np.arange(nx)
        dp, ds_ = gp[r], gs[sl.gpos[r]]
        if method == "multiple_shooting":       # A = I
            np.testing.assert_allclose(dp, ds_, atol=1e-12)
        elif method == "trapezoidal" and dynamics == "explicit":   # q rows only: A_qq = I
            np.testing.assert_allclose(dp[:plain.nq], ds_[:plain.nq], atol=1e-12)
        else:                                     # HS: [[I, -h/6 I], [0, I]]
            nq = plain.nq
            np.testing.assert_allclose(dp[nq:], ds_[nq:], atol=1e-12)
            np.testing.assert_allclose(dp[:nq], ds_[:nq] - h[k] / 6 * ds_[nq:], atol=1e-12)
    # dynamics rows: identity on x_{k+1}
    J = ca.Function("J", [sl.x], [ca.jacobian(sl.g, sl.x)])(ws)
    J = np.array(ca.DM(J))
    for k in range(sl.N):
        rk = sl.gap_rows[k * sl.nx[k + 1]:(k + 1) * sl.nx[k + 1]]
        xs = sl.x_start[k + 1] + np.arange(sl.nx[k + 1])
        np.testing.assert_array_equal(J[np.ix_(rk, xs)], np.eye(sl.nx[k + 1]))
        later = np.arange(sl.x_start[k + 1] + sl.nx[k + 1], sl.n)
        assert not np.any(J[np.ix_(rk, later)])


def test_failed_fatrop_solve_names_the_rows():
    pr = two_link("hermite_simpson", "implicit", "fatrop")
    pr = problem_from_dict({**pr.raw, "plan": {**pr.raw["plan"],
                                               "options": {"max_iter": 1, "compile": False}}})
    p = solver_of(pr).solve()
    assert not p.success and isinstance(p.status, str)
    assert p.violations and all("t=" in v for v in p.violations), p.violations
    # a solved end defect row (a dynamics row of the stage NLP) is named as the plain row:
    # knot 3's q[1] moved off a solution breaks interval 2's end defect
    ok = solver_of(two_link("hermite_simpson", "implicit", "fatrop"))
    sol = ok.solve()
    nlp = ok.nlp
    w = ok.last_w.copy()
    w[nlp.knot_index[3] * nlp.layout.nv + 1] += 0.05
    g = np.array(nlp.g_function()(w)).ravel()
    top = worst_violations(nlp, w, g, sol.T, n=10)
    assert any(v.startswith("q[1] defect (point 1) in interval 2") and "(by 0.05)" in v
               for v in top), top
    # only the two intervals that knot 3 ends and starts
    assert not any("defect" in v and not ("interval 2" in v or "interval 3" in v)
                   for v in top), top


@pytest.mark.parametrize("method", ["hermite_simpson", "radau"])
def test_interior_states_solved_out_keep_their_bounds(method):
    """Implicit collocation solves the interior points' q, q̇ out of Fatrop's stages
    (Transcription.interval_state_function); their bounds become rows of the stage. With a
    speed limit that binds, Fatrop reaches Ipopt's optimum and holds the limit at the
    interior points too, and the bound's multipliers come back on the plain layout."""
    def pr(solver):
        # (Fatrop stops short of tol 1e-10 with this limit, and at some other limits, in
        # the layout before this one as well: its bound handling, noted in issue 14)
        raw = two_link(method, "implicit", solver).raw
        plan = {**raw["plan"], "options": {**raw["plan"]["options"], "tol": 1e-8}}
        return problem_from_dict({**raw, "plan": plan,
                                  "limits": {**raw["limits"], "dq": {"max": 0.9}}})

    ref = solver_of(pr("ipopt")).solve()
    fs = solver_of(pr("fatrop"))
    p = fs.solve()
    assert ref.success and p.success, (p.status, p.violations)
    assert p.objective == pytest.approx(ref.objective, rel=1e-6)
    sl = fs.nlp.stage
    assert sl.derived.size and sl.held.size == sl.derived.size // 2     # the q̇ entries
    dq = p.points["dq"]
    assert np.abs(dq).max() == pytest.approx(0.9, abs=1e-7)        # it binds, and holds
    interior = [j for j in range(dq.shape[1]) if j % fs.nlp.m]
    assert np.abs(dq[:, interior]).max() > 0.9 - 1e-6               # ... at interior points
    # the defects hold on the plain layout (the solved-out states are read back)
    assert p.max_defect < 1e-8
    # the interior bounds' multipliers from their rows: nonzero where the limit binds
    lam = sl.from_stage_lam_x(np.zeros(sl.n), np.ones(sl.n_g))
    assert np.all(lam[sl.derived[sl.held]] == 1.0)
    assert not np.any(np.delete(lam, sl.derived[sl.held]))
