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


class StageLayout:
    """The NLP of a :class:`~.nlp.TranscribedNLP` laid out stage by stage, as Fatrop's Riccati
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

    def __init__(self, nlp: "TranscribedNLP"):
        L, N, m, P = nlp.layout, nlp.N, nlp.m, nlp.P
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
        ends = nlp.knot_index[1:]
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

    def finish(self, nlp: "TranscribedNLP"):
        """Order the constraints by stage and add the gap-closing rows; then express the
        plain layout's g and J (``nlp.w``) through the stage NLP."""
        N, m, P = self.N, nlp.m, nlp.P
        ws = self.x
        stage_of_row = np.zeros(nlp.g.shape[0], int)
        for b in nlp.blocks:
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
            if nlp.layout.free_T:
                rhs.append(ws[int(self.pos_T[k])])
            gaps.append(xk1 - ca.vertcat(*rhs))
        ng_plain = nlp.g.shape[0]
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
        g_all = ca.vertcat(nlp.g, *gaps)
        self.g = g_all[[int(i) for i in order]] if order else ca.MX(0, 1)
        self.f = nlp.J
        self.gpos, self.gap_rows = gpos, gap_rows
        self.n_g = row
        self.lbg = np.zeros(row)
        self.ubg = np.zeros(row)
        self.lbg[gpos], self.ubg[gpos] = nlp.lbg, nlp.ubg
        # the plain layout's expressions, through the stage vector
        fn = ca.Function("stage_nlp", [ws], [nlp.g, nlp.J])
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
        args = dict(x0=sl.to_stage_x(x0), lbx=lbs, ubx=ubs,
                    lbg=sl.to_stage_g(lbg), ubg=sl.to_stage_g(ubg))
        if lam_x0 is not None:
            args["lam_x0"] = sl.to_stage_x(lam_x0) * ~sl.copy
        if lam_g0 is not None:
            args["lam_g0"] = sl.to_stage_g(lam_g0)
        sol = self.solver(**args)
        return {"x": sl.from_stage_x(sol["x"]), "f": sol["f"], "g": sl.from_stage_g(sol["g"]),
                "lam_x": sl.from_stage_lam_x(sol["lam_x"]),
                "lam_g": sl.from_stage_g(sol["lam_g"])}

    def stats(self) -> dict:
        st = dict(self.solver.stats())
        st["stage_structure"] = {"N": self.stage.N, "nx": self.stage.nx[0],
                                 "nu": self.stage.nu[0] if self.stage.N else 0,
                                 "ng_max": max(self.stage.ng)}
        if "fatrop" in st:
            st["return_status"] = fatrop_status(st)
        return st
