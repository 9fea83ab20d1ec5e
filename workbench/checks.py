"""The design-review verdict: the checks a problem names and the limits its model has, each
against its limit.

    evaluate_checks(problem, plan=p, tracked=traj, retimed=r) -> {name: {value, limit, passed,
                                                          where, when, detail, checked}}

* ``max_tracking_error``: max over ticks and joints of |q − q_ref| (rad or m);
* ``max_final_error``: max over joints of |q − q_ref| at the last tick (rad or m): the end
  of ``track.settle``, the final reference held; ``when`` is that tick's time, ``detail``
  gives each joint's error there, the joint speeds and whether the error still grew over
  the last tenth of the settle;
* ``max_tau_ratio``: max over ticks and actuators of |τ_cmd,i| / τ_max,i (the tracked run; else
  the retimed, else the planned τ), τ_cmd being what the
  controller asked for before the actuator saturated it;
* ``max_ee_force``: the largest tool force in simulation, max over ticks of the larger of
  |f_ee| (true) and |f̂| (the Jᵀ read-back); ``where`` says which;
* ``max_defect``: the plan's collocation defect after the solve;
* ``min_position_margin`` (rad or m, at least): the smallest distance to a position limit
  (lower or upper) over the tracked, else the retimed, else the planned trajectory;
* ``max_dq_ratio``: max over samples and joints of |q̇_i| / q̇_max,i (same trajectory); the two
  ratios pass up to :data:`RATIO_RTOL` (1e-6, the solver's tolerance) over their limit, and
  say so;
* ``press_force_tolerance`` (N): max |f·n − target| over the press window of
  ``task.contact.press`` from ``start + checks.press_settle`` to ``end`` (f the true tool
  force where simulated, else its Jᵀ estimate; n the surface normal);
* ``min_clearance`` (m, at least): the smallest distance of the tool point to every obstacle
  (to its surface) and to the contact surface outside the press window (widened by
  ``press_settle`` either side, for the approach and the lift-off).

:func:`margins` measures every trajectory's margins to its limits for the report and
``metrics["margins"]``.

Every limit the model has is checked unless the file turns the check off
(:data:`DEFAULT_CHECKS`): ``min_position_margin`` at 0 with position limits,
``max_dq_ratio`` at 1 with speed limits, ``max_tau_ratio`` at 1 with torque limits,
``max_ee_force`` at ``limits.ee_force.max`` where there is such a limit, and
``min_clearance`` at ``model.collision.min_distance`` with link geometry (at the tool's
margin, 0, with obstacles or a contact surface only). ``checks.<name>: off`` turns one off.

A check that does not apply (the model has no such limit, the file turns it off, a default
check without its input) is listed as *not checked*: ``checked`` False, ``value`` NaN,
``passed`` True (it never fails a run) and a ``detail`` ``"not checked: <why>"``. A check
the file asks for whose input is missing (no plan, no tracking run, no tool) is reported as
not evaluated: ``passed`` False, ``value`` NaN and a ``detail`` saying why. Every verdict
has ``checked`` (True for a measured one). Values are plain floats (JSON-serialisable);
``when`` is in seconds (NaN when it does not apply).
"""
from __future__ import annotations

import math

import numpy as np

from .choices import CHECKS  # the names of the checks (the fields of ChecksSpec)
from .track.simulate import SV_EPS


#: the checks of the limits a model has: on unless the file turns them off (``off``)
DEFAULT_CHECKS = ("min_position_margin", "max_dq_ratio", "max_tau_ratio", "max_ee_force",
                  "min_clearance")


#: a ratio to a limit (|q̇| / q̇_max, |τ| / τ_max) passes up to this far (relative) over its
#: limit: the solver's own tolerance (a plan on its limit sits ~1e-8 over it); beyond, it fails
RATIO_RTOL = 1e-6


def _verdict(value, limit, where="", when=math.nan, detail="", rtol=0.0) -> dict:
    value = float(value)
    ok = bool(np.isfinite(value) and value <= limit * (1.0 + rtol))
    if ok and value > limit:
        detail += (f"; {value - limit:.2g} over the limit, within the solver's tolerance "
                   f"({rtol:g} of it)")
    return {"value": value, "limit": float(limit), "passed": ok,
            "where": str(where), "when": float(when), "detail": detail, "checked": True}


