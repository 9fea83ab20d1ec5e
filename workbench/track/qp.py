"""QP tracker: one OSQP solve per tick over z = (q̈, τ, σ).

    minimise   ½ |q̈ − q̈_des|² + ½ ε |τ|² + ρ σ + ½ w σ²
    subject to (M + Jᵀ S) q̈ − B τ = Jᵀ f₀ − h                      (standard-form dynamics)
               −τ_max ≤ τ ≤ τ_max
               G (Jᵀ)⁺ (B τ − M q̈ − h) ≤ b + σ,   σ ≥ 0             (|f̂| ≤ f_max, via Jᵀ)
               c (ḋ + Δ d̈) ≤ b + c α max(−d, 0) + σ                    (approach speed)
               −v_max − q̇ ≤ Δ q̈ ≤ v_max − q̇,  v_max = (1 − β) q̇_max       (speed, per joint)

with h = C q̇ + g + ∂F/∂q̇ and the world's force on the tool over the coming tick modelled as
f_env(q̈) = f₀ − S q̈:

* free space: f₀ = f_load = −ee_load, S = 0;
* in contact with the compliant surface (predicted penetration at mid-tick > 0): the force
  at mid-tick, f = (k d_m + c ḋ_m) n with d_m = d + ḋ Δ/2 + d̈ Δ²/8, ḋ_m = ḋ + d̈ Δ/2 and
  d̈ = −nᵀ(J q̈ + J̇ q̇), which is affine in q̈: S = s n nᵀ J, s = k Δ²/8 + c Δ/2.

So f̂ = (Jᵀ)⁺(B τ − M q̈ − h) (the spec's read-back formula) is linear in (q̈, τ), and the
force limit is a set of linear rows: G holds the outward normals of a polytope *inside*
the ball |f| ≤ f_max (2-D: a regular octagon, b = f_max cos(π/8); 3-D: 26 directions of
the cube's faces, edges and corners, b scaled so every vertex lies in the ball; 1-D: ±1).
A damped plate pushes back c ḋ the instant the tool touches it, whatever the torques, so
the limit also needs the approach row: near the surface the approach speed is bounded so
that the touch-down force c ḋ stays within b (a barrier: the bound grows by α per metre of
clearance, so a tool far away is not slowed). The slack σ (exact L1 penalty ρ) keeps the QP feasible when no torque can hold the limit
within one tick; ticks with σ > 0 are counted. The speed rows keep the measured q̇ plus one
tick of q̈ inside the joints' speed limits (β = :data:`SPEED_BACKOFF` for the change of q̈
within the tick), so a reference that rides its speed limit is not overshot by the
feedback; a tick whose rows cannot all hold falls back as below.

q̈_des is the acceleration that computed torque with force feedforward would give under
this model, q̈_des = a + (M + JᵀS)⁻¹ Jᵀ(f₀ − f_ref − S a), a = q̈_ref + Kd ė + Kp e, so
that with no constraint active the QP applies exactly the computed torque (and presses
with f_ref through the plate's own stiffness, not through the position gains).

The problem is set up once (fixed sparsity); each tick one CasADi Function returns the
new matrix values in OSQP's CSC order, the cost vector and the bounds, and OSQP is
updated and warm-started. The OSQP status of each tick is kept (``status``); when a tick
is not solved, the unconstrained computed torque (saturated) is applied instead.
"""
from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np
import osqp
import scipy.sparse as sp

from .base import Controller, predict_mid
from ..compute.buffered import NumFn

TAU_REG = 1e-6          # ε: τ regulariser
SLACK_COST = 1e3        # ρ: L1 penalty of the force-limit slack (N)
SLACK_QUAD = 1e4        # and a quadratic one: the curvature keeps ADMM at ~30 iterations
APPROACH_RATE = 20.0    # α (1/s): allowed approach speed grows by α per metre of clearance
OSQP_SETTINGS = dict(eps_abs=1e-5, eps_rel=1e-5, max_iter=400, polishing=False,
                     warm_starting=True, verbose=False, adaptive_rho=True,
                     adaptive_rho_interval=25, check_termination=5)
INF = 1e30              # OSQP's infinity
SOLVED = (1, 2)         # OSQP_SOLVED, OSQP_SOLVED_INACCURATE
SPEED_BACKOFF = 1e-4    # β: the speed rows hold q̇ this fraction inside q̇_max


@lru_cache(maxsize=None)
def force_polytope(dim: int) -> tuple[np.ndarray, float]:
    """(G (nf, dim) unit outward normals, c): {f : G f ≤ c r} lies inside |f| ≤ r."""
    if dim == 1:
        return np.array([[1.0], [-1.0]]), 1.0
    if dim == 2:
        a = np.arange(8) * np.pi / 4
        return np.stack([np.cos(a), np.sin(a)], 1), float(np.cos(np.pi / 8))
    if dim == 3:
        import itertools
        from scipy.spatial import HalfspaceIntersection
        dirs = [np.array(v, float) for v in itertools.product((-1, 0, 1), repeat=3) if any(v)]
        G = np.array([d / np.linalg.norm(d) for d in dirs])
        hs = HalfspaceIntersection(np.hstack([G, -np.ones((len(G), 1))]), np.zeros(3))
        rho = float(np.max(np.linalg.norm(hs.intersections, axis=1)))
        return G, 1.0 / rho
    raise ValueError(f"no force polytope for a {dim}-D tool")


