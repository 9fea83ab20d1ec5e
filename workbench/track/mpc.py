"""Model-predictive tracking: a receding-horizon QP on the plan's dynamics, one OSQP solve a tick.

Every MPC tick (``track.mpc.rate`` Hz; the plant still runs at ``track.rate`` and the
torque is held in between) the controller measures x = [q; q̇] from the plant and solves,
over N intervals of length h (the horizon N h) starting at the tick's time t,

    minimise   Σ_{j<N} h (δx_jᵀ Q δx_j + δu_jᵀ R δu_j) + δx_Nᵀ P_N δx_N
               + Σ_j (ρ σ_j + ½ w σ_j² + ρ_f φ_j + ½ w φ_j²)
    subject to δx_0 = x − x_ref(t)
               δx_{j+1} = A_j δx_j + B_j δu_j + c_j                   (j < N)
               −τ_max ≤ u_ref,j + δu_j ≤ τ_max                        (hard)
               q_lo − σ_j ≤ q_ref,j + δq_j ≤ q_hi + σ_j,
               |q̇_ref,j + δq̇_j| ≤ q̇_max + σ_j                        (soft, j ≥ 1)
               g_j δx_j − φ_j ≤ f_max − F_c(x_ref,j)                  (contact force, soft)
               σ_j, φ_j ≥ 0

with δx = x − x_ref, δu = u − u_ref along the tracked reference (the press targets inside a
contact surface, as the other trackers), x_ref,j = x_ref(t + j h) and u_ref,j its torque at
the middle of interval j. F is the plan's standard-form dynamics M q̈ + C q̇ + g + ∂F/∂q̇ =
B u + Jᵀ f_env discretised exactly as the torque is applied (u held over the interval,
RK4 substeps; with a contact surface its force k d + c ḋ is inside F, the load is held),
linearised along the reference: A_j = ∂F/∂x, B_j = ∂F/∂u,
c_j = F(x_ref,j, u_ref,j) − x_ref,j+1 (the discretisation's own defect), all computed
once for the whole reference before the loop. Q = diag(w_q, w_dq), R = diag(w_tau / τ_scale²)
with τ_scale = τ_max (or the reference's largest |τ| where unlimited), so that one set of
weights suits every problem.
The terminal weight P_N is the cost-to-go of the time-varying LQR of the same linearisation
(backward Riccati recursion with stride h from the DARE of the final point): without active
constraints the MPC applies exactly that LQR's control, so a short horizon loses nothing but
the constraints' look-ahead. ρ, ρ_f, w: :data:`SLACK_L1`, :data:`FORCE_SLACK_L1`,
:data:`SLACK_QUAD`.

With a contact surface and a force limit (``limits.ee_force``), F_c(x) = k d + c ḋ (the
plate's normal force, penetration d, stiffness k, damping c) where the reference is in
contact, and F_c(x) = c (ḋ + α d) where it is not (the QP tracker's approach row, α =
:data:`APPROACH_RATE`: a tool at clearance −d comes down at most at f_max / c + α (−d), so it
touches the plate with c ḋ ≤ f_max); g_j its gradient at the reference. A row on k d + c ḋ
alone lets the tool come in fast while d < 0 (the two terms cancel at the nodes) and hit
between them: 379 N on two_link_press against its 60 N limit.

``iterations`` > 1: after the first QP the dynamics are re-linearised along its predicted
trajectory (x̄, ū) (c_j = F(x̄_j, ū_j) − A_j (x̄_j − x_ref,j) − B_j (ū_j − u_ref,j) − x_ref,j+1)
and the QP solved again, up to ``iterations`` times or until the step in u is below 1e-6 τ_scale
(an SQP on the multiple-shooting NLP); 1 is the real-time iteration on the reference's
linearisation.

Solvers (``solver``), on the same sparse multiple-shooting QP (variables interleaved
[δx_0, δu_0, δx_1, …, δx_N, σ], δu scaled by τ_scale; a banded KKT matrix whose pattern is
fixed; each tick copies the window's A_j, B_j and P_N into the CSC arrays by one precomputed
index map and sets the bounds):

* ``osqp`` (default): ADMM, warm-started from the previous solution shifted by one tick
  (primal and multipliers); ~20-30 iterations a tick whatever the start; its iterate at the
  iteration cap is used when the rows hold to :data:`MAX_ITER_PRIM_RES` (with the soft state
  rows ADMM can stall there: 98 of 450 ticks unsolved in tests/track/test_mpc.py's
  speed-limit case before, 2 after). The faster of the two, measured by
  benchmarks/mpc_bench.py as the thread's CPU time per tick (median / p99, a machine at
  load ~10 on 2 cores): two-link at 1 kHz, N = 20 × 10 ms: 0.40 / 1.10 ms against qrqp's
  0.81 / 1.76 ms; Panda at 100 Hz, N = 25 × 20 ms: 2.8 / 3.9 ms against 6.8 / 9.0 ms.
* ``qrqp``: CasADi's active-set QP on a sparse QR of the KKT system. With no bound active a
  tick is one KKT solve; exact whatever the scaling; the warm start (the shifted solution and
  its multipliers: the active set) takes it from 22 iterations a tick to 2 on a reference
  that saturates τ. Slower on large QPs (the sparse QR of a 1,000-row KKT matrix).

CasADi's HPIPM conic (in this CasADi build) solved the same stage-structured QP (bounds as
simple bounds) in about the CPU time of OSQP for the Panda's size (3.4 vs 4.5 ms, N = 25,
random data, loaded machine), not enough to restructure the soft rows for it.

The warm start is the previous prediction interpolated at t + Δ + j h (the last point held).
A tick whose warm-started QP is not solved is solved again from a cold start (qrqp from the
shifted active set lost the two-link on mpc_bench's saturating reference, 75 ticks unsolved
and 2.4 rad, where cold starts hold it at 0.049 rad); one not solved either applies the
time-varying LQR law of the same linearisation, u_ref − K δx clipped to ±τ_max (the QP's
solution where no bound is active; the shifted previous plan's first control, held open
loop through a run of unsolved ticks, lost the Panda at mass_scale 1.2). Not tried:
Fatrop on the nonlinear multiple-shooting NLP (through ``nlpsol``) and a condensed dense QP
(a dense Hessian of N·nu unknowns built per tick, O(N² nx² nu)). benchmarks/mpc_bench.py
measures the two solvers above.

Stats: the solve time of every MPC tick (median, p99, max, µs) beside the tick period, their
ratio (the real-time factor: p99 / period ≤ 1 keeps up), the ticks over the period, OSQP's
iterations, the ticks solved again cold and the unsolved ticks (the LQR law applied).
"""
from __future__ import annotations

