"""A collision-free seed for the planner: a joint path found by RRT-Connect among the links'
capsules, shortened, and timed to the task's duration (the start ``seed`` of ``plan.starts``).

Free space is the planner's own geometry (:class:`FreeSpace`): a configuration q is free when
every pair the plan keeps apart (:class:`~.clearance.PlanCollision`, its pairs less those it
leaves out) has ``d_w(q) >= planned_w + slack``, with ``d_w`` the closed-form capsule
distances of :mod:`workbench.collision.distance` (the values the clearance rows constrain)
and ``planned_w`` the distance the plan keeps for that pair (margin + cushion, or less where
the start or goal is closer). The distances are evaluated in batches: one vectorised call
per obstacle kind for all pairs and samples, one for the self pairs.

The path (:func:`rrt_connect`): two trees, from the start and from the goal; each round
samples q uniformly in the position limits (a joint without finite limits: within π of its
start and goal values), extends one tree by at most ``step`` (max-norm, rad) toward it and
then connects the other tree to the new node as far as the straight segment stays free
(Kuffner & LaValle, ICRA 2000); a segment is free when its samples ``resolution`` apart
(max-norm) are. The trees swap each round. Bounded: ``time_s`` seconds and ``max_nodes``
nodes; failing either gives a :class:`SeedRefused` that names it.

Then (:func:`shortcut`) random shortcuts: two points on the path, the straight segment
between them replaces the part between when it is free (``shortcuts`` tries), and the
waypoints that a straight segment from their predecessor can skip are dropped. The path is
timed to the duration T along its max-norm arc length σ with the rest-to-rest quintic
``σ(t) = L (10 τ³ − 15 τ⁴ + 6 τ⁵)``, ``τ = t / T`` (q̇ = 0 at both ends): as a clamped
cubic spline through the waypoints in σ (:func:`smooth_path`) when its samples are free
(with the segments' midpoints added, up to three times, when not), else on the straight
segments themselves (:func:`time_path`). The spline took fewer iterations to solve from
(UR5 pole 49 vs 68, Panda bin 122 vs 146; Panda gate 63 vs 61).

The samples along the path are checked, not the motion between them: the seed only decides
where the NLP starts; the plan's clearance rows, its dense check and the exact check decide
what is kept.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..trajectory import Trajectory

#: rad (max-norm): the longest extension of a tree in one step
STEP = 0.3
#: rad (max-norm): samples of a segment at most this far apart
RESOLUTION = 0.03
#: m beyond each pair's planned distance that a free sample keeps (the NLP then starts
#: strictly inside its feasible set where the rows are)
SLACK = 0.005
TIME_S = 5.0
MAX_NODES = 4000
SHORTCUTS = 60
#: samples of the timed path handed to the NLP's guess
SAMPLES = 201


class SeedRefused(Exception):
    """No seed: the reason, said in the start's record."""


@dataclass
class SeedResult:
    """A seed: the waypoints (nq, m) after shortcutting, the timed trajectory, the planner's
    figures (nodes, seconds, waypoints before and after shortcutting, the path's smallest
    clearance beyond the planned distances on its samples)."""

    path: np.ndarray
    trajectory: Trajectory
    nodes: int
    seconds: float
    raw_waypoints: int
    clearance: float
    stats: dict = field(default_factory=dict)


