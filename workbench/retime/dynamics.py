"""The model's dynamics along a path, as Functions evaluated at many points in one call.

On a path q = p(s) the inverse dynamics split into the coefficients of s̈, ṡ², 1 and ṡ
(:func:`path_dynamics_function`, the torque rows of :mod:`.constraints`); the retimed motion
is sampled through the inverse dynamics (:func:`eval_tau_gen`) or, for a path of polynomial
pieces, from its coefficients straight to the torques (:func:`eval_piecewise_motion`).
Every Function is built once per model and kept with it (a model's ``with_limits`` copies
share them: none depends on the limits), together with its vectorised twin
(:func:`fast_rows`); nothing here loops over points in Python.
"""
from __future__ import annotations

import warnings
from functools import cached_property

import casadi as ca
import numpy as np

from ..compute import codegen
from ..compute.numpy_source import vectorize
from ..errors import ConfigError
from ..models.model import Model


def fast_rows(fn: ca.Function):
    """``fn`` over many columns at once: compiled C (:func:`workbench.compute.codegen.batched`)
    for a large graph (a 7-joint arm's inverse dynamics), else the numpy rows of
    :mod:`workbench.compute.numpy_source` (no compiler needed, a few times slower than C for
    that graph); same numbers."""
    if codegen.worth_compiling(fn):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)   # slower, not wrong
            g = codegen.batched(fn)
        if g is not None:
            return g
    return vectorize(fn)


class _PathFunctions:
    """The retime stage's Functions of one model, each built on first use."""

    def __init__(self, model: Model):
        self.model = model

    @cached_property
    def path_dynamics(self) -> ca.Function:
        model = self.model
        nq = model.nq
        p, dp, ddp = (ca.SX.sym(n, nq) for n in ("p", "dp", "ddp"))
        f = ca.SX.sym("f", model.tip_dim)
        z = ca.SX.zeros(nq)
        ID = model.inverse_dynamics
        g0 = ID(p, z, z)
        D = model.damping(dp)
        a = ID(p, z, dp) - g0
        b = ID(p, dp, ddp) - g0 - D
        c = g0 - ca.mtimes(model.J(p).T, f) if model.has_tip else g0
        return ca.Function("path_dynamics", [p, dp, ddp, f], [a, b, c, D],
                           ["p", "dp", "ddp", "f"], ["a", "b", "c", "d"], {"cse": True})

    @cached_property
    def path_dynamics_rows(self):
        return fast_rows(self.path_dynamics)

    @cached_property
    def tau_gen(self) -> ca.Function:
        model = self.model
        q, dq, ddq = (ca.SX.sym(n, model.nq) for n in ("q", "dq", "ddq"))
        f = ca.SX.sym("f", model.tip_dim)
        tau = (model.inverse_dynamics_ext(q, dq, ddq, f) if model.has_tip
               else model.inverse_dynamics(q, dq, ddq))
        return ca.Function("tau_gen", [q, dq, ddq, f], [tau], ["q", "dq", "ddq", "f"], ["tau"],
                           {"cse": True})

    @cached_property
    def tau_gen_rows(self):
        return fast_rows(self.tau_gen)

    @cached_property
    def inverse_dynamics_rows(self):
        """The model's own inverse dynamics (no tool force: the cheaper graph)."""
        return fast_rows(self.model.inverse_dynamics)

    @cached_property
    def piecewise_motion(self) -> ca.Function:
        model = self.model
        nq = model.nq
        c = ca.SX.sym("c", 11 * nq)
        d, v, a = ca.SX.sym("d"), ca.SX.sym("sd"), ca.SX.sym("sdd")
        blk = [c[k * nq:(k + 1) * nq] for k in range(11)]
        p = ((blk[0] * d + blk[1]) * d + blk[2]) * d + blk[3]
        dp = ((blk[4] * d + blk[5]) * d + blk[6]) * d + blk[7]
        ddp = (blk[8] * d + blk[9]) * d + blk[10]
        dq, ddq = dp * v, dp * a + ddp * v * v
        return ca.Function("piecewise_motion", [c, d, v, a],
                           [p, dq, ddq, model.inverse_dynamics(p, dq, ddq)],
                           ["c", "d", "sd", "sdd"], ["q", "dq", "ddq", "tau"], {"cse": True})

    @cached_property
    def piecewise_motion_rows(self):
        return fast_rows(self.piecewise_motion)

    @cached_property
    def damping_kind(self) -> str:
        model = self.model
        D = model.damping_expr
        if D.is_zero() or ca.simplify(ca.norm_1(D)).is_zero():
            return "none"
        if ca.depends_on(ca.jacobian(D, model.dq), model.dq) or ca.depends_on(D, model.q):
            return "nonlinear"
        return "linear"

    @cached_property
    def actuation_inverse(self) -> np.ndarray | None:
        model = self.model
        B = np.asarray(model.B, float)
        if B.shape[0] == B.shape[1] and np.array_equal(B, np.eye(B.shape[0])):
            return None
        if B.shape[0] != B.shape[1]:     # raised again at every call: nothing is cached
            raise ConfigError(f"retime with torque limits needs a fully actuated model; "
                              f"'{model.name}' has nu = {model.nu} < nq = {model.nq} (along a "
                              "fixed path the unactuated rows would be equality constraints)",
                              "retime.constraints")
        if np.linalg.matrix_rank(B) < B.shape[0]:
            raise ConfigError(f"model '{model.name}': actuation matrix B is singular",
                              "retime.constraints")
        return np.linalg.inv(B)


