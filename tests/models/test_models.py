"""Models against oracles: textbook closed forms, a second derivation route, physics.

Closed forms: Spong, Hutchinson & Vidyasagar, *Robot Modeling and Control* (two-link arm),
Kelly (2017) (cart-pole), the seed chapter's Lagrange example 1 (mass-spring-damper).
Properties for every model: M symmetric positive definite, Ṁ − 2C skew-symmetric,
forward dynamics inverts inverse dynamics, J is the Jacobian of fk, the power balance
dE/dt = q̇ᵀ B u − q̇ᵀ ∂F/∂q̇, and energy conservation of a passive simulation.
"""
from __future__ import annotations

import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from workbench import build_model, load_problem
from workbench.errors import ConfigError, ExpressionError
from workbench.models import library
from workbench.models.lagrangian import energy_equations, from_energies, from_lagrangian_spec
from workbench.models.library import LIBRARY

PROBLEMS = Path(__file__).resolve().parents[2] / "problems"
G = 9.81


def _v(x) -> np.ndarray:
    return np.array(ca.DM(x), dtype=float).reshape(-1)


def _m(x) -> np.ndarray:
    return np.atleast_2d(np.array(ca.DM(x), dtype=float))


def _states(nq, k=5, seed=0):
    """k random (q, dq, ddq) triples, each (nq,)."""
    rng = np.random.default_rng(seed)
    return [(rng.uniform(-math.pi, math.pi, nq), rng.normal(size=nq) * 2.0,
             rng.normal(size=nq) * 3.0) for _ in range(k)]


# -- the model zoo the property tests run over ----------------------------------------------
TWO_LINK_P = {"m1": 1.3, "m2": 0.7, "l1": 1.1, "l2": 0.9, "lc1": 0.4, "lc2": 0.6,
              "I1": 0.05, "I2": 0.08, "g": G}
NLINK_P = {"n": 3, "masses": [1.2, 0.8, 0.5], "lengths": [1.0, 0.8, 0.6],
           "lcs": [0.45, 0.35, 0.3], "inertias": [0.1, 0.05, 0.02]}


def _nlink(params):
    return build_model({"builtin": "n_link_planar", "params": params})


def _arm3():
    return build_model({"urdf": str(PROBLEMS / "robots" / "arm3.urdf"), "tip": "tool0"})


FACTORIES = {
    "mass_spring_damper": lambda: build_model({"builtin": "mass_spring_damper",
                                               "params": {"m": 2.0, "k": 30.0, "c": 0.5}}),
    "pendulum": lambda: build_model({"builtin": "pendulum",
                                     "params": {"m": 2.0, "l": 1.5, "lc": 1.2, "I": 0.1,
                                                "b": 0.3}}),
    "two_link_planar": lambda: build_model({"builtin": "two_link_planar",
                                            "params": {**TWO_LINK_P, "b1": 0.4, "b2": 0.7}}),
    "cart_pole": lambda: build_model({"builtin": "cart_pole",
                                      "params": {"mc": 1.5, "mp": 0.4, "l": 0.7}}),
    "acrobot": lambda: build_model({"builtin": "acrobot", "params": TWO_LINK_P}),
    "n_link_planar": lambda: _nlink({**NLINK_P, "damping": [0.2, 0.1, 0.3]}),
    "lagrangian_msd": lambda: build_model(load_problem(PROBLEMS / "mass_spring_damper.yaml").model),
    "urdf_arm3": _arm3,
}
_CACHE: dict = {}


def get_model(name):
    if name not in _CACHE:
        _CACHE[name] = FACTORIES[name]()
    return _CACHE[name]


def test_zoo_covers_the_library():
    assert set(LIBRARY) <= set(FACTORIES), "add every library model to FACTORIES"


# -- closed forms -------------------------------------------------------------------------
def _spong_two_link(p, q, dq):
    """M, C, g of the planar elbow arm (Spong, Hutchinson & Vidyasagar, §7.4)."""
    m1, m2, l1, lc1, lc2, I1, I2, g = (p[k] for k in ("m1", "m2", "l1", "lc1", "lc2", "I1",
                                                       "I2", "g"))
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    d11 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + I1 + I2
    d12 = m2 * (lc2**2 + l1 * lc2 * c2) + I2
    d22 = m2 * lc2**2 + I2
    M = np.array([[d11, d12], [d12, d22]])
    h = -m2 * l1 * lc2 * s2
    C = np.array([[h * dq[1], h * (dq[0] + dq[1])], [-h * dq[0], 0.0]])
    gv = np.array([(m1 * lc1 + m2 * l1) * g * math.cos(q[0]) + m2 * lc2 * g * math.cos(q[0] + q[1]),
                   m2 * lc2 * g * math.cos(q[0] + q[1])])
    return M, C, gv


