"""The optimal control problem a problem file's ``task`` describes, and its transcription.

    minimize   w_e ∫|τ|² dt + w_t T + w_E ∫ sqrt((Bτ·q̇)² + ε²) − ε dt + w_s ∫|τ̇|² dt
    subject to M(q) q̈ + C(q, q̇) q̇ + g(q) + ∂F/∂q̇ = B τ + J(q)ᵀ f_env(t)     (dynamics)
               bounds on q, q̇, q̈, τ; start and goal (a key left out is free);
               waypoints (q or tool position, ± tol) at knots; |p − c| ≥ r (obstacles);
               n·(p − p_s) = 0 (and p = at) in a press window, n·(p − p_s) ≥ 0 outside

:class:`OCP` holds the problem, independent of the method. :class:`Transcribed` lays it out
on a mesh with a :class:`~.transcriptions.Transcription` and builds the NLP once (SX,
per-interval Functions mapped over the horizon); it also names every variable and
constraint so that a failed solve can say which constraint it could not meet, and when.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..errors import ConfigError
from .transcriptions import Transcription

EVENT_TOL = 1e-9


# ---------------------------------------------------------------------------------------
class Dynamics:
    """The model's dynamics as SX Functions of one point (q, q̇, q̈, τ, f_env)."""

    def __init__(self, model):
        self.model = model
        nq, nu = model.nq, model.nu
        self.ne = ne = model.tip_dim if model.has_tip else 0
        q, dq, ddq = ca.SX.sym("q", nq), ca.SX.sym("dq", nq), ca.SX.sym("ddq", nq)
        u, e = ca.SX.sym("tau", nu), ca.SX.sym("f_env", ne)
        B = ca.DM(model.B)
        if ne:
            gen = model.inverse_dynamics_ext(q, dq, ddq, e)
            acc = model.forward_dynamics_ext(q, dq, u, e)
        else:
            gen = model.inverse_dynamics(q, dq, ddq)
            acc = model.forward_dynamics(q, dq, u)
        # common subexpressions once (the model's terms repeat sin/cos products): ~25 % fewer
        # instructions in every evaluation and derivative
        cse = getattr(ca, "cse", lambda e: e)
        gen, acc = cse(gen), cse(acc)
        # implicit: M q̈ + C q̇ + g + ∂F/∂q̇ − Jᵀ f_env − B τ = 0 (no M⁻¹)
        self.res_fn = ca.Function("dynamics_residual", [q, dq, ddq, u, e],
                                  [gen - ca.mtimes(B, u)], ["q", "dq", "ddq", "tau", "f_env"],
                                  ["r"])
        # explicit: q̈ = M⁻¹(B τ + Jᵀ f_env − C q̇ − g − ∂F/∂q̇)
        self.fd_fn = ca.Function("dynamics_explicit", [q, dq, u, e], [acc],
                                 ["q", "dq", "tau", "f_env"], ["ddq"])
        self._fd_num = model.forward_dynamics_ext if ne else model.forward_dynamics

    def residual(self, q, dq, ddq, u, e):
        return self.res_fn(q, dq, ddq, u, e)

    def acceleration(self, q, dq, u, e):
        return self.fd_fn(q, dq, u, e)

    def acceleration_num(self, q, dq, u, e) -> np.ndarray:
        """Numeric q̈ for (n,) or (n, K) inputs."""
        if self.ne:
            out = self._fd_num(q, dq, u, e)
        else:
            out = self._fd_num(q, dq, u)
        out = np.array(out)
        return out.reshape(-1) if np.ndim(q) == 1 else out


# ---------------------------------------------------------------------------------------
class OCP:
    """Task, limits and model of one problem (no method in here)."""

    def __init__(self, problem, model):
        self.problem = problem
        self.model = model
        self.task = task = problem.task
        self.limits = model.limits
        self.nq, self.nu = model.nq, model.nu
        self.ne = model.tip_dim if model.has_tip else 0
        self.free_time = task.free_time
        d = task.duration
        if self.free_time:
            self.T_bounds = (float(d.min), float(d.max))
            self.T_guess = float(d.guess)
        else:
            self.T_bounds = (float(d), float(d))
            self.T_guess = float(d)
        self.objective = task.objective
        opts = dict(problem.plan.options or {})
        self.energy_eps = float(opts.get("energy_eps", 0.1))
        self.dyn = Dynamics(model)
        if self.free_time:
            timed = []
            if task.waypoints:
                timed.append("task.waypoints")
            if task.contact is not None and task.contact.press is not None:
                timed.append("task.contact.press")
            if task.ee_load is not None and task.ee_load.t is not None:
                timed.append("task.ee_load.t")
            if timed:
                raise ConfigError("given times need a fixed final time (duration: <seconds>), "
                                  "the duration here is free", timed[0])

    # -- timing ----------------------------------------------------------------------------
    def events(self) -> list[float]:
        """Times that must be knots: waypoints, the press window's start and end."""
        ev = [float(w.t) for w in self.task.waypoints]
        c = self.task.contact
        if c is not None and c.press is not None:
            ev += [float(c.press.start), float(c.press.end)]
        return ev

    def initial_mesh(self, N: int) -> np.ndarray:
        """(N+1,) knot fractions s_k in [0, 1]: uniform between the event times, each
        segment given intervals in proportion to its length."""
        T = self.T_guess
        cuts = sorted({e / T for e in self.events() if EVENT_TOL < e < T - EVENT_TOL})
        bps = np.array([0.0] + cuts + [1.0])
        L = np.diff(bps)
        n = np.maximum(1, np.round(N * L).astype(int))
        while n.sum() > N and (n > 1).any():
            i = np.argmin(np.where(n > 1, L / n, np.inf))
            n[i] -= 1
        while n.sum() < N:
            n[np.argmax(L / n)] += 1
        s = np.concatenate([np.linspace(bps[i], bps[i + 1], n[i] + 1)[:-1] for i in range(len(L))]
                           + [[1.0]])
        return s

    def f_env(self, t: np.ndarray) -> np.ndarray:
        """(ne, K) force the world applies to the tool: −ee_load, + force·n in the window."""
        t = np.atleast_1d(np.asarray(t, float))
        E = np.zeros((self.ne, t.size))
        if not self.ne:
            return E
        if self.task.ee_load is not None:
            E -= self.task.ee_load.force_at(t).reshape(self.ne, -1)
        E += self.press_force(t)
        return E

    def in_window(self, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, float))
        c = self.task.contact
        if c is None or c.press is None:
            return np.zeros(t.size, bool)
        return (t >= c.press.start - EVENT_TOL) & (t <= c.press.end + EVENT_TOL)

    def press_force(self, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, float))
        c = self.task.contact
        E = np.zeros((self.ne, t.size))
        if c is not None and c.press is not None:
            n = np.asarray(c.surface.normal, float)[:, None]
            E += c.press.force * n * self.in_window(t)[None, :]
        return E