import time

import casadi as ca
import numpy as np
import osqp
import scipy.sparse as sp

from ..errors import ConfigError
from .base import Controller
from .tvlqr import riccati, state_derivative

#: ρ: the L1 penalty of a slack. 0: a linear cost on σ makes the multiplier of σ ≥ 0 large
#: whether a row is active or not, and ADMM slow (Panda at mass_scale 1.2, 100 Hz, N = 25:
#: OSQP's median 190 iterations a tick with ρ = 1e3, 45 with 0, 40 without the rows)
SLACK_L1 = 0.0
SLACK_QUAD = 1e4        # w: its quadratic penalty (a row is exceeded by ~ its multiplier / w)
#: the exact L1 penalty of a force row's own slack φ_j (1/N): the plate's force is held to its
#: limit (two_link_press: 103 N at the touch-down with the quadratic penalty alone, 40 N
#: with it)
FORCE_SLACK_L1 = 1e3
INF = 1e30              # OSQP's infinity
SOLVED = (1, 2)         # OSQP_SOLVED, OSQP_SOLVED_INACCURATE
OSQP_MAX_ITER = 7       # OSQP_MAX_ITER_REACHED
#: the primal residual below which OSQP's iterate at its iteration cap is used (inaccurate)
MAX_ITER_PRIM_RES = 1e-4
#: α (1/s): out of contact the allowed approach speed grows by α per metre of clearance
APPROACH_RATE = 20.0
#: the longest RK4 substep (s) of the controller's discrete model
MAX_SUBSTEP = 0.0025
#: intervals the default horizon is split into
DEFAULT_INTERVALS = 20
OSQP_SETTINGS = dict(eps_abs=1e-5, eps_rel=1e-5, max_iter=200, polishing=False,
                     warm_starting=True, verbose=False, adaptive_rho=True,
                     check_termination=5)


def rhs_jacobian(model, surface=None) -> ca.Function:
    """(x, u, f_load) -> (ẋ, ∂ẋ/∂x, ∂ẋ/∂u) of ẋ = [q̇; M⁻¹(B u + Jᵀ f − bias)], f = f_load plus
    a contact surface's force (k d + c ḋ when penetrating); one SX Function."""
    nq, nu, dim = model.nq, model.nu, model.tip_dim
    xs = ca.SX.sym("x", 2 * nq)
    us = ca.SX.sym("u", nu)
    fs = ca.SX.sym("f_load", dim)
    xd = state_derivative(model, xs, us, fs, surface)
    return ca.Function("mpc_rhs_jac", [xs, us, fs],
                       [xd, ca.jacobian(xd, xs), ca.jacobian(xd, us)])


