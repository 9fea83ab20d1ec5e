"""Tracking simulation: a controller at ``rate`` Hz (zero-order hold) on a simulated plant.

The plant is the controller's model with ``track.model_error`` applied (``mass_scale``
multiplies every mass and inertia; ``payload`` adds a point mass at the tool), integrated
between ticks by RK4 substeps (one CasADi Function per tick; for a large model, ≥
``codegen.MIN_INSTRUCTIONS`` in its right-hand side, that Function is RK4 around the
right-hand side compiled to C, cached by the code's hash like the planner's: the same
numbers, ~20× faster than the SX VM on the Panda), with

    M(q) q̈ + C q̇ + g + ∂F/∂q̇ = B sat(τ) + J(q)ᵀ f_env,
    f_env = f_contact + f_load,   f_contact = max(0, k d + c ḋ) n   for penetration d > 0,

d = n·(p_surface − p_tool), f_load = −ee_load.force(t). ∂F/∂q̇ is the model's damping plus,
for a model with joint Coulomb friction, the exact set-valued f_c sign(q̇) (a joint sticks
while the torque on it stays under f_c; the planner and the controllers' model use the smooth
f_c tanh(q̇/ε)), integrated by a time-stepping stick-slip step (:class:`Plant`). Measurement
noise (seeded) is added to what the controller sees, never to the plant.

After the reference ends the simulation goes on for ``track.settle`` seconds holding its
final point (q held, q̇ = q̈ = 0, the torque that holds it, the final tool force), so that the
state the motion leaves behind is simulated and checked (``checks.max_final_error``).

Logged per tick k (t_k = t_0 + k/rate): the plant state, its q̈ at t_k, the reference, τ
commanded and applied, the true tool force and the tool force read back from the torques,

    f̂ = (J(q)ᵀ)⁺ (M q̈ + C q̇ + g + ∂F/∂q̇ − B τ)

with the controller's model (what a sensorless estimate on the robot would compute; a
selectively damped pseudo-inverse near singular values, which are logged). The sign is the
spec's formula negated, so that ``f_ee_hat`` and ``f_ee`` are the same quantity (the force the
world applies to the tool) and can be compared component by component.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import casadi as ca
import numpy as np

from ..errors import ConfigError
from ..models.model import Limits, Model
from ..trajectory import Trajectory
from .base import rk4
from ..compute import codegen
from ..compute.buffered import NumFn

# selective damping of the Jᵀ pseudo-inverse: singular values below SV_EPS are damped
SV_EPS = 0.02
SV_LAMBDA = 0.02
#: the most a reference may move a joint in one control tick (rad, or m): a sampled
#: controller cannot follow a faster one (finger_edu's URDF limits, 1000 rad/s and
#: 1000 N·m on a 0.15 kg finger, give a 25 ms motion of 0.85 rad a tick at 1 kHz; it
#: tracks to 0.002 rad at 40 kHz, 0.02 rad a tick, and diverges at 1 kHz)
MAX_TICK_STEP = 0.1
#: the step per tick the suggested rate aims at
GOOD_TICK_STEP = 0.02
# the press force of the plan steps; a real plate cannot, so the controllers' force
# reference is blended over this window (s) around each step (a Hann kernel)
FORCE_BLEND_S = 0.05


# ---------------------------------------------------------------------------------------
# plant
@dataclass
class Surface:
    """A compliant half-space: f = max(0, k d + c ḋ) n for penetration d > 0."""

    point: np.ndarray     # (dim,)
    normal: np.ndarray    # (dim,) unit
    stiffness: float      # N/m
    damping: float        # N·s/m

    @staticmethod
    def from_problem(problem) -> "Surface | None":
        c = problem.task.contact
        if c is None:
            return None
        return Surface(np.asarray(c.surface.point, float), np.asarray(c.surface.normal, float),
                       float(c.stiffness), float(c.damping))

    def penetration_expr(self, model: Model, q, dq):
        """(d, ḋ) SX: the tool's depth below the surface d = n·(point − fk(q)) and its rate
        ḋ = −n·(J(q) q̇)."""
        n = ca.DM(self.normal)
        d = ca.dot(n, ca.DM(self.point) - model.fk(q))
        dd = -ca.dot(n, ca.mtimes(model.J(q), dq))
        return d, dd

    def force_expr(self, model: Model, q, dq):
        """(dim,) SX contact force on the tool."""
        d, dd = self.penetration_expr(model, q, dq)
        mag = ca.if_else(d > 0, ca.fmax(0, self.stiffness * d + self.damping * dd), 0)
        return mag * ca.DM(self.normal)


def plant_model(problem, model_error=None) -> Model:
    """The simulated plant: the problem's model with ``model_error`` applied."""
    from ..problem import build_model_cached
    me = model_error if model_error is not None else (
        problem.track.model_error if problem.track is not None else None)
    scale = 1.0 if me is None else float(me.mass_scale)
    model = build_model_cached(problem.model, scale)
    if me is not None and me.payload is not None:
        model = model.with_payload(me.payload.mass, me.payload.com)
    return model


