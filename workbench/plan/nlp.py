"""The NLP of an :class:`~.ocp.OCP` on a mesh with a :class:`~.transcriptions.Transcription`,
built once: the decision vector and its bounds, the constraint blocks, the objective;
w from per-point values and back (:meth:`TranscribedNLP.pack` / ``unpack``); every
variable and constraint named, so that a failed solve can say which constraint it could
not meet, and when.

The Jacobian and Hessian assembled from compiled blocks are in :mod:`.derivatives`, the
task-space rows in :mod:`.taskspace`, the stage-wise layout Fatrop needs in
:mod:`.stagewise`.
"""
from __future__ import annotations

from functools import cached_property
from typing import NamedTuple

import casadi as ca
import numpy as np

from ..errors import ConfigError
from .dense_bounds import dense_row_blocks
from .derivatives import assembled_derivatives as _assembled_derivatives
from .layout import Block, Layout
from .ocp import OCP
from .stagewise import StageLayout, gather
from .taskspace import task_space_blocks
from .clearance import ClearRow, collision_blocks
from .transcriptions import Transcription


class _Symbols(NamedTuple):
    """What the blocks and the objective read of the decision vector (MX)."""

    Q: ca.MX                  # (nq, P) at the points
    DQ: ca.MX
    DDQ: ca.MX                # a variable (implicit) or the forward dynamics (explicit)
    TAU: ca.MX
    Z: ca.MX                  # (nz, N) per-interval variables
    Xi: ca.MX                 # (nx, N (m+1)) each interval's points: states,
    Fi: ca.MX                 # their derivatives,
    TAUi: ca.MX               # τ,
    DQi: ca.MX                # q̇
    Ei: np.ndarray            # and f_env
    h: ca.MX                  # (1, N) interval lengths
    T: ca.MX                  # the final time (a variable when it is free)


