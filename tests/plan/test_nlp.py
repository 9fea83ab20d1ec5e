"""The transcribed NLP without a solver (in the style of Drake's trajectory-optimization
tests): the decision vector set to known values 1, 2, 3, ..., the layout's round trips,
the stage-wise maps, and every scheme's defects evaluated by the NLP's own constraint
function against an independent numpy evaluation of the same formula. Nothing here
calls Ipopt (or any solver)."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from workbench.plan import OCP, TRANSCRIPTIONS, TranscribedNLP
from workbench.plan.mesh import refine_mesh
from workbench.plan.transcriptions import HermiteSimpson, Radau
from workbench.problem import problem_from_dict

K, G = 3.0, 2.0                # ẍ + K x = τ₀,  ÿ + G = τ₁
MESH = np.array([0.0, 0.1, 0.35, 0.6, 1.0])     # uneven on purpose
T_FIXED = 1.5


def _problem(free_time=False, method="hermite_simpson"):
    duration = ({"free": True, "min": 0.5, "max": 6.0, "guess": 2.0} if free_time
                else T_FIXED)
    return problem_from_dict({
        "model": {"lagrangian": {"coordinates": ["x", "y"], "params": {"k": K, "g": G},
                                 "kinetic": "0.5*dx^2 + 0.5*dy^2",
                                 "potential": "0.5*k*x^2 + g*y"}},
        "task": {"start": {"q": [0.0, 0.0]}, "goal": {"q": [1.0, 0.5]},
                 "duration": duration, "objective": {"effort": 1.0}},
        "plan": {"method": method, "intervals": MESH.size - 1, "substeps": 2}})


def _nlp(method="hermite_simpson", implicit=True, free_time=False, degree=3, stagewise=False):
    pr = _problem(free_time, method)
    ocp = OCP(pr, pr.build_model())
    cls = TRANSCRIPTIONS[method]
    scheme = (cls(degree=degree, substeps=2, implicit=implicit)
              if method == "multiple_shooting" else cls(degree=degree, substeps=2))
    return TranscribedNLP(ocp, scheme, MESH, implicit=implicit, compile=False,
                          stagewise=stagewise)


def _counting(n):
    """The decision vector 1, 2, 3, ... scaled small (so the dynamics stay tame)."""
    return np.arange(1.0, n + 1.0) / n


def _block(nlp, name, g):
    b = next(b for b in nlp.blocks if b.name == name)
    return g[b.offset:b.offset + b.size].reshape(b.expr.shape[0], -1, order="F")


def _g(nlp, w):
    return np.array(nlp.g_function()(w)).reshape(-1)


def _acc(q, dq, tau):
    """The model's forward dynamics, by hand: q̈ = τ − [K x, G]."""
    return tau - np.vstack([K * q[0], np.full(q.shape[1], G)])


# ---------------------------------------------------------------------------------------
# layout
@pytest.mark.parametrize("implicit", [True, False])
@pytest.mark.parametrize("free_time", [False, True])
@pytest.mark.parametrize("method", sorted(TRANSCRIPTIONS))
def test_unpack_of_pack_is_the_identity(method, implicit, free_time):
    nlp = _nlp(method, implicit, free_time)
    L = nlp.layout
    assert L.nv == (8 if implicit else 6)          # q, dq, (ddq), tau of two joints
    assert L.size == nlp.w.shape[0] == L.nv * nlp.P + L.nz * L.N + int(free_time)
    w = _counting(L.size)
    pts, Z, T = nlp.unpack(w)
    # the per-point rows come back where they were put
    V = w[:L.n_point_vars].reshape(L.nv, nlp.P, order="F")
    for key, sl in L.rows.items():
        if sl.stop > sl.start:
            np.testing.assert_array_equal(pts[key], V[sl])
    assert T == (w[-1] if free_time else T_FIXED)
    np.testing.assert_array_equal(nlp.pack(pts, Z, T if free_time else None), w)
    if not implicit:       # q̈ is no variable: unpack gives the model's
        np.testing.assert_allclose(pts["ddq"], _acc(pts["q"], pts["dq"], pts["tau"]),
                                   atol=1e-12)