#: h λ_max(M⁻¹ D) allowed in a plant substep (RK4 is stable on the negative real axis up
#: to 2.785; the margin covers the configurations between the samples)
DAMPING_H_LAMBDA = 2.0


def stable_substeps(model: Model, dt: float, q_samples: np.ndarray | None) -> int:
    """The fewest RK4 substeps of a tick ``dt`` for which the viscous damping is stable at
    the configurations ``q_samples`` (nq, n): ⌈dt λ_max / DAMPING_H_LAMBDA⌉, λ_max the
    largest eigenvalue of M(q)⁻¹ D over them (1 without damping or samples)."""
    if q_samples is None or model.viscous_matrix is None:
        return 1
    D = model.viscous_matrix
    qs = np.asarray(q_samples, float).reshape(model.nq, -1)
    lam = 0.0
    for k in range(qs.shape[1]):
        M = np.asarray(model.M(qs[:, k]), float)
        ev = np.linalg.eigvals(np.linalg.solve(M, D)).real
        lam = max(lam, float(ev.max()))
    if not np.isfinite(lam) or lam <= 0:
        return 1
    return int(min(np.ceil(dt * lam / DAMPING_H_LAMBDA), 1000))


#: active-set rounds and projected Gauss-Seidel sweeps of the stick-slip solve in a substep
FRICTION_ROUNDS = 6
FRICTION_SWEEPS = 2


def stick_slip_velocity(A, b, v, imp, rounds: int = FRICTION_ROUNDS,
                        sweeps: int = FRICTION_SWEEPS):
    """w = argmin ½ wᵀ A w − bᵀ w + Σ imp_i |w_i| (A symmetric positive definite, imp ≥ 0):
    the velocity a time step with Coulomb friction impulses |p_i| ≤ imp_i ends with (the
    maximal-dissipation principle: a joint sticks, w_i = 0, where A w = b needs an impulse of
    at most imp_i on it, and slides with the full impulse against its motion otherwise).

    Active-set rounds from the velocity ``v`` before the step (a joint at rest sticks, a
    moving one slides on in its direction): solve for w with the stuck joints at 0 and the
    sliding ones at impulse imp_i s_i; a sliding joint whose w turns against s sticks, a
    stuck one that needs more than imp_i slides toward the excess.  Then projected
    Gauss-Seidel sweeps, w_i = soft(b_i − Σ_{j≠i} A_ij w_j, imp_i) / A_ii (a fixed point at
    the solution).  Symbolic (SX) or numeric (DM) input; a fixed number of operations."""
    n = A.shape[0]
    I = ca.DM.eye(n)
    z = ca.if_else(imp > 0, v == 0, 0)        # stuck (1) or sliding (0)
    sg = ca.sign(v)
    w = v
    for _ in range(rounds):
        Zc = ca.diag(1 - z)
        Ap = ca.mtimes(Zc, A) + ca.diag(z)
        w = ca.solve(Ap, ca.mtimes(Zc, b - imp * sg))
        need = b - ca.mtimes(A, w)            # the impulse a stuck joint needs
        turns = (1 - z) * (w * sg < 0) * (imp > 0)
        frees = z * (ca.fabs(need) > imp)
        sg = ca.if_else(frees, ca.sign(need), sg)
        z = ca.if_else(turns, 1, ca.if_else(frees, 0, z))
    w = [w[i] for i in range(n)]
    for _ in range(sweeps):
        for i in range(n):
            r = b[i]
            for j in range(n):
                if j != i:
                    r = r - A[i, j] * w[j]
            w[i] = (r - ca.fmin(imp[i], ca.fmax(-imp[i], r))) / A[i, i]
    return ca.vertcat(*w)


