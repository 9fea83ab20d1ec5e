"""The retime methods: each takes the discrete problem along the path (:class:`PathProblem`)
and returns its time law.

* ``toppra``: TOPP-RA (:mod:`.toppra_method`), in two passes when the model has damping;
* ``ocp``: the CasADi/Ipopt NLP (:mod:`.ocp_method`), which also takes jerk limits.

Every entry of :data:`METHODS` returns ``(law, K, solve_s, stats)``: the :class:`TimeLaw`,
the (N+1, 2) controllable sets of ṡ² for the phase-plane report, the solver's seconds and
JSON-friendly figures for ``Retimed.stats``.  toppra is imported only when it runs.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..errors import InfeasiblePathError
from .constraints import PathConstraints, build_constraints, describe_point
from .feasible import FeasibleSets
from .jerk import jerk_rows
from .path import GeometricPath
from .timelaw import TimeLaw


@dataclass
class PathProblem:
    """What a method solves: the limits along the path on its grid and the end speeds."""

    model: object
    path: GeometricPath
    pc: PathConstraints            # the rows and speed bounds at the grid points
    fs: FeasibleSets               # the point-wise feasible sets of ṡ²
    sd_start: float
    sd_end: float
    which: list                    # the constraint names retime.constraints lists
    margin: float
    time_label: str                # "plan time" | "nominal time", for messages


def run_toppra(prob: PathProblem):
    from .toppra_method import solve_toppra
    pc = prob.pc
    # linear damping enters as d ṡ (not d ṡ²): pass 1 without it, pass 2 with its tangent
    # about the pass-1 profile (see PathConstraints.with_damping_about)
    passes = [pc] if pc.d is None else [pc.without_damping(), None]
    res, solve_s = None, 0.0
    for pck in passes:
        pck = pck if pck is not None else pc.with_damping_about(res.x)
        res = solve_toppra(pck, prob.sd_start, prob.sd_end)
        solve_s += res.solve_s
        if not res.ok:
            _raise_uncontrollable(prob, res.K, res.fail_index)
    law = TimeLaw(pc.s, res.x, res.u, kind="const_accel")
    return law, res.K, solve_s, {"toppra_return_code": res.code,
                                 "damping": "tangent about pass 1" if pc.d is not None else "none",
                                 "discretization": "interpolation", "solver_wrapper": "seidel"}


def run_ocp(prob: PathProblem):
    from .ocp_method import solve_ocp
    from .toppra_method import controllable_sets
    pc, path = prob.pc, prob.path
    jerk = mid = None
    if "dddq" in prob.which:
        jl = prob.margin * np.asarray(prob.model.limits.dddq_max, float)
        if np.any(np.isfinite(jl)):
            jerk = jerk_rows(path, pc.s, jl)
            s_mid = 0.5 * (pc.s[:-1] + pc.s[1:])
            mid = build_constraints(prob.model, path, s_mid, prob.which, prob.margin)
    res = solve_ocp(pc, prob.fs, prob.sd_start, prob.sd_end, jerk=jerk, mid=mid)
    law = TimeLaw(pc.s, res.sd**2, res.u, kind=res.kind)
    try:   # the controllable sets (under dq, ddq, tau; not jerk) for the phase-plane report
        K = controllable_sets(pc.with_damping_about(law.x), prob.sd_end)
    except Exception:  # noqa: BLE001 - a report aid only; never fails the stage
        K = np.full((pc.n, 2), np.nan)
    return law, K, res.solve_s, {"ipopt_status": res.status, "iterations": res.iterations,
                                 "build_s": res.build_s, "time_law": res.kind,
                                 "jerk_limited": jerk is not None}


METHODS: dict[str, Callable] = {"toppra": run_toppra, "ocp": run_ocp}


def _raise_uncontrollable(prob: PathProblem, K, i):
    pc, fs = prob.pc, prob.fs
    if i is None:
        lo, hi = K[0]
        raise InfeasiblePathError(
            f"path infeasible at its start, {describe_point(pc, 0, prob.time_label)}: the start "
            f"speed ṡ = {prob.sd_start:.6g} is outside the controllable range "
            f"[{np.sqrt(max(lo, 0)):.6g}, {np.sqrt(max(hi, 0)):.6g}] (from there the goal "
            "cannot be reached within the limits)")
    binding = fs.hi_by[i] or "the limits"
    raise InfeasiblePathError(
        f"path infeasible at {describe_point(pc, i, prob.time_label)}: no speed there can be "
        f"brought to the goal within the limits (controllable set empty; bound by {binding}, "
        f"max ṡ = {np.sqrt(max(fs.hi[i], 0)):.6g})")
