"""The retimed motion at given times, and how close it comes to every limit there.

The stage samples q(t) = p(s(t)) at the output rate and, in the same call, on check samples
denser than the grid (the grid alone does not show what happens between its points).
"""
from __future__ import annotations

import numpy as np

from .dynamics import eval_piecewise_motion, eval_tau_gen
from .methods import PathProblem
from .timelaw import TimeLaw, joint_motion


def motion_at(prob: PathProblem, law: TimeLaw, Binv, t, want_jerk=False) -> dict:
    """Everything along the retimed motion at the times t (n,): q, dq, ddq, tau (actuator
    inputs), s, sd, sdd, and f_ee / f_env with a tool force, dddq when ``want_jerk``."""
    s, sd, sdd, sddd = law.eval(t)
    model = prob.model
    f = prob.path.f_env(s)
    fz = None if f is None else np.asarray(f, float).reshape(model.tip_dim, s.size)
    pieces_of = getattr(prob.path, "pieces", None)
    pieces = pieces_of(s) if pieces_of is not None and fz is None and not want_jerk else None
    if pieces is not None:
        # a piecewise-polynomial path (spline, trapezoidal or Hermite-Simpson plan): path,
        # joint motion and inverse dynamics in one pass over the samples
        q, dq, ddq, tau = eval_piecewise_motion(model, *pieces, sd, sdd)
        dddq = None
    else:
        q, dq, ddq, dddq = joint_motion(prob.path, s, sd, sdd, sddd, want_jerk)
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
    column-major: a per-row reduction there strides, which is much slower)."""
    n = v.shape[1]
    if v.flags.f_contiguous:
        return float(np.max(np.abs(v.ravel(order="F")) * np.tile(inv, n)))
    if v.flags.c_contiguous:
        return float(np.max(np.abs(v.ravel()) * np.repeat(inv, n)))
    return float(np.max(np.abs(v) * inv[:, None]))


def limit_ratios(model, which, margin, d) -> dict:
    """constraint -> max |value| / (margin × limit) over the samples d (of :func:`motion_at`)."""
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