class Plant:
    """One tick of the plant: ``(x, τ, f_load) -> (x_next, f_env(t_k), q̈(t_k))``.

    ``substeps`` steps of dt/substeps, τ and f_load held (zero-order hold); the contact
    force is evaluated inside every stage.

    Without Coulomb friction a substep is RK4; with ``q_samples`` (nq, n) the substeps are
    raised, where needed, until the viscous damping is inside RK4's stability region at those
    configurations: h λ_max(M⁻¹ D) ≤ :data:`DAMPING_H_LAMBDA` (``substeps`` then says how many
    were used).

    With Coulomb friction (``model.has_friction``) a substep is a time-stepping stick-slip
    step (Moreau's, as physics engines take friction): the damping and the friction implicit,
    the rest (B τ − C q̇ − g + Jᵀ f) explicit,

        (M + h D)(v⁺ − v) = h (B τ − C q̇ − g − D v + Jᵀ f) − p,   |p_i| ≤ h f_c,i,
        p_i = h f_c,i sign(v⁺_i) where v⁺_i ≠ 0,                  q⁺ = q + h v⁺,

    solved by :func:`stick_slip_velocity`.  A joint sticks exactly (q̇ = 0 while the torque on
    it stays under f_c) and slides with exactly f_c; no regularisation speed, so a light joint
    (the xArm7's wrist: f_c / m ~ 7000 rad/s², d / m ~ 1.5·10⁴ s⁻¹) feels its friction at
    every speed, and the step is stable however stiff its damping.  The logged q̈(t_k) is the
    first substep's (v⁺ − v) / h.
    """

    def __init__(self, model: Model, dt: float, substeps: int = 4,
                 surface: Surface | None = None, q_samples: np.ndarray | None = None,
                 compile: bool | str = False):
        self.stick_slip = bool(model.has_friction)
        if not self.stick_slip:
            substeps = max(int(substeps), stable_substeps(model, dt, q_samples))
        self.model, self.dt, self.substeps, self.surface = model, float(dt), int(substeps), surface
        nq, nu = model.nq, model.nu
        dim = model.tip_dim
        x = ca.SX.sym("x", 2 * nq)
        u = ca.SX.sym("tau", nu)
        fl = ca.SX.sym("f_load", dim)
        B = ca.DM(model.B)
        h = self.dt / self.substeps

        def f_env(q, dq):
            if dim == 0:
                return ca.SX.zeros(0, 1)
            out = fl
            if surface is not None:
                out = out + surface.force_expr(model, q, dq)
            return out

        def rhs(xx):
            q, dq = xx[:nq], xx[nq:]
            gen = ca.mtimes(B, u) - model.bias(q, dq)
            if dim:
                gen = gen + ca.mtimes(model.J(q).T, f_env(q, dq))
            return ca.vertcat(dq, ca.solve(model.M(q), gen))

        q0, dq0 = x[:nq], x[nq:]
        if self.stick_slip:
            step = self._stick_slip_step(x, u, fl, h, f_env)
            xk, a0 = x, None
            for _ in range(self.substeps):
                xk = step(xk, u, fl)
                if a0 is None:
                    a0 = (xk[nq:] - dq0) / h
            self.fn = ca.Function("plant_tick", [x, u, fl], [xk, f_env(q0, dq0), a0],
                                  ["x", "tau", "f_load"], ["x_next", "f_env", "ddq"])
            self.step_fn = step
        else:
            xk = rk4(rhs, x, h, self.substeps)
            self.fn = ca.Function("plant_tick", [x, u, fl],
                                  [xk, f_env(q0, dq0), rhs(x)[nq:]],
                                  ["x", "tau", "f_load"], ["x_next", "f_env", "ddq"])
        #: the tick's Function that runs: ``fn`` in the SX VM, or (``compiled``) the same
        #: arithmetic with the right-hand side (RK4) or the substep (stick-slip) as generated C
        self.compiled = False
        tick = self.fn
        if compile:
            if self.stick_slip:
                if compile != "auto" or codegen.worth_compiling(self.step_fn):
                    env = ca.Function("plant_env", [x, fl], [f_env(q0, dq0)])
                    tick = self._compiled_steps(nq, env) or tick
            else:
                rhs_fn = ca.Function("plant_rhs", [x, u, fl], [rhs(x), f_env(q0, dq0)],
                                     ["x", "tau", "f_load"], ["xdot", "f_env"])
                if compile != "auto" or codegen.worth_compiling(rhs_fn):
                    tick = self._compiled_tick(rhs_fn, nq) or tick
        self.tick_fn = tick
        self.num = NumFn(tick)

    def _stick_slip_step(self, x, u, fl, h, f_env) -> ca.Function:
        """One stick-slip substep as a Function ``(x, τ, f_load) -> x⁺`` (see the class)."""
        model = self.model
        nq = model.nq
        q, v = x[:nq], x[nq:]
        M = model.M(q)
        Dm = ca.jacobian(model.damping(v), v)          # D (the damping's linearisation)
        gen = ca.mtimes(ca.DM(model.B), u) - model.bias(q, v) + model.friction(v)
        if model.tip_dim:
            gen = gen + ca.mtimes(model.J(q).T, f_env(q, v))
        A = M + h * Dm
        A = 0.5 * (A + A.T)
        b = ca.mtimes(A, v) + h * gen
        imp = h * ca.DM(np.asarray(model.coulomb, float))
        vp = stick_slip_velocity(A, b, v, imp)
        return ca.Function("plant_substep", [x, u, fl], [ca.vertcat(q + h * vp, vp)],
                           ["x", "tau", "f_load"], ["x_next"])

    def _compiled_steps(self, nq, env: ca.Function) -> ca.Function | None:
        """The stick-slip tick as an MX graph calling the substep compiled to C."""
        import warnings
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            ext = codegen.compiled(self.step_fn, flags=("-O2",))
        if ext is None:
            return None
        fn = self.step_fn
        X = ca.MX.sym("x", fn.size1_in(0))
        U = ca.MX.sym("tau", fn.size1_in(1))
        FL = ca.MX.sym("f_load", fn.size1_in(2))
        h = self.dt / self.substeps
        xk, a0 = X, None
        for _ in range(self.substeps):
            xk = ext(xk, U, FL)
            if a0 is None:
                a0 = (xk[nq:] - X[nq:]) / h
        self.compiled = True
        return ca.Function("plant_tick", [X, U, FL], [xk, env(X, FL), a0],
                           ["x", "tau", "f_load"], ["x_next", "f_env", "ddq"])

    def _compiled_tick(self, rhs_fn: ca.Function, nq: int) -> ca.Function | None:
        """The tick as an MX graph: RK4 (the same arithmetic as :attr:`fn`, stage by stage)
        calling the right-hand side compiled to C (:func:`.codegen.compiled`, cached by the
        code's hash like the planner's); None without a compiler."""
        import warnings
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)      # a slower tick, not an error
            ext = codegen.compiled(rhs_fn, flags=("-O2",))
        if ext is None:
            return None
        X = ca.MX.sym("x", rhs_fn.size1_in(0))
        U = ca.MX.sym("tau", rhs_fn.size1_in(1))
        FL = ca.MX.sym("f_load", rhs_fn.size1_in(2))
        x_dot0, fe0 = ext(X, U, FL)
        xk = rk4(lambda xx: ext(xx, U, FL)[0], X, self.dt / self.substeps, self.substeps)
        self.compiled = True
        return ca.Function("plant_tick", [X, U, FL], [xk, fe0, x_dot0[nq:]],
                           ["x", "tau", "f_load"], ["x_next", "f_env", "ddq"])


