"""Limits between the knots (workbench.plan.dense_bounds): checked on the scheme's own
interpolant, held by rows at the worst points and re-solves (bound passes)."""
import numpy as np
import pytest

from workbench.plan import plan
from workbench.plan.dense_bounds import (BOUND_TOL, dense_check, interpolant_coefficients,
                                         split_mesh)
from workbench.plan.ocp import OCP
from workbench.plan.transcriptions import TRANSCRIPTIONS
from workbench.problem import problem_from_dict


def two_link(N, method="hermite_simpson", dq=2.5, tau=20.0):
    """Swing-up against a joint-speed limit: the plan rides it, and at the knots only the
    q̇ cubic (and the slope of the q curve) overshoot between them."""
    return problem_from_dict({
        "model": {"builtin": "two_link_planar"},
        "limits": {"tau": {"max": tau}, "dq": {"max": dq}},
        "task": {"start": {"q": [-np.pi / 2, 0.0], "dq": [0.0, 0.0]},
                 "goal": {"q": [np.pi / 2, 0.0], "dq": [0.0, 0.0]}, "duration": 2.0,
                 "objective": {"effort": 1.0}},
        "plan": {"method": method, "intervals": N}})


def _dense_speed(p, dq_max):
    """max |q̇|/limit on a fine grid, of the q̇ curve and of d/dt of the q curve."""
    tk = p.mesh
    t = np.concatenate([np.linspace(tk[k], tk[k + 1], 101) for k in range(tk.size - 1)])
    d = p.trajectory.dense(t)
    eps = 1e-7
    slope = (p.trajectory.dense(np.clip(t + eps, 0, tk[-1]))["q"]
             - p.trajectory.dense(np.clip(t - eps, 0, tk[-1]))["q"]) / (
                 np.clip(t + eps, 0, tk[-1]) - np.clip(t - eps, 0, tk[-1]))
    return np.max(np.abs(d["dq"])) / dq_max, np.max(np.abs(slope)) / dq_max


@pytest.mark.parametrize("method", ["hermite_simpson", "trapezoidal", "radau"])
def test_limits_violated_between_knots_are_held_by_the_passes(method):
    pr = two_link(10, method)
    off = plan(pr, bound_passes=0)
    on = plan(pr)
    assert off.success and on.success
    # without the passes: inside the limits at the points, outside between them, and said so
    assert off.bound_passes == 0 and off.dense_violation > 10 * BOUND_TOL
    assert any("between knots" in v for v in off.violations)
    assert max(_dense_speed(off, 2.5)) > 1 + 10 * BOUND_TOL
    # with them: held on the fine grid (both the q̇ curve and the slope of q), recorded
    assert 1 <= on.bound_passes <= 5 and on.dense_violation <= BOUND_TOL
    assert on.stats["bound_passes"] == on.bound_passes and on.stats["bound_rows"] > 0
    assert not on.violations
    assert max(_dense_speed(on, 2.5)) <= 1 + BOUND_TOL + 1e-6
    assert on.max_defect < 1e-6
    # more constrained: no lower objective
    assert on.objective >= off.objective - 1e-9


def test_no_violation_costs_nothing_and_changes_nothing():
    pr = two_link(10, dq=60.0, tau=100.0)       # the limits far away
    a, b = plan(pr, bound_passes=0), plan(pr)
    assert b.bound_passes == 0 and b.dense_violation <= BOUND_TOL
    assert b.objective == a.objective and b.iterations == a.iterations
    np.testing.assert_array_equal(b.trajectory.q, a.trajectory.q)


def test_dense_check_finds_the_position_slope_too():
    pr = two_link(10)
    p = plan(pr, bound_passes=0)
    v = dense_check(p.trajectory.dense, OCP(pr, pr.build_model()))
    kinds = {x.kind for x in v}
    assert {"dq", "dq_of_q"} <= kinds and v == sorted(v, key=lambda x: -x.relative)
    assert all(0.0 <= x.s <= 1.0 and x.relative > BOUND_TOL for x in v)


@pytest.mark.parametrize("method", ["trapezoidal", "hermite_simpson", "radau"])
def test_interpolant_coefficients_reproduce_the_scheme(method):
    sch = TRANSCRIPTIONS[method]()
    rng = np.random.default_rng(1)
    m = sch.m
    X, F, U = (rng.standard_normal((2, m + 1)) for _ in range(3))
    for s in (0.0, 0.2, 0.77, 1.0):
        a, b, c, d, e = interpolant_coefficients(sch, s)
        it = sch.interpolate(np.array([s]), 0.3, X, F, U, np.zeros((0, m + 1)))
        np.testing.assert_allclose(it.x[:, 0], X @ a + 0.3 * F @ b, atol=1e-12)
        np.testing.assert_allclose(it.xdot[:, 0], X @ c / 0.3 + F @ d, atol=1e-12)
        np.testing.assert_allclose(it.u[:, 0], U @ e, atol=1e-12)


def test_multiple_shooting_splits_intervals_instead():
    assert interpolant_coefficients(TRANSCRIPTIONS["multiple_shooting"](), 0.3) is None

    class V:
        interval = 1

    assert np.allclose(split_mesh(np.array([0.0, 1.0, 2.0]), [V()]), [0.0, 1.0, 1.5, 2.0])