class FreeSpace:
    """Batched clearance of the plan's geometry: ``margin_of(Q)`` (n,) the least of
    ``d_w(q) - need_w`` over the pairs the plan keeps apart (m; >= slack is free), with
    ``need_w`` the planned distance, less what the start or the goal lacks of
    ``planned_w + slack`` for that pair (a link beside its table keeps what it has there):
    a sample is free when every pair keeps ``min(planned_w + slack, its distance at the
    start and the goal)``."""

    def __init__(self, pc, slack: float = SLACK):
        from ..collision import distance as dist
        self.pc, self.dist, self.slack = pc, dist, float(slack)
        keep = [w for w in range(len(pc.pairs)) if w not in pc.skip]
        q0 = getattr(pc, "_fixed", [None])[0]
        A0, B0 = pc.capsule_ends(np.zeros((pc.caps.size1_in(0), 1)) if q0 is None
                                 else np.asarray(q0, float).reshape(-1, 1))
        groups: dict = {}
        selfp = []
        for w in keep:
            p = pc.pairs[w]
            if p.kind == "obstacle":
                sh = pc.col.obstacles[p.j]
                pieces = dist._pieces(None, sh.kind, A0[:, p.i], B0[:, p.i], float(pc.radii[p.i]))
                g = groups.setdefault((sh.kind, pieces), {"w": [], "i": [], "P": []})
                g["w"].append(w)
                g["i"].append(p.i)
                g["P"].append(dist._params(sh))
            else:
                selfp.append((w, p.i, p.j))
        self.groups = [(k, np.array(g["w"]), np.array(g["i"]), np.array(g["P"]).T)
                       for k, g in groups.items()]
        self.selfp = (np.array([s[0] for s in selfp], int), np.array([s[1] for s in selfp], int),
                      np.array([s[2] for s in selfp], int))
        self.need = np.asarray(pc.planned, float).copy()
        self.n_pairs = len(keep)
        self.calls = 0
        self.samples = 0
        # a pair closer than planned + slack at the start or the goal (a link beside its
        # table, a capsule the fixed end already brings close) keeps only what it has there
        ends = [np.asarray(q, float).reshape(-1, 1) for q in getattr(pc, "_fixed", [])
                if q is not None]
        if ends:
            w, M = self.pair_margins(np.hstack(ends))          # d - planned there
            self.need[w] += np.minimum(M.min(axis=1), self.slack) - self.slack - 1e-9
            self.calls = self.samples = 0

    def pair_margins(self, Q) -> tuple[np.ndarray, np.ndarray]:
        """(pairs w (m,), d_w(q) - planned_w (m, n)) for the samples Q (nq, n)."""
        Q = np.asarray(Q, float).reshape(self.pc.caps.size1_in(0), -1)
        n = Q.shape[1]
        self.calls += 1
        self.samples += n
        A, B = self.pc.capsule_ends(Q)               # (3, k, n)
        r = np.asarray(self.pc.radii, float)
        ws, out = [], []
        for (kind, pieces), w, i, P in self.groups:
            m = i.size
            a = A[:, i, :].reshape(3, m * n)
            b = B[:, i, :].reshape(3, m * n)
            rr = np.repeat(r[i], n).reshape(1, -1)
            PP = np.repeat(P, n, axis=1)
            d = np.asarray(self.dist._vectorised(kind, pieces)(a, b, rr, PP)[0],
                           float).reshape(m, n)
            ws.append(w)
            out.append(d - self.need[w][:, None])
        w, i, j = self.selfp
        if w.size:
            m = w.size
            a1, b1 = A[:, i, :].reshape(3, -1), B[:, i, :].reshape(3, -1)
            a2, b2 = A[:, j, :].reshape(3, -1), B[:, j, :].reshape(3, -1)
            P = np.vstack([a2, b2, np.repeat(r[j], n).reshape(1, -1)])
            d = np.asarray(self.dist._vectorised("capsule", 0)(
                a1, b1, np.repeat(r[i], n).reshape(1, -1), P)[0], float).reshape(m, n)
            ws.append(w)
            out.append(d - self.need[w][:, None])
        if not ws:
            return np.zeros(0, int), np.zeros((0, n))
        return np.concatenate(ws), np.vstack(out)

    def margin_of(self, Q) -> np.ndarray:
        """(n,): the least pair margin d_w - planned_w at each sample (inf with no pairs)."""
        _, M = self.pair_margins(Q)
        n = np.asarray(Q).reshape(self.pc.caps.size1_in(0), -1).shape[1]
        return M.min(axis=0) if M.size else np.full(n, np.inf)

    def free(self, Q) -> np.ndarray:
        """(n,) bool: the samples whose every kept pair is ``slack`` beyond its distance."""
        return self.margin_of(Q) >= self.slack

    def worst(self, Q) -> str:
        """The pair closest to (or deepest past) its planned distance over the samples."""
        w, M = self.pair_margins(Q)
        if not M.size:
            return ""
        k = int(np.argmin(M.min(axis=1)))
        return f"{self.pc.pairs[int(w[k])].label} ({M[k].min() + self.need[w[k]]:.3g} m)"


