"""Path-following minimum time as a CasADi/Ipopt NLP in (s, ṡ, s̈) on the s-grid.

Decision variables: ṡ_i (N+1) at the grid, s̈ on the intervals; x_i = ṡ_i².

    min  Σ_i 2 Δ_i / (ṡ_i + ṡ_{i+1})            (exact time of the time law below)

without jerk limits (``const_accel`` time law, the discrete problem toppra solves):
    x_{i+1} = x_i + 2 Δ_i u_i,     rows at s_i and s_{i+1} with (u_i, x_i) / (u_i, x_{i+1})

with jerk limits (``c1_quadratic``: s̈ continuous, u_i at the grid points):
    x_{i+1} = x_i + Δ_i (u_i + u_{i+1}),   rows at every s_i with (u_i, x_i),
    |p' s⃛ + 3 p'' ṡ s̈ + p''' ṡ³| ≤ dddq_max at both ends of every interval and at a few points inside it, s⃛ = k_i ṡ,
    k_i = (u_{i+1} − u_i) / Δ_i

At a rest end (ṡ = 0) with jerk limits s̈ = 0 there too (so q̈ = 0), and the end interval
is a phase of constant jerk (s̈ linear in s cannot leave rest in finite time, and its jerk
rows k ṡ vanish at ṡ = 0): s = Δ0 f³, ṡ = ṡ_1 f², s̈ = s̈_1 f over τ0 = 3 Δ0 / ṡ_1
(f = t / τ0), so  x_1 = 1.5 Δ0 u_1,  s⃛ = u_1 ṡ_1 / (3 Δ0)  and that interval's time is
3 Δ0 / ṡ_1 (the last interval the same, mirrored; see ``TimeLaw``).  Inside the other
intervals the jerk is k_i ṡ, at its limit only where ṡ is largest, which costs time where ṡ
changes fast (leaving rest): on the Panda lines of benchmarks/jerk_bench.py the durations
are 0.00-0.03 % above the exact optimum with the datasheet jerk, 0.4 % (N = 100) to 0.6 %
(N = 400) with a hundredth of it (there the jerk phases span many intervals).

plus ṡ_i ≤ √x_max,i (joint speeds) and the end speeds.  Damping enters the torque rows as
d ṡ exactly (ṡ is a variable here).  A const-accel time law has an impulsive jerk at every
grid point, which is why jerk limits need the second form: toppra cannot take them.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..compute.defaults import defaults
from ..errors import InfeasiblePathError, SolverError
from .constraints import PathConstraints
from .feasible import FeasibleSets

_INFEASIBLE = {"Infeasible_Problem_Detected", "Restoration_Failed", "Local_Infeasibility"}


@dataclass
class OcpResult:
    sd: np.ndarray           # (N+1,)
    u: np.ndarray            # (N,) or (N+1,)
    kind: str                # const_accel | c1_quadratic
    status: str
    iterations: int
    solve_s: float
    build_s: float
    objective: float
    rest: tuple = (False, False)   # c1_quadratic: the end intervals of constant jerk (rest ends)


def _col(v):
    return ca.DM(np.asarray(v, float).reshape(-1, 1))


def solve_ocp(pc: PathConstraints, fs: FeasibleSets, sd_start: float, sd_end: float,
              jerk: dict | None = None, mid: PathConstraints | None = None) -> OcpResult:
    """Solve the NLP above with the Ipopt settings ``defaults("retime.ocp.ipopt")``.

    ``jerk``: the jerk rows of :func:`.jerk.jerk_rows` ({"lim": (nq,) limits, "dp_l", "ddp_l",
    "dddp_l" (nq, N) path derivatives at the left ends of the intervals, "..._r" at the right
    ends, "inner": points inside the intervals}); ``mid``: the rows at the interval
    midpoints (with jerk: there s̈ and ṡ² vary inside an interval, so the rows are also
    enforced half-way, where x = x_i + Δ(3u_i + u_{i+1})/4)."""
    t_build = time.perf_counter()
    N = pc.n - 1
    delta = np.diff(pc.s)
    D = _col(delta)
    sd = ca.SX.sym("sd", N + 1)
    with_jerk = jerk is not None
    u = ca.SX.sym("sdd", N + 1 if with_jerk else N)
    x = sd * sd
    # a rest end (ṡ = 0) with jerk limits: s̈ = 0 there and its interval of constant jerk
    r0 = with_jerk and N >= 2 and sd_start == 0.0
    r1 = with_jerk and N >= 2 and sd_end == 0.0
    if with_jerk:
        # s⃛ on each interval at its left and right ends, and the end intervals' constant jerk
        k_iv = (u[1:] - u[:-1]) / D
        sddd_l, sddd_r = k_iv * sd[:-1], k_iv * sd[1:]
        if r0:
            J0 = u[1] * sd[1] / (3 * delta[0])
            sddd_l[0] = sddd_r[0] = J0
        if r1:
            Je = -u[N - 1] * sd[N - 1] / (3 * delta[-1])
            sddd_l[N - 1] = sddd_r[N - 1] = Je

    def at_fraction(frac):
        """(s̈, ṡ², ṡ, s⃛) (N,) at s_i + frac_i Δ_i on each interval (frac (N,) or scalar)."""
        frac = np.broadcast_to(np.asarray(frac, float), (N,))
        sig = _col(frac * delta)
        uf = u[:-1] + k_iv * sig
        xf = x[:-1] + 2 * u[:-1] * sig + k_iv * sig * sig
        sf = ca.sqrt(ca.fmax(xf, 0) + 1e-12)
        jf = k_iv * sf
        if r0:                          # t = f τ0, σ = Δ0 f³
            f = float(frac[0]) ** (1 / 3)
            uf[0], xf[0], sf[0], jf[0] = u[1] * f, x[1] * f**4, sd[1] * f**2, J0
        if r1:                          # time to go g τe, s_N − s = Δ g³
            g = float(1 - frac[N - 1]) ** (1 / 3)
            uf[N - 1], xf[N - 1], sf[N - 1], jf[N - 1] = (u[N - 1] * g, x[N - 1] * g**4,
                                                         sd[N - 1] * g**2, Je)
        return uf, xf, sf, jf
    g, lbg, ubg = [], [], []

    def add(expr, lo, hi):
        g.append(ca.vec(expr))
        size = int(expr.numel())
        lbg.append(np.broadcast_to(lo, expr.shape).reshape(-1, order="F"))
        ubg.append(np.broadcast_to(hi, expr.shape).reshape(-1, order="F"))
        assert lbg[-1].size == size

    if with_jerk:
        dyn = x[1:] - x[:-1] - D * (u[:-1] + u[1:])
        if r0:            # s = Δ0 f³, ṡ = ṡ_1 f², s̈ = s̈_1 f: ṡ_1² = 1.5 Δ0 s̈_1
            dyn[0] = x[1] - 1.5 * delta[0] * u[1]
        if r1:
            dyn[N - 1] = x[N - 1] + 1.5 * delta[-1] * u[N - 1]
        add(dyn, 0.0, 0.0)
        pts = [(pc, slice(None), u, x, sd)]
        if mid is not None:
            u_mid, x_mid, s_mid, _ = at_fraction(0.5)
            pts.append((mid, slice(None), u_mid, x_mid, s_mid))
            xm = np.where(np.isfinite(mid.x_max), mid.x_max, 1e20)
            add(x_mid, 0.0, xm[:, None])
    else:
        add(x[1:] - x[:-1] - 2 * D * u, 0.0, 0.0)
        pts = [(pc, slice(0, N), u, x[:-1], sd[:-1]), (pc, slice(1, N + 1), u, x[1:], sd[1:])]
    if pc.x_inner is not None and np.any(np.isfinite(pc.x_inner)):
        # the speed limits inside every interval too (see PathConstraints.x_inner)
        for k, frac in enumerate(pc.inner_fractions):
            sig = ca.DM(frac * delta)
            if with_jerk:
                xin = at_fraction(frac)[1]
            else:
                xin = x[:-1] + 2 * sig * u
            add(xin, 0.0, np.where(np.isfinite(pc.x_inner[:, k]), pc.x_inner[:, k], 1e20)[:, None])
    if pc.m:
        lim = pc.lim[None, :]
        for pk, sl, uu, xx, ss in pts:
            A, B, C = (ca.DM(v[sl]) for v in (pk.A, pk.B, pk.C))
            m = pk.m
            rows = A * ca.repmat(uu, 1, m) + B * ca.repmat(xx, 1, m) + C
            if pk.d is not None:
                dmat = np.zeros((pk.n, m))
                dmat[:, pk.tau_rows] = pk.d
                rows = rows + ca.DM(dmat[sl]) * ca.repmat(ss, 1, m)
            nrow = int(rows.shape[0])
            add(rows, -np.broadcast_to(lim, (nrow, m)), np.broadcast_to(lim, (nrow, m)))
    if with_jerk:
        jl = np.asarray(jerk["lim"], float)
        act = np.flatnonzero(np.isfinite(jl))
        for end, su, ssd, sj in (("l", u[:-1], sd[:-1], sddd_l), ("r", u[1:], sd[1:], sddd_r)):
            dp, ddp, dddp = (jerk[f"{nm}_{end}"][act].T for nm in ("dp", "ddp", "dddp"))
            na = act.size
            J_, S_, U_ = (ca.repmat(v, 1, na) for v in (sj, ssd, su))
            J = ca.DM(dp) * J_ + 3 * ca.DM(ddp) * S_ * U_ + ca.DM(dddp) * S_ * S_ * S_
            lim_j = np.broadcast_to(jl[act][None, :], (N, na))
            add(J, -lim_j, lim_j)
        # inside each interval: sigma = frac * delta, sdd = u_i + k sigma,
        # sd^2 = x_i + 2 u_i sigma + k sigma^2 (the c1_quadratic time law; the rest-end
        # intervals as in at_fraction)
        for idx, sig_np, dp_i, ddp_i, dddp_i in jerk.get("inner", []):
            idx = [int(i) for i in idx]
            frac = np.zeros(N)
            frac[idx] = np.asarray(sig_np, float) / delta[idx]
            uf, xf, sf, jf = at_fraction(frac)
            u_f, s_f, j_f = uf[idx], sf[idx], jf[idx]
            na, nr = act.size, len(idx)
            J_, S_, U_ = (ca.repmat(v, 1, na) for v in (j_f, s_f, u_f))
            J = (ca.DM(dp_i[act].T) * J_ + 3 * ca.DM(ddp_i[act].T) * S_ * U_
                 + ca.DM(dddp_i[act].T) * S_ * S_ * S_)
            lim_j = np.broadcast_to(jl[act][None, :], (nr, na))
            add(J, -lim_j, lim_j)

    dt = 2 * D / (sd[:-1] + sd[1:])
    if r0:                                   # τ0 = 3 Δ0 / ṡ_1
        dt[0] = 3 * delta[0] / sd[1]
    if r1:
        dt[N - 1] = 3 * delta[-1] / sd[N - 1]
    obj = ca.sum1(dt)
    w = ca.vertcat(sd, u)
    nlp = {"x": w, "f": obj, "g": ca.vertcat(*g)}
    opts = {"print_time": False}
    opts.update({f"ipopt.{k}": v for k, v in defaults("retime.ocp.ipopt").items()})
    solver = ca.nlpsol("retime_ocp", "ipopt", nlp, opts)

    # bounds and a guess that ignores reachability: half the maximum velocity curve,
    # capped at its median (the MVC is huge where the path barely moves)
    sd_hi = np.sqrt(np.minimum(fs.hi, pc.x_max))
    sd_lo = np.sqrt(np.maximum(fs.lo, 0.0))
    lbx_sd = np.zeros(N + 1)
    ubx_sd = np.where(np.isfinite(pc.x_max), np.sqrt(pc.x_max), np.inf)
    lbx_sd[0] = ubx_sd[0] = sd_start
    lbx_sd[-1] = ubx_sd[-1] = sd_end
    cap = np.median(sd_hi[np.isfinite(sd_hi)]) if np.any(np.isfinite(sd_hi)) else 1.0
    guess = np.clip(0.5 * np.minimum(sd_hi, cap), sd_lo, None)
    guess[0], guess[-1] = sd_start, sd_end
    xg = guess**2
    if with_jerk:
        ug = np.gradient(xg, pc.s) / 2
    else:
        ug = np.diff(xg) / (2 * delta)
    nu = int(u.numel())
    lbu, ubu = np.full(nu, -np.inf), np.full(nu, np.inf)
    if r0:
        lbu[0] = ubu[0] = ug[0] = 0.0
    if r1:
        lbu[-1] = ubu[-1] = ug[-1] = 0.0
    lbx = np.concatenate([lbx_sd, lbu])
    ubx = np.concatenate([ubx_sd, ubu])
    build_s = time.perf_counter() - t_build

    t_solve = time.perf_counter()
    sol = solver(x0=np.concatenate([guess, ug]), lbx=lbx, ubx=ubx,
                 lbg=np.concatenate(lbg), ubg=np.concatenate(ubg))
    t_solve = time.perf_counter() - t_solve
    st = solver.stats()
    status = str(st.get("return_status", "unknown"))
    wsol = np.asarray(sol["x"]).reshape(-1)
    res = OcpResult(sd=np.maximum(wsol[:N + 1], 0.0), u=wsol[N + 1:],
                    kind="c1_quadratic" if with_jerk else "const_accel", status=status,
                    iterations=int(st.get("iter_count", -1)),
                    solve_s=t_solve,
                    build_s=build_s, objective=float(sol["f"]), rest=(bool(r0), bool(r1)))
    if not st.get("success", False):
        if status in _INFEASIBLE:
            raise InfeasiblePathError(f"retime ocp: Ipopt finds no time law within the limits "
                                      f"({status}); every grid point alone is feasible, so the "
                                      "limits cannot be met while moving between them")
        raise SolverError(f"retime ocp: Ipopt failed ({status}) after {res.iterations} iterations")
    return res