# ---------------------------------------------------------------------------------------
# the reference on the tick grid
@dataclass
class TickReference:
    """The reference sampled at the ticks, and what the controllers aim at.

    ``q, dq, ddq, tau, f`` are the reference as given (``f`` its f_env: the planned force
    the world applies to the tool). With a contact surface, the controllers' targets differ
    from it in the press: the force reference ``f_ff`` is the planned one blended over
    FORCE_BLEND_S, and the position target ``q_target`` sits inside the compliant surface by
    the depth at which it gives that force back, δ = n·f_ff / k (so that position loop and
    force feedforward agree, whatever the gains); ``tau_ff = tau + Jᵀ (f − f_ff)``.
    """

    t: np.ndarray                       # (K,)
    q: np.ndarray                       # (nq, K)
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray                     # (nu, K)
    f: np.ndarray                       # (dim, K) planned f_env
    f_load: np.ndarray                  # (dim, K) −ee_load: what the plant feels besides contact
    q_target: np.ndarray = None         # (nq, K)
    dq_target: np.ndarray = None
    ddq_target: np.ndarray = None
    tau_ff: np.ndarray = None           # (nu, K)
    f_ff: np.ndarray = None             # (dim, K)

    def __post_init__(self):
        for a, b in (("q_target", "q"), ("dq_target", "dq"), ("ddq_target", "ddq"),
                     ("tau_ff", "tau"), ("f_ff", "f")):
            if getattr(self, a) is None:
                setattr(self, a, getattr(self, b).copy())

    @property
    def K(self) -> int:
        return self.t.size


