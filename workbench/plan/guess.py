"""Where a solve starts: the linear guess, a given Trajectory or Plan sampled onto the
points, the toppra guess, a guess file.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..trajectory import Trajectory
from .nlp import TranscribedNLP
from .result import Plan


def task_ends(ocp) -> tuple[np.ndarray, np.ndarray, list]:
    """The start and goal positions (a free end takes the other's value; both free: the
    middle of the position limits) and the joint-space waypoints [(t, q)], sorted."""
    lim, task = ocp.limits, ocp.task
    both = np.isfinite(lim.q_lower) & np.isfinite(lim.q_upper)
    mid = np.zeros(ocp.nq)
    mid[both] = 0.5 * (lim.q_lower[both] + lim.q_upper[both])
    qs = np.asarray(task.start.q, float) if task.start.q is not None else None
    qg = np.asarray(task.goal.q, float) if task.goal.q is not None else None
    if qs is None and qg is None:
        qs = qg = mid
    elif qs is None:
        qs = qg
    elif qg is None:
        qg = qs
    wps = sorted([(w.t, np.asarray(w.q, float)) for w in task.waypoints if w.q is not None],
                 key=lambda a: a[0])
    return qs, qg, wps


def _rest_to_rest_time(d: float, v: float, a: float) -> float:
    """The least time to move d from rest to rest with |q̇| ≤ v, |q̈| ≤ a (either inf)."""
    if d <= 0:
        return 0.0
    if not np.isfinite(a):
        return d / v if np.isfinite(v) else 0.0
    if not np.isfinite(v) or d <= v * v / a:
        return 2.0 * np.sqrt(d / a)
    return d / v + v / a


def check_reachable(ocp) -> None:
    """Refuse, before anything is built, a task no plan can meet: a joint that must move
    further between two timed points (start, joint-space waypoints, goal) than its speed
    limit allows in the time between them (and, from rest to rest, its acceleration limit).
    The message names the joint, the distance, the least time and what to change."""
    task = ocp.task
    if task.start.q is None or task.goal.q is None:
        return
    lim = ocp.limits
    v = np.asarray(lim.dq_max, float)
    a = np.asarray(lim.ddq_max, float)
    if not np.any(np.isfinite(v)) and not np.any(np.isfinite(a)):
        return
    qs, qg, wps = task_ends(ocp)
    T = float(ocp.T_bounds[1])
    pts = [(0.0, qs)] + [(float(t), q) for t, q in wps if 0.0 < float(t) < T] + [(T, qg)]
    rest = lambda st: st.dq is None or not np.any(np.asarray(st.dq, float))  # noqa: E731
    whole = len(pts) == 2 and rest(task.start) and rest(task.goal)
    names = list(getattr(ocp.model, "joint_names", None) or [])
    worst = None
    for (t0, q0), (t1, q1) in zip(pts[:-1], pts[1:]):
        d = np.abs(np.asarray(q1, float) - np.asarray(q0, float))
        for i in range(ocp.nq):
            need = (_rest_to_rest_time(d[i], v[i], a[i]) if whole
                    else (d[i] / v[i] if np.isfinite(v[i]) else 0.0))
            short = need - (t1 - t0)
            if short > 1e-9 * max(1.0, need) and (worst is None or short > worst[0]):
                worst = (short, i, t0, t1, d[i], need)
    if worst is None:
        return
    _, i, t0, t1, d, need = worst
    name = names[i] if i < len(names) else f"q[{i}]"
    what = "speed limit" + (" and acceleration limit" if whole and np.isfinite(a[i]) else "")
    span = ("from task.start to task.goal" if (t0 == 0.0 and t1 == T)
            else f"between t = {t0:g} s and t = {t1:g} s")
    lims = f"|dq| <= {v[i]:g}" + (f", |ddq| <= {a[i]:g}" if whole and np.isfinite(a[i]) else "")
    if ocp.free_time:
        key, fix = "task.duration.max", f"raise task.duration.max to at least {need * 1.01:.3g} s"
    elif t0 == 0.0 and t1 == T:
        key, fix = "task.duration", (f"raise task.duration to at least {need * 1.01:.3g} s, or "
                                     "make it free (task.duration: {free: true})")
    else:
        key, fix = "task.waypoints", "move the waypoints' times apart"
    raise ConfigError(
        f"joint '{name}' must move {d:.4g} rad {span} ({t1 - t0:g} s), but its {what} "
        f"({lims}; limits.dq.max / limits.ddq.max or the URDF) needs at least {need:.4g} s: "
        f"no plan can meet the task; {fix}, or raise the limit", key)


def check_holdable(ocp) -> None:
    """Refuse, before the plan, an end pose at rest whose gravity torque exceeds the torque
    limit the plan (τ_max) or the retimer (``retime.margin`` × τ_max, with ``tau`` among
    ``retime.constraints``) will hold it to: no motion can start or end there. Skipped
    with a tool load or contact (their forces change the holding torque)."""
    task, problem = ocp.task, ocp.problem
    if task.ee_load is not None or task.contact is not None or ocp.nu != ocp.nq:
        return
    B = np.asarray(ocp.model.B, float)
    if not np.allclose(B, np.eye(ocp.nq)):
        return
    tmax = np.asarray(ocp.limits.tau_max, float)
    if not np.any(np.isfinite(tmax)):
        return
    rt = getattr(problem, "retime", None)
    margin, key = 1.0, "limits.tau.max"
    if rt is not None and "tau" in list(rt.constraints or []):
        margin, key = float(rt.margin), "retime.margin"
    for which, st in (("task.start", task.start), ("task.goal", task.goal)):
        if st.q is None or (st.dq is not None and np.any(np.asarray(st.dq, float))):
            continue
        q = np.broadcast_to(np.asarray(st.q, float), (ocp.nq,))
        g = np.abs(np.asarray(ocp.model.g(q), float).ravel())
        over = g - margin * tmax
        i = int(np.argmax(over))
        if over[i] > 1e-9 * max(1.0, tmax[i]):
            names = list(ocp.model.joint_names or [])
            name = names[i] if i < len(names) else f"q[{i}]"
            held = (f"the retimer's {margin:g} × {tmax[i]:g} = {margin * tmax[i]:.4g}"
                    if margin < 1 else f"its limit {tmax[i]:.4g}")
            raise ConfigError(
                f"holding {which}.q at rest needs |tau| = {g[i]:.4g} on joint '{name}' "
                f"(gravity alone), beyond {held} (Coulomb friction reserved): no motion "
                f"can start or end there; move {which}.q, raise limits.tau.max"
                + (", or raise retime.margin" if margin < 1 else ""), key)


def linear_guess(nlp: TranscribedNLP) -> tuple[dict, float]:
    """q linear from start to goal (a free end takes the other's value), q̇ its slope,
    q̈ = 0, τ the least-squares B τ = g(q) + ... (gravity compensation)."""
    ocp = nlp.ocp
    nq = ocp.nq
    qs, qg, wps = task_ends(ocp)
    T = ocp.T_guess
    s = nlp.s_points
    q = qs[:, None] + (qg - qs)[:, None] * s[None, :]
    # waypoints in q: piecewise linear through them
    if wps:
        tt = np.array([0.0] + [w[0] for w in wps] + [T])
        qq = np.column_stack([qs] + [w[1] for w in wps] + [qg])
        q = np.vstack([np.interp(s * T, tt, qq[i]) for i in range(nq)])
    dq = np.gradient(q, s * T, axis=1) if nlp.P > 1 else np.zeros_like(q)
    ddq = np.zeros_like(q)
    return complete_tau(nlp, {"q": q, "dq": dq, "ddq": ddq}), T


def complete_tau(nlp: TranscribedNLP, pts: dict) -> dict:
    """Fill τ (least squares of B τ = ID(q, q̇, q̈) − Jᵀ f_env) when it is missing."""
    if pts.get("tau") is None:
        ocp = nlp.ocp
        gen = np.array(ocp.dyn.res_fn(pts["q"], pts["dq"], pts["ddq"],
                                      np.zeros((ocp.nu, pts["q"].shape[1])), nlp.E))
        tau = np.linalg.lstsq(ocp.model.B, gen, rcond=None)[0]
        lim = ocp.limits.tau_max[:, None]
        pts["tau"] = np.clip(tau, -lim, lim)
    return pts


def guess_from(nlp: TranscribedNLP, guess) -> tuple[dict, float]:
    """Per-point values from a Trajectory or Plan (time scaled onto this duration)."""
    ocp = nlp.ocp
    if isinstance(guess, Plan):
        traj, Tg = guess.trajectory, guess.T
    elif isinstance(guess, Trajectory):
        traj, Tg = guess, guess.duration
    else:
        raise ConfigError(f"a guess is a Trajectory, a Plan or a file path, got "
                          f"{type(guess).__name__}", "plan.guess")
    T = float(np.clip(Tg, *ocp.T_bounds)) if ocp.free_time else ocp.T_guess
    tq = traj.t[0] + nlp.s_points * traj.duration
    smp = traj.sample(tq)
    scale = traj.duration / T if T > 0 else 1.0
    q = smp.q
    dq = smp.dq * scale
    ddq = smp.ddq * scale**2 if smp.ddq is not None else np.gradient(dq, nlp.s_points * T, axis=1)
    tau = smp.tau if (smp.tau is not None and smp.tau.shape[0] == ocp.nu and scale == 1.0) else None
    return complete_tau(nlp, {"q": q, "dq": dq, "ddq": ddq, "tau": tau}), T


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


def resolve_guess(problem, guess):
    """The guess :func:`~.solve.plan` starts from: None (linear), a Trajectory or a Plan;
    ``guess`` None takes ``problem.plan.guess`` (``linear``, ``toppra`` or a file)."""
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
