"""Time-varying LQR along the reference, for underactuated models (cart-pole, acrobot).

The controller's model is discretised at the tick rate exactly as the plant is (RK4 with
``substeps`` steps, τ held): x_{k+1} = F(x_k, u_k, f_k). Along the reference,

    A_k = ∂F/∂x,  B_k = ∂F/∂u   at (x_ref,k, u_ref,k, f_ref,k)     (CasADi Jacobians, mapped)
    P_N = DARE(A_N, B_N, Q, R)  (the LQR of the final point; Q if that has no solution)
    K_k = (R + B_kᵀ P_{k+1} B_k)⁻¹ B_kᵀ P_{k+1} A_k
    P_k = Q + A_kᵀ P_{k+1} (A_k − B_k K_k)
    u_k = u_ref,k − K_k (x_k − x_ref,k)

Weights: Q = diag(kp, kd) from ``track.gains`` (position, velocity), R = I (per actuator).
"""
from __future__ import annotations

import casadi as ca
import numpy as np
import scipy.linalg

from .base import Controller, rk4


def state_derivative(model, x, u, f, surface=None):
    """ẋ = [q̇; M⁻¹(B u + Jᵀ f − bias)] (SX, x = [q; q̇]), f the force on the tool (model.tip_dim
    entries; none: no tool) plus, with ``surface``, the contact's force k d + c ḋ."""
    nq = model.nq
    q, dq = x[:nq], x[nq:]
    if model.tip_dim:
        if surface is not None:
            f = f + surface.force_expr(model, q, dq)
        ddq = model.forward_dynamics_ext(q, dq, u, f)
    else:
        ddq = model.forward_dynamics(q, dq, u)
    return ca.vertcat(dq, ddq)


def discrete_dynamics(model, dt: float, substeps: int) -> ca.Function:
    """F(x, u, f_env) -> x_next: RK4, ``substeps`` steps of dt/substeps, u and f_env held."""
    nq, nu, dim = model.nq, model.nu, model.tip_dim
    x = ca.SX.sym("x", 2 * nq)
    u = ca.SX.sym("u", nu)
    f = ca.SX.sym("f_env", dim)
    xk = rk4(lambda xx: state_derivative(model, xx, u, f), x, dt / substeps, substeps)
    return ca.Function("F", [x, u, f], [xk], ["x", "u", "f_env"], ["x_next"])


def riccati(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, stride: int = 1):
    """The backward Riccati recursion along A (G, nx, nx), B (G, nx, nu) with stride s:
    P_end = DARE(A_{G−1}, B_{G−1}, Q, R) (Q where that has no finite solution),
    K_g = (R + B_gᵀ P' B_g)⁻¹ B_gᵀ P' A_g,  P_g = Q + A_gᵀ P' (A_g − B_g K_g) (symmetrised),
    P' = P_{g+s} (P_end for g + s ≥ G).  (K (G, nu, nx), P (G, nx, nx))."""
    G, nx, nu = B.shape
    try:
        Pend = scipy.linalg.solve_discrete_are(A[-1], B[-1], Q, R)
    except (np.linalg.LinAlgError, ValueError):
        Pend = Q.copy()
    if not np.all(np.isfinite(Pend)):
        Pend = Q.copy()
    P = np.empty((G, nx, nx))
    gains = np.empty((G, nu, nx))
    for g in range(G - 1, -1, -1):
        Pn = Pend if g + stride >= G else P[g + stride]
        Ag, Bg = A[g], B[g]
        BtP = Bg.T @ Pn
        Kg = np.linalg.solve(R + BtP @ Bg, BtP @ Ag)
        gains[g] = Kg
        Pg = Q + Ag.T @ Pn @ (Ag - Bg @ Kg)
        P[g] = 0.5 * (Pg + Pg.T)
    return gains, P


class TVLQR(Controller):
    """u = u_ref − K_k (x − x_ref), K_k from the backward Riccati recursion along the plan."""

    name = "tvlqr"

    def __init__(self, ctx):
        super().__init__(ctx)
        model, ref = ctx.model, ctx.ref
        nq, nu, nx = model.nq, model.nu, 2 * model.nq
        K = ref.K
        F = discrete_dynamics(model, ctx.dt, ctx.substeps)
        x, u, f = (ca.SX.sym(n, F.size1_in(i)) for i, n in enumerate(("x", "u", "f")))
        xn = F(x, u, f)
        jac = ca.Function("AB", [x, u, f], [ca.jacobian(xn, x), ca.jacobian(xn, u)])
        self.xr = np.ascontiguousarray(np.vstack([ref.q_target, ref.dq_target]).T)   # (K, nx)
        self.ur = np.ascontiguousarray(ref.tau_ff.T)                                  # (K, nu)
        A, B = jac.map(K)(self.xr.T, self.ur.T, ref.f_ff)
        A = np.asarray(A).reshape(nx, nx, K, order="F").transpose(2, 0, 1)         # (K, nx, nx)
        B = np.asarray(B).reshape(nx, nu, K, order="F").transpose(2, 0, 1)         # (K, nx, nu)
        Q = np.diag(np.concatenate([ctx.kp, ctx.kd]))
        self.gains, _ = riccati(A, B, Q, np.eye(nu))
        self._e = np.empty(nx)

    def step(self, k, x):
        np.subtract(x, self.xr[k], out=self._e)
        return self.ur[k] - self.gains[k] @ self._e