@pytest.mark.parametrize("name", ["two_link_planar", "acrobot"])
def test_two_link_matches_spong(name):
    model = build_model({"builtin": name, "params": TWO_LINK_P})
    p = TWO_LINK_P
    for q, dq, ddq in _states(2, k=6):
        M, C, gv = _spong_two_link(p, q, dq)
        np.testing.assert_allclose(_m(model.M(q)), M, atol=1e-12)
        np.testing.assert_allclose(_m(model.C(q, dq)), C, atol=1e-12)
        np.testing.assert_allclose(_v(model.g(q)), gv, atol=1e-12)
        np.testing.assert_allclose(_v(model.inverse_dynamics(q, dq, ddq)),
                                   M @ ddq + C @ dq + gv, atol=1e-11)
        tip = [p["l1"] * math.cos(q[0]) + p["l2"] * math.cos(q[0] + q[1]),
               p["l1"] * math.sin(q[0]) + p["l2"] * math.sin(q[0] + q[1])]
        np.testing.assert_allclose(_v(model.fk(q)), tip, atol=1e-12)


def test_two_link_default_parameters_are_the_spec_table():
    model = build_model({"builtin": "two_link_planar"})
    p = {"m1": 1.0, "m2": 1.0, "l1": 1.0, "lc1": 0.5, "lc2": 0.5, "I1": 1 / 12, "I2": 1 / 12,
         "g": 9.81}
    for q, dq, _ in _states(2, k=3, seed=3):
        M, C, gv = _spong_two_link(p, q, dq)
        np.testing.assert_allclose(_m(model.M(q)), M, atol=1e-12)
        np.testing.assert_allclose(_m(model.C(q, dq)), C, atol=1e-12)
        np.testing.assert_allclose(_v(model.g(q)), gv, atol=1e-12)
    assert _v(model.damping([1.0, 2.0])).tolist() == [0.0, 0.0]
    assert model.joint_names == ["theta1", "theta2"]
    np.testing.assert_array_equal(model.B, np.eye(2))


def test_two_link_given_inertia_is_kept_and_damping_is_viscous():
    model = build_model({"builtin": "two_link_planar",
                         "params": {"m2": 3.0, "I2": 0.0, "b1": 0.4, "b2": 0.7}})
    M = _m(model.M([0.3, 0.0]))
    # m2 = 3, lc2 = 0.5, I2 = 0 as given (not m2 l2²/12)
    assert M[1, 1] == pytest.approx(3.0 * 0.25, abs=1e-12)
    np.testing.assert_allclose(_v(model.damping([2.0, -3.0])), [0.8, -2.1], atol=1e-14)


def test_acrobot_drives_only_the_elbow():
    model = build_model({"builtin": "acrobot"})
    assert (model.nq, model.nu) == (2, 1)
    np.testing.assert_array_equal(model.B, [[0.0], [1.0]])
    np.testing.assert_array_equal(model.actuated, [1])


@pytest.mark.parametrize("source", ["builtin", "lagrangian_file", "lagrangian_dict"])
def test_mass_spring_damper_equation(source):
    """m ẍ + c ẋ + k x = u (seed chapter, Lagrange example 1)."""
    if source == "builtin":
        m, k, c = 2.0, 30.0, 0.5
        model = build_model({"builtin": "mass_spring_damper", "params": {"m": m, "k": k, "c": c}})
    elif source == "lagrangian_file":
        m, k, c = 1.0, 40.0, 0.8            # the numbers in problems/mass_spring_damper.yaml
        model = build_model(load_problem(PROBLEMS / "mass_spring_damper.yaml").model)
    else:
        m, k, c = 3.0, 12.0, 0.25
        model = build_model({"lagrangian": {"coordinates": ["x"],
                                            "params": {"m": m, "k": k, "c": c},
                                            "kinetic": "0.5*m*dx^2", "potential": "0.5*k*x**2",
                                            "dissipation": "0.5*c*dx^2"}})
    assert (model.nq, model.nu) == (1, 1)
    np.testing.assert_array_equal(model.B, [[1.0]])
    for x, dx, ddx in [(0.3, -1.2, 4.0), (-2.0, 0.5, -0.7), (0.0, 0.0, 1.0)]:
        tau = _v(model.inverse_dynamics([x], [dx], [ddx]))
        assert tau[0] == pytest.approx(m * ddx + c * dx + k * x, abs=1e-12)
        u = 1.7
        ddq = _v(model.forward_dynamics([x], [dx], [u]))
        assert ddq[0] == pytest.approx((u - c * dx - k * x) / m, abs=1e-12)
    assert _m(model.C([0.3], [2.0]))[0, 0] == 0.0


