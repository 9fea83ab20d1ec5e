"""The retime stage: ``retime(problem, path=...)`` and its result :class:`Retimed`.

The stage builds the path (the plan's trajectory or a spline through the task's waypoints),
the limits along it on the grid (:mod:`.constraints`) and their point-wise feasible sets
(:mod:`.feasible`), runs the method the problem names (:mod:`.methods`), samples the time
law's motion at the output rate and re-evaluates every limit on check samples
``DENSE_FACTOR`` times denser than the grid (:mod:`.samples`); where one is exceeded it
refines the grid or backs the limit off and solves again (:func:`retime`).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError, InfeasiblePathError
from ..trajectory import Trajectory
from .constraints import (Q_OVERSHOOT_TOL, active_names, backed_off, build_constraints,
                          check_positions, describe_overshoot, position_overshoot)
from .dynamics import actuation_inverse
from .feasible import feasible_sets, raise_if_infeasible
from .jerk import rest_end_grid
from .methods import METHODS, PathProblem
from .path import GeometricPath, QuinticPath, TrajectoryPath, end_speeds, grid, task_force_fn, waypoint_path
from .samples import (EXCESS_NAMES, limit_ratios, motion_at, neighbour_windows, neighbours,
                      sample_excess, window_mean)
from .scale import Scale
from .timelaw import SHORT_INTERVAL, TimeLaw, check_times

DENSE_FACTOR = 10     # check samples per grid interval
#: a limit exceeded by more than this (relative) on the dense check is refined, then reported
DENSE_TOLERANCE = 0.01
REFINE_PASSES = 3     # re-solves with grid points added inside the intervals over the limit
BACKOFF_PASSES = 2    # then re-solves with the limit backed off at those intervals' ends
MAX_GRID_FACTOR = 4   # refinement stops adding points past this × retime.gridpoints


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
    ``stats``: JSON-serializable figures and timings ("dense_refine": the re-solves).
    ``dense_excess``: what is left over the limits on the dense check after the stage's own
    refinement (see :func:`retime`), one entry per limit and joint, worst first:
    ``{"limit": "tau"|"dq"|"ddq"|"jerk", "joint": name, "t": s, "excess": relative}``
    (0.824 = 82.4 % over margin × limit); empty when every limit holds within
    ``DENSE_TOLERANCE``.

    The trajectory's samples (and its ``dense`` sampler) carry q, q̇ of the time law exactly,
    q̈ as its mean over one sample period about each sample and τ the inverse dynamics of
    those (:func:`.samples.window_mean`): q̈ is the derivative of the stored q̇ and τ what
    the stored motion needs, also where the law's q̈ changes within a sample period.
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
    dense_excess: list = field(default_factory=list)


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
    for ``path: waypoints``.

    After each solve every limit is re-evaluated at DENSE_FACTOR instants per grid interval
    and on the output samples; where one is exceeded by more than DENSE_TOLERANCE the grid
    gets points inside the offending intervals and the path is solved again (up to
    REFINE_PASSES times), then the limit is backed off at those intervals' ends by the
    excess found (BACKOFF_PASSES times); what remains is ``Retimed.dense_excess``.  ``rate``: samples per second of the output trajectory (default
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
    which = list(spec.constraints)
    if spec.method == "ocp" and "dddq" in which:   # the jerk phases at rest ends resolved
        s = rest_end_grid(model, gpath, s, which, spec.margin, (sd_start == 0, sd_end == 0))
    timings["path_s"] = time.perf_counter() - t0

    Binv = None
    rows_f = speed_f = None         # the back-off factors on the grid (_back_off_factors)
    x_ref = None
    solve_s = 0.0
    refine = {"passes": 0, "points_added": 0, "backed_off_points": 0, "excess_first": None}
    kept = None                     # the last pass that solved
    for attempt in range(1 + REFINE_PASSES + BACKOFF_PASSES):
        try:
            t0 = time.perf_counter()
            pc = build_constraints(model, gpath, s, which, spec.margin)
            if attempt == 0:
                if pc.m == 0 and not np.any(np.isfinite(pc.x_max)):
                    raise ConfigError(f"nothing bounds the speed: constraints {which} have "
                                      "no finite limits on this model", "retime.constraints")
                from_plan = (spec.path == "plan" and (getattr(gpath.traj, "meta", None)
                                                      or {}).get("source") == "plan")
                # the planner's own path may leave a position limit between its knots by
                # what it reports (max_bound_violation): retimed, not refused; the
                # excursion is reported
                check_positions(model, pc, time_label,
                                tol=np.inf if from_plan else Q_OVERSHOOT_TOL)
                Binv = actuation_inverse(model) if model.nu == model.nq else None
            if rows_f is not None or speed_f is not None:
                pc = backed_off(pc, rows_f, speed_f)
            scale = Scale.estimate(pc)                   # solve in normalised units (see .scale)
            npc = scale.constraints(pc)
            nfs = feasible_sets(npc)
            fs = scale.sets(nfs)
            raise_if_infeasible(pc, fs, sd_start, sd_end, time_label)
            timings["constraints_s"] = timings.get("constraints_s", 0.0) + time.perf_counter() - t0

            prob = PathProblem(model, gpath, pc, fs, sd_start, sd_end, which, spec.margin,
                               time_label, scale=scale, npc=npc, nfs=nfs, x_ref=x_ref)
            t0 = time.perf_counter()
            law, K, solve_k, method_stats = METHODS[spec.method](prob)
            solve_s += solve_k
            timings["method_s"] = timings.get("method_s", 0.0) + time.perf_counter() - t0

            t0 = time.perf_counter()
            T = law.duration
            n_out = int(np.floor(T * rate + 1e-9)) + 1
            t_out = np.arange(n_out) / rate
            if t_out[-1] < T - 1e-12:
                t_out = np.append(t_out, T)
            # the output samples and the check samples in one call: every grid interval gets
            # DENSE_FACTOR check samples, the output samples inside it counting among them
            want_jerk = law.kind != "const_accel"
            t_dense = check_times(law, t_out, DENSE_FACTOR)
            t_all = np.concatenate([t_out, t_dense])
            dense = motion_at(prob, law, Binv, t_all, want_jerk=want_jerk)
            d = {k: v[:, :t_out.size] for k, v in dense.items()}
            # q̇ at the neighbours (the samples neighbour_windows names)
            v_nb = None if t_out.size < 2 else neighbours(d["dq"])
            d = window_mean(prob, law, Binv, d, *neighbour_windows(t_out, T), v=v_nb)
            timings["sample_s"] = timings.get("sample_s", 0.0) + time.perf_counter() - t0

            # where the limits are exceeded at an instant (dense) or on a stored sample (d)
            t0 = time.perf_counter()
            e_all, k_all, j_all = sample_excess(model, which, spec.margin, dense)
            e_out, k_out, j_out = sample_excess(model, which, spec.margin, d)
            worst = max(float(np.max(e_all, initial=-np.inf)),
                        float(np.max(e_out, initial=-np.inf)))
            ex = (None if worst <= DENSE_TOLERANCE else
                  _worst_per_interval(law.t_grid, np.concatenate([t_all, t_out]),
                                      np.concatenate([e_all, e_out]),
                                      np.concatenate([k_all, k_out]),
                                      np.concatenate([j_all, j_out])))
            timings["check_s"] = timings.get("check_s", 0.0) + time.perf_counter() - t0
        except (InfeasiblePathError, ValueError) as exc:
            if kept is None:
                raise
            # a refined or backed-off grid the method cannot solve: the last solution stands
            # (and its excess is reported)
            (s, pc, fs, prob, law, K, method_stats, T, t_out, want_jerk, dense, d, ex) = kept
            refine["stopped"] = f"re-solve failed: {exc}"[:300]
            break
        kept = (s, pc, fs, prob, law, K, method_stats, T, t_out, want_jerk, dense, d, ex)
        if refine["excess_first"] is None:
            refine["excess_first"] = max(worst, 0.0)
        bad = np.zeros(0, int) if ex is None else np.flatnonzero(ex[0] > DENSE_TOLERANCE)
        if bad.size == 0 or attempt == REFINE_PASSES + BACKOFF_PASSES:
            break
        refine["passes"] += 1
        x_ref_old = (law.s, law.x)
        refining = attempt < REFINE_PASSES and s.size < MAX_GRID_FACTOR * spec.gridpoints
        if refining:
            s_new = refine_grid(s, bad, ex[0], SHORT_INTERVAL)
            if s_new.size == s.size:          # nothing to split (short intervals only)
                refining = False
            else:
                refine["points_added"] += int(s_new.size - s.size)
                if rows_f is not None or speed_f is not None:
                    rows_f, speed_f = _carry(s, s_new, rows_f, speed_f)
                s = s_new
        if not refining:                      # back the limit off on the offending intervals
            rows_f, speed_f, nb = _back_off_factors(pc, s, bad, ex, rows_f, speed_f)
            if nb == 0:                       # (a jerk row: nothing here to back off)
                refine["passes"] -= 1
                break
            refine["backed_off_points"] += nb
        x_ref = np.interp(s, *x_ref_old)

    ratios = limit_ratios(model, which, spec.margin, dense)
    for k, r_ in limit_ratios(model, which, spec.margin, d).items():
        ratios[k] = max(ratios.get(k, 0.0), r_)
    max_violation = {k: max(0.0, r - 1.0) for k, r in ratios.items()}
    dense_excess = _dense_excess(model, law.t_grid, ex, DENSE_TOLERANCE)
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

    phase = {"s": s, "t": law.t_grid, "K": K, "mvc": np.sqrt(np.maximum(fs.hi, 0.0)),
             "sd": law.sd, "active": active}
    extra = {k: d[k] for k in ("s", "sd", "sdd", "f_env", "dddq") if k in d}
    meta = {"stage": "retime", "method": spec.method, "margin": spec.margin,
            "path": spec.path, "gridpoints": spec.gridpoints, "rate": rate,
            "constraints": which, "duration": T}
    def dense_fn(tq, _prob=prob, _law=law, _Binv=Binv, _h=1.0 / rate):
        tq = np.atleast_1d(np.asarray(tq, float)) - float(t_out[0])
        return window_mean(_prob, _law, _Binv, motion_at(_prob, _law, _Binv, tq),
                           *neighbour_windows(tq, _law.duration, _h))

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
             "gridpoints_used": int(s.size), "dense_refine": refine,
             "dense_excess": len(dense_excess)}
    if q_note:
        stats["q_excursion"] = q_note
    stats.update({k: (v if isinstance(v, (int, float, str, bool)) else str(v))
                  for k, v in method_stats.items()})
    return Retimed(trajectory=traj, duration=T, method=spec.method, solve_s=float(solve_s),
                   total_s=float(total_s), phase=phase, max_violation=max_violation,
                   stats=stats, law=law, dense_excess=dense_excess)


def _worst_per_interval(t_grid, t, e, kind, joint):
    """Per grid interval (N = t_grid.size − 1): the largest excess among the samples at the
    times t inside it, its limit, joint and time ((N,) each; −inf where no sample)."""
    N = t_grid.size - 1
    iv = np.clip(np.searchsorted(t_grid, t, side="right") - 1, 0, N - 1)
    E = np.full(N, -np.inf)
    np.maximum.at(E, iv, e)
    hit = np.flatnonzero(e >= E[iv])                 # the samples at their interval's max
    _, first = np.unique(iv[hit], return_index=True)
    w = hit[first]
    Kd = np.full(N, "", dtype=object)
    J = np.zeros(N, int)
    Tt = np.zeros(N)
    Kd[iv[w]], J[iv[w]], Tt[iv[w]] = kind[w], joint[w], t[w]
    return E, Kd, J, Tt


def refine_grid(s, bad, excess, short: float) -> np.ndarray:
    """``s`` with points added inside the intervals ``bad`` (excess ≥ 0 each): k equally
    spaced ones, k = ceil(√(excess / DENSE_TOLERANCE)) − 1 within 1..7 (an error O(Δ²)
    shrinks by (k + 1)²); an interval shorter than ``short`` × the median is left alone."""
    delta = np.diff(s)
    med = np.median(delta)
    add = []
    for i in bad:
        if delta[i] < short * med:
            continue
        k = int(np.clip(np.ceil(np.sqrt(max(excess[i], 0.0) / DENSE_TOLERANCE)) - 1, 1, 7))
        add.append(s[i] + delta[i] * np.arange(1, k + 1) / (k + 1))
    if not add:
        return s
    return np.unique(np.concatenate([s] + add))


def _carry(s_old, s_new, rows_f, speed_f):
    """Back-off factors on a refined grid: a new point takes the larger of its interval's."""
    left = np.clip(np.searchsorted(s_old, s_new, side="right") - 1, 0, s_old.size - 1)
    right = np.clip(np.searchsorted(s_old, s_new, side="left"), 0, s_old.size - 1)
    rf = None if rows_f is None else np.maximum(rows_f[left], rows_f[right])
    sf = None if speed_f is None else np.maximum(speed_f[left], speed_f[right])
    return rf, sf