class DiscreteLinearisation:
    """x⁺ = F(x, u, f_load): ``substeps`` RK4 steps over h, u and f_load held, and its exact
    Jacobians, at n points at once (the variational equations of the same RK4: each stage's
    sensitivity S_i = ∂k_i/∂[x, u] = ∂ẋ/∂x (S + a_i h S_{i−1}) + [0, ∂ẋ/∂u], so a point costs
    4 × substeps evaluations of one SX Function, mapped, and no MX derivative graph)."""

    def __init__(self, model, h: float, substeps: int, surface=None):
        self.J = rhs_jacobian(model, surface)
        self.h, self.substeps = float(h), int(substeps)
        self.nx, self.nu = 2 * model.nq, model.nu
        self._maps = {}

    def _f(self, n, x, u, f):
        m = self._maps.get(n)
        if m is None:
            m = self._maps[n] = self.J.map(n)
        xd, Jx, Ju = m(x, u, f)
        nx, nu = self.nx, self.nu
        return (np.asarray(xd, float),                                           # (nx, n)
                np.asarray(Jx, float).reshape(nx, nx, n, order="F").transpose(2, 0, 1),
                np.asarray(Ju, float).reshape(nx, nu, n, order="F").transpose(2, 0, 1))

    def __call__(self, X: np.ndarray, U: np.ndarray, FL: np.ndarray):
        """X (nx, n), U (nu, n), FL (dim, n) -> (x⁺ (n, nx), A (n, nx, nx), B (n, nx, nu))."""
        nx, nu = self.nx, self.nu
        n = X.shape[1]
        hs = self.h / self.substeps
        x = np.array(X, float)
        S = np.zeros((n, nx, nx + nu))
        S[:, :, :nx] = np.eye(nx)
        for _ in range(self.substeps):
            ks, Ks = [], []
            xi, Si = x, S
            for c in (0.5, 0.5, 1.0, None):
                k, Jx, Ju = self._f(n, xi, U, FL)
                K = np.einsum("nab,nbc->nac", Jx, Si)
                K[:, :, nx:] += Ju
                ks.append(k)
                Ks.append(K)
                if c is not None:
                    xi = x + c * hs * k
                    Si = S + c * hs * K
            x = x + hs / 6.0 * (ks[0] + 2 * ks[1] + 2 * ks[2] + ks[3])
            S = S + hs / 6.0 * (Ks[0] + 2 * Ks[1] + 2 * Ks[2] + Ks[3])
        return x.T, S[:, :, :nx], S[:, :, nx:]


def resolve_timing(spec, track_rate: float, contact: bool = False):
    """(r plant ticks per MPC tick, s MPC ticks per interval, N intervals) from ``track.mpc``.

    rate: default track.rate / 10 (at least 1 plant tick); horizon: seconds (a float) or
    intervals (an int); step: seconds per interval, default the horizon / 20 rounded to
    whole MPC ticks (an int horizon: one MPC tick).

    With a contact surface (``contact``) the defaults are rate = track.rate and a horizon of
    :data:`DEFAULT_INTERVALS` intervals of one tick: a torque held for 10 ms over a
    touch-down on a stiff plate (5·10⁴ N/m under the two-link's tool: a period of ~25 ms)
    gives a force spike (two_link_press: 80-390 N against its 60 N limit at 100 Hz, 0.2 s in
    10 ms intervals, with the force rows; 40 N at 1 kHz, 20 × 1 ms)."""
    if contact and spec.rate is None:
        rate = track_rate
    else:
        rate = float(spec.rate) if spec.rate is not None else track_rate / 10.0
    r = track_rate / rate
    if abs(r - round(r)) > 1e-6 * r or round(r) < 1:
        raise ConfigError(f"track.mpc.rate = {rate:g} Hz must divide track.rate = "
                          f"{track_rate:g} Hz (the torque is held for whole plant ticks)",
                          "track.mpc.rate")
    r = int(round(r))
    period = r / track_rate
    hor = spec.horizon
    if contact and "horizon" not in spec.model_fields_set and spec.step is None:
        hor = DEFAULT_INTERVALS
    if spec.step is not None:
        s = float(spec.step) / period
        if abs(s - round(s)) > 1e-6 * s or round(s) < 1:
            raise ConfigError(f"track.mpc.step = {spec.step:g} s must be a whole number of "
                              f"MPC ticks ({period:g} s)", "track.mpc.step")
        s = int(round(s))
    elif isinstance(hor, int):
        s = 1
    else:
        s = max(1, int(round(float(hor) / (DEFAULT_INTERVALS * period))))
    if isinstance(hor, int):
        N = int(hor)
    else:
        N = max(1, int(round(float(hor) / (s * period))))
    if N < 1:
        raise ConfigError(f"track.mpc.horizon must give at least one interval, got {hor!r}",
                          "track.mpc.horizon")
    return r, s, N