def _not_evaluated(limit, why: str) -> dict:
    return {"value": math.nan, "limit": float(limit), "passed": False, "where": "",
            "when": math.nan, "detail": f"not evaluated: {why}", "checked": True}


def _has_position_limits(bounds) -> bool:
    return bool(np.isfinite(np.asarray(bounds.q_lower, float)).any()
                or np.isfinite(np.asarray(bounds.q_upper, float)).any())


def _has_speed_limits(bounds) -> bool:
    dqm = np.asarray(bounds.dq_max, float)
    return bool((np.isfinite(dqm) & (dqm > 0)).any())


def _has_torque_limits(bounds) -> bool:
    return bool(np.isfinite(np.asarray(bounds.tau_max, float)).any())


def not_checked(limit, why: str) -> dict:
    """A check that does not apply: listed, never failing (``passed`` True), never measured."""
    lim = math.nan if limit is None else float(limit)
    return {"value": math.nan, "limit": lim, "passed": True, "where": "", "when": math.nan,
            "detail": f"not checked: {why}", "checked": False}


def is_checked(verdict: dict) -> bool:
    """Whether a verdict was measured (``checked`` True, or absent: older run folders)."""
    return bool(verdict.get("checked", True))


def _traj(tracked):
    return getattr(tracked, "trajectory", tracked)


def _argmax2(a: np.ndarray) -> tuple[int, int]:
    a = np.where(np.isfinite(a), a, np.inf)
    i, k = np.unravel_index(int(np.argmax(a)), a.shape)
    return int(i), int(k)


def _tracking_errors(limit, tracked, model):
    """(trajectory, |q - q_ref| (nq, K), joint names), or the not-evaluated verdict."""
    traj = _traj(tracked)
    if traj is None:
        return _not_evaluated(limit, "no tracking simulation (no track: section)")
    if "q_ref" not in traj.extra:
        return _not_evaluated(limit, "the tracked trajectory has no q_ref")
    names = model.joint_names if model is not None else [f"q{j + 1}" for j in range(traj.nq)]
    return traj, np.abs(traj.q - traj.extra["q_ref"]), names


def check_tracking_error(limit, tracked, model) -> dict:
    got = _tracking_errors(limit, tracked, model)
    if isinstance(got, dict):
        return got
    traj, err, names = got
    i, k = _argmax2(err)
    v = err[i, k] if np.all(np.isfinite(err)) else math.inf
    detail = (f"|q - q_ref| of {names[i]} = {v:.4g} at t = {traj.t[k]:.4g} s; "
              f"max per joint: " + ", ".join(f"{n} {e:.3g}" for n, e in
                                              zip(names, np.nanmax(err, axis=1))))
    if not np.isfinite(v):
        detail = "the simulation diverged; " + detail
    return _verdict(v, limit, names[i], traj.t[k], detail)


def check_final_error(limit, tracked, model) -> dict:
    got = _tracking_errors(limit, tracked, model)
    if isinstance(got, dict):
        return got
    traj, err, names = got
    last = err[:, -1]
    t_end = float(traj.t[-1])
    settle = float(traj.meta.get("settle_s", 0.0) or 0.0)
    if not np.all(np.isfinite(last)):
        return _verdict(math.inf, limit, "", t_end,
                        "the simulation diverged before the end of the settle")
    i = int(np.argmax(last))
    v = float(last[i])
    detail = (f"|q - q_ref| of {names[i]} = {v:.4g} at t = {t_end:.4g} s, after "
              f"{settle:.3g} s holding the final reference; per joint: "
              + ", ".join(f"{n} {e:.3g}" for n, e in zip(names, last)))
    speed = np.abs(traj.dq[:, -1])
    detail += f"; max |dq| there {float(speed.max()):.3g}"
    # still growing? compare with the error a tenth of the settle (or 10 ticks) before
    k0 = int(np.searchsorted(traj.t, t_end - max(0.1 * settle, 0.0), side="left"))
    k0 = min(k0, traj.t.size - 2) if traj.t.size > 1 else 0
    k0 = max(0, min(k0, traj.t.size - 11)) if settle <= 0 else k0
    before = float(err[i, k0])
    if traj.t.size > 1 and v > before * (1 + 1e-6) and v > 1e-12:
        detail += (f"; still growing ({before:.3g} at t = {traj.t[k0]:.4g} s)")
    return _verdict(v, limit, names[i], t_end, detail)


