"""Error estimates of a plan (Betts 2010 §4.7; Kelly 2017 §5) and its violations by name.

  max_defect           max |collocation defect| (and |dynamics residual| at the points);
  max_residual         max over intervals k of η_k = max_i ∫_k |ẋ_i(t) − f_i(x(t), τ(t))| dt,
                       x, τ the scheme's own interpolant (the local error estimate);
  max_bound_violation  worst violation of the q, q̇, q̈, τ bounds on a grid 10× the knots.
"""
from __future__ import annotations

import numpy as np

from .interpolant import DenseInterpolant
from .nlp import TranscribedNLP
from .ocp import OCP

EQ_KINDS = ("defect", "dynamics")

_GL_S, _GL_W = np.polynomial.legendre.leggauss(8)
_GL_S = 0.5 * (_GL_S + 1.0)
_GL_W = 0.5 * _GL_W


def interval_errors(dense: DenseInterpolant, tk: np.ndarray, ocp: OCP, scheme) -> tuple[np.ndarray, float]:
    """(N,) η_k = max_i ∫_k |ẋ_i − f_i(x, τ)| dt (8-point Gauss–Legendre), and the largest
    pointwise residual |ẋ − f| seen.  Every interval at once: the interpolant's samples
    (``dense.on_grid``, kept for the bound checks), one call of the model's dynamics."""
    N = tk.size - 1
    nq = ocp.nq
    ss = _GL_SS
    if hasattr(dense, "on_grid"):
        it = dense.on_grid(ss)
        X, XD, U = it.x, it.xdot, it.u
    else:                                   # another interpolant: interval by interval
        parts = [dense.interval(k, ss) for k in range(N)]
        X, XD, U = (np.hstack([getattr(p, a) for p in parts]) for a in ("x", "xdot", "u"))
    H = np.diff(tk)
    # forces: use the planned (piecewise) values at the interval's own points, so that the
    # step at a window edge is not counted as an error of the interpolant
    E = _interval_force(dense, tk, ss) if ocp.ne else np.zeros((0, X.shape[1]))
    a = ocp.dyn.acceleration_num(X[:nq], X[nq:], U, E)
    r = np.abs(XD - np.vstack([X[nq:], a]))             # (nx, N*S)
    r = r.reshape(r.shape[0], N, ss.size)
    eta = np.max(np.einsum("ikj,j->ik", r[:, :, :-1], _GL_W) * H[None, :], axis=0)
    return eta, float(np.max(r))


_GL_SS = np.concatenate([_GL_S, [0.5]])

#: the local times the verification after a solve samples in every interval: the error
#: estimate's (Gauss–Legendre and the midpoint), the 10× bound grid, the dense-bounds screen
VERIFY_GRIDS = (_GL_SS, np.arange(10) / 10.0, np.linspace(0.0, 1.0, 49))

def _interval_force(dense, tk, ss):
    """f_env inside each interval: linear between the values at its own end points (all
    intervals at once)."""
    m = dense.m
    E = dense.E
    N = tk.size - 1
    if not np.any(E):                       # no force on the tool: nothing to interpolate
        return np.zeros((E.shape[0], N * ss.size))
    k0 = np.arange(N) * m
    e0, e1 = E[:, k0], E[:, k0 + m]                                  # (ne, N)
    if m > 1:
        # the step is at the interval's end knot: hold the interior value
        inner = E[:, k0[:, None] + np.arange(m)[None, :]]            # (ne, N, m)
        flat = np.all(np.isclose(inner, e0[:, :, None]), axis=(0, 2))
        step = ~np.all(np.isclose(e0, e1), axis=0)
        e1 = np.where((flat & step)[None, :], e0, e1)
    out = e0[:, :, None] + (e1 - e0)[:, :, None] * ss[None, None, :]  # (ne, N, S)
    return out.reshape(E.shape[0], N * ss.size)


