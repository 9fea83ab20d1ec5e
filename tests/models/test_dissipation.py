"""URDF <dynamics damping friction>: the Rayleigh dissipation F = ½ Σ dᵢ q̇ᵢ² and Coulomb friction
in the model (smooth, f_c tanh(q̇/ε)) and in the tracking plant (exact, f_c sign(q̇), stick-slip), against
pinocchio (whose rnea leaves both out, so they are added by hand)."""
from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from workbench.errors import ConfigError
from workbench.models.chain import FRICTION_EPS, Chain, Inertia, Joint, chain_model
from workbench.models.spec import ModelSpec
from workbench.models.urdf import load_urdf
from workbench.track import Plant

ROOT = Path(__file__).resolve().parents[2]
ERD = ROOT / "robots" / "example-robot-data"
ROBOTS = {
    "panda": (ERD / "panda.urdf", "panda_hand_tcp",
              {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}),
    "xarm7": (ERD / "xarm7.urdf", "link_eef", None),
}
TOL = 1e-10


def _pin(path, lock=None):
    pm = pin.buildModelFromUrdf(str(path))
    if lock:
        pm = pin.buildReducedModel(pm, [pm.getJointId(k) for k in lock], pin.neutral(pm))
    return pm


def _a(x):
    return np.array(ca.DM(x), dtype=float).reshape(-1)


def _m(x):
    return np.array(ca.DM(x), dtype=float)


@pytest.fixture(scope="module", params=list(ROBOTS))
def robot(request):
    path, tip, lock = ROBOTS[request.param]
    return request.param, load_urdf(path, tip, lock=lock), _pin(path, lock), (path, tip, lock)


def _states(n, seed, k=6):
    rng = np.random.default_rng(seed)
    for i in range(k):
        # speeds on both sides of ε: the smooth friction's knee and its saturated part
        scale = FRICTION_EPS if i % 2 else 2.0
        yield rng.uniform(-2, 2, n), rng.normal(size=n) * scale, rng.normal(size=n) * 3


def test_urdf_values_are_read(robot):
    name, m, pm, _ = robot
    assert np.any(pm.damping > 0)                   # both URDFs carry damping
    np.testing.assert_array_equal(_a(m.damping(np.ones(m.nq))), pm.damping)
    if name == "xarm7":
        assert m.has_friction and m.friction_eps == FRICTION_EPS
        np.testing.assert_array_equal(m.coulomb, pm.friction)
        assert m.params["friction"] == pm.friction.tolist()
    else:                                           # the Panda's friction is 0
        assert not m.has_friction and m.coulomb is None
    assert m.params["damping"] == pm.damping.tolist()


def test_inverse_dynamics_is_rnea_plus_dissipation(robot):
    name, m, pm, _ = robot
    pd = pm.createData()
    for q, dq, ddq in _states(m.nq, seed=3):
        dF = pm.damping * dq + pm.friction * np.tanh(dq / FRICTION_EPS)
        want = pin.rnea(pm, pd, q, dq, ddq) + dF
        np.testing.assert_allclose(_a(m.inverse_dynamics(q, dq, ddq)), want, atol=TOL, rtol=0)
        np.testing.assert_allclose(_a(m.bias(q, dq)), pin.nonLinearEffects(pm, pd, q, dq) + dF,
                                   atol=TOL, rtol=0)
        np.testing.assert_allclose(_a(m.damping(dq)) + _a(m.friction(dq)), dF, atol=1e-14)
        # M q̈ + C q̇ + g + ∂F/∂q̇ (the Christoffel C) agrees with the O(n) RNEA + ∂F/∂q̇
        lhs = _m(m.M(q)) @ ddq + _m(m.C(q, dq)) @ dq + _a(m.g(q)) + dF
        np.testing.assert_allclose(_a(m.inverse_dynamics(q, dq, ddq)), lhs, atol=1e-9, rtol=0)
        # forward dynamics: pinocchio's aba with the dissipation moved to the right
        tau = pin.rnea(pm, pd, q, dq, ddq) + dF
        np.testing.assert_allclose(_a(m.forward_dynamics(q, dq, tau)),
                                   pin.aba(pm, pd, q, dq, tau - dF), atol=1e-8, rtol=0)


def test_switches_leave_the_terms_out(robot):
    name, m, pm, (path, tip, lock) = robot
    pd = pm.createData()
    rigid = load_urdf(path, tip, lock=lock, damping=False, friction=False)
    only_d = load_urdf(path, tip, lock=lock, friction=False)
    assert rigid.source["damping"] is False and rigid.source["friction"] is False
    assert not rigid.has_friction and not only_d.has_friction
    for q, dq, ddq in _states(m.nq, seed=4, k=2):
        np.testing.assert_allclose(_a(rigid.inverse_dynamics(q, dq, ddq)),
                                   pin.rnea(pm, pd, q, dq, ddq), atol=TOL, rtol=0)
        np.testing.assert_allclose(_a(only_d.inverse_dynamics(q, dq, ddq)),
                                   pin.rnea(pm, pd, q, dq, ddq) + pm.damping * dq,
                                   atol=TOL, rtol=0)