def check_tau_ratio(limit, tracked, model, bounds, trajs=None) -> dict:
    """max |τ| / τ_max over the tracked run's τ_cmd, else the retimed, else the plan's τ
    (``trajs``: the trajectories by name; ``tracked`` alone: the tracked run only)."""
    if not _has_torque_limits(bounds):
        return not_checked(limit, "the model has no torque limits")
    tmax = np.asarray(bounds.tau_max, float)
    name, traj = _pick(dict(trajs or {}, tracked=tracked))
    if traj is None or traj.tau is None:
        return _not_evaluated(limit, "no tracking simulation (no track: section)")
    tau = traj.extra.get("tau_cmd", traj.tau)
    ratio = np.abs(tau) / tmax[:, None]
    i, k = _argmax2(ratio)
    v = ratio[i, k] if np.all(np.isfinite(ratio[np.isfinite(tmax)])) else math.inf
    if model is not None:
        act = model.actuated
        names = [model.joint_names[j] for j in act] if len(act) == tau.shape[0] else [
            f"u{j + 1}" for j in range(tau.shape[0])]
    else:
        names = [f"u{j + 1}" for j in range(tau.shape[0])]
    sat = int(np.sum(np.any(ratio > 1.0, axis=0)))
    what = "|tau_cmd| / tau_max" if name == "tracked" else f"{name} trajectory: |tau| / tau_max"
    detail = (f"{what} of {names[i]} = {v:.4g} ({tau[i, k]:.4g} of "
              f"{tmax[i]:.4g}) at t = {traj.t[k]:.4g} s; {sat} "
              f"{'ticks' if name == 'tracked' else 'samples'} beyond the limit")
    return _verdict(v, limit, names[i], traj.t[k], detail, rtol=RATIO_RTOL)


def check_ee_force(limit, tracked) -> dict:
    traj = _traj(tracked)
    if traj is None:
        return _not_evaluated(limit, "no tracking simulation (no track: section)")
    if traj.f_ee is None:
        return _not_evaluated(limit, "the model has no tool (tip), so no tool force")
    f_true = np.linalg.norm(traj.f_ee, axis=0)
    f_hat = np.linalg.norm(traj.f_ee_hat, axis=0) if traj.f_ee_hat is not None else np.zeros_like(
        f_true)
    kt, kh = int(np.nanargmax(f_true)), int(np.nanargmax(f_hat))
    vt, vh = float(f_true[kt]), float(f_hat[kh])
    where, k, v = (("tool force (true)", kt, vt) if vt >= vh
                   else ("tool force (J^T estimate)", kh, vh))
    detail = (f"true |f_ee| max {vt:.4g} N at t = {traj.t[kt]:.4g} s; J^T estimate |f_ee_hat| "
              f"max {vh:.4g} N at t = {traj.t[kh]:.4g} s")
    sv = traj.extra.get("sv")
    if sv is not None and sv.size:
        smin = np.nanmin(sv, axis=0)
        near = int(np.sum(smin < SV_EPS))
        if near:
            j = int(np.nanargmin(smin))
            detail += (f"; J near-singular on {near} ticks (smallest singular value "
                       f"{smin[j]:.3g} at t = {traj.t[j]:.4g} s): the estimate is damped there")
    if not (np.all(np.isfinite(f_true)) and np.all(np.isfinite(f_hat))):
        v = math.inf
        detail = "the simulation diverged; " + detail
    return _verdict(v, limit, where, traj.t[k], detail)


def check_defect(limit, plan) -> dict:
    if plan is None:
        return _not_evaluated(limit, "no plan")
    d = getattr(plan, "max_defect", None)
    if d is None or not np.isfinite(d):
        return _not_evaluated(limit, "the plan reports no collocation defect")
    return _verdict(d, limit, "plan", math.nan,
                    f"max collocation defect {float(d):.3g} (plan status "
                    f"{getattr(plan, 'status', '?')})")