def test_point_and_knot_times_and_the_first_variable_names():
    nlp = _nlp("hermite_simpson")
    assert nlp.P == 2 * (MESH.size - 1) + 1
    np.testing.assert_allclose(nlp.knot_times(T_FIXED), T_FIXED * MESH)
    np.testing.assert_allclose(nlp.point_times(1.0)[nlp.knot_index], MESH)
    np.testing.assert_allclose(nlp.point_times(1.0)[1::2], 0.5 * (MESH[:-1] + MESH[1:]))
    assert nlp.name_x(0, "upper", 1.0) == "q[0] upper at t=0 s"
    assert nlp.name_x(nlp.layout.nv + 3, "lower", 2.0).startswith("dq[1] lower at t=0.1 s")
    assert nlp.name_g(0, "", 1.0) == "q[0] defect (point 0) in interval 0 (t=0-0.1 s)"


# ---------------------------------------------------------------------------------------
# the stage-wise layout (fatrop's)
@pytest.mark.parametrize("free_time", [False, True])
@pytest.mark.parametrize("method", sorted(TRANSCRIPTIONS))
def test_stage_maps_round_trip(method, free_time):
    """The maps of the minimal stage layout (the rows themselves: tests/plan/test_stagewise.py):
    variables there and back, each copy c_k the copied entries of knot k+1, each T_k the final
    time, the copies unbounded, the rest with the plain bounds, T's multipliers summed."""
    nlp = _nlp(method, True, free_time, stagewise=True)
    sl = nlp.stage
    L = nlp.layout
    assert sl.n == sl.x.shape[0] == sum(sl.nx) + sum(sl.nu)
    w = _counting(L.size)
    ws = sl.to_stage_x(w)
    back = sl.from_stage_x(ws)
    # all but the interior states that implicit collocation solves out of the stages
    # (q, q̇ at the interior points), which are read from the rest (consistent there)
    d = sl.derived
    n_lifted = sl.z_states.size * nlp.N           # implicit multiple shooting's stage states
    assert d.size == (nlp.m - 1) * 2 * nlp.nq * nlp.N + n_lifted
    assert n_lifted == 0 or method == "multiple_shooting"
    np.testing.assert_array_equal(np.delete(back, d), np.delete(w, d))
    np.testing.assert_array_equal(back[d], np.array(sl.derived_fn(ws)).ravel() if d.size else [])
    np.testing.assert_array_equal(sl.to_stage_x(back), ws)
    V = w[:L.n_point_vars].reshape(L.nv, nlp.P, order="F")
    for k in range(sl.N):
        np.testing.assert_array_equal(ws[sl.pos_C[:, k]], V[sl.copied, nlp.knot_index[k + 1]])
    # the end knot's q, q̇ are solved (the interval's own end state), not copied
    assert not set(sl.copied.tolist()) & set(sl.solved.tolist())
    if free_time:
        assert np.all(ws[sl.pos_T] == w[-1])
    lbs, ubs = sl.to_stage_bounds(nlp.lbx, nlp.ubx)
    assert sl.copy.sum() == sl.copied.size * sl.N
    assert np.all(np.isneginf(lbs[sl.copy])) and np.all(np.isposinf(ubs[sl.copy]))
    np.testing.assert_array_equal(lbs[~sl.copy], nlp.lbx[sl.src[~sl.copy]])
    np.testing.assert_array_equal(ubs[~sl.copy], nlp.ubx[sl.src[~sl.copy]])
    ng = nlp.g.shape[0]
    g = _counting(ng)
    kept = sl.gpos >= 0                          # the interior defect rows: solved out
    np.testing.assert_array_equal(sl.from_stage_g(sl.to_stage_g(g, fill=-1.0))[kept], g[kept])
    lam = sl.from_stage_lam_x(np.ones(sl.n))
    assert lam.size == L.size and (lam[-1] == sl.N + 1 if free_time else True)


# ---------------------------------------------------------------------------------------
# defects at a known decision vector, against numpy
def _points(nlp, w):
    pts, Z, T = nlp.unpack(w)
    X = np.vstack([pts["q"], pts["dq"]])
    F = np.vstack([pts["dq"], pts["ddq"]])
    return X, F, pts["tau"], Z, T


