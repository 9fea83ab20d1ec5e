"""The Ipopt Jacobian and Lagrangian Hessian of a :class:`~.nlp.TranscribedNLP` assembled
from per-point blocks (implicit dynamics: the residual at each point; explicit collocation:
the forward dynamics' q̈ at each point, which every row reads linearly) or per-interval
blocks (explicit multiple shooting: the interval's RK4 defects and running cost, SX).
"""
from __future__ import annotations

import contextlib
import logging
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ..compute import codegen
from .compiled import CFLAGS, max_optimized
from .layout import Block

if TYPE_CHECKING:
    from .nlp import TranscribedNLP


#: inside :func:`casadis_own`: the explicit forms keep CasADi's own derivatives
_OWN = [False]


@contextlib.contextmanager
def casadis_own():
    """Solvers built inside take CasADi's own derivatives of the explicit form's expanded
    NLP instead of the assembled ones (the reference of the tests and benchmarks)."""
    _OWN[0], was = True, _OWN[0]
    try:
        yield
    finally:
        _OWN[0] = was


def _memo(dyn, key: tuple, make):
    """``make()`` once per model (its :class:`~.ocp.Dynamics`, shared by every plan of it)
    and ``key``: the per-point Functions depend on the model and the layout's rows alone,
    and their symbolic derivatives (with the common-subexpression pass) and the hash of
    their code took 1.3 s of each of a Panda's explicit builds (0.1 s of an implicit one)."""
    memo = dyn.__dict__.setdefault("_per_point", {})
    if key not in memo:
        memo[key] = make()
    return memo[key]


def _layout_key(nlp: "TranscribedNLP") -> tuple:
    """What a point's Functions depend on besides the model: the rows of v and f_env's."""
    L = nlp.layout
    return (L.nv, nlp.ne) + tuple((k, s.start, s.stop) for k, s in L.rows.items())


def assembled_derivatives(nlp: "TranscribedNLP") -> dict | None:
    """``{"jac_g": ..., "hess_lag": ...}`` for nlpsol, or None where they do not apply.

    In the implicit form the NLP's costly part is one per-point residual mapped over the P
    points, and its Jacobian and Lagrangian Hessian are block diagonal: the rows of point j
    depend only on that point's variables.  CasADi's own derivatives of the MX graph reach
    those blocks through directional derivatives and sparse assembly, which for a large
    model costs as much again as the compiled code itself; expanded into one SX graph, the
    Hessian of a small model's NLP took most of the build (arm3_min_time, N = 60, free time:
    1.1 s of each of its four builds).  This builds them directly: the per-point Jacobian and
    triu(∇²(λᵀ r)) taken once in SX (compiled to C, one library each, cached, when the
    residual itself runs compiled), mapped over the points, their nonzeros placed into the
    global pattern by one fixed permutation; everything else (defects, objective, path
    constraints) is one expanded SX graph with CasADi's derivatives (an MX graph when it
    calls other compiled Functions).  The values are CasADi's own (``tests/plan/test_plan.py``
    compares them); where a compiled residual's blocks cannot be compiled it returns None
    and CasADi's apply.
    """
    if nlp.stagewise:
        return None
    if not nlp.implicit:
        if _OWN[0]:
            return None
        try:
            return explicit_derivatives(nlp) or interval_derivatives(nlp)
        except RuntimeError as exc:     # e.g. a block calls compiled code: CasADi's own
            logging.getLogger(__name__).info("assembled derivatives unavailable: %s", exc)
            return None
    blk = nlp.dynamics_block
    if blk is None and not local_blocks(nlp):
        return None
    try:
        return assemble(nlp, blk)
    except RuntimeError as exc:        # e.g. no compiler for the blocks: CasADi's own
        logging.getLogger(__name__).info("assembled derivatives unavailable: %s", exc)
        return None


def _for_nlpsol(nlp: "TranscribedNLP", g, jac, hess, lam_f, lam_g, grad_f=None) -> dict:
    """nlpsol's ``jac_g`` (x, p) -> (g, ∂g/∂x) and ``hess_lag`` (x, p, λ_f, λ_g) ->
    triu(∇²L) from the assembled expressions (and ``grad_f`` where given)."""
    p = ca.MX.sym("p", 0, 1)
    out = {"jac_g": ca.Function("nlp_jac_g", [nlp.w, p], [g, jac], ["x", "p"],
                                ["g", "jac_g_x"]),
           "hess_lag": ca.Function("nlp_hess_l", [nlp.w, p, lam_f, lam_g], [hess],
                                   ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])}
    if grad_f is not None:
        out["grad_f"] = grad_f
    return out


