"""The design-review verdict: the checks a problem names, each against its limit.

    evaluate_checks(problem, plan=p, tracked=traj) -> {name: {value, limit, passed, where,
                                                          when, detail}}

* ``max_tracking_error``: max over ticks and joints of |q − q_ref| (rad or m);
* ``max_final_error``: max over joints of |q − q_ref| at the last tick (rad or m): the end
  of ``track.settle``, the final reference held; ``when`` is that tick's time, ``detail``
  gives each joint's error there, the joint speeds and whether the error still grew over
  the last tenth of the settle;
* ``max_tau_ratio``: max over ticks and actuators of |τ_cmd,i| / τ_max,i, τ_cmd being what the
  controller asked for before the actuator saturated it;
* ``max_ee_force``: the largest tool force in simulation, max over ticks of the larger of
  |f_ee| (true) and |f̂| (the Jᵀ read-back); ``where`` says which;
* ``max_defect``: the plan's collocation defect after the solve.

A check whose input is missing (no plan, no tracking run, no tool) is reported as not
evaluated: ``passed`` False, ``value`` NaN and a ``detail`` saying why. Values are plain
floats (JSON-serialisable); ``when`` is in seconds (NaN when it does not apply).
"""
from __future__ import annotations

import math

import numpy as np

from .track.simulate import SV_EPS

CHECKS = ("max_tracking_error", "max_final_error", "max_tau_ratio", "max_ee_force", "max_defect")


def _verdict(value, limit, where="", when=math.nan, detail="") -> dict:
    value = float(value)
    return {"value": value, "limit": float(limit),
            "passed": bool(np.isfinite(value) and value <= limit),
            "where": str(where), "when": float(when), "detail": detail}


def _not_evaluated(limit, why: str) -> dict:
    return {"value": math.nan, "limit": float(limit), "passed": False, "where": "",
            "when": math.nan, "detail": f"not evaluated: {why}"}


def _traj(tracked):
    return getattr(tracked, "trajectory", tracked)


def _argmax2(a: np.ndarray) -> tuple[int, int]:
    a = np.where(np.isfinite(a), a, np.inf)
    i, k = np.unravel_index(int(np.argmax(a)), a.shape)
    return int(i), int(k)


def check_tracking_error(limit, tracked, model) -> dict:
    traj = _traj(tracked)
    if traj is None:
        return _not_evaluated(limit, "no tracking simulation (no track: section)")
    if "q_ref" not in traj.extra:
        return _not_evaluated(limit, "the tracked trajectory has no q_ref")
    err = np.abs(traj.q - traj.extra["q_ref"])
    i, k = _argmax2(err)
    names = model.joint_names if model is not None else [f"q{j + 1}" for j in range(traj.nq)]
    v = err[i, k] if np.all(np.isfinite(err)) else math.inf
    detail = (f"|q - q_ref| of {names[i]} = {v:.4g} at t = {traj.t[k]:.4g} s; "
              f"max per joint: " + ", ".join(f"{n} {e:.3g}" for n, e in
                                              zip(names, np.nanmax(err, axis=1))))
    if not np.isfinite(v):
        detail = "the simulation diverged; " + detail
    return _verdict(v, limit, names[i], traj.t[k], detail)


def check_final_error(limit, tracked, model) -> dict:
    traj = _traj(tracked)
    if traj is None:
        return _not_evaluated(limit, "no tracking simulation (no track: section)")
    if "q_ref" not in traj.extra:
        return _not_evaluated(limit, "the tracked trajectory has no q_ref")
    err = np.abs(traj.q - traj.extra["q_ref"])
    names = model.joint_names if model is not None else [f"q{j + 1}" for j in range(traj.nq)]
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


def check_tau_ratio(limit, tracked, model, bounds) -> dict:
    traj = _traj(tracked)
    if traj is None:
        return _not_evaluated(limit, "no tracking simulation (no track: section)")
    tau = traj.extra.get("tau_cmd", traj.tau)
    tmax = np.asarray(bounds.tau_max, float)
    if not np.any(np.isfinite(tmax)):
        return _verdict(0.0, limit, "", math.nan, "no torque limits: every ratio is 0")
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
    detail = (f"|tau_cmd| / tau_max of {names[i]} = {v:.4g} ({tau[i, k]:.4g} of "
              f"{tmax[i]:.4g}) at t = {traj.t[k]:.4g} s; {sat} ticks beyond the limit")
    return _verdict(v, limit, names[i], traj.t[k], detail)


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
    where, k, v = ("f_ee", kt, vt) if vt >= vh else ("f_ee_hat", kh, vh)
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


def evaluate_checks(problem, plan=None, tracked=None, model=None) -> dict:
    """name -> verdict, for the checks named in ``problem.checks`` (in the spec's order)."""
    spec = problem.checks
    if spec is None:
        return {}
    if model is None:
        model = problem.build_model()
    out = {}
    for name in CHECKS:
        limit = getattr(spec, name)
        if limit is None:
            continue
        if name == "max_tracking_error":
            out[name] = check_tracking_error(limit, tracked, model)
        elif name == "max_final_error":
            out[name] = check_final_error(limit, tracked, model)
        elif name == "max_tau_ratio":
            out[name] = check_tau_ratio(limit, tracked, model, problem.bounds)
        elif name == "max_ee_force":
            out[name] = check_ee_force(limit, tracked)
        else:
            out[name] = check_defect(limit, plan)
    return out
