"""Limits along a path, in the phase plane (s, x = ṡ², u = s̈).

On a path q = p(s):  q̇ = p' ṡ,  q̈ = p' u + p'' x, and the dynamics give

    τ_gen = M p' u + (M p'' + C(p, p') p') x + g(p) − Jᵀ f_env(s) + D(p') ṡ
          =      a u +                  b x +            c           + d ṡ

(D: linear viscous damping, ∂F/∂q̇ = D q̇, so its term is linear in ṡ, not in x; see
:meth:`PathConstraints.with_damping_about`).  The actuator inputs are u_act = B⁻¹ τ_gen.
Every limit is then a row  |A_k u + B_k x + C_k| ≤ lim_k  (a second-order constraint), and
the velocity limits are a bound  x ≤ x_max(s).  The coefficients at all grid points come
from one call of one mapped CasADi Function (:mod:`.dynamics`); nothing here loops over grid
points in Python.  Which speeds each grid point admits: :mod:`.feasible`.  The position
limits no time law can change: :func:`check_positions`.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import ConfigError, InfeasiblePathError
from ..models.model import Model
from .dynamics import actuation_inverse, damping_kind, eval_path_dynamics
from .path import GeometricPath

#: where inside every grid interval the speed limits also hold (fractions of the interval;
#: empty: at the grid points alone)
INNER_FRACTIONS = tuple(np.arange(1, 9) / 9)


# ---------------------------------------------------------------------------------------
@dataclass
class PathConstraints:
    """All limits along a path at the grid points s (n,) = (N+1,), margins applied.

    Rows ``k`` (m of them): |A[:, k] u + B[:, k] x + C[:, k]| ≤ lim[k], named ``names[k]``
    ("ddq[1]", "tau[0]"); ``x_max`` (n,) is the squared-velocity bound of the dq limits
    (inf where none); ``vel`` (n, nq) = |p'_j| / dq_lim_j, so that the dq ratio is ṡ · vel.
    ``d`` (n, nu): damping coefficients of ṡ in the torque rows (None when none).
    """

    s: np.ndarray
    names: list[str]
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    lim: np.ndarray
    x_max: np.ndarray
    vel: np.ndarray
    vel_names: list[str]
    p: np.ndarray
    dp: np.ndarray
    ddp: np.ndarray
    f: np.ndarray | None = None
    d: np.ndarray | None = None
    tau_rows: np.ndarray = field(default_factory=lambda: np.zeros(0, int))   # row index per actuator
    # the speed bound inside each interval: x(s_i + f Δ_i) ≤ x_inner[i, k] at the fractions
    # f = inner_fractions[k] (a path's |p'| can rise steeply between grid points, near a
    # start from rest above all, where the bound at the ends alone lets ṡ |p'| overshoot)
    x_inner: np.ndarray | None = None
    inner_fractions: tuple = ()

    @property
    def n(self) -> int:
        return self.s.size

    @property
    def m(self) -> int:
        return len(self.names)

    def without_damping(self) -> "PathConstraints":
        return replace(self, d=None)

    def with_damping_about(self, x_ref: np.ndarray) -> "PathConstraints":
        """The rows with d ṡ replaced by its tangent at x_ref: d √x ≈ d (x + x̄) / (2 √x̄).

        Exact where x = x̄; the error d (√x − √x̄)² / (2 √x̄) is second order in the change
        of the profile, so two passes (x̄ from a pass without damping) leave a residual that
        the dense check reports.
        """
        if self.d is None:
            return self
        xr = np.maximum(np.asarray(x_ref, float), 1e-6 * max(float(np.max(x_ref)), 1e-12))
        sq = np.sqrt(xr)[:, None]
        B, C = self.B.copy(), self.C.copy()
        cols = self.tau_rows
        B[:, cols] += self.d / (2 * sq)
        C[:, cols] += self.d * sq / 2
        out = self.without_damping()
        out.B, out.C = B, C
        return out


def build_constraints(model: Model, path: GeometricPath, s: np.ndarray, which, margin: float
                      ) -> PathConstraints:
    """Evaluate the path and the limits named in ``which`` (dq, ddq, tau) at the grid ``s``."""
    lim = model.limits
    p, dp, ddp = path.derivs(s)
    f = path.f_env(s)
    n, nq = s.size, model.nq
    names, A, Bx, Cc, L = [], [], [], [], []     # blocks of columns (n, k) and limits (k,)
    tau_rows = np.zeros(0, int)
    d = None

    if "ddq" in which:
        amax = margin * np.asarray(lim.ddq_max, float)
        js = np.flatnonzero(np.isfinite(amax))
        names += [f"ddq[{j}]" for j in js]
        A.append(dp[js].T); Bx.append(ddp[js].T); Cc.append(np.zeros((n, js.size))); L.append(amax[js])

    if "tau" in which and np.any(np.isfinite(lim.tau_max)):
        Binv = actuation_inverse(model)
        kind = damping_kind(model)
        if kind == "nonlinear":
            raise ConfigError(f"model '{model.name}' has nonlinear damping ∂F/∂q̇; retime with "
                              "torque limits handles linear damping only", "retime.constraints")
        fz = (np.zeros((model.tip_dim, n)) if f is None
              else np.asarray(f, float).reshape(model.tip_dim, n))
        a, b, c, dd = eval_path_dynamics(model, p, dp, ddp, fz)
        if Binv is not None:
            a, b, c, dd = (Binv @ v for v in (a, b, c, dd))
        tmax = margin * np.asarray(lim.tau_max, float)
        act = np.flatnonzero(np.isfinite(tmax))
        tau_rows = np.arange(len(names), len(names) + act.size)
        names += [f"tau[{j}]" for j in act]
        A.append(a[act].T); Bx.append(b[act].T); Cc.append(c[act].T); L.append(tmax[act])
        if kind == "linear" and np.any(dd[act] != 0):
            d = dd[act].T.copy()

    vmax = margin * np.asarray(lim.dq_max, float) if "dq" in which else np.full(nq, np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        vel = np.abs(dp.T) / vmax[None, :]                  # (n, nq); 0 where unlimited
    vel = np.where(np.isfinite(vmax)[None, :], vel, 0.0)
    vmax_ratio = vel.max(axis=1)
    with np.errstate(divide="ignore"):
        x_max = np.where(vmax_ratio > 0, 1.0 / np.maximum(vmax_ratio, 1e-300) ** 2, np.inf)

    def stack(blocks):
        return np.ascontiguousarray(np.hstack(blocks)) if blocks else np.zeros((n, 0))

    x_inner = None
    if np.any(np.isfinite(vmax)) and n > 1 and len(INNER_FRACTIONS):
        frac = np.asarray(INNER_FRACTIONS, float)
        si = (s[:-1, None] + np.diff(s)[:, None] * frac[None, :]).reshape(-1)
        dpi = path.velocity(si)                                   # (nq, (n-1)·K)
        fin = np.isfinite(vmax)
        inv = np.where(fin, 1.0 / np.where(fin, vmax, 1.0), 0.0)
        rmax = (np.abs(dpi) * inv[:, None]).max(axis=0).reshape(n - 1, frac.size)
        with np.errstate(divide="ignore"):
            x_inner = np.where(rmax > 0, 1.0 / np.maximum(rmax, 1e-300) ** 2, np.inf)

    return PathConstraints(s=s, names=names, A=stack(A), B=stack(Bx), C=stack(Cc),
                           lim=np.concatenate(L) if L else np.zeros(0), x_max=x_max, vel=vel,
                           vel_names=[f"dq[{j}]" for j in range(nq)], p=p, dp=dp, ddp=ddp,
                           f=f, d=d, tau_rows=tau_rows, x_inner=x_inner,
                           inner_fractions=tuple(INNER_FRACTIONS) if x_inner is not None else ())


def row_ratios(pc: PathConstraints, x: np.ndarray, u: np.ndarray, sd: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
    """(n, m) |row| / lim and (n, nq) dq ratios for the profile x (n,), u (n,) at the grid."""
    sd = np.sqrt(np.maximum(x, 0.0)) if sd is None else sd
    v = pc.A * u[:, None] + pc.B * x[:, None] + pc.C
    if pc.d is not None:
        v[:, pc.tau_rows] += pc.d * sd[:, None]
    return np.abs(v) / pc.lim[None, :], pc.vel * sd[:, None]


def active_names(pc: PathConstraints, x, u_left, u_right, tol: float = 2e-3) -> np.ndarray:
    """(n,) the constraint at (or within tol of) its limit at each grid point, or ""."""
    r1, v = row_ratios(pc, x, u_left)
    r2, _ = row_ratios(pc, x, u_right)
    r = np.maximum(r1, r2) if pc.m else np.zeros((pc.n, 0))
    allr = np.hstack([r, v])
    names = np.array(pc.names + pc.vel_names, dtype=object)
    k = np.argmax(allr, axis=1)
    best = allr[np.arange(pc.n), k]
    return np.where(best >= 1 - tol, names[k], "").astype(object)


def describe_point(pc: PathConstraints, i: int, time_label: str = "plan time") -> str:
    """'grid point i (s = …, plan time t = …)' for messages."""
    s = float(pc.s[i])
    return f"grid point {i} of {pc.n - 1} (s = {s:.6g}, {time_label} t = {s:.6g} s)"


#: a path may leave its position limits by this fraction of the joint's range (a planned
#: path's interpolant between its knots, a spline through waypoints) before retiming refuses
#: it; smaller excursions are reported (``max_violation["q"]``), since no time law moves a path
Q_OVERSHOOT_TOL = 1e-3


def position_overshoot(model: Model, q: np.ndarray) -> tuple[float, int, int]:
    """max over joints and samples of the excursion beyond [q_lower, q_upper] as a fraction
    of the joint's range (an unbounded joint: of 1 rad), with its joint and sample."""
    if q.size == 0:
        return 0.0, 0, 0
    lo = np.asarray(model.limits.q_lower, float)
    hi = np.asarray(model.limits.q_upper, float)
    span = np.where(np.isfinite(hi - lo) & (hi > lo), hi - lo, 1.0)
    qmax, qmin = q.max(axis=1), q.min(axis=1)             # per joint first: one pass each
    with np.errstate(invalid="ignore"):
        over = np.maximum(qmax - hi, lo - qmin) / span
    over = np.where(np.isfinite(over), over, -np.inf)
    j = int(np.argmax(over))
    if not over[j] > 0:
        return 0.0, j, 0
    i = int(np.argmax(q[j] - hi[j])) if qmax[j] - hi[j] >= lo[j] - qmin[j] else int(np.argmin(q[j]))
    return float(over[j]), j, i