def test_payload_and_limits_keep_the_dissipation():
    path, tip, lock = ROBOTS["xarm7"]
    m = load_urdf(path, tip)
    loaded = m.with_payload(1.0)
    dq = np.linspace(-1, 1, m.nq)
    np.testing.assert_allclose(_a(loaded.friction(dq)), _a(m.friction(dq)), atol=0)
    np.testing.assert_allclose(_a(loaded.damping(dq)), _a(m.damping(dq)), atol=0)
    np.testing.assert_array_equal(loaded.coulomb, m.coulomb)
    assert m.with_limits(m.limits).has_friction


def test_damping_dissipates_energy():
    """Ḣ = −q̇ᵀ ∂F/∂q̇ ≤ 0 with no input: D q̇ and f_c tanh(q̇/ε) take energy out."""
    path, tip, _ = ROBOTS["xarm7"]
    m = load_urdf(path, tip)
    rng = np.random.default_rng(5)
    for _ in range(3):
        q, dq = rng.uniform(-2, 2, m.nq), rng.normal(size=m.nq)
        ddq = _a(m.forward_dynamics(q, dq, np.zeros(m.nq)))
        M = _m(m.M(q))
        # d/dt (T + V) = q̇ᵀ (M q̈ + ½ Ṁ q̇ + g) = q̇ᵀ (M q̈ + C q̇ + g) (Ṁ − 2C skew)
        C = _m(m.C(q, dq))
        Hdot = dq @ (M @ ddq + C @ dq + _a(m.g(q)))
        want = -dq @ (_a(m.damping(dq)) + _a(m.friction(dq)))
        assert Hdot == pytest.approx(want, rel=1e-8, abs=1e-9) and want < 0


def test_plant_steps_the_exact_coulomb_sign():
    """The tracking plant's substep is the time-stepping form of M q̈ + C q̇ + g + D q̇ +
    f_c sign(q̇) = τ with pinocchio's M, C q̇ + g (damping and friction implicit): where every
    joint slides, (M + h D)(v⁺ − v) = h (τ − nle − D v − f_c sign(v⁺)); the model's own
    smooth f_c tanh(q̇/ε) plays no part in it."""
    path, tip, _ = ROBOTS["xarm7"]
    m = load_urdf(path, tip)
    pm = _pin(path)
    pd = pm.createData()
    h = 1e-4
    plant = Plant(m, h, 1)
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = rng.uniform(-1, 1, m.nq)
        dq = np.where(np.arange(m.nq) % 2, -1.0, 1.0) * rng.uniform(2.0, 3.0, m.nq)
        # near steady sliding (the wrist, M ~ 1e-4, would turn in one step under a few N·m)
        tau = (pin.nle(pm, pd, q, dq) + pm.damping * dq + pm.friction * np.sign(dq)
               + rng.uniform(-0.01, 0.01, m.nq))
        x1 = _a(plant.fn(np.concatenate([q, dq]), tau, np.zeros(m.tip_dim))[0])
        M = pin.crba(pm, pd, q)
        M = np.triu(M) + np.triu(M, 1).T
        D = np.diag(pm.damping)
        rhs = h * (tau - pin.nle(pm, pd, q, dq) - D @ dq - pm.friction * np.sign(dq))
        v1 = dq + np.linalg.solve(M + h * D, rhs)
        assert np.all(np.sign(v1) == np.sign(dq))       # every joint still slides
        np.testing.assert_allclose(x1[m.nq:], v1, atol=1e-9, rtol=0)
        np.testing.assert_allclose(x1[:m.nq], q + h * v1, atol=1e-12, rtol=0)


def test_chain_model_takes_the_joints_values():
    j = [Joint("a", "revolute", [0, 0, 1], inertia=Inertia(1.0, [0.5, 0, 0], np.eye(3) * 0.1),
               damping=0.2, friction=0.7),
         Joint("b", "prismatic", [1, 0, 0], p=[1, 0, 0],
               inertia=Inertia(1.0, [0, 0, 0], np.eye(3) * 0.1), friction=0.3)]
    m = chain_model(Chain(j), "two", friction_eps=0.05)
    dq = np.array([0.02, -1.0])
    np.testing.assert_allclose(_a(m.damping(dq)), [0.2 * 0.02, 0.0], atol=1e-15)
    np.testing.assert_allclose(_a(m.friction(dq)), [0.7 * np.tanh(0.4), -0.3 * np.tanh(20)],
                               atol=1e-15)
    # an explicit value overrides the joints'
    m0 = chain_model(Chain(j), "two", damping=0.0, friction=0.0)
    assert not m0.has_friction and _a(m0.damping(dq)).tolist() == [0.0, 0.0]
    with pytest.raises(ConfigError, match="friction must be"):
        Joint("c", friction=-1.0)


def test_spec_switches():
    s = ModelSpec(urdf="r.urdf", tip="t", friction=False, damping=False)
    assert s.friction is False and s.damping is False
    assert ModelSpec(urdf="r.urdf", tip="t").friction is None      # None: default on
    with pytest.raises(ValueError, match="goes with 'urdf'"):
        ModelSpec(builtin="two_link_planar", friction=False)
    with pytest.raises(ValueError):
        ModelSpec(urdf="r.urdf", tip="t", friction="no")