def test_pendulum_equation():
    """θ = 0 hanging: (I + m lc²) θ̈ + b θ̇ + m g lc sin θ = τ; tool at (l sin θ, −l cos θ)."""
    m, l, lc, inertia, b = 2.0, 1.5, 1.2, 0.1, 0.3
    model = get_model("pendulum")
    for q, dq, ddq in _states(1, k=4):
        th, dth, ddth = q[0], dq[0], ddq[0]
        tau = (inertia + m * lc**2) * ddth + b * dth + m * G * lc * math.sin(th)
        assert _v(model.inverse_dynamics(q, dq, ddq))[0] == pytest.approx(tau, abs=1e-11)
        np.testing.assert_allclose(_v(model.fk(q)), [l * math.sin(th), -l * math.cos(th)],
                                   atol=1e-12)
    # the spec's defaults: m = l = lc = 1, I = b = 0
    d = build_model({"builtin": "pendulum"})
    assert _m(d.M([0.4]))[0, 0] == pytest.approx(1.0)
    assert _v(d.g([0.4]))[0] == pytest.approx(9.81 * math.sin(0.4))


def test_cart_pole_matches_kelly():
    """Kelly (2017), eqs. for the cart-pole with θ = 0 hanging down:
    (mc + mp) ẍ + mp l θ̈ cos θ − mp l θ̇² sin θ = u,  mp l ẍ cos θ + mp l² θ̈ + mp g l sin θ = 0,
    and his explicit forward dynamics (ẍ, θ̈)(θ, θ̇, u)."""
    mc, mp, l = 1.5, 0.4, 0.7
    model = get_model("cart_pole")
    assert (model.nq, model.nu) == (2, 1)
    np.testing.assert_array_equal(model.B, [[1.0], [0.0]])
    rng = np.random.default_rng(7)
    for q, dq, ddq in _states(2, k=6):
        th, dth = q[1], dq[1]
        s, c = math.sin(th), math.cos(th)
        tau = [(mc + mp) * ddq[0] + mp * l * ddq[1] * c - mp * l * dth**2 * s,
               mp * l * ddq[0] * c + mp * l**2 * ddq[1] + mp * G * l * s]
        np.testing.assert_allclose(_v(model.inverse_dynamics(q, dq, ddq)), tau, atol=1e-11)
        u = rng.normal() * 5
        xdd = (l * mp * s * dth**2 + u + mp * G * c * s) / (mc + mp * (1 - c**2))
        thdd = -(l * mp * c * s * dth**2 + u * c + (mc + mp) * G * s) / (l * mc + l * mp * (1 - c**2))
        np.testing.assert_allclose(_v(model.forward_dynamics(q, dq, [u])), [xdd, thdd],
                                   rtol=1e-11, atol=1e-11)
        np.testing.assert_allclose(_v(model.fk(q)), [q[0] + l * s, -l * c], atol=1e-12)
    d = build_model({"builtin": "cart_pole"})
    assert d.params == {"mc": 1.0, "mp": 0.3, "l": 0.5, "g": 9.81}


def test_lagrangian_cart_pole_equals_builtin():
    """The same energies typed as text give the builtin model (parser vs. hand-written SX)."""
    lag = {"coordinates": ["x", "th"], "params": {"mc": 1.5, "mp": 0.4, "l": 0.7, "g": G},
           "kinetic": "0.5*(mc + mp)*dx^2 + mp*l*dx*dth*cos(th) + 0.5*mp*l^2*dth^2",
           "potential": "-mp*g*l*cos(th)", "inputs": ["x"],
           "tip": ["x + l*sin(th)", "-l*cos(th)"]}
    a = build_model({"lagrangian": lag})
    b = get_model("cart_pole")
    np.testing.assert_array_equal(a.B, b.B)
    for q, dq, ddq in _states(2, k=4):
        np.testing.assert_allclose(_m(a.M(q)), _m(b.M(q)), atol=1e-12)
        np.testing.assert_allclose(_m(a.C(q, dq)), _m(b.C(q, dq)), atol=1e-12)
        np.testing.assert_allclose(_v(a.g(q)), _v(b.g(q)), atol=1e-12)
        np.testing.assert_allclose(_m(a.J(q)), _m(b.J(q)), atol=1e-12)