def describe_overshoot(model: Model, q: np.ndarray, j: int, i: int, s: float,
                       time_label: str) -> str:
    """'q[j] = … past its lower|upper limit … by … at s = …' for a sample of q (nq, n)."""
    lo, hi = float(model.limits.q_lower[j]), float(model.limits.q_upper[j])
    v = float(q[j, i])
    side, by = ("upper", v - hi) if v > hi else ("lower", lo - v)
    return (f"q[{j}] = {v:.6g} past its {side} limit ({lo:.6g}, {hi:.6g}) by {by:.3g} at "
            f"s = {s:.6g} ({time_label}): the path's own excursion, not changed by retiming")


def check_positions(model: Model, pc: PathConstraints, time_label: str,
                    tol: float = Q_OVERSHOOT_TOL) -> float:
    """A path farther outside its position limits than ``tol`` × the joint's range cannot be
    retimed into them (InfeasiblePathError); returns the relative excursion otherwise."""
    over, j, i = position_overshoot(model, pc.p)
    if over > tol:
        lo, hi = model.limits.q_lower[j], model.limits.q_upper[j]
        raise InfeasiblePathError(
            f"path infeasible at {describe_point(pc, i, time_label)}: q[{j}] = "
            f"{pc.p[j, i]:.6g} outside its limits [{lo:.6g}, {hi:.6g}]")
    return over



def backed_off(pc: PathConstraints, row_factor: np.ndarray | None,
               speed_factor: np.ndarray | None) -> PathConstraints:
    """``pc`` with its limits tightened point by point: row k at grid point i reads
    |A u + B x + C + d ṡ| ≤ lim_k / row_factor[i, k] (A, B, C, d multiplied by the factor),
    and the speed bound x_max[i] (and x_inner of the intervals on either side) divided by
    speed_factor[i]² (every factor ≥ 1; (n, m) and (n,); None: none)."""
    out = replace(pc)
    if row_factor is not None and pc.m:
        f = np.asarray(row_factor, float)
        out.A, out.B, out.C = pc.A * f, pc.B * f, pc.C * f
        if pc.d is not None:
            out.d = pc.d * f[:, pc.tau_rows]
    if speed_factor is not None:
        g = np.asarray(speed_factor, float)
        out.x_max = pc.x_max / g ** 2
        if pc.x_inner is not None:
            gi = np.maximum(g[:-1], g[1:])
            out.x_inner = pc.x_inner / gi[:, None] ** 2
    return out
