"""Solve a transcribed OCP with CasADi's nlpsol and return a :class:`Plan` (a value).

    plan(problem)  ->  Plan(status, objective, iterations, build_s, solve_s, trajectory,
                            max_defect, max_residual, max_bound_violation, violations, ...)

Solvers are a registry (:data:`SOLVERS`): ``ipopt`` (exact Hessian, MUMPS), ``fatrop``
(on the stage-wise layout of :class:`~.ocp.StageLayout`, its Riccati recursion over the
stages), ``sqp`` (sqpmethod, exact Hessian convexified per block, qrqp; qpOASES or OSQP). ``plan.options`` go to the solver: prefix-free
keys (``tol``, ``max_iter``, ``linear_solver``) to Ipopt / fatrop / sqpmethod, nlpsol's own
keys (``expand``, ``jit``, ...) to nlpsol, ``energy_eps`` to the OCP, ``compile``
(``auto`` | true | false) to the transcription: ``auto`` compiles the per-point Functions
of a large model (its dynamics, ~1000 SX instructions for a 7-joint arm) to C with their
derivatives, cached by a hash of the code (:mod:`.compiled`), and then builds the NLP
without ``expand``; small models stay one expanded SX graph.

Error estimates after every solve (Betts 2010 §4.7; Kelly 2017 §5):
  max_defect           max |collocation defect| (and |dynamics residual| at the points);
  max_residual         max over intervals k of η_k = max_i ∫_k |ẋ_i(t) − f_i(x(t), τ(t))| dt,
                       x, τ the scheme's own interpolant (the local error estimate);
  max_bound_violation  worst violation of the q, q̇, q̈, τ bounds on a grid 10× the knots.
Mesh refinement splits the intervals whose η_k exceeds ``refine.tol`` and re-solves,
warm-started from the interpolant, until none does (or ``max_passes``).
"""
from __future__ import annotations

import json
import math
import re
import signal
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import casadi as ca
import numpy as np

from ..errors import ConfigError
from ..plain import to_plain
from ..trajectory import Trajectory
from .ocp import OCP, Transcribed
from .options import check_plan_options
from .transcriptions import TRANSCRIPTIONS, Transcription, make_transcription

NLPSOL_KEYS = {"expand", "jit", "jit_options", "compiler", "jit_cleanup", "jit_temp_suffix",
               "print_time", "record_time", "iteration_callback", "iteration_callback_step",
               "bound_consistency", "calc_lam_x", "calc_lam_p", "calc_f", "calc_g",
               "warn_initial_bounds", "eval_errors_fatal", "verbose_init", "error_on_fail",
               "detect_simple_bounds", "common_options", "specific_options", "show_eval_warnings",
               "jac_g", "hess_lag", "grad_f"}
WORKBENCH_KEYS = {"energy_eps", "compile"}
EQ_KINDS = ("defect", "dynamics")