# -- the two routes ------------------------------------------------------------------------
@pytest.mark.parametrize("n", [2, 3])
def test_energy_route_equals_chain_route(n):
    """Euler-Lagrange from energies (library.planar_chain_energies + from_energies) and the
    spatial chain algorithms (library.n_link_planar) must give the same M, C, g, fk, J."""
    rng = np.random.default_rng(n)
    masses = rng.uniform(0.5, 2.0, n).tolist()
    lengths = rng.uniform(0.5, 1.5, n).tolist()
    lcs = [float(rng.uniform(0.2, 0.8) * li) for li in lengths]
    inertias = rng.uniform(0.01, 0.2, n).tolist()
    chain = library.n_link_planar({"n": n, "masses": masses, "lengths": lengths, "lcs": lcs,
                                   "inertias": inertias, "g": G})
    q, dq = ca.SX.sym("q", n), ca.SX.sym("dq", n)
    T, V, tip, tip_R = library.planar_chain_energies(q, dq, masses, lengths, lcs, inertias, G)
    energy = from_energies(f"energy_{n}", q, dq, T, V, tip=tip, tip_R=tip_R)
    assert chain.nq == energy.nq == n
    for qv, dqv, ddqv in _states(n, k=5, seed=10 + n):
        np.testing.assert_allclose(_m(chain.M(qv)), _m(energy.M(qv)), atol=1e-11)
        np.testing.assert_allclose(_m(chain.C(qv, dqv)), _m(energy.C(qv, dqv)), atol=1e-11)
        np.testing.assert_allclose(_v(chain.g(qv)), _v(energy.g(qv)), atol=1e-11)
        np.testing.assert_allclose(_v(chain.inverse_dynamics(qv, dqv, ddqv)),
                                   _v(energy.inverse_dynamics(qv, dqv, ddqv)), atol=1e-10)
        np.testing.assert_allclose(_v(chain.fk(qv)), _v(energy.fk(qv)), atol=1e-12)
        np.testing.assert_allclose(_m(chain.J(qv)), _m(energy.J(qv)), atol=1e-12)
        Tc, Vc = chain.energy(qv, dqv)
        Te, Ve = energy.energy(qv, dqv)
        assert float(Tc) == pytest.approx(float(Te), abs=1e-11)
        # potentials may differ by a constant only; both put the datum at the base
        assert float(Vc) == pytest.approx(float(Ve), abs=1e-11)


def test_two_link_planar_equals_n_link_planar_2():
    a = build_model({"builtin": "two_link_planar", "params": TWO_LINK_P})
    b = build_model({"builtin": "n_link_planar",
                     "params": {"n": 2, "masses": [TWO_LINK_P["m1"], TWO_LINK_P["m2"]],
                                "lengths": [TWO_LINK_P["l1"], TWO_LINK_P["l2"]],
                                "lcs": [TWO_LINK_P["lc1"], TWO_LINK_P["lc2"]],
                                "inertias": [TWO_LINK_P["I1"], TWO_LINK_P["I2"]]}})
    for q, dq, ddq in _states(2, k=4):
        np.testing.assert_allclose(_v(a.inverse_dynamics(q, dq, ddq)),
                                   _v(b.inverse_dynamics(q, dq, ddq)), atol=1e-10)
        np.testing.assert_allclose(_v(a.fk(q)), _v(b.fk(q)), atol=1e-12)


def test_n_link_planar_param_errors():
    with pytest.raises(ConfigError, match=r"model\.params\.masses: expected 2 values"):
        build_model({"builtin": "n_link_planar", "params": {"n": 2, "masses": [1, 2, 3]}})
    with pytest.raises(ConfigError, match=r"model\.params\.n: .*'two'"):
        build_model({"builtin": "n_link_planar", "params": {"n": "two"}})
    with pytest.raises(ConfigError, match=r"model\.params\.n: .*2\.5"):
        build_model({"builtin": "n_link_planar", "params": {"n": 2.5}})
    m = build_model({"builtin": "n_link_planar", "params": {"masses": [1.0, 1.0]}})
    assert m.nq == 2          # n follows the lists when not given


# -- properties of every model -------------------------------------------------------------
ZOO = list(FACTORIES)


@pytest.mark.parametrize("name", ZOO)
def test_mass_matrix_symmetric_positive_definite(name):
    model = get_model(name)
    for q, _, _ in _states(model.nq, k=6):
        M = _m(model.M(q))
        np.testing.assert_allclose(M, M.T, atol=1e-12)
        assert np.linalg.eigvalsh(M).min() > 0