def assemble(nlp: "TranscribedNLP", blk: Block | None) -> dict | None:
    """The derivatives of :func:`assembled_derivatives`, built; None when a per-point block
    cannot be compiled. Raises RuntimeError where CasADi cannot build them. ``blk``: the
    compiled dynamics block, or None (the dynamics are in the rest's SX graph; the local
    blocks alone are placed)."""
    L, P, nv = nlp.layout, nlp.P, nlp.layout.nv
    ng, nx = nlp.g.shape[0], nlp.w.shape[0]
    lam_g = ca.MX.sym("lam_g", ng)
    lam_f = ca.MX.sym("lam_f")
    locs = local_blocks(nlp)
    Jl, Hl = local_derivatives(nlp, locs, lam_g)
    # multiple shooting's lifted RK4 stages: their residual rows are placed per stage like
    # the points' (below), the rest of their block (the ties) stays in the rest
    stages = _residual_stages(nlp) if blk is not None else None
    # the rest of the NLP (dynamics and local rows zero) as one SX graph
    skip = {id(b) for b in locs} | ({id(blk)} if blk is not None else set())
    g_rest = _rows(nlp, lambda b: id(b) not in skip,      # the stages' residual rows zero
                   {id(stages["block"]): ca.DM(stages["keep"])} if stages else None)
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
    if blk is None:
        return _for_nlpsol(nlp, nlp.g, jac_rest(nlp.w) + Jl,
                           hess_rest(nlp.w, lam_f, lam_g) + Hl, lam_f, lam_g)
    dyn = nlp.ocp.dyn
    rf = dyn.res_fn
    nr = rf.size1_out(0)
    key = ("residual",) + _layout_key(nlp)

    def blocks():
        # one point: v = [q; q̇; q̈; τ] (the rows of V), r = the residual
        v = ca.SX.sym("v", nv)
        e = ca.SX.sym("e", rf.size1_in(4))
        lam = ca.SX.sym("lam", nr)
        rw = L.rows
        r = rf(v[rw["q"]], v[rw["dq"]], v[rw["ddq"]], v[rw["tau"]], e)
        Jp = ca.jacobian(r, v)
        Hp = ca.triu(ca.hessian(ca.dot(lam, r), v)[0])
        return (Jp.sparsity(), Hp.sparsity(),
                ca.Function(f"{rf.name()}_jac_nz", [v, e], [ca.vertcat(*Jp.nonzeros())]),
                ca.Function(f"{rf.name()}_hess_nz", [v, e, lam], [ca.vertcat(*Hp.nonzeros())]))

    Jsp, Hsp, fJ, fH = _memo(dyn, key, blocks)
    if rf.name() in nlp.compiled:      # a large model's residual runs compiled: so do these
        big = max_optimized(nlp)
        fJ, fH = _memo(dyn, key + ("compiled", big), lambda: (
            codegen.compiled(fJ, flags=CFLAGS, max_optimized=big),
            codegen.compiled(fH, flags=CFLAGS, max_optimized=big)))
        if fJ is None or fH is None:
            return None
    E = ca.DM(nlp.E)
    V = nlp.V

    def place(sp_point, row0, col0, vals, nrow):
        return _place(sp_point, np.arange(P), row0, lambda j: j * nv + col0, vals, nrow, nx)

    Jd = place(Jsp, lambda j: blk.offset + j * nr, 0, fJ.map(P)(V, E), ng)
    Lam = ca.reshape(lam_g[blk.offset:blk.offset + nr * P], nr, P)
    Hd = place(Hsp, lambda j: j * nv, 0, fH.map(P)(V, E, Lam), nx)
    if stages is not None:
        # each stage's v = A w (q, q̇ from the knot or Z, q̈ from Z, τ between the knots)
        Es, rows, ns = stages["E"], stages["rows"], stages["n"]
        Vs = _stage_inputs(stages, nlp.w, nv)
        Ls = ca.reshape(lam_g[rows.reshape(-1).tolist()], nr, ns)
        Jd = Jd + _place_through(Jsp, stages, rows, fJ.map(ns)(Vs, Es), ng, nx)
        Hd = Hd + _place_through(Hsp, stages, None, fH.map(ns)(Vs, Es, Ls), nx, nx)
    return _for_nlpsol(nlp, nlp.g, jac_rest(nlp.w) + Jd + Jl,
                       hess_rest(nlp.w, lam_f, lam_g) + Hd + Hl, lam_f, lam_g)


def _residual_stages(nlp: "TranscribedNLP") -> dict | None:
    """Implicit multiple shooting: its lifted RK4 stages' residual rows, for placing their
    derivatives like the points' (:func:`assemble`), or None for the other schemes.
    ``cols``, ``wts`` (Ns, nv, 2): each stage's v = [q; q̇; q̈; τ] as at most two weighted
    entries of w each (q, q̇ the interval's first knot's or a lifted state in Z, q̈ from Z,
    τ linear between the interval's knots; an unused second entry has weight 0); ``E``
    (ne, Ns) f_env there; ``rows`` (Ns, nr) their rows of g; ``keep`` the stage block's
    rows that stay in the rest (all but the residuals). Inside the rest's one SX graph the
    stage residuals' Hessian was a sweep of the graph per colour: UR5, N = 30, 1.6 s of a
    2.5 s build."""
    sch, L = nlp.scheme, nlp.layout
    blk = next((b for b in nlp.blocks if b.name == "stage_dynamics"), None)
    if blk is None or not hasattr(sch, "residual_stages") or not L.nz:
        return None
    nq, ne, N, m, nv = nlp.nq, nlp.ne, nlp.N, nlp.m, L.nv
    rw, nV, nz = L.rows, L.n_point_vars, L.nz
    st = sch.residual_stages(2 * nq)
    n_st, ncr = st["row"].size, blk.expr.shape[0]
    keep = np.ones(ncr)
    for r in st["row"]:
        keep[r:r + nq] = 0.0
    k = np.repeat(np.arange(N), n_st)                     # (Ns,) each stage's interval
    i = np.tile(np.arange(n_st), N)                       # its place in the interval
    xz, az, sl = st["xz"][i], st["az"][i], st["s"][i]
    a0, a1, zk = k * m * nv, (k + 1) * m * nv, nV + k * nz
    iq = np.arange(nq)[None, :]
    knot = (xz < 0)[:, None]
    cols = np.zeros((k.size, nv, 2), np.int64)
    wts = np.zeros((k.size, nv, 2))
    cols[:, rw["q"], 0] = np.where(knot, a0[:, None] + rw["q"].start, (zk + xz)[:, None]) + iq
    cols[:, rw["dq"], 0] = np.where(knot, a0[:, None] + rw["dq"].start,
                                    (zk + xz + nq)[:, None]) + iq
    cols[:, rw["ddq"], 0] = (zk + az)[:, None] + iq
    wts[:, rw["q"], 0] = wts[:, rw["dq"], 0] = wts[:, rw["ddq"], 0] = 1.0
    it = np.arange(rw["tau"].stop - rw["tau"].start)[None, :]
    cols[:, rw["tau"], 0] = a0[:, None] + rw["tau"].start + it
    cols[:, rw["tau"], 1] = a1[:, None] + rw["tau"].start + it
    wts[:, rw["tau"], 0] = (1.0 - sl)[:, None]
    wts[:, rw["tau"], 1] = sl[:, None]
    cols[:, :, 1] = np.where(wts[:, :, 1] != 0, cols[:, :, 1], cols[:, :, 0])
    rows = blk.offset + (k * ncr + st["row"][i])[:, None] + iq
    Ep = np.asarray(nlp.E, float)
    E = (Ep[:, k * m] * (1.0 - sl) + Ep[:, (k + 1) * m] * sl) if ne else np.zeros((0, k.size))
    return {"block": blk, "keep": np.tile(keep, N), "cols": cols, "wts": wts,
            "E": ca.DM(E), "rows": rows, "n": int(k.size)}