# ---------------------------------------------------------------------------------------
@dataclass
class Plan:
    """The outcome of planning (success or not)."""

    status: str
    success: bool
    objective: float
    iterations: int
    build_s: float
    solve_s: float
    trajectory: Trajectory
    T: float
    max_defect: float = math.nan
    max_residual: float = math.nan
    max_bound_violation: float = math.nan
    violations: list[str] = field(default_factory=list)
    stats: dict = field(default_factory=dict)
    mesh: np.ndarray | None = None            # (N+1,) knot times, s
    method: str = "hermite_simpson"
    refine_passes: int = 0
    interval_errors: np.ndarray | None = None  # (N,) η_k
    points: dict = field(default_factory=dict, repr=False)   # values at every point
    point_times: np.ndarray | None = field(default=None, repr=False)
    scheme: dict = field(default_factory=dict)

    def summary(self) -> str:
        return (f"{self.method}: {self.status} objective={self.objective:.6g} "
                f"iterations={self.iterations} T={self.T:.4g} s build={self.build_s:.3f} s "
                f"solve={self.solve_s:.3f} s defect={self.max_defect:.2e} "
                f"residual={self.max_residual:.2e} bound_violation={self.max_bound_violation:.2e}")

    # -- persistence ------------------------------------------------------------------------
    def save(self, path) -> Path:
        """``.npz``: the knot trajectory, every point's values, the mesh, and JSON meta."""
        path = Path(path)
        tr = self.trajectory
        d = {"t": tr.t, "q": tr.q, "dq": tr.dq, "ddq": tr.ddq, "tau": tr.tau,
             "mesh": self.mesh, "point_times": self.point_times}
        for k, v in tr.extra.items():
            d["extra__" + k] = v
        for k, v in self.points.items():
            d["points__" + k] = v
        if self.interval_errors is not None:
            d["interval_errors"] = self.interval_errors
        meta = {k: getattr(self, k) for k in ("status", "success", "objective", "iterations",
                                             "build_s", "solve_s", "T", "max_defect",
                                             "max_residual", "max_bound_violation",
                                             "violations", "method", "refine_passes", "scheme")}
        meta["stats"] = self.stats
        meta["kind"] = "workbench.plan"
        d["meta_json"] = np.array(json.dumps(to_plain(meta)))
        np.savez_compressed(path, **{k: v for k, v in d.items() if v is not None})
        return path

    @staticmethod
    def load(path) -> "Plan":
        with np.load(Path(path), allow_pickle=False) as z:
            meta = json.loads(str(z["meta_json"]))
            if meta.get("kind") != "workbench.plan":
                raise ConfigError(f"{path}: not a saved Plan")
            arr = {k: z[k] for k in z.files if k != "meta_json"}
        pts = {k[len("points__"):]: v for k, v in arr.items() if k.startswith("points__")}
        extra = {k[len("extra__"):]: v for k, v in arr.items() if k.startswith("extra__")}
        traj = Trajectory(arr["t"], arr["q"], arr["dq"], ddq=arr.get("ddq"), tau=arr.get("tau"),
                          extra=extra, meta={"source": "plan", "method": meta["method"]})
        sch = meta.get("scheme", {})
        if pts and meta["method"] != "multiple_shooting":
            scheme = TRANSCRIPTIONS[meta["method"]](degree=sch.get("degree", 3),
                                                    substeps=sch.get("substeps", 4))
            traj.dense = DenseInterpolant(scheme, arr["mesh"], pts, None,
                                          pts.get("f_env"))
        return Plan(status=meta["status"], success=meta["success"], objective=meta["objective"],
                    iterations=meta["iterations"], build_s=meta["build_s"],
                    solve_s=meta["solve_s"], trajectory=traj, T=meta["T"],
                    max_defect=meta["max_defect"], max_residual=meta["max_residual"],
                    max_bound_violation=meta["max_bound_violation"],
                    violations=meta["violations"], stats=meta.get("stats", {}),
                    mesh=arr.get("mesh"), method=meta["method"],
                    refine_passes=meta["refine_passes"],
                    interval_errors=arr.get("interval_errors"), points=pts,
                    point_times=arr.get("point_times"), scheme=sch)


def _jsonable(d):
    return to_plain(d)


# ---------------------------------------------------------------------------------------
class DenseInterpolant:
    """t -> {q, dq, ddq, tau, f_env}: the scheme's own interpolant between the points."""

    def __init__(self, scheme: Transcription, mesh_t: np.ndarray, pts: dict, dyn_num,
                 E: np.ndarray | None):
        self.scheme, self.tk, self.pts, self.dyn_num = scheme, np.asarray(mesh_t, float), pts, dyn_num
        self.m = scheme.m
        nq = pts["q"].shape[0]
        self.X = np.vstack([pts["q"], pts["dq"]])
        self.F = np.vstack([pts["dq"], pts["ddq"]])
        self.U = pts["tau"]
        self.E = E if E is not None else np.zeros((0, self.X.shape[1]))
        self.nq = nq

    def pieces(self, t):
        """The intervals' polynomials in d = t − t_k as a table (11 nq, N) (rows [q: c3 c2
        c1 c0 | q̇: c3 c2 c1 c0 | q̈: c2 c1 c0], nq each), the interval of each sample (n,) and
        d (n,); None when the scheme's interpolant is not a cubic."""
        tab = self.__dict__.get("_table", False)
        if tab is False:
            tab = None
            N, m, nq = self.tk.size - 1, self.m, self.nq
            cols = np.arange(N)[None, :] * m + np.arange(m + 1)[:, None]       # (m+1, N)
            co = self.scheme.poly_coefficients(np.diff(self.tk), self.X[:, cols], self.F[:, cols])
            if co is not None:
                cx, cxd = co                                   # (4, nx, N), (3, nx, N)
                tab = np.ascontiguousarray(np.concatenate(
                    [cx[:, :nq].reshape(4 * nq, N), cx[:, nq:].reshape(4 * nq, N),
                     cxd[:, nq:].reshape(3 * nq, N)]).T)            # (N, 11 nq)
            self._table = tab
        if tab is None:
            return None
        t = np.clip(np.atleast_1d(np.asarray(t, float)), self.tk[0], self.tk[-1])
        k = np.clip(np.searchsorted(self.tk, t, side="right") - 1, 0, self.tk.size - 2)
        return tab.T, k, t - self.tk[k]

    def interval(self, k: int, s: np.ndarray):
        m = self.m
        sl = slice(k * m, k * m + m + 1)
        h = self.tk[k + 1] - self.tk[k]
        return self.scheme.interpolate(s, h, self.X[:, sl], self.F[:, sl], self.U[:, sl],
                                       self.E[:, sl], self.dyn_num)

    def __call__(self, t) -> dict:
        t = np.clip(np.atleast_1d(np.asarray(t, float)), self.tk[0], self.tk[-1])
        N = self.tk.size - 1
        k = np.clip(np.searchsorted(self.tk, t, side="right") - 1, 0, N - 1)
        nq, nu = self.nq, self.U.shape[0]
        if self.scheme.vectorized_interpolant:
            # every sample at once: its interval's point values gathered, one formula
            h = self.tk[k + 1] - self.tk[k]
            cols = k[None, :] * self.m + np.arange(self.m + 1)[:, None]      # (m+1, S)
            it = self.scheme.interpolate_many((t - self.tk[k]) / h, h, self.X[:, cols],
                                              self.F[:, cols], self.U[:, cols])
            return {"q": it.x[:nq], "dq": it.x[nq:], "ddq": it.xdot[nq:], "tau": it.u}
        out = {"q": np.zeros((nq, t.size)), "dq": np.zeros((nq, t.size)),
               "ddq": np.zeros((nq, t.size)), "tau": np.zeros((nu, t.size))}
        for kk in np.unique(k):
            sel = np.flatnonzero(k == kk)
            h = self.tk[kk + 1] - self.tk[kk]
            it = self.interval(int(kk), (t[sel] - self.tk[kk]) / h)
            out["q"][:, sel] = it.x[:nq]
            out["dq"][:, sel] = it.x[nq:]
            out["ddq"][:, sel] = it.xdot[nq:]
            out["tau"][:, sel] = it.u
        return out