def _segment(a: np.ndarray, b: np.ndarray, resolution: float) -> np.ndarray:
    """(nq, k) samples of the segment a -> b, a excluded, b included, <= resolution apart."""
    n = max(1, int(math.ceil(float(np.max(np.abs(b - a))) / resolution)))
    s = np.arange(1, n + 1) / n
    return a[:, None] + (b - a)[:, None] * s[None, :]


def free_prefix(space: FreeSpace, a, b, resolution: float = RESOLUTION) -> tuple[float, bool]:
    """How far along a -> b (fraction 0..1) the samples stay free, and whether all are."""
    S = _segment(a, b, resolution)
    ok = space.free(S)
    if ok.all():
        return 1.0, True
    k = int(np.argmin(ok))                # the first sample not free
    return (k / S.shape[1]), False


class _Tree:
    def __init__(self, root, cap):
        self.Q = np.zeros((cap, root.size))
        self.parent = np.full(cap, -1, int)
        self.Q[0] = root
        self.n = 1

    def nearest(self, q) -> int:
        return int(np.argmin(np.max(np.abs(self.Q[:self.n] - q), axis=1)))

    def add(self, q, parent) -> int:
        self.Q[self.n] = q
        self.parent[self.n] = parent
        self.n += 1
        return self.n - 1

    def branch(self, k) -> list:
        out = []
        while k >= 0:
            out.append(self.Q[k])
            k = self.parent[k]
        return out


def _grow(tree: _Tree, k: int, target, space, step, resolution, cap, connect: bool):
    """Extend ``tree`` from node k toward ``target``: one step of at most ``step``, kept when
    its segment is free; or (``connect``) as far along the straight segment as its samples
    stay free (checked in one batch), in nodes at most ``step`` apart. Returns (last node,
    reached the target)."""
    a = tree.Q[k]
    d = float(np.max(np.abs(target - a)))
    if d <= 0.0:
        return k, True
    if not connect:
        b = target if d <= step else a + (target - a) * (step / d)
        frac, whole = free_prefix(space, a, b, resolution)
        if not whole:
            return k, False
        return tree.add(b, k), d <= step
    frac, whole = free_prefix(space, a, target, resolution)
    if frac <= 0.0:
        return k, False
    n = max(1, int(math.ceil(frac * d / step)))
    for i in range(1, n + 1):
        if tree.n >= cap:
            return k, False
        k = tree.add(target if (whole and i == n) else a + (target - a) * (frac * i / n), k)
    return k, whole


def rrt_connect(space: FreeSpace, qs, qg, lower, upper, *, step: float = STEP,
                resolution: float = RESOLUTION, time_s: float = TIME_S,
                max_nodes: int = MAX_NODES, seed: int = 0) -> tuple[np.ndarray, int]:
    """A free path (nq, m) from qs to qg (see the module docstring) and the nodes it grew.
    Raises :class:`SeedRefused` naming the end that is not free, or the budget spent."""
    qs, qg = np.asarray(qs, float), np.asarray(qg, float)
    lo, hi = np.asarray(lower, float).copy(), np.asarray(upper, float).copy()
    wide = ~np.isfinite(lo) | ~np.isfinite(hi) | (hi - lo > 4 * math.pi)
    lo[wide] = np.minimum(qs, qg)[wide] - math.pi
    hi[wide] = np.maximum(qs, qg)[wide] + math.pi
    for what, q in (("start", qs), ("goal", qg)):
        if not space.free(q.reshape(-1, 1))[0]:
            raise SeedRefused(f"the {what} is within the seed's slack of its planned "
                              f"distance: {space.worst(q.reshape(-1, 1))}")
    frac, whole = free_prefix(space, qs, qg, resolution)
    if whole:
        return np.column_stack([qs, qg]), 2
    rng = np.random.default_rng([int(seed), 7])
    cap = int(max_nodes)
    ta, tb = _Tree(qs, cap), _Tree(qg, cap)
    a_is_start = True
    t0 = time.perf_counter()
    while ta.n + tb.n < cap:
        if time.perf_counter() - t0 > time_s:
            raise SeedRefused(f"no free path in the seed's time budget ({time_s:g} s, "
                              f"{ta.n + tb.n} nodes)")
        x = lo + rng.random(lo.size) * (hi - lo)
        before = ta.n
        ka, _ = _grow(ta, ta.nearest(x), x, space, step, resolution, cap, connect=False)
        if ta.n > before:
            kb, met = _grow(tb, tb.nearest(ta.Q[ka]), ta.Q[ka], space, step, resolution,
                            cap, connect=True)
            if met:
                path = ta.branch(ka)[::-1] + tb.branch(kb)[1:]
                if not a_is_start:
                    path = path[::-1]
                return np.column_stack(path), ta.n + tb.n
        ta, tb = tb, ta
        a_is_start = not a_is_start
    raise SeedRefused(f"no free path within the seed's node limit ({cap} nodes)")


