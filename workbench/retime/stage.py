"""The retime stage: ``retime(problem, path=...)`` and its result :class:`Retimed`.

The stage builds the path (the plan's trajectory or a spline through the task's waypoints),
the limits along it on the grid (:mod:`.constraints`) and their point-wise feasible sets
(:mod:`.feasible`), runs the method the problem names (:mod:`.methods`), samples the time
law's motion at the output rate and re-evaluates every limit on check samples
``DENSE_FACTOR`` times denser than the grid (:mod:`.samples`).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from ..trajectory import Trajectory
from .constraints import (Q_OVERSHOOT_TOL, active_names, build_constraints, check_positions,
                          describe_overshoot, position_overshoot)
from .dynamics import actuation_inverse
from .feasible import feasible_sets, raise_if_infeasible
from .methods import METHODS, PathProblem
from .path import GeometricPath, QuinticPath, TrajectoryPath, end_speeds, grid, task_force_fn, waypoint_path
from .samples import limit_ratios, motion_at
from .scale import Scale
from .timelaw import TimeLaw, check_times

DENSE_FACTOR = 10     # check samples per grid interval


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


def _as_trajectory(path) -> Trajectory:
    if isinstance(path, Trajectory):
        return path
    traj = getattr(path, "trajectory", None)
    if isinstance(traj, Trajectory):
        return traj
    raise ConfigError(f"retime path: expected a Trajectory (or a Plan), got {type(path).__name__}")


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
    model = model.friction_reserve()     # Coulomb friction as a torque reserve, as the plan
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
        # jerk limits need a bounded p''': the C² quintic through the plan's knots
        gpath: GeometricPath = (QuinticPath(traj, f_env_fn=f_fn)
                                if "dddq" in spec.constraints and traj.ddq is not None
                                else TrajectoryPath(traj, f_env_fn=f_fn))
        time_label = "plan time"
    else:
        gpath = waypoint_path(problem, model)
        time_label = "nominal time"
    if gpath.nq != model.nq:
        raise ConfigError(f"retime path has {gpath.nq} joints, the model {model.nq}")
    sd_start, sd_end = end_speeds(problem, gpath)
    s = grid(gpath, spec.gridpoints)
    timings["path_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    which = list(spec.constraints)
    pc = build_constraints(model, gpath, s, which, spec.margin)
    if pc.m == 0 and not np.any(np.isfinite(pc.x_max)):
        raise ConfigError(f"nothing bounds the speed: constraints {which} have no finite "
                          "limits on this model", "retime.constraints")
    from_plan = (spec.path == "plan"
                 and (getattr(gpath.traj, "meta", None) or {}).get("source") == "plan")
    # the planner's own path may leave a position limit between its knots by what it
    # reports (max_bound_violation): retimed, not refused; the excursion is reported below
    check_positions(model, pc, time_label, tol=np.inf if from_plan else Q_OVERSHOOT_TOL)
    scale = Scale.estimate(pc)                   # solve in normalised units (see .scale)
    npc = scale.constraints(pc)
    nfs = feasible_sets(npc)
    fs = scale.sets(nfs)
    raise_if_infeasible(pc, fs, sd_start, sd_end, time_label)
    Binv = actuation_inverse(model) if model.nu == model.nq else None
    timings["constraints_s"] = time.perf_counter() - t0

    prob = PathProblem(model, gpath, pc, fs, sd_start, sd_end, which, spec.margin, time_label,
                       scale=scale, npc=npc, nfs=nfs)
    t0 = time.perf_counter()
    law, K, solve_s, method_stats = METHODS[spec.method](prob)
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
    dense = motion_at(prob, law, Binv, np.concatenate([t_out, t_dense]), want_jerk=want_jerk)
    d = {k: v[:, :t_out.size] for k, v in dense.items()}
    timings["sample_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    ratios = limit_ratios(model, which, spec.margin, dense)
    max_violation = {k: max(0.0, r - 1.0) for k, r in ratios.items()}
    q_over, qj, qi = position_overshoot(model, dense["q"])
    q_note = None
    if q_over > 0:       # the path's own excursion past a position limit, × the joint's range
        max_violation["q"] = q_over
        q_note = describe_overshoot(model, dense["q"], qj, qi, float(dense["s"][0, qi]),
                                    time_label)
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
    def dense_fn(tq, _prob=prob, _law=law, _Binv=Binv):
        tq = np.atleast_1d(np.asarray(tq, float)) - float(t_out[0])
        return motion_at(_prob, _law, _Binv, tq)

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
             "active_counts": counts, "time_law": law.kind,
             "gridpoints_used": int(s.size)}
    if q_note:
        stats["q_excursion"] = q_note
    stats.update({k: (v if isinstance(v, (int, float, str, bool)) else str(v))
                  for k, v in method_stats.items()})
    return Retimed(trajectory=traj, duration=T, method=spec.method, solve_s=float(solve_s),
                   total_s=float(total_s), phase=phase, max_violation=max_violation,
                   stats=stats, law=law)