# ---------------------------------------------------------------------------------------
# solvers (a registry)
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
    top, sub = _split_options(options, "ipopt")
    # MUMPS's own permuting / scaling passes (ICNTL 6, 8) cost ~10 % of a collocation
    # solve here and changed no iteration count in the tests and benchmarks; they stay
    # one option away (mumps_scaling: 77, mumps_permuting_scaling: 7 are Ipopt's defaults)
    # MUMPS's pivot order AMF (ICNTL 7 = 2) instead of its automatic choice: the automatic
    # one takes METIS on the larger collocation KKT systems, whose ordering and fill cost
    # ~35 % of a two-link solve at N = 800 (0.159 s -> 0.099 s, same iterations); equal
    # below N = 200 and on the 7-joint arm (benchmarks/plan_bench.py). MUMPS workspace 100 %
    # over its estimate instead of Ipopt's 1000 %: the larger one is allocated and touched
    # at every factorization (~15 % of a Panda solve in system time); same iterations on all
    # 40 example × scheme × form cases; Ipopt enlarges it itself should MUMPS run short
    ipopt = {"print_level": 0, "sb": "yes", "tol": 1e-8, "linear_solver": "mumps",
             "mumps_scaling": 0, "mumps_permuting_scaling": 0, "mumps_pivot_order": 2,
             "mumps_mem_percent": 100}
    ipopt.update(sub)
    opts = {"expand": True, "print_time": False, "ipopt": ipopt}
    opts.update(top)
    if callback is not None:
        opts["iteration_callback"] = callback
    return ca.nlpsol("plan", "ipopt", nlp, opts)


def _fatrop(nlp, options, callback, structure=None):
    """Fatrop on the stage-wise NLP (:class:`~.ocp.StageLayout`): its structure given as
    ``structure_detection: manual`` (N, nx, nu, ng), so that Fatrop's Riccati recursion
    runs over the N stages. ``structure_detection: none`` (one dense stage) only when asked."""
    top, sub = _split_options(options, "fatrop")
    fat = {"print_level": 0, "tol": 1e-8}
    fat.update(sub)
    mode = fat.pop("structure_detection", "manual")
    opts = {"expand": True, "print_time": False, "structure_detection": mode, "fatrop": fat}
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


class _StageSolver:
    """An nlpsol on the stage-wise NLP that reads and answers in the plain layout
    (``Transcribed.pack`` / ``unpack``, the blocks' row order), like the plain solvers."""

    def __init__(self, solver: ca.Function, stage, what: str = ""):
        self.solver, self.stage = solver, stage
        # fatrop reads the Hessian stage block by stage block and drops what lies between
        # stages: check that nothing does (the Jacobian it checks itself)
        if solver.has_function("nlp_hess_l"):
            H = solver.get_function("nlp_hess_l").sparsity_out(1)
            r, c = H.get_triplet()
            sx = stage.stage_of_x
            if len(r) and np.any(sx[np.asarray(r)] != sx[np.asarray(c)]):
                raise ConfigError(f"{what}: the Hessian couples stages, so the NLP is not "
                                  "stage-wise and fatrop cannot solve it", "plan.solver")

    def __call__(self, x0, lbx, ubx, lbg, ubg, lam_x0=None, lam_g0=None):
        sl = self.stage
        lbs, ubs = sl.to_stage_bounds(lbx, ubx)
        args = dict(x0=sl.to_stage_x(x0), lbx=lbs, ubx=ubs,
                    lbg=sl.to_stage_g(lbg), ubg=sl.to_stage_g(ubg))
        if lam_x0 is not None:
            args["lam_x0"] = sl.to_stage_x(lam_x0) * ~sl.copy
        if lam_g0 is not None:
            args["lam_g0"] = sl.to_stage_g(lam_g0)
        sol = self.solver(**args)
        return {"x": sl.from_stage_x(sol["x"]), "f": sol["f"], "g": sl.from_stage_g(sol["g"]),
                "lam_x": sl.from_stage_lam_x(sol["lam_x"]),
                "lam_g": sl.from_stage_g(sol["lam_g"])}

    def stats(self) -> dict:
        st = dict(self.solver.stats())
        st["stage_structure"] = {"N": self.stage.N, "nx": self.stage.nx[0],
                                 "nu": self.stage.nu[0] if self.stage.N else 0,
                                 "ng_max": max(self.stage.ng)}
        if "fatrop" in st:
            st["return_status"] = _fatrop_status(st)
        return st