class TranscribedNLP:
    """The NLP of an :class:`OCP` on a mesh with a scheme, built once.

    Decision vector w = [vec(V); vec(Z); T], V (nv, P) the per-point variables
    [q; q̇; (q̈ in the implicit form); τ], Z (nz, N) per-interval variables (RK4 stage q̈ in
    implicit multiple shooting), T the final time when it is free.
    """

    def __init__(self, ocp: OCP, scheme: Transcription, mesh: np.ndarray, implicit: bool = True,
                 compile="auto", stagewise: bool = False, assemble: bool = False,
                 energy_eps: float = 0.1, dense_rows=()):
        self.ocp, self.scheme, self.implicit = ocp, scheme, implicit
        # rows on the interpolant between the points (:mod:`.dense_bounds`), after a solve
        # found it outside the limits there
        self.dense_rows = list(dense_rows)
        self.energy_eps = float(energy_eps)     # ε of the energy term (plan.options.energy_eps)
        # assemble: the solver takes :meth:`assembled_derivatives`, so the compiled residual
        # needs no second derivatives of its own (they are most of its compile time)
        # (explicit dynamics: per-interval blocks, see .derivatives.explicit_derivatives)
        self.assemble = bool(assemble) and not stagewise
        self.stagewise = bool(stagewise)
        self.stage: StageLayout | None = None
        self.compile = compile
        # the explicit collocation form (a fixed duration): the points' q̈ enter every row
        # linearly (.derivatives.explicit_derivatives); with assembled derivatives the
        # solver gets per-point blocks of them
        self.explicit_collocation = bool(not implicit and not stagewise and not ocp.free_time
                                         and scheme.defect_reads_F)
        self.points_assembled = bool(self.assemble and self.explicit_collocation
                                     and compile is not True)
        self.compiled: list[str] = []          # per-point Functions running compiled C
        self._externals: dict[str, ca.Function] = {}     # name -> the one _point_fn loaded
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
    @property
    def compiling(self) -> bool:
        """Whether anything may be compiled (``compile`` is not off)."""
        return not (self.compile is False or self.compile in ("false", "no", "off"))

    def _point_fn(self, fn: ca.Function, derivatives: bool | str = True) -> ca.Function:
        """``fn`` compiled to C (see :mod:`.compiled`) when it is large enough to pay for it
        (``compile: auto``) or when asked (``compile: true``); else ``fn`` itself."""
        from . import compiled as cc
        if not self.compiling:
            return fn
        if self.compile is True or cc.worth_compiling(fn):
            ext = cc.compiled(fn, derivatives=derivatives, optimize_all=self.compile is True)
            if ext is not None:
                self.compiled.append(fn.name())
                self._externals[fn.name()] = ext
                return ext
        return fn


    def _build(self):
        ocp, sch = self.ocp, self.scheme
        nq, nu, ne, nx, N, P, m = self.nq, self.nu, self.ne, self.nx, self.N, self.P, self.m
        lim = ocp.limits
        t_nom = self.point_times(ocp.T_guess)
        E = ocp.f_env(t_nom)                              # (ne, P), numeric (fixed T)
        self.E = E
        dyn = ocp.dyn
        sym = self._stagewise_symbols(E) if self.stagewise else self._plain_symbols(E)
        Q, DQ, DDQ, TAU, TAUi = sym.Q, sym.DQ, sym.DDQ, sym.TAU, sym.TAUi
        # the explicit form's q̈ at the points (nq, P): the forward dynamics' one call node,
        # which .derivatives.explicit_derivatives replaces by a symbol
        self.point_ddq = None if self.implicit or self.stagewise else DDQ
        blocks: list[Block] = []

        # collocation defects, mapped over the intervals
        dfun = self._defect_function(dyn)
        d, c = dfun.map(N)(sym.h, sym.Xi, sym.Fi, TAUi, sym.Z, ca.DM(sym.Ei))
        names = [f"{v}[{i}]" for v in ("q", "dq") for i in range(nq)]
        drows = [f"{nm} defect" + (f" (point {j})" if m > 1 else "") for j in range(m)
                 for nm in names]
        blocks.append(Block("defect", d, np.zeros(d.shape), np.zeros(d.shape), drows,
                            np.arange(N), "defect", per_interval=True))
        if c.shape[0]:
            crows = [f"stage equation {i}" for i in range(c.shape[0])]
            blocks.append(Block("stage_dynamics", c, np.zeros(c.shape), np.zeros(c.shape), crows,
                                np.arange(N), "defect", per_interval=True))
        self.dynamics_block = None
        if self.implicit:
            # with assembled derivatives only Ipopt's gradient of the Lagrangian (for the
            # final multipliers) differentiates the residual itself: first derivatives
            res = self._point_fn(dyn.res_fn, derivatives="first" if self.assemble else True).map(P)(
                Q, DQ, DDQ, TAU, ca.DM(E))
            blocks.append(Block("dynamics", res, np.zeros(res.shape), np.zeros(res.shape),
                                [f"dynamics[{i}]" for i in range(nq)], np.arange(P), "dynamics"))
            self.dynamics_block = blocks[-1]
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
            Pp = self._point_fn(ocp.model.fk).map(P)(Q)    # (ne, P) tool positions
            blocks += task_space_blocks(self, Pp, t_nom, fixed)
        # last, so that the other blocks keep their offsets: the limits' rows between the
        # knots (.dense_bounds) and the links' clearance (.clearance: ClearRow)
        bound_rows = [r for r in self.dense_rows if not isinstance(r, ClearRow)]
        if bound_rows:
            blocks += dense_row_blocks(self, sym.Xi, sym.Fi, TAUi, sym.h, bound_rows)
        if getattr(ocp, "plan_collision", None) is not None:
            blocks += collision_blocks(self, sym, fixed,
                                       [r for r in self.dense_rows if isinstance(r, ClearRow)])

        # objective (per interval, mapped)
        J = self._objective(sym.h, sym.Xi, TAUi, sym.DQi)
        if ocp.objective.time:
            J = J + ocp.objective.time * sym.T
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

    def _defect_function(self, dyn) -> ca.Function:
        """The scheme's defect function of one interval. An explicit integrator whose stages
        evaluate the forward dynamics between the points (multiple shooting) calls them
        compiled where the points do (``compile``): inlined as SX, a 6-joint arm's 5,453
        instructions eight times an interval made CasADi's MX derivatives take 3 s an
        iteration (so101, N = 30: 177 s for 59 iterations)."""
        sch = self.scheme
        ext = self._externals.get(dyn.fd_fn.name())       # the points' library
        if self.implicit or self.stagewise or sch.defect_reads_F or ext is None:
            return sch.defect_function(self.nx, self.nu, self.ne, dyn)
        return sch.defect_function(self.nx, self.nu, self.ne, _CompiledAcceleration(ext),
                                   sym=ca.MX)

    # The NLP is an MX graph of per-point and per-interval SX Functions mapped over the
    # horizon: derivatives are taken once per Function, not once per copy; nlpsol's
    # `expand` (plan.options) turns it into one SX graph when that is faster.
    def _plain_symbols(self, E: np.ndarray) -> _Symbols:
        """The variables of the plain layout w = [vec(V); vec(Z); T] and what the blocks
        read of them."""
        ocp, L, P, N = self.ocp, self.layout, self.P, self.N
        idx = list(self.interval_idx)
        ds = ca.DM(np.diff(self.mesh)).T                  # (1, N)
        V = ca.MX.sym("V", L.nv, P)
        self.V = V
        Z = ca.MX.sym("Z", L.nz, N)
        Tsym = ca.MX.sym("T") if ocp.free_time else ca.MX(ocp.T_guess)
        self.w = ca.vertcat(ca.vec(V), ca.vec(Z), Tsym if ocp.free_time else ca.MX(0, 1))
        Q, DQ, TAU = V[L.rows["q"], :], V[L.rows["dq"], :], V[L.rows["tau"], :]
        if self.implicit:
            DDQ = V[L.rows["ddq"], :]
        elif self.points_assembled:
            # the solver takes the points' own blocks (.derivatives.explicit_derivatives):
            # it never evaluates this call, so the dynamics need no library of their own
            DDQ = ocp.dyn.fd_fn.map(P)(Q, DQ, TAU, ca.DM(E))
        else:
            DDQ = self._point_fn(ocp.dyn.fd_fn).map(P)(Q, DQ, TAU, ca.DM(E))
        X = ca.vertcat(Q, DQ)
        F = ca.vertcat(DQ, DDQ)
        return _Symbols(Q, DQ, DDQ, TAU, Z, X[:, idx], F[:, idx], TAU[:, idx], DQ[:, idx],
                        E[:, idx], Tsym * ds, Tsym)

    def _stagewise_symbols(self, E: np.ndarray) -> _Symbols:
        """The same NLP laid out stage by stage (see :class:`~.stagewise.StageLayout`):
        per-point variables from one vector; each interval's end state Φ_k from its own
        points (the scheme's ``end_state_function``, mapped), the rest of its end knot that
        it reads from its copy c_k."""
        ocp, L, P, N, m = self.ocp, self.layout, self.P, self.N, self.m
        nq, nx, sch = self.nq, self.nx, self.scheme
        ds = ca.DM(np.diff(self.mesh)).T                  # (1, N)
        sl = self.stage = StageLayout(self)
        self.V = None
        ws = sl.x
        pv = sl.pos_V.reshape(-1, order="F")
        C = (ca.reshape(ws[list(sl.pos_C.reshape(-1, order="F"))], sl.copied.size, N)
             if N and sl.copied.size else ca.MX(sl.copied.size, N))
        if ocp.free_time:
            Tk = ws[list(sl.pos_T)].T                 # (1, N + 1), T_k = T_0 (gap rows)
            h = Tk[:, :N] * ds
            Tsym = Tk[0]
        else:
            Tsym = ca.MX(ocp.T_guess)
            h = Tsym * ds
        ka = [k * m for k in range(N)]
        n_pd = int(np.sum(pv < 0))                       # interior states solved out
        derived = []
        if n_pd or sl.lifted is not None:
            # the state at each interval's start (a stage variable in every layout)
            Vk = ca.reshape(ws[[int(pv[j * L.nv + r]) for j in ka for r in range(nx)]], nx, N)
        if n_pd:
            # the interior points' q, q̇ from the interval's first state and its q̈ (the
            # end's from its copy): Transcription.interval_state_function
            ddq_rows = range(L.rows["ddq"].start, L.rows["ddq"].stop)
            cd = [list(sl.copied).index(r) for r in ddq_rows]
            at_a = [[int(pv[(k * m + j) * L.nv + r]) for j in range(m) for r in ddq_rows]
                    + [int(sl.pos_C[c, k]) for c in cd] for k in range(N)]
            Aint = ca.reshape(ws[[i for a in at_a for i in a]], nq, N * (m + 1))
            Xu = sch.interval_state_function(nx).map(N)(h, Vk, Aint)       # (nx, N m)
            Xint = Xu[:, [k * m + j for k in range(N) for j in range(m - 1)]]
            Xend = Xu[:, [k * m + m - 1 for k in range(N)]]          # Φ_k, solved with them
            derived.append(ca.vec(Xint))
            V = gather(ws, pv, derived[-1], (L.nv, P))
        else:
            V = ca.reshape(ws[list(pv)], L.nv, P)
        pz = sl.pos_Z.reshape(-1, order="F")
        if sl.lifted is not None and N:
            # implicit multiple shooting: the lifted stage states from the interval's start
            # and its stage q̈ (MultipleShooting.lifted_states)
            A = ca.reshape(ws[[int(sl.pos_Z[r, k]) for k in range(N) for r in sl.z_accels]],
                           nq, N * sl.z_accels.size // nq)
            # each substep's start: the knot's state, then Z's substep ends
            x0 = [[int(pv[k * m * L.nv + r]) for r in range(nx)]
                  + [int(sl.pos_Z[r, k]) for r in sl.z_ends] for k in range(N)]
            X0 = ca.reshape(ws[[i for c in x0 for i in c]], nx, N * sch.substeps)
            Zx = sl.lifted.map(N)(h, X0, A)                                # (n_zx, N)
            derived.append(ca.vec(Zx))
            Z = gather(ws, pz, derived[-1], (L.nz, N))
        else:
            Z = ca.reshape(ws[list(pz)], L.nz, N) if L.nz else ca.MX(0, N)
        if derived:
            sl.derived_x = ca.vertcat(*derived)
            sl.derived_fn = ca.Function("solved_out_states", [ws], [sl.derived_x])
        sl.C = C
        copied = list(sl.copied)

        def copies(rows):                             # (len(rows), N) the copies of v's rows
            return C[[copied.index(int(i)) for i in rows], :]

        def copy_of(name):                            # ... of one quantity
            return copies(range(L.rows[name].start, L.rows[name].stop))

        Q, DQ, TAU = V[L.rows["q"], :], V[L.rows["dq"], :], V[L.rows["tau"], :]
        if self.implicit:
            DDQ = V[L.rows["ddq"], :]
        else:
            DDQ = self._point_fn(ocp.dyn.fd_fn).map(P)(Q, DQ, TAU, ca.DM(E))
        ends = list(self.knot_index[1:])
        TAUc = copy_of("tau")
        first = [j for k in range(N) for j in range(k * m, k * m + m)]        # (N m) points
        whole = [j for k in range(N) for j in range(k * m, k * m + m + 1)]    # with the ends
        # an interval's columns: its m points, then its end (column P + k of the extended)
        jdx = [j if j % m or j == k * m else P + k
               for k in range(N) for j in range(k * m, k * m + m + 1)]
        X, F = ca.vertcat(Q, DQ), ca.vertcat(DQ, DDQ)
        Ui = ca.horzcat(TAU, TAUc)[:, jdx]
        Ei = E[:, whole]
        y = copies(sl.end_reads) if sl.end_reads.size else ca.MX(0, N)
        if not n_pd:                 # else Φ_k came with the interior states, above
            end = sch.end_state_function(nx, self.nu, self.ne, ocp.dyn, implicit=self.implicit)
            Xend = (end.map(N)(h, X[:, first], F[:, first], Ui, Z, ca.DM(Ei), y) if N
                    else ca.MX(nx, 0))
        sl.x_end = Xend
        Eend = E[:, ends]
        if not self.implicit:
            ddq_end = self._point_fn(ocp.dyn.fd_fn).map(N)(Xend[:nq, :], Xend[nq:, :], TAUc,
                                                           ca.DM(Eend))
        elif L.rows["ddq"].start in copied:
            ddq_end = copy_of("ddq")
        else:
            # nothing of interval k reads its end's q̈ (StageLayout: it is knot k+1's own,
            # not copied); NaN makes any row that did read it fail loudly
            ddq_end = ca.MX(ca.DM.nan(nq, N))
        Fend = ca.vertcat(Xend[nq:, :], ddq_end)
        Xi, Fi = ca.horzcat(X, Xend)[:, jdx], ca.horzcat(F, Fend)[:, jdx]
        DQi = Xi[nq:, :]
        self.w = ca.MX.sym("w", L.size)                 # the layout of pack / unpack
        return _Symbols(Q, DQ, DDQ, TAU, Z, Xi, Fi, Ui, DQi, Ei, h, Tsym)

    def _objective(self, h, Xi, Ui, DQi):
        ocp, sch = self.ocp, self.scheme
        nq, nu, m = self.nq, self.nu, self.m
        ob = ocp.objective
        hs = ca.SX.sym("h")
        U = ca.SX.sym("U", nu, m + 1)
        DQ = ca.SX.sym("DQ", nq, m + 1)
        w = sch.weights
        B = ca.DM(ocp.model.B)
        eps = self.energy_eps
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
        self._running_cost = f                 # one interval's (.derivatives)
        return ca.sum2(f.map(self.N)(h, Ui, DQi))

    def _bounds(self):
        ocp, L = self.ocp, self.layout
        lim, task = ocp.limits, ocp.task
        nq, nu, P = self.nq, self.nu, self.P
        lb = np.full((L.nv, P), -np.inf)
        ub = np.full((L.nv, P), np.inf)
        r = L.rows
        back = q_backoff(lim, task)
        lb[r["q"], :] = (lim.q_lower + back)[:, None]
        ub[r["q"], :] = (lim.q_upper - back)[:, None]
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
        lbz, ubz = self._substep_bounds(lim)
        lbx = np.concatenate([lb.reshape(-1, order="F"), lbz.reshape(-1, order="F")])
        ubx = np.concatenate([ub.reshape(-1, order="F"), ubz.reshape(-1, order="F")])
        if L.free_T:
            lbx = np.append(lbx, ocp.T_bounds[0])
            ubx = np.append(ubx, ocp.T_bounds[1])
        return lbx, ubx

    def _substep_bounds(self, lim) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of Z (nz, N): implicit multiple shooting's substep ends (lifted states on
        the trajectory, at s = i/S inside each interval) get the q and q̇ limits, so that a
        plan cannot ride above a limit between the knots (a minimum-time arm went 98 % over
        its q̇ limit there, and the bound passes that split its intervals chased it for
        minutes); the RK4 stage states and q̈ stay free (they are not points of the
        trajectory)."""
        L, nq = self.layout, self.nq
        lbz, ubz = np.full((L.nz, L.N), -np.inf), np.full((L.nz, L.N), np.inf)
        if not L.nz or not hasattr(self.scheme, "substep_ends"):
            return lbz, ubz
        ends = self.scheme.substep_ends(2 * nq).reshape(-1, 2 * nq)      # (ends, q; q̇)
        for rows_, lo, hi in ((ends[:, :nq], lim.q_lower, lim.q_upper),
                              (ends[:, nq:], -lim.dq_max, lim.dq_max)):
            lbz[rows_.reshape(-1), :] = np.tile(np.asarray(lo, float), ends.shape[0])[:, None]
            ubz[rows_.reshape(-1), :] = np.tile(np.asarray(hi, float), ends.shape[0])[:, None]
        return lbz, ubz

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


    # -- derivatives assembled from per-point blocks -------------------------------------------
    def assembled_derivatives(self) -> dict | None:
        """``{"jac_g": ..., "hess_lag": ...}`` for nlpsol, or None where they do not apply
        (see :func:`.derivatives.assembled_derivatives`); built once."""
        return self._assembled

    @cached_property
    def _assembled(self) -> dict | None:
        return _assembled_derivatives(self)

    # -- values ----------------------------------------------------------------------------
    def g_function(self) -> ca.Function:
        """The constraint values g(w), built once (a failed solve's diagnostics use it)."""
        return self._g_fn

    @cached_property
    def _g_fn(self) -> ca.Function:
        return ca.Function("g", [self.w], [self.g])

    #: g for the solver when the assembled derivatives give a cheaper graph of the same
    #: rows (.derivatives.explicit_derivatives), else None (g itself)
    g_oracle = None

    def nlp(self) -> dict:
        g = self.g_oracle if self.g_oracle is not None else self.g
        return {"x": self.w, "f": self.J, "g": g}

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


Transcribed = TranscribedNLP      # the name workbench.plan has exported


class _CompiledAcceleration:
    """The explicit ``acceleration`` of :class:`~.ocp.Dynamics` through a compiled
    forward-dynamics Function (for :meth:`TranscribedNLP._defect_function`)."""

    def __init__(self, fd: ca.Function):
        self.fd = fd

    def acceleration(self, q, dq, u, e):
        return self.fd(q, dq, u, e)


#: the plan holds each q this fraction of its joint's range inside the position limits
#: (less where the task's start, goal or a waypoint is closer to a limit), so that what
#: follows the knots a hair off them, the interpolant between the knots, the retimed motion
#: and the tracked one (~1e-7 of the range on the Panda), stays inside the limits themselves
Q_BACKOFF = 1e-5


def q_backoff(lim, task) -> np.ndarray:
    """(nq,) the back-off of the plan's q bounds from the position limits:
    :data:`Q_BACKOFF` × (q_upper − q_lower) where the range is finite, at most the distance
    of the start, the goal and each waypoint's q to the nearer limit (0 outside them)."""
    lo, hi = np.asarray(lim.q_lower, float), np.asarray(lim.q_upper, float)
    with np.errstate(invalid="ignore"):
        rng = hi - lo
    back = Q_BACKOFF * np.where(np.isfinite(rng), rng, 0.0)
    ends = [task.start.q, task.goal.q] + [w.q for w in getattr(task, "waypoints", None) or []]
    for e in ends:
        if e is None:
            continue
        e = np.asarray(e, float)
        if e.shape != lo.shape:
            continue
        back = np.minimum(back, np.maximum(0.0, np.minimum(e - lo, hi - e)))
    return back