def shortcut(space: FreeSpace, path: np.ndarray, tries: int = SHORTCUTS,
             resolution: float = RESOLUTION, seed: int = 0) -> np.ndarray:
    """The path (nq, m) shortened: random shortcuts, then the waypoints a straight free
    segment from the previous kept one skips (see the module docstring)."""
    P = [p for p in np.asarray(path, float).T]
    rng = np.random.default_rng([int(seed), 11])
    for _ in range(int(tries)):
        if len(P) < 3:
            break
        L = _arc_length(np.column_stack(P))
        s1, s2 = np.sort(rng.random(2) * L[-1])
        i, j = int(np.searchsorted(L, s1, "right")) - 1, int(np.searchsorted(L, s2, "right")) - 1
        if i >= j:
            continue
        j = min(j, len(P) - 2)
        a = P[i] + (P[i + 1] - P[i]) * ((s1 - L[i]) / max(L[i + 1] - L[i], 1e-12))
        b = P[j] + (P[j + 1] - P[j]) * ((s2 - L[j]) / max(L[j + 1] - L[j], 1e-12))
        if free_prefix(space, a, b, resolution)[1]:
            P = P[:i + 1] + [a, b] + P[j + 1:]
    out = [P[0]]
    k = 0
    while k < len(P) - 1:
        nxt = k + 1
        for m in range(len(P) - 1, k + 1, -1):
            if free_prefix(space, P[k], P[m], resolution)[1]:
                nxt = m
                break
        out.append(P[nxt])
        k = nxt
    return np.column_stack(out)


def _arc_length(P: np.ndarray) -> np.ndarray:
    """(m,) the max-norm arc length σ at each waypoint of the path P (nq, m), 0 at the first."""
    return np.concatenate([[0.0], np.cumsum(np.max(np.abs(np.diff(P, axis=1)), axis=0))])


def _quintic(L: float, tau: np.ndarray) -> np.ndarray:
    """σ = L (10 τ³ − 15 τ⁴ + 6 τ⁵): rest to rest from 0 to L over τ in [0, 1]."""
    return L * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)


def time_path(path: np.ndarray, T: float, samples: int = SAMPLES) -> Trajectory:
    """The path (nq, m) timed to T along its max-norm arc length with the rest-to-rest
    quintic (see the module docstring): a Trajectory of ``samples`` points, q̇ and q̈ by
    differences."""
    P = np.asarray(path, float)
    L = _arc_length(P)
    t = np.linspace(0.0, float(T), int(samples))
    tau = t / T if T > 0 else np.zeros_like(t)
    sig = _quintic(L[-1], tau)
    q = np.vstack([np.interp(sig, L, P[i]) for i in range(P.shape[0])]) if L[-1] > 0 \
        else np.repeat(P[:, :1], t.size, axis=1)
    dq = np.gradient(q, t, axis=1)
    ddq = np.gradient(dq, t, axis=1)
    return Trajectory(t, q, dq, ddq=ddq, meta={"start": "seed"})


