"""The retime stage: the fastest time law s(t) along a fixed geometric path.

    r = retime(problem, path=plan.trajectory)      # problem.retime: method, path, gridpoints, ...
    r.trajectory        # Trajectory sampled at `rate` (q, dq, ddq, tau = actuator inputs)
    r.duration, r.phase, r.max_violation, r.stats

Along q = p(s) every limit is linear in (u = s̈, x = ṡ²):  |p'_j| ṡ ≤ v_j,
|p'_j u + p''_j x| ≤ a_j,  |a(s) u + b(s) x + c(s)| ≤ τ_max  (the path dynamics, from the
model's inverse dynamics with the tool force), each limit × ``margin``.  Two methods solve
the same discrete problem (see :data:`METHODS`):

* ``toppra``: TOPP-RA (Pham & Pham 2018): controllable sets backwards, a greedy forward pass;
* ``ocp``: a CasADi/Ipopt NLP in (s, ṡ, s̈), which also takes jerk limits.

The trajectory follows the constant-acceleration time law (or, with jerk limits, the C¹ one)
exactly, and the stage re-evaluates every limit on samples 10× denser than the grid
(``max_violation``), because the grid alone does not show what happens between its points.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..errors import ConfigError, InfeasiblePathError
from ..trajectory import Trajectory
from .constraints import (PathConstraints, active_names, actuation_inverse,
                          build_constraints, eval_piecewise_motion, eval_tau_gen, check_positions,
                          describe_point, feasible_sets, position_overshoot,
                          raise_if_infeasible)
from .path import GeometricPath, SplinePath, TrajectoryPath, end_speeds, task_force_fn, waypoint_path
from .timelaw import TimeLaw, check_times, joint_motion

__all__ = ["retime", "Retimed", "METHODS", "GeometricPath", "TrajectoryPath", "SplinePath",
           "TimeLaw", "DENSE_FACTOR"]

DENSE_FACTOR = 10     # check samples per grid interval
JERK_FRACTIONS = tuple(np.arange(1, 8) / 8)  # where inside each interval jerk rows also hold


@dataclass
class Retimed:
    """The outcome of the retime stage.

    ``phase`` (numpy arrays, N+1 = grid points): "s" grid; "K" (N+1, 2) controllable sets of
    ṡ² (lower, upper); "mvc" maximum velocity curve of ṡ (from the point-wise feasible sets,
    ignoring reachability); "sd" the chosen ṡ; "t" the time at each grid point; "active" the
    constraint at its limit at each point ("dq[1]", "tau[0]", ... or "").
    ``max_violation``: constraint -> max(0, max |value| / (margin × limit) − 1) on the dense
    samples, and "q" (when the path itself leaves a position limit by less than
    ``Q_OVERSHOOT_TOL`` of the joint's range) that excursion as a fraction of the range;
    ``stats``: JSON-serializable figures and timings.
    """

    trajectory: Trajectory
    duration: float
    method: str
    solve_s: float
    total_s: float
    phase: dict
    max_violation: dict
    stats: dict
    law: TimeLaw = field(repr=False, default=None)


# ---------------------------------------------------------------------------------------
@dataclass
class _Context:
    model: object
    path: GeometricPath
    pc: PathConstraints
    fs: object
    sd_start: float
    sd_end: float
    which: list
    margin: float
    time_label: str
    options: dict


def _solve_toppra(ctx: _Context):
    from .toppra_method import solve_toppra
    pc = ctx.pc
    # linear damping enters as d ṡ (not d ṡ²): pass 1 without it, pass 2 with its tangent
    # about the pass-1 profile (see PathConstraints.with_damping_about)
    passes = [pc] if pc.d is None else [pc.without_damping(), None]
    res, solve_s = None, 0.0
    for pck in passes:
        pck = pck if pck is not None else pc.with_damping_about(res.x)
        res = solve_toppra(pck, ctx.sd_start, ctx.sd_end)
        solve_s += res.solve_s
        if not res.ok:
            _raise_uncontrollable(ctx, res.K, res.fail_index)
    law = TimeLaw(pc.s, res.x, res.u, kind="const_accel")
    return law, res.K, solve_s, {"toppra_return_code": res.code,
                                 "damping": "tangent about pass 1" if pc.d is not None else "none",
                                 "discretization": "interpolation", "solver_wrapper": "seidel"}


def _solve_ocp(ctx: _Context):
    from .ocp_method import solve_ocp
    from .toppra_method import controllable_sets
    pc, path = ctx.pc, ctx.path
    jerk = None
    if "dddq" in ctx.which:
        jl = ctx.margin * np.asarray(ctx.model.limits.dddq_max, float)
        if np.any(np.isfinite(jl)):
            eps = 1e-6 * np.diff(pc.s)
            sl, sr = pc.s[:-1] + eps, pc.s[1:] - eps
            pl, pr = path.derivs(sl), path.derivs(sr)
            jerk = {"lim": jl, "dp_l": pl[1], "ddp_l": pl[2], "dddp_l": path.third(sl),
                    "dp_r": pr[1], "ddp_r": pr[2], "dddp_r": path.third(sr), "inner": []}
            # the jerk varies inside an interval (sdot grows from 0 near rest), and the third path derivative jumps
            # at the knots of a planned path: rows at fractions of every interval and on both
            # sides of every path knot that falls inside an interval
            N = pc.s.size - 1
            delta = np.diff(pc.s)
            for frac in JERK_FRACTIONS:
                si = pc.s[:-1] + frac * delta
                pi = path.derivs(si)
                jerk["inner"].append((np.arange(N), frac * delta, pi[1], pi[2], path.third(si)))
            knots = getattr(getattr(path, "traj", None), "t", None)
            if knots is not None:
                kn = np.asarray(knots, float)
                idx = np.clip(np.searchsorted(pc.s, kn, side="right") - 1, 0, N - 1)
                sig = kn - pc.s[idx]
                ok = (sig > 1e-9 * delta[idx]) & (sig < (1 - 1e-9) * delta[idx])
                idx, sig = idx[ok], sig[ok]
                if idx.size:
                    for side in (-1.0, 1.0):
                        e = side * 1e-7 * delta[idx]
                        si = pc.s[idx] + sig + e
                        pi = path.derivs(si)
                        h = 1e-7 * delta[idx]       # a one-sided third derivative on this side
                        p2a = path.derivs(si + side * h)[2]
                        p3 = (p2a - pi[2]) / (side * h)
                        jerk["inner"].append((idx, sig + e, pi[1], pi[2], p3))
    mid = None
    if jerk is not None:
        s_mid = 0.5 * (pc.s[:-1] + pc.s[1:])
        mid = build_constraints(ctx.model, path, s_mid, ctx.which, ctx.margin)
    res = solve_ocp(pc, ctx.fs, ctx.sd_start, ctx.sd_end, jerk=jerk,
                    options=ctx.options.get("ipopt"), mid=mid)
    law = TimeLaw(pc.s, res.sd**2, res.u, kind=res.kind)
    try:   # the controllable sets (under dq, ddq, tau; not jerk) for the phase-plane report
        K = controllable_sets(pc.with_damping_about(law.x), ctx.sd_end)
    except Exception:  # noqa: BLE001 - a report aid only; never fails the stage
        K = np.full((pc.n, 2), np.nan)
    return law, K, res.solve_s, {"ipopt_status": res.status, "iterations": res.iterations,
                                 "build_s": res.build_s, "time_law": res.kind,
                                 "jerk_limited": jerk is not None}


METHODS: dict[str, Callable] = {"toppra": _solve_toppra, "ocp": _solve_ocp}


def _raise_uncontrollable(ctx: _Context, K, i):
    pc = ctx.pc
    if i is None:
        lo, hi = K[0]
        raise InfeasiblePathError(
            f"path infeasible at its start, {describe_point(pc, 0, ctx.time_label)}: the start "
            f"speed ṡ = {ctx.sd_start:.6g} is outside the controllable range "
            f"[{np.sqrt(max(lo, 0)):.6g}, {np.sqrt(max(hi, 0)):.6g}] (from there the goal "
            "cannot be reached within the limits)")
    binding = ctx.fs.hi_by[i] or "the limits"
    raise InfeasiblePathError(
        f"path infeasible at {describe_point(pc, i, ctx.time_label)}: no speed there can be "
        f"brought to the goal within the limits (controllable set empty; bound by {binding}, "
        f"max ṡ = {np.sqrt(max(ctx.fs.hi[i], 0)):.6g})")


# ---------------------------------------------------------------------------------------
def _as_trajectory(path) -> Trajectory:
    if isinstance(path, Trajectory):
        return path
    traj = getattr(path, "trajectory", None)
    if isinstance(traj, Trajectory):
        return traj
    raise ConfigError(f"retime path: expected a Trajectory (or a Plan), got {type(path).__name__}")


def _evaluate(ctx: _Context, law: TimeLaw, Binv, t, want_jerk=False) -> dict:
    """Everything along the retimed motion at the times t (n,)."""
    s, sd, sdd, sddd = law.eval(t)
    model = ctx.model
    f = ctx.path.f_env(s)
    fz = None if f is None else np.asarray(f, float).reshape(model.tip_dim, s.size)
    pieces_of = getattr(ctx.path, "pieces", None)
    pieces = pieces_of(s) if pieces_of is not None and fz is None and not want_jerk else None
    if pieces is not None:
        # a piecewise-polynomial path (spline, trapezoidal or Hermite-Simpson plan): path,
        # joint motion and inverse dynamics in one pass over the samples
        q, dq, ddq, tau = eval_piecewise_motion(model, *pieces, sd, sdd)
        dddq = None
    else:
        q, dq, ddq, dddq = joint_motion(ctx.path, s, sd, sdd, sddd, want_jerk)
        tau = eval_tau_gen(model, q, dq, ddq, fz)
    if Binv is not None:
        tau = Binv @ tau
    elif model.nu != model.nq:
        tau = np.linalg.pinv(np.asarray(model.B, float)) @ tau   # best fit; not realisable
    out = {"q": q, "dq": dq, "ddq": ddq, "tau": tau, "s": s[None, :], "sd": sd[None, :],
           "sdd": sdd[None, :]}
    if f is not None:
        out["f_ee"] = fz
        out["f_env"] = fz
    if dddq is not None:
        out["dddq"] = dddq
    return out


def _max_scaled_abs(v: np.ndarray, inv: np.ndarray) -> float:
    """max over j, k of |v[j, k]| · inv[j], in v's memory order (the spline's samples are
    column-major: a per-row reduction there strides, ~10× slower for 7 rows)."""
    n = v.shape[1]
    if v.flags.f_contiguous:
        return float(np.max(np.abs(v.ravel(order="F")) * np.tile(inv, n)))
    if v.flags.c_contiguous:
        return float(np.max(np.abs(v.ravel()) * np.repeat(inv, n)))
    return float(np.max(np.abs(v) * inv[:, None]))


def _ratios(model, which, margin, d) -> dict:
    """constraint -> max |value| / (margin × limit) over the samples d."""
    lim = model.limits
    table = {"dq": (d["dq"], lim.dq_max), "ddq": (d["ddq"], lim.ddq_max),
             "tau": (d["tau"], lim.tau_max)}
    if "dddq" in d:
        table["dddq"] = (d["dddq"], lim.dddq_max)
    out = {}
    for name in which:
        if name not in table:
            continue
        v, L = table[name]
        L = margin * np.asarray(L, float)
        fin = np.isfinite(L)
        if not np.any(fin) or v.shape[0] != L.size:
            continue
        out[name] = _max_scaled_abs(v, np.where(fin, 1.0 / np.where(fin, L, 1.0), 0.0))
    return out


def retime(problem, model=None, path=None, rate=None) -> Retimed:
    """Run the retime stage of ``problem`` (its ``retime:`` section, defaults if absent).

    ``path``: the planned Trajectory (or the Plan) when ``retime.path`` is ``plan``; ignored
    for ``path: waypoints``.  ``rate``: samples per second of the output trajectory (default
    ``problem.track.rate``, else 1000 Hz).  Raises :class:`InfeasiblePathError` naming the grid
    point and the limit when no time law fits, ConfigError for an unusable set-up.
    """
    from ..problem import RetimeSpec
    t_start = time.perf_counter()
    spec = problem.retime if problem.retime is not None else RetimeSpec()
    if spec.method not in METHODS:
        raise ConfigError(f"unknown method {spec.method!r}; known: {', '.join(METHODS)}",
                          "retime.method")
    model = model if model is not None else problem.build_model()
    if rate is None:
        rate = float(problem.track.rate) if problem.track is not None else 1000.0
    if rate <= 0:
        raise ConfigError(f"rate must be > 0 Hz, got {rate}")
    timings = {}

    t0 = time.perf_counter()
    if spec.path == "plan":
        if path is None:
            raise ConfigError("path: plan needs the planned trajectory (retime(problem, "
                              "path=plan.trajectory))", "retime.path")
        traj = _as_trajectory(path)
        f_fn = None if "f_env" in traj.extra else task_force_fn(problem, model)
        gpath: GeometricPath = TrajectoryPath(traj, f_env_fn=f_fn)
        time_label = "plan time"
    else:
        gpath = waypoint_path(problem, model)
        time_label = "nominal time"
    if gpath.nq != model.nq:
        raise ConfigError(f"retime path has {gpath.nq} joints, the model {model.nq}")
    sd_start, sd_end = end_speeds(problem, gpath)
    s = np.linspace(gpath.s0, gpath.s1, spec.gridpoints)
    timings["path_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    which = list(spec.constraints)
    pc = build_constraints(model, gpath, s, which, spec.margin)
    if pc.m == 0 and not np.any(np.isfinite(pc.x_max)):
        raise ConfigError(f"nothing bounds the speed: constraints {which} have no finite "
                          "limits on this model", "retime.constraints")
    check_positions(model, pc, time_label)
    fs = feasible_sets(pc)
    raise_if_infeasible(pc, fs, sd_start, sd_end, time_label)
    Binv = actuation_inverse(model) if model.nu == model.nq else None
    timings["constraints_s"] = time.perf_counter() - t0

    ctx = _Context(model, gpath, pc, fs, sd_start, sd_end, which, spec.margin, time_label, {})
    t0 = time.perf_counter()
    law, K, solve_s, method_stats = METHODS[spec.method](ctx)
    timings["method_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    T = law.duration
    n_out = int(np.floor(T * rate + 1e-9)) + 1
    t_out = np.arange(n_out) / rate
    if t_out[-1] < T - 1e-12:
        t_out = np.append(t_out, T)
    # the output samples and the check samples in one call: every grid interval gets
    # DENSE_FACTOR check samples, the output samples inside it counting among them
    want_jerk = law.kind == "c1_quadratic"
    t_dense = check_times(law, t_out, DENSE_FACTOR)
    dense = _evaluate(ctx, law, Binv, np.concatenate([t_out, t_dense]), want_jerk=want_jerk)
    d = {k: v[:, :t_out.size] for k, v in dense.items()}
    timings["sample_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    ratios = _ratios(model, which, spec.margin, dense)
    max_violation = {k: max(0.0, r - 1.0) for k, r in ratios.items()}
    q_over = position_overshoot(model, dense["q"])[0]
    if q_over > 0:       # the path's own excursion past a position limit, × the joint's range
        max_violation["q"] = q_over
    x = law.x
    if law.kind == "const_accel":
        u_l = np.append(law.u, law.u[-1])
        u_r = np.insert(law.u, 0, law.u[0])
    else:
        u_l = u_r = law.u
    active = active_names(pc, x, u_l, u_r)
    timings["check_s"] = time.perf_counter() - t0

    phase = {"s": s, "t": law.t_grid, "K": K, "mvc": np.sqrt(np.maximum(fs.hi, 0.0)),
             "sd": law.sd, "active": active}
    extra = {k: d[k] for k in ("s", "sd", "sdd", "f_env", "dddq") if k in d}
    meta = {"stage": "retime", "method": spec.method, "margin": spec.margin,
            "path": spec.path, "gridpoints": spec.gridpoints, "rate": rate,
            "constraints": which, "duration": T}
    def dense_fn(tq, _ctx=ctx, _law=law, _Binv=Binv):
        tq = np.atleast_1d(np.asarray(tq, float)) - float(t_out[0])
        return _evaluate(_ctx, _law, _Binv, tq)

    traj = Trajectory(t_out, d["q"], d["dq"], d["ddq"], d["tau"], f_ee=d.get("f_ee"),
                      extra=extra, meta=meta, dense=dense_fn)
    total_s = time.perf_counter() - t_start
    counts = {}
    for a in active:
        if a:
            kind = a.split("[")[0]
            counts[kind] = counts.get(kind, 0) + 1
    stats = {"method": spec.method, "path": spec.path, "gridpoints": int(spec.gridpoints),
             "margin": float(spec.margin), "constraints": which, "duration": float(T),
             "sd_start": float(sd_start), "sd_end": float(sd_end),
             "solve_s": float(solve_s), "total_s": float(total_s),
             "timings": {k: float(v) for k, v in timings.items()},
             "rate": float(rate), "samples": int(t_out.size),
             "dense_samples": int(dense["q"].shape[1]),
             "max_ratio": ratios, "max_violation": max_violation,
             "active_counts": counts, "time_law": law.kind}
    stats.update({k: (v if isinstance(v, (int, float, str, bool)) else str(v))
                  for k, v in method_stats.items()})
    return Retimed(trajectory=traj, duration=T, method=spec.method, solve_s=float(solve_s),
                   total_s=float(total_s), phase=phase, max_violation=max_violation,
                   stats=stats, law=law)