def default_limits(problem, model) -> dict:
    """name -> (limit, why) of each check of :data:`DEFAULT_CHECKS`: the limit it is checked
    at when the file does not name it, or (None, why it does not apply)."""
    bounds = problem.bounds
    out = {}
    out["min_position_margin"] = ((0.0, "the model has position limits")
                                  if _has_position_limits(bounds)
                                  else (None, "the model has no position limits"))
    out["max_dq_ratio"] = ((1.0, "the model has speed limits") if _has_speed_limits(bounds)
                           else (None, "the model has no speed limits"))
    out["max_tau_ratio"] = ((1.0, "the model has torque limits") if _has_torque_limits(bounds)
                            else (None, "the model has no torque limits"))
    fmax = float(getattr(bounds, "ee_force_max", math.inf))
    has_tip = bool(getattr(model, "has_tip", False))
    if not np.isfinite(fmax):
        pass            # no force limit: nothing to list (a tool force is not a model limit)
    elif not has_tip:
        out["max_ee_force"] = (None, "the model has no tool (tip), so no tool force")
    elif problem.track is None:
        out["max_ee_force"] = (None, "no tracking simulation measures the tool force")
    else:
        out["max_ee_force"] = (fmax, "the model has a tool force limit (limits.ee_force.max)")
    col = problem.collision() if hasattr(problem, "collision") else None
    contact = getattr(problem.task, "contact", None)
    if col is not None and col.links is not None:
        out["min_clearance"] = (float(col.margin), "the model has link geometry (at "
                                "model.collision.min_distance)")
    elif col is not None and col.obstacles:
        out["min_clearance"] = (float(col.tool_margin), "the task has obstacles")
    elif contact is not None and has_tip:
        out["min_clearance"] = (0.0, "the task has a contact surface")
    else:
        out["min_clearance"] = (None, "no obstacles, contact surface or link geometry")
    return out


def evaluate_checks(problem, plan=None, tracked=None, model=None, retimed=None) -> dict:
    """name -> verdict, in :data:`CHECKS`' order: each check the file names, at its limit;
    each check of :data:`DEFAULT_CHECKS` the file does not name, at its default limit (see
    :func:`default_limits`); each check that does not apply or is turned off, not checked."""
    spec = problem.checks
    if model is None:
        model = problem.build_model()
    defaults = default_limits(problem, model)
    trajs = {"plan": getattr(plan, "trajectory", None), "retimed": retimed, "tracked": tracked}
    have_traj = _pick(trajs)[1] is not None
    out = {}
    for name in CHECKS:
        limit = getattr(spec, name, None) if spec is not None else None
        suffix = ""
        if limit is None:
            if spec is not None and spec.turned_off(name):
                out[name] = not_checked(defaults.get(name, (None,))[0],
                                        f"turned off by the file (checks.{name}: off)")
                continue
            if name not in defaults:
                continue
            limit, why = defaults[name]
            if limit is None:
                out[name] = not_checked(None, why)
                continue
            if not have_traj:
                out[name] = not_checked(limit, "no trajectory to check")
                continue
            suffix = f" (checked by default: {why}; checks.{name}: off turns it off)"
        out[name] = _evaluate_one(name, limit, problem, spec, plan, trajs, tracked, model)
        if suffix and out[name].get("checked", True):
            out[name]["detail"] = out[name].get("detail", "") + suffix
    return out


def _evaluate_one(name, limit, problem, spec, plan, trajs, tracked, model) -> dict:
    if name == "max_tracking_error":
        return check_tracking_error(limit, tracked, model)
    if name == "max_final_error":
        return check_final_error(limit, tracked, model)
    if name == "max_tau_ratio":
        return check_tau_ratio(limit, tracked, model, problem.bounds, trajs)
    if name == "max_ee_force":
        return check_ee_force(limit, tracked)
    if name == "max_defect":
        return check_defect(limit, plan)
    settle = getattr(spec, "press_settle", None) if spec is not None else None
    settle = PRESS_SETTLE if settle is None else float(settle)
    if name == "min_position_margin":
        return check_position_margin(limit, trajs, model, problem.bounds)
    if name == "max_dq_ratio":
        return check_dq_ratio(limit, trajs, model, problem.bounds)
    if name == "press_force_tolerance":
        return check_press_force(limit, trajs, problem, settle)
    return check_clearance(limit, trajs, problem, model, settle)