def _load_force(problem, t: np.ndarray, dim: int) -> np.ndarray:
    """(dim, K) −ee_load.force(t) (zero without a load)."""
    ld = problem.task.ee_load
    if ld is None or dim == 0:
        return np.zeros((dim, t.size))
    return -np.asarray(ld.force_at(t), float).reshape(dim, t.size)


def _planned_force(problem, t: np.ndarray, dim: int) -> np.ndarray:
    """f_env as the plan defines it, for a reference that does not carry one."""
    f = _load_force(problem, t, dim)
    c = problem.task.contact
    if c is not None and c.press is not None and dim:
        inside = (t >= c.press.start) & (t <= c.press.end)
        f[:, inside] += np.asarray(c.surface.normal, float)[:, None] * c.press.force
    return f


def _blend(y: np.ndarray, dt: float, width_s: float) -> np.ndarray:
    """Each row of y (n, K) convolved with a unit-area Hann kernel of ``width_s``."""
    m = int(round(width_s / dt))
    if m < 3 or y.shape[1] < 2:
        return y.copy()
    w = np.hanning(m + 2)[1:-1]
    w /= w.sum()
    pad = m // 2 + 1
    out = np.empty_like(y)
    for i, row in enumerate(y):
        ext = np.concatenate([np.full(pad, row[0]), row, np.full(pad, row[-1])])
        out[i] = np.convolve(ext, w, mode="same")[pad:pad + y.shape[1]]
    return out


def tick_times(reference: Trajectory, rate: float, settle: float = 0.0) -> np.ndarray:
    """(K,) t_k = t_0 + k/rate over the reference's span and ``settle`` seconds after it."""
    t0, t1 = float(reference.t[0]), float(reference.t[-1]) + float(settle)
    K = int(np.floor((t1 - t0) * rate + 1e-9)) + 1
    return t0 + np.arange(K) / rate


def tick_reference(problem, reference: Trajectory, model: Model, rate: float,
                   surface: Surface | None, shift: float = 0.0,
                   settle: float = 0.0) -> TickReference:
    """The reference at t_k + shift, with the press targets.

    With ``settle`` > 0 the ticks go on ``settle`` s past the reference's end, and there
    the reference is its final point held: q(t_end), q̇ = q̈ = 0, f_env(t_end), and the torque
    that holds it, B τ = ID(q, 0, 0) − Jᵀ f.  Without, times are clipped to the span."""
    dt = 1.0 / rate
    t_end = float(reference.t[-1])
    t_all = np.minimum(tick_times(reference, rate, settle) + shift, t_end + float(settle))
    hold = (t_all > t_end + 1e-12) if settle > 0 else np.zeros(t_all.size, bool)
    t = np.minimum(t_all, t_end)
    K = t.size
    s = reference.sample(t)
    nq, nu, dim = model.nq, model.nu, model.tip_dim
    q, dq = s.q, s.dq
    # q̈: where the reference carries τ and q̈ both, its own q̈, the one its τ was computed
    # with (a retimed reference: the mean of q̈ over its neighbouring samples, τ the inverse
    # dynamics of that), so that the pair fed forward agrees with the model.  Otherwise the
    # mean over one tick centred at t, (q̇(t + Δ/2) − q̇(t − Δ/2)) / Δ (the torque is held
    # for a tick, so this is the acceleration it must produce), τ below its inverse dynamics.
    if s.tau is not None and s.ddq is not None:
        ddq = np.array(s.ddq, float)
    else:
        lo_t = np.maximum(t - 0.5 * dt, float(reference.t[0]))
        hi_t = np.minimum(t + 0.5 * dt, float(reference.t[-1]))
        ddq = (reference.sample(hi_t).dq - reference.sample(lo_t).dq) / (hi_t - lo_t)
    if "f_env" in s.extra and s.extra["f_env"].shape[0] == dim:
        f = s.extra["f_env"]
    else:
        f = _planned_force(problem, t, dim)
    if np.any(hold):
        q, dq, ddq = q.copy(), dq.copy(), ddq.copy()
        dq[:, hold] = 0.0
        ddq[:, hold] = 0.0

    def least_squares_tau(q, dq, ddq, f):     # B τ = ID − Jᵀ f
        n = q.shape[1]
        gen = np.asarray(model.inverse_dynamics_ext.map(n)(q, dq, ddq, f) if dim
                         else model.inverse_dynamics.map(n)(q, dq, ddq))
        return np.linalg.lstsq(model.B, gen, rcond=None)[0]

    if s.tau is not None:
        tau = np.array(s.tau, float)
        if np.any(hold):
            h = np.flatnonzero(hold)
            tau[:, h] = least_squares_tau(q[:, h], dq[:, h], ddq[:, h], f[:, h])
    else:
        tau = least_squares_tau(q, dq, ddq, f)
    # a time profile of ee_load belongs to the point of the path the plan reaches at that
    # time: a retimed reference carries its path parameter s (= plan time) in extra["s"]
    t_load = s.extra["s"][0] if "s" in s.extra and s.extra["s"].shape[0] == 1 else t
    ref = TickReference(t_all, q, dq, ddq, tau, f, _load_force(problem, t_load, dim))
    if surface is None or dim == 0:
        return ref
    # the press: blended force reference and the target inside the compliant surface
    f_ff = _blend(f, dt, FORCE_BLEND_S)
    n = surface.normal
    depth = np.maximum(0.0, n @ f_ff) / surface.stiffness          # (K,)
    if not np.any(depth > 0):
        return ref
    ddepth = np.gradient(depth, dt)
    dddepth = np.gradient(ddepth, dt)
    Jall = np.asarray(model.J.map(K)(q)).reshape(dim, nq, K, order="F").transpose(2, 0, 1)
    Jpinv = np.linalg.pinv(Jall)                                     # (K, nq, dim)
    shift = lambda a: np.einsum("kij,j,k->ik", Jpinv, -n, a)        # noqa: E731
    ref.q_target = q + shift(depth)
    ref.dq_target = dq + shift(ddepth)
    ref.ddq_target = ddq + shift(dddepth)
    ref.f_ff = f_ff
    BtJT = np.linalg.pinv(model.B) @ np.einsum("kji,jk->ik", Jall, f - f_ff)   # B⁺ Jᵀ (f − f_ff)
    ref.tau_ff = tau + BtJT
    return ref