def _fatrop_status(st: dict) -> str:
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
    active-set QP solver ``qrqp`` (qpOASES' dense-matrix path cost ~2 s per QP at 50
    intervals, ``regularize`` shifted the whole Hessian until the steps vanished). The
    convergence is only linear where the clipping is active (near a solution whose
    Lagrangian Hessian is indefinite off the constraints' null space): hundreds of
    iterations on the swing-ups from the linear guess; warm-started from a solution it is
    quick. ``qpsol: qpoases`` / ``osqp`` and any sqpmethod option stay one option away."""
    top, sub = _split_options(options, "sqpmethod")
    qpsol = sub.pop("qpsol", "qrqp")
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
    opts = {"expand": True, "print_time": False, "qpsol": qpsol, "qpsol_options": qopts,
            "print_header": False, "print_iteration": False, "print_status": False,
            "tol_pr": 1e-8, "tol_du": 1e-8, "max_iter": 1000,
            "convexify_strategy": "eigen-clip", "error_on_fail": False}
    if "tol" in sub:
        t = sub.pop("tol")
        opts["tol_pr"] = opts["tol_du"] = t
    opts.update(sub)
    opts.update(top)
    if callback is not None:
        opts["iteration_callback"] = callback
    return ca.nlpsol("plan", "sqpmethod", nlp, opts)


SOLVERS: dict[str, Callable] = {"ipopt": _ipopt, "fatrop": _fatrop, "sqp": _sqp}


class _Progress(ca.Callback):
    """Calls ``progress(iteration, objective, inf_pr)`` once per solver iteration."""

    def __init__(self, fn, nx, ng, lbg, ubg):
        ca.Callback.__init__(self)
        self.fn, self.nx, self.ng, self.lbg, self.ubg = fn, nx, ng, lbg, ubg
        self.k = 0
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
        # Built.solve raise it once the solver has returned
        if self.exc is not None:
            return [1]
        try:
            g = np.array(arg[ca.nlpsol_out().index("g")]).reshape(-1)
            f = float(arg[ca.nlpsol_out().index("f")])
            inf = float(np.max(np.maximum(self.lbg - g, g - self.ubg), initial=0.0))
            self.fn(self.k, f, inf)
        except BaseException as exc:          # noqa: BLE001 - re-raised by Built.solve
            self.exc = exc
            return [1]
        self.k += 1
        return [0]


class _SigintWatch:
    """Ctrl-C during a solve: CasADi turns it into a stopped solve
    (``NonIpopt_Exception_Thrown``) and swallows the KeyboardInterrupt; this notes that it
    came so that :meth:`Built.solve` raises it after the solver has returned. Only in the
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


# ---------------------------------------------------------------------------------------
class Built:
    """A transcribed problem with its solver, built once; :meth:`solve` may be called often
    (the benchmark does), each time from the guess given."""

    def __init__(self, ocp: OCP, scheme: Transcription, mesh: np.ndarray, spec, progress=None):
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
        self.tr = Transcribed(ocp, scheme, mesh, implicit=implicit, compile=comp,
                              stagewise=stagewise, assemble=assemble)
        tr = self.tr
        derivs = tr.assembled_derivatives() if tr.assemble else None
        if tr.assemble and derivs is None and ocp.dyn.res_fn.name() in tr.compiled:
            # the blocks could not be built: CasADi's own derivatives need the compiled
            # residual's derivatives after all
            self.tr = tr = Transcribed(ocp, scheme, mesh, implicit=implicit, compile=comp,
                                       stagewise=stagewise)
        if tr.compiled and "expand" not in options:
            options["expand"] = False
        self._cb = None
        sl = tr.stage
        if progress is not None:
            if sl is not None:
                self._cb = _Progress(progress, sl.n, sl.n_g, sl.lbg, sl.ubg)
            else:
                self._cb = _Progress(progress, tr.w.shape[0], tr.g.shape[0], tr.lbg, tr.ubg)
        try:
            if sl is not None:
                self.solver = _StageSolver(make(sl.nlp(), options, self._cb,
                                                structure=sl.structure()), sl,
                                           f"{spec.solver} with {scheme.describe()}")
            else:
                options.update(derivs or {})
                self.solver = make(tr.nlp(), options, self._cb)
        except RuntimeError as exc:
            raise ConfigError(f"the solver rejected its options: {exc}", "plan.options") from None
        self.build_s = time.perf_counter() - t0

    # -- guesses ----------------------------------------------------------------------------
    def linear_guess(self) -> tuple[dict, float]:
        """q linear from start to goal (a free end takes the other's value), q̇ its slope,
        q̈ = 0, τ the least-squares B τ = g(q) + ... (gravity compensation)."""
        ocp, tr = self.ocp, self.tr
        lim, task = ocp.limits, ocp.task
        nq = ocp.nq
        both = np.isfinite(lim.q_lower) & np.isfinite(lim.q_upper)
        mid = np.zeros(nq)
        mid[both] = 0.5 * (lim.q_lower[both] + lim.q_upper[both])
        qs = np.asarray(task.start.q, float) if task.start.q is not None else None
        qg = np.asarray(task.goal.q, float) if task.goal.q is not None else None
        if qs is None and qg is None:
            qs = qg = mid
        elif qs is None:
            qs = qg
        elif qg is None:
            qg = qs
        T = ocp.T_guess
        s = tr.s_points
        q = qs[:, None] + (qg - qs)[:, None] * s[None, :]
        # waypoints in q: piecewise linear through them
        wps = sorted([(w.t, np.asarray(w.q, float)) for w in task.waypoints if w.q is not None],
                     key=lambda a: a[0])
        if wps:
            tt = np.array([0.0] + [w[0] for w in wps] + [T])
            qq = np.column_stack([qs] + [w[1] for w in wps] + [qg])
            q = np.vstack([np.interp(s * T, tt, qq[i]) for i in range(nq)])
        dq = np.gradient(q, s * T, axis=1) if tr.P > 1 else np.zeros_like(q)
        ddq = np.zeros_like(q)
        return self._complete({"q": q, "dq": dq, "ddq": ddq}), T

    def _complete(self, pts: dict) -> dict:
        """Fill τ (least squares of B τ = ID(q, q̇, q̈) − Jᵀ f_env) when it is missing."""
        if pts.get("tau") is None:
            ocp = self.ocp
            gen = np.array(ocp.dyn.res_fn(pts["q"], pts["dq"], pts["ddq"],
                                          np.zeros((ocp.nu, pts["q"].shape[1])), self.tr.E))
            tau = np.linalg.lstsq(ocp.model.B, gen, rcond=None)[0]
            lim = ocp.limits.tau_max[:, None]
            pts["tau"] = np.clip(tau, -lim, lim)
        return pts

    def guess_from(self, guess) -> tuple[dict, float]:
        """Per-point values from a Trajectory or Plan (time scaled onto this duration)."""
        if isinstance(guess, Plan):
            traj, Tg = guess.trajectory, guess.T
        elif isinstance(guess, Trajectory):
            traj, Tg = guess, guess.duration
        else:
            raise ConfigError(f"a guess is a Trajectory, a Plan or a file path, got "
                              f"{type(guess).__name__}", "plan.guess")
        ocp, tr = self.ocp, self.tr
        T = float(np.clip(Tg, *ocp.T_bounds)) if ocp.free_time else ocp.T_guess
        tq = traj.t[0] + tr.s_points * traj.duration
        smp = traj.sample(tq)
        scale = traj.duration / T if T > 0 else 1.0
        q = smp.q
        dq = smp.dq * scale
        ddq = smp.ddq * scale**2 if smp.ddq is not None else np.gradient(dq, tr.s_points * T, axis=1)
        tau = smp.tau if (smp.tau is not None and smp.tau.shape[0] == ocp.nu and scale == 1.0) else None
        return self._complete({"q": q, "dq": dq, "ddq": ddq, "tau": tau}), T

    # -- solve ------------------------------------------------------------------------------
    def solve(self, guess=None, lam=None) -> Plan:
        tr, ocp = self.tr, self.ocp
        if guess is None:
            pts, T0 = self.linear_guess()
        else:
            pts, T0 = self.guess_from(guess)
        x0 = tr.pack(pts, T=T0)
        x0 = np.clip(x0, tr.lbx, tr.ubx) if not tr.bad_bounds else x0
        if self._cb is not None:
            self._cb.k, self._cb.exc = 0, None
        if tr.bad_bounds:
            return self._bad_bounds_plan(x0)
        args = dict(x0=x0, lbx=tr.lbx, ubx=tr.ubx, lbg=tr.lbg, ubg=tr.ubg)
        if lam is not None:
            args.update(lam)
        t0 = time.perf_counter()
        error = None
        with _SigintWatch() as sigint:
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
        plan = self._make_plan(w, f, status, success, iters, solve_s, stats, error)
        return plan

    def _bad_bounds_plan(self, x0) -> Plan:
        tr = self.tr
        names = []
        for i, j in tr.bad_bounds[:5]:
            for k, sl in tr.layout.rows.items():
                if sl.start <= i < sl.stop:
                    names.append(f"{k}[{i - sl.start}] bounds cross at "
                                 f"t={tr.point_times(self.ocp.T_guess)[j]:.4g} s (lower > upper)")
        p = self._make_plan(x0, math.nan, "Invalid_Bounds", False, 0, 0.0, {}, None)
        p.violations = names + p.violations
        return p

    def _make_plan(self, w, f, status, success, iters, solve_s, stats, error) -> Plan:
        tr, ocp, sch = self.tr, self.ocp, self.scheme
        pts, Z, T = tr.unpack(w)
        tk = tr.knot_times(T)
        tp = tr.point_times(T)
        E = tr.E
        pts_all = dict(pts)
        if ocp.ne:
            pts_all["f_env"] = E
        dense = DenseInterpolant(sch, tk, pts, ocp.dyn.acceleration_num, E)
        ki = tr.knot_index
        extra = {}
        if ocp.ne:
            extra["f_env"] = E[:, ki]
        meta = {"source": "plan", "method": sch.name, "status": status,
                "dynamics": "implicit" if tr.implicit else "explicit"}
        traj = Trajectory(tk, pts["q"][:, ki], pts["dq"][:, ki], ddq=pts["ddq"][:, ki],
                          tau=pts["tau"][:, ki], extra=extra, meta=meta)
        # the dense callable also gives f_env (piecewise as planned)
        traj.dense = _WithForce(dense, ocp) if ocp.ne else dense
        # error estimates
        g = np.array(tr.g_function()(w)).reshape(-1) if tr.g.shape[0] else np.zeros(0)
        max_defect = 0.0
        for b in tr.blocks:
            if b.kind in EQ_KINDS and b.size:
                max_defect = max(max_defect, float(np.max(np.abs(g[b.offset:b.offset + b.size]))))
        try:
            eta, res_pt = interval_errors(dense, tk, ocp, sch)
        except Exception:                      # NaN trajectories from a failed solve
            eta, res_pt = np.full(tr.N, np.nan), math.nan
        bviol, bnames = bound_violations(dense, tk, ocp)
        violations: list[str] = []
        if not success:
            violations = worst_violations(tr, w, g, T)
            if error:
                violations.append(f"solver error: {error.splitlines()[0][:200]}")
        st = _jsonable({k: v for k, v in stats.items() if k not in ("iterations",)})
        st["n_variables"] = int(tr.w.shape[0])
        st["n_constraints"] = int(tr.g.shape[0])
        st["dropped_constraints"] = list(tr.dropped)
        st["compiled"] = list(tr.compiled)
        st["max_point_residual"] = float(res_pt) if math.isfinite(res_pt) else None
        st["worst_bound"] = bnames[:3]
        return Plan(status=status, success=success, objective=f, iterations=iters,
                    build_s=self.build_s, solve_s=solve_s, trajectory=traj, T=T,
                    max_defect=max_defect,
                    max_residual=float(np.nanmax(eta)) if np.any(np.isfinite(eta)) else math.nan,
                    max_bound_violation=bviol, violations=violations, stats=st, mesh=tk,
                    method=sch.name, interval_errors=eta, points=pts_all, point_times=tp,
                    scheme={"degree": sch.degree, "substeps": sch.substeps,
                            "dynamics": "implicit" if tr.implicit else "explicit",
                            "solver": self.spec.solver})


class _WithForce:
    def __init__(self, dense, ocp):
        self.dense, self.ocp = dense, ocp

    def pieces(self, t):
        return self.dense.pieces(t)

    def __call__(self, t):
        d = self.dense(t)
        d["f_env"] = self.ocp.f_env(np.atleast_1d(t))
        return d


# ---------------------------------------------------------------------------------------
# error estimates
_GL_S, _GL_W = np.polynomial.legendre.leggauss(8)
_GL_S = 0.5 * (_GL_S + 1.0)
_GL_W = 0.5 * _GL_W


def interval_errors(dense: DenseInterpolant, tk: np.ndarray, ocp: OCP, scheme) -> tuple[np.ndarray, float]:
    """(N,) η_k = max_i ∫_k |ẋ_i − f_i(x, τ)| dt (8-point Gauss–Legendre), and the largest
    pointwise residual |ẋ − f| seen."""
    N = tk.size - 1
    nq = ocp.nq
    ss = np.concatenate([_GL_S, [0.5]])
    Xs, XDs, Us, H = [], [], [], []
    for k in range(N):
        it = dense.interval(k, ss)
        Xs.append(it.x), XDs.append(it.xdot), Us.append(it.u)
        H.append(tk[k + 1] - tk[k])
    X, XD, U = (np.hstack(a) for a in (Xs, XDs, Us))
    # forces: use the planned (piecewise) values at the interval's own points, so that the
    # step at a window edge is not counted as an error of the interpolant
    E = _interval_force(dense, tk, ss) if ocp.ne else np.zeros((0, X.shape[1]))
    a = ocp.dyn.acceleration_num(X[:nq], X[nq:], U, E)
    r = np.abs(XD - np.vstack([X[nq:], a]))             # (nx, N*S)
    r = r.reshape(r.shape[0], N, ss.size)
    eta = np.max(np.einsum("ikj,j->ik", r[:, :, :-1], _GL_W) * np.array(H)[None, :], axis=0)
    return eta, float(np.max(r))


def _interval_force(dense, tk, ss):
    """f_env inside each interval: linear between the values at its own end points."""
    m = dense.m
    E = dense.E
    out = []
    for k in range(tk.size - 1):
        e0, e1 = E[:, k * m], E[:, k * m + m]
        if m > 1 and np.allclose(E[:, k * m:k * m + m], e0[:, None]) and not np.allclose(e0, e1):
            # the step is at the interval's end knot: hold the interior value
            e1 = e0
        out.append(e0[:, None] + (e1 - e0)[:, None] * ss[None, :])
    return np.hstack(out)


def bound_violations(dense: DenseInterpolant, tk: np.ndarray, ocp: OCP) -> tuple[float, list[str]]:
    """Worst violation of the q, q̇, q̈, τ bounds on a grid 10× denser than the knots."""
    t = np.concatenate([np.linspace(tk[k], tk[k + 1], 10, endpoint=False)
                        for k in range(tk.size - 1)] + [tk[-1:]])
    d = dense(t)
    lim = ocp.limits
    worst, names = 0.0, []
    items = [("q", d["q"], lim.q_lower, lim.q_upper), ("dq", d["dq"], -lim.dq_max, lim.dq_max),
             ("ddq", d["ddq"], -lim.ddq_max, lim.ddq_max), ("tau", d["tau"], -lim.tau_max, lim.tau_max)]
    found = []
    for key, v, lo, hi in items:
        for side, viol in (("lower", lo[:, None] - v), ("upper", v - hi[:, None])):
            viol = np.where(np.isfinite(viol), viol, -np.inf)
            if viol.size and np.max(viol) > 0:
                i, j = np.unravel_index(np.argmax(viol), viol.shape)
                found.append((float(viol[i, j]), f"{key}[{i}] {side} at t={t[j]:.4g} s"))
    found.sort(reverse=True)
    if found:
        worst = found[0][0]
        names = [f"{n} (by {v:.3g})" for v, n in found]
    return worst, names


def worst_violations(tr: Transcribed, w: np.ndarray, g: np.ndarray, T: float, n: int = 5,
                     threshold: float = 1e-6) -> list[str]:
    """The constraints violated most at w, by name (``tau[1] upper at t=0.82 s``); when none
    is violated by more than ``threshold``, the largest violations however small."""
    out = []
    with np.errstate(invalid="ignore"):
        for vals, lb, ub, namer in ((w, tr.lbx, tr.ubx, tr.name_x), (g, tr.lbg, tr.ubg, tr.name_g)):
            if not vals.size:
                continue
            lo = np.where(np.isfinite(lb), lb - vals, -np.inf)
            hi = np.where(np.isfinite(ub), vals - ub, -np.inf)
            bad = np.isnan(vals)
            for i in np.flatnonzero(bad):
                out.append((np.inf, namer(int(i), "is NaN", T)))
            for arr, side in ((lo, "lower"), (hi, "upper")):
                arr = np.nan_to_num(arr, nan=-np.inf)
                top = np.argsort(arr)[::-1][:n]
                for i in top:
                    if arr[i] > threshold:
                        eq = np.isfinite(lb[i]) and np.isfinite(ub[i]) and lb[i] == ub[i]
                        out.append((float(arr[i]), namer(int(i), "" if eq else side, T).replace("  ", " ")))
    out.sort(key=lambda a: -a[0])
    seen, res = set(), []
    for v, name in out:
        name = " ".join(name.split())
        if name in seen:
            continue
        seen.add(name)
        res.append(f"{name} (by {v:.3g})")
        if len(res) >= n:
            break
    if not res and threshold > 0:
        return worst_violations(tr, w, g, T, n, threshold=0.0)
    return res


# ---------------------------------------------------------------------------------------
def refine_mesh(tk: np.ndarray, eta: np.ndarray, tol: float, order: float) -> np.ndarray | None:
    """Split each interval whose error η_k > tol into ceil((η_k/tol)^(1/(order+1))) pieces
    (at most 4); None when no interval needs it."""
    bad = np.flatnonzero(~(eta <= tol))
    if not bad.size:
        return None
    out = [tk[0]]
    for k in range(tk.size - 1):
        n = 1
        if k in set(bad.tolist()):
            ratio = eta[k] / tol if np.isfinite(eta[k]) else 16.0
            n = int(min(4, max(2, math.ceil(ratio ** (1.0 / (order + 1.0))))))
        out += list(np.linspace(tk[k], tk[k + 1], n + 1)[1:])
    return np.asarray(out)


def toppra_guess(problem, model) -> tuple[Trajectory | None, str]:
    """``plan.guess: toppra``: the time-optimal motion along the spline through start, the
    joint waypoints and goal (the planner scales it onto its own duration). Falls back to
    the linear guess, saying why, when that path cannot be retimed."""
    from ..errors import WorkbenchError
    from ..problem import RetimeSpec
    from ..retime import retime
    if problem.task.start.q is None or problem.task.goal.q is None:
        return None, "linear (toppra guess needs task.start.q and task.goal.q)"
    lim = model.limits
    which = [k for k, v in (("dq", lim.dq_max), ("ddq", lim.ddq_max), ("tau", lim.tau_max))
             if np.all(np.isfinite(v))]
    if model.nu < model.nq and "tau" in which:
        which.remove("tau")
    if not which:
        return None, "linear (toppra guess needs finite dq, ddq or tau limits)"
    spec = RetimeSpec(method="toppra", path="waypoints", gridpoints=200, constraints=which)
    try:
        r = retime(problem.model_copy(update={"retime": spec}), model=model)
    except (WorkbenchError, ValueError, RuntimeError) as exc:
        return None, f"linear (toppra guess failed: {exc})"
    return r.trajectory, f"toppra along the waypoint spline ({r.duration:.3f} s, {which})"


def _resolve_guess(problem, guess):
    if guess is None:
        g = problem.plan.guess
        if g in ("linear", None):
            return None
        if g == "toppra":
            return toppra_guess(problem, problem.build_model())[0]
        guess = g
    if isinstance(guess, (str, Path)):
        p = Path(guess)
        if not p.is_file():
            raise ConfigError(f"guess file not found: {str(p)!r}", "plan.guess")
        try:
            with np.load(p, allow_pickle=False) as z:
                is_plan = "meta_json" in z.files and "workbench.plan" in str(z["meta_json"])
            guess = Plan.load(p) if is_plan else Trajectory.load(p)
        except Exception as exc:  # noqa: BLE001 - any unreadable file is the same user error
            raise ConfigError(f"{str(p)!r} is not a saved plan or trajectory (.npz): {exc}",
                              "plan.guess") from None
    traj = guess.trajectory if isinstance(guess, Plan) else guess
    nq = problem.build_model().nq
    if isinstance(traj, Trajectory) and traj.q.shape[0] != nq:
        raise ConfigError(f"the guess has {traj.q.shape[0]} joints, the model has nq = {nq}",
                          "plan.guess")
    return guess


def plan(problem, model=None, guess=None, progress=None) -> Plan:
    """Plan the problem's task with its ``plan`` section; see the module docstring.

    ``guess``: None (``problem.plan.guess``: ``linear`` or a file), a Trajectory (e.g. a
    retimed one), a Plan, or a path to a saved Plan / Trajectory (``.npz``).
    ``progress(iteration, objective, inf_pr)`` is called once per solver iteration.
    """
    model = model if model is not None else problem.build_model()
    spec = problem.plan
    ocp = OCP(problem, model)
    scheme = make_transcription(spec)
    g = _resolve_guess(problem, guess)
    mesh = ocp.initial_mesh(spec.intervals)
    built = Built(ocp, scheme, mesh, spec, progress)
    result = built.solve(g)
    passes = 0
    build_s, solve_s = result.build_s, result.solve_s
    ref = spec.refine
    if ref is not None and result.success:
        while passes < ref.max_passes:
            new_t = refine_mesh(result.mesh, result.interval_errors, ref.tol, float(scheme.order))
            if new_t is None:
                break
            # keep the event times as knots: refine only splits intervals, so they stay
            new_mesh = (new_t - new_t[0]) / (new_t[-1] - new_t[0])
            b = Built(ocp, scheme, new_mesh, spec, progress)
            nxt = b.solve(result)
            passes += 1
            build_s += nxt.build_s
            solve_s += nxt.solve_s
            if not nxt.success:
                result = nxt
                break
            result = nxt
    result.refine_passes = passes
    result.build_s, result.solve_s = build_s, solve_s
    return result