# -- margins: how close each trajectory comes to each limit ------------------------------
#: a limit counts as active where the trajectory is within this fraction of it (1 %)
ACTIVE_FRACTION = 0.01
#: the trajectories margins and the trajectory-based checks look at, most faithful first
TRAJ_ORDER = ("tracked", "retimed", "plan")
#: the default ``checks.press_settle`` (s): the force settles this long into the press window
PRESS_SETTLE = 0.1


def _finite_or_none(x):
    x = float(x)
    return x if np.isfinite(x) else None


def _sample_weights(t: np.ndarray) -> np.ndarray:
    """Each sample's share of the time (trapezoid weights; they sum to the duration)."""
    t = np.asarray(t, float)
    if t.size < 2:
        return np.zeros_like(t)
    d = np.diff(t)
    w = np.zeros_like(t)
    w[:-1] += 0.5 * d
    w[1:] += 0.5 * d
    return w


def _unit_of(model, i):
    types = getattr(model, "joint_types", None) or []
    return "m" if i < len(types) and types[i] == "prismatic" else "rad"


def _joint_names(model, n):
    names = list(getattr(model, "joint_names", None) or [])
    return [names[i] if i < len(names) else f"q{i + 1}" for i in range(n)]


def _actuator_joint(model, nu):
    """joint index driven by each actuator (None where B does not say)."""
    B = getattr(model, "B", None)
    if B is None:
        return [None] * nu
    B = np.abs(np.asarray(B, float))
    if B.ndim != 2 or B.shape[1] != nu:
        return [None] * nu
    return [int(np.argmax(B[:, j])) if B[:, j].max() > 0 else None for j in range(nu)]


def trajectory_margins(traj, model, bounds) -> dict:
    """One trajectory's margins to its limits, per joint (see :func:`margins`)."""
    t = np.asarray(traj.t, float)
    w = _sample_weights(t)
    nq = traj.nq
    names = _joint_names(model, nq)
    lo = np.asarray(bounds.q_lower, float)
    hi = np.asarray(bounds.q_upper, float)
    dqm = np.asarray(bounds.dq_max, float)
    rows = []
    for i in range(nq):
        q, dq = traj.q[i], traj.dq[i]
        rng = hi[i] - lo[i]
        band = ACTIVE_FRACTION * rng if np.isfinite(rng) else np.nan
        row = {"joint": names[i], "unit": _unit_of(model, i),
               "q_lower": _finite_or_none(lo[i]), "q_upper": _finite_or_none(hi[i])}
        for side, dist in (("lower", q - lo[i]), ("upper", hi[i] - q)):
            k = int(np.nanargmin(dist)) if np.isfinite(dist).any() else 0
            d = float(dist[k]) if np.isfinite(dist).any() else math.inf
            row[f"to_{side}"] = _finite_or_none(d)
            row[f"to_{side}_t"] = float(t[k]) if np.isfinite(d) else None
            row[f"to_{side}_pct"] = _finite_or_none(100.0 * d / rng) if np.isfinite(rng) and rng > 0 else None
            row[f"at_{side}_s"] = float(np.sum(w[dist <= band])) if np.isfinite(band) else None
        if np.isfinite(dqm[i]) and dqm[i] > 0:
            r = np.abs(dq) / dqm[i]
            k = int(np.nanargmax(r))
            row.update(dq_ratio=float(r[k]), dq_ratio_t=float(t[k]),
                       at_dq_s=float(np.sum(w[r >= 1 - ACTIVE_FRACTION])))
        else:
            row.update(dq_ratio=None, dq_ratio_t=None, at_dq_s=None)
        row.update(dq_peak=float(np.nanmax(np.abs(dq))), tau_ratio=None, tau_ratio_t=None,
                   at_tau_s=None, tau_rms=None, tau_peak=None, actuator=None)
        rows.append(row)
    tau_peak = traj.extra.get("tau_cmd", traj.tau)       # what was asked, before saturation
    tau_app = traj.extra.get("tau_applied", traj.tau)    # what the motors gave
    if tau_peak is not None and tau_peak.size:
        nu = tau_peak.shape[0]
        tmax = np.asarray(bounds.tau_max, float)
        joint_of = _actuator_joint(model, nu)
        T = float(np.sum(w)) or 1.0
        for j in range(nu):
            i = joint_of[j] if joint_of[j] is not None else (j if j < nq else None)
            if i is None:
                continue
            row = rows[i]
            a = np.abs(tau_peak[j])
            app = tau_app[j] if tau_app is not None and j < tau_app.shape[0] else tau_peak[j]
            row["actuator"] = j
            row["tau_peak"] = float(np.nanmax(a))
            row["tau_rms"] = (float(np.sqrt(np.sum(w * app ** 2) / T)) if t.size > 1
                              else float(abs(app[0])))
            if j < tmax.size and np.isfinite(tmax[j]) and tmax[j] > 0:
                r = a / tmax[j]
                k = int(np.nanargmax(r))
                row.update(tau_ratio=float(r[k]), tau_ratio_t=float(t[k]),
                           tau_max=float(tmax[j]),
                           at_tau_s=float(np.sum(w[r >= 1 - ACTIVE_FRACTION])))
    out = {"duration": float(traj.duration), "samples": int(t.size), "joints": rows}
    # the summary: the closest approach to each kind of limit
    pos = [(r[f"to_{s}"], r["joint"], s, r[f"to_{s}_t"]) for r in rows for s in ("lower", "upper")
           if r[f"to_{s}"] is not None]
    if pos:
        d, j, s, when = min(pos, key=lambda x: x[0])
        out["min_position_margin"] = {"value": d, "joint": j, "side": s, "t": when}
    for key in ("dq_ratio", "tau_ratio"):
        vals = [(r[key], r["joint"], r[f"{key}_t"]) for r in rows if r[key] is not None]
        if vals:
            v, j, when = max(vals, key=lambda x: x[0])
            out[f"max_{key}"] = {"value": v, "joint": j, "t": when}
    out["limits_active"] = [
        f"{r['joint']} {what} {r[key]:.3g} s" for r in rows
        for key, what in (("at_lower_s", "at its lower limit"), ("at_upper_s", "at its upper limit"),
                          ("at_dq_s", "at its speed limit"), ("at_tau_s", "at its torque limit"))
        if r.get(key)]
    return out


