"""The optimal control problem a problem file's ``task`` describes (no method in here).

    minimize   w_e ∫|τ|² dt + w_t T + w_E ∫ sqrt((Bτ·q̇)² + ε²) − ε dt + w_s ∫|τ̇|² dt
    subject to M(q) q̈ + C(q, q̇) q̇ + g(q) + ∂F/∂q̇ = B τ + J(q)ᵀ f_env(t)     (dynamics)
               bounds on q, q̇, q̈, τ; start and goal (a key left out is free);
               waypoints (q or tool position, ± tol) at knots; |p − c| ≥ r (obstacles);
               n·(p − p_s) = 0 (and p = at) in a press window, n·(p − p_s) ≥ 0 outside

:class:`OCP` holds the task, the limits and the model's :class:`Dynamics`; the smoothing
ε of the energy term is a method option (``plan.options.energy_eps``), which the
transcribed NLP (:mod:`.nlp`) takes. The module is called ``ocp`` rather than
``problem`` so that it is not read as :mod:`workbench.problem` (the problem file).
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from ..errors import ConfigError

EVENT_TOL = 1e-9


# ---------------------------------------------------------------------------------------
class Dynamics:
    """The model's dynamics as SX Functions of one point (q, q̇, q̈, τ, f_env)."""

    @classmethod
    def of(cls, model) -> "Dynamics":
        """The model's Dynamics, built once per model: every ``plan()`` call, bound pass and
        start on it shares them (building them, with the common-subexpression pass, was
        0.9 ms of each two-link ``plan()`` call, 3 % of its time outside the build). Kept
        on the model, keyed by the Functions they are built from, so that a model whose
        dynamics differ (``without_friction``, ``with_payload``: new Functions) builds its
        own, and one with other limits only (``with_limits``: the same Functions) shares
        them."""
        fns = (model.inverse_dynamics, model.forward_dynamics,
               getattr(model, "inverse_dynamics_ext", None),
               getattr(model, "forward_dynamics_ext", None))
        B = np.asarray(model.B, float).tobytes()
        got = model.__dict__.get("_plan_dynamics")
        if got is not None and all(a is b for a, b in zip(got[0], fns)) and got[1] == B:
            return got[2]
        dyn = cls(model)
        model.__dict__["_plan_dynamics"] = (fns, B, dyn)
        return dyn

    def __init__(self, model):
        self.model = model
        nq, nu = model.nq, model.nu
        self.ne = ne = model.tip_dim if model.has_tip else 0
        q, dq, ddq = ca.SX.sym("q", nq), ca.SX.sym("dq", nq), ca.SX.sym("ddq", nq)
        u, e = ca.SX.sym("tau", nu), ca.SX.sym("f_env", ne)
        B = ca.DM(model.B)
        if ne:
            gen = model.inverse_dynamics_ext(q, dq, ddq, e)
            acc = model.forward_dynamics_ext(q, dq, u, e)
        else:
            gen = model.inverse_dynamics(q, dq, ddq)
            acc = model.forward_dynamics(q, dq, u)
        # common subexpressions once (the model's terms repeat sin/cos products): ~25 % fewer
        # instructions in every evaluation and derivative
        cse = getattr(ca, "cse", lambda e: e)
        gen, acc = cse(gen), cse(acc)
        # implicit: M q̈ + C q̇ + g + ∂F/∂q̇ − Jᵀ f_env − B τ = 0 (no M⁻¹)
        self.res_fn = ca.Function("dynamics_residual", [q, dq, ddq, u, e],
                                  [gen - ca.mtimes(B, u)], ["q", "dq", "ddq", "tau", "f_env"],
                                  ["r"])
        # explicit: q̈ = M⁻¹(B τ + Jᵀ f_env − C q̇ − g − ∂F/∂q̇)
        self.fd_fn = ca.Function("dynamics_explicit", [q, dq, u, e], [acc],
                                 ["q", "dq", "tau", "f_env"], ["ddq"])
        self._fd_num = model.forward_dynamics_ext if ne else model.forward_dynamics

    def residual(self, q, dq, ddq, u, e):
        return self.res_fn(q, dq, ddq, u, e)

    def acceleration(self, q, dq, u, e):
        return self.fd_fn(q, dq, u, e)

    def acceleration_num(self, q, dq, u, e) -> np.ndarray:
        """Numeric q̈ for (n,) or (n, K) inputs. From the second call with many columns on,
        through the forward dynamics' numpy translation (:mod:`workbench.compute.
        numpy_source`: the same instructions on whole rows, several times faster than the SX
        VM's column by column; the explicit plan's q̈ at its points took 0.3 ms of each
        two-link ``plan()``'s 1.9 ms of verification through CasADi)."""
        args = (q, dq, u, e) if self.ne else (q, dq, u)
        fn = self._fd_num
        if np.ndim(q) == 2 and isinstance(fn, ca.Function):
            self._uses = getattr(self, "_uses", 0) + 1
            if self._uses >= 2:
                if getattr(self, "_fd_vec", None) is None:
                    from ..compute.numpy_source import vectorize
                    self._fd_vec = vectorize(fn)
                out = self._fd_vec(*args)
                return np.asarray(out[0] if isinstance(out, (list, tuple)) else out, float)
        out = np.array(fn(*args))
        return out.reshape(-1) if np.ndim(q) == 1 else out


