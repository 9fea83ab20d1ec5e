"""The Ipopt Jacobian and Lagrangian Hessian of a :class:`~.nlp.TranscribedNLP` assembled
from compiled per-point blocks (implicit dynamics of a large model).
"""
from __future__ import annotations

import logging
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ..compute import codegen
from .compiled import CFLAGS
from .layout import Block

if TYPE_CHECKING:
    from .nlp import TranscribedNLP


def assembled_derivatives(nlp: "TranscribedNLP") -> dict | None:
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
    calls other compiled Functions).  The values are CasADi's own (``tests/plan/test_plan.py``
    compares them); without a compiled residual it returns None and CasADi's apply.
    """
    blk = nlp.dynamics_block
    res_name = nlp.ocp.dyn.res_fn.name()
    if nlp.stagewise or not nlp.implicit or blk is None or res_name not in nlp.compiled:
        return None
    try:
        return assemble(nlp, blk)
    except RuntimeError as exc:        # e.g. no compiler for the blocks: CasADi's own
        logging.getLogger(__name__).info("assembled derivatives unavailable: %s", exc)
        return None


def assemble(nlp: "TranscribedNLP", blk: Block) -> dict | None:
    """The derivatives of :func:`assembled_derivatives`, built; None when a per-point block
    cannot be compiled. Raises RuntimeError where CasADi cannot build them."""
    L, P, nv = nlp.layout, nlp.P, nlp.layout.nv
    ng, nx = nlp.g.shape[0], nlp.w.shape[0]
    rf = nlp.ocp.dyn.res_fn
    nr = rf.size1_out(0)
    # the rest of the NLP (dynamics rows zero) as one SX graph
    g_rest = ca.vertcat(*[ca.MX.zeros(b.size, 1) if b is blk else ca.vec(b.expr)
                          for b in nlp.blocks])
    rest = ca.Function("rest", [nlp.w], [nlp.J, g_rest])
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
                                      [ca.vertcat(*Jp.nonzeros())]), flags=CFLAGS)
    fH = codegen.compiled(ca.Function(f"{rf.name()}_hess_nz", [v, e, lam],
                                      [ca.vertcat(*Hp.nonzeros())]), flags=CFLAGS)
    if fJ is None or fH is None:
        return None
    E = ca.DM(nlp.E)
    V = nlp.V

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
    jac_g = ca.Function("nlp_jac_g", [nlp.w, p], [nlp.g, jac_rest(nlp.w) + Jd],
                        ["x", "p"], ["g", "jac_g_x"])
    hess = ca.Function("nlp_hess_l", [nlp.w, p, lam_f, lam_g],
                       [hess_rest(nlp.w, lam_f, lam_g) + Hd],
                       ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
    return {"jac_g": jac_g, "hess_lag": hess}