class MPCTracker(Controller):
    """Receding-horizon tracking QP (see the module docstring); ``step(k, x)`` every plant tick."""

    name = "mpc"

    def __init__(self, ctx, spec=None):
        super().__init__(ctx)
        from ..problem.schema import MPCSpec
        if spec is None:
            tr = getattr(ctx.problem, "track", None)
            spec = getattr(tr, "mpc", None) or MPCSpec()
        self.spec = spec
        model, ref, ref_mid = ctx.model, ctx.ref, ctx.ref_mid
        nq, nu = model.nq, model.nu
        nx = 2 * nq
        self.nq, self.nu, self.nx = nq, nu, nx
        track_rate = 1.0 / ctx.dt
        lim = ctx.limits
        fmax = float(lim.ee_force_max)
        srf = ctx.surface if model.tip_dim else None
        r, s, N = resolve_timing(spec, track_rate, contact=srf is not None)
        self.r, self.s, self.N = r, s, N
        self.period = r * ctx.dt
        h = s * self.period
        self.h = h
        K = ref.K
        self.K = K
        # the MPC tick lattice: point g at plant tick g r (clipped to the last: held)
        Km = (K - 1) // r + 1
        G = Km + N * s + 1
        kk = np.minimum(np.arange(G) * r, K - 1)
        # u_ref,j at the middle of interval j: plant tick g r + s r / 2 (for an odd s r the
        # tick before it, in the mid-tick reference)
        span = s * r
        km = np.minimum(np.arange(G) * r + span // 2, K - 1)
        mid = ref if span % 2 == 0 else ref_mid
        U_ref = mid.tau_ff[:, km]
        FL = mid.f_load[:, km]
        X_ref = np.vstack([ref.q_target[:, kk], ref.dq_target[:, kk]])    # (nx, G)
        self.Xr = np.ascontiguousarray(X_ref.T)                            # (G, nx)
        self.Ur = np.ascontiguousarray(U_ref.T)                            # (G, nu)
        self.FL = np.ascontiguousarray(FL.T)                               # (G, dim)
        self.G = G
        sub = max(1, int(np.ceil(h / MAX_SUBSTEP - 1e-9)))
        from .simulate import stable_substeps
        qs = ref.q[:, np.unique(np.linspace(0, K - 1, min(K, 25)).astype(int))]
        sub = max(sub, stable_substeps(model, h, qs))
        self.substeps = sub
        t0 = time.perf_counter()
        self.lin = DiscreteLinearisation(model, h, sub, ctx.surface)
        Fx, A, B = self.lin(X_ref, U_ref, FL)
        nxt = np.minimum(np.arange(G) + s, G - 1)
        self.A = np.ascontiguousarray(A)                                   # (G, nx, nx)
        self.B = np.ascontiguousarray(B)                                   # (G, nx, nu)
        self.c = np.ascontiguousarray(Fx - self.Xr[nxt])                   # (G, nx)
        # weights
        w = spec.weights
        tmax = np.asarray(ctx.limits.tau_max, float).reshape(nu)
        peak = np.max(np.abs(ref.tau_ff), axis=1) if K else np.ones(nu)
        tscale = np.where(np.isfinite(tmax), tmax, np.maximum(peak, 1e-3))
        self.tscale = tscale
        self.Q = np.diag(np.concatenate([np.full(nq, float(w.q)), np.full(nq, float(w.dq))]))
        self.R = np.diag(float(w.tau) / tscale ** 2)
        Qh, Rh = self.Q * h, self.R * h
        # terminal weights: the time-varying LQR's cost-to-go with stride s; Klqr:
        # δu = −K_g δx, the fallback's feedback law
        self.Klqr, self.P = riccati(self.A, self.B, Qh, Rh, stride=s)
        self.lin_s = time.perf_counter() - t0
        self.tmax = tmax
        self.tau_lo = np.where(np.isfinite(tmax), -tmax, -INF)
        self.tau_hi = np.where(np.isfinite(tmax), tmax, INF)
        xlo = np.concatenate([np.asarray(lim.q_lower, float), -np.asarray(lim.dq_max, float)])
        xhi = np.concatenate([np.asarray(lim.q_upper, float), np.asarray(lim.dq_max, float)])
        mode = spec.state_bounds
        rows = np.flatnonzero(np.isfinite(xlo) | np.isfinite(xhi)) if mode != "off" else \
            np.zeros(0, int)
        self.brow = rows
        self.xlo = np.where(np.isfinite(xlo), xlo, -INF)[rows]
        self.xhi = np.where(np.isfinite(xhi), xhi, INF)[rows]
        self.soft = mode == "soft" and rows.size > 0
        # the force rows g_j δx_j − σ_j ≤ f_max − F_c(x_ref,j) (see the module docstring)
        self.force_rows = srf is not None and np.isfinite(fmax)
        self.fmax = fmax
        if self.force_rows:
            xs = ca.SX.sym("x", nx)
            dpen, dd = srf.penetration_expr(model, xs[:nq], xs[nq:])
            fc = ca.Function("mpc_contact", [xs], [dpen, dd, ca.jacobian(dpen, xs),
                                                    ca.jacobian(dd, xs)])
            dv, ddv, gd, gdd = (np.asarray(v, float) for v in fc.map(G)(X_ref))
            dv, ddv = dv.ravel(), ddv.ravel()
            gd, gdd = gd.reshape(G, nx), gdd.reshape(G, nx)
            # in contact at the reference: the plate's force k d + c ḋ; out of it: the
            # approach row c (ḋ + α d), so that a tool at clearance −d comes down at most
            # at (f_max / c) + α (−d) and touches the plate with c ḋ ≤ f_max
            ks = np.where(dv > 0, srf.stiffness, srf.damping * APPROACH_RATE)
            self.Fc = ks * dv + srf.damping * ddv                                # (G,)
            self.Gc = np.ascontiguousarray(ks[:, None] * gd + srf.damping * gdd)  # (G, nx)
        self.slack = self.soft or self.force_rows
        self._build_qp()
        self.iterations_max = int(spec.iterations)
        self.warm = bool(spec.warm_start)
        self.u_hold = self.Ur[0].copy()
        self.plan_u = None
        self.plan_x = None
        self._y = None
        self._z = None
        self.times = []
        self.ticks = []            # the plant tick of each MPC solve
        self.cpu_times = []        # thread CPU time: the solve without a loaded machine's waits
        self.qp_iter = []
        self.qp_status = []
        self.sqp_iter = []
        self.fallback = 0
        self.cold_retries = 0
        self.tau_active = 0
        self.state_slack = 0

    # -- the QP's fixed pattern ------------------------------------------------------------
    def _build_qp(self):
        nx, nu, N = self.nx, self.nu, self.N
        nb = self.brow.size
        # slacks: σ_1..σ_N of the state rows, then φ_1..φ_N of the force rows
        self.ns_state = N if self.soft else 0
        self.ns_force = N if self.force_rows else 0
        ns = self.ns_state + self.ns_force
        self.ns = ns
        nz = (N + 1) * nx + N * nu + ns
        self.nz = nz
        ix = lambda j: j * (nx + nu)                  # noqa: E731  start of δx_j
        iu = lambda j: j * (nx + nu) + nx             # noqa: E731  start of δu_j
        isg = (N + 1) * nx + N * nu                   # σ_1..σ_N
        isf = isg + self.ns_state                     # φ_1..φ_N
        self.ix = np.array([ix(j) for j in range(N + 1)])
        self.iu = np.array([iu(j) for j in range(N)])
        rows, cols, ids = [], [], []
        const_vals = []
        nid = [0]

        def add(r, c, val=None):
            rows.append(r)
            cols.append(c)
            ids.append(nid[0])
            nid[0] += 1
            if val is not None:
                const_vals.append((ids[-1], val))
            return ids[-1]

        m = 0
        # δx_0 = e0
        for i in range(nx):
            add(m + i, ix(0) + i, 1.0)
        m += nx
        # dynamics rows: A_j δx_j + B_j δu_j − δx_{j+1} = −c_j
        self.dyn_row0 = m
        Aid = np.empty((N, nx, nx), int)
        Bid = np.empty((N, nx, nu), int)
        for j in range(N):
            for a in range(nx):
                for b in range(nx):
                    Aid[j, a, b] = add(m + a, ix(j) + b)
                for b in range(nu):
                    Bid[j, a, b] = add(m + a, iu(j) + b)
                add(m + a, ix(j + 1) + a, -1.0)
            m += nx
        # τ bounds
        self.tau_row0 = m
        for j in range(N):
            for b in range(nu):
                add(m + b, iu(j) + b, 1.0)
            m += nu
        # state bounds (j = 1..N)
        self.bnd_row0 = m
        if nb:
            if self.soft:
                for j in range(1, N + 1):
                    for a, i in enumerate(self.brow):      # δx − σ ≤ hi − x_ref
                        add(m + a, ix(j) + i, 1.0)
                        add(m + a, isg + j - 1, -1.0)
                    m += nb
                    for a, i in enumerate(self.brow):      # δx + σ ≥ lo − x_ref
                        add(m + a, ix(j) + i, 1.0)
                        add(m + a, isg + j - 1, 1.0)
                    m += nb
            else:
                for j in range(1, N + 1):
                    for a, i in enumerate(self.brow):
                        add(m + a, ix(j) + i, 1.0)
                    m += nb
        # contact force rows (j = 1..N): g_j δx_j − σ_j ≤ f_max − F(x_ref,j)
        self.frc_row0 = m
        if self.force_rows:
            Gid = np.empty((N, nx), int)
            for j in range(1, N + 1):
                for b in range(nx):
                    Gid[j - 1, b] = add(m, ix(j) + b)
                add(m, isf + j - 1, -1.0)
                m += 1
        if self.slack:                                   # σ, φ ≥ 0
            self.sig_row0 = m
            for j in range(ns):
                add(m + j, isg + j, 1.0)
            m += ns
        self.m = m
        nnz = nid[0]
        coo = sp.coo_matrix((np.arange(1, nnz + 1, dtype=float), (rows, cols)), shape=(m, nz))
        csc = coo.tocsc()
        csc.sort_indices()
        pos = np.empty(nnz, int)                       # entry id -> position in csc.data
        pos[csc.data.astype(int) - 1] = np.arange(nnz)
        self.A_indices, self.A_indptr = csc.indices.copy(), csc.indptr.copy()
        self.Ax = np.zeros(nnz)
        for i, v in const_vals:
            self.Ax[pos[i]] = v
        self.posA = pos[Aid]                            # (N, nx, nx)
        self.posB = pos[Bid]                            # (N, nx, nu)
        if self.force_rows:
            self.posG = pos[Gid]                        # (N, nx)
        # cost: block diagonal h Q, h R, P_N (upper triangle), slack
        Qh, Rh = self.Q * self.h, self.R * self.h
        Pr, Pc = [], []
        pvals = []
        for j in range(N):
            for a in range(nx):
                Pr.append(ix(j) + a)
                Pc.append(ix(j) + a)
                pvals.append(Qh[a, a])
            for b in range(nu):
                Pr.append(iu(j) + b)
                Pc.append(iu(j) + b)
                pvals.append(Rh[b, b] * self.tscale[b] ** 2)
        Tid = np.full((nx, nx), -1)
        for a in range(nx):
            for b in range(a, nx):
                Tid[a, b] = len(Pr)
                Pr.append(ix(N) + a)
                Pc.append(ix(N) + b)
                pvals.append(0.0)
        for j in range(ns):
            Pr.append(isg + j)
            Pc.append(isg + j)
            pvals.append(SLACK_QUAD)
        nP = len(Pr)
        cooP = sp.coo_matrix((np.arange(1, nP + 1, dtype=float), (Pr, Pc)), shape=(nz, nz))
        cscP = cooP.tocsc()
        cscP.sort_indices()
        posP = np.empty(nP, int)
        posP[cscP.data.astype(int) - 1] = np.arange(nP)
        self.P_indices, self.P_indptr = cscP.indices.copy(), cscP.indptr.copy()
        self.Px = np.zeros(nP)
        self.Px[posP] = np.asarray(pvals)
        iu_ = np.triu_indices(nx)
        self.posT = posP[Tid[iu_]]
        self.triu = iu_
        self.qvec = np.zeros(nz)
        self.qvec[isg:isf] = SLACK_L1
        self.qvec[isf:] = FORCE_SLACK_L1
        self.l = np.full(m, -INF)
        self.u = np.full(m, INF)
        if self.slack:
            self.l[self.sig_row0:self.sig_row0 + ns] = 0.0
        # window index helpers
        self.jsteps = np.arange(N) * self.s
        self.jsteps1 = np.arange(1, N + 1) * self.s
        self._fill(0, np.zeros(nx))
        self.solver_name = self.spec.solver
        if self.solver_name == "osqp":
            self.solver = osqp.OSQP()
            self.solver.setup(sp.csc_matrix((self.Px, self.P_indices, self.P_indptr), (nz, nz)),
                              self.qvec, sp.csc_matrix((self.Ax, self.A_indices, self.A_indptr),
                                                       (m, nz)),
                              self.l, self.u, **OSQP_SETTINGS)
        else:
            # CasADi's qrqp (an active-set method on a sparse QR of the KKT system): the full
            # symmetric Hessian, its entries gathered from the upper triangle by one index map
            up = sp.csc_matrix((np.arange(1, self.Px.size + 1, dtype=float), self.P_indices,
                                self.P_indptr), (nz, nz))
            full = (up + sp.triu(up, 1).T).tocsc()
            full.sort_indices()
            self.H_from_P = full.data.astype(int) - 1
            self.Hsp = ca.Sparsity(nz, nz, full.indptr.tolist(), full.indices.tolist())
            self.Asp = ca.Sparsity(m, nz, self.A_indptr.tolist(), self.A_indices.tolist())
            self.solver = ca.conic("mpc_qp", "qrqp", {"h": self.Hsp, "a": self.Asp},
                                   {"print_iter": False, "print_header": False,
                                    "print_info": False, "error_on_fail": False,
                                    "max_iter": 200})
            self._lam_a = np.zeros(m)
            self._lam_x = np.zeros(nz)

    def _fill(self, i: int, e0: np.ndarray, A=None, B=None, c=None):
        """The QP of MPC tick i (window g = i + j s) into Ax, Px, l, u."""
        nx, nu, N = self.nx, self.nu, self.N
        g = i + self.jsteps
        A = self.A[g] if A is None else A
        B = self.B[g] if B is None else B
        c = self.c[g] if c is None else c
        self.Ax[self.posA] = A
        self.Ax[self.posB] = B * self.tscale
        self.Px[self.posT] = self.P[i + N * self.s][self.triu]
        self.l[:nx] = e0
        self.u[:nx] = e0
        d0 = self.dyn_row0
        self.l[d0:d0 + N * nx] = -c.ravel()
        self.u[d0:d0 + N * nx] = -c.ravel()
        t0 = self.tau_row0
        ur = self.Ur[g]
        self.l[t0:t0 + N * nu] = ((self.tau_lo - ur) / self.tscale).ravel()
        self.u[t0:t0 + N * nu] = ((self.tau_hi - ur) / self.tscale).ravel()
        nb = self.brow.size
        if nb:
            xr = self.Xr[i + self.jsteps1][:, self.brow]           # (N, nb)
            hi = (self.xhi - xr).ravel()
            lo = (self.xlo - xr).ravel()
            b0 = self.bnd_row0
            if self.soft:
                blk = 2 * nb
                up = self.u[b0:b0 + N * blk].reshape(N, blk)
                lw = self.l[b0:b0 + N * blk].reshape(N, blk)
                up[:, :nb] = hi.reshape(N, nb)
                lw[:, :nb] = -INF
                lw[:, nb:] = lo.reshape(N, nb)
                up[:, nb:] = INF
            else:
                self.l[b0:b0 + N * nb] = lo
                self.u[b0:b0 + N * nb] = hi
        if self.force_rows:
            gj = i + self.jsteps1
            self.Ax[self.posG] = self.Gc[gj]
            f0 = self.frc_row0
            self.u[f0:f0 + N] = self.fmax - self.Fc[gj]

    @staticmethod
    def _shift(Y: np.ndarray, a: float) -> np.ndarray:
        """Rows of Y (one per interval or node) at j + a, interpolated; the last held."""
        out = Y.copy()
        out[:-1] = (1 - a) * Y[:-1] + a * Y[1:]
        return out

    def _shift_duals(self, y: np.ndarray) -> np.ndarray:
        """The multipliers of the last QP, each per-interval block of rows shifted by a tick."""
        a, N, nx, nu = 1.0 / self.s, self.N, self.nx, self.nu
        y = y.copy()
        blocks = [(self.dyn_row0, nx), (self.tau_row0, nu)]
        nb = self.brow.size
        if nb:
            blocks.append((self.bnd_row0, 2 * nb if self.soft else nb))
        if self.force_rows:
            blocks.append((self.frc_row0, 1))
        for k in range(self.ns // N):                       # σ ≥ 0, φ ≥ 0
            blocks.append((self.sig_row0 + k * N, 1))
        for r0, w in blocks:
            seg = y[r0:r0 + N * w].reshape(N, w)
            y[r0:r0 + N * w] = self._shift(seg, a).ravel()
        return y

    def _warm(self, i: int):
        """The previous solution shifted to tick i: its prediction at t_i + j h (states and
        held controls interpolated between the nodes, the last held), its multipliers
        likewise; (z, y or None, u at t_i)."""
        if self.plan_x is None:
            return None
        a = 1.0 / self.s
        Xn = self._shift(self.plan_x, a)                   # absolute (N+1, nx)
        Un = self._shift(self.plan_u, a)                   # (N, nu)
        g = i + np.arange(self.N + 1) * self.s
        z = np.zeros(self.nz)
        dX = Xn - self.Xr[g]
        dU = (Un - self.Ur[g[:-1]]) / self.tscale
        for j in range(self.N + 1):
            z[self.ix[j]:self.ix[j] + self.nx] = dX[j]
        for j in range(self.N):
            z[self.iu[j]:self.iu[j] + self.nu] = dU[j]
        if self.ns:
            sl = self._z[-self.ns:].reshape(-1, self.N)          # one row per slack group
            z[-self.ns:] = np.concatenate([self._shift(r[:, None], a).ravel() for r in sl])
        y = self._shift_duals(self._y) if self._y is not None else None
        return z, y, Un[0]

    def _qp(self, ws):
        """Solve the filled QP: (z, status (1 solved, 2 inaccurate, else not), iterations)."""
        sv = self.solver
        if self.solver_name == "osqp":
            sv.update(Px=self.Px, Ax=self.Ax, l=self.l, u=self.u)
            if ws is not None:
                sv.warm_start(x=ws[0], y=ws[1]) if ws[1] is not None else sv.warm_start(x=ws[0])
            else:
                sv.warm_start(x=np.zeros(self.nz), y=np.zeros(self.m))
            res = sv.solve(raise_error=False)
            y = None if res.y is None else np.asarray(res.y, float)
            self._y = y if y is not None and np.all(np.isfinite(y)) else None
            st = res.info.status_val
            if st == OSQP_MAX_ITER and res.info.prim_res < MAX_ITER_PRIM_RES:
                st = 2             # the last ADMM iterate keeps the rows to 1e-4: inaccurate
            return res.x, st, res.info.iter
        kw = {}
        if ws is not None:
            kw = {"x0": ws[0], "lam_a0": ws[1] if ws[1] is not None else self._lam_a,
                  "lam_x0": self._lam_x}
        res = sv(h=ca.DM(self.Hsp, self.Px[self.H_from_P]), a=ca.DM(self.Asp, self.Ax),
                 g=self.qvec, lba=self.l, uba=self.u, **kw)
        st = sv.stats()
        z = np.asarray(res["x"], float).ravel()
        self._lam_a = np.asarray(res["lam_a"], float).ravel()
        self._y = self._lam_a
        self._lam_x = np.asarray(res["lam_x"], float).ravel()
        return z, 1 if st.get("success") else 0, int(st.get("iter_count", -1))

    def _iterate(self, i: int, e0: np.ndarray, ws):
        """The QP (or the SQP's QPs) of tick i from the start ``ws`` (None: cold); on success
        plan_x, plan_u and the solution z are set. (solved, z)."""
        nx, nu, N = self.nx, self.nu, self.N
        g = i + np.arange(N + 1) * self.s
        A = B = c = None
        u_prev = None
        ok = False
        z = None
        it = 0
        for it in range(1, self.iterations_max + 1):
            self._fill(i, e0, A, B, c)
            z, st, nit = self._qp(ws)
            self.qp_iter.append(nit)
            ok = st in SOLVED and z is not None and np.all(np.isfinite(z))
            if not ok:
                break
            self.qp_status.append(st)
            dX = np.stack([z[self.ix[j]:self.ix[j] + nx] for j in range(N + 1)])
            dU = np.stack([z[self.iu[j]:self.iu[j] + nu] for j in range(N)]) * self.tscale
            Xa = self.Xr[g] + dX
            Ua = self.Ur[g[:-1]] + dU
            self.plan_x, self.plan_u = Xa, Ua
            self._z = z
            ws = (z, self._y)
            if u_prev is not None and np.max(np.abs(Ua - u_prev) / self.tscale) < 1e-6:
                break
            u_prev = Ua
            if it < self.iterations_max:                  # re-linearise along the prediction
                Fx, Aj, Bj = self.lin(Xa[:-1].T, Ua.T, self.FL[g[:-1]].T)
                A, B = Aj, Bj
                # c_j = F(x̄_j, ū_j) − A_j (x̄_j − x_ref,j) − B_j (ū_j − u_ref,j) − x_ref,j+1
                c = (Fx - np.einsum("jab,jb->ja", Aj, dX[:-1]) - np.einsum("jab,jb->ja", Bj, dU)
                     - self.Xr[g[1:]])
        self.sqp_iter.append(it)
        return ok, z

    def _solve(self, i: int, x: np.ndarray):
        """u at tick i: the QP from the shifted previous solution; where that start fails,
        once more from a cold start; where that fails too (not solved at the iteration cap),
        the time-varying LQR law of the same linearisation u_ref,i − K_i (x − x_ref,i),
        clipped to ±τ_max (the QP's own solution where no bound is active)."""
        e0 = x - self.Xr[i]
        ws = self._warm(i) if self.warm else None
        ok, z = self._iterate(i, e0, ws)
        if not ok and ws is not None:
            self.cold_retries += 1
            self._y = None
            ok, z = self._iterate(i, e0, None)
        if not ok:
            self.qp_status.append(0)
            self.fallback += 1
            self._y = None
            return np.clip(self.Ur[i] - self.Klqr[i] @ e0, self.tau_lo, self.tau_hi)
        u0 = self.plan_u[0]
        if np.any(np.abs(u0) >= self.tmax * (1 - 1e-6)):
            self.tau_active += 1
        if self.slack and np.max(z[-self.ns:]) > 1e-6:
            self.state_slack += 1
        return np.clip(u0, self.tau_lo, self.tau_hi)

    def step(self, k, x):
        if k % self.r:
            return self.u_hold.copy()
        i = min(k // self.r, self.G - 1 - self.N * self.s)
        t0, c0 = time.perf_counter(), time.thread_time()
        u = self._solve(i, np.asarray(x, float))
        self.times.append(time.perf_counter() - t0)
        self.cpu_times.append(time.thread_time() - c0)
        self.ticks.append(k)
        self.u_hold = u
        return u.copy()

    def tick_series(self, K: int) -> dict:
        """The solve time of each MPC tick as (1, K) series over the plant's ticks (µs; NaN
        between MPC ticks): ``mpc_solve_us`` (wall clock), ``mpc_solve_cpu_us`` (the
        thread's CPU time), ``mpc_period_us`` (the tick period, at the same ticks)."""
        out = {k: np.full(K, np.nan) for k in ("mpc_solve_us", "mpc_solve_cpu_us",
                                               "mpc_period_us")}
        k = np.asarray(self.ticks, int)
        keep = k < K
        out["mpc_solve_us"][k[keep]] = np.asarray(self.times)[keep] * 1e6
        out["mpc_solve_cpu_us"][k[keep]] = np.asarray(self.cpu_times)[keep] * 1e6
        out["mpc_period_us"][k[keep]] = self.period * 1e6
        return out

    def stats(self) -> dict:
        t = np.asarray(self.times) * 1e6
        period = self.period * 1e6
        if t.size:
            med, p99, mx = float(np.median(t)), float(np.percentile(t, 99)), float(t.max())
        else:
            med = p99 = mx = float("nan")
        c = np.asarray(self.cpu_times) * 1e6
        cmed, cp99 = ((float(np.median(c)), float(np.percentile(c, 99))) if c.size
                      else (float("nan"), float("nan")))
        st = np.asarray(self.qp_status)
        return {"mpc_rate_hz": 1e6 / period, "mpc_period_us": period,
                "mpc_horizon_s": self.N * self.h, "mpc_intervals": int(self.N),
                "mpc_step_s": self.h, "mpc_substeps": int(self.substeps),
                "mpc_iterations": int(self.iterations_max), "mpc_solver": self.solver_name,
                "mpc_ticks": int(t.size), "mpc_solve_us_median": med, "mpc_solve_us_p99": p99,
                "mpc_solve_us_max": mx, "mpc_rtf_p99": p99 / period,
                "mpc_solve_cpu_us_median": cmed, "mpc_solve_cpu_us_p99": cp99,
                "mpc_late_ticks": int(np.sum(t > period)),
                "mpc_not_solved_ticks": int(np.sum(~np.isin(st, SOLVED))),
                "mpc_qp_iter_median": float(np.median(self.qp_iter)) if self.qp_iter
                else float("nan"),
                "mpc_sqp_iter_median": float(np.median(self.sqp_iter)) if self.sqp_iter
                else float("nan"),
                "mpc_tau_bound_ticks": int(self.tau_active),
                "mpc_state_slack_ticks": int(self.state_slack),
                "mpc_fallback_ticks": int(self.fallback),
                "mpc_cold_retry_ticks": int(self.cold_retries),
                "mpc_linearise_s": float(self.lin_s)}