def _stage_inputs(stages: dict, w: ca.MX, nv: int) -> ca.MX:
    """The stages' v (nv, Ns) from w: one constant sparse matrix times w."""
    cols, wts, ns = stages["cols"], stages["wts"], stages["n"]
    r = np.repeat(np.arange(ns * nv), 2)
    keep = wts.reshape(-1) != 0
    A = ca.DM.triplet(r[keep].tolist(), cols.reshape(-1)[keep].tolist(),
                      ca.DM(wts.reshape(-1)[keep]), ns * nv, w.shape[0])
    return ca.reshape(ca.mtimes(A, w), nv, ns)


def _place_through(sp_block, stages: dict, rows, vals, nrow: int, ncol: int) -> ca.MX:
    """Per-stage blocks ``vals`` (nnz, Ns) of a function of each stage's v_j = A_j w (see
    :func:`_residual_stages`): a Jacobian block (``rows`` (Ns, nr) its rows of g) carried
    to w as J_j A_j, or, with ``rows`` None, the triu of a Hessian block as A_jᵀ H_j A_j;
    one sparse (nrow, ncol) MX, entries at one place summed."""
    cols, wts = stages["cols"], stages["wts"]               # (Ns, nv, 2)
    ns = vals.shape[1]
    pr, pc = (np.asarray(a, np.int64) for a in sp_block.get_triplet())
    nnz = pr.size
    if not nnz or not ns:                                 # e.g. a residual linear in v
        return ca.MX(nrow, ncol)
    src = (np.arange(ns)[:, None] * nnz + np.arange(nnz)[None, :])        # (Ns, nnz)
    if rows is not None:                                  # J_j A_j: two entries per column
        R = np.repeat(rows[:, pr][:, :, None], 2, axis=2)
        C, W = cols[:, pc, :], wts[:, pc, :]
        S = np.repeat(src[:, :, None], 2, axis=2)
    else:                                                 # A_jᵀ H_j A_j, upper triangle
        x, wx = cols[:, pr, :][:, :, :, None], wts[:, pr, :][:, :, :, None]
        y, wy = cols[:, pc, :][:, :, None, :], wts[:, pc, :][:, :, None, :]
        X, Y = np.broadcast_arrays(x, y)
        W = wx * wy
        # a diagonal entry of H_j spread over two columns: each pair once
        W = np.where((pr == pc)[None, :, None, None] & (Y < X), 0.0, W)
        R, C = np.minimum(X, Y), np.maximum(X, Y)
        S = np.broadcast_to(src[:, :, None, None], W.shape)
    R, C, S, W = (a.reshape(-1) for a in (R, C, S, W))
    nzw = W != 0
    R, C, S, W = R[nzw].astype(np.int64), C[nzw].astype(np.int64), S[nzw], W[nzw]
    key = C * nrow + R
    uniq, inv = np.unique(key, return_inverse=True)
    sp = ca.Sparsity.triplet(nrow, ncol, (uniq % nrow).tolist(), (uniq // nrow).tolist())
    M = ca.DM.triplet(inv.tolist(), S.tolist(), ca.DM(W), uniq.size, nnz * ns)
    return ca.MX(sp, ca.mtimes(M, ca.vec(vals)))


def _rows(nlp: "TranscribedNLP", keep, scale: dict | None = None) -> ca.MX:
    """The NLP's g with the rows of the blocks that ``keep(b)`` refuses zero (what an
    assembly places itself is left out of the graph it differentiates); ``scale``: id of a
    block -> a 0/1 mask of its rows."""
    scale = scale or {}

    def rows_of(b):
        if not keep(b):
            return ca.MX.zeros(b.size, 1)
        return ca.vec(b.expr) * scale[id(b)] if id(b) in scale else ca.vec(b.expr)
    return ca.vertcat(*[rows_of(b) for b in nlp.blocks])


def local_blocks(nlp: "TranscribedNLP") -> list[Block]:
    """The NLP's blocks whose derivatives are built per sample (:class:`~.layout.LocalRows`)."""
    return [b for b in nlp.blocks if getattr(b, "local", None) is not None]


def local_derivatives(nlp: "TranscribedNLP", blocks: list[Block], lam_g: ca.MX):
    """(J, H): the Jacobian (ng, nx) and triu(∇²(λᵀg)) (nx, nx) of the local blocks, as
    sparse MX (zero without any).

    A sample's rows are g = F(x), x = xmap(z, p) with z a few entries of w: the derivatives
    of F in x (for a link's clearance: its capsule kinematics and a closed-form distance,
    a few thousand SX instructions) are taken once in SX and carried to z by the chain rule,
    J_z = J_x ∂x/∂z, H_z = (∂x/∂z)ᵀ H_x (∂x/∂z) (+ Σ μ_i ∇²x_i where xmap is not linear, a
    free final time), mapped over the samples and placed, the samples that meet at one
    variable summed. Through the NLP's MX graph, the same Hessian cost one sweep of the
    whole graph (the compiled dynamics too) per colour of its pattern, and the colours grew
    with every row between the knots."""
    ng, nx = nlp.g.shape[0], nlp.w.shape[0]
    Jparts, Hparts = [], []
    cse = getattr(ca, "cse", lambda e: e)
    for b in blocks:
        lr = b.local
        nz, S = lr.cols.shape
        if S == 0:
            continue
        nr = lr.F.size1_out(0)
        z = ca.SX.sym("z", nz)
        pp = ca.SX.sym("p", lr.params.shape[0])
        xz = lr.xmap(z, pp) if lr.xmap is not None else z
        xs = ca.SX.sym("x", lr.F.size1_in(0))
        lam = ca.SX.sym("lam", nr)
        gx = lr.F(xs)
        dF = ca.Function("dF", [xs, lam], [ca.jacobian(gx, xs), ca.hessian(ca.dot(lam, gx), xs)[0]])
        Jx, Hx = dF(xz, lam)
        Jm = ca.jacobian(xz, z)
        Jz = ca.mtimes(Jx, Jm)
        Hz = ca.mtimes([Jm.T, Hx, Jm])
        if not ca.is_linear(xz, z):
            mu = ca.SX.sym("mu", xz.shape[0])
            H2 = ca.Function("H2", [z, pp, mu], [ca.hessian(ca.dot(mu, xz), z)[0]])
            Hz = Hz + H2(z, pp, ca.mtimes(Jx.T, lam))
        fJ = ca.Function(f"{b.name}_jac_nz", [z, pp], [cse(ca.vertcat(*Jz.nonzeros()))])
        fH = ca.Function(f"{b.name}_hess_nz", [z, pp, lam], [cse(ca.vertcat(*Hz.nonzeros()))])
        Zm = ca.reshape(nlp.w[lr.cols.reshape(-1, order="F").tolist()], nz, S)
        Pm = ca.DM(lr.params) if lr.params.size else ca.DM(0, S)
        s = np.arange(S)[:, None]
        jr, jc = (np.asarray(a) for a in Jz.sparsity().get_triplet())
        if jr.size:
            rows = b.offset + s * nr + jr[None, :]
            cols = lr.cols[jc[None, :], s]
            Jparts.append(_scatter(rows.reshape(-1), cols.reshape(-1),
                                   ca.vec(fJ.map(S)(Zm, Pm)), ng, nx))
        hr, hc = (np.asarray(a) for a in Hz.sparsity().get_triplet())
        if hr.size:
            gr, gc = lr.cols[hr[None, :], s].reshape(-1), lr.cols[hc[None, :], s].reshape(-1)
            keep = np.flatnonzero(gr <= gc)
            Lam = ca.reshape(lam_g[b.offset:b.offset + nr * S], nr, S)
            Hv = ca.vec(fH.map(S)(Zm, Pm, Lam))
            Hparts.append(_scatter(gr[keep], gc[keep], Hv[keep.tolist()], nx, nx))
    J = sum(Jparts[1:], Jparts[0]) if Jparts else ca.MX(ng, nx)
    H = sum(Hparts[1:], Hparts[0]) if Hparts else ca.MX(nx, nx)
    return J, H


def _scatter(rows: np.ndarray, cols: np.ndarray, vals: ca.MX, nrow: int, ncol: int) -> ca.MX:
    """The sparse (nrow, ncol) MX with ``vals[k]`` at (``rows[k]``, ``cols[k]``), entries at
    one place summed."""
    key = cols.astype(np.int64) * nrow + rows.astype(np.int64)
    uniq, inv = np.unique(key, return_inverse=True)
    sp = ca.Sparsity.triplet(nrow, ncol, (uniq % nrow).tolist(), (uniq // nrow).tolist())
    if uniq.size == key.size:
        nz = vals[np.argsort(key, kind="stable").tolist()]
    else:
        A = ca.DM.triplet(inv.tolist(), list(range(key.size)), ca.DM.ones(key.size),
                          uniq.size, key.size)
        nz = ca.mtimes(A, vals)
    return ca.MX(sp, nz)


def _place(sp_block, js, row0, col0, vals, nrow, ncol):
    """The per-block nonzeros ``vals`` (nnz, len(js)) of blocks ``js`` with the local pattern
    ``sp_block`` at rows ``row0(j) + r``, columns ``col0(j) + c``, as one sparse (nrow,
    ncol) MX (:func:`_scatter`; entries at one place summed)."""
    pr, pc = (np.asarray(a) for a in sp_block.get_triplet())
    j = np.asarray(js)[:, None]
    rows = (row0(j) + pr[None, :]).reshape(-1)
    cols = (col0(j) + pc[None, :]).reshape(-1)
    return _scatter(rows, cols, ca.vec(vals), nrow, ncol)


def _explicit_case(nlp: "TranscribedNLP") -> tuple | None:
    """(the defect block, the local blocks, the sizes N, m, nv, P, nq, nu, ne, ng, nx and the
    layout's rows) where explicit multiple shooting's per-interval blocks
    (:func:`interval_derivatives`) apply: a fixed final time, no stage variables, forward
    dynamics that are not compiled, a running cost of the intervals, and no per-interval
    rows but the defects; else None."""
    ocp, L = nlp.ocp, nlp.layout
    if (nlp.implicit or ocp.free_time or L.nz or ocp.dyn.fd_fn.name() in nlp.compiled
            or getattr(nlp, "_running_cost", None) is None):
        return None
    per = [b for b in nlp.blocks if b.per_interval and b.local is None]
    if [b.name for b in per] != ["defect"]:
        return None
    sizes = (nlp.N, nlp.m, L.nv, nlp.P, nlp.nq, nlp.nu, nlp.ne, nlp.g.shape[0],
             nlp.w.shape[0], L.rows)
    return per[0], local_blocks(nlp), sizes


def _compiled_points(nlp: "TranscribedNLP", P: int, fJ, fH, fA, key: tuple) -> tuple:
    """The explicit form's per-point Functions (q̈_j with its Jacobian, the Hessian of
    μᵀq̈_j, q̈_j alone) compiled to C where a solve evaluates enough of them to pay for it
    (``compile: auto``: their instructions times the points at least
    :data:`~workbench.compute.codegen.MIN_MAPPED`) or where asked (``compile: true``); else
    as they are. They depend on the model alone (not on N, the mesh or the task), so one
    library per model serves every later plan of it (cached on disk). Two links, HS,
    N = 100 (466 instructions at 201 points): the NLP's evaluations 8 -> 3.5 ms of a 28 ms
    solve. q̈_j alone (the solver's g) carries its first derivatives (nlpsol's gradient of
    the Lagrangian at the answer differentiates g once); for large dynamics (at least
    :data:`~workbench.compute.codegen.MIN_INSTRUCTIONS`) it stays in the interpreter, since
    its Jacobian's library would double the compile time (a UR5: 10 s) to save a few ms."""
    comp = nlp.compile
    if not nlp.compiling:
        return fJ, fH, fA
    work = (codegen.n_instructions(fJ) + codegen.n_instructions(fH)) * P
    if comp is not True and work < codegen.MIN_MAPPED:
        return fJ, fH, fA
    big = max_optimized(nlp)
    with_A = comp is True or codegen.n_instructions(fA) < codegen.MIN_INSTRUCTIONS
    cJ, cH, cA = _memo(nlp.ocp.dyn, key + ("compiled", big, with_A), lambda: (
        codegen.compiled(fJ, flags=CFLAGS, max_optimized=big),
        codegen.compiled(fH, flags=CFLAGS, max_optimized=big),
        codegen.compiled(fA, derivatives="first", flags=CFLAGS, max_optimized=big)
        if with_A else None))
    if cJ is None or cH is None:                     # no compiler here: the interpreter
        return fJ, fH, fA
    nlp.compiled.extend([fJ.name(), fH.name()] + ([fA.name()] if cA is not None else []))
    return cJ, cH, cA if cA is not None else fA


def explicit_derivatives(nlp: "TranscribedNLP") -> dict | None:
    """The explicit form's Jacobian and Lagrangian Hessian from per-point blocks, or None
    where they do not apply (a free final time, stage variables, a scheme whose defects do
    not read the points' derivatives (multiple shooting: :func:`interval_derivatives`), or
    rows or an objective not linear in the points' q̈).

    Every row of the collocation NLP reads the forward dynamics only through the points'
    q̈_j = fd(q_j, q̇_j, τ_j) (the defects d_k = A_k X + B_k F with numbers A_k, B_k, the q̈
    limits, the rows between the knots of a bound pass), and reads them linearly:
    g(w) = R(w) + G·vec(q̈(w)), G constant. G and R come from the NLP itself: the one call
    node of the dynamics at the points (``nlp.point_ddq``) is replaced by a symbol, the
    rest expanded into an SX graph without any dynamics in it, and G is its constant
    Jacobian in that symbol. So ∂g/∂w = ∂R/∂w + G·blockdiag(∂q̈_j/∂v_j) and ∇²(λᵀg) =
    ∇²(λᵀR) + blockdiag(∇²(μ_jᵀq̈_j)), μ = Gᵀλ: one small SX Function of a point for each,
    mapped over the P points (each point's dynamics differentiated once), compiled to C
    where it pays (:func:`_compiled_points`), and the running cost's Hessian per interval.
    CasADi's own derivatives of the whole expanded graph cost 0.6 + 0.7 s at N = 200 (two
    links): the symbolic sweeps copy its 33,000 instructions once per colour; with a
    6-joint arm's compiled dynamics (UR5, HS, N = 30) its solve took 0.6 s against 0.2 s.
    Values equal CasADi's own (``tests/plan/test_perf_explicit_build.py``).
    """
    ocp, L = nlp.ocp, nlp.layout
    D = nlp.point_ddq
    if not nlp.explicit_collocation or D is None or getattr(nlp, "_running_cost", None) is None:
        return None
    N, m, nv, P, nq = nlp.N, nlp.m, L.nv, nlp.P, nlp.nq
    ng, nx, ne, rw = nlp.g.shape[0], nlp.w.shape[0], nlp.ne, L.rows
    locs = local_blocks(nlp)
    lids = {id(b) for b in locs}
    # the rows with q̈ at the points as a symbol: R(w) + G s, or None where not linear in s
    S = ca.MX.sym("ddq_points", nq, P)
    g_rows = _rows(nlp, lambda b: id(b) not in lids)
    if ca.depends_on(ca.graph_substitute(nlp.J, [D], [S]), ca.vec(S)):
        return None                                  # an objective of q̈: not this case
    rows = ca.Function("rows", [nlp.w, ca.vec(S)],
                       [ca.graph_substitute(g_rows, [D], [S])]).expand()
    ws, ss = ca.SX.sym("w", nx), ca.SX.sym("s", nq * P)
    Rs = rows(ws, ss)
    Jws = ca.jacobian(Rs, ca.vertcat(ws, ss))               # one sweep for both parts
    Gs = Jws[:, nx:]
    if ca.depends_on(Gs, ca.vertcat(ws, ss)):
        return None
    Gm = ca.Function("G", [], [Gs])()["o0"]         # (ng, nq P), numbers
    zero = ca.SX.zeros(ss.shape)
    rest_rows = ca.Function("rest_rows", [ws], [ca.substitute(Rs, ss, zero)])
    rest_jac = ca.Function("jac_rest", [ws], [ca.substitute(Jws[:, :nx], ss, zero)])
    key = ("ddq",) + _layout_key(nlp)

    def blocks():
        # one point: q̈_j(v_j), its Jacobian and the Hessian of μᵀq̈_j
        v = ca.SX.sym("v", nv)
        ej = ca.SX.sym("e", ne)
        Aj = ocp.dyn.fd_fn(v[rw["q"]], v[rw["dq"]], v[rw["tau"]], ej)
        mu = ca.SX.sym("mu", nq)
        JA = ca.jacobian(Aj, v)
        HA = ca.triu(ca.hessian(ca.dot(mu, Aj), v)[0])
        cse = getattr(ca, "cse", lambda x: x)        # ~10 % fewer instructions
        return (JA.sparsity(), HA.sparsity(),
                ca.Function("point_jac_nz", [v, ej], [Aj, cse(ca.vertcat(*JA.nonzeros()))]),
                ca.Function("point_hess_nz", [v, ej, mu], [cse(ca.vertcat(*HA.nonzeros()))]),
                ca.Function("point_ddq", [v, ej], [Aj]))

    JAsp, HAsp, fJ, fH, fA = _memo(ocp.dyn, key, blocks)
    fJ, fH, fA = _compiled_points(nlp, P, fJ, fH, fA, key)
    hk = np.diff(nlp.mesh) * ocp.T_guess                   # (N,) interval lengths
    rest = _Rest(nlp, None, locs, hk, rows=rest_rows, jac=rest_jac)
    W = ca.reshape(nlp.w[:nv * P], nv, P)
    E = ca.DM(np.asarray(nlp.E)) if ne else ca.DM(0, P)
    pts = np.arange(P)
    Aall, JAnz = fJ.map(P)(W, E)
    # the solver's g (nlp.nlp()): the same rows from the points' q̈ alone (no Jacobian)
    nlp.g_oracle = rest.g(nlp.w) + ca.mtimes(Gm, ca.vec(fA.map(P)(W, E)))
    JAg = _place(JAsp, pts, lambda j: j * nq, lambda j: j * nv, JAnz, nq * P, nx)
    g_all = rest.g(nlp.w) + ca.mtimes(Gm, ca.vec(Aall))
    lam_g = ca.MX.sym("lam_g", ng)
    lam_f = ca.MX.sym("lam_f")
    Jl, Hl = local_derivatives(nlp, locs, lam_g)
    Mu = ca.reshape(ca.mtimes(Gm.T, lam_g), nq, P)
    Hd = _place(HAsp, pts, lambda j: j * nv, lambda j: j * nv,
                fH.map(P)(W, E, Mu), nx, nx) + rest.cost_hessian(W, lam_f)
    return _for_nlpsol(nlp, g_all, rest.jac(nlp.w) + ca.mtimes(Gm, JAg) + Jl,
                       rest.hess(nlp.w, lam_g) + Hd + Hl, lam_f, lam_g, rest.grad_f)


def interval_derivatives(nlp: "TranscribedNLP") -> dict | None:
    """The explicit form's Jacobian and Lagrangian Hessian from per-interval blocks where
    the defects are not linear in the points' states and derivatives (multiple shooting:
    d_k = x_{k+1} − Φ_h(x_k; τ_k, τ_{k+1}), RK4 through the forward dynamics), or None where
    they do not apply (the cases of :func:`explicit_derivatives`, which takes the linear
    ones).

    Interval k's defect rows read only its own points' variables v_k = (v_{k,0}, ...,
    v_{k,m}): ∂d/∂w holds one (nd, nv (m + 1)) block per interval and ∇²(λᵀd) one
    triu(∇²(μ_kᵀd_k)) per interval (μ_k its rows' multipliers), the knot two intervals share
    summed. Each is one small SX Function of an interval, mapped over the N intervals and
    placed; the rest of the NLP keeps CasADi's derivatives (:class:`_Rest`). CasADi's own
    Hessian of the whole expanded graph copied it once per colour: 1.3-1.5 s of the
    two-link's build at N = 100 against 0.12 s, for the same values
    (``tests/plan/test_perf_explicit_build.py``); the mapped blocks evaluate 10-15 % slower
    than that one expanded graph (the solve: 6-8 %)."""
    case = _explicit_case(nlp)
    if case is None:
        return None
    blk, locs, (N, m, nv, P, nq, nu, ne, ng, nx, rw) = case
    ocp, sch, nxs = nlp.ocp, nlp.scheme, 2 * nq
    # one interval: its points' variables as one column, the defects read from them
    vk = ca.SX.sym("vk", nv * (m + 1))
    h = ca.SX.sym("h")
    ek = ca.SX.sym("ek", ne * (m + 1))
    Vk, Ek = ca.reshape(vk, nv, m + 1), ca.reshape(ek, ne, m + 1)
    X, U = ca.vertcat(Vk[rw["q"], :], Vk[rw["dq"], :]), Vk[rw["tau"], :]
    F = ca.vertcat(*[ca.horzcat(*[ca.vertcat(
        Vk[rw["dq"], j], ocp.dyn.fd_fn(Vk[rw["q"], j], Vk[rw["dq"], j], Vk[rw["tau"], j],
                                        Ek[:, j])) for j in range(m + 1)])]) \
        if sch.defect_reads_F else ca.SX.zeros(nxs, m + 1)
    d, c = sch.defect_function(nxs, nu, ne, ocp.dyn)(h, X, F, U, ca.SX(0, 1), Ek)
    nd = d.shape[0]
    if c.shape[0] or nd * N != blk.size:
        return None
    mu = ca.SX.sym("mu", nd)
    Jk = ca.jacobian(d, vk)
    Hk = ca.triu(ca.hessian(ca.dot(mu, d), vk)[0])
    cse = getattr(ca, "cse", lambda x: x)
    fD = ca.Function("interval_defect", [vk, h, ek], [d])
    fJ = ca.Function("interval_jac_nz", [vk, h, ek], [d, cse(ca.vertcat(*Jk.nonzeros()))])
    fH = ca.Function("interval_hess_nz", [vk, h, ek, mu], [cse(ca.vertcat(*Hk.nonzeros()))])
    hk = np.diff(nlp.mesh) * ocp.T_guess                   # (N,) interval lengths
    rest = _Rest(nlp, blk, locs, hk)
    idx = list(nlp.interval_idx)
    W = ca.reshape(nlp.w[:nv * P], nv, P)
    Wi = ca.reshape(W[:, idx], nv * (m + 1), N)           # interval k's points: column k
    E = np.asarray(nlp.E) if ne else np.zeros((0, P))
    Ei = ca.DM(E[:, idx].reshape(ne * (m + 1), N, order="F"))
    Hd_ = ca.DM(hk).T

    def placed_rows(vals):
        """The defect rows' values (nd, N) in the NLP's g (ng, 1)."""
        return ca.vertcat(ca.MX(blk.offset, 1), ca.vec(vals),
                          ca.MX(ng - blk.offset - blk.size, 1))

    nlp.g_oracle = rest.g(nlp.w) + placed_rows(fD.map(N)(Wi, Hd_, Ei))
    Dv, Jnz = fJ.map(N)(Wi, Hd_, Ei)
    ks = np.arange(N)
    Jd = _place(Jk.sparsity(), ks, lambda j: blk.offset + j * nd, lambda j: j * m * nv,
                Jnz, ng, nx)
    lam_g = ca.MX.sym("lam_g", ng)
    lam_f = ca.MX.sym("lam_f")
    Jl, Hl = local_derivatives(nlp, locs, lam_g)
    Mu = ca.reshape(lam_g[blk.offset:blk.offset + blk.size], nd, N)
    Hd = _place(Hk.sparsity(), ks, lambda j: j * m * nv, lambda j: j * m * nv,
                fH.map(N)(Wi, Hd_, Ei, Mu), nx, nx) + rest.cost_hessian(W, lam_f)
    return _for_nlpsol(nlp, rest.g(nlp.w) + placed_rows(Dv), rest.jac(nlp.w) + Jd + Jl,
                       rest.hess(nlp.w, lam_g) + Hd + Hl, lam_f, lam_g, rest.grad_f)


class _Rest:
    """What the explicit forms' assembled derivatives share (:func:`explicit_derivatives`,
    :func:`interval_derivatives`): the NLP less the rows they place themselves (the defect
    block ``blk`` and the local blocks ``locs``) as one SX graph with CasADi's derivatives
    (``g``: its values with the local blocks' own; ``jac``, ``hess``), the gradient of f,
    and the running cost's Hessian (σ times a constant matrix when it is quadratic in the
    variables, else per interval, the knots two intervals share summed)."""

    def __init__(self, nlp: "TranscribedNLP", blk: Block | None, locs: list[Block],
                 hk: np.ndarray, rows: ca.Function | None = None,
                 jac: ca.Function | None = None):
        skip = {id(blk)} | {id(b) for b in locs}
        L, N, m, nv = nlp.layout, nlp.N, nlp.m, nlp.layout.nv
        ng, nx = nlp.g.shape[0], nlp.w.shape[0]
        rw = L.rows
        self.nlp, self.hk = nlp, hk
        h = ca.SX.sym("h")
        # the running cost of one interval: its Hessian in the interval's slice of w
        vk = ca.SX.sym("vk", nv * (m + 1))
        Vk = ca.reshape(vk, nv, m + 1)
        sig = ca.SX.sym("sig")
        self.HJ = HJ = ca.triu(ca.hessian(
            sig * nlp._running_cost(h, Vk[rw["tau"], :], Vk[rw["dq"], :]), vk)[0])
        self.quadratic = bool(HJ.nnz()) and not ca.depends_on(HJ, vk)
        self.fHJ = ca.Function("interval_cost_hess_nz", [vk, h, sig], [ca.vertcat(*HJ.nonzeros())])
        self.fHc = ca.Function("cost_hess_nz", [h, sig], [ca.vertcat(*HJ.nonzeros())]) \
            if self.quadratic else None
        # the rest (the skipped rows zero, no objective) as one SX graph; ``rows``: that
        # graph given (explicit_derivatives: every row less its q̈ terms), ``jac`` its
        # Jacobian where already taken
        if rows is None:
            rows = ca.Function("rest", [nlp.w], [_rows(nlp, lambda b: id(b) not in skip)]
                               ).expand()
        ws = ca.SX.sym("w", nx)
        lg = ca.SX.sym("lam_g", ng)
        gs = rows(ws)
        Jr = jac(ws) if jac is not None else ca.jacobian(gs, ws)
        # rows linear in w (the explicit collocation rows less their q̈ terms): their
        # Jacobian is numbers, their values a sparse product, no Hessian
        linear = jac is not None and not ca.depends_on(Jr, ws)
        Hr = ca.SX(nx, nx) if linear else ca.triu(ca.hessian(ca.dot(lg, gs), ws)[0])
        jac_rest = ca.Function("jac_rest", [ws], [Jr])
        hess_rest = ca.Function("hess_rest", [ws, lg], [Hr])
        # (terms that are structurally zero, e.g. no other block, are left out of the graph)
        if linear:
            Jc = ca.DM(jac_rest(ca.DM.zeros(nx)))
            c0 = ca.DM(rows(ca.DM.zeros(nx)))
            g_of = lambda w: ca.mtimes(Jc, w) + c0                # noqa: E731
            self.jac = lambda w: Jc                               # noqa: E731
        else:
            g_of = (lambda w: rows(w)) if gs.nnz() else (lambda w: ca.MX(ng, 1))
            self.jac = (lambda w: jac_rest(w)) if Jr.nnz() else (lambda w: ca.MX(ng, nx))
        if locs:                           # the local blocks' values, in their rows
            lids = {id(b) for b in locs}
            g_loc = _rows(nlp, lambda b: id(b) in lids)
            self.g = lambda w: g_of(w) + g_loc          # noqa: E731
        else:
            self.g = g_of
        self.hess = (lambda w, lam: hess_rest(w, lam)) if Hr.nnz() else \
            (lambda w, lam: ca.MX(nx, nx))
        # the gradient of f, from the running cost alone (f is the sum of its intervals)
        f_sx = ca.Function("f", [nlp.w], [nlp.J]).expand()
        fs = f_sx(ws)
        self.grad_f = ca.Function("nlp_grad_f", [ws, ca.SX.sym("p", 0, 1)],
                                  [fs, ca.gradient(fs, ws)], ["x", "p"], ["f", "grad_f_x"])

    def cost_hessian(self, W: ca.MX, lam_f: ca.MX) -> ca.MX:
        """The running cost's part of the Lagrangian's Hessian (nx, nx); ``W`` the (nv, P)
        point variables."""
        nlp, HJ, hk = self.nlp, self.HJ, self.hk
        N, m, nv, nx = nlp.N, nlp.m, nlp.layout.nv, nlp.w.shape[0]
        if not N or not HJ.nnz():
            return ca.MX(nx, nx)
        if self.quadratic:
            # a running cost quadratic in the variables (effort): its Hessian is σ times a
            # constant matrix, summed here once
            from scipy.sparse import coo_matrix
            vals = np.array(self.fHc.map(N)(ca.DM(hk).T, 1.0))   # (nnz, N) at σ = 1
            pr_, pc_ = (np.asarray(a) for a in HJ.sparsity().get_triplet())
            k_ = np.arange(N)[:, None]
            Hc = coo_matrix((vals.T.reshape(-1), ((k_ * m * nv + pr_[None, :]).reshape(-1),
                                                  (k_ * m * nv + pc_[None, :]).reshape(-1))),
                            shape=(nx, nx)).tocsc()            # the shared knots summed
            return lam_f * ca.DM(Hc)
        # each interval's slice of w as a column (one index node, not N slices)
        Wi = ca.reshape(W[:, list(nlp.interval_idx)], nv * (m + 1), N)
        HJv = self.fHJ.map(N)(Wi, ca.DM(hk).T, ca.repmat(lam_f, 1, N))
        return _place(HJ.sparsity(), np.arange(N), lambda j: j * m * nv,
                      lambda j: j * m * nv, HJv, nx, nx)