def margins(trajs, model, bounds) -> dict:
    """name -> margins of each trajectory of ``trajs`` (plan, retimed, tracked; ``None``s
    skipped), per joint: the peak |τ|/τ_max (τ_cmd where the controller saturated) and
    |q̇|/q̇_max with their times, the smallest distance to the lower and the upper
    position limit (in the joint's unit and as % of its range) with its time, the RMS
    applied torque, and how long each limit is active (``at_*_s``: the time within 1 % of
    it — of the range for positions, of the limit for speeds and torques). Plain floats,
    ``None`` where a limit is infinite."""
    if bounds is None:
        bounds = getattr(model, "limits", None)
    out = {}
    if bounds is None:
        return out
    for name in ("plan", "retimed", "tracked"):
        traj = trajs.get(name) if trajs else None
        traj = _traj(traj)
        if traj is not None:
            out[name] = trajectory_margins(traj, model, bounds)
    return out


def _pick(trajs: dict):
    """(name, trajectory) of the most faithful trajectory there is: tracked, else retimed,
    else the plan; (None, None) without any."""
    for name in TRAJ_ORDER:
        traj = _traj(trajs.get(name))
        if traj is not None:
            return name, traj
    return None, None


def _verdict_min(value, limit, where="", when=math.nan, detail="") -> dict:
    """A verdict whose value must stay at or above its limit (a margin, a clearance)."""
    value = float(value)
    return {"value": value, "limit": float(limit),
            "passed": bool(np.isfinite(value) and value >= limit),
            "where": str(where), "when": float(when), "detail": detail, "checked": True}