def bound_violations(dense: DenseInterpolant, tk: np.ndarray, ocp: OCP) -> tuple[float, list[str]]:
    """Worst violation of the q, q̇, q̈, τ bounds on a grid 10× denser than the knots."""
    if hasattr(dense, "on_grid") and tk.size > 1:
        # the same grid (s = j/10 in every interval, and the last knot) from the samples
        # kept on the interpolant
        N, sg = tk.size - 1, np.arange(10) / 10.0
        it = dense.on_grid(sg)
        nq = dense.nq
        last = dense.sample(np.array([N - 1]), np.array([1.0]))
        x, xd, u = (np.hstack([getattr(it, a), getattr(last, a)]) for a in ("x", "xdot", "u"))
        d = {"q": x[:nq], "dq": x[nq:], "ddq": xd[nq:], "tau": u}
        t = np.concatenate([(tk[:-1, None] + np.diff(tk)[:, None] * sg[None, :]).reshape(-1),
                            tk[-1:]])
    else:
        t = np.concatenate([np.linspace(tk[:-1], tk[1:], 10, endpoint=False, axis=1)
                            .reshape(-1), tk[-1:]])
        d = dense(t)
    lim = ocp.limits
    worst, names = 0.0, []
    items = [("q", d["q"], lim.q_lower, lim.q_upper), ("dq", d["dq"], -lim.dq_max, lim.dq_max),
             ("ddq", d["ddq"], -lim.ddq_max, lim.ddq_max), ("tau", d["tau"], -lim.tau_max, lim.tau_max)]
    found = []
    for key, v, lo, hi in items:
        for side, viol in (("lower", lo[:, None] - v), ("upper", v - hi[:, None])):
            viol = np.where(np.isfinite(viol), viol, -np.inf)
            if viol.size and np.max(viol) > 0:
                i, j = np.unravel_index(np.argmax(viol), viol.shape)
                found.append((float(viol[i, j]), f"{key}[{i}] {side} at t={t[j]:.4g} s"))
    found.sort(reverse=True)
    if found:
        worst = found[0][0]
        names = [f"{n} (by {v:.3g})" for v, n in found]
    return worst, names


def worst_violations(nlp: TranscribedNLP, w: np.ndarray, g: np.ndarray, T: float, n: int = 5,
                     threshold: float = 1e-6) -> list[str]:
    """The constraints violated most at w, by name (``tau[1] upper at t=0.82 s``); when none
    is violated by more than ``threshold``, the largest violations however small."""
    out = []
    with np.errstate(invalid="ignore"):
        for vals, lb, ub, namer in ((w, nlp.lbx, nlp.ubx, nlp.name_x), (g, nlp.lbg, nlp.ubg, nlp.name_g)):
            if not vals.size:
                continue
            lo = np.where(np.isfinite(lb), lb - vals, -np.inf)
            hi = np.where(np.isfinite(ub), vals - ub, -np.inf)
            bad = np.isnan(vals)
            for i in np.flatnonzero(bad):
                out.append((np.inf, namer(int(i), "is NaN", T)))
            for arr, side in ((lo, "lower"), (hi, "upper")):
                arr = np.nan_to_num(arr, nan=-np.inf)
                top = np.argsort(arr)[::-1][:n]
                for i in top:
                    if arr[i] > threshold:
                        eq = np.isfinite(lb[i]) and np.isfinite(ub[i]) and lb[i] == ub[i]
                        out.append((float(arr[i]), namer(int(i), "" if eq else side, T).replace("  ", " ")))
    out.sort(key=lambda a: -a[0])
    seen, res = set(), []
    for v, name in out:
        name = " ".join(name.split())
        if name in seen:
            continue
        seen.add(name)
        res.append(f"{name} (by {v:.3g})")
        if len(res) >= n:
            break
    if not res and threshold > 0:
        return worst_violations(nlp, w, g, T, n, threshold=0.0)
    return res

def max_defect(nlp: TranscribedNLP, g: np.ndarray) -> float:
    """max |g| over the equality blocks: the collocation defects (and internal equalities)
    and the dynamics residual at the points."""
    out = 0.0
    for b in nlp.blocks:
        if b.kind in EQ_KINDS and b.size:
            out = max(out, float(np.max(np.abs(g[b.offset:b.offset + b.size]))))
    return out