@pytest.mark.parametrize("name", ZOO)
def test_Mdot_minus_2C_is_skew(name):
    """Ṁ − 2C skew-symmetric (Christoffel C); Ṁ by central differences along q̇."""
    model = get_model(name)
    eps = 1e-6
    for q, dq, _ in _states(model.nq, k=5, seed=1):
        Mdot = (_m(model.M(q + eps * dq)) - _m(model.M(q - eps * dq))) / (2 * eps)
        S = Mdot - 2 * _m(model.C(q, dq))
        scale = 1.0 + np.abs(Mdot).max()
        np.testing.assert_allclose(S + S.T, 0.0, atol=1e-7 * scale)


@pytest.mark.parametrize("name", ZOO)
def test_forward_dynamics_inverts_inverse_dynamics(name):
    model = get_model(name)
    rng = np.random.default_rng(3)
    for q, dq, ddq in _states(model.nq, k=4, seed=2):
        u = rng.normal(size=model.nu) * 3
        a = _v(model.forward_dynamics(q, dq, u))
        np.testing.assert_allclose(_v(model.inverse_dynamics(q, dq, a)), model.B @ u,
                                   atol=1e-9)
        if model.nu == model.nq:
            tau = _v(model.inverse_dynamics(q, dq, ddq))
            np.testing.assert_allclose(_v(model.forward_dynamics(q, dq, np.linalg.solve(model.B, tau))),
                                       ddq, atol=1e-9)
        # standard form: ID = M q̈ + C q̇ + g + ∂F/∂q̇ and bias = C q̇ + g + ∂F/∂q̇
        bias = _m(model.C(q, dq)) @ dq + _v(model.g(q)) + _v(model.damping(dq))
        np.testing.assert_allclose(_v(model.bias(q, dq)), bias, atol=1e-10)
        np.testing.assert_allclose(_v(model.inverse_dynamics(q, dq, ddq)),
                                   _m(model.M(q)) @ ddq + bias, atol=1e-9)


@pytest.mark.parametrize("name", ZOO)
def test_jacobian_and_external_force(name):
    """J = ∂fk/∂q (central differences); ID_ext = ID − Jᵀ f; FD_ext inverts ID_ext."""
    model = get_model(name)
    if not model.has_tip:
        pytest.skip(f"model '{name}' has no tool (no fk, J)")
    rng = np.random.default_rng(4)
    eps = 1e-6
    for q, dq, ddq in _states(model.nq, k=3, seed=5):
        J = _m(model.J(q))
        assert J.shape == (model.tip_dim, model.nq)
        Jfd = np.column_stack([(_v(model.fk(q + eps * e)) - _v(model.fk(q - eps * e))) / (2 * eps)
                               for e in np.eye(model.nq)])
        np.testing.assert_allclose(J, Jfd, atol=1e-8)
        f = rng.normal(size=model.tip_dim) * 10
        np.testing.assert_allclose(_v(model.inverse_dynamics_ext(q, dq, ddq, f)),
                                   _v(model.inverse_dynamics(q, dq, ddq)) - Jfd.T @ f, atol=1e-7)
        u = rng.normal(size=model.nu)
        a = _v(model.forward_dynamics_ext(q, dq, u, f))
        np.testing.assert_allclose(_v(model.inverse_dynamics_ext(q, dq, a, f)), model.B @ u,
                                   atol=1e-9)


@pytest.mark.parametrize("name", ZOO)
def test_power_balance(name):
    """dE/dt along the dynamics = q̇ᵀ B u − q̇ᵀ ∂F/∂q̇ (Rayleigh: F quadratic, so the
    dissipated power is q̇ᵀ ∂F/∂q̇); dE/dt is the chain rule of model.energy."""
    model = get_model(name)
    assert model.energy is not None
    nq, nu = model.nq, model.nu
    q, dq, u = ca.SX.sym("q", nq), ca.SX.sym("dq", nq), ca.SX.sym("u", nu)
    T, V = model.energy(q, dq)
    E = T + V
    ddq = model.forward_dynamics(q, dq, u)
    dEdt = ca.Function("dEdt", [q, dq, u],
                       [ca.mtimes(ca.jacobian(E, q), dq) + ca.mtimes(ca.jacobian(E, dq), ddq)])
    rng = np.random.default_rng(6)
    for qv, dqv, _ in _states(nq, k=5, seed=8):
        for uv in (np.zeros(nu), rng.normal(size=nu) * 2):
            want = dqv @ (model.B @ uv) - dqv @ _v(model.damping(dqv))
            got = float(dEdt(qv, dqv, uv))
            assert got == pytest.approx(want, abs=1e-9 * (1 + abs(want)))


