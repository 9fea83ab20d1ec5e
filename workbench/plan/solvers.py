"""The solvers a plan may use (a registry, :data:`SOLVERS`), and what runs beside them.

Each adapter ``make(nlp, options, callback)`` returns an nlpsol Function; its defaults come
from :mod:`workbench.compute.defaults` (``plan.ipopt``, ``plan.fatrop``, ``plan.sqp`` and
``plan.nlpsol``), which a problem file's ``plan.options`` override (prefix-free keys to the
solver, nlpsol's own keys to nlpsol). An adapter with ``stagewise = True`` is handed the
stage-wise NLP (:mod:`.stagewise`). :class:`Progress` reports each iteration,
:class:`SigintWatch` notes a Ctrl-C that CasADi would swallow.
"""
from __future__ import annotations

import signal
import threading
from typing import Callable

import casadi as ca
import numpy as np

from ..choices import PLAN_SOLVERS, check_registry
from ..compute.defaults import defaults
from ..errors import ConfigError

NLPSOL_KEYS = {"expand", "jit", "jit_options", "compiler", "jit_cleanup", "jit_temp_suffix",
               "print_time", "record_time", "iteration_callback", "iteration_callback_step",
               "bound_consistency", "calc_lam_x", "calc_lam_p", "calc_f", "calc_g",
               "warn_initial_bounds", "eval_errors_fatal", "verbose_init", "error_on_fail",
               "detect_simple_bounds", "common_options", "specific_options", "show_eval_warnings",
               "jac_g", "hess_lag", "grad_f"}
WORKBENCH_KEYS = {"energy_eps", "compile"}


def _split_options(options: dict, prefix: str) -> tuple[dict, dict]:
    top, sub = {}, {}
    for k, v in (options or {}).items():
        if k in WORKBENCH_KEYS:
            continue
        if k in NLPSOL_KEYS:
            top[k] = v
        elif k.startswith(prefix + "."):
            sub[k[len(prefix) + 1:]] = v
        else:
            sub[k] = v
    return top, sub


def _ipopt(nlp, options, callback):
    """Ipopt with the exact Hessian and MUMPS."""
    top, sub = _split_options(options, "ipopt")
    # MUMPS (reasons in workbench.compute.defaults, each setting one option away): no
    # permuting / scaling passes (ICNTL 6, 8: ~10 % of a collocation solve, no iteration
    # count changed); pivot order AMF (ICNTL 7 = 2), where the automatic choice takes METIS
    # on the larger KKT systems, whose ordering and fill cost more than they save; a 100 %
    # workspace margin instead of 1000 %, since the larger one is allocated and touched at
    # every factorization (Ipopt enlarges it itself should MUMPS run short)
    ipopt = defaults("plan.ipopt")
    ipopt.update(sub)
    opts = {**defaults("plan.nlpsol"), "ipopt": ipopt}
    opts.update(top)
    if "hess_lag" in top and "expand" not in top:
        # assembled derivatives (.derivatives: MX calls of mapped SX Functions, with the
        # gradient of f): nlpsol's own expansion of the NLP cost 0.45 s of the 0.55 s build
        # at N = 200 (two links, explicit), for no faster solve
        opts["expand"] = False
    if callback is not None:
        opts["iteration_callback"] = callback
    return ca.nlpsol("plan", "ipopt", nlp, opts)


def _fatrop(nlp, options, callback, structure=None):
    """Fatrop on the stage-wise NLP (:class:`~.stagewise.StageLayout`): its structure given as
    ``structure_detection: manual`` (N, nx, nu, ng), so that Fatrop's Riccati recursion
    runs over the N stages. ``structure_detection: none`` (one dense stage) only when asked."""
    top, sub = _split_options(options, "fatrop")
    fat = defaults("plan.fatrop")
    fat.update(sub)
    mode = fat.pop("structure_detection", "manual")
    opts = {**defaults("plan.nlpsol"), "structure_detection": mode, "fatrop": fat}
    for k in ("nx", "nu", "ng", "N"):
        if k in fat:
            raise ConfigError(f"fatrop's {k} comes from the transcription's stage layout; "
                              "leave it out", "plan.options")
    for k in ("debug", "convexify_strategy", "convexify_margin"):
        if k in fat:
            opts[k] = fat.pop(k)
    if mode == "manual":
        if structure is None:
            raise ConfigError("fatrop needs the stage-wise layout of the NLP", "plan.solver")
        opts.update(structure)
    opts.update(top)
    if callback is not None:
        opts["iteration_callback"] = callback
    return ca.nlpsol("plan", "fatrop", nlp, opts)


_fatrop.stagewise = True


