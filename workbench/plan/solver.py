"""The solver object of one transcribed problem, :class:`PlanSolver`: the NLP built once with
its solver (see :mod:`.solvers`), solved from any guess, each solve turned into a
:class:`~.result.Plan` with its error estimates (:mod:`.diagnostics`). :func:`.solve.plan`
drives it (starts, refinement, the limits between knots)."""
from __future__ import annotations

import math
import re
import time

import numpy as np

from ..compute import codegen
from ..errors import ConfigError
from ..plain import to_plain
from ..trajectory import Trajectory
from .diagnostics import (VERIFY_GRIDS, bound_violations, interval_errors, max_defect,
                          worst_violations)
from .guess import guess_from, linear_guess
from .interpolant import DenseInterpolant, _WithForce
from .nlp import TranscribedNLP
from .ocp import OCP
from ..problem.plan_options import check_plan_options
from .result import Plan
from .solvers import SOLVERS, Progress, SigintWatch, _ipopt
from .stagewise import StageSolver
from .transcriptions import Transcription


class PlanSolver:
    """A transcribed problem with its solver, built once; :meth:`solve` may be called often
    (the benchmark does), each time from the guess given. (``Built`` is its former name.)"""

    def __init__(self, ocp: OCP, scheme: Transcription, mesh: np.ndarray, spec, progress=None,
                 dense_rows=(), budget: bool = False):
        t0 = time.perf_counter()
        self.ocp, self.scheme, self.spec = ocp, scheme, spec
        try:                                 # checked at load too; here for the Python API
            options = dict(check_plan_options(spec.options, spec.solver))
        except ValueError as exc:
            raise ConfigError(str(exc), "plan.options") from None
        # compile: auto (large per-point Functions to C, cached) | true | false; an
        # explicit expand: true asks for one SX graph, which cannot call compiled code
        comp = options.get("compile", "auto")
        if options.get("expand") is True:
            comp = False
        if spec.solver not in SOLVERS:
            raise ConfigError(f"unknown solver {spec.solver!r}; known: {sorted(SOLVERS)}",
                              "plan.solver")
        make = SOLVERS[spec.solver]
        stagewise = bool(getattr(make, "stagewise", False))
        implicit = spec.dynamics == "implicit"
        assemble = make is _ipopt and not ({"jac_g", "hess_lag"} & set(options))
        # the links' clearance rows (.clearance) are local blocks: their derivatives are
        # built for one sample and placed (.derivatives.local_derivatives); expanding them
        # into the NLP's one SX graph took 20 s to minutes to build for an arm, and through
        # the MX graph their Hessian cost a sweep of the whole graph per colour
        collision = getattr(ocp, "plan_collision", None) is not None
        if collision:
            if stagewise:
                raise ConfigError(f"{spec.solver} does not take the links' clearance rows yet "
                                  "(a path block of every point is not in its stage layout); "
                                  "use plan.solver: ipopt with obstacles or model.collision",
                                  "plan.solver")
        eps = float(options.get("energy_eps", 0.1))
        self.nlp = nlp = TranscribedNLP(ocp, scheme, mesh, implicit=implicit, compile=comp,
                                        stagewise=stagewise, assemble=assemble, energy_eps=eps,
                                        dense_rows=dense_rows)
        derivs = nlp.assembled_derivatives() if nlp.assemble else None
        if nlp.assemble and derivs is None and (
                ocp.dyn.res_fn.name() in nlp.compiled
                or (nlp.points_assembled and nlp.compiling
                    and codegen.worth_compiling(ocp.dyn.fd_fn))):
            # the blocks could not be built: CasADi's own derivatives need the compiled
            # residual's (or forward dynamics') derivatives after all
            self.nlp = nlp = TranscribedNLP(ocp, scheme, mesh, implicit=implicit, compile=comp,
                                            stagewise=stagewise, energy_eps=eps,
                                            dense_rows=dense_rows)
        if (nlp.compiled or collision) and "expand" not in options:
            options["expand"] = False
        self._cb = None
        sl = nlp.stage
        # budget: a callback that can stop a solve after a number of iterations
        # (:meth:`solve`'s ``max_iter``; the later starts of plan.starts)
        if progress is not None or budget:
            if sl is not None:
                self._cb = Progress(progress, sl.n, sl.n_g, sl.lbg, sl.ubg)
            else:
                self._cb = Progress(progress, nlp.w.shape[0], nlp.g.shape[0], nlp.lbg, nlp.ubg)
        try:
            if sl is not None:
                self.solver = StageSolver(make(sl.nlp(), options, self._cb,
                                               structure=sl.structure()), sl,
                                          f"{spec.solver} with {scheme.describe()}")
            else:
                options.update(derivs or {})
                self.solver = make(nlp.nlp(), options, self._cb)
        except RuntimeError as exc:
            raise ConfigError(f"the solver rejected its options: {exc}", "plan.options") from None
        self.build_s = time.perf_counter() - t0

    @property
    def tr(self) -> TranscribedNLP:
        """The former name of :attr:`nlp`."""
        return self.nlp

    # -- guesses ----------------------------------------------------------------------------
    def linear_guess(self) -> tuple[dict, float]:
        """See :func:`.guess.linear_guess`."""
        return linear_guess(self.nlp)

    def guess_from(self, guess) -> tuple[dict, float]:
        """See :func:`.guess.guess_from`."""
        return guess_from(self.nlp, guess)

    # -- solve ------------------------------------------------------------------------------
    def solve(self, guess=None, lam=None, max_iter: int | None = None) -> Plan:
        """A Plan from ``guess`` (None: the linear guess). ``max_iter``: stop after that many
        iterations (a solver built with ``budget``), status ``Iteration_Budget_Exceeded``."""
        nlp = self.nlp
        if guess is None:
            pts, T0 = linear_guess(nlp)
        else:
            pts, T0 = guess_from(nlp, guess)
        x0 = nlp.pack(pts, T=T0)
        x0 = np.clip(x0, nlp.lbx, nlp.ubx) if not nlp.bad_bounds else x0
        if self._cb is not None:
            self._cb.k, self._cb.exc = 0, None
            self._cb.limit = None if max_iter is None else int(max_iter)
        if nlp.bad_bounds:
            return self._bad_bounds_plan(x0)
        args = dict(x0=x0, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
        if lam is not None:
            args.update(lam)
        t0 = time.perf_counter()
        error = None
        with SigintWatch() as sigint:
            try:
                sol = self.solver(**args)
            except RuntimeError as exc:      # the solver threw instead of returning a status
                error, sol = str(exc), None
                bad = re.search(r"option not supported: (\S+)", error)
                if bad:                      # fatrop reads its options only when it runs
                    raise ConfigError(f"{self.spec.solver} has no option {bad.group(1)!r} "
                                      "(see its documentation for the options it takes)",
                                      "plan.options") from None
        solve_s = time.perf_counter() - t0
        if self._cb is not None and self._cb.exc is not None:
            exc, self._cb.exc = self._cb.exc, None
            raise exc
        if sigint.hit:
            raise KeyboardInterrupt
        try:
            stats = self.solver.stats()
        except RuntimeError as exc:
            # sqpmethod's stats() throws when its return status is unset (it stopped on a
            # failed QP): a failed solve, reported as such
            stats = {"success": False, "return_status": "Solver_Error"}
            error = error or f"the solver's statistics could not be read: {exc}"
        if sol is None:
            status = stats.get("return_status", "Solver_Error") or "Solver_Error"
            w = x0
            f = math.nan
        else:
            w = np.array(sol["x"]).reshape(-1)
            f = float(sol["f"])
            status = str(stats.get("return_status", "Solve_Succeeded" if stats.get("success") else "Failed"))
        success = bool(stats.get("success", False)) and sol is not None
        if not np.all(np.isfinite(w)) or not math.isfinite(f):
            success = False
            if "Invalid_Number" not in status:
                status = "Invalid_Number_Detected"
        iters = int(stats.get("iter_count", -1))
        if (max_iter is not None and self._cb is not None and not success
                and self._cb.k >= int(max_iter)):
            status = "Iteration_Budget_Exceeded"
        self.last_w = w                      # the decision vector (multi-start workers send it)
        # the solver's own g at its answer (the plain layout's rows) saves evaluating it again
        g = None
        if sol is not None and nlp.stage is None and "g" in sol:
            g = np.array(sol["g"]).reshape(-1)
            if g.size != nlp.g.shape[0] or not np.all(np.isfinite(g)):
                g = None
        plan = self._make_plan(w, f, status, success, iters, solve_s, stats, error, g=g)
        return plan

    def from_solution(self, w, f, status, success, iters, solve_s) -> Plan:
        """The Plan of a decision vector solved elsewhere (another process) on this NLP."""
        stats = {"return_status": status, "success": success, "iter_count": iters}
        return self._make_plan(np.asarray(w, float), float(f), status, bool(success),
                               int(iters), float(solve_s), stats, None)

    def _bad_bounds_plan(self, x0) -> Plan:
        nlp = self.nlp
        names = []
        for i, j in nlp.bad_bounds[:5]:
            for k, sl in nlp.layout.rows.items():
                if sl.start <= i < sl.stop:
                    names.append(f"{k}[{i - sl.start}] bounds cross at "
                                 f"t={nlp.point_times(self.ocp.T_guess)[j]:.4g} s (lower > upper)")
        p = self._make_plan(x0, math.nan, "Invalid_Bounds", False, 0, 0.0, {}, None)
        p.violations = names + p.violations
        return p

    def _constraint_values(self, w) -> np.ndarray:
        """g(w): through the solver's own constraint Function where it has one (built with
        the solver, an SX graph when expanded), else the NLP's (built on first use)."""
        get = getattr(self.solver, "get_function", None)
        if get is not None and self.nlp.stage is None:
            try:
                fn = get("nlp_g")
            except RuntimeError:
                fn = None
            if fn is not None and fn.n_in() == 2 and fn.nnz_in(0) == w.size:
                return np.array(fn(w, np.zeros(fn.nnz_in(1)))).reshape(-1)
        return np.array(self.nlp.g_function()(w)).reshape(-1)

    def _make_plan(self, w, f, status, success, iters, solve_s, stats, error,
                   g: np.ndarray | None = None) -> Plan:
        """The Plan of decision vector ``w``; ``g`` the constraint values at ``w`` where the
        solver gave them (else evaluated here)."""
        nlp, ocp, sch = self.nlp, self.ocp, self.scheme
        pts, Z, T = nlp.unpack(w)
        tk = nlp.knot_times(T)
        tp = nlp.point_times(T)
        E = nlp.E
        pts_all = dict(pts)
        if ocp.ne:
            pts_all["f_env"] = E
        dense = DenseInterpolant(sch, tk, pts, ocp.dyn.acceleration_num, E)
        ki = nlp.knot_index
        extra = {}
        if ocp.ne:
            extra["f_env"] = E[:, ki]
        meta = {"source": "plan", "method": sch.name, "status": status,
                "dynamics": "implicit" if nlp.implicit else "explicit"}
        traj = Trajectory(tk, pts["q"][:, ki], pts["dq"][:, ki], ddq=pts["ddq"][:, ki],
                          tau=pts["tau"][:, ki], extra=extra, meta=meta)
        # the dense callable also gives f_env (piecewise as planned)
        traj.dense = _WithForce(dense, ocp) if ocp.ne else dense
        # error estimates
        if g is None:
            g = self._constraint_values(w) if nlp.g.shape[0] else np.zeros(0)
        # the grids the checks below (and hold_bounds' screen) sample, in one evaluation
        dense.prefetch(VERIFY_GRIDS)
        try:
            eta, res_pt = interval_errors(dense, tk, ocp, sch)
        except Exception:                      # NaN trajectories from a failed solve
            eta, res_pt = np.full(nlp.N, np.nan), math.nan
        bviol, bnames = bound_violations(dense, tk, ocp)
        violations: list[str] = []
        if not success:
            violations = worst_violations(nlp, w, g, T)
            if error:
                violations.append(f"solver error: {error.splitlines()[0][:200]}")
        st = to_plain({k: v for k, v in stats.items() if k not in ("iterations",)})
        st["n_variables"] = int(nlp.w.shape[0])
        st["n_constraints"] = int(nlp.g.shape[0])
        st["dropped_constraints"] = list(nlp.dropped)
        st["compiled"] = list(nlp.compiled)
        st["max_point_residual"] = float(res_pt) if math.isfinite(res_pt) else None
        st["worst_bound"] = bnames[:3]
        return Plan(status=status, success=success, objective=f, iterations=iters,
                    build_s=self.build_s, solve_s=solve_s, trajectory=traj, T=T,
                    max_defect=max_defect(nlp, g),
                    max_residual=float(np.nanmax(eta)) if np.any(np.isfinite(eta)) else math.nan,
                    max_bound_violation=bviol, violations=violations, stats=st, mesh=tk,
                    method=sch.name, interval_errors=eta, points=pts_all, point_times=tp,
                    scheme={"degree": sch.degree, "substeps": sch.substeps,
                            "dynamics": "implicit" if nlp.implicit else "explicit",
                            "solver": self.spec.solver})
