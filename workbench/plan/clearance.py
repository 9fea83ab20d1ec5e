"""Whole-arm clearance in the plan: distance rows between the links' capsules and the
obstacles (and between links), at the collocation points and, where the dense check finds
the plan's own geometry too close between them, at those times too.

The rows (:func:`~workbench.collision.distance.clearance_rows` /
:func:`~workbench.collision.distance.capsule_rows`) are closed-form in q through the links'
capsule ends (:attr:`CollisionModel.capsules`), one SX Function per point mapped over the
points, as the dynamics are.

Which pairs get rows at every point (a first pass): those that come within
:data:`NEAR` of their margin somewhere on the straight joint-space motion from the start to
the goal (the linear guess), or at the start or the goal. The pairs it drops are not trusted
to it: :func:`hold_clearance` checks *every* pair on the dense samples after each solve, gives
a dropped pair that comes too close its rows at every point, adds rows between the points
where an active pair dips below its margin, and re-solves (an exchange method, as
:mod:`.dense_bounds` does for the limits).

At a point whose q the task fixes (start, goal, exact waypoints) a row has a zero Jacobian
and is left out; the fixed q is checked instead. A link within its margin of an obstacle
there is an error naming the point, unless its true geometry (coal) is clear: then the plan
keeps that pair's capsules no closer than they are there. A pair of links whose capsules
are that close there (they bound the links loosely near the joints) likewise: kept no
closer than they are, when their true geometry is at least the margin apart and the
capsules' axes do not cross; else left out of the plan, with a note and a record in
``Collision.dropped_pairs`` (``{"a", "b", "why"}``), and the exact check still measures it.

Fixed pairs: a link rigid to the base (:attr:`CollisionModel.fixed_links`, e.g. the base on
its table) is at the same distance from an obstacle at every q; nothing the plan does
changes it, so such pairs get no rows and no start/goal check (a note, and
``Collision.fixed_pairs``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import casadi as ca
import numpy as np

from ..errors import ConfigError

if TYPE_CHECKING:
    from ..collision.setup import Collision
    from .nlp import TranscribedNLP
    from .ocp import OCP
    from .result import Plan

NEAR = 0.05                # m beyond the margin: a pair this close on the linear guess gets rows
GUESS_SAMPLES = 64         # samples of the straight motion for the first pass
DENSE_SAMPLES = 64         # per interval, for the dense clearance check
CLEAR_TOL = 1e-4           # m: below the planned distance − this, a sample is a violation
#: m the plan keeps beyond the margin (less for a pair that is closer at a fixed start or
#: goal): the true distance between the dense samples, and on the retimed and the tracked
#: motion, then stays above the margin itself
CUSHION = 5e-4
MAX_PASSES = 6             # re-solves at most (clearance and the limits between the knots)
ROW_SPREAD = 1             # rows also this many intervals either side of a violation
ROW_GRID = 4               # ... at this many points of each


@dataclass(frozen=True)
class Pair:
    """Capsule ``i`` against obstacle ``j`` (``kind`` "obstacle") or capsule ``j`` ("self")."""

    kind: str
    i: int
    j: int
    a: str            # link name
    b: str            # obstacle or link name

    @property
    def label(self) -> str:
        return f"{self.a} – {self.b}"


class ClearRow(NamedTuple):
    """Rows of pair ``pair``: at every point (``interval`` −1) or at local time ``s`` of
    ``interval`` (between the points)."""

    pair: int
    interval: int
    s: float


class PlanCollision:
    """The pairs of one problem and their rows (built once per OCP)."""

    def __init__(self, col: "Collision", ocp: "OCP"):
        from ..collision import distance as dist

        self.col = col
        self.dist = dist
        cm = col.links
        self.cm = cm
        self.margin = float(col.margin)
        self.caps = cm.capsules
        self._maps: dict = {}                 # n -> caps.map(n) (capsule_ends)
        self.radii = np.asarray(cm.radii, float)
        names = [cm.links[o].name for o in cm.owner]
        fixed_links = cm.fixed_links
        pairs = []
        self.fixed_pairs: list[dict] = []
        for i in range(len(cm.owner)):
            for j, sh in enumerate(col.obstacles):
                if names[i] in fixed_links:
                    rec = {"a": names[i], "b": sh.name,
                           "why": "the link is fixed to the base: the same distance at every q"}
                    if rec not in self.fixed_pairs:
                        self.fixed_pairs.append(rec)
                    continue
                pairs.append(Pair("obstacle", i, j, names[i], sh.name))
        selfp = {tuple(sorted(p)) for p in cm.self_pairs}
        for i in range(len(cm.owner)):
            for j in range(i + 1, len(cm.owner)):
                la, lb = cm.owner[i], cm.owner[j]
                if tuple(sorted((la, lb))) in selfp:
                    pairs.append(Pair("self", i, j, names[i], names[j]))
        self.pairs = pairs
        self.notes: list[str] = []
        if self.fixed_pairs:
            by: dict[str, list[str]] = {}
            for rec in self.fixed_pairs:
                by.setdefault(rec["a"], []).append(rec["b"])
            for a, bs in by.items():
                self.notes.append(f"{a} is fixed to the base: its distance to "
                                  f"{', '.join(bs)} is the same at every q, so the plan leaves "
                                  "those pairs out")
        self.skip: set[int] = set()           # pairs left out of the plan (overlap at a fixed q)
        self.dropped: list[dict] = []         # ... as {"a", "b", "why"} (Collision.dropped_pairs)
        # the distance the plan keeps for each pair: margin + CUSHION, or less where a fixed
        # point has the pair closer than that already
        self.planned = np.full(len(pairs), self.margin + CUSHION)
        self._check_fixed(ocp)
        self.active = self._prune(ocp)
        col.dropped_pairs = list(self.dropped)
        col.fixed_pairs = list(self.fixed_pairs)

    # -- values ----------------------------------------------------------------------------
    def capsule_ends(self, Q: np.ndarray):
        """(A, B) each (3, k, n) for the samples Q (nq, n) (the capsule Function mapped over
        n columns, the map kept per n: the seed's free-space checks call this often)."""
        Q = np.asarray(Q, float).reshape(self.caps.size1_in(0), -1)
        n = Q.shape[1]
        f = self._maps.get(n)
        if f is None:
            f = self._maps[n] = self.caps.map(n)
        A, B = f(Q)
        k = self.radii.size
        A = np.asarray(A, float).reshape(3, n, k).transpose(0, 2, 1)
        B = np.asarray(B, float).reshape(3, n, k).transpose(0, 2, 1)
        return A, B

    def values(self, Q: np.ndarray, which=None) -> np.ndarray:
        """(len(which), n) signed distances of the plan's geometry for the samples Q."""
        which = range(len(self.pairs)) if which is None else which
        A, B = self.capsule_ends(Q)
        r = self.radii
        out = []
        for p in (self.pairs[w] for w in which):
            if p.kind == "obstacle":
                out.append(self.dist.distance(A[:, p.i], B[:, p.i], r[p.i],
                                              self.col.obstacles[p.j]))
            else:
                out.append(self.dist.capsule_distance(A[:, p.i], B[:, p.i], r[p.i],
                                                      A[:, p.j], B[:, p.j], r[p.j]))
        return np.asarray(out, float).reshape(len(out), -1)

    # -- rows ------------------------------------------------------------------------------
    def row_function(self, which: list[int]) -> tuple[ca.Function, np.ndarray, list[str]]:
        """q -> g (rows of the pairs ``which``), their lower bounds and row names."""
        q = ca.SX.sym("q", self.caps.size1_in(0))
        A, B = self.caps(q)
        rows, lbs, names = [], [], []
        for w in which:
            p = self.pairs[w]
            if p.kind == "obstacle":
                g, lb = self.dist.clearance_rows(A[:, p.i], B[:, p.i], self.radii[p.i],
                                                 self.col.obstacles[p.j], self.planned[w])
            else:
                g, lb = self.dist.capsule_rows(A[:, p.i], B[:, p.i], self.radii[p.i],
                                               A[:, p.j], B[:, p.j], self.radii[p.j],
                                               self.planned[w])
            g = ca.vec(g)
            rows.append(g)
            lbs.append(np.asarray(lb, float).reshape(-1))
            names += [f"clearance {p.label}"] * int(g.shape[0])
        g = ca.vertcat(*rows) if rows else ca.SX(0, 1)
        f = ca.Function("clearance", [q], [ca.cse(g)], ["q"], ["g"])
        return f, (np.concatenate(lbs) if lbs else np.zeros(0)), names

    # -- which pairs -----------------------------------------------------------------------
    def _check_fixed(self, ocp: "OCP"):
        from ..collision.verify import end_q

        self._fixed = []
        for where in ("start", "goal"):
            q = end_q(ocp.task, where, ocp.nq)
            self._fixed.append(q)
            if q is None:
                continue
            d = self.values(q.reshape(-1, 1))[:, 0]
            self.planned = np.minimum(self.planned, np.maximum(d, self.margin))
            true = None
            for w, p in enumerate(self.pairs):
                if d[w] >= self.margin - CLEAR_TOL or w in self.skip:
                    continue
                if p.kind == "obstacle":
                    # a capsule fitted to a mesh is looser than the mesh: where the true
                    # geometry is clear, the plan keeps this pair's capsules no closer than
                    # they are here, and the exact check holds the margin
                    true = self._exact_at(ocp, q) if true is None else true
                    dt = true.get((p.a, p.b))
                    if dt is not None and dt >= self.margin:
                        self._keep_as_close(w, d[w], (
                            f"{p.a} – {p.b}: the link's capsule is {d[w]:.3g} m from it at "
                            f"the {where}, its true geometry {dt:.3g} m: the plan keeps the "
                            f"capsule {d[w]:.3g} m clear, the exact check the margin"))
                        continue
                    what = (f"its capsule {d[w]:.4g} m" if dt is None else
                            f"its true geometry {dt:.4g} m (its capsule {d[w]:.4g} m)")
                    raise ConfigError(
                        f"at the {where}, link {p.a} is too close to {p.b}: {what}, where "
                        f"model.collision.min_distance = {self.margin:g} m: move the {where}, "
                        f"or lower min_distance or the link's capsule "
                        f"(model.collision.links.{p.a})", _FIXED_KEY.get(where, "task"))
                # a self pair: kept no closer than here where the true geometry is clear
                true = self._exact_at(ocp, q) if true is None else true
                dt = true.get(frozenset((p.a, p.b)))
                reach = self.radii[p.i] + self.radii[p.j]
                if dt is not None and dt >= self.margin and d[w] - CLEAR_TOL > -0.5 * reach:
                    self._keep_as_close(w, d[w], (
                        f"links {p.a} and {p.b}: their capsules are {d[w]:.3g} m apart at "
                        f"the {where}, their true geometry {dt:.3g} m: the plan keeps the "
                        f"capsules {d[w]:.3g} m apart, the exact check the margin"))
                    continue
                self.skip.add(w)
                if dt is None:
                    why = (f"their capsules are {d[w]:.3g} m apart at the {where} (below "
                           f"{self.margin:g} m)")
                elif dt < self.margin:
                    why = (f"their true geometry is {dt:.3g} m apart at the {where} (below "
                           f"min_distance {self.margin:g} m; capsules {d[w]:.3g} m)")
                else:
                    why = (f"their capsules overlap by {-d[w]:.3g} m at the {where} (axes "
                           f"within half their radii), though their true geometry is "
                           f"{dt:.3g} m apart")
                if not any(r["a"] == p.a and r["b"] == p.b for r in self.dropped):
                    self.dropped.append({"a": p.a, "b": p.b, "why": why})
                    self.notes.append(f"links {p.a} and {p.b}: {why}, so the plan does not "
                                      "keep them apart; the exact check measures them")

    def _keep_as_close(self, w: int, d: float, note: str) -> None:
        """Pair w is d (m) apart at a fixed q where its true geometry is clear: the plan keeps
        it no closer, planned[w] = min(planned[w], d - CLEAR_TOL); the note is added the
        first time this lowers it."""
        if self.planned[w] > d - CLEAR_TOL:
            self.notes.append(note)
        self.planned[w] = min(self.planned[w], d - CLEAR_TOL)

    def _exact_at(self, ocp: "OCP", q: np.ndarray) -> dict:
        """{(link, obstacle) or frozenset({link, link}): true distance} at the configuration
        q (coal, .exact), empty without an exact scene."""
        from ..collision.verify import exact_scene

        sc = exact_scene(self.col, ocp.model)
        if sc is None:
            return {}
        c = sc.clearance(np.zeros(1), q.reshape(-1, 1), self.margin)
        return {((pc.a, pc.b) if pc.kind == "obstacle" else frozenset((pc.a, pc.b))):
                float(pc.d_min) for pc in c.pairs if pc.kind in ("obstacle", "self")}

    def _prune(self, ocp: "OCP") -> list[int]:
        """The pairs that get rows at every point (see the module docstring)."""
        if not self.pairs:
            return []
        ends = [e for e in self._fixed if e is not None]
        if len(ends) == 2:
            s = np.linspace(0.0, 1.0, GUESS_SAMPLES)
            Q = ends[0][:, None] + (ends[1] - ends[0])[:, None] * s[None, :]
        elif ends:
            Q = ends[0][:, None]
        else:                       # nothing fixed: every pair (the exchange has no guess)
            return [w for w in range(len(self.pairs)) if w not in self.skip]
        d = self.values(Q).min(axis=1)
        return [w for w in range(len(self.pairs))
                if w not in self.skip and d[w] < self.margin + NEAR]

    def describe(self) -> str:
        return (f"{len(self.pairs)} pairs ({sum(p.kind == 'self' for p in self.pairs)} self), "
                f"{len(self.active)} with rows at every point")


_FIXED_KEY = {"start": "task.start.q", "goal": "task.goal.q"}


def collision_blocks(nlp: "TranscribedNLP", sym, fixed: dict, rows: list[ClearRow]):
    """The clearance blocks of one NLP: the active pairs at every free point, plus ``rows``.

    Each is a :class:`~.layout.LocalRows` block: a sample's rows read q at one point, or
    (between the points) q and q̇ at the points of one interval (and T when it is free),
    so their derivatives are built for one sample and placed
    (:func:`.derivatives.local_derivatives`)."""
    from .layout import Block, LocalRows

    pc = getattr(nlp.ocp, "plan_collision", None)
    if pc is None or not pc.pairs:
        return []
    everywhere = list(pc.active) + sorted({r.pair for r in rows if r.interval < 0}
                                          - set(pc.active))
    out = []
    P, nq, m, nv = nlp.P, nlp.nq, nlp.m, nlp.layout.nv
    q0 = nlp.layout.rows["q"].start
    dq0 = nlp.layout.rows["dq"].start
    free = [j for j in range(P) if j not in fixed]
    if everywhere and free:
        f, lb, names = pc.row_function(everywhere)
        cols = np.array([[j * nv + q0 + i for i in range(nq)] for j in free], dtype=np.int64).T
        local = LocalRows(f, cols, np.zeros((0, len(free))))
        G = local.expr(nlp.w)
        out.append(Block("clearance", G, np.repeat(lb[:, None], len(free), axis=1),
                         np.full(G.shape, np.inf), names, np.array(free), "path", local=local))
    between = [r for r in rows if r.interval >= 0]
    if between:
        from .dense_bounds import interpolant_coefficients

        free_T = nlp.layout.free_T
        ds = np.diff(nlp.mesh)
        xmap = _between_map(nq, m, free_T)
        by_pair: dict[int, list[ClearRow]] = {}
        for r in between:
            by_pair.setdefault(r.pair, []).append(r)
        for w, rs in by_pair.items():
            f, lb, names = pc.row_function([w])
            cols, params = [], []
            for r in rs:
                a, b = (np.asarray(c, float).reshape(-1) for c in
                        interpolant_coefficients(nlp.scheme, r.s)[:2])
                pts = range(r.interval * m, r.interval * m + m + 1)
                c = [j * nv + q0 + i for j in pts for i in range(nq)]
                c += [j * nv + dq0 + i for j in pts for i in range(nq)]
                if free_T:
                    c.append(nlp.w.shape[0] - 1)
                cols.append(c)
                b = b if b.size else np.zeros(m + 1)
                params.append(np.concatenate([a, b, [ds[r.interval]],
                                              [] if free_T else [nlp.ocp.T_guess]]))
            local = LocalRows(f, np.array(cols, dtype=np.int64).T, np.array(params).T, xmap)
            G = local.expr(nlp.w)
            out.append(Block(f"clearance_between_{w}", G, np.repeat(lb[:, None], len(rs), axis=1),
                             np.full(G.shape, np.inf),
                             [n + " between knots" for n in names],
                             np.array([r.interval for r in rs]), "path", per_interval=True,
                             local=local))
    return out


def _between_map(nq: int, m: int, free_T: bool) -> ca.Function:
    """(z, p) -> q at local time s of an interval: z = [vec(q at its m + 1 points);
    vec(q̇ there); (T)], p = [a; b; Δs; (T)] with q(s) = Q a + h Q̇ b, h = T Δs (the
    scheme's interpolant, :func:`.dense_bounds.interpolant_coefficients`)."""
    n = nq * (m + 1)
    z = ca.SX.sym("z", 2 * n + int(free_T))
    p = ca.SX.sym("p", 2 * (m + 1) + 1 + int(not free_T))
    Q = ca.reshape(z[:n], nq, m + 1)
    DQ = ca.reshape(z[n:2 * n], nq, m + 1)
    a, b, dsv = p[:m + 1], p[m + 1:2 * (m + 1)], p[2 * (m + 1)]
    T = z[2 * n] if free_T else p[2 * (m + 1) + 1]
    q = ca.mtimes(Q, a) + T * dsv * ca.mtimes(DQ, b)
    return ca.Function("between_q", [z, p], [q], ["z", "p"], ["q"])


# -- the dense check and the passes ------------------------------------------------------------
def dense_clearance(plan: "Plan", pc: PlanCollision, samples: int = DENSE_SAMPLES):
    """(t, d) with d (npairs, n): the plan geometry's distances on the dense samples, and the
    matching (interval, s) of each sample."""
    tk = np.asarray(plan.mesh, float)
    N = tk.size - 1
    s = (np.arange(samples) + 0.5) / samples
    t = (tk[:-1, None] + (tk[1:] - tk[:-1])[:, None] * s[None, :]).reshape(-1)
    t = np.concatenate([tk, t])
    where = np.concatenate([np.column_stack([np.minimum(np.arange(N + 1), N - 1),
                                             np.where(np.arange(N + 1) == N, 1.0, 0.0)]),
                            np.column_stack([np.repeat(np.arange(N), samples),
                                             np.tile(s, N)])])
    order = np.argsort(t, kind="stable")
    t, where = t[order], where[order]
    q = np.asarray(plan.trajectory.dense(t)["q"], float)
    return t, pc.values(q), where


def _violations(pc: PlanCollision, d: np.ndarray, where: np.ndarray, rows_have: set,
                between: bool = True):
    """New rows for the samples below the planned distance. ``between`` False (a scheme
    whose interpolant is not linear in the point values): a pair only gets its rows at
    every point."""
    bad = d < pc.planned[:, None] - CLEAR_TOL
    new = []
    for w in np.flatnonzero(bad.any(axis=1)):
        if w in pc.skip:
            continue
        if w not in pc.active and ClearRow(int(w), -1, 0.0) not in rows_have:
            new.append(ClearRow(int(w), -1, 0.0))
            continue
        if not between:
            continue
        ks = np.flatnonzero(bad[w])
        # the worst sample of each interval that has one, and its neighbours' midpoints
        worst: dict[int, tuple[float, float]] = {}
        for k in ks:
            iv, s = int(where[k, 0]), float(where[k, 1])
            if s in (0.0, 1.0):
                continue              # a point's own row (held already, to the solver's tol)
            if iv not in worst or d[w, k] < worst[iv][0]:
                worst[iv] = (d[w, k], s)
        n_iv = int(where[:, 0].max()) + 1
        for iv, (_, s) in worst.items():
            # the worst sample, and (the minimum moves when it is cut off) ROW_GRID points
            # over its interval and ROW_SPREAD intervals either side, as .dense_bounds does
            cand = [ClearRow(int(w), iv, round(s, 6))]
            for k in range(max(0, iv - ROW_SPREAD), min(n_iv, iv + ROW_SPREAD + 1)):
                cand += [ClearRow(int(w), k, (g + 0.5) / ROW_GRID) for g in range(ROW_GRID)]
            for r in cand:
                if r not in rows_have:
                    new.append(r)
    return list(dict.fromkeys(new))


def _below(pc: PlanCollision, d: np.ndarray, level: np.ndarray) -> np.ndarray:
    """(npairs, n) samples below ``level`` (per pair), the pairs the plan leaves out not."""
    bad = d < level[:, None]
    bad[list(pc.skip)] = False
    return bad


def hold_clearance(result: "Plan", resolve, ocp: "OCP", scheme=None,
                   max_passes: int = MAX_PASSES, bound_passes: int = 0):
    """Re-solve until the plan's geometry keeps its margin on the dense samples for every
    pair and (``bound_passes`` > 0, a scheme with rows between the knots) its interpolant
    the limits between the knots (:mod:`.dense_bounds`): one exchange for both, each pass
    adding the rows either needs. ``resolve(mesh_fraction, rows, warm)`` builds and solves
    one pass (``rows``: ClearRow and DenseRow).

    A pass runs when a sample comes within ``CUSHION / 2`` of the margin (or a pair left out
    by the first-pass bound comes too close), or a limit is exceeded by more than
    :data:`~.dense_bounds.BOUND_TOL` (after a pass: :data:`~.dense_bounds.REPASS_TOL`); it
    then adds rows for every sample below the planned distance and every excess above
    :data:`~.dense_bounds.CUT_TOL`.

    Records ``clearance_passes``, ``clearance_rows``, the smallest distance
    (``plan_clearance``) and the bound passes' record
    (:func:`~.dense_bounds.record_bounds`); what is still too close is named in
    ``violations``. A pass that fails from the previous plan is solved once more from the
    problem's own guess (``resolve(..., warm=None)``) before giving up. Returns (plan, its
    clearance rows)."""
    from .dense_bounds import (BOUND_TOL, REPASS_TOL, bound_violations_of, new_bound_rows,
                               record_bounds, supports_rows)

    pc = getattr(ocp, "plan_collision", None)
    if pc is None or not pc.pairs:
        return result, []
    by_rows = scheme is None or supports_rows(scheme)
    with_bounds = bool(bound_passes) and scheme is not None and by_rows
    crow: list[ClearRow] = []
    brow: list = []
    passes = 0
    build_s, solve_s = result.build_s, result.solve_s
    first = int(result.iterations)
    iters: list[int] = []
    note = None
    cold_tried = False
    trigger = pc.margin + CUSHION / 2 - CLEAR_TOL
    while True:
        t, d, where = dense_clearance(result, pc)
        cnew = _violations(pc, d, where, set(crow), between=by_rows)
        fresh = any(r.interval < 0 for r in cnew)
        ctrig = bool(cnew) and (fresh or _below(pc, d, np.minimum(pc.planned, trigger)).any())
        bnew = []
        if with_bounds:
            # a first pass for an excess beyond BOUND_TOL, another while one is beyond
            # REPASS_TOL (as hold_bounds does)
            viol = bound_violations_of(result, ocp, BOUND_TOL if passes == 0 else REPASS_TOL)
            bnew = new_bound_rows(viol, scheme, result, brow) if viol else []
        if not (ctrig or bnew) or passes >= max(max_passes, bound_passes if with_bounds else 0):
            break
        crow, brow = crow + cnew, brow + bnew
        tk = result.mesh
        nxt = resolve((tk - tk[0]) / (tk[-1] - tk[0]), crow + brow, result)
        passes += 1
        build_s += nxt.build_s
        solve_s += nxt.solve_s
        iters.append(int(nxt.iterations))
        if not nxt.success and not cold_tried:
            # warm from a plan deep inside a pair the pass adds, the solver may find the
            # rows infeasible from there: the same pass once more from the start's guess
            cold_tried = True
            cold = resolve((tk - tk[0]) / (tk[-1] - tk[0]), crow + brow, None)
            build_s += cold.build_s
            solve_s += cold.solve_s
            iters.append(int(cold.iterations))
            if cold.success:
                nxt = cold
        if not nxt.success:
            note = f"a clearance pass failed ({nxt.status}); the plan is the one before it"
            break
        result = nxt
    result.build_s, result.solve_s = build_s, solve_s
    result.iterations = first + int(sum(iters))
    dk = d.copy()
    dk[list(pc.skip)] = np.inf               # pairs the plan does not keep apart (see there)
    k = np.unravel_index(np.argmin(dk), dk.shape) if np.isfinite(dk).any() else None
    result.stats["clearance_passes"] = passes
    result.stats["clearance_pass_iterations"] = list(iters)
    result.stats["clearance_rows"] = len(crow)
    result.stats["clearance_pairs"] = len(pc.pairs)
    result.stats["clearance_active"] = len(pc.active)
    if k is not None:
        p = pc.pairs[k[0]]
        result.stats["plan_clearance"] = {"pair": p.label, "distance": float(d[k]),
                                          "t": float(t[k[1]])}
    bad = _below(pc, d, np.minimum(pc.planned, pc.margin) - CLEAR_TOL)
    if bad.any():
        w = int(np.flatnonzero(bad.any(axis=1))[np.argmin(d[bad.any(axis=1)].min(axis=1))])
        kk = int(np.argmin(d[w]))
        result.violations = list(result.violations) + [
            f"clearance not held after {passes} passes: {pc.pairs[w].label} is "
            f"{d[w, kk]:.4g} m at t = {t[kk]:.4g} s (margin {pc.margin:g} m)"]
    if with_bounds:
        record_bounds(result, ocp, passes, brow, first, iters, None)
    if note:
        result.violations = list(result.violations) + [note]
    return result, crow


__all__ = ["CUSHION", "ClearRow", "MAX_PASSES", "Pair", "PlanCollision", "collision_blocks",
           "dense_clearance", "hold_clearance"]
