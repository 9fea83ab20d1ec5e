"""Limits along a path, in the phase plane (s, x = ṡ², u = s̈).

On a path q = p(s):  q̇ = p' ṡ,  q̈ = p' u + p'' x, and the dynamics give

    τ_gen = M p' u + (M p'' + C(p, p') p') x + g(p) − Jᵀ f_env(s) + D(p') ṡ
          =      a u +                  b x +            c           + d ṡ

(D: linear viscous damping, ∂F/∂q̇ = D q̇, so its term is linear in ṡ, not in x; see
:func:`damping_linearised`).  The actuator inputs are u_act = B⁻¹ τ_gen.  Every limit is then
a row  |A_k u + B_k x + C_k| ≤ lim_k  (a second-order constraint), and the velocity limits
are a bound  x ≤ x_max(s).  The coefficients at all grid points come from one call of one
mapped CasADi Function; nothing here loops over grid points in Python.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np

from ..compute import codegen
from ..errors import ConfigError, InfeasiblePathError
from ..models.model import Model
from ..compute.numpy_source import vectorize
from .path import GeometricPath



# ---------------------------------------------------------------------------------------
def path_dynamics_function(model: Model) -> ca.Function:
    """``path_dynamics(p, dp, ddp, f) -> (a, b, c, d)``, the torque-row coefficients (nq each).

    a = ID(p, 0, p') − ID(p, 0, 0) = M p'
    b = ID(p, p', p'') − ID(p, 0, 0) − D(p') = M p'' + C(p, p') p'
    c = ID(p, 0, 0) − Jᵀ f = g − Jᵀ f
    d = D(p')                              (damping, the coefficient of ṡ)

    Built once per model (kept with the model's Functions) with common subexpressions
    shared; evaluated on an (nq, n) block it maps over the n columns.
    """
    cache = model.__dict__.setdefault("_retime_cache", {})
    fn = cache.get("path_dynamics")
    if fn is not None:
        return fn
    nq = model.nq
    p, dp, ddp = (ca.SX.sym(n, nq) for n in ("p", "dp", "ddp"))
    f = ca.SX.sym("f", model.tip_dim)
    z = ca.SX.zeros(nq)
    ID = model.inverse_dynamics
    g0 = ID(p, z, z)
    D = model.damping(dp)
    a = ID(p, z, dp) - g0
    b = ID(p, dp, ddp) - g0 - D
    c = g0 - ca.mtimes(model.J(p).T, f) if model.has_tip else g0
    fn = ca.Function("path_dynamics", [p, dp, ddp, f], [a, b, c, D],
                     ["p", "dp", "ddp", "f"], ["a", "b", "c", "d"], {"cse": True})
    cache["path_dynamics"] = fn
    cache["path_dynamics_np"] = fast_rows(fn)
    return fn


def fast_rows(fn: ca.Function):
    """``fn`` over many columns at once: compiled C (:func:`workbench.compute.codegen.batched`) for a
    large graph (a 7-joint arm's inverse dynamics: ~0.15 µs a point), else the numpy rows of
    :mod:`workbench.compute.numpy_source` (~0.6 µs a point for that graph, no compiler); same numbers."""
    if codegen.worth_compiling(fn):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)   # slower, not wrong
            g = codegen.batched(fn)
        if g is not None:
            return g
    return vectorize(fn)


def _np_fn(model: Model, name: str):
    """The vectorised numpy twin of a cached Function (see :mod:`workbench.compute.numpy_source`)."""
    {"path_dynamics": path_dynamics_function, "tau_gen": actuator_dynamics_function}[name](model)
    return model.__dict__["_retime_cache"][name + "_np"]


def eval_path_dynamics(model: Model, p, dp, ddp, f):
    """(a, b, c, d), each (nq, n), at n path points in one vectorised call."""
    return _np_fn(model, "path_dynamics")(p, dp, ddp, f)


def eval_tau_gen(model: Model, q, dq, ddq, f=None) -> np.ndarray:
    """(nq, n) generalized force M q̈ + C q̇ + g + D q̇ − Jᵀ f at n samples, one call
    (f None: no tool force, and the cheaper graph without the Jacobian)."""
    if f is None:
        cache = model.__dict__.setdefault("_retime_cache", {})
        if "id_np" not in cache:
            cache["id_np"] = fast_rows(model.inverse_dynamics)
        return cache["id_np"](q, dq, ddq)[0]
    return _np_fn(model, "tau_gen")(q, dq, ddq, f)[0]


def piecewise_motion_function(model: Model) -> ca.Function:
    """``piecewise_motion(c, d, sd, sdd) -> (q, dq, ddq, tau)`` at a sample of a path made
    of polynomial pieces: c = [p: c3 c2 c1 c0 | p': c3 c2 c1 c0 | p'': c2 c1 c0] (nq rows
    each, in d = s − knot), q = p, q̇ = p' ṡ, q̈ = p' s̈ + p'' ṡ², τ = ID(q, q̇, q̈) (no tool
    force).  A spline through waypoints and a planned path (trapezoidal, Hermite-Simpson,
    whose p' and p'' are the plan's own q̇ and q̈ interpolants) both come in this form, so
    their samples cost one compiled pass from coefficients to torques."""
    cache = model.__dict__.setdefault("_retime_cache", {})
    fn = cache.get("piecewise_motion")
    if fn is None:
        nq = model.nq
        c = ca.SX.sym("c", 11 * nq)
        d, v, a = ca.SX.sym("d"), ca.SX.sym("sd"), ca.SX.sym("sdd")
        blk = [c[k * nq:(k + 1) * nq] for k in range(11)]
        p = ((blk[0] * d + blk[1]) * d + blk[2]) * d + blk[3]
        dp = ((blk[4] * d + blk[5]) * d + blk[6]) * d + blk[7]
        ddp = (blk[8] * d + blk[9]) * d + blk[10]
        dq, ddq = dp * v, dp * a + ddp * v * v
        fn = ca.Function("piecewise_motion", [c, d, v, a],
                         [p, dq, ddq, model.inverse_dynamics(p, dq, ddq)],
                         ["c", "d", "sd", "sdd"], ["q", "dq", "ddq", "tau"], {"cse": True})
        cache["piecewise_motion"] = fn
        cache["piecewise_motion_np"] = fast_rows(fn)
    return fn


def eval_piecewise_motion(model: Model, table, piece, d, sd, sdd):
    """q, q̇, q̈, τ (each (nq, n)) at n samples of a piecewise-polynomial path (see
    :func:`piecewise_motion_function`): ``table`` (11 nq, pieces) of coefficients, ``piece``
    (n,) the column of each sample; one vectorised call (compiled: the columns are picked in
    C)."""
    piecewise_motion_function(model)
    fn = model.__dict__["_retime_cache"]["piecewise_motion_np"]
    coef = (codegen.Picked(table, piece) if getattr(fn, "compiled", False)
            else np.asarray(table)[:, piece])
    return fn(coef, d[None, :], sd[None, :], sdd[None, :])


def actuator_dynamics_function(model: Model) -> ca.Function:
    """``actuator_tau(q, dq, ddq, f) -> tau``: the generalized force M q̈ + C q̇ + g + D q̇ − Jᵀ f
    (the inverse dynamics; ``inverse_dynamics_ext`` when the model has a tool)."""
    cache = model.__dict__.setdefault("_retime_cache", {})
    fn = cache.get("tau_gen")
    if fn is None:
        q, dq, ddq = (ca.SX.sym(n, model.nq) for n in ("q", "dq", "ddq"))
        f = ca.SX.sym("f", model.tip_dim)
        tau = (model.inverse_dynamics_ext(q, dq, ddq, f) if model.has_tip
               else model.inverse_dynamics(q, dq, ddq))
        fn = ca.Function("tau_gen", [q, dq, ddq, f], [tau], ["q", "dq", "ddq", "f"], ["tau"],
                         {"cse": True})
        cache["tau_gen"] = fn
        cache["tau_gen_np"] = fast_rows(fn)
    return fn


def damping_kind(model: Model) -> str:
    """'none', 'linear' or 'nonlinear' for the model's ∂F/∂q̇."""
    cache = model.__dict__.setdefault("_retime_cache", {})
    if "damping_kind" not in cache:
        D = model.damping_expr
        if D.is_zero() or ca.simplify(ca.norm_1(D)).is_zero():
            kind = "none"
        elif ca.depends_on(ca.jacobian(D, model.dq), model.dq) or ca.depends_on(D, model.q):
            kind = "nonlinear"
        else:
            kind = "linear"
        cache["damping_kind"] = kind
    return cache["damping_kind"]


def actuation_inverse(model: Model) -> np.ndarray | None:
    """B⁻¹ (nu, nq) for a square invertible B; None when B = I."""
    cache = model.__dict__.setdefault("_retime_cache", {})
    if "Binv" in cache:
        return cache["Binv"]
    B = np.asarray(model.B, float)
    if B.shape[0] == B.shape[1] and np.array_equal(B, np.eye(B.shape[0])):
        cache["Binv"] = None
        return None
    if B.shape[0] != B.shape[1]:
        raise ConfigError(f"retime with torque limits needs a fully actuated model; "
                          f"'{model.name}' has nu = {model.nu} < nq = {model.nq} (along a "
                          "fixed path the unactuated rows would be equality constraints)",
                          "retime.constraints")
    if np.linalg.matrix_rank(B) < B.shape[0]:
        raise ConfigError(f"model '{model.name}': actuation matrix B is singular",
                          "retime.constraints")
    cache["Binv"] = np.linalg.inv(B)
    return cache["Binv"]


#: where inside every grid interval the speed limits also hold (fractions of the interval)
INNER_FRACTIONS = (1 / 3, 2 / 3)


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
        out = object.__new__(PathConstraints)
        out.__dict__.update(self.__dict__)
        out.d = None
        return out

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
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(np.isfinite(vmax)[:, None], np.abs(dpi) / vmax[:, None], 0.0)
        rmax = r.max(axis=0).reshape(n - 1, frac.size)
        with np.errstate(divide="ignore"):
            x_inner = np.where(rmax > 0, 1.0 / np.maximum(rmax, 1e-300) ** 2, np.inf)

    return PathConstraints(s=s, names=names, A=stack(A), B=stack(Bx), C=stack(Cc),
                           lim=np.concatenate(L) if L else np.zeros(0), x_max=x_max, vel=vel,
                           vel_names=[f"dq[{j}]" for j in range(nq)], p=p, dp=dp, ddp=ddp,
                           f=f, d=d, tau_rows=tau_rows, x_inner=x_inner,
                           inner_fractions=tuple(INNER_FRACTIONS) if x_inner is not None else ())


# ---------------------------------------------------------------------------------------
@dataclass
class FeasibleSets:
    """Per grid point, the squared velocities x for which some u satisfies every row.

    ``lo, hi`` (n,): the interval [lo, hi] (the maximum velocity curve is √hi), ``hi_by``
    (n,) names what bounds hi; ``empty`` (n,) bool; ``why`` (n,) names the culprit where empty.
    """

    lo: np.ndarray
    hi: np.ndarray
    hi_by: np.ndarray
    empty: np.ndarray
    why: np.ndarray


def _row_bounds(pc: PathConstraints, sl, tol: float):
    """Per point of ``sl`` and row: u ∈ [gL − h x, gU − h x] (rows with A ≠ 0), the x bounds
    [dnz, upz] of rows with A = 0, and ``badz``: a row with A = B = 0 over its limit."""
    A, B, C = pc.A[sl], pc.B[sl], pc.C[sl]
    L = pc.lim[None, :]
    zero = np.abs(A) <= tol * np.maximum(1.0, np.abs(B))
    Ai = np.where(zero, 1.0, A)
    h = np.where(zero, 0.0, B / Ai)
    sL = np.sign(Ai) * L
    gU = np.where(zero, np.inf, (sL - C) / Ai)
    gL = np.where(zero, -np.inf, (-sL - C) / Ai)
    if not zero.any():              # the common case: every row bounds u
        n, m = A.shape
        return (zero, h, gU, gL, np.full((n, m), np.inf), np.full((n, m), -np.inf),
                np.zeros(n, bool))
    # rows with A = 0:  −lim − C ≤ B x ≤ lim − C
    with np.errstate(divide="ignore", invalid="ignore"):
        Bz = np.where(zero, B, 0.0)
        upz = np.where(zero & (Bz > 0), (L - C) / np.where(Bz > 0, Bz, 1.0),
                       np.where(zero & (Bz < 0), (-L - C) / np.where(Bz < 0, Bz, 1.0), np.inf))
        dnz = np.where(zero & (Bz > 0), (-L - C) / np.where(Bz > 0, Bz, 1.0),
                       np.where(zero & (Bz < 0), (L - C) / np.where(Bz < 0, Bz, 1.0), -np.inf))
    badz = (zero & (Bz == 0) & (np.abs(C) > L)).any(axis=1)
    return zero, h, gU, gL, upz, dnz, badz


def _pairwise(h, gU, gL, tol: float):
    """Exact x range from every pair of rows (p, q): (h_p − h_q) x ≤ gU_p − gL_q.

    Returns hi, lo, the pair index (p·m + q) bounding hi, and ``bad`` (parallel rows whose
    u ranges never meet).  O(m²) a point: the reference for :func:`_active_pair`.
    """
    nb = h.shape[0]
    k = h[:, :, None] - h[:, None, :]                          # (nb, p, q)
    with np.errstate(invalid="ignore"):
        r = gU[:, :, None] - gL[:, None, :]
    kpos, kneg = k > tol, k < -tol
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = r / np.where(kpos | kneg, k, 1.0)
    upf = np.where(kpos, ratio, np.inf).reshape(nb, -1)
    dnf = np.where(kneg, ratio, -np.inf).reshape(nb, -1)
    bad = (~kpos & ~kneg & (r < 0)).reshape(nb, -1).any(axis=1)
    ipair = np.argmin(upf, axis=1)
    return upf[np.arange(nb), ipair], dnf.max(axis=1), ipair, bad


def _active_pair(h, gU, gL, x_hi, x_lo, tol: float, iters: int):
    """The ends of {x : max_p (gL_p − h_p x) ≤ min_q (gU_q − h_q x)} ∩ [x_lo, x_hi].

    φ(x) = min_q U_q(x) − max_p L_p(x) is concave and piecewise linear, and every pair's
    line U_q − L_p lies above it; so stepping from the right (left) end to the root of the
    line of the pair active there never passes the largest (smallest) root and reaches it
    in a few steps (O(m) a step instead of O(m²) for all pairs).  Returns hi, lo, the
    (p, q) of hi's binding pair (−1: hi = x_hi), ``empty`` and ``ok`` (False where the
    steps did not settle: the caller falls back to :func:`_pairwise` there).
    """
    nb, m = h.shape
    hmask_hi = np.where(np.isfinite(gU), h, -np.inf)     # rows with A = 0 bound no u
    hmask_lo = np.where(np.isfinite(gL), h, np.inf)
    empty = np.zeros(nb, bool)
    ok = np.ones(nb, bool)
    bind = np.full((nb, 2), -1)

    def phi(x, idx):
        with np.errstate(invalid="ignore"):
            U = gU[idx] - h[idx] * x[:, None]
            Lw = gL[idx] - h[idx] * x[:, None]
        q = np.argmin(U, axis=1)
        p = np.argmax(Lw, axis=1)
        r = np.arange(idx.size)
        u, lw = U[r, q], Lw[r, p]
        return u - lw, p, q, 1e-9 * np.maximum(1.0, np.maximum(np.abs(u), np.abs(lw)))

    out = []
    for side in (1, -1):           # 1: the largest root, from x_hi; −1: the smallest, from x_lo
        x = (x_hi if side == 1 else x_lo).astype(float).copy()
        # an infinite end: start at the root of the steepest pair (above every root)
        inf = ~np.isfinite(x)
        if np.any(inf):
            i = np.flatnonzero(inf)
            q = np.argmax(hmask_hi[i], axis=1)
            p = np.argmin(hmask_lo[i], axis=1)
            s = h[i, q] - h[i, p]
            with np.errstate(divide="ignore", invalid="ignore"):
                root = (gU[i, q] - gL[i, p]) / s
            x[i] = np.where(s > tol, root, np.inf)
            flat = ~(s > tol)
            if np.any(flat):       # all rows parallel: u ranges meet for all x or for none
                j = i[flat]
                empty[j] |= np.min(gU[j], axis=1) < np.max(gL[j], axis=1)
        act = np.flatnonzero(np.isfinite(x) & ~empty)
        moved = np.zeros(nb, bool)
        for _ in range(iters):
            if act.size == 0:
                break
            f, p, q, ftol = phi(x[act], act)
            done = f >= -ftol
            if side == 1:
                bind[act[done & moved[act]], 0] = p[done & moved[act]]
                bind[act[done & moved[act]], 1] = q[done & moved[act]]
            keep = ~done
            act, p, q, f, ftol = act[keep], p[keep], q[keep], f[keep], ftol[keep]
            s = side * (h[act, q] - h[act, p])          # the line rises towards the root
            # a pair that does not rise towards the other end: no root that way (empty), or
            # a tie at a kink picked the wrong pair; the exact pairwise answer decides
            dead = ~(s > tol)
            ok[act[dead]] = False
            act, p, q, s = act[~dead], p[~dead], q[~dead], s[~dead]
            with np.errstate(divide="ignore", invalid="ignore"):
                xn = (gU[act, q] - gL[act, p]) / (side * s)
            stuck = ~(side * (x[act] - xn) > 0)          # no progress: ties at a kink
            ok[act[stuck]] = False
            act, xn = act[~stuck], xn[~stuck]
            x[act] = xn
            moved[act] = True
        ok[act] = False
        out.append(x)
    hi, lo = out
    empty |= _is_empty(lo, hi)
    return hi, lo, bind, empty, ok


def _start_sets(pc: PathConstraints, tol: float):
    """lo, hi, hi_by from the speed limits and the rows with A = 0 (which bound x alone),
    and the rows' u bounds (zero, h, gU, gL, badz; None without rows)."""
    n = pc.n
    lo = np.zeros(n)
    hi = pc.x_max.astype(float).copy()
    vj = np.argmax(pc.vel, axis=1) if pc.vel.size else np.zeros(n, int)
    hi_by = np.where(np.isfinite(hi), np.array(pc.vel_names, dtype=object)[vj], "").astype(object)
    if pc.m == 0:
        return lo, hi, hi_by, None
    zero, h, gU, gL, upz, dnz, badz = _row_bounds(pc, slice(0, n), tol)
    iz = np.argmin(upz, axis=1)
    hz = upz[np.arange(n), iz]
    by_zero = hz < hi
    hi_by[by_zero] = np.array(pc.names, dtype=object)[iz[by_zero]]
    return (np.maximum(lo, dnz.max(axis=1)), np.minimum(hi, hz), hi_by,
            (zero, h, gU, gL, badz))


def _sets(pc: PathConstraints, lo, hi, hi_by, empty) -> FeasibleSets:
    why = np.full(pc.n, "", dtype=object)
    for j in np.flatnonzero(empty):
        why[j] = _explain_empty(pc, j, lo[j], hi[j], hi_by[j])
    return FeasibleSets(lo, hi, hi_by, empty, why)


def _is_empty(lo, hi):
    return lo > hi * (1 + 1e-9) + 1e-12


def feasible_sets(pc: PathConstraints, tol: float = 1e-12) -> FeasibleSets:
    """Solve the 2-variable LP  max / min x  s.t. rows, 0 ≤ x ≤ x_max  at every point at once.

    Row k, −lim ≤ A u + B x + C ≤ lim with A ≠ 0, bounds u on both sides:
    gL_k − h_k x ≤ u ≤ gU_k − h_k x  (h = B/A, gU|gL = (±sign(A) lim − C)/A).  Some u exists
    iff every pair (p, q) has (h_p − h_q) x ≤ gU_p − gL_q; a row with A = 0 bounds x directly.
    The ends are found by :func:`_active_pair` (a few O(m) steps a point), with the O(m²)
    pairwise solution where those steps do not settle.
    """
    lo, hi, hi_by, rows = _start_sets(pc, tol)
    if rows is None:
        return _sets(pc, lo, hi, hi_by, np.zeros(pc.n, bool))
    zero, h, gU, gL, badz = rows
    if np.all(zero):
        return _sets(pc, lo, hi, hi_by, badz | _is_empty(lo, hi))
    m = pc.m
    pair_names = _pair_names(tuple(pc.names))
    xh, xl, bind, emp, ok = _active_pair(h, gU, gL, hi, lo, tol, iters=4 * m + 4)
    pb = bind[:, 0] >= 0
    hi_by[pb] = pair_names[bind[pb, 0] * m + bind[pb, 1]]
    if not np.all(ok):                      # the exact O(m²) answer where steps stalled
        j = np.flatnonzero(~ok)
        hp, dn, ipair, bad = _pairwise(h[j], gU[j], gL[j], tol)
        xh[j] = np.minimum(hi[j], hp)
        xl[j] = np.maximum(lo[j], dn)
        byp = hp < hi[j]
        hi_by[j[byp]] = pair_names[ipair[byp]]
        emp[j] = bad | _is_empty(xl[j], xh[j])
    return _sets(pc, np.maximum(lo, xl), np.minimum(hi, xh), hi_by, emp | badz)


def feasible_sets_pairwise(pc: PathConstraints, tol: float = 1e-12) -> FeasibleSets:
    """:func:`feasible_sets` by every pair of rows at every point (the O(m²) reference)."""
    lo, hi, hi_by, rows = _start_sets(pc, tol)
    if rows is None:
        return _sets(pc, lo, hi, hi_by, np.zeros(pc.n, bool))
    zero, h, gU, gL, badz = rows
    hp, dn, ipair, bad = _pairwise(h, gU, gL, tol)
    byp = hp < hi
    hi_by[byp] = _pair_names(tuple(pc.names))[ipair[byp]]
    hi, lo = np.minimum(hi, hp), np.maximum(lo, dn)
    return _sets(pc, lo, hi, hi_by, bad | badz | _is_empty(lo, hi))


@lru_cache(maxsize=64)
def _pair_names(names: tuple) -> np.ndarray:
    """'a+b' (sorted; 'a' alone when a = b) for every ordered pair of row names."""
    return np.array(["+".join(sorted({a, b})) for a in names for b in names], dtype=object)


def _explain_empty(pc: PathConstraints, i: int, lo: float, hi: float, hi_by: str) -> str:
    """Why no (u, x) fits at grid point i: a row violated at rest, or conflicting rows."""
    static = np.abs(pc.C[i]) - pc.lim
    if pc.m and np.max(static) > 0:
        k = int(np.argmax(static))
        what = "gravity and the tool force" if pc.f is not None else "gravity"
        return (f"{pc.names[k]} = {pc.C[i, k]:.4g} from {what} alone, beyond its limit "
                f"{pc.lim[k]:.4g} (margin applied), and no speed or acceleration along the path "
                "can offset it there")
    return (f"no path acceleration satisfies every limit for ṡ² in [{lo:.4g}, {hi:.4g}] "
            f"(bounded by {hi_by or 'nothing'})")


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


def raise_if_infeasible(pc: PathConstraints, fs: FeasibleSets, sd_start: float, sd_end: float,
                        time_label: str) -> None:
    """InfeasiblePathError for the first grid point with no feasible velocity, or for an end
    velocity outside the feasible set there."""
    bad = np.flatnonzero(fs.empty)
    if bad.size:
        i = int(bad[0])
        more = f" ({bad.size} grid points in all)" if bad.size > 1 else ""
        raise InfeasiblePathError(f"path infeasible at {describe_point(pc, i, time_label)}: "
                                  f"{fs.why[i]}{more}")
    for i, sd, name in ((0, sd_start, "start"), (pc.n - 1, sd_end, "goal")):
        x = sd * sd
        if sd == 0.0 and pc.m:
            # at rest at an end the pose is held (before the start, after the goal): u = 0
            over = np.abs(pc.C[i]) - pc.lim
            if np.max(over) > 0:
                k = int(np.argmax(over))
                what = "gravity and the tool force" if pc.f is not None else "gravity"
                raise InfeasiblePathError(
                    f"path infeasible at its {name}, {describe_point(pc, i, time_label)}: "
                    f"holding the {name} pose at rest needs {pc.names[k]} = {pc.C[i, k]:.4g} "
                    f"({what} alone), beyond its limit {pc.lim[k]:.4g} (margin applied)")
        if x > fs.hi[i] * (1 + 1e-6) + 1e-12:
            raise InfeasiblePathError(
                f"path infeasible at its {name}, {describe_point(pc, i, time_label)}: the "
                f"{name} velocity needs ṡ = {sd:.6g} but {fs.hi_by[i] or 'the limits'} allow(s) "
                f"at most ṡ = {np.sqrt(fs.hi[i]):.6g}")
        if x < fs.lo[i] * (1 - 1e-6) - 1e-12:
            raise InfeasiblePathError(
                f"path infeasible at its {name}, {describe_point(pc, i, time_label)}: the "
                f"{name} velocity ṡ = {sd:.6g} is below the slowest feasible ṡ = "
                f"{np.sqrt(fs.lo[i]):.6g}")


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
