"""The stage-wise layout of the NLP, as Fatrop's Riccati recursion needs it, and the
solver wrapper that reads and answers in the plain layout.

:class:`StageLayout` renumbers the variables and constraints of a
:class:`~.nlp.TranscribedNLP` stage by stage and holds the index maps between the two
layouts; :class:`StageSolver` runs an nlpsol on the stage-wise NLP behind the plain
layout's interface (``x0``, bounds and multipliers in, ``x``, ``g``, ``lam_*`` out).
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ..errors import ConfigError
from .solvers import fatrop_status

if TYPE_CHECKING:
    from .nlp import TranscribedNLP


def gather(v: ca.MX, pos: np.ndarray, solved: ca.MX, shape: tuple[int, int]) -> ca.MX:
    """The matrix (``shape``, column-major) whose entry i is ``v[pos[i]]``, or, where
    ``pos[i]`` is −1 (solved out of the stage-wise layout), the next entry of ``solved``."""
    at = np.where(pos >= 0, pos, 0)
    at[pos < 0] = v.shape[0] + np.arange(int(np.sum(pos < 0)))
    return ca.reshape(ca.vertcat(v, solved)[[int(i) for i in at]], *shape)


class StageLayout:
    """The NLP of a :class:`~.nlp.TranscribedNLP` laid out stage by stage, as Fatrop's Riccati
    recursion needs it (and CasADi's ``structure_detection: manual`` describes it), with a
    minimal state: Fatrop's cost per stage grows like (nx + nu)³.

    Knot k's variables v_k = [q; q̇; (q̈ in the implicit form); τ] are split three ways:

    * ``solved``: what interval k−1's last point's defect rows fix, its end state
      Φ_{k−1}(x_{k−1}, u_{k−1}) (:meth:`~.transcriptions.Transcription.end_state_function`):
      q and q̇ (multiple shooting, implicit collocation), q alone (explicit collocation:
      the end's q̈ is the forward dynamics of the end state, not linear in it);
    * ``copied``: the rest of knot k that interval k−1 reads, a copy c_{k−1} in its
      stage: τ (every scheme), q̈ (implicit collocation; implicit multiple shooting with
      dense rows), q̇ (explicit collocation);
    * ``local``: what only stage k reads (implicit multiple shooting's knot q̈: only its
      own dynamics row), an input of stage k.

    Stage k = 0..N−1 has the state x_k = [v_k[solved ∪ copied]; T_k] (T_k the final time
    when it is free) and the input u_k = [v_k[local]; the interval's interior points;
    its stage variables Z_k; c_k]; stage N has x_N and u_N = v_N[local]. Every row of
    interval k reads its end through Φ_k and c_k, so it depends on stage k alone; the
    dynamics rows, in the order of x_{k+1}'s entries, are
    x_{k+1} − [Φ_k[solved]; c_k; T_k] merged in v's order (identity on x_{k+1}).
    The end defect rows that Φ_k solves are not rows of their own: the dynamics rows
    ``v_{k+1}[solved] − Φ_k`` take their place.

    In implicit collocation every defect row is linear in the states once the q̈ are
    given, so an interior point's q, q̇ (``interior``, the plain entries ``derived``) are
    solved out as well (:meth:`~.transcriptions._Collocation.interval_state_function`):
    u_k holds only the interior points' q̈ and τ, the interior defect rows hold
    identically and are dropped (``gpos`` −1; their value and multiplier read back as 0),
    and the interior states' variable bounds become rows of their stage (``held``,
    ``held_rows``; :meth:`to_stage_gbounds`, their multipliers back as the plain bound
    multipliers). :meth:`from_stage_x` evaluates them (``derived_fn``). Implicit multiple
    shooting's lifted RK4 stage states are linear in their substep's start state and
    stage q̈ in the same way (:meth:`~.transcriptions.MultipleShooting.lifted_states`):
    the stage q̈ and the substep ends stay in Z's part of u_k (``z_states`` solved out,
    their tie rows ``z_ties`` of the stage equations dropped; solving the substep ends out
    as well made every stage state read every earlier q̈ of the interval, and the Hessian
    dense: arm3_min_time's builds took 3× as long). For the two-link arm: 6/2 (multiple
    shooting, explicit), 6/24 (implicit, lifted RK4 with 2 substeps; 6/48 with the stage
    states), 8/8 (Hermite–Simpson, implicit; 8/12 with the interior states), 6/10
    (explicit), 8/12 (Radau of degree 3, implicit; 8/20).

    The same NLP as the plain layout: with d_g = A x_s + b the last point's rows (A
    constant in x; :meth:`end_state_function`), d_g(v_{k+1}) = A (v_{k+1}[solved] − Φ_k),
    so the dynamics row is zero exactly when the plain defect is. A is I for multiple
    shooting, [[I, −h/6 I], [0, I]] for Hermite–Simpson, [[I, −h/2 I], [0, I]] for the
    trapezoid, D_dd-scaled for Radau. The plain layout's ``nlp.g`` (:meth:`finish`
    re-expresses it through this one, for the diagnostics) is the stage rows mapped back
    (``gpos``), so for these rows it holds x_{k+1} − Φ_k = A⁻¹ d_g, and their multipliers
    are the stage rows' (Aᵀ λ_plain = λ_stage); every other row's value is the plain one
    (in explicit collocation the end's q̇ rows read Φ_k's q, equal at a solution).

    Decision vector [x_0, u_0, x_1, u_1, ..., x_N, u_N]; constraints [dyn_0, stage 0's,
    dyn_1, stage 1's, ..., stage N's]. Index maps (numpy): ``src[i]`` the plain-layout index
    each stage variable takes its value from, ``dst[j]`` the stage variable that plain
    variable j is read back from, ``gpos[r]`` the stage row of plain constraint row r
    (a dynamics row for the solved end defect rows)."""

    def __init__(self, nlp: "TranscribedNLP"):
        L, N, m, P = nlp.layout, nlp.N, nlp.m, nlp.P
        nv, nz, free = L.nv, L.nz, L.free_T
        nq = nlp.nq
        sch = nlp.scheme
        self.N, self.free_T = N, free
        rows = {k: np.arange(sl.start, sl.stop) for k, sl in L.rows.items()}
        q, dq, ddq, tau = rows["q"], rows["dq"], rows["ddq"], rows["tau"]
        collocation = sch.defect_reads_F
        # end_reads: the copied rows that the end-state function takes as its y
        # (Transcription.end_state_function)
        if collocation and not nlp.implicit:
            solved, copied, end_reads = q, np.concatenate([dq, tau]), dq
        else:
            solved = np.concatenate([q, dq])
            # the end's q̈ is read by the collocation rows, and by the dense rows
            reads_ddq = collocation or bool(nlp.dense_rows)
            copied = np.concatenate([ddq, tau]) if reads_ddq else tau
            end_reads = ddq if collocation else np.zeros(0, int)
        self.end_reads = end_reads
        # implicit collocation: every defect row is linear in the states, so the interior
        # points' q, q̇ follow from the interval's first state and its q̈
        # (Transcription.interval_state_function) and are not stage variables either
        interior = (np.concatenate([q, dq]) if collocation and nlp.implicit and m > 1
                    else np.zeros(0, int))
        self.interior = interior
        kept = np.setdiff1d(np.arange(nv), interior)        # an interior point's inputs
        # implicit multiple shooting: the lifted RK4 stage states are linear in their
        # substep's start state and stage q̈ (MultipleShooting.lifted_states): solved out
        # the same way, their tie rows dropped
        none = np.zeros(0, int)
        self.z_states, self.z_accels, self.z_ends = none, none, none   # rows of Z
        self.z_ties = none                                   # rows of c the states solve
        self.lifted = None
        if not collocation and nlp.implicit and nz:
            (self.lifted, self.z_states, self.z_accels, self.z_ends,
             self.z_ties) = sch.lifted_states(2 * nq)
        z_kept = np.setdiff1d(np.arange(nz), self.z_states)
        carried = np.sort(np.concatenate([solved, copied]))
        local = np.setdiff1d(np.arange(nv), carried)
        self.solved, self.copied, self.carried, self.local = solved, np.sort(copied), carried, local
        assert np.all(solved < 2 * nq)               # v's rows q, q̇ are the state's 0..nx-1
        nc, ns, nl = self.copied.size, carried.size, local.size
        self.nx = [ns + int(free)] * (N + 1)
        self.nu = [nl + (m - 1) * kept.size + z_kept.size + nc] * N + [nl]
        pos_V = np.full((nv, P), -1, int)            # -1: solved out (an interior state)
        pos_C = np.zeros((nc, N), int)
        pos_Z = np.full((nz, N), -1, int)            # -1: solved out (a lifted state)
        pos_T = np.zeros(N + 1, int)
        self.x_start = np.zeros(N + 1, int)          # first index of x_k
        off = 0
        for k in range(N + 1):
            self.x_start[k] = off
            pos_V[carried, k * m] = off + np.arange(ns)
            off += ns
            if free:
                pos_T[k] = off
                off += 1
            pos_V[local, k * m] = off + np.arange(nl)
            off += nl
            if k == N:
                break
            for i in range(1, m):
                pos_V[kept, k * m + i] = off + np.arange(kept.size)
                off += kept.size
            pos_Z[z_kept, k] = off + np.arange(z_kept.size)
            off += z_kept.size
            pos_C[:, k] = off + np.arange(nc)
            off += nc
        self.n = off
        self.stage_of_x = np.searchsorted(self.x_start, np.arange(off), side="right") - 1
        self.pos_V, self.pos_C, self.pos_Z, self.pos_T = pos_V, pos_C, pos_Z, pos_T
        nV = L.n_point_vars
        pv = pos_V.reshape(-1, order="F")
        pz = pos_Z.reshape(-1, order="F")
        # the plain entries solved out (interior points' q, q̇, ascending: point, then row;
        # then the lifted stage states, interval by interval)
        self.derived = np.concatenate([np.flatnonzero(pv < 0), nV + np.flatnonzero(pz < 0)])
        self.derived_fn: ca.Function | None = None      # w_stage -> their values (the NLP's)
        self.derived_x: ca.MX | None = None             # ... as expressions of w_stage
        src = np.zeros(off, int)
        src[pv[pv >= 0]] = np.flatnonzero(pv >= 0)
        ends = nlp.knot_index[1:]
        src[pos_C.reshape(-1, order="F")] = (ends[None, :] * nv + self.copied[:, None]).reshape(-1, order="F")
        src[pz[pz >= 0]] = nV + np.flatnonzero(pz >= 0)
        dst = np.zeros(L.size, int)
        dst[:nV] = np.maximum(pv, 0)                   # the derived ones: from derived_fn
        dst[nV:nV + nz * N] = np.maximum(pz, 0)
        if free:
            src[pos_T] = L.size - 1
            dst[-1] = pos_T[0]
        self.src, self.dst = src, dst
        self.copy = np.zeros(off, bool)                # the copies c_k (no bounds of their own)
        self.copy[pos_C.reshape(-1)] = True
        self.x = ca.MX.sym("w_stage", off)
        self.x_end: ca.MX | None = None                 # (nx, N) Φ_k, set by the NLP's symbols
        self.C: ca.MX | None = None                     # (nc, N) the copies c_k

    def finish(self, nlp: "TranscribedNLP"):
        """Order the constraints by stage, the dynamics rows in place of the end defect
        rows they solve; then express the plain layout's g and J (``nlp.w``) through the
        stage NLP."""
        N, m, nv = self.N, nlp.m, nlp.layout.nv
        ws = self.x
        ng_plain = nlp.g.shape[0]
        stage_of_row = np.zeros(ng_plain, int)
        for b in nlp.blocks:
            nrow = b.expr.shape[0]
            cols = np.asarray(b.cols, int)
            # an interval's rows in its stage; a point's in the stage it is a variable of
            st = cols if b.per_interval else np.minimum(cols // m, N)
            stage_of_row[b.offset:b.offset + b.size] = np.repeat(st, nrow)
        # the plain end defect rows that the dynamics rows replace: (v row, interval) -> row
        dblk = next(b for b in nlp.blocks if b.name == "defect")
        nrow = dblk.expr.shape[0]
        nx_state = 2 * nlp.nq
        solved_row = {}                                  # (k, v row) -> plain row
        for k in range(N):
            for e in self.solved:
                solved_row[(k, int(e))] = dblk.offset + k * nrow + (m - 1) * nx_state + int(e)
        eliminated = np.zeros(ng_plain, bool)
        eliminated[list(solved_row.values())] = True
        # the interior points' defect rows hold identically (their states are solved from
        # them): no rows of their own
        inner = [dblk.offset + k * nrow + j * nx_state + int(e) for k in range(N)
                 for j in range(m - 1) for e in self.interior]
        if self.z_ties.size:                             # the lifted states' tie rows
            cblk = next(b for b in nlp.blocks if b.name == "stage_dynamics")
            ncr = cblk.expr.shape[0]
            inner += [cblk.offset + k * ncr + int(r) for k in range(N) for r in self.z_ties]
        inner = np.array(inner, int)
        eliminated[inner] = True
        # the interior states' bounds (plain variable bounds) become rows of their stage
        lb_d, ub_d = nlp.lbx[self.derived], nlp.ubx[self.derived]
        held = np.flatnonzero(np.isfinite(lb_d) | np.isfinite(ub_d))
        dh = self.derived[held]
        nV = nlp.layout.n_point_vars
        stage_of_held = np.where(dh < nV, (dh // nv) // m, (dh - nV) // max(nlp.layout.nz, 1))
        self.held = held                                 # positions in self.derived
        self.held_rows = np.zeros(held.size, int)        # their stage rows
        copied = list(self.copied)
        parts, gpos = [], np.zeros(ng_plain, int)
        self.ng, gap_rows = [], []
        row = 0
        g_plain = nlp.g
        for k in range(N + 1):
            if k < N:
                x1 = ws[self.x_start[k + 1]:self.x_start[k + 1] + self.nx[k + 1]]
                rhs = []
                for i, e in enumerate(self.carried):
                    if (k, int(e)) in solved_row:
                        rhs.append(self.x_end[int(e), k])
                        gpos[solved_row[(k, int(e))]] = row + i
                    else:
                        rhs.append(self.C[copied.index(e), k])
                if self.free_T:
                    rhs.append(ws[int(self.pos_T[k])])
                parts.append(x1 - ca.vertcat(*rhs))
                gap_rows += list(row + np.arange(self.nx[k + 1]))
                row += self.nx[k + 1]
            mine = np.flatnonzero((stage_of_row == k) & ~eliminated)
            if mine.size:
                parts.append(g_plain[[int(i) for i in mine]])
            gpos[mine] = row + np.arange(mine.size)
            row += mine.size
            hk = np.flatnonzero(stage_of_held == k)
            if hk.size:
                parts.append(self.derived_x[[int(i) for i in held[hk]]])
                self.held_rows[hk] = row + np.arange(hk.size)
                row += hk.size
            self.ng.append(int(mine.size + hk.size))
        gpos[inner] = -1                                 # no stage row: the value is 0
        self.g = ca.vertcat(*parts) if parts else ca.MX(0, 1)
        self.f = nlp.J
        self.gpos, self.gap_rows = gpos, np.asarray(gap_rows, int)
        self.n_g = row
        self.lbg = np.zeros(row)
        self.ubg = np.zeros(row)
        has = gpos >= 0
        self.lbg[gpos[has]], self.ubg[gpos[has]] = nlp.lbg[has], nlp.ubg[has]
        self.lbg[self.held_rows], self.ubg[self.held_rows] = lb_d[held], ub_d[held]
        # the plain layout's expressions, through the stage vector (the rows solved out:
        # the plain rows themselves, zero up to rounding)
        inner = np.sort(inner)                           # gather reads them in row order
        g_of_plain = (gather(self.g, gpos, g_plain[[int(i) for i in inner]], (ng_plain, 1))
                      if ng_plain else ca.MX(0, 1))
        fn = ca.Function("stage_nlp", [ws], [g_of_plain, nlp.J])
        ws_of_w = nlp.w[list(self.src)]
        nlp.g, nlp.J = fn(ws_of_w)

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
        """The plain vector; the interior states solved out are evaluated from ws."""
        ws = np.asarray(ws, float).reshape(-1)
        out = ws[self.dst]
        if self.derived.size:
            out[self.derived] = np.array(self.derived_fn(ws)).reshape(-1)
        return out

    def to_stage_g(self, g, fill=0.0) -> np.ndarray:
        out = np.full(self.n_g, fill)
        has = self.gpos >= 0
        out[self.gpos[has]] = np.asarray(g, float).reshape(-1)[has]
        return out

    def to_stage_gbounds(self, lbg, ubg, lbx, ubx) -> tuple[np.ndarray, np.ndarray]:
        """The stage rows' bounds: the plain rows', and the plain variable bounds of the
        interior states solved out (rows of their stage)."""
        lb, ub = self.to_stage_g(lbg), self.to_stage_g(ubg)
        if self.held.size:
            d = self.derived[self.held]
            lb[self.held_rows] = np.asarray(lbx, float).reshape(-1)[d]
            ub[self.held_rows] = np.asarray(ubx, float).reshape(-1)[d]
        return lb, ub

    def from_stage_g(self, gs) -> np.ndarray:
        """The plain rows (the interior defect rows solved out: 0, they hold by
        construction; their multipliers likewise)."""
        gs = np.asarray(gs, float).reshape(-1)
        out = gs[np.maximum(self.gpos, 0)]
        out[self.gpos < 0] = 0.0
        return out

    def from_stage_lam_x(self, lam, lam_g=None) -> np.ndarray:
        """Bound multipliers on the plain layout (the T_k copies' summed into T; an
        interior state's solved out: its bound row's, from ``lam_g``, else 0)."""
        lam = np.asarray(lam, float).reshape(-1)
        out = lam[self.dst].copy()
        if self.derived.size:
            out[self.derived] = 0.0
            if lam_g is not None and self.held.size:
                out[self.derived[self.held]] = np.asarray(lam_g, float).reshape(-1)[self.held_rows]
        if self.free_T:
            out[-1] = lam[self.pos_T].sum()
        return out


class StageSolver:
    """An nlpsol on the stage-wise NLP that reads and answers in the plain layout
    (``TranscribedNLP.pack`` / ``unpack``, the blocks' row order), like the plain solvers."""

    def __init__(self, solver: ca.Function, stage, what: str = ""):
        self.solver, self.stage = solver, stage
        # fatrop reads the Hessian stage block by stage block and drops what lies between
        # stages: check that nothing does (the Jacobian it checks itself)
        if solver.has_function("nlp_hess_l"):
            H = solver.get_function("nlp_hess_l").sparsity_out(1)
            r, c = H.get_triplet()
            sx = stage.stage_of_x
            if len(r) and np.any(sx[np.asarray(r)] != sx[np.asarray(c)]):
                raise ConfigError(f"{what}: the Hessian couples stages, so the NLP is not "
                                  "stage-wise and fatrop cannot solve it", "plan.solver")

    def __call__(self, x0, lbx, ubx, lbg, ubg, lam_x0=None, lam_g0=None):
        sl = self.stage
        lbs, ubs = sl.to_stage_bounds(lbx, ubx)
        lbgs, ubgs = sl.to_stage_gbounds(lbg, ubg, lbx, ubx)
        args = dict(x0=sl.to_stage_x(x0), lbx=lbs, ubx=ubs, lbg=lbgs, ubg=ubgs)
        if lam_x0 is not None:
            args["lam_x0"] = sl.to_stage_x(lam_x0) * ~sl.copy
        if lam_g0 is not None:
            args["lam_g0"] = sl.to_stage_g(lam_g0)
        sol = self.solver(**args)
        return {"x": sl.from_stage_x(sol["x"]), "f": sol["f"], "g": sl.from_stage_g(sol["g"]),
                "lam_x": sl.from_stage_lam_x(sol["lam_x"], sol["lam_g"]),
                "lam_g": sl.from_stage_g(sol["lam_g"])}

    def stats(self) -> dict:
        st = dict(self.solver.stats())
        sl = self.stage
        st["stage_structure"] = {"N": sl.N, "nx": sl.nx[0], "nu": sl.nu[0] if sl.N else 0,
                                 "nu_last": sl.nu[-1], "ng_max": max(sl.ng),
                                 "layout": "minimal: the end state from the interval's "
                                           "defect rows, a copy of the rest it reads"
                                           + ("; the interior and lifted states solved out"
                                              if sl.derived.size else "")}
        if "fatrop" in st:
            st["return_status"] = fatrop_status(st)
        return st
