"""Tracking controllers: one interface, a registry.

A controller is built once from a :class:`~workbench.track.simulate.TrackContext` (model,
reference on the tick grid, gains, limits) and then called once per tick:
``step(k, x) -> τ_cmd (nu,)`` with the measured state x = [q; q̇] (2 nq,). Symbolic work
happens in the constructor; ``step`` calls one CasADi Function through its bound buffers
(:class:`~workbench.compute.buffered.NumFn`).

    pd:               τ = τ_ref + Kp e + Kd ė
    computed_torque:  τ = M(q)(q̈_ref + Kd ė + Kp e) + C q̇ + g + ∂F/∂q̇ − J(q)ᵀ f_ref
    qp:               see :mod:`workbench.track.qp`
    tvlqr:            see :mod:`workbench.track.tvlqr`
    mpc:              see :mod:`workbench.track.mpc`

with e = q_ref − q, ė = q̇_ref − q̇ (for B ≠ I the generalized force is mapped by B⁺).

The torque is held for the whole tick (zero-order hold), so the continuous laws are
evaluated at the middle of the hold: the reference at t_k + Δ/2 and the state predicted
there, q_m = q + Δ/2 q̇ + Δ²/8 q̈_ref, q̇_m = q̇ + Δ/2 q̈_ref (:func:`predict_mid`). Evaluated at
t_k instead, the hold lags by half a tick and the tracking error is O(Δ), not O(Δ²).
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from .base import Controller, predict_mid
from ..choices import TRACK_CONTROLLERS, check_registry
from ..compute.buffered import NumFn


class _FunctionController(Controller):
    """A controller that is one Function ``(x, r) -> τ`` with r the reference row of tick k."""

    def __init__(self, ctx, fn: ca.Function, R: np.ndarray):
        super().__init__(ctx)
        self.R = np.ascontiguousarray(R)          # (K, nr)
        self.num = NumFn(fn, compile=ctx.compile)
        self._x, self._r = self.num.args
        self._tau = self.num.res[0]

    def step(self, k, x):
        self._x[:] = x
        self._r[:] = self.R[k]
        self.num.eval()
        return self._tau.copy()


def _symbols(model):
    nq, dim = model.nq, model.tip_dim
    x = ca.SX.sym("x", 2 * nq)
    q, dq = x[:nq], x[nq:]
    return x, q, dq, nq, dim


class PD(_FunctionController):
    """τ = τ_ref + B⁺ (Kp e + Kd ė)."""

    name = "pd"

    def __init__(self, ctx):
        model = ctx.model
        x, q, dq, nq, _ = _symbols(model)
        nu = model.nu
        r = ca.SX.sym("r", 3 * nq + nu)
        q_r, dq_r, ddq_r, tau_r = r[:nq], r[nq:2 * nq], r[2 * nq:3 * nq], r[3 * nq:]
        q, dq = predict_mid(q, dq, ddq_r, ctx.dt)
        fb = ca.DM(ctx.kp) * (q_r - q) + ca.DM(ctx.kd) * (dq_r - dq)
        tau = tau_r + ca.mtimes(ca.DM(np.linalg.pinv(model.B)), fb)
        fn = ca.Function("pd", [x, r], [tau], ["x", "r"], ["tau"])
        ref = ctx.ref_mid
        R = np.vstack([ref.q_target, ref.dq_target, ref.ddq_target, ref.tau_ff]).T
        super().__init__(ctx, fn, R)


class ComputedTorque(_FunctionController):
    """τ = B⁺ (ID(q, q̇, q̈_ref + Kd ė + Kp e) − J(q)ᵀ f_ref)   (ID = M q̈ + C q̇ + g + ∂F/∂q̇)."""

    name = "computed_torque"

    def __init__(self, ctx):
        model = ctx.model
        x, q, dq, nq, dim = _symbols(model)
        r = ca.SX.sym("r", 3 * nq + dim)
        q_r, dq_r, ddq_r, f_r = r[:nq], r[nq:2 * nq], r[2 * nq:3 * nq], r[3 * nq:]
        q_now, dq_now = q, dq
        q, dq = predict_mid(q, dq, ddq_r, ctx.dt)
        a = ddq_r + ca.DM(ctx.kd) * (dq_r - dq) + ca.DM(ctx.kp) * (q_r - q)
        if dim:
            gen = model.inverse_dynamics_ext(q, dq, a, f_r)
        else:
            gen = model.inverse_dynamics(q, dq, a)
        # viscous damping at the speed the tick should end with: a light link behind a large
        # URDF damping (xArm7's wrist: d / m ~ 1e4 1/s) settles at D q̇ = τ - ... within a
        # tick, so the damping torque, not M a, sets its speed; held at the mid-tick
        # prediction it would swallow the feedback (0.96 rad tracking error on the xArm7).
        # For a joint whose damping is slow against the tick this adds D Δ (a - q̈_ref / 2),
        # a small term of the size of the error of the hold itself.
        gen = gen + model.damping(dq_now + ctx.dt * a) - model.damping(dq)
        # Coulomb friction compensated on the reference speed (friction feed-forward): on
        # the measured one it flips sign with every crossing of q̇ = 0 inside a tick, and on
        # a light joint (f_c / m ~ 7000 rad/s² on the xArm7's wrist) that chatter grows
        gen = gen + model.friction(dq_r) - model.friction(dq)
        tau = ca.mtimes(ca.DM(np.linalg.pinv(model.B)), gen)
        fn = ca.Function("computed_torque", [x, r], [tau], ["x", "r"], ["tau"])
        ref = ctx.ref_mid
        R = np.vstack([ref.q_target, ref.dq_target, ref.ddq_target, ref.f_ff]).T
        super().__init__(ctx, fn, R)


from .qp import QPTracker  # noqa: E402  (after the classes they build on)
from .tvlqr import TVLQR  # noqa: E402
from .mpc import MPCTracker  # noqa: E402

CONTROLLERS: dict[str, type[Controller]] = {
    c.name: c for c in (PD, ComputedTorque, QPTracker, TVLQR, MPCTracker)}
check_registry("track.controller", CONTROLLERS, TRACK_CONTROLLERS)