@pytest.mark.parametrize("implicit", [True, False])
def test_trapezoidal_defects(implicit):
    nlp = _nlp("trapezoidal", implicit)
    w = _counting(nlp.layout.size)
    X, F, _, _, T = _points(nlp, w)
    h = T * np.diff(MESH)
    want = X[:, 1:] - X[:, :-1] - h / 2 * (F[:, :-1] + F[:, 1:])
    np.testing.assert_allclose(_block(nlp, "defect", _g(nlp, w)), want, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("implicit", [True, False])
def test_hermite_simpson_defects(implicit):
    nlp = _nlp("hermite_simpson", implicit)
    w = _counting(nlp.layout.size)
    X, F, _, _, T = _points(nlp, w)
    h = T * np.diff(MESH)
    x0, xm, x1 = X[:, 0:-1:2], X[:, 1::2], X[:, 2::2]
    f0, fm, f1 = F[:, 0:-1:2], F[:, 1::2], F[:, 2::2]
    want = np.vstack([xm - (x0 + x1) / 2 - h / 8 * (f0 - f1),
                      x1 - x0 - h / 6 * (f0 + 4 * fm + f1)])
    np.testing.assert_allclose(_block(nlp, "defect", _g(nlp, w)), want, rtol=1e-12, atol=1e-14)


def _radau_points(d):
    """The d Radau IIA points in (0, 1] (the roots of P_d − P_{d−1} on [−1, 1], mapped)."""
    leg = np.polynomial.legendre
    c = np.zeros(d + 1)
    c[d], c[d - 1] = 1.0, -1.0
    r = np.sort(np.real(leg.legroots(c)))
    return np.concatenate([[0.0], (r + 1.0) / 2.0])


def _derivative_matrix(nodes):
    """D[j, r] = ℓ_r'(nodes[j]) (barycentric form)."""
    n = nodes.size
    a = np.array([np.prod([nodes[i] - nodes[k] for k in range(n) if k != i]) for i in range(n)])
    D = np.zeros((n, n))
    for j in range(n):
        for r in range(n):
            if j != r:
                D[j, r] = a[j] / (a[r] * (nodes[j] - nodes[r]))
        D[j, j] = -D[j].sum()
    return D


@pytest.mark.parametrize("degree", [2, 3, 5])
@pytest.mark.parametrize("implicit", [True, False])
def test_radau_defects(degree, implicit):
    nlp = _nlp("radau", implicit, degree=degree)
    pts_ = _radau_points(degree)
    np.testing.assert_allclose(nlp.scheme.points, pts_, atol=1e-12)
    w = _counting(nlp.layout.size)
    X, F, TAU, _, T = _points(nlp, w)
    h = T * np.diff(MESH)
    D = _derivative_matrix(pts_)[1:]                   # (d, d+1): rows at the collocation points
    d, N = degree, MESH.size - 1
    want = np.zeros((X.shape[0] * d, N))
    for k in range(N):
        cols = slice(k * d, k * d + d + 1)
        want[:, k] = (X[:, cols] @ D.T - h[k] * F[:, cols][:, 1:]).reshape(-1, order="F")
    g = _g(nlp, w)
    np.testing.assert_allclose(_block(nlp, "defect", g), want, rtol=1e-10, atol=1e-12)
    # τ at the first point lies on the polynomial through the first interval's others
    Lu = np.array([np.prod([(0.0 - pts_[1:][i]) / (pts_[1:][r] - pts_[1:][i])
                            for i in range(d) if i != r]) for r in range(d)])
    np.testing.assert_allclose(_block(nlp, "tau_start", g)[:, 0],
                               TAU[:, 0] - TAU[:, 1:d + 1] @ Lu, rtol=1e-10, atol=1e-12)


def test_multiple_shooting_defects_explicit():
    nlp = _nlp("multiple_shooting", implicit=False)
    w = _counting(nlp.layout.size)
    X, _, TAU, _, T = _points(nlp, w)
    h = T * np.diff(MESH)
    S = nlp.scheme.substeps

    def f(x, u):
        q, dq = x[:2, None], x[2:, None]
        return np.concatenate([x[2:], _acc(q, dq, u[:, None])[:, 0]])

    want = np.zeros_like(X[:, 1:])
    for k in range(MESH.size - 1):
        x, dt = X[:, k].copy(), h[k] / S

        def u(s, k=k):
            return TAU[:, k] + (TAU[:, k + 1] - TAU[:, k]) * s

        for i in range(S):
            s0 = i / S
            k1 = f(x, u(s0))
            k2 = f(x + dt / 2 * k1, u(s0 + 0.5 / S))
            k3 = f(x + dt / 2 * k2, u(s0 + 0.5 / S))
            k4 = f(x + dt * k3, u(s0 + 1.0 / S))
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        want[:, k] = X[:, k + 1] - x
    np.testing.assert_allclose(_block(nlp, "defect", _g(nlp, w)), want, rtol=1e-12, atol=1e-14)


def test_multiple_shooting_implicit_stage_equations_vanish_on_a_consistent_vector():
    """Implicit RK4 is lifted: with every stage state and stage q̈ put where RK4 puts them
    (the model's dynamics, by hand), the stage equations are zero and the defect is the
    explicit scheme's."""
    nlp = _nlp("multiple_shooting", implicit=True)
    ref = _nlp("multiple_shooting", implicit=False)
    S, nx = nlp.scheme.substeps, 4
    w0 = _counting(ref.layout.size)
    X, _, TAU, _, T = _points(ref, w0)
    h = T * np.diff(MESH)
    pts = {"q": X[:2], "dq": X[2:], "tau": TAU, "ddq": _acc(X[:2], X[2:], TAU)}
    Z = np.zeros((nlp.layout.nz, MESH.size - 1))
    for k in range(MESH.size - 1):
        x, dt, z = X[:, k].copy(), h[k] / S, []
        for i in range(S):
            s = [i / S, (i + 0.5) / S, (i + 0.5) / S, (i + 1) / S]
            u = [TAU[:, k] + (TAU[:, k + 1] - TAU[:, k]) * sj for sj in s]
            xs, a = [x], []
            for j in range(4):
                a.append(_acc(xs[j][:2, None], xs[j][2:, None], u[j][:, None])[:, 0])
                if j < 3:
                    Kj = np.concatenate([xs[j][2:], a[j]])
                    xs.append(x + (dt if j == 2 else dt / 2) * Kj)
            Ks = [np.concatenate([xs[j][2:], a[j]]) for j in range(4)]
            xn = x + dt / 6 * (Ks[0] + 2 * Ks[1] + 2 * Ks[2] + Ks[3])
            z += [xs[1], xs[2], xs[3]] + a
            if i < S - 1:
                z.append(xn)
            x = xn
        Z[:, k] = np.concatenate(z)
    assert Z.shape[0] == nlp.scheme.nz(2) == S * (3 * nx + 4 * 2) + (S - 1) * nx
    w = nlp.pack(pts, Z)
    g = _g(nlp, w)
    np.testing.assert_allclose(_block(nlp, "stage_dynamics", g), 0.0, atol=1e-12)
    np.testing.assert_allclose(_block(nlp, "defect", g), _block(ref, "defect", _g(ref, w0)),
                               rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("method", sorted(TRANSCRIPTIONS))
def test_dynamics_residual_rows(method):
    """The implicit form's residual at every point: M q̈ + C q̇ + g − B τ, by hand."""
    nlp = _nlp(method, implicit=True)
    w = _counting(nlp.layout.size)
    pts, _, _ = nlp.unpack(w)
    want = pts["ddq"] - _acc(pts["q"], pts["dq"], pts["tau"])
    np.testing.assert_allclose(_block(nlp, "dynamics", _g(nlp, w)), want, rtol=1e-12,
                               atol=1e-14)


# ---------------------------------------------------------------------------------------
def test_refine_mesh_on_a_hand_made_error_profile():
    tk = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    tol = 1e-6
    # below tolerance everywhere: nothing to do
    assert refine_mesh(tk, np.full(4, 1e-7), tol, 4.0) is None
    # (η/tol)^(1/(order+1)): 1e3 -> 3.98 -> 4 pieces; 1.5 -> 1.08 -> at least 2;
    # 5e5 -> 13.8 -> at most 4; NaN counts as 16 -> 1.74 -> 2
    eta = np.array([1e-3, 1e-7, 1.5e-6, np.nan])
    new = refine_mesh(tk, eta, tol, 4.0)
    np.testing.assert_allclose(new, np.concatenate([np.linspace(0, 1, 5), [2.0],
                                                    np.linspace(2, 3, 3)[1:],
                                                    np.linspace(3, 4, 3)[1:]]))
    # order 2: 10 -> 10^(1/3) = 2.15 -> 3 pieces; 5e5 -> 4 pieces (the cap)
    new = refine_mesh(tk[:3], np.array([1e-5, 0.5]), tol, 2.0)
    np.testing.assert_allclose(new, np.concatenate([np.linspace(0, 1, 4),
                                                    np.linspace(1, 2, 5)[1:]]))
    # the old knots stay knots
    assert set(tk[:3]).issubset(set(new))


@pytest.mark.parametrize("scheme", [HermiteSimpson(), Radau(3), Radau(5)],
                         ids=["hs", "radau3", "radau5"])
def test_interval_states_solve_every_implicit_defect_row(scheme):
    """Implicit collocation: the states at points 1..m from the first point's and the q̈
    at every point (what the stage layout solves out of Fatrop's stages) make every defect
    row of the interval vanish; Hermite–Simpson's are the compressed scheme's closed form."""
    rng = np.random.default_rng(5)
    nq, m, h = 3, scheme.m, 0.37
    x0, A = rng.standard_normal(2 * nq), rng.standard_normal((nq, m + 1))
    Xu = np.array(scheme.interval_state_function(2 * nq)(h, x0, A))
    X = np.hstack([x0[:, None], Xu])
    d = np.array(ca.DM(scheme._defects(h, ca.DM(X), ca.DM(np.vstack([X[nq:], A])))))
    assert np.abs(d).max() < 1e-12
    if scheme.name == "hermite_simpson":
        q0, v0 = x0[:nq], x0[nq:]
        v1 = v0 + h / 6 * (A[:, 0] + 4 * A[:, 1] + A[:, 2])
        vm = (v0 + v1) / 2 + h / 8 * (A[:, 0] - A[:, 2])
        q1 = q0 + h / 6 * (v0 + 4 * vm + v1)
        qm = (q0 + q1) / 2 + h / 8 * (v0 - v1)
        np.testing.assert_allclose(Xu, np.column_stack([np.r_[qm, vm], np.r_[q1, v1]]),
                                   atol=1e-13)


@pytest.mark.parametrize("substeps", [1, 2, 3])
def test_lifted_rk4_states_solve_the_tie_rows(substeps):
    """Implicit multiple shooting: the lifted stage states from the knot state and the stage
    q̈ (MultipleShooting.lifted_states) make every tie row of the stage equations vanish;
    the rest of the rows are the residual at each stage."""
    from workbench.plan.transcriptions import MultipleShooting

    class Dyn:                                  # a residual that reads everything
        @staticmethod
        def residual(q, dq, ddq, u, e):
            return ddq + ca.sin(q) * dq - u

    nq, nx = 2, 4
    sch = MultipleShooting(substeps=substeps, implicit=True)
    fn, zx, za, zb, ties = sch.lifted_states(nx)
    nz = sch.nz(nq)
    assert sorted(np.r_[zx, za, zb].tolist()) == list(range(nz))
    assert zb.size == (substeps - 1) * nx
    rng = np.random.default_rng(2)
    h, x0 = 0.3, rng.standard_normal(nx)
    A = rng.standard_normal((nq, 4 * substeps))
    ends = rng.standard_normal((nx, substeps - 1))         # the substeps' ends: variables
    Z = np.zeros(nz)
    Z[za] = A.reshape(-1, order="F")
    Z[zb] = ends.reshape(-1, order="F")
    Z[zx] = np.array(fn(h, np.c_[x0, ends], A)).ravel()
    fd = sch.defect_function(nx, nq, 0, Dyn)
    d, c = fd(h, np.c_[x0, np.zeros(nx)], np.zeros((nx, 2)), np.zeros((nq, 2)), Z,
              np.zeros((0, 2)))
    c = np.array(c).ravel()
    assert np.abs(c[ties]).max() < 1e-13
    # the rest: the residual at every stage and the substep ends' ties
    assert ties.size == c.size - 4 * substeps * nq - (substeps - 1) * nx


def test_the_dynamics_are_built_once_per_model():
    """OCP takes the model's Dynamics from the model when they were built before (every
    plan() call, bound pass and start on one model); a model with other limits only shares
    them, and another model (other Functions) builds its own, which give its own residual."""
    from workbench.plan.ocp import Dynamics
    pr = _problem()
    model = pr.build_model()
    a, b = OCP(pr, model), OCP(pr, model)
    assert a.dyn is b.dyn
    lim = model.limits.updated(tau_max=np.full(model.nu, 7.0))
    assert OCP(pr, model.with_limits(lim)).dyn is a.dyn
    # a model whose Functions differ: its own Dynamics, with its own values
    raw = _problem().raw
    stiff = problem_from_dict({**raw, "model": {"lagrangian": {
        **raw["model"]["lagrangian"], "params": {"k": 5.0, "g": G}}}})
    other = Dynamics.of(stiff.build_model())
    assert other is not a.dyn
    q, dq, ddq = np.array([0.3, -0.2]), np.array([0.1, 0.4]), np.array([1.0, 2.0])
    for dyn, k in ((a.dyn, K), (other, 5.0)):
        r = np.array(dyn.res_fn(q, dq, ddq, np.zeros(2), np.zeros(0))).ravel()
        np.testing.assert_allclose(r, [ddq[0] + k * q[0], ddq[1] + G])