# ---------------------------------------------------------------------------------------
@dataclass
class TrackContext:
    """What a controller is built from."""

    problem: object
    model: Model                 # the controller's model (limits resolved)
    ref: TickReference           # at the ticks t_k
    ref_mid: TickReference       # at t_k + dt/2: the middle of the hold (see predict_mid)
    dt: float
    kp: np.ndarray               # (nq,)
    kd: np.ndarray               # (nq,)
    limits: Limits
    surface: Surface | None
    substeps: int = 4
    compile: bool = False        # generate C code for the controller's Functions


@dataclass
class Tracked:
    """Outcome of a tracking simulation."""

    trajectory: Trajectory
    stats: dict = field(default_factory=dict)
    controller: str = ""

    @property
    def f_ee(self):
        return self.trajectory.f_ee

    @property
    def f_ee_hat(self):
        return self.trajectory.f_ee_hat


def estimate_tool_force(model: Model, q, dq, ddq, tau):
    """f̂ (dim, K) and the singular values of J (r, K), r = min(dim, nq).

    f̂ = (Jᵀ)⁺ (M q̈ + C q̇ + g + ∂F/∂q̇ − B τ), (Jᵀ)⁺ = U diag(σ / (σ² + λ²)) Vᵀ with
    λ² = λ_max² (1 − (σ/ε)²) for σ < ε (selective damping), 0 otherwise.
    """
    K = q.shape[1]
    dim = model.tip_dim
    r = np.asarray(model.inverse_dynamics.map(K)(q, dq, ddq)) - model.B @ tau     # (nq, K)
    J = np.asarray(model.J.map(K)(q)).reshape(dim, model.nq, K, order="F").transpose(2, 0, 1)
    U, S, Vt = np.linalg.svd(J, full_matrices=False)          # (K,dim,r) (K,r) (K,r,nq)
    lam2 = np.where(S < SV_EPS, SV_LAMBDA ** 2 * (1 - (S / SV_EPS) ** 2), 0.0)
    inv = np.where(S > 0, S / np.maximum(S ** 2 + lam2, 1e-300), 0.0)
    f = np.einsum("kir,kr,krj,jk->ik", U, inv, Vt, r)
    return f, S.T