# ---------------------------------------------------------------------------------------
@dataclass
class Block:
    """A named group of constraints: ``expr`` (nrow, ncol), rows named, columns timed."""

    name: str
    expr: ca.MX
    lb: np.ndarray
    ub: np.ndarray
    rows: list[str]
    cols: np.ndarray          # (ncol,) point index (or interval index) of each column
    kind: str                 # defect | dynamics | path
    per_interval: bool = False
    offset: int = 0

    @property
    def size(self) -> int:
        return int(self.expr.numel())


@dataclass
class Layout:
    """Where each variable lives in the decision vector w."""

    nv: int                   # variables per point
    P: int                    # points
    rows: dict = field(default_factory=dict)   # name -> slice of the per-point rows
    nz: int = 0
    N: int = 0
    free_T: bool = False

    @property
    def n_point_vars(self) -> int:
        return self.nv * self.P

    @property
    def size(self) -> int:
        return self.n_point_vars + self.nz * self.N + int(self.free_T)


class StageLayout:
    """The NLP of a :class:`Transcribed` laid out stage by stage, as Fatrop's Riccati
    recursion needs it (and CasADi's ``structure_detection: manual`` describes it).

    Stage k = 0..N-1 has the state x_k = [v_k; T_k] (v_k all variables of knot k, T_k the
    final time when it is free) and the input u_k = [the interval's interior points;
    its stage variables Z_k; c_k, a copy of knot k+1's variables]; stage N has x_N only.
    Every constraint and cost term of interval k reads knot k+1 through the copy c_k, so
    it depends on stage k alone, and the gap-closing rows x_{k+1} − [c_k; T_k] = 0 are
    linear with an identity on x_{k+1}. Decision vector [x_0, u_0, x_1, u_1, ..., x_N];
    constraints [gap_0, stage 0's, gap_1, stage 1's, ..., stage N's]. The same
    discretisation as the plain layout: at a solution c_k = v_{k+1} and T_k = T.

    Index maps (numpy): ``src[i]`` the plain-layout index each stage variable takes its
    value from, ``dst[j]`` the stage variable that plain variable j is read back from,
    ``gpos[r]`` the stage row of plain constraint row r."""

    def __init__(self, tr: "Transcribed"):
        L, N, m, P = tr.layout, tr.N, tr.m, tr.P
        nv, nz, free = L.nv, L.nz, L.free_T
        self.N, self.free_T = N, free
        self.nx = [nv + int(free)] * (N + 1)
        self.nu = [(m - 1) * nv + nz + nv] * N + [0]
        pos_V = np.zeros((nv, P), int)
        pos_Vc = np.zeros((nv, N), int)
        pos_Z = np.zeros((nz, N), int)
        pos_T = np.zeros(N + 1, int)
        self.x_start = np.zeros(N + 1, int)          # first index of x_k
        off = 0
        for k in range(N + 1):
            self.x_start[k] = off
            pos_V[:, k * m] = off + np.arange(nv)
            off += nv
            if free:
                pos_T[k] = off
                off += 1
            if k == N:
                break
            for i in range(1, m):
                pos_V[:, k * m + i] = off + np.arange(nv)
                off += nv
            pos_Z[:, k] = off + np.arange(nz)
            off += nz
            pos_Vc[:, k] = off + np.arange(nv)
            off += nv
        self.n = off
        self.stage_of_x = np.searchsorted(self.x_start, np.arange(off), side="right") - 1
        self.pos_V, self.pos_Vc, self.pos_Z, self.pos_T = pos_V, pos_Vc, pos_Z, pos_T
        nV = L.n_point_vars
        src = np.zeros(off, int)
        src[pos_V.reshape(-1, order="F")] = np.arange(nV)
        ends = tr.knot_index[1:]
        src[pos_Vc.reshape(-1, order="F")] = (ends[None, :] * nv + np.arange(nv)[:, None]).reshape(-1, order="F")
        src[pos_Z.reshape(-1, order="F")] = nV + np.arange(nz * N)
        dst = np.zeros(L.size, int)
        dst[:nV] = pos_V.reshape(-1, order="F")
        dst[nV:nV + nz * N] = pos_Z.reshape(-1, order="F")
        if free:
            src[pos_T] = L.size - 1
            dst[-1] = pos_T[0]
        self.src, self.dst = src, dst
        self.copy = np.zeros(off, bool)                # the copies c_k (no bounds of their own)
        self.copy[pos_Vc.reshape(-1)] = True
        self.x = ca.MX.sym("w_stage", off)

    def finish(self, tr: "Transcribed"):
        """Order the constraints by stage and add the gap-closing rows; then express the
        plain layout's g and J (``tr.w``) through the stage NLP."""
        N, m, P = self.N, tr.m, tr.P
        ws = self.x
        stage_of_row = np.zeros(tr.g.shape[0], int)
        for b in tr.blocks:
            nrow = b.expr.shape[0]
            cols = np.asarray(b.cols, int)
            # an interval's rows in its stage; a point's in the stage it is a variable of
            st = cols if b.per_interval else np.minimum(cols // m, N)
            stage_of_row[b.offset:b.offset + b.size] = np.repeat(st, nrow)
        nxs = self.nx
        gaps = []
        for k in range(N):
            xk1 = ws[self.x_start[k + 1]:self.x_start[k + 1] + nxs[k + 1]]
            rhs = [ws[list(self.pos_Vc[:, k])]]
            if tr.layout.free_T:
                rhs.append(ws[int(self.pos_T[k])])
            gaps.append(xk1 - ca.vertcat(*rhs))
        ng_plain = tr.g.shape[0]
        order, self.ng = [], []
        gpos = np.zeros(ng_plain, int)
        gap_rows = np.zeros(0, int)
        row = 0
        for k in range(N + 1):
            if k < N:
                r = ng_plain + k * nxs[k + 1] + np.arange(nxs[k + 1])
                order += list(r)
                gap_rows = np.concatenate([gap_rows, row + np.arange(nxs[k + 1])])
                row += nxs[k + 1]
            mine = np.flatnonzero(stage_of_row == k)
            order += list(mine)
            gpos[mine] = row + np.arange(mine.size)
            row += mine.size
            self.ng.append(int(mine.size))
        g_all = ca.vertcat(tr.g, *gaps)
        self.g = g_all[[int(i) for i in order]] if order else ca.MX(0, 1)
        self.f = tr.J
        self.gpos, self.gap_rows = gpos, gap_rows
        self.n_g = row
        self.lbg = np.zeros(row)
        self.ubg = np.zeros(row)
        self.lbg[gpos], self.ubg[gpos] = tr.lbg, tr.ubg
        # the plain layout's expressions, through the stage vector
        fn = ca.Function("stage_nlp", [ws], [tr.g, tr.J])
        ws_of_w = tr.w[list(self.src)]
        tr.g, tr.J = fn(ws_of_w)

    # -- maps -------------------------------------------------------------------------------
    def nlp(self) -> dict:
        return {"x": self.x, "f": self.f, "g": self.g}

    def structure(self) -> dict:
        """CasADi's fatrop options for ``structure_detection: manual``."""
        return {"N": self.N, "nx": list(self.nx), "nu": list(self.nu), "ng": list(self.ng)}

    def to_stage_x(self, w) -> np.ndarray:
        return np.asarray(w, float).reshape(-1)[self.src]

    def to_stage_bounds(self, lbx, ubx) -> tuple[np.ndarray, np.ndarray]:
        lb, ub = self.to_stage_x(lbx), self.to_stage_x(ubx)
        lb[self.copy], ub[self.copy] = -np.inf, np.inf
        return lb, ub

    def from_stage_x(self, ws) -> np.ndarray:
        return np.asarray(ws, float).reshape(-1)[self.dst]

    def to_stage_g(self, g, fill=0.0) -> np.ndarray:
        out = np.full(self.n_g, fill)
        out[self.gpos] = np.asarray(g, float).reshape(-1)
        return out

    def from_stage_g(self, gs) -> np.ndarray:
        return np.asarray(gs, float).reshape(-1)[self.gpos]

    def from_stage_lam_x(self, lam) -> np.ndarray:
        """Bound multipliers on the plain layout (the T_k copies' summed into T)."""
        lam = np.asarray(lam, float).reshape(-1)
        out = lam[self.dst].copy()
        if self.free_T:
            out[-1] = lam[self.pos_T].sum()
        return out


class Transcribed:
    """The NLP of an :class:`OCP` on a mesh with a scheme, built once.

    Decision vector w = [vec(V); vec(Z); T], V (nv, P) the per-point variables
    [q; q̇; (q̈ in the implicit form); τ], Z (nz, N) per-interval variables (RK4 stage q̈ in
    implicit multiple shooting), T the final time when it is free.
    """

    def __init__(self, ocp: OCP, scheme: Transcription, mesh: np.ndarray, implicit: bool = True,
                 compile="auto", stagewise: bool = False, assemble: bool = False):
        self.ocp, self.scheme, self.implicit = ocp, scheme, implicit
        # assemble: the solver takes :meth:`assembled_derivatives`, so the compiled residual
        # needs no second derivatives of its own (they are most of its compile time)
        self.assemble = bool(assemble) and implicit and not stagewise
        self.stagewise = bool(stagewise)
        self.stage: StageLayout | None = None
        self.compile = compile
        self.compiled: list[str] = []          # per-point Functions running compiled C
        self.mesh = np.asarray(mesh, float)             # (N+1,) knot fractions
        self.N = N = self.mesh.size - 1
        self.m = m = scheme.m
        self.P = P = N * m + 1
        nq, nu, ne = ocp.nq, ocp.nu, ocp.ne
        self.nq, self.nu, self.ne, self.nx = nq, nu, ne, 2 * nq
        ds = np.diff(self.mesh)
        if np.any(ds <= 0):
            raise ConfigError("mesh knots must increase")
        # point fractions s_j
        local = np.asarray(scheme.nodes, float)
        sp = (self.mesh[:-1, None] + ds[:, None] * local[None, :]).reshape(-1)
        self.s_points = np.concatenate([sp, [1.0]])      # (P,)
        self.knot_index = np.arange(N + 1) * m
        # interval -> its m+1 point indices
        self.interval_idx = (np.arange(N)[:, None] * m + np.arange(m + 1)[None, :]).reshape(-1)

        rows, r = {}, 0
        for name, n in (("q", nq), ("dq", nq), ("ddq", nq if implicit else 0), ("tau", nu)):
            rows[name] = slice(r, r + n)
            r += n
        nz = scheme.nz(nq)
        self.layout = Layout(nv=r, P=P, rows=rows, nz=nz, N=N, free_T=ocp.free_time)
        self.dropped: list[str] = []
        self._build()

    # -- times ----------------------------------------------------------------------------
    def point_times(self, T: float) -> np.ndarray:
        return T * self.s_points

    def knot_times(self, T: float) -> np.ndarray:
        return T * self.mesh

    # -- construction -----------------------------------------------------------------------
    def _point_fn(self, fn: ca.Function, derivatives: bool | str = True) -> ca.Function:
        """``fn`` compiled to C (see :mod:`.compiled`) when it is large enough to pay for it
        (``compile: auto``) or when asked (``compile: true``); else ``fn`` itself."""
        from . import compiled as cc
        if self.compile is False or self.compile in ("false", "no", "off"):
            return fn
        if self.compile is True or cc.worth_compiling(fn):
            ext = cc.compiled(fn, derivatives=derivatives)
            if ext is not None:
                self.compiled.append(fn.name())
                return ext
        return fn

    def _build(self):
        ocp, L, sch = self.ocp, self.layout, self.scheme
        nq, nu, ne, nx, N, P, m = self.nq, self.nu, self.ne, self.nx, self.N, self.P, self.m
        model, lim, task = ocp.model, ocp.limits, ocp.task
        # the NLP is an MX graph of per-point and per-interval SX Functions mapped over the
        # horizon: derivatives are taken once per Function, not once per copy; nlpsol's
        # `expand` (plan.options) turns it into one SX graph when that is faster
        Sym = ca.MX
        T_nom = ocp.T_guess
        t_nom = self.point_times(T_nom)
        E = ocp.f_env(t_nom)                              # (ne, P), numeric (fixed T)
        self.E = E
        dyn = ocp.dyn
        idx = list(self.interval_idx)
        ds = ca.DM(np.diff(self.mesh)).T                  # (1, N)
        if self.stagewise:
            # the same NLP laid out stage by stage (see StageLayout): per-point variables
            # from one vector, each interval's end knot from its own copy
            sl = self.stage = StageLayout(self)
            ws = sl.x
            V = ca.reshape(ws[list(sl.pos_V.reshape(-1, order="F"))], L.nv, P)
            Vc = ca.reshape(ws[list(sl.pos_Vc.reshape(-1, order="F"))], L.nv, N) if N else Sym(L.nv, 0)
            Z = ca.reshape(ws[list(sl.pos_Z.reshape(-1, order="F"))], L.nz, N) if L.nz else Sym(0, N)
            Vx = ca.horzcat(V, Vc)                        # (nv, P + N): points, then copies
            ends = list(self.knot_index[1:])
            Ex = np.hstack([E, E[:, ends]])
            Qx, DQx, TAUx = Vx[L.rows["q"], :], Vx[L.rows["dq"], :], Vx[L.rows["tau"], :]
            Q, DQ, TAU = V[L.rows["q"], :], V[L.rows["dq"], :], V[L.rows["tau"], :]
            if self.implicit:
                DDQ = V[L.rows["ddq"], :]
                DDQx = Vx[L.rows["ddq"], :]
            else:
                DDQx = self._point_fn(dyn.fd_fn).map(P + N)(Qx, DQx, TAUx, ca.DM(Ex))
                DDQ = DDQx[:, :P]
            jdx = [j if j % m or j == k * m else P + k
                   for k in range(N) for j in range(k * m, k * m + m + 1)]
            Xi, Fi = ca.vertcat(Qx, DQx)[:, jdx], ca.vertcat(DQx, DDQx)[:, jdx]
            TAUi, DQi, Ei = TAUx[:, jdx], DQx[:, jdx], Ex[:, jdx]
            if ocp.free_time:
                Tk = ws[list(sl.pos_T)].T                 # (1, N + 1), T_k = T_0 (gap rows)
                h = Tk[:, :N] * ds
                Tsym = Tk[0]
            else:
                Tsym = Sym(ocp.T_guess)
                h = Tsym * ds
            self.w = Sym.sym("w", L.size)                 # the layout of pack / unpack
        else:
            V = Sym.sym("V", L.nv, P)
            self._V = V
            Z = Sym.sym("Z", L.nz, N)
            Tsym = Sym.sym("T") if ocp.free_time else Sym(ocp.T_guess)
            self.w = ca.vertcat(ca.vec(V), ca.vec(Z), Tsym if ocp.free_time else Sym(0, 1))
            Q, DQ, TAU = V[L.rows["q"], :], V[L.rows["dq"], :], V[L.rows["tau"], :]
            if self.implicit:
                DDQ = V[L.rows["ddq"], :]
            else:
                DDQ = self._point_fn(dyn.fd_fn).map(P)(Q, DQ, TAU, ca.DM(E))
            X = ca.vertcat(Q, DQ)
            F = ca.vertcat(DQ, DDQ)
            Xi, Fi, TAUi, DQi, Ei = X[:, idx], F[:, idx], TAU[:, idx], DQ[:, idx], E[:, idx]
            h = Tsym * ds                                 # (1, N)
        blocks: list[Block] = []

        # collocation defects, mapped over the intervals
        dfun = sch.defect_function(nx, nu, ne, dyn)
        d, c = dfun.map(N)(h, Xi, Fi, TAUi, Z, ca.DM(Ei))
        names = [f"{v}[{i}]" for v in ("q", "dq") for i in range(nq)]
        drows = [f"{nm} defect" + (f" (point {j})" if m > 1 else "") for j in range(m)
                 for nm in names]
        blocks.append(Block("defect", d, np.zeros(d.shape), np.zeros(d.shape), drows,
                            np.arange(N), "defect", per_interval=True))
        if c.shape[0]:
            crows = [f"stage equation {i}" for i in range(c.shape[0])]
            blocks.append(Block("stage_dynamics", c, np.zeros(c.shape), np.zeros(c.shape), crows,
                                np.arange(N), "defect", per_interval=True))
        self._dyn_block = None
        if self.implicit:
            # with assembled derivatives only Ipopt's gradient of the Lagrangian (for the
            # final multipliers) differentiates the residual itself: first derivatives
            res = self._point_fn(dyn.res_fn, derivatives="first" if self.assemble else True).map(P)(
                Q, DQ, DDQ, TAU, ca.DM(E))
            blocks.append(Block("dynamics", res, np.zeros(res.shape), np.zeros(res.shape),
                                [f"dynamics[{i}]" for i in range(nq)], np.arange(P), "dynamics"))
            self._dyn_block = blocks[-1]
        if sch.u_free_at_start:
            # τ at the first point is not collocated: put it on the polynomial through the
            # collocation points of the first interval, so that it is not a free variable
            row = ca.DM(sch.u0_row).T
            e0 = TAU[:, 0] - ca.mtimes(TAUi[:, 1:m + 1], row.T)
            blocks.append(Block("tau_start", e0, np.zeros(e0.shape), np.zeros(e0.shape),
                                [f"tau[{i}] start extrapolation" for i in range(nu)],
                                np.array([0]), "defect"))
        if not self.implicit and np.any(np.isfinite(lim.ddq_max)):
            ii = np.flatnonzero(np.isfinite(lim.ddq_max))
            a = DDQ[list(ii), :]
            bnd = np.repeat(lim.ddq_max[ii][:, None], P, axis=1)
            blocks.append(Block("ddq_bounds", a, -bnd, bnd, [f"ddq[{i}]" for i in ii],
                                np.arange(P), "bound"))

        # fixed-q points (start, goal, exact q waypoints) and variable bounds
        self.lbx, self.ubx = self._bounds()
        fixed = self._fixed_q_points()
        self.fixed_q = fixed

        # task-space path constraints
        if ne:
            Pp = self._point_fn(model.fk).map(P)(Q)        # (ne, P) tool positions
            blocks += self._task_space(Pp, t_nom, fixed)

        # objective (per interval, mapped)
        J = self._objective(h, Xi, TAUi, DQi)
        if ocp.objective.time:
            J = J + ocp.objective.time * Tsym
        self.J = J
        off = 0
        for b in blocks:
            b.offset = off
            off += b.size
        self.blocks = blocks
        self.g = ca.vertcat(*[ca.vec(b.expr) for b in blocks]) if blocks else ca.MX(0, 1)
        self.lbg = np.concatenate([b.lb.reshape(-1, order="F") for b in blocks]) if blocks else np.zeros(0)
        self.ubg = np.concatenate([b.ub.reshape(-1, order="F") for b in blocks]) if blocks else np.zeros(0)
        if self.stagewise:
            self.stage.finish(self)

    def _objective(self, h, Xi, Ui, DQi):
        ocp, sch = self.ocp, self.scheme
        nq, nu, m = self.nq, self.nu, self.m
        ob = ocp.objective
        hs = ca.SX.sym("h")
        U = ca.SX.sym("U", nu, m + 1)
        DQ = ca.SX.sym("DQ", nq, m + 1)
        w = sch.weights
        B = ca.DM(ocp.model.B)
        eps = ocp.energy_eps
        Uq, DQq = [U[:, i] for i in range(m + 1)], [DQ[:, i] for i in range(m + 1)]
        if sch.midpoint_quadrature:
            Uq.insert(1, (U[:, 0] + U[:, -1]) / 2)
            DQq.insert(1, (DQ[:, 0] + DQ[:, -1]) / 2)
            w = np.array([1.0, 4.0, 1.0]) / 6.0
        Jk = 0
        for i in range(len(Uq)):
            if w[i] == 0:
                continue
            Li = 0
            if ob.effort:
                Li = Li + ob.effort * ca.sumsqr(Uq[i])
            if ob.energy:
                pw = ca.dot(ca.mtimes(B, Uq[i]), DQq[i])
                Li = Li + ob.energy * (ca.sqrt(pw**2 + eps**2) - eps)
            Jk = Jk + w[i] * Li
        w = sch.weights
        Jk = hs * Jk
        if ob.smoothness:
            dU = ca.mtimes(U, ca.DM(sch.du).T)            # (nu, m+1) dτ/ds at the points
            Jk = Jk + ob.smoothness / hs * sum(w[i] * ca.sumsqr(dU[:, i])
                                               for i in range(m + 1) if w[i])
        if isinstance(Jk, (int, float)):
            Jk = ca.SX(Jk)
        f = ca.Function("running_cost", [hs, U, DQ], [Jk], ["h", "U", "DQ"], ["J"])
        return ca.sum2(f.map(self.N)(h, Ui, DQi))

    def _bounds(self):
        ocp, L = self.ocp, self.layout
        lim, task = ocp.limits, ocp.task
        nq, nu, P = self.nq, self.nu, self.P
        lb = np.full((L.nv, P), -np.inf)
        ub = np.full((L.nv, P), np.inf)
        r = L.rows
        lb[r["q"], :] = lim.q_lower[:, None]
        ub[r["q"], :] = lim.q_upper[:, None]
        lb[r["dq"], :] = -lim.dq_max[:, None]
        ub[r["dq"], :] = lim.dq_max[:, None]
        if self.implicit:
            lb[r["ddq"], :] = -lim.ddq_max[:, None]
            ub[r["ddq"], :] = lim.ddq_max[:, None]
        lb[r["tau"], :] = -lim.tau_max[:, None]
        ub[r["tau"], :] = lim.tau_max[:, None]

        def fix(key, j, val, tol=0.0):
            val = np.asarray(val, float)
            lb[r[key], j] = np.maximum(lb[r[key], j], val - tol)
            ub[r[key], j] = np.minimum(ub[r[key], j], val + tol)

        for key in ("q", "dq"):
            v = getattr(task.start, key)
            if v is not None:
                fix(key, 0, v)
            v = getattr(task.goal, key)
            if v is not None:
                fix(key, P - 1, v)
        for wp in task.waypoints:
            if wp.q is not None:
                fix("q", self.point_at(wp.t), wp.q, wp.tol)
        self.bad_bounds = []
        bad = lb > ub + 1e-12
        for i, j in zip(*np.nonzero(bad)):
            self.bad_bounds.append((int(i), int(j)))
        lbx = np.concatenate([lb.reshape(-1, order="F"), np.full(L.nz * L.N, -np.inf)])
        ubx = np.concatenate([ub.reshape(-1, order="F"), np.full(L.nz * L.N, np.inf)])
        if L.free_T:
            lbx = np.append(lbx, ocp.T_bounds[0])
            ubx = np.append(ubx, ocp.T_bounds[1])
        return lbx, ubx

    def point_at(self, t: float) -> int:
        """Index of the knot at time t (the mesh puts one there)."""
        tk = self.knot_times(self.ocp.T_guess)
        k = int(np.argmin(np.abs(tk - t)))
        return int(self.knot_index[k])

    def _fixed_q_points(self) -> dict[int, np.ndarray]:
        """Points whose q is fixed by bounds (lower = upper): index -> q."""
        L = self.layout
        lb = self.lbx[:L.n_point_vars].reshape(L.nv, self.P, order="F")[L.rows["q"]]
        ub = self.ubx[:L.n_point_vars].reshape(L.nv, self.P, order="F")[L.rows["q"]]
        out = {}
        for j in np.flatnonzero(np.all(np.abs(ub - lb) <= 1e-12, axis=0)):
            out[int(j)] = lb[:, j]
        return out

    def _task_space(self, Pp, t_nom, fixed) -> list[Block]:
        """Obstacles, tool waypoints and contact, minus the rows a fixed q already decides.

        A task-space constraint at a point whose q is fixed (start, goal, exact waypoint)
        has a zero Jacobian row there: with an equality that makes the constraint Jacobian
        rank-deficient (Ipopt then reports an infeasible problem), so it is left out when the
        fixed q satisfies it, and kept (to fail by name) when it does not."""
        ocp, task, model = self.ocp, self.ocp.task, self.ocp.model
        P, ne = self.P, self.ne
        out = []
        fk = model.fk

        def p_fixed(j):
            return np.array(fk(fixed[j])).reshape(-1)

        def keep_mask(js, check):
            keep = []
            for j in js:
                if j in fixed:
                    ok = check(p_fixed(j))
                    if ok:
                        self.dropped.append(f"at t={t_nom[j]:.4g} s (q fixed there)")
                        continue
                keep.append(j)
            return keep

        # tool waypoints
        press = task.contact.press if task.contact is not None else None
        at = np.asarray(press.at, float) if press is not None and press.at is not None else None
        for k, wp in enumerate(task.waypoints):
            if wp.ee is None:
                continue
            j = self.point_at(wp.t)
            ee = np.asarray(wp.ee, float)
            tol = float(wp.tol)
            if at is not None and ocp.in_window([t_nom[j]])[0] and np.allclose(ee, at, atol=max(tol, 1e-9)):
                self.dropped.append(f"waypoint {k} (the press point fixes it)")
                continue
            js = keep_mask([j], lambda p: np.all(np.abs(p - ee) <= tol + 1e-9))
            if not js:
                self.dropped[-1] = f"waypoint {k} " + self.dropped[-1]
                continue
            e = Pp[:, j] - ca.DM(ee)
            out.append(Block(f"waypoint{k}", e, np.full((ne, 1), -tol), np.full((ne, 1), tol),
                             [f"waypoint {k} ee[{i}]" for i in range(ne)], np.array([j]), "path"))
        # obstacles: |p − c|² ≥ r²
        for k, ob in enumerate(task.obstacles):
            b = ob.ball
            cen, rad = np.asarray(b.center, float), float(b.radius)
            js = keep_mask(range(P), lambda p: np.sum((p - cen) ** 2) >= rad**2)
            if not js:
                continue
            dd = Pp[:, js] - ca.repmat(ca.DM(cen), 1, len(js))
            e = ca.sum1(dd**2)
            out.append(Block(f"obstacle{k}", e, np.full(e.shape, rad**2), np.full(e.shape, np.inf),
                             [f"obstacle {k} clearance"], np.array(js), "path"))
        # contact surface
        c = task.contact
        if c is not None:
            n = np.asarray(c.surface.normal, float)
            pt = np.asarray(c.surface.point, float)
            win = ocp.in_window(t_nom)
            outside = [j for j in range(P) if not win[j]]
            inside = [j for j in range(P) if win[j]]
            js = keep_mask(outside, lambda p: n @ (p - pt) >= -1e-9)
            if js:
                e = ca.mtimes(ca.DM(n).T, Pp[:, js] - ca.repmat(ca.DM(pt), 1, len(js)))
                out.append(Block("surface", e, np.zeros(e.shape), np.full(e.shape, np.inf),
                                 ["surface clearance"], np.array(js), "path"))
            if inside:
                # p = at already puts the tool on the surface when `at` lies on it: then
                # n·(p − p_s) = 0 would be a redundant row and is left out
                if at is None or abs(n @ (at - pt)) > 1e-9:
                    js = keep_mask(inside, lambda p: abs(n @ (p - pt)) <= 1e-8)
                    if js:
                        e = ca.mtimes(ca.DM(n).T, Pp[:, js] - ca.repmat(ca.DM(pt), 1, len(js)))
                        out.append(Block("on_surface", e, np.zeros(e.shape), np.zeros(e.shape),
                                         ["on surface"], np.array(js), "path"))
                if at is not None:
                    js = keep_mask(inside, lambda p: np.all(np.abs(p - at) <= 1e-8))
                    if js:
                        e = Pp[:, js] - ca.repmat(ca.DM(at), 1, len(js))
                        out.append(Block("press_at", e, np.zeros(e.shape), np.zeros(e.shape),
                                         [f"press point ee[{i}]" for i in range(ne)],
                                         np.array(js), "path"))
        return out

    # -- derivatives assembled from per-point blocks -------------------------------------------
    def assembled_derivatives(self) -> dict | None:
        """``{"jac_g": ..., "hess_lag": ...}`` for nlpsol, or None where they do not apply.

        With the implicit dynamics of a large model, the NLP's costly part is one compiled
        per-point residual mapped over the P points, and its Jacobian and Lagrangian Hessian
        are block diagonal: the rows of point j depend only on that point's variables.  CasADi's
        own derivatives of the MX graph reach those blocks through directional derivatives and
        sparse assembly, which here costs as much again as the compiled code itself.  This
        builds them directly: the per-point Jacobian and triu(∇²(λᵀ r)) compiled to C (one
        library each, cached), mapped over the points, their nonzeros placed into the global
        pattern by one fixed permutation; everything else (defects, objective, path
        constraints) is one expanded SX graph with CasADi's derivatives (an MX graph when it
        calls other compiled Functions).  The values are CasADi's own (``tests/test_plan.py``
        compares them); without a compiled residual it returns None and CasADi's apply.
        """
        if "_assembled" in self.__dict__:
            return self.__dict__["_assembled"]
        out = None
        blk = self._dyn_block
        res_name = self.ocp.dyn.res_fn.name()
        if not self.stagewise and self.implicit and blk is not None and res_name in self.compiled:
            try:
                out = self._assemble(blk)
            except RuntimeError as exc:        # e.g. no compiler for the blocks: CasADi's own
                import logging
                logging.getLogger(__name__).info("assembled derivatives unavailable: %s", exc)
                out = None
        self.__dict__["_assembled"] = out
        return out

    def _assemble(self, blk) -> dict | None:
        from ..compute import codegen
        L, P, nv = self.layout, self.P, self.layout.nv
        ng, nx = self.g.shape[0], self.w.shape[0]
        rf = self.ocp.dyn.res_fn
        nr = rf.size1_out(0)
        # the rest of the NLP (dynamics rows zero) as one SX graph
        g_rest = ca.vertcat(*[ca.MX.zeros(b.size, 1) if b is blk else ca.vec(b.expr)
                              for b in self.blocks])
        rest = ca.Function("rest", [self.w], [self.J, g_rest])
        try:
            rest = rest.expand()
            Sym = ca.SX
        except RuntimeError:        # other compiled Functions (a tool's fk): MX derivatives
            Sym = ca.MX
        ws = Sym.sym("w", nx)
        f_s, g_s = rest(ws)
        lf, lg = Sym.sym("lam_f"), Sym.sym("lam_g", ng)
        jac_rest = ca.Function("jac_rest", [ws], [ca.jacobian(g_s, ws)])
        hess_rest = ca.Function("hess_rest", [ws, lf, lg],
                                [ca.triu(ca.hessian(lf * f_s + ca.dot(lg, g_s), ws)[0])])
        # one point: v = [q; q̇; q̈; τ] (the rows of V), r = the residual
        v = ca.SX.sym("v", nv)
        e = ca.SX.sym("e", rf.size1_in(4))
        lam = ca.SX.sym("lam", nr)
        rw = L.rows
        r = rf(v[rw["q"]], v[rw["dq"]], v[rw["ddq"]], v[rw["tau"]], e)
        Jp = ca.jacobian(r, v)
        Hp = ca.triu(ca.hessian(ca.dot(lam, r), v)[0])
        fJ = codegen.compiled(ca.Function(f"{rf.name()}_jac_nz", [v, e],
                                          [ca.vertcat(*Jp.nonzeros())]), flags=("-O1",))
        fH = codegen.compiled(ca.Function(f"{rf.name()}_hess_nz", [v, e, lam],
                                          [ca.vertcat(*Hp.nonzeros())]), flags=("-O1",))
        if fJ is None or fH is None:
            return None
        E = ca.DM(self.E)
        V = self._V

        def place(sp_point, row0, col0, vals, nrow):
            """The per-point nonzeros vals (nnz, P) at rows row0 + j·(rows a point), cols
            j·nv + col, as one sparse (nrow, nx) MX."""
            pr, pc = (np.asarray(a) for a in sp_point.get_triplet())
            j = np.arange(P)[:, None]
            rows = (row0(j) + pr[None, :]).reshape(-1)
            cols = (j * nv + col0 + pc[None, :]).reshape(-1)
            order = np.lexsort((rows, cols))
            sp = ca.Sparsity.triplet(nrow, nx, rows[order].tolist(), cols[order].tolist())
            chk = np.asarray(sp.get_triplet()[0]), np.asarray(sp.get_triplet()[1])
            if not (np.array_equal(chk[0], rows[order]) and np.array_equal(chk[1], cols[order])):
                raise RuntimeError("assembled derivatives: unexpected sparsity order")
            return ca.MX(sp, ca.vec(vals)[order.tolist()])

        Jd = place(Jp.sparsity(), lambda j: blk.offset + j * nr, 0, fJ.map(P)(V, E), ng)
        lam_g = ca.MX.sym("lam_g", ng)
        lam_f = ca.MX.sym("lam_f")
        Lam = ca.reshape(lam_g[blk.offset:blk.offset + nr * P], nr, P)
        Hd = place(Hp.sparsity(), lambda j: j * nv, 0, fH.map(P)(V, E, Lam), nx)
        p = ca.MX.sym("p", 0, 1)
        jac_g = ca.Function("nlp_jac_g", [self.w, p], [self.g, jac_rest(self.w) + Jd],
                            ["x", "p"], ["g", "jac_g_x"])
        hess = ca.Function("nlp_hess_l", [self.w, p, lam_f, lam_g],
                           [hess_rest(self.w, lam_f, lam_g) + Hd],
                           ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
        return {"jac_g": jac_g, "hess_lag": hess}

    # -- values ----------------------------------------------------------------------------
    def g_function(self) -> ca.Function:
        """The constraint values g(w), built once (a failed solve's diagnostics use it)."""
        fn = self.__dict__.get("_g_fn")
        if fn is None:
            fn = self.__dict__["_g_fn"] = ca.Function("g", [self.w], [self.g])
        return fn

    def nlp(self) -> dict:
        return {"x": self.w, "f": self.J, "g": self.g}

    def pack(self, pts: dict, Z: np.ndarray | None = None, T: float | None = None) -> np.ndarray:
        """w from per-point arrays ``pts`` (q, dq, ddq, tau: (n, P))."""
        L = self.layout
        V = np.zeros((L.nv, self.P))
        for k, sl in L.rows.items():
            if sl.stop > sl.start:
                V[sl, :] = pts[k]
        if Z is None:
            # lifted stage variables: states and q̈ linear between the knots
            blocks = []
            X = np.vstack([pts["q"], pts["dq"]])
            for kind, sl in self.scheme.z_layout() if L.nz else []:
                Y = X if kind == "x" else pts["ddq"]
                blocks.append(Y[:, :-1] + (Y[:, 1:] - Y[:, :-1]) * sl)
            Z = np.vstack(blocks) if blocks else np.zeros((L.nz, L.N))
        w = np.concatenate([V.reshape(-1, order="F"), Z.reshape(-1, order="F")])
        if L.free_T:
            w = np.append(w, self.ocp.T_guess if T is None else T)
        return w

    def unpack(self, w: np.ndarray) -> tuple[dict, np.ndarray, float]:
        L = self.layout
        w = np.asarray(w, float).reshape(-1)
        V = w[:L.n_point_vars].reshape(L.nv, self.P, order="F")
        Z = w[L.n_point_vars:L.n_point_vars + L.nz * L.N].reshape(L.nz, L.N, order="F")
        T = float(w[-1]) if L.free_T else self.ocp.T_guess
        pts = {k: V[sl, :].copy() for k, sl in L.rows.items() if sl.stop > sl.start}
        if not self.implicit:
            pts["ddq"] = self.ocp.dyn.acceleration_num(pts["q"], pts["dq"], pts["tau"], self.E)
        return pts, Z, T

    # -- names -----------------------------------------------------------------------------
    def name_x(self, i: int, side: str, T: float) -> str:
        L = self.layout
        if i >= L.n_point_vars + L.nz * L.N:
            return f"final time {side}"
        if i >= L.n_point_vars:
            return f"stage variable {i - L.n_point_vars}"
        r, j = i % L.nv, i // L.nv
        for k, sl in L.rows.items():
            if sl.start <= r < sl.stop:
                return f"{k}[{r - sl.start}] {side} at t={T * self.s_points[j]:.4g} s"
        return f"variable {i}"

    def name_g(self, i: int, side: str, T: float) -> str:
        for b in self.blocks:
            if b.offset <= i < b.offset + b.size:
                r = i - b.offset
                nrow = b.expr.shape[0]
                row, col = r % nrow, r // nrow
                label = b.rows[row] if row < len(b.rows) else f"{b.name}[{row}]"
                j = int(b.cols[col])
                if b.per_interval:
                    t0, t1 = T * self.mesh[j], T * self.mesh[j + 1]
                    return f"{label} in interval {j} (t={t0:.4g}-{t1:.4g} s)"
                what = "" if b.kind in ("defect", "dynamics") or b.name.startswith(("press", "on_")) \
                    else f" {side}"
                return f"{label}{what} at t={T * self.s_points[j]:.4g} s"
        return f"constraint {i}"