def _functions(model: Model) -> _PathFunctions:
    """The model's :class:`_PathFunctions`, kept on the model itself."""
    fns = getattr(model, "_retime_functions", None)
    if fns is None:
        fns = model._retime_functions = _PathFunctions(model)
    return fns


# ---------------------------------------------------------------------------------------
def path_dynamics_function(model: Model) -> ca.Function:
    """``path_dynamics(p, dp, ddp, f) -> (a, b, c, d)``, the torque-row coefficients (nq each).

    a = ID(p, 0, p') − ID(p, 0, 0) = M p'
    b = ID(p, p', p'') − ID(p, 0, 0) − D(p') = M p'' + C(p, p') p'
    c = ID(p, 0, 0) − Jᵀ f = g − Jᵀ f
    d = D(p')                              (damping, the coefficient of ṡ)

    Built once per model (kept with the model's Functions) with common subexpressions
    shared; evaluated on an (nq, n) block it maps over the n columns.
    """
    return _functions(model).path_dynamics


def eval_path_dynamics(model: Model, p, dp, ddp, f):
    """(a, b, c, d), each (nq, n), at n path points in one vectorised call."""
    return _functions(model).path_dynamics_rows(p, dp, ddp, f)


def actuator_dynamics_function(model: Model) -> ca.Function:
    """``tau_gen(q, dq, ddq, f) -> tau``: the generalized force M q̈ + C q̇ + g + D q̇ − Jᵀ f
    (the inverse dynamics; ``inverse_dynamics_ext`` when the model has a tool)."""
    return _functions(model).tau_gen


def eval_tau_gen(model: Model, q, dq, ddq, f=None) -> np.ndarray:
    """(nq, n) generalized force M q̈ + C q̇ + g + D q̇ − Jᵀ f at n samples, one call
    (f None: no tool force, and the cheaper graph without the Jacobian)."""
    fns = _functions(model)
    if f is None:
        return fns.inverse_dynamics_rows(q, dq, ddq)[0]
    return fns.tau_gen_rows(q, dq, ddq, f)[0]


def piecewise_motion_function(model: Model) -> ca.Function:
    """``piecewise_motion(c, d, sd, sdd) -> (q, dq, ddq, tau)`` at a sample of a path made
    of polynomial pieces: c = [p: c3 c2 c1 c0 | p': c3 c2 c1 c0 | p'': c2 c1 c0] (nq rows
    each, in d = s − knot), q = p, q̇ = p' ṡ, q̈ = p' s̈ + p'' ṡ², τ = ID(q, q̇, q̈) (no tool
    force).  A spline through waypoints and a planned path (trapezoidal, Hermite-Simpson,
    whose p' and p'' are the plan's own q̇ and q̈ interpolants) both come in this form, so
    their samples cost one compiled pass from coefficients to torques."""
    return _functions(model).piecewise_motion


def eval_piecewise_motion(model: Model, table, piece, d, sd, sdd):
    """q, q̇, q̈, τ (each (nq, n)) at n samples of a piecewise-polynomial path (see
    :func:`piecewise_motion_function`): ``table`` (11 nq, pieces) of coefficients, ``piece``
    (n,) the column of each sample; one vectorised call (compiled: the columns are picked in
    C)."""
    fn = _functions(model).piecewise_motion_rows
    coef = (codegen.Picked(table, piece) if getattr(fn, "compiled", False)
            else np.asarray(table)[:, piece])
    return fn(coef, d[None, :], sd[None, :], sdd[None, :])


def damping_kind(model: Model) -> str:
    """'none', 'linear' or 'nonlinear' for the model's ∂F/∂q̇."""
    return _functions(model).damping_kind


def actuation_inverse(model: Model) -> np.ndarray | None:
    """B⁻¹ (nu, nq) for a square invertible B; None when B = I."""
    return _functions(model).actuation_inverse