class QPTracker(Controller):
    name = "qp"

    def __init__(self, ctx):
        super().__init__(ctx)
        model, ref = ctx.model, ctx.ref_mid
        nq, nu, dim = model.nq, model.nu, model.tip_dim
        fmax = float(ctx.limits.ee_force_max)
        self.force_rows = bool(dim and ctx.surface is not None and np.isfinite(fmax))
        ns = 1 if self.force_rows else 0
        G, c = force_polytope(dim) if self.force_rows else (np.zeros((0, max(dim, 1))), 1.0)
        nf = G.shape[0]
        n = nq + nu + ns
        vmax = np.asarray(getattr(ctx.limits, "dq_max", np.full(nq, np.inf)), float).reshape(-1)
        vmax = vmax if vmax.size == nq else np.full(nq, np.inf)
        vj = [j for j in range(nq) if np.isfinite(vmax[j]) and vmax[j] > 0]
        self.speed_rows = len(vj)
        i_v = nq + nu + nf + 2 * ns       # the speed rows, after the approach row and σ ≥ 0
        m = i_v + len(vj)
        self.nq, self.nu, self.n, self.m = nq, nu, n, m

        x = ca.SX.sym("x", 2 * nq)
        q, dq = x[:nq], x[nq:]
        r = ca.SX.sym("r", 3 * nq + 2 * dim)
        q_r, dq_r, ddq_r = r[:nq], r[nq:2 * nq], r[2 * nq:3 * nq]
        f_ref, f_load = r[3 * nq:3 * nq + dim], r[3 * nq + dim:]
        # d, ḋ of the contact from the measured state (the contact model predicts the
        # mid-tick force itself); the rest at the middle of the hold (see predict_mid)
        q_meas, dq_meas = q, dq
        q, dq = predict_mid(q, dq, ddq_r, ctx.dt)
        M = model.M(q)
        h = model.bias(q, dq)
        Bm = ca.DM(model.B)
        a = ddq_r + ca.DM(ctx.kd) * (dq_r - dq) + ca.DM(ctx.kp) * (q_r - q)
        Meff = M
        rhs = -h
        ddq_des = a
        if dim:
            J = model.J(q)
            f0 = f_load
            S = ca.SX.zeros(dim, nq)
            if ctx.surface is not None:
                srf, dt = ctx.surface, ctx.dt
                nv = ca.DM(srf.normal)
                qs, dqs = model.q, model.dq
                Jd = ca.Function("Jdot_dq", [qs, dqs], [ca.mtimes(ca.jacobian(
                    ca.mtimes(model.J(qs), dqs), qs), dqs)])
                Jdq_dot = Jd(q, dq)                                              # J̇ q̇
                d, dd = srf.penetration_expr(model, q_meas, dq_meas)
                k_s, c_s = srf.stiffness, srf.damping
                s = k_s * dt ** 2 / 8 + c_s * dt / 2
                Fs = k_s * (d + dd * dt / 2) + c_s * dd
                on = ca.logic_and(d + dd * dt / 2 > 0, Fs > 0)
                f0 = f0 + ca.if_else(on, Fs - s * ca.dot(nv, Jdq_dot), 0) * nv
                S = ca.if_else(on, s, 0) * ca.mtimes(nv, ca.mtimes(nv.T, J))
                Meff = M + ca.mtimes(J.T, S)
                ddq_des = a + ca.solve(Meff, ca.mtimes(J.T, f0 - f_ref - ca.mtimes(S, a)))
            rhs = ca.mtimes(J.T, f0) - h
        # constraint matrix, dense in SX, then its pattern's entries in CSC order
        A = ca.SX.zeros(m, n)
        A[:nq, :nq] = Meff
        A[:nq, nq:nq + nu] = -Bm
        A[nq:nq + nu, nq:nq + nu] = ca.SX.eye(nu)
        tmax = np.minimum(np.asarray(ctx.limits.tau_max, float), INF)
        lo = [rhs, -tmax]
        up = [rhs, tmax]
        pattern = np.zeros((m, n), bool)
        pattern[:nq, :nq] = True
        pattern[:nq, nq:nq + nu] = model.B != 0
        pattern[nq:nq + nu, nq:nq + nu] = np.eye(nu, dtype=bool)
        if self.force_rows:
            # f̂ = (Jᵀ)⁺(B τ − M q̈ − h) equals S q̈ − f₀ wherever the dynamics rows hold
            # ((Jᵀ)⁺Jᵀ = I for a full-rank J); the rows use that form: written literally
            # they are a combination of the dynamics rows, which stalls ADMM.
            i0 = nq + nu
            A[i0:i0 + nf, :nq] = ca.mtimes(ca.DM(G), S)
            A[i0:i0 + nf, n - 1] = -1
            # approach row: c (ḋ + Δ d̈) ≤ c_G f_max + c α max(−d, 0), the impact force a
            # damped plate gives at touch-down, bounded before the contact starts
            nJ = ca.mtimes(nv.T, J)
            A[i0 + nf, :nq] = -c_s * dt * nJ
            A[i0 + nf, n - 1] = -1
            A[i0 + nf + 1, n - 1] = 1
            lo += [-INF * np.ones(nf), -INF, 0.0]
            up += [c * fmax + ca.mtimes(ca.DM(G), f0),
                   c * fmax + c_s * APPROACH_RATE * ca.fmax(-d, 0) - c_s * dd
                   + c_s * dt * ca.dot(nv, Jdq_dot), INF]
            pattern[i0:i0 + nf, :nq] = True
            pattern[i0:i0 + nf + 1, n - 1] = True
            pattern[i0 + nf, :nq] = True
            pattern[i0 + nf + 1, n - 1] = True
        for r_i, j in enumerate(vj):     # −v_max − q̇ ≤ Δ q̈_j ≤ v_max − q̇ (measured q̇)
            A[i_v + r_i, j] = ctx.dt
            pattern[i_v + r_i, j] = True
            v = (1.0 - SPEED_BACKOFF) * float(vmax[j])
            lo.append(-v - dq_meas[j])
            up.append(v - dq_meas[j])
        csc = sp.csc_matrix(pattern.astype(float))
        csc.sort_indices()
        rows, cols = csc.indices, np.repeat(np.arange(n), np.diff(csc.indptr))
        Ax = ca.vertcat(*[A[int(i), int(j)] for i, j in zip(rows, cols)])
        cost = ca.vertcat(-ddq_des, ca.SX.zeros(nu), SLACK_COST * ca.SX.ones(ns))
        lo_v = ca.vertcat(*[ca.SX(v) if not isinstance(v, np.ndarray) else ca.DM(v) for v in lo])
        up_v = ca.vertcat(*[ca.SX(v) if not isinstance(v, np.ndarray) else ca.DM(v) for v in up])
        tau_des = ca.mtimes(ca.DM(np.linalg.pinv(model.B)), ca.mtimes(Meff, ddq_des) - rhs)
        fn = ca.Function("qp_tick", [x, r], [Ax, cost, lo_v, up_v, tau_des],
                         ["x", "r"], ["Ax", "q", "l", "u", "tau_des"])
        self.num = NumFn(fn, compile=ctx.compile)
        self.R = np.ascontiguousarray(np.vstack(
            [ref.q_target, ref.dq_target, ref.ddq_target, ref.f_ff, ref.f_load]).T
            if dim else np.vstack([ref.q_target, ref.dq_target, ref.ddq_target]).T)
        self._x, self._r = self.num.args
        Axv, qv, lv, uv, _ = self.num(np.concatenate([ctx.ref.q[:, 0], ctx.ref.dq[:, 0]]),
                                      self.R[0])
        P = sp.diags(np.concatenate([np.ones(nq), TAU_REG * np.ones(nu),
                                     SLACK_QUAD * np.ones(ns)])).tocsc()
        A0 = sp.csc_matrix((Axv.copy(), csc.indices, csc.indptr), shape=(m, n))
        self.solver = osqp.OSQP()
        self.solver.setup(P, qv.copy(), A0, lv.copy(), uv.copy(),
                          **OSQP_SETTINGS)
        self.status = np.zeros(ref.K, dtype=np.int16)
        self.slack_ticks = 0
        self.iterations = np.zeros(ref.K, dtype=np.int32)
        self._fallback = 0

    def step(self, k, x):
        self._x[:] = x
        self._r[:] = self.R[k]
        Axv, qv, lv, uv, tau_des = self.num.eval()
        s = self.solver
        s.update(q=qv, l=lv, u=uv, Ax=Axv)
        res = s.solve(raise_error=False)
        st = res.info.status_val
        self.status[k] = st
        self.iterations[k] = res.info.iter
        z = res.x
        if st not in SOLVED or z is None or not np.isfinite(z[0]):
            self._fallback += 1
            return tau_des.copy()
        if self.force_rows and z[-1] > 1e-3:
            self.slack_ticks += 1
        return z[self.nq:self.nq + self.nu].copy()

    def stats(self) -> dict:
        st = self.status
        return {"osqp_not_solved_ticks": int(np.sum(~np.isin(st, SOLVED))),
                "osqp_inaccurate_ticks": int(np.sum(st == 2)),
                "osqp_iter_median": float(np.median(self.iterations)),
                "force_limit_rows": bool(self.force_rows),
                "force_slack_ticks": int(self.slack_ticks),
                "speed_rows": int(self.speed_rows),
                "fallback_ticks": int(self._fallback)}