def test_hull_rows_are_the_bernstein_coefficients_and_hold_the_interval_whole():
    """A pass's rows on Hermite-Simpson are the curve's Bernstein coefficients on the pieces
    (HULL_PIECES) of each offending interval (the cubic's degree is found by the scheme's own
    interpolant); with them inside the limits the interval is held everywhere."""
    from workbench.plan.dense_bounds import (HULL_PIECES, DenseRow, hull_degree,
                                             row_coefficients)
    hs = TRANSCRIPTIONS["hermite_simpson"]()
    assert hull_degree(hs) == 3 and hull_degree(TRANSCRIPTIONS["trapezoidal"]()) == 2
    assert hull_degree(TRANSCRIPTIONS["multiple_shooting"]()) == 0     # falls back
    # the q̇ cubic on [0, 1/P]: x(s) = x0 + h (f0 s + a s²/2 + b s³/3); its first inner
    # Bernstein coefficient there is x0 + h f0 / (3 P) (along the tangent at 0)
    P = HULL_PIECES
    a, b, c, d, e = row_coefficients(hs, DenseRow("dq", 0, 0, 1 / (3 * P), 1))
    np.testing.assert_allclose(a, [1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(b, [1 / (3 * P), 0.0, 0.0], atol=1e-12)
    # every row's hull bounds the curve: random point values, the curve on a fine grid
    rng = np.random.default_rng(1)
    n = hull_degree(hs)
    X, F, U = (rng.standard_normal((1, 3)) for _ in range(3))
    h = 0.3
    s = np.linspace(0, 1, 401)
    from workbench.plan.dense_bounds import interpolant_coefficients
    curve = np.array([X[0] @ interpolant_coefficients(hs, si)[0]
                      + h * F[0] @ interpolant_coefficients(hs, si)[1] for si in s])
    coef = [X[0] @ co[0] + h * F[0] @ co[1]
            for co in (row_coefficients(hs, DenseRow("dq", 0, 0, j / (P * n), j))
                       for j in range(1, P * n))] + [curve[0], curve[-1]]
    assert min(coef) <= curve.min() + 1e-12 and curve.max() <= max(coef) + 1e-12


def test_the_passes_hold_the_held_intervals_exactly():
    pr = two_link(10)
    on = plan(pr)
    rows = on.stats["bound_rows"]
    assert rows > 0 and on.bound_passes <= 2
    assert max(_dense_speed(on, 2.5)) <= 1 + 1e-6        # held, not only within BOUND_TOL


@pytest.mark.parametrize("solver", ["ipopt", "fatrop"])
def test_multiple_shootings_substep_ends_hold_the_limits(solver):
    """Implicit multiple shooting's substep ends (lifted states on the trajectory, at
    s = i/S inside each interval) carry the q̇ limits, the RK4 stage states do not (they are
    not points of the trajectory); a plan that rides the limit holds it there, Ipopt and
    Fatrop alike (Fatrop has the substep ends in its stages)."""
    from workbench.plan import Built, make_transcription
    pr = two_link(12, "multiple_shooting", dq=4.0)
    pr = problem_from_dict({**pr.raw, "plan": {**pr.raw["plan"], "solver": solver,
                                               "options": {"tol": 1e-8}}})
    ocp = OCP(pr, pr.build_model())
    b = Built(ocp, make_transcription(pr.plan), ocp.initial_mesh(12), pr.plan)
    nlp, L = b.nlp, b.nlp.layout
    _, zx, _, zb, _ = nlp.scheme.lifted_states(2 * nlp.nq)
    sl = slice(L.n_point_vars, L.n_point_vars + L.nz * L.N)
    lbz = nlp.lbx[sl].reshape(L.nz, L.N, order="F")
    ubz = nlp.ubx[sl].reshape(L.nz, L.N, order="F")
    dq_rows = zb.reshape(-1, 2 * nlp.nq)[:, nlp.nq:].reshape(-1)
    assert np.all(ubz[dq_rows] == 4.0) and np.all(lbz[dq_rows] == -4.0)
    assert np.all(np.isinf(ubz[zx])) and np.all(np.isinf(lbz[zx]))
    p = b.solve()
    assert p.success
    _, Z, _ = nlp.unpack(b.last_w)
    assert np.max(np.abs(Z[dq_rows])) <= 4.0 + 1e-6
    assert np.max(np.abs(Z[dq_rows])) >= 4.0 - 1e-3           # the limit binds there
    assert p.objective == pytest.approx(91.3223402, rel=1e-6)  # Ipopt's and Fatrop's


@pytest.mark.slow
def test_minimum_time_multiple_shooting_holds_its_speed_limits_in_few_passes(problems_dir):
    """problems/arm3_min_time.yaml with implicit multiple shooting (N = 20): with the
    limits at the substep ends the first plan exceeds q̇'s limit between the knots by about
    2 % (98 % with the knots alone, and five bound passes of 222-633 iterations each, 4.5
    minutes, left it 3 % over); the passes hold it within BOUND_TOL."""
    from workbench.problem import load_problem
    pr = load_problem(problems_dir / "arm3_min_time.yaml")
    pr = problem_from_dict({**pr.raw, "plan": {"method": "multiple_shooting", "intervals": 20}},
                           path=pr._path)
    p = plan(pr)
    assert p.success
    assert p.stats["bound_passes"] <= 3, p.stats["bound_pass_iterations"]
    assert p.dense_violation <= BOUND_TOL
    assert not [v for v in p.violations if "between knots" in v]