def check_resolved(ref: TickReference, rate: float, model: Model, span: float) -> None:
    """Refuse a reference that moves a joint more than :data:`MAX_TICK_STEP` in one tick
    (naming the joint, its speed and the rate that would resolve it)."""
    if ref.K < 2:
        return
    step = np.abs(np.diff(ref.q, axis=1))
    if not np.all(np.isfinite(step)):
        return
    i, k = np.unravel_index(int(np.argmax(step)), step.shape)
    worst = float(step[i, k])
    if worst <= MAX_TICK_STEP:
        return
    names = list(model.joint_names or [])
    name = names[i] if i < len(names) else f"q[{i}]"
    try:
        unit = model.coordinate_units[i]
    except Exception:  # noqa: BLE001 - a label only
        unit = "rad"
    need = rate * worst / GOOD_TICK_STEP
    raise ConfigError(
        f"the reference moves joint '{name}' by {worst:.3g} {unit} in one tick at t = "
        f"{ref.t[k]:.4g} s ({worst * rate:.4g} {unit}/s at {rate:g} Hz; the whole motion "
        f"lasts {span:.3g} s): no controller sampled at this rate can follow it (at most "
        f"{MAX_TICK_STEP:g} {unit} a tick). "
        f"Raise track.rate to at least {need:.3g} Hz, or give the robot's real limits "
        f"(limits.dq.max, limits.tau.max: the URDF's may be placeholders) so that the "
        f"retimed motion is slower", "track.rate")


def _percentile_us(a: np.ndarray) -> tuple[float, float]:
    if a.size == 0:
        return float("nan"), float("nan")
    return float(np.median(a) * 1e6), float(np.percentile(a, 99) * 1e6)