def check_position_margin(limit, trajs, model, bounds) -> dict:
    name, traj = _pick(trajs)
    if traj is None:
        return _not_evaluated(limit, "no trajectory")
    if not _has_position_limits(bounds):
        return not_checked(limit, "the model has no position limits")
    if not np.all(np.isfinite(traj.q)):
        return _verdict_min(-math.inf, limit, "", math.nan, f"{name}: the trajectory diverged")
    m = trajectory_margins(traj, model, bounds)
    mp = m["min_position_margin"]
    per = "; ".join(f"{r['joint']} {r['to_lower']:.3g} / {r['to_upper']:.3g} {r['unit']}"
                    for r in m["joints"] if r["to_lower"] is not None and r["to_upper"] is not None)
    row = next(r for r in m["joints"] if r["joint"] == mp["joint"])
    pct = row[f"to_{mp['side']}_pct"]
    held = row[f"at_{mp['side']}_s"]
    detail = (f"{name} trajectory: {mp['joint']} comes within {mp['value']:.4g} {row['unit']}"
              + (f" ({pct:.3g} % of its range)" if pct is not None else "")
              + f" of its {mp['side']} limit at t = {mp['t']:.4g} s"
              + (f", within 1 % of it for {held:.3g} s" if held else "")
              + (f"; lower / upper margin per joint: {per}" if per else ""))
    return _verdict_min(mp["value"], limit, f"{mp['joint']} ({mp['side']})", mp["t"], detail)


def check_dq_ratio(limit, trajs, model, bounds) -> dict:
    name, traj = _pick(trajs)
    if traj is None:
        return _not_evaluated(limit, "no trajectory")
    if not _has_speed_limits(bounds):
        return not_checked(limit, "the model has no speed limits")
    if not np.all(np.isfinite(traj.dq)):
        return _verdict(math.inf, limit, "", math.nan, f"{name}: the trajectory diverged")
    m = trajectory_margins(traj, model, bounds)
    mx = m["max_dq_ratio"]
    at = [f"{r['joint']} {r['at_dq_s']:.3g} s" for r in m["joints"] if r.get("at_dq_s")]
    detail = (f"{name} trajectory: |dq| / dq_max of {mx['joint']} = {mx['value']:.4g} at t = "
              f"{mx['t']:.4g} s; per joint: " + ", ".join(
                  f"{r['joint']} {r['dq_ratio']:.3g}" for r in m["joints"]
                  if r["dq_ratio"] is not None)
              + (f"; at the speed limit (within 1 %): {', '.join(at)}" if at else ""))
    return _verdict(mx["value"], limit, mx["joint"], mx["t"], detail, rtol=RATIO_RTOL)


def check_press_force(limit, trajs, problem, settle) -> dict:
    contact = getattr(problem.task, "contact", None)
    press = getattr(contact, "press", None)
    if press is None:
        return _not_evaluated(limit, "the task has no contact.press")
    name = traj = None
    for n in TRAJ_ORDER:
        tr = _traj(trajs.get(n))
        if tr is not None and (tr.f_ee is not None or tr.f_ee_hat is not None):
            name, traj = n, tr
            break
    if traj is None:
        return _not_evaluated(limit, "no trajectory carries a tool force")
    f = traj.f_ee if traj.f_ee is not None else traj.f_ee_hat
    normal = np.asarray(contact.surface.normal, float)
    fn = normal[: f.shape[0]] @ f                # the surface pushes back along +normal
    t0, t1 = float(press.start) + float(settle), float(press.end)
    inside = (traj.t >= t0 - 1e-12) & (traj.t <= t1 + 1e-12)
    if t0 >= t1 or not inside.any():
        return _not_evaluated(limit, f"no sample of the {name} trajectory in the press window "
                                     f"[{t0:.4g}, {t1:.4g}] s (start + settle {settle:g} s)")
    err = np.abs(fn[inside] - float(press.force))
    k = int(np.nanargmax(np.where(np.isfinite(err), err, np.inf)))
    v = float(err[k]) if np.all(np.isfinite(err)) else math.inf
    fin = fn[inside]
    detail = (f"{name} trajectory, {'true f_ee' if traj.f_ee is not None else 'J^T estimate'} "
              f"along the surface normal in [{t0:.4g}, {t1:.4g}] s (press from {press.start:g} s "
              f"after {settle:g} s settling): target {press.force:g} N, range "
              f"{np.nanmin(fin):.4g} to {np.nanmax(fin):.4g} N, mean {np.nanmean(fin):.4g} N")
    return _verdict(v, limit, name, float(traj.t[inside][k]), detail)