# ---------------------------------------------------------------------------------------
class OCP:
    """Task, limits and model of one problem (no method in here)."""

    def __init__(self, problem, model):
        self.problem = problem
        self.model = model
        self.task = task = problem.task
        self.limits = model.limits
        self.nq, self.nu = model.nq, model.nu
        self.ne = model.tip_dim if model.has_tip else 0
        self.free_time = task.free_time
        d = task.duration
        if self.free_time:
            self.T_bounds = (float(d.min), float(d.max))
            self.T_guess = float(d.guess)
        else:
            self.T_bounds = (float(d), float(d))
            self.T_guess = float(d)
        self.objective = task.objective
        self.dyn = Dynamics.of(model)
        # what the task keeps clear; the links' pairs and rows (None: the tool point only)
        self.collision = problem.collision() if hasattr(problem, "collision") else None
        self.plan_collision = None
        if self.collision is not None and self.collision.links is not None:
            from .clearance import PlanCollision

            pc = PlanCollision(self.collision, self)
            self.plan_collision = pc if pc.pairs else None
        if self.free_time:
            timed = []
            if task.waypoints:
                timed.append("task.waypoints")
            if task.contact is not None and task.contact.press is not None:
                timed.append("task.contact.press")
            if task.ee_load is not None and task.ee_load.t is not None:
                timed.append("task.ee_load.t")
            if timed:
                raise ConfigError("given times need a fixed final time (duration: <seconds>), "
                                  "the duration here is free", timed[0])

    # -- timing ----------------------------------------------------------------------------
    def events(self) -> list[float]:
        """Times that must be knots: waypoints, the press window's start and end."""
        ev = [float(w.t) for w in self.task.waypoints]
        c = self.task.contact
        if c is not None and c.press is not None:
            ev += [float(c.press.start), float(c.press.end)]
        return ev

    def initial_mesh(self, N: int) -> np.ndarray:
        """(N+1,) knot fractions s_k in [0, 1]: uniform between the event times, each
        segment given intervals in proportion to its length."""
        T = self.T_guess
        cuts = sorted({e / T for e in self.events() if EVENT_TOL < e < T - EVENT_TOL})
        bps = np.array([0.0] + cuts + [1.0])
        L = np.diff(bps)
        n = np.maximum(1, np.round(N * L).astype(int))
        while n.sum() > N and (n > 1).any():
            i = np.argmin(np.where(n > 1, L / n, np.inf))
            n[i] -= 1
        while n.sum() < N:
            n[np.argmax(L / n)] += 1
        s = np.concatenate([np.linspace(bps[i], bps[i + 1], n[i] + 1)[:-1] for i in range(len(L))]
                           + [[1.0]])
        return s

    def f_env(self, t: np.ndarray) -> np.ndarray:
        """(ne, K) force the world applies to the tool: −ee_load, + force·n in the window."""
        t = np.atleast_1d(np.asarray(t, float))
        E = np.zeros((self.ne, t.size))
        if not self.ne:
            return E
        if self.task.ee_load is not None:
            E -= self.task.ee_load.force_at(t).reshape(self.ne, -1)
        E += self.press_force(t)
        return E

    def in_window(self, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, float))
        c = self.task.contact
        if c is None or c.press is None:
            return np.zeros(t.size, bool)
        return (t >= c.press.start - EVENT_TOL) & (t <= c.press.end + EVENT_TOL)

    def press_force(self, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, float))
        c = self.task.contact
        E = np.zeros((self.ne, t.size))
        if c is not None and c.press is not None:
            n = np.asarray(c.surface.normal, float)[:, None]
            E += c.press.force * n * self.in_window(t)[None, :]
        return E
