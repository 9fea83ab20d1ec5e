"""What a problem file may put in ``plan.options``: an allow-list per solver.

A problem file is data, and data must not run code. CasADi's nlpsol takes options that
compile and load code (``jit``, ``compiler``, ``jit_options``: ``compiler: shell`` runs a
command line), write files (Ipopt's ``output_file``, ``option_file_name``), load plugins
(``hsllib``, ``pardisolib``) or take Functions (``iteration_callback``, ``jac_g``). None of
them is reachable from a file: every key must be in the table of its solver below, with a
value of the stated type and range, or the file is refused with a message naming the key.

Keys are prefix-free (``tol``) or prefixed with the solver (``ipopt.tol``); nlpsol's own
keys and the workbench's (``energy_eps``, ``compile``) are shared by every solver.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Opt:
    """One allowed option: ``kind`` is bool | int | float | str | choice | dict."""

    kind: str
    lo: float | None = None
    hi: float | None = None
    choices: tuple = ()
    keys: "dict[str, Opt] | None" = None   # for kind == dict: the allowed inner keys
    open_lo: bool = False                   # the lower end is excluded: (lo, hi]
    why: str = ""                           # said when a number is out of its range

    def check(self, key: str, v: Any) -> str | None:
        """None when ``v`` is acceptable, else what was expected."""
        if self.kind == "bool":
            return None if isinstance(v, bool) else "true or false"
        if self.kind == "choice":
            if not any(type(v) is type(c) and v == c for c in self.choices):
                return "one of " + ", ".join(repr(c) for c in self.choices)
            return None
        if self.kind == "str":
            return None if isinstance(v, str) and len(v) < 200 else "a short string"
        if self.kind in ("int", "float"):
            span = f"{'(' if self.open_lo else '['}{self.lo:g}, {self.hi:g}]"
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                return f"a number in {span}"
            if self.kind == "int" and not float(v).is_integer():
                return f"an integer in {span}"
            if not (math.isfinite(float(v)) and self.lo <= v <= self.hi) or \
                    (self.open_lo and v == self.lo):
                return f"a number in {span}" + (f" ({self.why})" if self.why else "")
            return None
        if self.kind == "dict":
            if not isinstance(v, dict):
                return "a mapping"
            return None
        return "nothing (unknown option kind)"     # pragma: no cover


def _f(lo, hi):
    return Opt("float", lo, hi)


def _i(lo, hi):
    return Opt("int", lo, hi)


B = Opt("bool")
YESNO = Opt("choice", choices=("yes", "no"))
#: a convergence tolerance: > 0, and at most 0.01 (above it any solve "succeeds": Ipopt's
#: tol of 1e10 ends every solve at its first iterate as Solve_Succeeded)
TOL = Opt("float", 0.0, 1e-2, open_lo=True,
          why="a convergence tolerance; above 0.01 any solve 'succeeds'")
#: a tolerance whose solver default is large (Ipopt's acceptable_obj_change_tol 1e20,
#: acceptable_dual_inf_tol 1e10, dual_inf_tol 1): > 0 only
LOOSE_TOL = Opt("float", 0.0, 1e20, open_lo=True)
ITER = _i(0, 1_000_000)
SECONDS = _f(0.0, 1e7)

# nlpsol's own options that are harmless (no code, no files, no Functions)
NLPSOL = {
    "expand": B, "print_time": B, "record_time": B, "bound_consistency": B,
    "calc_lam_x": B, "calc_lam_p": B, "calc_f": B, "calc_g": B, "warn_initial_bounds": B,
    "eval_errors_fatal": B, "verbose_init": B, "error_on_fail": B,
    "detect_simple_bounds": B, "show_eval_warnings": B,
}
# the workbench's own
WORKBENCH = {
    "energy_eps": _f(0.0, 1e6),
    "compile": Opt("choice", choices=("auto", True, False)),
}

IPOPT = {
    "tol": TOL, "max_iter": ITER, "acceptable_tol": TOL, "acceptable_iter": ITER,
    "acceptable_constr_viol_tol": TOL, "acceptable_dual_inf_tol": LOOSE_TOL,
    "acceptable_compl_inf_tol": TOL, "acceptable_obj_change_tol": LOOSE_TOL,
    "constr_viol_tol": TOL, "dual_inf_tol": LOOSE_TOL, "compl_inf_tol": TOL,
    "max_cpu_time": SECONDS, "max_wall_time": SECONDS, "print_level": _i(0, 12),
    "sb": YESNO, "print_user_options": YESNO, "print_timing_statistics": YESNO,
    "mu_strategy": Opt("choice", choices=("monotone", "adaptive")),
    "mu_oracle": Opt("choice", choices=("probing", "loqo", "quality-function")),
    "mu_init": _f(0.0, 1e6), "mu_min": _f(0.0, 1e6), "mu_max": _f(0.0, 1e10),
    "mu_target": _f(0.0, 1e6), "barrier_tol_factor": _f(0.0, 1e6),
    "linear_solver": Opt("choice", choices=("mumps", "ma27", "ma57", "ma77", "ma86", "ma97",
                                            "pardiso", "spral")),
    "mumps_scaling": _i(-2, 77), "mumps_permuting_scaling": _i(0, 7),
    "mumps_pivot_order": _i(0, 7), "mumps_mem_percent": _i(0, 10000),
    "mumps_pivtol": _f(0.0, 1.0), "mumps_pivtolmax": _f(0.0, 1.0),
    "hessian_approximation": Opt("choice", choices=("exact", "limited-memory")),
    "limited_memory_max_history": _i(0, 1000),
    "limited_memory_update_type": Opt("choice", choices=("bfgs", "sr1")),
    "nlp_scaling_method": Opt("choice", choices=("none", "user-scaling",
                                                 "gradient-based", "equilibration-based")),
    "nlp_scaling_max_gradient": _f(0.0, 1e10), "obj_scaling_factor": _f(-1e10, 1e10),
    "bound_push": _f(0.0, 1.0), "bound_frac": _f(0.0, 0.5), "bound_relax_factor": _f(0.0, 1.0),
    "slack_bound_push": _f(0.0, 1.0), "slack_bound_frac": _f(0.0, 0.5),
    "honor_original_bounds": YESNO,
    "warm_start_init_point": YESNO, "warm_start_bound_push": _f(0.0, 1.0),
    "warm_start_bound_frac": _f(0.0, 0.5), "warm_start_mult_bound_push": _f(0.0, 1.0),
    "warm_start_slack_bound_push": _f(0.0, 1.0), "warm_start_slack_bound_frac": _f(0.0, 0.5),
    "fixed_variable_treatment": Opt("choice", choices=("make_parameter",
                                                       "make_parameter_nodual",
                                                       "make_constraint", "relax_bounds")),
    "expect_infeasible_problem": YESNO, "start_with_resto": YESNO,
    "required_infeasibility_reduction": _f(0.0, 1.0),
    "alpha_for_y": Opt("choice", choices=("primal", "bound-mult", "min", "max", "full",
                                          "min-dual-infeas", "safer-min-dual-infeas",
                                          "primal-and-full", "dual-and-full",
                                          "acceptor")),
    "recalc_y": YESNO, "max_soc": _i(0, 1000), "accept_every_trial_step": YESNO,
    "line_search_method": Opt("choice", choices=("filter", "cg-penalty", "penalty")),
    "max_refinement_steps": _i(0, 1000), "min_refinement_steps": _i(0, 1000),
    "derivative_test": Opt("choice", choices=("none", "first-order", "second-order",
                                              "only-second-order")),
    "check_derivatives_for_naninf": YESNO, "jac_c_constant": YESNO, "jac_d_constant": YESNO,
    "hessian_constant": YESNO, "diverging_iterates_tol": _f(0.0, 1e300),
    "kappa_d": _f(0.0, 1e6), "theta_max_fact": _f(0.0, 1e10), "theta_min_fact": _f(0.0, 1e10),
}

# the options the Fatrop that casadi ships takes (each one is solved with in
# tests/problem/test_fatrop_options.py; Ipopt's acceptable_tol, warm_start_*, kappa_d,
# accept_every_trial_step and iterative_refinement it refuses when it runs)
FATROP = {
    "tol": TOL, "max_iter": ITER, "tol_acceptable": TOL, "acceptable_iter": ITER,
    "constr_viol_tol": TOL, "print_level": _i(0, 12), "mu_init": _f(0.0, 1e6),
    "bound_push": _f(0.0, 1.0), "bound_frac": _f(0.0, 0.5), "max_soc": _i(0, 1000),
    "linsol_it_ref": B, "linsol_lu_fact_tol": _f(0.0, 1.0),
    "structure_detection": Opt("choice", choices=("manual", "none", "auto")),
    "convexify_strategy": Opt("choice", choices=("none", "regularize", "eigen-reflect",
                                                 "eigen-clip")),
    "convexify_margin": _f(0.0, 1e10),
}
# fatrop's layout comes from the transcription (named so that the message says so)
_FATROP_LAYOUT = ("nx", "nu", "ng", "N")

_QRQP = {"print_iter": B, "print_header": B, "print_info": B, "print_lincomb": B,
         "error_on_fail": B, "max_iter": ITER, "constr_viol_tol": TOL, "dual_inf_tol": TOL,
         "min_lam": _f(0.0, 1e10)}
_QPOASES = {"printLevel": Opt("choice", choices=("none", "low", "medium", "high", "tabular",
                                                 "debug_iter")),
            "sparse": B, "schur": B, "error_on_fail": B, "nWSR": ITER, "CPUtime": SECONDS,
            "enableRegularisation": B, "terminationTolerance": TOL, "boundTolerance": TOL}
_OSQP_INNER = {"verbose": B, "eps_abs": TOL, "eps_rel": TOL, "eps_prim_inf": TOL,
               "eps_dual_inf": TOL, "max_iter": ITER, "polish": B, "rho": _f(0.0, 1e10),
               "sigma": _f(0.0, 1e10), "alpha": _f(0.0, 2.0), "scaling": _i(0, 100),
               "adaptive_rho": B, "time_limit": SECONDS, "warm_start": B,
               "polish_refine_iter": _i(0, 1000), "check_termination": _i(0, 1000000)}
_OSQP = {"osqp": Opt("dict", keys=_OSQP_INNER), "error_on_fail": B, "warm_start_primal": B,
         "warm_start_dual": B}
_QPSOL_OPTIONS = {**_QRQP, **_QPOASES, **_OSQP}

SQP = {
    "tol": TOL, "tol_pr": TOL, "tol_du": TOL, "max_iter": ITER, "min_iter": ITER,
    "min_step_size": _f(0.0, 1.0), "max_iter_ls": _i(0, 1000),
    "hessian_approximation": Opt("choice", choices=("exact", "limited-memory")),
    "lbfgs_memory": _i(1, 1000),
    "convexify_strategy": Opt("choice", choices=("none", "regularize", "eigen-reflect",
                                                 "eigen-clip")),
    "convexify_margin": _f(0.0, 1e10), "max_iter_eig": _i(0, 10000),
    "print_header": B, "print_iteration": B, "print_status": B, "error_on_fail": B,
    "c1": _f(0.0, 1.0), "beta": _f(0.0, 1.0), "merit_memory": _i(1, 1000),
    "elastic_mode": B, "gamma_0": _f(0.0, 1e10), "gamma_max": _f(0.0, 1e20),
    "gamma_1_min": _f(0.0, 1e10), "second_order_corrections": B, "init_feasible": B,
    "qpsol": Opt("choice", choices=("qrqp", "qpoases", "osqp")),
    "qpsol_options": Opt("dict", keys=_QPSOL_OPTIONS),
}

ALLOWED = {"ipopt": IPOPT, "fatrop": FATROP, "sqp": SQP}
PREFIX = {"ipopt": "ipopt", "fatrop": "fatrop", "sqp": "sqpmethod"}

# what each refused family does, for the message
_REFUSED = {
    "jit": "compiles and loads code", "jit_options": "configures the compiler",
    "compiler": "names a compiler (a command line)", "jit_cleanup": "is a JIT setting",
    "jit_temp_suffix": "is a JIT setting", "jit_name": "is a JIT setting",
    "jit_serialize": "is a JIT setting",
    "iteration_callback": "takes code", "iteration_callback_step": "is the callback's",
    "iteration_callback_ignore_errors": "is the callback's",
    "jac_g": "takes code", "hess_lag": "takes code", "grad_f": "takes code",
    "jac_f": "takes code", "common_options": "passes options on unchecked",
    "specific_options": "passes options on unchecked",
    "output_file": "writes a file", "option_file_name": "reads a file",
    "file_print_level": "is the output file's", "file_append": "is the output file's",
    "hsllib": "loads a library", "pardisolib": "loads a library",
    "print_options_documentation": "prints Ipopt's manual", "debug": "writes debug files",
}


def check_plan_options(options: Any, solver: str) -> dict:
    """Validate ``plan.options`` for ``solver``; return it unchanged or raise ValueError
    with a message that names the key and what was expected (the schema prefixes it with
    ``plan.options``)."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise ValueError(f"expected a mapping of solver options, got {type(options).__name__}")
    table = ALLOWED[solver]
    prefix = PREFIX[solver] + "."
    for key, value in options.items():
        if not isinstance(key, str):
            raise ValueError(f"option names are strings, got {key!r}")
        name = key[len(prefix):] if key.startswith(prefix) else key
        where = key
        if name in _REFUSED or key in _REFUSED:
            why = _REFUSED.get(name, _REFUSED.get(key))
            raise ValueError(f"option {where!r} is refused: it {why}; a problem file may not "
                             "set options that run code, load libraries or touch files")
        if solver == "fatrop" and name in _FATROP_LAYOUT:
            raise ValueError(f"option {where!r}: fatrop's {name} comes from the transcription's stage "
                             "layout; leave it out")
        opt = WORKBENCH.get(name) or NLPSOL.get(name) or table.get(name)
        if opt is None:
            other = [s for s, t in ALLOWED.items() if s != solver and name in t]
            hint = f" (it is {other[0]}'s)" if other else ""
            raise ValueError(f"{solver} has no option {name!r} that a problem file "
                             f"may set{hint}; the allowed ones are listed in "
                             "workbench/problem/plan_options.py")
        _check_value(where, opt, value)
    return options