def track(problem, reference: Trajectory, model: Model | None = None,
          progress: Callable[[float], None] | None = None, *, controller: str | None = None,
          compile: bool | None = None) -> Tracked:
    """Replay ``reference`` on the simulated plant with the ``track:`` controller.

    ``model`` is the controller's model (default ``problem.build_model()``); the plant is
    built from the problem with ``track.model_error``. ``controller`` overrides
    ``track.controller``. ``compile`` generates C code for the controller's Functions
    (default: only for the QP tracker, whose Function is the largest).
    """
    from ..problem import TrackSpec
    from .controllers import CONTROLLERS
    spec = problem.track if problem.track is not None else TrackSpec()
    name = controller or spec.controller
    if name not in CONTROLLERS:
        raise ConfigError(f"unknown controller {name!r}; known: {', '.join(CONTROLLERS)}",
                          "track.controller")
    model = model if model is not None else problem.build_model()
    limits = problem.bounds if model.limits is None else model.limits
    nq, nu, dim = model.nq, model.nu, model.tip_dim
    if name not in ("tvlqr", "mpc") and nu < nq:
        raise ConfigError(f"controller '{name}' needs every joint driven (nu = {nu} < "
                          f"nq = {nq}): use tvlqr or mpc", "track.controller")
    rate = float(spec.rate)
    dt = 1.0 / rate
    surface = Surface.from_problem(problem) if dim else None
    settle = float(spec.settle)
    ref = tick_reference(problem, reference, model, rate, surface, settle=settle)
    ref_mid = tick_reference(problem, reference, model, rate, surface, shift=0.5 * dt,
                             settle=settle)
    K = ref.K
    check_resolved(ref, rate, model, float(reference.t[-1] - reference.t[0]))

    def gains(v):
        return np.broadcast_to(np.asarray(v, float), (nq,)).copy()

    ctx = TrackContext(problem, model, ref, ref_mid, dt, gains(spec.gains.kp), gains(spec.gains.kd),
                       limits, surface, spec.substeps,
                       compile=(name == "qp") if compile is None else bool(compile))
    t_build = time.perf_counter()
    ctrl = CONTROLLERS[name](ctx)
    pm = plant_model(problem, spec.model_error)
    qs = ref.q[:, np.unique(np.linspace(0, K - 1, min(K, 25)).astype(int))]
    plant = Plant(pm, dt, spec.substeps, surface, q_samples=qs, compile="auto")
    build_s = time.perf_counter() - t_build

    rng = np.random.default_rng(spec.seed)
    noise = np.zeros((K, 2 * nq))
    if spec.noise.q > 0:
        noise[:, :nq] = rng.normal(0.0, spec.noise.q, (K, nq))
    if spec.noise.dq > 0:
        noise[:, nq:] = rng.normal(0.0, spec.noise.dq, (K, nq))
    tmax = np.asarray(limits.tau_max, float)

    X = np.empty((K, 2 * nq))
    DDQ = np.empty((K, nq))
    TC = np.empty((K, nu))
    TA = np.empty((K, nu))
    FE = np.empty((K, dim))
    t_ctrl = np.empty(K)
    FL = np.ascontiguousarray(ref.f_load.T)      # what the plant feels (the controllers: ref)
    push_ticks = 0
    if spec.disturbance is not None:              # a push on the tool, unknown to the controller
        dist = spec.disturbance
        fvec = np.asarray(dist.force, float).reshape(-1)
        if dim == 0 or fvec.size != dim:
            raise ConfigError(f"track.disturbance.force needs one entry per tool coordinate "
                              f"({dim}: the model's tip), got {fvec.size}",
                              "track.disturbance.force")
        on = (ref.t >= dist.start - 1e-12) & (ref.t < dist.start + dist.duration - 1e-12)
        FL[on] += fvec
        push_ticks = int(on.sum())
    x = np.concatenate([ref.q[:, 0], ref.dq[:, 0]])
    pa, pr = plant.num.args, plant.num.res
    every = max(1, K // 100)
    perf = time.perf_counter
    t_start = perf()
    for k in range(K):
        y = x + noise[k]
        c0 = perf()
        tau = ctrl.step(k, y)
        t_ctrl[k] = perf() - c0
        TC[k] = tau
        np.clip(tau, -tmax, tmax, out=pa[1])
        pa[0][:] = x
        if dim:
            pa[2][:] = FL[k]
        plant.num.eval()
        X[k] = x
        TA[k] = pa[1]
        FE[k] = pr[1]
        DDQ[k] = pr[2]
        x = pr[0].copy()
        if progress is not None and k % every == 0:
            progress(k / K)
        if not np.all(np.isfinite(x)):
            X[k + 1:] = np.nan
            DDQ[k + 1:] = TC[k + 1:] = TA[k + 1:] = FE[k + 1:] = np.nan
            t_ctrl[k + 1:] = np.nan
            break
    loop_s = perf() - t_start
    if progress is not None:
        progress(1.0)

    q, dq = X[:, :nq].T.copy(), X[:, nq:].T.copy()
    tau_cmd, tau_app = TC.T.copy(), TA.T.copy()
    extra = {"q_ref": ref.q, "dq_ref": ref.dq, "tau_cmd": tau_cmd, "tau_applied": tau_app}
    f_ee = f_hat = None
    if dim:
        f_ee = FE.T.copy()
        f_hat, sv = estimate_tool_force(model, q, dq, DDQ.T, tau_app)
        extra["sv"] = sv
        extra["f_ref"] = ref.f_ff
        if surface is not None:
            extra["q_target"] = ref.q_target
    status = getattr(ctrl, "status", None)
    if status is not None:
        extra["osqp_status"] = np.asarray(status, float)
    extra.update(getattr(ctrl, "tick_series", lambda K: {})(K))   # mpc: solve time a tick
    traj = Trajectory(ref.t, q, dq, DDQ.T.copy(), tau_app, f_ee=f_ee, f_ee_hat=f_hat,
                      extra=extra, meta={"source": "tracked", "controller": name,
                                         "rate": rate, "reference": reference.meta.get("source"),
                                         "settle_s": settle,
                                         "reference_end": float(reference.t[-1])})
    sat = np.any(np.abs(tau_cmd) > tmax[:, None] * (1 + 1e-12), axis=0)
    med, p99 = _percentile_us(t_ctrl[np.isfinite(t_ctrl)])
    stats = {
        "controller": name, "rate_hz": rate, "ticks": int(K), "wall_s": float(loop_s),
        "build_s": float(build_s), "tick_us_median": med, "tick_us_p99": p99,
        "loop_us_per_tick": float(loop_s / K * 1e6), "saturated_ticks": int(sat.sum()),
        "diverged": bool(not np.all(np.isfinite(q))),
        "plant": plant.model.name, "mass_scale": float(spec.model_error.mass_scale),
        "plant_substeps": int(plant.substeps), "plant_compiled": bool(plant.compiled),
        "settle_s": settle, "plant_friction": "stick-slip" if plant.stick_slip else "none",
        "disturbance_ticks": push_ticks,
    }
    err_end = np.abs(q[:, -1] - ref.q[:, -1])
    stats["final_error"] = float(err_end.max()) if np.all(np.isfinite(err_end)) else math.inf
    stats.update(getattr(ctrl, "stats", lambda: {})())
    return Tracked(traj, stats, name)
