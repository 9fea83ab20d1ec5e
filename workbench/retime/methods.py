"""The retime methods: each takes the discrete problem along the path (:class:`PathProblem`)
and returns its time law.

* ``toppra``: TOPP-RA (:mod:`.toppra_method`), in two passes when the model has damping;
* ``ocp``: the CasADi/Ipopt NLP (:mod:`.ocp_method`), which also takes jerk limits; with
  jerk limits on a straight joint-space line (p' constant) the exact one-axis optimum from
  ruckig instead (:mod:`.line`: microseconds against the NLP's seconds, and exact where the
  NLP's grid approximates the jerk phases), kept when it holds every other row on the grid
  (torques), else the NLP.

Every entry of :data:`METHODS` returns ``(law, K, solve_s, stats)``: the :class:`TimeLaw`,
the (N+1, 2) controllable sets of ṡ² for the phase-plane report, the solver's seconds and
JSON-friendly figures for ``Retimed.stats``.  toppra is imported only when it runs.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from ..choices import RETIME_METHODS, check_registry
from ..errors import InfeasiblePathError
from .constraints import PathConstraints, build_constraints, describe_point, row_ratios
from .feasible import FeasibleSets
from .jerk import jerk_rows
from .path import GeometricPath
from .scale import Scale
from .timelaw import TimeLaw


@dataclass
class PathProblem:
    """What a method solves: the limits along the path on its grid and the end speeds.

    ``pc``, ``fs``, ``sd_start``, ``sd_end`` are in the path's own units (messages, reports);
    the methods solve the same problem in normalised units (``scale``, ``npc``, ``nfs``: see
    :mod:`.scale`) and map the time law back.
    """

    model: object
    path: GeometricPath
    pc: PathConstraints            # the rows and speed bounds at the grid points
    fs: FeasibleSets               # the point-wise feasible sets of ṡ²
    sd_start: float
    sd_end: float
    which: list                    # the constraint names retime.constraints lists
    margin: float
    time_label: str                # "plan time" | "nominal time", for messages
    scale: Scale | None = None     # None: solve in the path's own units
    npc: PathConstraints | None = None   # pc in normalised units
    nfs: FeasibleSets | None = None      # fs in normalised units
    #: ṡ² (path units, on pc.s) about which linear damping d ṡ is linearised (the profile of
    #: an earlier solve); None: a first pass without damping gives it
    x_ref: np.ndarray | None = None

    def normalised(self):
        """(scale, pc, fs, sd_start, sd_end) as the methods solve them."""
        if self.scale is None:
            one = Scale(float(self.pc.s[0]), 1.0, 1.0)
            return one, replace(self.pc, s=self.pc.s - self.pc.s[0]), self.fs, self.sd_start, self.sd_end
        sc = self.scale
        return sc, self.npc, self.nfs, sc.speed(self.sd_start), sc.speed(self.sd_end)


def run_toppra(prob: PathProblem):
    """toppra; when its controllable sets run empty inside the path although every grid
    point alone is feasible (a discretisation artefact of its interpolation scheme seen on
    real arms: an SO-101 plan failed at 547 grid points and solved at 1000), the same
    problem goes to the path-following OCP, and only if that fails too is the path refused
    (with toppra's message, which names the point and the limit)."""
    try:
        return _run_toppra(prob)
    except InfeasiblePathError as exc:
        if getattr(exc, "interior", False):
            try:
                law, K, solve_s, stats = run_ocp(prob)
            except Exception:  # noqa: BLE001 - the OCP failed too: toppra's message stands
                raise exc from None
            stats = {**stats, "fallback": f"toppra: {str(exc).split(':')[0]}; solved by the "
                                          "path-following OCP"}
            return law, K, solve_s, stats
        raise


def _run_toppra(prob: PathProblem):
    from .toppra_method import solve_toppra
    sc, pc, _, sd0, sd1 = prob.normalised()
    # linear damping enters as d ṡ (not d ṡ²): pass 1 without it, pass 2 with its tangent
    # about the pass-1 profile (see PathConstraints.with_damping_about)
    passes = [pc] if pc.d is None else [pc.without_damping(), None]
    res, solve_s = None, 0.0
    x_ref = None
    if pc.d is not None and prob.x_ref is not None:     # an earlier solve's profile: one pass
        passes, x_ref = [None], np.asarray(prob.x_ref, float) / sc.c
    for pck in passes:
        pck = pck if pck is not None else pc.with_damping_about(res.x if res is not None else x_ref)
        res = solve_toppra(pck, sd0, sd1)
        solve_s += res.solve_s
        if not res.ok:
            _raise_uncontrollable(prob, sc.to_x(res.K), res.fail_index)
    law = TimeLaw(prob.pc.s, sc.to_x(res.x), sc.to_u(res.u), kind="const_accel")
    return law, sc.to_x(res.K), solve_s, {
        "toppra_return_code": res.code,
        "damping": ("none" if pc.d is None else "tangent about the previous solve"
                    if x_ref is not None else "tangent about pass 1"),
        "discretization": "interpolation", "solver_wrapper": "seidel",
        "time_unit_s": float(sc.T0)}


def run_ocp(prob: PathProblem):
    from .ocp_method import solve_ocp
    from .toppra_method import controllable_sets
    sc, pc, fs, sd0, sd1 = prob.normalised()
    path = prob.path
    jerk = mid = None
    line_why = None
    if "dddq" in prob.which:
        jl = prob.margin * np.asarray(prob.model.limits.dddq_max, float)
        if np.any(np.isfinite(jl)):
            got = _run_line(prob)
            if got[0] is not None:
                return got
            line_why = got[1]
            s = prob.pc.s
            jerk = sc.jerk_rows(jerk_rows(path, s, jl))
            s_mid = 0.5 * (s[:-1] + s[1:])
            mid = sc.constraints(build_constraints(prob.model, path, s_mid, prob.which,
                                                   prob.margin))
    res = solve_ocp(pc, fs, sd0, sd1, jerk=jerk, mid=mid)
    law = TimeLaw(prob.pc.s, sc.to_x(res.sd**2), sc.to_u(res.u), kind=res.kind, rest=res.rest)
    try:   # the controllable sets (under dq, ddq, tau; not jerk) for the phase-plane report
        K = sc.to_x(controllable_sets(pc.with_damping_about(res.sd**2), sd1))
    except Exception:  # noqa: BLE001 - a report aid only; never fails the stage
        K = np.full((pc.n, 2), np.nan)
    stats = {"ipopt_status": res.status, "iterations": res.iterations,
             "build_s": res.build_s, "time_law": res.kind,
             "jerk_limited": jerk is not None, "time_unit_s": float(sc.T0)}
    if line_why:
        stats["line"] = line_why
    return law, K, res.solve_s, stats


#: a row the straight-line law may leave by this much (relative) at a grid point before the
#: OCP is solved instead (the limits ruckig does not know: torques, tool forces)
LINE_ROW_TOL = 1e-6


def _run_line(prob: PathProblem):
    """The jerk-limited straight line by ruckig (:mod:`.line`): (law, K, solve_s, stats),
    or (None, why) when the path is no straight line, ruckig has no answer or the law leaves
    a row the axis limits do not cover (a torque: then the OCP decides)."""
    import time
    from .line import axis_limits, line_direction, solve_line
    pc = prob.pc
    d = line_direction(prob.path, pc.s)
    if d is None:
        return None, "not a straight line: the path-following OCP"
    t0 = time.perf_counter()
    vmax, amax, jmax = axis_limits(d, prob.model.limits, prob.which, prob.margin)
    law, stats = solve_line(d, pc.s, prob.sd_start, prob.sd_end, vmax, amax, jmax)
    solve_s = time.perf_counter() - t0
    if law is None:
        return None, stats["line"] + ": the path-following OCP"
    if pc.m:
        r, _ = row_ratios(pc, law.x, law.u)
        if np.max(r, initial=0.0) > 1.0 + LINE_ROW_TOL:
            i, k = np.unravel_index(int(np.argmax(r)), r.shape)
            return None, (f"straight line, but ruckig's motion leaves {pc.names[k]} by "
                          f"{100 * (r[i, k] - 1):.3g} % at s = {pc.s[i]:.6g}: the "
                          "path-following OCP")
    K = np.full((pc.n, 2), np.nan)       # no controllable sets: no phase-plane method ran
    return law, K, solve_s, {**stats, "time_law": law.kind, "jerk_limited": True,
                             "ruckig_s": solve_s}


METHODS: dict[str, Callable] = {"toppra": run_toppra, "ocp": run_ocp}
check_registry("retime.method", METHODS, RETIME_METHODS)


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
    kinds = sorted({b.split("[")[0] for b in str(binding).split("+") if "[" in b})
    what = (f"relax {' or '.join('limits.' + k for k in kinds)} ({binding}) there" if kinds
            else "relax the limits there")
    exc = InfeasiblePathError(
        f"path infeasible at {describe_point(pc, i, prob.time_label)}: no speed there can be "
        f"brought to the goal within the limits (controllable set empty; bound by {binding}, "
        f"max ṡ = {np.sqrt(max(fs.hi[i], 0)):.6g}); to change: {what}, raise retime.margin "
        f"(now {prob.margin:g}) or retime.gridpoints (now {pc.n} points on the path), or "
        "give a path that slows down there")
    exc.interior = True
    raise exc