def _check_value(where: str, opt: Opt, value: Any) -> None:
    bad = opt.check(where, value)
    if bad is not None:
        raise ValueError(f"option {where!r}: expected {bad}, got {value!r}")
    if opt.kind == "dict" and opt.keys is not None:
        for k, v in value.items():
            inner = opt.keys.get(k) if isinstance(k, str) else None
            if inner is None:
                refused = _REFUSED.get(k) if isinstance(k, str) else None
                why = f"is refused: it {refused}" if refused else "is not an allowed option"
                raise ValueError(f"option {where + '.' + str(k)!r} {why} (got {v!r})")
            _check_value(f"{where}.{k}", inner, v)


# ---------------------------------------------------------------------------------------
# plan.starts (the strategies are built in workbench/plan/starts.py)
START_STRATEGIES = ("linear", "rest", "mirror", "turn", "detour", "coarse", "toppra", "user",
                    "seed")
MAX_STARTS = 256


def check_starts(v: Any):
    """``plan.starts``: ``auto``, a count 1..MAX_STARTS or a list of strategy names (their
    joint indices are checked against the model when the plan is built)."""
    if v == "auto" and isinstance(v, str):
        return v
    if isinstance(v, bool):
        raise ValueError(f"expected 'auto', a count or a list of strategies, got {v!r} (a "
                         "YAML boolean: yes/no/true/false)")
    if isinstance(v, float) and v.is_integer():
        v = int(v)
    if isinstance(v, int):
        if not 1 <= v <= MAX_STARTS:
            raise ValueError(f"expected a count of starts in 1..{MAX_STARTS}, got {v}")
        return v
    if isinstance(v, list):
        if not 1 <= len(v) <= MAX_STARTS:
            raise ValueError(f"expected 1..{MAX_STARTS} strategies, got {len(v)}")
        for s in v:
            head = s.partition(":")[0] if isinstance(s, str) else None
            if head not in START_STRATEGIES:
                raise ValueError(f"unknown start strategy {s!r}; known: "
                                 f"{', '.join(START_STRATEGIES)} (mirror:J+ / mirror:J- / "
                                 "turn:J+ / turn:J- / detour:K take an argument)")
        return v
    raise ValueError(f"expected 'auto', a count or a list of strategies, got {v!r}")