def _back_off_factors(pc, s, bad, ex, rows_f, speed_f):
    """Multiply the back-off at both ends of each interval of ``bad`` by 1 + its excess,
    for the limit and joint found there; returns (rows_f, speed_f, points changed)."""
    E, Kd, J, _ = ex
    n = s.size
    rows_f = np.ones((n, pc.m)) if rows_f is None else rows_f.copy()
    speed_f = np.ones(n) if speed_f is None else speed_f.copy()
    col = {name: k for k, name in enumerate(pc.names)}
    changed = set()
    for i in bad:
        f = 1.0 + float(E[i])
        if Kd[i] == "dq":
            speed_f[[i, i + 1]] *= f
        elif f"{Kd[i]}[{J[i]}]" in col:
            k = col[f"{Kd[i]}[{J[i]}]"]
            for p in (i, i + 1):
                # never below what the row needs at rest (|C| / 0.95, C unscaled): a back-off
                # that leaves no speed at all would make the point infeasible
                c0 = abs(pc.C[p, k]) / rows_f[p, k]
                cap = 0.95 * pc.lim[k] / c0 if c0 > 0 else np.inf
                rows_f[p, k] = max(rows_f[p, k], min(rows_f[p, k] * f, cap))
        else:
            continue
        changed.update((int(i), int(i) + 1))
    return rows_f, speed_f, len(changed)


def _dense_excess(model, t_grid, ex, tol) -> list[dict]:
    """The intervals still over a limit by more than ``tol``: one entry per limit and joint
    (its worst), worst first (see ``Retimed.dense_excess``)."""
    if ex is None:
        return []
    E, Kd, J, Tt = ex
    worst = {}
    for i in np.flatnonzero(E > tol):
        key = (Kd[i], int(J[i]))
        if key not in worst or E[i] > worst[key][0]:
            worst[key] = (float(E[i]), float(Tt[i]))
    names = list(model.joint_names)
    out = [{"limit": EXCESS_NAMES.get(k, k),
            "joint": names[j] if j < len(names) else f"{k}[{j}]",
            "t": t, "excess": e} for (k, j), (e, t) in worst.items()]
    return sorted(out, key=lambda r: -r["excess"])