def smooth_path(space: FreeSpace, path: np.ndarray, T: float, samples: int = SAMPLES,
                tries: int = 3) -> Trajectory | None:
    """The path (nq, m) as a clamped cubic spline through its waypoints in the max-norm arc
    length σ, timed by the quintic σ(t) (see :func:`time_path`), when every sample of it is
    free; else the segments are halved (their midpoints made waypoints, which pulls the
    spline toward them) and tried again, ``tries`` times; None when it stays not free."""
    from scipy.interpolate import CubicSpline
    P = np.asarray(path, float)
    if P.shape[1] < 3:
        return None
    for _ in range(int(tries)):
        L = _arc_length(P)
        if L[-1] <= 0:
            return None
        spl = CubicSpline(L, P, axis=1, bc_type="clamped")
        t = np.linspace(0.0, float(T), int(samples))
        tau = t / T
        sig = _quintic(L[-1], tau)
        dsig = L[-1] * (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T
        ddsig = L[-1] * (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2
        q = spl(sig)
        # the check: the spline finely enough that its samples are RESOLUTION apart
        n_chk = max(int(samples), int(math.ceil(L[-1] * 1.5 / RESOLUTION)))
        if space.free(spl(np.linspace(0.0, L[-1], n_chk))).all():
            dq = spl(sig, 1) * dsig
            ddq = spl(sig, 2) * dsig**2 + spl(sig, 1) * ddsig
            return Trajectory(t, q, dq, ddq=ddq, meta={"start": "seed"})
        mids = 0.5 * (P[:, :-1] + P[:, 1:])
        Q = np.empty((P.shape[0], 2 * P.shape[1] - 1))
        Q[:, 0::2], Q[:, 1::2] = P, mids
        P = Q
    return None


def seed_path(ocp, *, time_s: float = TIME_S, max_nodes: int = MAX_NODES, seed: int = 0,
              space: FreeSpace | None = None, smooth: bool = True) -> SeedResult:
    """The seed of ``ocp`` (see the module docstring); :class:`SeedRefused` says why not."""
    from .guess import task_ends
    pc = getattr(ocp, "plan_collision", None)
    if pc is None:
        raise SeedRefused("the problem has no link geometry to avoid")
    task = ocp.task
    if task.start.q is None or task.goal.q is None:
        raise SeedRefused("the seed needs task.start.q and task.goal.q")
    qs, qg, wps = task_ends(ocp)
    if wps:
        raise SeedRefused("the seed does not pass through joint-space waypoints")
    space = space or FreeSpace(pc)
    t0 = time.perf_counter()
    raw, nodes = rrt_connect(space, qs, qg, ocp.limits.q_lower, ocp.limits.q_upper,
                             time_s=time_s, max_nodes=max_nodes, seed=seed)
    path = shortcut(space, raw, seed=seed)
    traj = smooth_path(space, path, float(ocp.T_guess)) if smooth else None
    smoothed = traj is not None
    traj = traj if smoothed else time_path(path, float(ocp.T_guess))
    clear = float(space.margin_of(np.column_stack(
        [np.column_stack([_segment(a, b, RESOLUTION) for a, b in zip(path.T, path.T[1:])]),
         path[:, :1]])).min())
    secs = time.perf_counter() - t0
    return SeedResult(path, traj, nodes, secs, raw.shape[1], clear,
                      stats={"calls": space.calls, "samples": space.samples,
                             "smoothed": smoothed})


def line_collides(ocp, samples: int = 64, space: FreeSpace | None = None) -> bool:
    """Whether the straight joint motion start -> goal comes within a pair's planned
    distance (the plan's geometry, the pairs it keeps apart) on ``samples`` samples."""
    from .guess import task_ends
    pc = getattr(ocp, "plan_collision", None)
    if pc is None or ocp.task.start.q is None or ocp.task.goal.q is None:
        return False
    qs, qg, wps = task_ends(ocp)
    pts = [qs] + [w[1] for w in wps] + [qg]
    s = np.linspace(0.0, 1.0, samples)
    Q = np.column_stack([a[:, None] + (b - a)[:, None] * s[None, :] for a, b in zip(pts, pts[1:])])
    space = space or FreeSpace(pc, slack=0.0)
    return bool((space.margin_of(Q) < 0.0).any())


__all__ = ["FreeSpace", "SeedRefused", "SeedResult", "line_collides", "rrt_connect",
           "seed_path", "shortcut", "time_path"]