def _rk4_energy(model, q0, dq0, t_end, dt):
    """Passive (u = 0) RK4 simulation in one mapaccum call; returns E(t) (K,)."""
    nq = model.nq
    x = ca.SX.sym("x", 2 * nq)
    u0 = ca.DM.zeros(model.nu)

    def f(z):
        return ca.vertcat(z[nq:], model.forward_dynamics(z[:nq], z[nq:], u0))

    k1 = f(x)
    k2 = f(x + dt / 2 * k1)
    k3 = f(x + dt / 2 * k2)
    k4 = f(x + dt * k3)
    step = ca.Function("step", [x], [x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    steps = int(round(t_end / dt))
    X = np.hstack([np.r_[q0, dq0][:, None], _m(step.mapaccum(steps)(np.r_[q0, dq0]))])
    T, V = model.energy.map(steps + 1)(X[:nq], X[nq:])
    return _v(T) + _v(V), X


@pytest.mark.parametrize("name, q0, dq0", [
    ("two_link_planar", [0.5, 0.5], [1.0, -2.0]),
    ("cart_pole", [0.0, 2.0], [0.5, 1.0]),
])
def test_passive_simulation_conserves_energy(name, q0, dq0):
    model = build_model({"builtin": name})          # no damping
    assert np.all(_v(model.damping(np.ones(model.nq))) == 0)
    E, X = _rk4_energy(model, np.array(q0), np.array(dq0), t_end=5.0, dt=1e-3)
    assert np.ptp(X[0]) > 0.5                      # it really moved
    assert np.max(np.abs(E - E[0])) <= 1e-6 * abs(E[0])


def test_damped_simulation_loses_energy():
    model = build_model({"builtin": "two_link_planar", "params": {"b1": 0.5, "b2": 0.5}})
    E, _ = _rk4_energy(model, np.array([0.5, 0.5]), np.array([1.0, -2.0]), t_end=2.0, dt=2e-3)
    assert np.all(np.diff(E) <= 1e-12)
    assert E[-1] < E[0] - 0.1


# -- mass scale and payload ----------------------------------------------------------------
@pytest.mark.parametrize("builtin", ["two_link_planar", "cart_pole", "pendulum"])
def test_mass_scale_scales_masses_and_gravity(builtin):
    a = build_model({"builtin": builtin})
    b = build_model({"builtin": builtin}, mass_scale=1.1)
    for q, dq, ddq in _states(a.nq, k=3):
        np.testing.assert_allclose(_v(b.inverse_dynamics(q, dq, ddq)),
                                   1.1 * _v(a.inverse_dynamics(q, dq, ddq)), atol=1e-11)


@pytest.mark.parametrize("spec", [{"builtin": "mass_spring_damper"},
                                  "file"])
def test_mass_scale_leaves_springs_alone(spec):
    if spec == "file":
        spec = load_problem(PROBLEMS / "mass_spring_damper.yaml").model
    b = build_model(spec, mass_scale=1.1)
    assert _m(b.M([0.0]))[0, 0] == pytest.approx(1.1)
    assert _v(b.g([0.5]))[0] == pytest.approx(40.0 * 0.5)
    assert _v(b.damping([1.0]))[0] == pytest.approx(0.8)


def test_payload_on_pendulum():
    """A point mass mp at distance r = l + com_x on the rod: M += mp r², g += mp g r sin θ."""
    base = build_model({"builtin": "pendulum", "params": {"m": 2.0, "l": 1.5, "lc": 1.2}})
    mp = 0.5
    for com, r in ((None, 1.5), ([0.1, 0.0], 1.6), ([0.0, 0.2], math.hypot(1.5, 0.2))):
        pm = base.with_payload(mp, com)
        for q, dq, _ in _states(1, k=3):
            th = q[0]
            assert _m(pm.M(q))[0, 0] == pytest.approx(2.0 * 1.2**2 + mp * r**2, abs=1e-12)
            g_want = 2.0 * G * 1.2 * math.sin(th) + _g_payload(mp, th, com, 1.5)
            assert _v(pm.g(q))[0] == pytest.approx(g_want, abs=1e-12)
            T, V = pm.energy(q, dq)
            T0, V0 = base.energy(q, dq)
            assert float(T) - float(T0) == pytest.approx(0.5 * mp * r**2 * dq[0]**2, abs=1e-12)
        np.testing.assert_allclose(_v(pm.fk([0.3])), _v(base.fk([0.3])))  # the tool is unchanged


def _g_payload(mp, th, com, l):
    # payload at p = l (sin θ, −cos θ) + R(θ − π/2) com;  V = mp g p_y, g = dV/dθ
    cx, cy = (0.0, 0.0) if com is None else com
    # p_y = −l cos θ + sin(θ − π/2) cx + cos(θ − π/2) cy = −(l + cx) cos θ + cy sin θ
    return mp * G * ((l + cx) * math.sin(th) + cy * math.cos(th))


def test_payload_keeps_the_properties():
    pm = get_model("two_link_planar").with_payload(0.8, [0.05, 0.02])
    for q, dq, _ in _states(2, k=3):
        M = _m(pm.M(q))
        assert np.linalg.eigvalsh(M).min() > 0
        eps = 1e-6
        Mdot = (_m(pm.M(q + eps * dq)) - _m(pm.M(q - eps * dq))) / (2 * eps)
        S = Mdot - 2 * _m(pm.C(q, dq))
        np.testing.assert_allclose(S + S.T, 0, atol=1e-6)


def test_payload_needs_a_tip():
    q, dq = ca.SX.sym("q", 1), ca.SX.sym("dq", 1)
    m = from_energies("notip", q, dq, 0.5 * dq[0] ** 2, 0 * q[0])
    with pytest.raises(ConfigError, match="no tip"):
        m.with_payload(1.0)


# -- energies as text ----------------------------------------------------------------------
def _lag(**kw):
    spec = {"coordinates": ["x"], "kinetic": "0.5*dx^2", "potential": "0.5*x^2"}
    spec.update(kw)
    return from_lagrangian_spec(**spec)


def test_lagrangian_inputs_and_tip():
    m = from_lagrangian_spec(["a", "b"], "0.5*da^2 + 0.5*db^2 + 0.1*da*db", "a^2 + cos(b)",
                             inputs=["b"], tip=["a + b", "a*b", "0"])
    np.testing.assert_array_equal(m.B, [[0.0], [1.0]])
    assert m.tip_dim == 3
    np.testing.assert_allclose(_m(m.J([0.5, 2.0])), [[1, 1], [2.0, 0.5], [0, 0]])
    np.testing.assert_allclose(_m(m.M([0, 0])), [[1.0, 0.1], [0.1, 1.0]])
    assert m.joint_names == ["a", "b"]


@pytest.mark.parametrize("kw, pattern", [
    ({"kinetic": "0.5*dx^4"}, r"model\.lagrangian\.kinetic: kinetic energy must be quadratic"),
    ({"potential": "x*dx"}, r"model\.lagrangian\.potential: potential energy must not depend"),
    ({"dissipation": "x*dx^2"}, r"model\.lagrangian\.dissipation: dissipation F must"),
    ({"inputs": ["y"]}, r"model\.lagrangian\.inputs: unknown input coordinate\(s\) \['y'\]"),
    ({"tip": ["x", "dx"]}, r"model\.lagrangian\.tip: tip position must not depend on the rates"),
    ({"tip": ["x"]}, r"model\.lagrangian\.tip: tip needs 2 or 3 expressions, got 1"),
    ({"coordinates": ["x", "x"]}, r"model\.lagrangian\.coordinates: coordinate 'x' appears twice"),
    ({"coordinates": ["1x"]}, r"model\.lagrangian\.coordinates: coordinate '1x' is not a valid"),
    ({"coordinates": []}, r"model\.lagrangian\.coordinates: needs at least one coordinate"),
    ({"params": {"dx": 1.0}}, r"model\.lagrangian\.params: parameter names clash.*'dx'"),
    ({"params": {"m": "heavy"}}, r"model\.lagrangian\.params\.m: expected a number, got 'heavy'"),
    ({"coordinates": ["x", "y"]}, r"model\.lagrangian\.kinetic: .*rate 'dy'"),
])
def test_lagrangian_errors(kw, pattern):
    with pytest.raises(ConfigError, match=pattern):
        _lag(**kw)


def test_lagrangian_bad_expression_names_the_key():
    with pytest.raises(ExpressionError, match=r"model\.lagrangian\.potential: .*'foo\(x\)'"):
        _lag(potential="foo(x)")
    with pytest.raises(ExpressionError, match=r"model\.lagrangian\.tip\[1\]: unknown name 'z'"):
        _lag(tip=["x", "z"])


# -- equations of motion as LaTeX ----------------------------------------------------------
@pytest.mark.parametrize("source", ["builtin", "file"])
def test_latex_of_the_mass_spring_damper(source):
    """model.latex holds m ẍ + c ẋ + k x = τ_x, derived by sympy from the energies."""
    spec = ({"builtin": "mass_spring_damper"} if source == "builtin"
            else load_problem(PROBLEMS / "mass_spring_damper.yaml").model)
    model = build_model(spec)
    assert model.latex, "an energy model carries its equations of motion"
    assert r"m \ddot{x} + c \dot{x} + k x = \tau_{x}" in model.latex


def test_latex_of_a_two_coordinate_model():
    m = from_lagrangian_spec(["a", "b"], "0.5*M*da^2 + 0.5*M*db^2", "0.5*k*(a - b)^2",
                             params={"M": 2.0, "k": 3.0}, inputs=["a"])
    lines = m.latex.split("\\\\")
    assert len(lines) == 2
    assert lines[0].strip() == r"M \ddot{a} + k a - k b = \tau_{a}"
    assert lines[1].strip() == r"M \ddot{b} - k a + k b = 0"


def test_latex_of_the_acrobot_names_its_one_input():
    lines = build_model({"builtin": "acrobot"}).latex.split("\\\\")
    assert len(lines) == 2
    assert lines[0].rstrip().endswith("= 0") and lines[1].rstrip().endswith(r"= \tau_{\theta_{2}}")
    assert r"\ddot{\theta}_{1}" in lines[0] and r"\cos{\left(\theta_{2} \right)}" in lines[0]


@pytest.mark.parametrize("name", sorted(library.ENERGY_TEXT))
def test_builtin_energy_text_is_the_builtin_model(name):
    """The energy texts the builtins print from give the builtin's M, C, g, ∂F/∂q̇ and B."""
    model = build_model({"builtin": name, "params": {"m1": 1.3, "lc2": 0.3, "b2": 0.2}}
                        if name in ("two_link_planar", "acrobot") else {"builtin": name})
    text = library.ENERGY_TEXT[name]
    other = from_lagrangian_spec(text["coordinates"], text["kinetic"], text["potential"],
                                 text.get("dissipation"), model.params, text.get("inputs"))
    np.testing.assert_array_equal(other.B, model.B)
    for q, dq, _ in _states(model.nq, k=3):
        np.testing.assert_allclose(_m(other.M(q)), _m(model.M(q)), atol=1e-12)
        np.testing.assert_allclose(_m(other.C(q, dq)), _m(model.C(q, dq)), atol=1e-12)
        np.testing.assert_allclose(_v(other.g(q)), _v(model.g(q)), atol=1e-12)
        np.testing.assert_allclose(_v(other.damping(dq)), _v(model.damping(dq)), atol=1e-12)


@pytest.mark.parametrize("name", ["two_link_planar", "cart_pole", "file"])
def test_sympy_equations_equal_casadi_inverse_dynamics(name):
    """sympy's Euler-Lagrange derivation (what model.latex prints) against CasADi's."""
    if name == "file":
        lag = load_problem(PROBLEMS / "mass_spring_damper.yaml").model.lagrangian
        text = {"coordinates": lag.coordinates, "kinetic": lag.kinetic,
                "potential": lag.potential, "dissipation": lag.dissipation}
        model, params = build_model({"lagrangian": lag.model_dump()}), lag.params
    else:
        text = library.ENERGY_TEXT[name]
        model = build_model({"builtin": name})
        params = model.params
    eq = energy_equations(text["coordinates"], text["kinetic"], text["potential"],
                          text.get("dissipation"), params)
    lhs = [sum(a * d for a, d in zip(eq.a[i], eq.ddq)) + eq.r[i] for i in range(model.nq)]
    f = sp.lambdify([eq.q, eq.dq, eq.ddq, list(eq.params.values())], lhs, "math")
    pv = [params[k] for k in eq.params]
    for q, dq, ddq in _states(model.nq, k=4):
        np.testing.assert_allclose(f(list(q), list(dq), list(ddq), pv),
                                   _v(model.inverse_dynamics(q, dq, ddq)), atol=1e-10)


@pytest.mark.parametrize("spec, key", [
    ({"builtin": "pendulum", "params": {"m": -1.0}}, "model.params.m"),
    ({"builtin": "two_link_planar", "params": {"l2": 0.0}}, "model.params.l2"),
    ({"builtin": "n_link_planar", "params": {"n": 2, "masses": [1.0, -1.0]}}, "model.params.masses"),
    ({"builtin": "cart_pole", "params": {"mp": -0.3}}, "model.params.mp"),
])
def test_non_physical_parameters_are_rejected(spec, key):
    with pytest.raises(ConfigError, match=key):
        build_model(spec)
