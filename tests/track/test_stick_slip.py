"""The plant's Coulomb friction as a stick-slip time step (workbench/track/simulate.py):
the velocity solve against a brute-force oracle (every stick/slide pattern enumerated), and
the physics on a one-joint arm against the closed forms: a torque under f_c holds the joint
exactly at rest; above it, the joint slides at (τ − f_c) / d once its damping has settled."""
from __future__ import annotations

import itertools

import casadi as ca
import numpy as np
import pytest

from workbench.models.chain import Chain, Inertia, Joint, chain_model
from workbench.track import Plant
from workbench.track.simulate import stick_slip_velocity


def _oracle(A, b, imp):
    """The minimiser of ½ wᵀA w − bᵀw + Σ imp|w| by enumerating stick (0) / slide (±1)."""
    n = b.size
    for pattern in itertools.product((0, 1, -1), repeat=n):
        c = np.array(pattern)
        F = c != 0
        w = np.zeros(n)
        if F.any():
            w[F] = np.linalg.solve(A[np.ix_(F, F)], b[F] - imp[F] * c[F])
            if np.any(w[F] * c[F] <= 0):
                continue
        if np.all(np.abs((b - A @ w)[~F]) <= imp[~F] * (1 + 1e-12)):
            return w
    raise AssertionError("no pattern fits")


def test_stick_slip_velocity_matches_the_enumerated_optimum():
    n = 4
    A_, b_, v_, i_ = (ca.SX.sym(k, *s) for k, s in
                      (("A", (n, n)), ("b", (n, 1)), ("v", (n, 1)), ("i", (n, 1))))
    f = ca.Function("w", [A_, b_, v_, i_], [stick_slip_velocity(A_, b_, v_, i_)])
    rng = np.random.default_rng(0)
    stuck = slid = 0
    for _ in range(40):
        L = rng.normal(size=(n, n))
        A = L @ L.T + 0.05 * np.eye(n)             # coupled, like an arm's M + h D
        v = rng.normal(0, 1, n) * (rng.random(n) < 0.6)
        imp = rng.uniform(0, 1, n) * (rng.random(n) < 0.8)
        b = A @ v + rng.normal(0, 1, n)
        w = np.asarray(f(A, b, v, imp)).ravel()
        want = _oracle(A, b, imp)
        np.testing.assert_allclose(w, want, atol=1e-9)
        stuck += int(np.sum((want == 0) & (imp > 0)))
        slid += int(np.sum(want != 0))
    assert stuck > 10 and slid > 40               # both regimes were exercised


def _one_joint(fc=0.5, d=0.2, inertia=0.01):
    # a vertical axis: no gravity torque, M = I_zz + m r² constant
    j = [Joint("a", "revolute", [0, 0, 1],
               inertia=Inertia(1.0, [0.1, 0, 0], np.diag([inertia] * 3)),
               damping=d, friction=fc)]
    return chain_model(Chain(j), "one")


@pytest.mark.parametrize("tau", [0.0, 0.3, 0.499, -0.499])
def test_a_torque_under_the_friction_holds_the_joint_at_rest(tau):
    m = _one_joint()
    plant = Plant(m, 1e-3, 4)
    x = np.array([0.2, 0.0])
    for _ in range(200):
        x = np.asarray(plant.fn(x, [tau], np.zeros(0))[0]).ravel()
    assert x[1] == 0.0 and x[0] == 0.2


def test_a_joint_slides_at_the_closed_form_speed_and_comes_to_rest():
    fc, d = 0.5, 0.2
    m = _one_joint(fc, d)
    M = float(np.asarray(m.M([0.0]))[0, 0])
    plant = Plant(m, 1e-3, 4)
    x = np.array([0.0, 0.0])
    tau = 0.9
    t = 0.0
    for _ in range(300):                           # 0.3 s
        x = np.asarray(plant.fn(x, [tau], np.zeros(0))[0]).ravel()
        t += 1e-3
    v_inf = (tau - fc) / d
    want = v_inf * (1 - np.exp(-d / M * t))       # the sliding joint's exact speed
    assert x[1] == pytest.approx(want, rel=2e-3)
    # torque off: M v̇ = −f_c − d v stops the joint after M/d log(1 + d v0 / f_c), and it
    # stays exactly at rest
    v0, stop, ticks = x[1], M / d * np.log(1 + d * x[1] / fc), 0
    while x[1] > 0:
        x = np.asarray(plant.fn(x, [0.0], np.zeros(0))[0]).ravel()
        ticks += 1
    assert v0 > 1.0 and ticks * 1e-3 == pytest.approx(stop, abs=1.5e-3)
    for _ in range(100):
        x = np.asarray(plant.fn(x, [0.0], np.zeros(0))[0]).ravel()
    assert x[1] == 0.0
