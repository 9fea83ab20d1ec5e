"""The exact check: coal distances between the links' true geometry and the obstacles, and
between link pairs, on every sample of a motion.

URDF models go through pinocchio: a ``pin.GeometryModel`` on the (reduced) model with one
``GeometryObject`` per exact link shape (:attr:`LinkGeometry.exact
<workbench.collision.geometry.LinkGeometry>`: URDF primitives as given, loaded meshes, or the
capsule used when nothing better exists), the obstacles on the universe (given in the model's
base frame, placed through the base link's placement), one collision pair per link shape and
obstacle and per shape pair of every self pair; ``pin.computeDistances`` per sample. Builtin
planar models use coal directly, the capsules placed from ``model.link_points`` (z = 0).

Distances are signed: coal gives the penetration depth (negative) for convex shapes in
contact; for a mesh (a BVH, for which coal's distance stops at 0) a pair at distance <= 0 is
asked again with ``coal.collide`` and reports minus the penetration depth of its deepest
contact.

Cost: a branch and bound over the samples (:meth:`ExactScene.clearance`). Every shape pair
on every sample gets a lower bound first, in numpy: the distance of enclosing capsules
(:func:`segment_distances`; exact for capsules and spheres, a half-space in closed form; the
capsules' ends by one CasADi map of the chain's kinematics). Each measured sample m then bounds
every other: ``d_k >= d_m - sum_j |q_kj - q_mj| W_j`` (:meth:`ExactScene._pair_weights`: how
far any point of the pair can move, from the joints' lever arms), and a mesh's convex hull
(GJK, ~10x cheaper than the mesh's BVH) bounds its distance from below. Per pair, rounds
measure the sample of lowest bound with coal and a spread of the others until every sample
left is proved no closer than the smallest distance found (within a tolerance beyond the
margin, :data:`REL_TOL` / :data:`ABS_TOL`; the closest :data:`POLISH` pairs exactly). Nothing
skipped is unproved: a pair's reported minimum never exceeds coal's on any sample. A tracked
run takes its reference's bounds as a prior. At most :data:`MAX_QUERIES` queries per call;
past it the pairs left report their lower bound (conservative) and ``Clearance.complete`` is
False.

Measured (Panda shelf and UR5 table edge runs with their meshes, 1,300-4,000 samples a
trajectory): the plan's check plus the verdict plus the report's plot 204,682 coal queries ->
6,540 (+ 14,546 on hulls) and 140,751 -> 8,827 (+ 46,451); see ``tests/collision/
test_verify_scaling.py`` for the brute-force comparison.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .geometry import (CollisionModel, _box_corners, _capsule_on_axis, enclosing_capsule,
                       pin_configuration)
from .shapes import Shape, frame_from_axis

#: samples x shape pairs one clearance() may evaluate before it decimates the samples
#: (about 2 s of coal queries); a limits.py row ``collision.queries`` is asked for
MAX_QUERIES = 2_000_000

#: a sample whose lower bound is within this (m) of a pair's smallest distance found is not
#: asked of coal: the reported minimum is coal's, at most this above the true one
BOUND_TOL = 1e-9
#: beyond the margin a pair's minimum is settled once every sample left is provably above
#: ``best - REL_TOL (best - margin)`` (within the margin: :data:`BOUND_TOL`); the minimum
#: reported is then the smallest bound of a skipped sample when that is lower (conservative)
REL_TOL = 0.01
#: m: and never finer than this beyond the margin (at most half the pair's distance from the
#: margin: the verdict, above or below it, never changes)
ABS_TOL = 1e-4
#: the pairs that come closest (their minimum, with the tolerances above, lowest) then settled to
#: coal's own minimum (BOUND_TOL): the headline and the table's top rows are coal's numbers
POLISH = 3
#: samples per shape pair measured in a round: this many spread over the samples left, then
#: twice as many each round (the gaps between measured samples halve)
ROUND_PICKS = 16
#: m: a convex hull's GJK distance less this is a lower bound of its mesh's distance (the
#: hull holds the mesh; GJK stops within its tolerance, 1e-6 relative, above the distance)
HULL_TOL = 1e-6
#: samples of a pair's distance in :meth:`Clearance.series` (evenly spread, plus its minimum)
SERIES_POINTS = 400

__all__ = ["ExactScene", "Clearance", "PairClearance", "MAX_QUERIES", "REL_TOL", "ABS_TOL",
           "coal_shape"]


def coal_shape(shape: Shape):
    """(coal geometry, rotation, translation) of an obstacle, in the base frame."""
    import coal
    k = shape.kind
    if k == "sphere":
        return coal.Sphere(shape.radius), np.eye(3), shape.center
    if k == "box":
        return coal.Box(*(2 * shape.half)), shape.R, shape.center
    if k == "cylinder":
        return coal.Cylinder(shape.radius, shape.length), shape.R, shape.center
    if k == "capsule":
        L = float(np.linalg.norm(shape.b - shape.a))
        mid = 0.5 * (shape.a + shape.b)
        if L <= 1e-12:
            return coal.Sphere(shape.radius), np.eye(3), mid
        return coal.Capsule(shape.radius, L), frame_from_axis(shape.b - shape.a), mid
    if k == "halfspace":
        return coal.Halfspace(shape.normal, shape.offset), np.eye(3), np.zeros(3)
    raise ValueError(f"unknown shape kind {k!r}")


@dataclass
class PairClearance:
    """The closest approach of one pair over the samples.

    ``a``: a link; ``b``: an obstacle or a link (``kind`` "obstacle" | "self"). ``d_min``:
    the smallest signed distance (m), a lower bound: ``found``, coal's smallest distance
    (at time ``t_at``, sample ``k_at``), or, when lower, the smallest bound of a sample the
    search proved and skipped (``exact`` False then, at most :data:`REL_TOL` x (found -
    margin) below); ``witness``: the nearest points (on a, on b) at ``k_at``, base frame.
    """

    a: str
    b: str
    kind: str
    d_min: float
    t_at: float
    k_at: int
    witness: tuple = (None, None)
    exact: bool = True
    found: float = math.nan


@dataclass
class Clearance:
    """Distances of every pair over the samples.

    ``pairs``: :class:`PairClearance` per pair (the scene's order); ``t`` (n,); ``D`` (pairs,
    n): the coal distances where they were evaluated (nan elsewhere: a sample whose lower
    bound could not beat the pair's minimum; :meth:`series` fills its pairs); ``complete``:
    False when the query budget ran out (those pairs report a lower bound); ``queries``:
    coal queries on the true geometry; ``hull_queries``: on meshes' convex hulls (bounds);
    ``margin``: the margin asked for.
    """

    pairs: list
    t: np.ndarray
    D: np.ndarray
    complete: bool = True
    queries: int = 0
    margin: float = 0.0
    notes: list = field(default_factory=list)
    hull_queries: int = 0

    @property
    def minimum(self) -> PairClearance | None:
        if not self.pairs:
            return None
        return min(self.pairs, key=lambda p: p.d_min)

    def ok(self, margin: float | None = None) -> bool:
        """Every pair keeps at least ``margin`` (default: the one asked for)."""
        m = self.margin if margin is None else float(margin)
        return all(p.d_min >= m for p in self.pairs)

    def series(self, n: int = 3, points: int = SERIES_POINTS, pairs=None) -> dict:
        """``{(a, b): (t_s, d_s)}`` for the ``n`` pairs that come closest (or the pairs
        named in ``pairs``, (a, b) each): coal's distance on ``points`` samples spread
        evenly over t and the pair's closest sample (``points`` <= 0: every sample),
        measured once (what the search measured already is reused)."""
        if pairs is not None:
            at = {(p.a, p.b): k for k, p in enumerate(self.pairs)}
            order = [at[tuple(p)] for p in pairs if tuple(p) in at]
        else:
            order = sorted(range(len(self.pairs)), key=lambda k: self.pairs[k].d_min)[:n]
        fill = getattr(self, "_fill", None)
        m = self.t.size
        out = {}
        for k in order:
            p = self.pairs[k]
            if points <= 0 or points >= m:
                idx = np.arange(m)
            else:
                idx = np.unique(np.r_[np.linspace(0, m - 1, points).round().astype(int),
                                      p.k_at])
            if fill is not None and np.any(np.isnan(self.D[k, idx])):
                self.D[k, idx] = fill(k, idx)
            out[(p.a, p.b)] = (self.t[idx], self.D[k, idx].copy())
        return out

    def summary(self) -> str:
        if not self.pairs:
            return "no collision pairs"
        m = self.minimum
        head = (f"min clearance {m.d_min * 1e3:.1f} mm ({m.a} - {m.b}, t = {m.t_at:.3f} s) "
                f"over {len(self.pairs)} pairs x {self.t.size} samples: "
                f"{'ok' if self.ok() else 'VIOLATED'} (margin {self.margin * 1e3:g} mm)")
        lines = [head]
        for p in sorted(self.pairs, key=lambda p: p.d_min)[:5]:
            lines.append(f"  {p.a} - {p.b} ({p.kind}): {p.d_min * 1e3:.1f} mm at t = "
                         f"{p.t_at:.3f} s")
        if not self.complete:
            lines.append(f"  incomplete: the query budget ({MAX_QUERIES}) ran out; some pairs "
                         "report a lower bound")
        lines.extend(f"  note: {n}" for n in self.notes)
        return "\n".join(lines)


class ExactScene:
    """The links of ``collision_model`` (of ``model``) against ``obstacles`` (base frame)
    and each other (its self pairs)."""

    def __init__(self, collision_model: CollisionModel, obstacles: Sequence[Shape], model):
        self.cm = collision_model
        self.model = model
        self.obstacles = list(obstacles)
        self.obstacle_names = [s.name or f"obstacle {k + 1}" for k, s in enumerate(self.obstacles)]
        cm = collision_model
        # groups: the reported pairs; each a list of (piece i, piece j) shape pairs
        self.pieces = [(li, pc) for li, lk in enumerate(cm.links) for pc in lk.exact]
        by_link = {}
        for gi, (li, _) in enumerate(self.pieces):
            by_link.setdefault(li, []).append(gi)
        n_p = len(self.pieces)
        self.groups = []          # (a, b, kind, [(gi, gj)]), gj >= n_p: obstacle gj - n_p
        for li, lk in enumerate(cm.links):
            for oi, name in enumerate(self.obstacle_names):
                self.groups.append((lk.name, name, "obstacle",
                                    [(g, n_p + oi) for g in by_link.get(li, [])]))
        for i, j in cm.self_pairs:
            self.groups.append((cm.links[i].name, cm.links[j].name, "self",
                                [(gi, gj) for gi in by_link.get(i, []) for gj in by_link.get(j, [])]))
        self.shape_pairs = [sp for g in self.groups for sp in g[3]]
        self._group_of = np.concatenate([np.full(len(g[3]), k, int)
                                         for k, g in enumerate(self.groups)]) \
            if self.shape_pairs else np.zeros(0, int)
        self._obs = [coal_shape(s) for s in self.obstacles]
        self._is_mesh = [pc.kind == "mesh" for _, pc in self.pieces] + [False] * len(self._obs)
        if cm.kind == "urdf":
            self._build_pinocchio()

    # -- pinocchio ---------------------------------------------------------------------
    def _build_pinocchio(self):
        import pinocchio as pin
        pm, base_M = self.cm.pinocchio()
        gm = pin.GeometryModel()
        for gi, (li, pc) in enumerate(self.pieces):
            lk = self.cm.links[li]
            M = pin.SE3(pc.R, pc.p)
            if lk.body < 0:
                M = base_M * M
            gm.addGeometryObject(pin.GeometryObject(f"{lk.name}#{gi}", lk.body + 1, M,
                                                    pc.geometry()))
        for oi, (g, R, p) in enumerate(self._obs):
            gm.addGeometryObject(pin.GeometryObject(f"obstacle#{oi}", 0, base_M * pin.SE3(R, p),
                                                    g))
        for gi, gj in self.shape_pairs:
            gm.addCollisionPair(pin.CollisionPair(gi, gj))
        self.pm, self.base_M, self.gm = pm, base_M, gm
        self.pdata, self.gdata = pm.createData(), gm.createData()
        self._bMo = base_M.inverse()

    def _placements_pin(self, qpin):
        import pinocchio as pin
        pin.forwardKinematics(self.pm, self.pdata, qpin)
        pin.updateGeometryPlacements(self.pm, self.pdata, self.gm, self.gdata)

    # -- coal directly (planar) --------------------------------------------------------
    def _planar_poses(self, Q):
        """The link capsules' ends A, B (3, k, n) on the samples Q (nq, n), from the capsules
        Function."""
        n = Q.shape[1]
        f = self.cm.capsules.map(n)
        A, B = (np.array(x, float).reshape(3, -1, n, order="F") for x in f(Q))
        return A, B

    # -- bounds ------------------------------------------------------------------------
    def _bound_ends(self, Q):
        """Per sample, the enclosing capsule of every piece (A, B: (n, pieces, 3)) and of
        every obstacle (halfspaces: None), base frame."""
        n = Q.shape[1]
        loc = [_enclosure(pc) for _, pc in self.pieces]
        la = np.array([a for a, _, _ in loc]).reshape(-1, 3)
        lb = np.array([b for _, b, _ in loc]).reshape(-1, 3)
        self._piece_r = np.array([r for _, _, r in loc], float)
        if self.cm.kind == "urdf":
            f = self._ends_function(la, lb)
            if f is not None:                    # the chain's kinematics, every sample at once
                fm = self._ends_map.get(n) or self._ends_map.setdefault(n, f.map(n))
                A, B = (x.full().reshape(3, -1, n, order="F").transpose(2, 1, 0)
                        for x in fm(Q))
                return A, B
            import pinocchio as pin
            Qp = pin_configuration(self.pm, Q)
            nb = self.pm.njoints
            bR, bp = np.asarray(self._bMo.rotation), np.asarray(self._bMo.translation)
            Hm = np.empty((n, nb, 4, 4))
            Hm[:, 0] = np.eye(4)
            Qc = np.ascontiguousarray(Qp.T)
            oMi = self.pdata.oMi
            for s_i in range(n):               # FK per sample; the products below at once
                pin.forwardKinematics(self.pm, self.pdata, Qc[s_i])
                for j in range(1, nb):
                    Hm[s_i, j] = oMi[j].homogeneous
            Rb = np.einsum("ij,nbjk->nbik", bR, Hm[:, :, :3, :3])
            pb = np.einsum("ij,nbj->nbi", bR, Hm[:, :, :3, 3]) + bp
            Rb[:, 0], pb[:, 0] = np.eye(3), 0.0          # base-body pieces: base frame
            body = np.array([self.cm.links[li].body + 1 for li, _ in self.pieces])
            A = np.einsum("nkij,kj->nki", Rb[:, body], la) + pb[:, body]
            B = np.einsum("nkij,kj->nki", Rb[:, body], lb) + pb[:, body]
            return A, B
        Ac, Bc = self._planar_poses(Q)               # (3, k, n): the link segments
        first = [self.cm.owner.index(li) for li, _ in self.pieces]
        return Ac[:, first].transpose(2, 1, 0), Bc[:, first].transpose(2, 1, 0)

    def _ends_function(self, la, lb):
        """CasADi Function q (nq,) -> (A, B) (3, pieces): the ends of every piece's enclosing
        capsule in the base frame, from the chain's kinematics (:func:`~workbench.models.urdf.
        urdf_chain`, the frames the pieces are placed in); None when it cannot be built."""
        f = getattr(self, "_ends_f", False)
        if f is not False:
            return f
        f = None
        try:
            import casadi as ca

            from ..models.chain import _tip_pose
            from ..models.spatial import _stages
            from ..models.urdf import urdf_chain
            chain = urdf_chain(self.pm, base=self.cm.base)
            if chain.n == self.model.nq:
                q = ca.SX.sym("q", chain.n)
                st = _stages(chain, q)
                poses, As, Bs = {}, [], []
                for gi, (li, _) in enumerate(self.pieces):
                    body = self.cm.links[li].body
                    if body not in poses:
                        poses[body] = ((ca.SX.zeros(3, 1), ca.SX.eye(3)) if body < 0 else
                                       _tip_pose(chain, st, body, np.eye(3), np.zeros(3)))
                    p0, R0 = poses[body]
                    As.append(p0 + ca.mtimes(R0, ca.DM(la[gi])))
                    Bs.append(p0 + ca.mtimes(R0, ca.DM(lb[gi])))
                f = ca.Function("piece_ends", [q], [ca.cse(ca.horzcat(*As)),
                                                    ca.cse(ca.horzcat(*Bs))])
        except Exception:  # noqa: BLE001 - pinocchio's placements below instead
            f = None
        self._ends_f, self._ends_map = f, {}
        return f

    def _lower_bounds(self, Q):
        """LB (P, n): a lower bound of each shape pair's distance on each sample (the
        enclosing capsules' distance; exact for capsules and spheres)."""
        A, B = self._bound_ends(Q)
        n_p = len(self.pieces)
        P = len(self.shape_pairs)
        LB = np.empty((P, Q.shape[1]))
        obs = [_enclosure_shape(s) for s in self.obstacles]
        for r, (gi, gj) in enumerate(self.shape_pairs):
            a1, b1, r1 = A[:, gi].T, B[:, gi].T, self._piece_r[gi]
            if gj >= n_p:
                o = obs[gj - n_p]
                if o is None:                            # a half-space
                    hs = self.obstacles[gj - n_p]
                    LB[r] = np.minimum(hs.normal @ a1, hs.normal @ b1) - hs.offset - r1
                    continue
                a2, b2, r2 = (np.repeat(o[0][:, None], a1.shape[1], 1),
                              np.repeat(o[1][:, None], a1.shape[1], 1), o[2])
            else:
                a2, b2, r2 = A[:, gj].T, B[:, gj].T, self._piece_r[gj]
            LB[r] = segment_distances(a1, b1, a2, b2) - r1 - r2
            if gj >= n_p and self.obstacles[gj - n_p].kind == "box":
                # separating axes of the box: a gap g > 0 along one gives d >= g - r1
                bx = self.obstacles[gj - n_p]
                pa, pb = bx.R.T @ (a1 - bx.center[:, None]), bx.R.T @ (b1 - bx.center[:, None])
                h = bx.half[:, None]
                gap = np.maximum(np.minimum(pa, pb) - h, -h - np.maximum(pa, pb)).max(axis=0)
                LB[r] = np.where(gap > 0, np.maximum(LB[r], gap - r1), LB[r])
        return LB

    # -- how far a piece can move between two samples ------------------------------------
    def _piece_weights(self) -> np.ndarray | None:
        """W (pieces, nq): a point of piece g moves at most ``sum_j |q'_j - q_j| W[g, j]``
        (m) between configurations q and q' (model coordinates), whatever the path between.

        Moving one joint at a time from q to q': a revolute joint j turning by Δ moves a
        point x by at most |Δ| times its distance from the axis (the body's own joint: the
        axis is fixed in the body frame, the enclosing capsule's ends' distance from it plus
        its radius), at most |Δ| |x - o_j| (o_j its origin), and |x - o_j| <= the sum of the
        joint placements' translations from j out to the piece's body plus the piece's
        reach from its body's origin (the enclosing capsule's far end plus its radius); a
        prismatic joint moves it by |Δ|, and lengthens the chain beyond it by at most the
        largest |q| its limits allow. None for a planar model (its pieces are their
        capsules: the capsule bound is exact there) or a joint of another kind."""
        if self.cm.kind != "urdf":
            return None
        pm = self.pm
        nq = self.model.nq
        if pm.njoints - 1 != nq:
            return None
        kind = []
        for i in range(1, pm.njoints):
            s = pm.joints[i].shortname()
            if "Prismatic" in s or s.startswith("JointModelP"):
                kind.append("P")
            elif "Revolute" in s or s.startswith("JointModelR"):
                kind.append("R")
            else:
                return None
        reach_p = np.zeros(pm.njoints)            # a prismatic joint's largest |q|
        for i in range(1, pm.njoints):
            if kind[i - 1] == "P":
                jm = pm.joints[i]
                lo = float(pm.lowerPositionLimit[jm.idx_q])
                hi = float(pm.upperPositionLimit[jm.idx_q])
                reach_p[i] = max(abs(lo), abs(hi))
        W = np.zeros((len(self.pieces), nq))
        for gi, (li, pc) in enumerate(self.pieces):
            b = self.cm.links[li].body + 1
            if b <= 0:
                continue                          # on the base: never moves
            a, e, r = _enclosure(pc)
            out = max(np.linalg.norm(a), np.linalg.norm(e)) + r
            j = b
            while j > 0:                          # out = reach from joint j's origin
                W[gi, j - 1] = 1.0 if kind[j - 1] == "P" else out
                if j == b and kind[j - 1] == "R":  # its own joint: the reach from its axis
                    u = _revolute_axis(pm.joints[j])
                    if u is not None:
                        W[gi, j - 1] = max(np.linalg.norm(a - (a @ u) * u),
                                           np.linalg.norm(e - (e @ u) * u)) + r
                out += float(np.linalg.norm(pm.jointPlacements[j].translation)) + reach_p[j]
                j = pm.parents[j]
        return W

    def _pair_weights(self) -> np.ndarray | None:
        """W (shape pairs, nq): a shape pair's distance changes by at most
        ``sum_j |q'_j - q_j| W[r, j]`` between two samples: the joints that move one piece
        and not the other (a joint under both moves them rigidly together)."""
        Wp = self._piece_weights()
        if Wp is None:
            return None
        n_p = len(self.pieces)
        W = np.zeros((len(self.shape_pairs), Wp.shape[1]))
        for r, (gi, gj) in enumerate(self.shape_pairs):
            if gj >= n_p:
                W[r] = Wp[gi]
            else:
                common = (Wp[gi] > 0) & (Wp[gj] > 0)
                W[r] = np.where(common, 0.0, Wp[gi] + Wp[gj])
        return W

    def _hulls(self) -> dict:
        """{piece: coal convex hull} of every mesh piece (a lower bound of its distance)."""
        h = getattr(self, "_hull", None)
        if h is None:
            h = {}
            if self.cm.kind == "urdf":
                for gi, (_, pc) in enumerate(self.pieces):
                    if pc.kind == "mesh":
                        try:
                            pc.mesh.buildConvexHull(False, "Qt")
                            if pc.mesh.convex is not None:
                                h[gi] = pc.mesh.convex
                        except Exception:  # noqa: BLE001 - a mesh qhull cannot take: no hull
                            pass
            self._hull = h
            if h:
                import coal
                self._hull_req = coal.DistanceRequest()
        return h

    # -- the query -----------------------------------------------------------------------
    def clearance(self, t, q, margin: float = 0.0, *, rel_tol: float | None = None,
                  prior: Clearance | None = None) -> Clearance:
        """Signed distances of every pair on the samples ``q`` (nq, n) at times ``t`` (n,).

        A branch and bound over the samples, per shape pair, in rounds. A sample's lower
        bound is the largest of: the enclosing capsules' distance; for each nearest measured
        sample m on either side, ``d_m - sum_j |q_j - q_mj| W_j`` (:meth:`_pair_weights`:
        how far the pair can move between the two); for a mesh, its convex hull's distance
        (GJK, ~10x cheaper than the mesh) less :data:`HULL_TOL`. Each round measures, per
        shape pair, the sample of lowest bound and a spread of the others whose bound is
        below the pair's smallest distance found ``best`` less a tolerance; a sample whose
        bound passes it is skipped, proved clear. The tolerance: :data:`BOUND_TOL` for a
        pair at the margin; away from it the larger of ``rel_tol`` (:data:`REL_TOL`) x
        |best - margin| and :data:`ABS_TOL`, at most half of |best - margin| (so the verdict,
        above or below the margin, is exact; a pair's distance is a bound that close).
        ``rel_tol`` given (0: coal's own minimum of every pair) turns ABS_TOL off.

        ``prior``: a Clearance of this scene on another motion close to this one (the plan
        of a motion retimed along its path, the retimed reference of a tracked run): its
        final lower bound at the sample nearest in time and at the nearest configuration,
        less the motion bound between the two configurations, bounds each sample too.

        ``PairClearance.d_min`` is min(best, the smallest bound of a skipped sample): never
        more clearance than there is, coal's own minimum (``exact``) when no skipped
        bound is below it; the :data:`POLISH` pairs that come closest are then settled to
        BOUND_TOL, so their minimum is coal's. Past :data:`MAX_QUERIES` queries the pairs
        left report their lower bound and the result is marked incomplete.
        """
        t = np.asarray(t, float).reshape(-1)
        Q = np.asarray(q, float).reshape(self.model.nq, -1)
        n = Q.shape[1]
        if t.size != n:
            raise ValueError(f"{t.size} times for {n} samples")
        P = len(self.shape_pairs)
        if P == 0 or n == 0:
            return Clearance([], t, np.zeros((0, n)), margin=float(margin))
        rel = REL_TOL if rel_tol is None else float(rel_tol)
        abs_tol = ABS_TOL if rel_tol is None else 0.0
        margin = float(margin)
        LB = self._lower_bounds(Q)
        W = self._pair_weights()
        if W is not None and not np.all(np.isfinite(W)):
            W = None
        pb = getattr(prior, "_bounds", None)
        if pb is not None and W is not None and pb[2].shape[0] == P:
            tp, Qp_, LBp = pb
            j = np.clip(np.searchsorted(tp, t), 0, tp.size - 1)
            jl = np.clip(j - 1, 0, tp.size - 1)
            j = np.where(np.abs(tp[jl] - t) < np.abs(tp[j] - t), jl, j)
            from scipy.spatial import cKDTree
            jq = cKDTree(Qp_.T).query(Q.T)[1]           # the nearest configuration
            for jj in (j, jq):
                LB = np.maximum(LB, LBp[:, jj] - W @ np.abs(Q - Qp_[:, jj]))
        self._Q = Q
        if self.cm.kind == "urdf":
            self._Qp = pin_configuration(self.pm, Q)
        self._placed = None
        self._T_at = None
        hulls = self._hulls()
        n_p = len(self.pieces)
        has_hull = np.array([(gi in hulls) or (gj < n_p and gj in hulls)
                             for gi, gj in self.shape_pairs])
        D = np.full((P, n), np.nan)             # coal's distances where measured
        K = np.full((P, n), np.nan)             # the best known lower value (hull or exact)
        ms = [np.zeros(0, int) for _ in range(P)]     # samples with K known, sorted
        mx = [np.zeros(0, int) for _ in range(P)]     # samples measured exactly, sorted
        cand = [np.arange(n) for _ in range(P)]       # samples not yet proved nor measured
        rows_of, best, skipped = [], [], []
        for g, (_, _, _, sp) in enumerate(self.groups):
            rows_of.append(np.array([self.shape_pairs.index(x) for x in sp], int))
            best.append(np.inf)
            skipped.append(np.inf)
        budget, queries, hull_queries = MAX_QUERIES, 0, 0
        active = [g for g in range(len(self.groups)) if rows_of[g].size]
        rnd = np.zeros(P, int)                  # rounds a shape pair took part in

        def bound(r, c, thr=np.inf):
            """The lower bound of row r's samples c; one below zero counts for nothing
            (-inf) unless no joint moves the pair: in contact, coal's depth of a mesh (its
            deepest contact) is no signed distance that hulls or the motion bound bound, so
            such samples are measured."""
            lb = _bound(r, c, thr)
            if rigid[r]:                         # nothing moves the pair: the same query
                return lb
            return np.where(lb < 0.0, -np.inf, lb)

        def _bound(r, c, thr=np.inf):
            lb = LB[r, c]
            m = ms[r]
            if m.size and W is not None:
                me = mx[r]
                if np.isfinite(thr):             # those the capsules prove need no more
                    low = np.flatnonzero(lb < thr)
                    if low.size < c.size:
                        lb = lb.copy()
                        lb[low] = _bound(r, c[low])
                        return lb
                pos = np.searchsorted(m, c)
                w = W[r]
                near = [m[np.clip(pos - 1, 0, m.size - 1)], m[np.clip(pos, 0, m.size - 1)]]
                if me.size and me.size < m.size:       # and the nearest measured exactly
                    pe = np.searchsorted(me, c)
                    near += [me[np.clip(pe - 1, 0, me.size - 1)], me[np.clip(pe, 0, me.size - 1)]]
                for k in near:
                    lb = np.maximum(lb, K[r, k] - np.abs(Q[:, c] - Q[:, k]).T @ w)
            elif m.size:
                known = ~np.isnan(K[r, c])
                lb = np.where(known, np.maximum(lb, np.where(known, K[r, c], -np.inf)), lb)
            return lb

        rigid = (np.zeros(P, bool) if W is None else ~np.any(W > 0, axis=1))
        cums = {}

        def spread(r, c, thr, tol):
            """The samples of ``c`` to measure this round: each one's expected proof (the
            nearest known value less ``thr``, in the motion bound's units along the samples)
            reaching to the next, so the round covers ``c`` with few queries; a grid of
            ROUND_PICKS x 2^round samples before anything is known or without a bound. The
            threshold expected: the smallest value known of the row less ``tol`` (a hull's
            value below the best found is where the best is going)."""
            m = ms[r]
            if W is None or not m.size or not np.isfinite(thr):
                s = max(1, c.size // (ROUND_PICKS << min(int(rnd[r]), 20)))
                return c[::s]
            if r not in cums:
                cums[r] = np.r_[0.0, np.cumsum(np.abs(np.diff(Q, axis=1)).T @ W[r])]
            cu = cums[r][c]
            pos = np.clip(np.searchsorted(m, c), 0, m.size - 1)
            near = np.where(np.abs(m[np.clip(pos - 1, 0, m.size - 1)] - c) < np.abs(m[pos] - c),
                            m[np.clip(pos - 1, 0, m.size - 1)], m[pos])
            thr = min(thr, float(np.min(K[r, m])) - tol)
            reach = np.maximum(K[r, near] - thr, 0.0)
            out, i = [], 0
            while i < c.size:
                j = max(i, int(np.searchsorted(cu, cu[i] + reach[i], "right")) - 1)
                out.append(c[j])
                i = max(j + 1, int(np.searchsorted(cu, cu[j] + reach[j], "right")))
            return np.asarray(out, int)

        def search(active, exact_groups=frozenset()) -> bool:
            """Rounds until every sample of the ``active`` groups is measured or proved
            (those in ``exact_groups`` to BOUND_TOL); False when the budget ran out."""
            nonlocal budget, queries, hull_queries
            while active:
                picks = []
                still = []
                for g in active:
                    b = best[g]
                    slack = abs(b - margin) if np.isfinite(b) else 0.0
                    tol = (BOUND_TOL if g in exact_groups else
                           max(BOUND_TOL, min(0.5 * slack, max(abs_tol, rel * slack))))
                    thr = b - tol if np.isfinite(b) else np.inf
                    left = 0
                    for r in rows_of[g]:
                        c = cand[r]
                        if not c.size:
                            continue
                        lb = bound(r, c, thr)
                        keep = lb < thr
                        if not keep.all():
                            skipped[g] = min(skipped[g], float(lb[~keep].min()))
                            c, lb = c[keep], lb[keep]
                            cand[r] = c
                        if not c.size:
                            continue
                        left += c.size
                        low_k = int(c[int(np.argmin(lb))])
                        picks.append((low_k, int(r), g, True))      # coal at once: best sooner
                        pk = spread(r, c, thr, tol)
                        rnd[r] += 1
                        picks.extend((int(k), int(r), g, False) for k in pk if k != low_k)
                    if left:
                        still.append(g)
                active = still
                if not picks:
                    break
                if budget < len(picks):
                    return False
                picks.sort()
                done = {}
                for k, r, g, direct in picks:
                    if has_hull[r] and np.isnan(K[r, k]) and not direct:
                        h = self._query_hull(r, k) - HULL_TOL
                        hull_queries += 1
                        K[r, k] = h
                    else:
                        d = self._query(r, k)
                        queries += 1
                        D[r, k] = K[r, k] = d
                        if d < best[g]:
                            best[g] = d
                        done.setdefault(r, []).append(k)
                    budget -= 1
                for r in {p[1] for p in picks}:
                    ms[r] = np.flatnonzero(~np.isnan(K[r]))
                    mx[r] = np.flatnonzero(~np.isnan(D[r]))
                    if r in done:
                        cand[r] = np.setdiff1d(cand[r], done[r], assume_unique=True)
            return True

        complete = search(active)
        if complete and POLISH:
            # the closest pairs to coal's own minimum (the headline, the table's top rows)
            have = [g for g in range(len(self.groups)) if rows_of[g].size]
            closest = sorted(have, key=lambda g: min(best[g], skipped[g]))[:POLISH]
            top = [g for g in closest if skipped[g] < best[g]]
            for g in top:
                skipped[g] = np.inf
                for r in rows_of[g]:
                    cand[r] = np.flatnonzero(np.isnan(D[r]))
            if top:
                complete = search(list(top), frozenset(top))
        pairs, keep = [], []
        for g, (a, b, kind, sp) in enumerate(self.groups):
            rows = rows_of[g]
            if not rows.size:
                continue
            low = skipped[g]
            for r in rows:                       # pairs left by the budget: their bound
                if cand[r].size:
                    low = min(low, float(bound(r, cand[r]).min()))
            sub = D[rows]
            if np.all(np.isnan(sub)):            # nothing measured (the budget): the bound
                r0, k0 = np.unravel_index(int(np.argmin(LB[rows])), LB[rows].shape)
                r, k, found = rows[r0], int(k0), math.inf
            else:
                r0, k0 = np.unravel_index(int(np.nanargmin(sub)), sub.shape)
                r, k, found = rows[r0], int(k0), float(sub[r0, k0])
            d_min = min(found, low)
            pairs.append(PairClearance(a, b, kind, float(d_min), float(t[k]), int(k),
                                       self._witness(Q[:, k], [self.shape_pairs[r]]),
                                       exact=bool(found <= low + BOUND_TOL), found=found))
            keep.append(rows)
        notes = []
        if not complete:
            notes.append(f"over {MAX_QUERIES} coal queries: some pairs report the lower bound "
                         "of their enclosing capsules (conservative)")
        self._D, self._LB = D, LB
        with np.errstate(invalid="ignore"):
            Dg = np.vstack([np.where(np.all(np.isnan(D[rows]), axis=0), np.nan,
                                     np.nanmin(np.where(np.isnan(D[rows]), np.inf, D[rows]),
                                               axis=0))
                            for rows in keep])
        out = Clearance(pairs, t, Dg, complete=complete, queries=queries,
                        margin=margin, notes=notes, hull_queries=hull_queries)
        out._fill = lambda k, idx=None: self._fill_series(keep[k], idx)
        if W is not None:          # every sample's final lower bound, for a later prior
            fin = np.empty((P, n))
            every = np.arange(n)
            for r in range(P):
                fin[r] = np.where(np.isnan(D[r]), bound(r, every), D[r])
            out._bounds = (t, Q, fin)
        return out

    def _fill_series(self, rows, idx=None) -> np.ndarray:
        """The exact distance of one reported pair on the samples ``idx`` (default: every
        sample), coal where not measured yet: (len(idx),)."""
        n = self._Q.shape[1]
        idx = np.arange(n) if idx is None else np.asarray(idx, int)
        for s_i in idx:
            for r in rows:
                if np.isnan(self._D[r, s_i]):
                    self._D[r, s_i] = self._query(r, s_i)
        return self._D[rows][:, idx].min(axis=0)

    def _query_hull(self, r, s_i) -> float:
        """coal's distance of shape pair ``r`` at sample ``s_i`` with its meshes' convex hulls
        (GJK; at most the meshes' distance, up to GJK's tolerance)."""
        import coal
        gi, gj = self.shape_pairs[r]
        if self._placed != s_i:
            self._placements_pin(self._Qp[:, s_i])
            self._placed = s_i
        if self._T_at != s_i:
            self._T, self._T_at = {}, s_i
        T = self._T
        for g in (gi, gj):
            if g not in T:
                T[g] = _transform(self.gdata.oMg[g])
        h = self._hull
        g1 = h[gi] if gi in h else self.gm.geometryObjects[gi].geometry
        g2 = h[gj] if gj in h else self.gm.geometryObjects[gj].geometry
        return float(coal.distance(g1, T[gi], g2, T[gj], self._hull_req,
                                   coal.DistanceResult()))

    def _query(self, r, s_i) -> float:
        """coal's signed distance of shape pair ``r`` at sample ``s_i``."""
        gi, gj = self.shape_pairs[r]
        if self.cm.kind == "urdf":
            import pinocchio as pin
            if self._placed != s_i:
                self._placements_pin(self._Qp[:, s_i])
                self._placed = s_i
            d = pin.computeDistance(self.gm, self.gdata, int(r)).min_distance
            if d <= 0 and (self._is_mesh[gi] or self._is_mesh[gj]):
                depth = self._pin_collide(r)
                if depth is not None:
                    d = min(d, -max(depth, 1e-12))
            return float(d)
        import coal
        if self._placed != s_i:
            A, B = self._planar_poses(self._Q[:, s_i:s_i + 1])
            self._geo = self._planar_geometry(A[:, :, 0], B[:, :, 0])
            self._placed = s_i
        (g1, T1), (g2, T2) = self._geo[gi], self._geo[gj]
        return float(coal.distance(g1, T1, g2, T2, coal.DistanceRequest(),
                                   coal.DistanceResult()))

    def _planar_geometry(self, A, B):
        """coal (geometry, Transform3s) per piece then per obstacle, at one sample."""
        import coal
        geo = []
        for gi, (li, pc) in enumerate(self.pieces):
            k = self.cm.owner.index(li)
            cap = Shape.capsule(A[:, k], B[:, k], self.cm.radii[k])
            g, R, p = coal_shape(cap)
            geo.append((g, coal.Transform3s(R, p)))
        for g, R, p in self._obs:
            geo.append((g, coal.Transform3s(R, p)))
        return geo

    # -- meshes in contact, witnesses ------------------------------------------------------
    def _pin_collide(self, r):
        import coal
        gi, gj = self.shape_pairs[r]
        o1, o2 = self.gm.geometryObjects[gi], self.gm.geometryObjects[gj]
        T1 = _transform(self.gdata.oMg[gi])
        T2 = _transform(self.gdata.oMg[gj])
        req = coal.CollisionRequest(coal.CollisionRequestFlag.CONTACT, 1)
        res = coal.CollisionResult()
        if coal.collide(o1.geometry, T1, o2.geometry, T2, req, res) == 0:
            return None
        return max(res.getContact(k).penetration_depth for k in range(res.numContacts()))

    def _witness(self, qk, shape_pairs):
        """Nearest points (on a, on b) of the closest shape pair at one configuration."""
        best = (np.inf, None, None)
        self._placed = None                 # the placements below are not a sample's
        if self.cm.kind == "urdf":
            import pinocchio as pin
            self._placements_pin(pin_configuration(self.pm, qk))
            for sp in shape_pairs:
                r = self.shape_pairs.index(sp)
                res = pin.computeDistance(self.gm, self.gdata, r)
                if res.min_distance < best[0]:
                    p1 = self._bMo.act(np.asarray(res.getNearestPoint1()))
                    p2 = self._bMo.act(np.asarray(res.getNearestPoint2()))
                    best = (res.min_distance, p1, p2)
            return best[1], best[2]
        import coal
        A, B = self._planar_poses(qk.reshape(-1, 1))
        geo = self._planar_geometry(A[:, :, 0], B[:, :, 0])
        req = coal.DistanceRequest()
        for gi, gj in shape_pairs:
            res = coal.DistanceResult()
            (g1, T1), (g2, T2) = geo[gi], geo[gj]
            d = coal.distance(g1, T1, g2, T2, req, res)
            if d < best[0]:
                best = (d, np.asarray(res.getNearestPoint1()), np.asarray(res.getNearestPoint2()))
        return best[1], best[2]


def _revolute_axis(jm) -> np.ndarray | None:
    """The unit axis (joint frame) of a pinocchio revolute joint, None when not known."""
    name = jm.shortname()
    for pre in ("JointModelRUB", "JointModelR"):
        if name.startswith(pre) and name[len(pre):] in ("X", "Y", "Z"):
            u = np.zeros(3)
            u["XYZ".index(name[len(pre):])] = 1.0
            return u
    ax = getattr(jm.extract(), "axis", None) if "Unaligned" in name else None
    if ax is None:
        return None
    ax = np.asarray(ax, float).reshape(-1)
    return ax / np.linalg.norm(ax)


def _transform(M):
    import coal
    return coal.Transform3s(np.asarray(M.rotation), np.asarray(M.translation))


def _enclosure(pc):
    """(a, b, r) in the body frame: a capsule holding the piece (itself for a capsule or a
    sphere)."""
    z = pc.R[:, 2]
    if pc.kind == "sphere":
        return pc.p.copy(), pc.p.copy(), pc.radius
    if pc.kind in ("capsule", "cylinder"):
        return pc.p - z * pc.length / 2, pc.p + z * pc.length / 2, pc.radius
    if pc.kind == "box":
        u = np.zeros(3)
        u[int(np.argmax(pc.half))] = 1.0
        a, b, r = _capsule_on_axis(_box_corners(pc.half), np.zeros(3), u)
        return pc.R @ a + pc.p, pc.R @ b + pc.p, r
    V = np.array(pc.mesh.vertices(), float).reshape(-1, 3)
    a, b, r = enclosing_capsule(V)
    return pc.R @ a + pc.p, pc.R @ b + pc.p, r


def _enclosure_shape(s: Shape):
    """(a, b, r) holding an obstacle, base frame (None for a half-space)."""
    if s.kind == "sphere":
        return s.center, s.center, s.radius
    if s.kind == "capsule":
        return s.a, s.b, s.radius
    if s.kind == "cylinder":
        z = s.R[:, 2] * s.length / 2
        return s.center - z, s.center + z, s.radius
    if s.kind == "box":
        u = np.zeros(3)
        u[int(np.argmax(s.half))] = 1.0
        a, b, r = _capsule_on_axis(_box_corners(s.half), np.zeros(3), u)
        return s.R @ a + s.center, s.R @ b + s.center, r
    return None


def segment_distances(p1, q1, p2, q2) -> np.ndarray:
    """Distances between segments [p1, q1] and [p2, q2], columnwise (3, n) -> (n,)
    (Ericson, Real-Time Collision Detection 5.1.9, vectorised)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.einsum("ij,ij->j", d1, d1)
    e = np.einsum("ij,ij->j", d2, d2)
    f = np.einsum("ij,ij->j", d2, r)
    c = np.einsum("ij,ij->j", d1, r)
    b = np.einsum("ij,ij->j", d1, d2)
    tiny = 1e-18
    pa, pe = a <= tiny, e <= tiny                  # point segments
    a_, e_ = np.where(pa, 1.0, a), np.where(pe, 1.0, e)
    den = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(den > tiny * np.maximum(a * e, tiny), (b * f - c * e) / np.where(den > 0, den, 1.0), 0.0)
        s = np.clip(s, 0.0, 1.0)
        t = (b * s + f) / e_
        s = np.where(t < 0, np.clip(-c / a_, 0, 1), np.where(t > 1, np.clip((b - c) / a_, 0, 1), s))
        t = np.clip(t, 0.0, 1.0)
    # the second a point: t = 0, s from the projection; the first a point: s = 0
    s = np.where(pe, np.clip(-c / a_, 0, 1), s)
    t = np.where(pe, 0.0, t)
    t = np.where(pa, np.clip(f / e_, 0, 1), t)
    s = np.where(pa, 0.0, s)
    t = np.where(pa & pe, 0.0, t)
    diff = (p1 + d1 * s) - (p2 + d2 * t)
    return np.sqrt(np.einsum("ij,ij->j", diff, diff))