def fatrop_status(st: dict) -> str:
    """A readable status for fatrop (its own is a number; 0 = converged)."""
    if st.get("success"):
        return "Solve_Succeeded"
    uni = str(st.get("unified_return_status", ""))
    flag = st.get("fatrop", {}).get("return_flag", st.get("return_status"))
    if "LIMITED" in uni or "MAX" in uni.upper():
        return "Maximum_Iterations_Exceeded"
    return f"Fatrop_Failed (return flag {flag})"


def _sqp(nlp, options, callback):
    """sqpmethod with the exact Hessian, convexified block by block (``eigen-clip``: the
    Lagrangian's Hessian here is block diagonal, one block per point, so clipping each
    block's negative eigenvalues keeps the QP convex at little cost) and CasADi's sparse
    active-set QP solver ``qrqp`` (qpOASES' dense-matrix path is slow on these sparse QPs,
    ``regularize`` shifted the whole Hessian until the steps vanished). The
    convergence is only linear where the clipping is active (near a solution whose
    Lagrangian Hessian is indefinite off the constraints' null space): hundreds of
    iterations on the swing-ups from the linear guess; warm-started from a solution it is
    quick. ``qpsol: qpoases`` / ``osqp`` and any sqpmethod option stay one option away."""
    top, sub = _split_options(options, "sqpmethod")
    sqp = defaults("plan.sqp")
    qpsol = sub.pop("qpsol", sqp.pop("qpsol"))
    qopts = sub.pop("qpsol_options", None)
    if qopts is None:
        qopts = ({"printLevel": "none", "sparse": True, "error_on_fail": False}
                 if qpsol == "qpoases" else
                 {"osqp": {"verbose": False, "eps_abs": 1e-9, "eps_rel": 1e-9,
                           "max_iter": 20000, "polish": True}, "error_on_fail": False}
                 if qpsol == "osqp" else
                 {"print_iter": False, "print_header": False, "print_info": False,
                  "error_on_fail": False}
                 if qpsol == "qrqp" else {})
    # quiet, and a failed solve returns a status instead of throwing
    opts = {**defaults("plan.nlpsol"), "qpsol": qpsol, "qpsol_options": qopts,
            "print_header": False, "print_iteration": False, "print_status": False,
            **sqp, "error_on_fail": False}
    if "tol" in sub:
        t = sub.pop("tol")
        opts["tol_pr"] = opts["tol_du"] = t
    opts.update(sub)
    opts.update(top)
    if callback is not None:
        opts["iteration_callback"] = callback
    return ca.nlpsol("plan", "sqpmethod", nlp, opts)


SOLVERS: dict[str, Callable] = {"ipopt": _ipopt, "fatrop": _fatrop, "sqp": _sqp}
check_registry("plan.solver", SOLVERS, PLAN_SOLVERS)


class Progress(ca.Callback):
    """Calls ``progress(iteration, objective, inf_pr)`` once per solver iteration (``fn``
    None: nothing); stops the solver after ``limit`` iterations when that is set."""

    def __init__(self, fn, nx, ng, lbg, ubg):
        ca.Callback.__init__(self)
        self.fn, self.nx, self.ng, self.lbg, self.ubg = fn, nx, ng, lbg, ubg
        self.k = 0
        self.limit: int | None = None
        self.exc: BaseException | None = None
        self.construct("plan_progress", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        n = ca.nlpsol_out(i)
        if n in ("f",):
            return ca.Sparsity.dense(1)
        if n in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if n in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        # an exception (KeyboardInterrupt included) raised here would be swallowed by
        # CasADi: remember it, ask the solver to stop (a nonzero return), and let
        # PlanSolver.solve raise it once the solver has returned
        if self.exc is not None:
            return [1]
        if self.limit is not None and self.k >= self.limit:
            return [1]
        if self.fn is None:
            self.k += 1
            return [0]
        try:
            g = np.array(arg[ca.nlpsol_out().index("g")]).reshape(-1)
            f = float(arg[ca.nlpsol_out().index("f")])
            inf = float(np.max(np.maximum(self.lbg - g, g - self.ubg), initial=0.0))
            self.fn(self.k, f, inf)
        except BaseException as exc:          # noqa: BLE001 - re-raised by PlanSolver.solve
            self.exc = exc
            return [1]
        self.k += 1
        return [0]


class SigintWatch:
    """Ctrl-C during a solve: CasADi turns it into a stopped solve
    (``NonIpopt_Exception_Thrown``) and swallows the KeyboardInterrupt; this notes that it
    came so that :meth:`PlanSolver.solve` raises it after the solver has returned. Only in the
    main thread (where Python delivers signals), and only while the default handler is in
    place (a caller's own handler is left alone)."""

    def __enter__(self):
        self.hit, self._old = False, None
        if threading.current_thread() is threading.main_thread() and \
                signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            self._old = signal.signal(signal.SIGINT, self._handler)
        return self

    def _handler(self, signum, frame):
        self.hit = True
        raise KeyboardInterrupt

    def __exit__(self, *exc):
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
        return False
