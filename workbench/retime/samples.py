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


def _scaled_limits(model, which, margin, d):
    """(name, v, inv) for each limit named in ``which`` that the samples d carry and the model
    bounds somewhere: v (n_j, n) the samples' values, inv (n_j,) 1 / (margin × limit), 0
    where the limit is infinite."""
    lim = model.limits
    table = {"dq": (d["dq"], lim.dq_max), "ddq": (d["ddq"], lim.ddq_max),
             "tau": (d["tau"], lim.tau_max)}
    if "dddq" in d:
        table["dddq"] = (d["dddq"], lim.dddq_max)
    for name in which:
        if name not in table:
            continue
        v, L = table[name]
        L = margin * np.asarray(L, float)
        fin = np.isfinite(L)
        if not np.any(fin) or v.shape[0] != L.size:
            continue
        yield name, v, np.where(fin, 1.0 / np.where(fin, L, 1.0), 0.0)


def limit_ratios(model, which, margin, d) -> dict:
    """constraint -> max |value| / (margin × limit) over the samples d (of :func:`motion_at`)."""
    return {name: _max_scaled_abs(v, inv)
            for name, v, inv in _scaled_limits(model, which, margin, d)}


def window_mean(prob: PathProblem, law: TimeLaw, Binv, d: dict, lo, hi, v=None) -> dict:
    """The samples ``d`` (of :func:`motion_at`, n of them) with q̈ the mean of the time law's
    q̈ over [lo, hi] (n,) each, and τ the inverse dynamics of (q, q̇, that q̈).

    q̈̄ = (q̇(hi) − q̇(lo)) / (hi − lo),  q̇ = p'(s) ṡ exact;  τ̄ = B⁻¹ (ID(q, q̇, q̈̄) − Jᵀ f).
    With [lo, hi] the neighbouring samples (:func:`neighbour_windows`) this is the derivative
    of the stored velocities (central between the neighbours, one-sided at the ends).  Under
    the constant-acceleration law q̈ jumps at every grid point (and a path leaving rest with
    p' = 0 makes s̈ very large on its first intervals, shorter than a sample period), so q̈
    at the instant of a sample is not what its neighbours' velocities say; the mean is, to
    O(h²) where q̈ is smooth.  Where every limit holds at every instant, |τ̄| stays within
    them too but for the change of (q, q̇) across the window (τ is affine in q̈).  q, q̇,
    s, ṡ, f are left as they are.  ``v``: (q̇(lo), q̇(hi)) when the caller has them.
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    both = np.concatenate([lo, hi])
    n = lo.size
    if v is None:
        s, sd, _, _ = law.eval(both)
        v = prob.path.velocity(s) * sd[None, :]
    else:                       # q̇ at lo and at hi already known (the neighbouring samples)
        v = np.hstack(v)
    span = np.maximum(hi - lo, 1e-300)
    ddq = (v[:, n:] - v[:, :n]) / span[None, :]
    model = prob.model
    fz = d.get("f_env")
    tau = eval_tau_gen(model, d["q"], d["dq"], ddq, fz)
    if Binv is not None:
        tau = Binv @ tau
    elif model.nu != model.nq:
        tau = np.linalg.pinv(np.asarray(model.B, float)) @ tau
    out = dict(d)
    out["ddq"], out["tau"] = ddq, tau
    return out


def neighbours(a: np.ndarray):
    """(lo, hi): each column's neighbouring columns along the last axis of a (n ≥ 2 columns),
    lo = [a₀, a₀ … a_{n−3}, a_{n−2}], hi = [a₁, a₂ … a_{n−1}, a_{n−1}] (the column itself at
    an end)."""
    return (np.concatenate([a[..., :1], a[..., :-2], a[..., -2:-1]], axis=-1),
            np.concatenate([a[..., 1:2], a[..., 2:], a[..., -1:]], axis=-1))


def neighbour_windows(t, T: float, h: float | None = None):
    """(lo, hi) for :func:`window_mean`: the neighbouring samples of the sorted times t
    (:func:`neighbours`), or, with ``h``, t ± h within [0, T]."""
    t = np.asarray(t, float)
    if h is not None:
        return np.clip(t - h, 0.0, T), np.clip(t + h, 0.0, T)
    if t.size < 2:
        return np.clip(t - 1e-6 * max(T, 1e-300), 0.0, T), np.clip(t + 1e-6 * max(T, 1e-300), 0.0, T)
    return neighbours(t)


#: the names of the limits in ``Retimed.dense_excess`` (the jerk is ``dddq`` in the problem)
EXCESS_NAMES = {"dq": "dq", "ddq": "ddq", "tau": "tau", "dddq": "jerk"}


def sample_excess(model, which, margin, d) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per sample of d (n samples): the largest relative excess max |v| / (margin × limit) − 1
    over every limit named in ``which`` and joint, its limit's name and its joint index
    ((n,) float, (n,) object, (n,) int)."""
    n = d["q"].shape[1]
    best = np.full(n, -np.inf)
    kind = np.full(n, "", dtype=object)
    joint = np.zeros(n, int)
    for name, v, inv in _scaled_limits(model, which, margin, d):
        r = np.abs(v) * inv[:, None]
        j = np.argmax(r, axis=0)
        e = r[j, np.arange(n)] - 1.0
        better = e > best
        best = np.where(better, e, best)
        kind[better] = name
        joint[better] = j[better]
    return best, kind, joint