def check_clearance(limit, trajs, problem, model, settle) -> dict:
    """The smallest clearance: the links' geometry to every obstacle and to each other
    (coal, on every trajectory's samples: :func:`~.collision.verify.clearance_verdict`), the
    tool point to every obstacle, and the tool to the contact surface outside the press.

    ``pairs`` (the per-pair records of ``clearance_verdict``: a, b, kind, status, min, t,
    trajectory, margin, why) is passed through; the headline ``value`` / ``where`` /
    ``when`` is the minimum over the pairs whose status is "moving" (a fixed pair, e.g. the
    base on the table, or an excluded one is listed in the detail, never the headline)."""
    from .collision.verify import clearance_verdict

    task = problem.task
    contact = getattr(task, "contact", None)
    ex = clearance_verdict(trajs, problem, model) if hasattr(problem, "collision") else None
    if ex is None and contact is None:
        return _not_evaluated(limit, "the task has no obstacles and no contact surface")
    if model is None or getattr(model, "fk", None) is None:
        if ex is None:
            return _not_evaluated(limit, "the model has no tool (tip), so no tool point")
    name, traj = _pick(trajs)
    if traj is None:
        return _not_evaluated(limit, "no trajectory")
    cands = []            # (clearance, where, t)
    parts = []
    pairs = list(ex.get("pairs") or []) if ex is not None else []
    if ex is not None:
        moving = [r for r in pairs if r.get("status", "moving") == "moving"]
        apart = [r for r in pairs if r.get("status") in ("fixed", "excluded")]
        head = str(ex.get("where", "")).rsplit(" (", 1)[0]
        if not pairs or (np.isfinite(ex["value"]) and
                         head not in {f"{r['a']} – {r['b']}" for r in apart}):
            cands.append((ex["value"], ex["where"], ex["t"]))   # moving pairs and tool point
        elif moving:      # the headline: the closest moving pair, never a fixed one
            w = min(moving, key=lambda r: r["min"] if np.isfinite(r["min"]) else -np.inf)
            where = f"{w['a']} – {w['b']}" + (f" ({w['trajectory']})" if w.get("trajectory")
                                              else "")
            cands.append((float(w["min"]), where, float(w.get("t", math.nan))))
        if apart and "not in the headline" not in str(ex.get("detail", "")):
            parts.append("not in the headline: " + "; ".join(
                f"{r['a']} – {r['b']} {r['status']} ({r.get('why') or 'no reason given'}): "
                f"{float(r['min']):.4g} m" for r in apart))
        parts.append(ex["detail"])
    q = traj.q
    if contact is not None and getattr(model, "fk", None) is not None:
        p = np.asarray(model.fk.map(q.shape[1])(q), float).reshape(-1, q.shape[1])
        dim = p.shape[0]
        pt = np.asarray(contact.surface.point, float)[:dim]
        nrm = np.asarray(contact.surface.normal, float)[:dim]
        d = nrm @ (p - pt[:, None])
        press = contact.press
        mask = np.ones(traj.t.size, bool)
        if press is not None:       # the press window, and the approach to it and the leaving
            end = float(press.end) + settle
            ref_end = float(traj.meta.get("reference_end", traj.t[-1]) or traj.t[-1])
            if float(press.end) >= ref_end - 1e-9:
                end = math.inf      # pressing to the end: the settle holds the press
            mask = (traj.t < float(press.start) - settle) | (traj.t > end)
        if mask.any():
            idx = np.flatnonzero(mask)
            k = int(idx[np.nanargmin(d[idx])])
            cands.append((float(d[k]), "contact surface", float(traj.t[k])))
            parts.append(f"contact surface: {d[k]:.4g} m at t = {traj.t[k]:.4g} s"
                         + (f" (outside the press window ± {settle:g} s)" if press else ""))
        else:
            parts.append("contact surface: the whole trajectory is within the press window")
    if not cands:
        got = (not_checked(limit, "every pair is fixed or excluded; " + "; ".join(parts))
               if pairs else _not_evaluated(limit, "; ".join(parts) or "nothing to measure"))
        if pairs:
            got["pairs"] = pairs
        return got
    v, where, t_at = min(cands, key=lambda x: x[0] if np.isfinite(x[0]) else -np.inf)
    if not np.all(np.isfinite(q)):
        v = -math.inf
    out = _verdict_min(v, limit, where, t_at, f"{name} trajectory: " + "; ".join(parts))
    if ex is not None:
        out["pairs"] = pairs
    return out