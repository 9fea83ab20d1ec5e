"""Random collision scenes (issue 17's acceptance): hidden scenes (other obstacles, other
arms) planned with default settings; every plan that reports success must clear every
obstacle by its margin on the exact geometry, on the dense samples. And (``--targets``,
issue 26) named scenes with whole runs, their times against the targets, and a peer.

    python benchmarks/collision_scenes.py [--robots ur5,panda,ur3,...] [--scenes K]
        [--seed S] [--intervals N] [--samples M] [--package-dir DIR] [--self-prob P]
        [--plan-only | --full]
    python benchmarks/collision_scenes.py --targets [--quick] [--seed S] [--no-peer]
        [--timeout S]

``--targets``: the scenes of :func:`named_scenes` (Panda into a bin, through a gate, from
the lower level of a shelf to the upper one; UR5 around a pole; UR5 folding to park over a
crate with self-collision on; each jittered by ``--seed``, start and goal by inverse
kinematics of the tool position, default geometry, N = 20) and the two shipped examples
(``problems/collision``). Each is one ``workbench run`` in a fresh process (what a user
waits for, imports included); from its ``metrics.json``: the plan stage, the verification
(the checks stage + the plan's exact check ``plan.stats.exact_check_s`` + the report stage,
as an upper bound of its clearance plot unless ``metrics.report_times.clearance`` is there),
the status, the true clearance (the min_clearance check: coal on the exact geometry), the
starts' first-solve iterations, the retimed motion's duration and effort ∫ τᵀτ dt. The peer
(:func:`peer`): OMPL's RRTConnect on the oracle's geometry (obstacles only), OMPL's path
simplification, toppra with the speed and acceleration limits (what a MoveIt user gets):
planning time, duration, effort, the most |τ| / τ_max, the true clearance. The targets
(:data:`TARGETS`): median whole run ≤ 10 s, median plan ≤ 5 s, none over 60 s,
verification ≤ 20 % of the plan. ``--quick``: three scenes (Panda bin, UR5 pole, UR5 fold).

Measured (``--quick``, seed 0, 2026-12-25, the 2-core machine shared with six other jobs at
a load of ~9, so the wall times are mostly the others' load: each run's own CPU seconds in
brackets; the runs and the peer on the shipped meshes, no fallback links):

=============== ====== ================ ============ ======= ====== ======= ========== =====
scene           status first solves it  run s (CPU)  plan s  verif. true cl. T s / eff. peer
=============== ====== ================ ============ ======= ====== ======= ========== =====
Panda bin       passed lin 150, rest    579 (166)    536     21.4   12.1 mm 3.46 / 832 a
                       123, seed 88
UR5 pole        passed 32, 28, seed 46  48 (11)      14.3    17.4   155 mm  3.13 / 432 b
UR5 fold (self) passed 84, rest 167 x   149 (41)     127     15.6   13.4 mm 3.07 / 2179 c
Panda gate      passed 50, 50, seed 59  134 (31)     95.9    23.6   133 mm  3.45 / 570  d
Panda shelf     passed 63, 71, seed 66  132 (39)     91.1    28.9   30.5 mm 3.35 / 676  e
ex. ur5_table   passed 92, 44, seed 46  237 (78)     206     23.8   13.5 mm 3.30 / 1664 f
=============== ====== ================ ============ ======= ====== ======= ========== =====

(The fold's straight motion keeps its pairs' distances on the plan's geometry: no seed.)
Peer (OMPL RRTConnect + simplify + toppra, obstacles only, Python validity checks on coal,
OMPL seeded): a 4.1 s, T 0.79 s, effort 3701, max |τ|/τ_max 2.62, clearance 15.0 mm;
b 0.9 s, 1.30 s, 13390, 2.03, 143 mm; c 1.7 s, 0.64 s, 9617, 5.49, 193 mm; d 3.2 s, 1.31 s,
33080, 40.8, 32.6 mm; e 7.4 s, 1.28 s, 3873, 1.67, 13.1 mm; f 8.5 s, 1.02 s, 20460, 5.04,
10.1 mm (the Panda example: 8.9 s, 1.28 s, 8030, 2.22, 33.4 mm). The peer reaches a
motion sooner (1-10 s here, its checks in Python) and a shorter one (toppra is
time-optimal under the speed and acceleration limits), but it exceeds the torque limits
1.7-41 times (the URDFs' acceleration limits are loose or absent) at 3-58 x the effort;
the plan holds them and certifies the clearance. The targets are not met here: the plan's
clearance passes are most of the plan (Panda bin: 4 passes of 126-198 iterations for the
winner, 1172 for the second start passed; the first solves 88-150; the UR5 example: 469
and 494 iterations of passes for the two starts passed, 44-92 for the first solves).

Per scene (seeded: scene k of robot r is the same on every machine): a start and a goal
at 20-80 % of each joint's range (±0.6 π for a continuous joint), 1-4 obstacles of mixed
kinds (sphere, box with a random rpy, capsule, cylinder, a floor half-space below the
base), each clear of the arm by the margin + 2 cm at the start and at the goal on the
oracle's exact geometry (resampled otherwise); the first obstacles are placed on a link of
the straight joint-space motion start -> goal, so that motion comes within the margin of
one of them in most scenes ("line" column: its clearance). ``model.collision`` is
default (``self`` true on a fraction ``--self-prob`` of the scenes, false otherwise),
the plan section only ``method: hermite_simpson`` and ``intervals``; the duration is
1.5 x the least rest-to-rest time the speed and acceleration limits allow (at least 2 s).

The oracle (:class:`Oracle`) is independent of the project's exact check: its own
pinocchio model of the URDF (``pin.buildGeomFromUrdf``: the URDF's collision primitives
and meshes, ``--package-dir``, the project's ``robots/`` (its shipped meshes) and installed
share folders searched) with the locked
joints reduced away, the obstacles built as coal shapes straight from the scene's dicts
(its own rpy, axis and half-space conventions), and coal's distance for every link
shape and obstacle on every one of ``--samples`` (50) points per interval of
``plan.trajectory.dense`` (no pruning by bounds). When the URDF's meshes cannot be found
(example-robot-data's meshes not installed) the project falls back to capsules along
the links and so does the oracle, through the project's own link pieces
(``CollisionModel.links[*].exact``) placed by the project's pinocchio model; the
obstacles and the distance loop stay the oracle's own ("geom" column: urdf | project).

Prints one row per scene and a summary: scenes, succeeded, refused (ConfigError at load
or at the reachability check), failed (by status), and the acceptance property: the
number of succeeded plans whose oracle clearance is below margin - 1e-4 m (must be 0).
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

from real_arms import DIR, ROBOTS  # noqa: E402  (robot: URDF file, tip frame, locked joints)

#: m: how far below the margin an oracle distance may be before a succeeded plan counts
#: against the acceptance property
TOL = 1e-4
#: m: every obstacle keeps at least margin + this from the arm at the start and the goal
END_SLACK = 0.02
#: samples of the straight joint-space motion for the "line" clearance
LINE_SAMPLES = 60
KINDS = ("sphere", "box", "capsule", "cylinder")

__all__ = ["Oracle", "Scene", "make_scene", "scene_dict", "scene_problem", "run_scene",
           "summarize", "main", "obstacle_coal", "TOL"]


# -- obstacles as coal shapes, from the scene's dicts (not through workbench) --------------
def _frame_z(axis) -> np.ndarray:
    z = np.asarray(axis, float)
    z = z / np.linalg.norm(z)
    h = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(h, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _rpy(r, p, y) -> np.ndarray:
    """URDF's fixed-axis roll-pitch-yaw: R = Rz(y) Ry(p) Rx(r)."""
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def obstacle_coal(ob: dict):
    """(coal geometry, R, p) in the base frame of one ``task.obstacles`` item."""
    import coal
    (kind, s), = [(k, v) for k, v in ob.items() if k != "name"]
    if kind == "sphere":
        return coal.Sphere(float(s["radius"])), np.eye(3), np.asarray(s["center"], float)
    if kind == "box":
        R = _rpy(*s.get("rpy", (0.0, 0.0, 0.0)))
        return coal.Box(*map(float, s["size"])), R, np.asarray(s["center"], float)
    if kind == "capsule":
        a, b = np.asarray(s["a"], float), np.asarray(s["b"], float)
        return (coal.Capsule(float(s["radius"]), float(np.linalg.norm(b - a))), _frame_z(b - a),
                0.5 * (a + b))
    if kind == "cylinder":
        return (coal.Cylinder(float(s["radius"]), float(s["length"])), _frame_z(s["axis"]),
                np.asarray(s["center"], float))
    if kind == "half_space":
        n = np.asarray(s["normal"], float)
        n = n / np.linalg.norm(n)
        # the normal points to the free side: the solid is n.x <= n.point (coal's convention)
        return coal.Halfspace(n, float(n @ np.asarray(s["point"], float))), np.eye(3), np.zeros(3)
    raise ValueError(f"unknown obstacle kind {kind!r}")


def _obstacle_name(ob: dict) -> str:
    return ob.get("name") or next(k for k in ob if k != "name")


# -- the oracle ------------------------------------------------------------------------------
class Oracle:
    """Exact distances (coal) between an arm's link geometry and obstacles, on samples.

    ``robot``: a key of :data:`ROBOTS`. ``package_dirs``: where ``package://`` meshes are
    looked for (besides ``ROS_PACKAGE_PATH`` and installed share folders). ``fallback``: a
    :class:`workbench.collision.geometry.CollisionModel` whose link pieces are used when
    pinocchio cannot load the URDF's collision geometry (a mesh not found).
    """

    def __init__(self, robot: str, package_dirs=(), fallback=None):
        import pinocchio as pin
        urdf, _, lock = ROBOTS[robot]
        self.robot, self.urdf = robot, str(DIR / urdf)
        dirs = [str(d) for d in package_dirs] + [str(ROOT / "robots")]   # the shipped meshes
        dirs += [d for d in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if d]
        dirs += [str(Path(p) / "cmeel.prefix" / "share") for p in sys.path
                 if p and (Path(p) / "cmeel.prefix" / "share").is_dir()]
        full = pin.buildModelFromUrdf(self.urdf)
        self.source = "urdf"
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                gm = pin.buildGeomFromUrdf(full, self.urdf, pin.GeometryType.COLLISION, dirs)
            if len(gm.geometryObjects) == 0:
                raise ValueError("no collision geometry")
        except Exception as exc:  # noqa: BLE001 - a mesh not found: the project's pieces
            if fallback is None:
                raise RuntimeError(f"{robot}: pinocchio cannot load the collision geometry "
                                   f"({str(exc).splitlines()[0][:120]}) and no fallback") from None
            gm = None
        if gm is not None:
            lock_ids = [full.getJointId(j) for j in lock]
            q0 = pin.neutral(full)
            for j, v in lock.items():
                jid = full.getJointId(j)
                q0[full.joints[jid].idx_q] = v
            if lock_ids:
                pm, gm = pin.buildReducedModel(full, gm, lock_ids, q0)
            else:
                pm = full
            self.pm, self.gm = pm, gm
            self.names = [g.name for g in gm.geometryObjects]
        else:
            from workbench.collision.exact import ExactScene
            sc = ExactScene(fallback, [], _FakeModel(fallback))
            self.pm, self.gm = sc.pm, sc.gm
            self.names = [f"{fallback.links[li].name}" for li, _ in sc.pieces]
            self.source = "project"
        base = getattr(fallback, "base", None) if fallback is not None else None
        self.base_M = (self.pm.frames[self.pm.getFrameId(base)].placement if base
                       else pin.SE3.Identity())
        self.data, self.gdata = self.pm.createData(), self.gm.createData()
        self.nq = sum(1 for j in range(1, self.pm.njoints) if self.pm.joints[j].nq > 0)

    def pin_q(self, q) -> np.ndarray:
        """pinocchio's configuration of the chain's coordinates (continuous: cos, sin)."""
        q = np.asarray(q, float).reshape(-1)
        out = np.zeros(self.pm.nq)
        k = 0
        for j in range(1, self.pm.njoints):
            jm = self.pm.joints[j]
            if jm.nq == 0:
                continue
            if jm.nq == 2:
                out[jm.idx_q], out[jm.idx_q + 1] = math.cos(q[k]), math.sin(q[k])
            else:
                out[jm.idx_q] = q[k]
            k += 1
        return out

    def placements(self, q):
        """[(geometry, coal.Transform3s)] of every link shape at ``q``, in pinocchio's world."""
        import coal
        import pinocchio as pin
        pin.forwardKinematics(self.pm, self.data, self.pin_q(q))
        pin.updateGeometryPlacements(self.pm, self.data, self.gm, self.gdata)
        return [(g.geometry, coal.Transform3s(np.asarray(M.rotation), np.asarray(M.translation)))
                for g, M in zip(self.gm.geometryObjects, self.gdata.oMg)]

    def link_points(self, q) -> np.ndarray:
        """(k, 3): every link shape's origin at ``q``, base frame."""
        import pinocchio as pin
        pin.forwardKinematics(self.pm, self.data, self.pin_q(q))
        pin.updateGeometryPlacements(self.pm, self.data, self.gm, self.gdata)
        binv = self.base_M.inverse()
        return np.array([binv.act(np.asarray(M.translation)) for M in self.gdata.oMg])

    def moving(self) -> np.ndarray:
        """Mask of the link shapes on a moving body (not fixed to the universe)."""
        return np.array([g.parentJoint > 0 for g in self.gm.geometryObjects])

    def distances(self, Q, obstacles, moving_only: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """D (len(obstacles), n): the smallest signed distance of any link shape to each
        obstacle on each sample of ``Q`` (nq, n); W (same): the link shape's index.
        ``moving_only``: the shapes on a moving body alone (the base on its table left out,
        as MoveIt's allowed-collision matrix does)."""
        import coal
        skip = ~self.moving() if moving_only else np.zeros(len(self.names), bool)
        Q = np.asarray(Q, float).reshape(self.nq, -1)
        obs = []
        for ob in obstacles:
            g, R, p = obstacle_coal(ob)
            M = self.base_M.homogeneous @ np.block([[R, p.reshape(3, 1)], [np.zeros((1, 3)), 1]])
            obs.append((g, coal.Transform3s(M[:3, :3], M[:3, 3])))
        D = np.full((len(obs), Q.shape[1]), np.inf)
        W = np.zeros((len(obs), Q.shape[1]), int)
        req = coal.DistanceRequest()
        creq = coal.CollisionRequest()
        for s in range(Q.shape[1]):
            for k, (g, T) in enumerate(self.placements(Q[:, s])):
                if skip[k]:
                    continue
                for o, (go, To) in enumerate(obs):
                    d = coal.distance(g, T, go, To, req, coal.DistanceResult())
                    if d <= 0.0 and _is_bvh(g):
                        # a mesh's distance stops at 0: in contact is what counts here
                        res = coal.CollisionResult()
                        d = -1e-9 if coal.collide(g, T, go, To, creq, res) else max(d, 0.0)
                    if d < D[o, s]:
                        D[o, s], W[o, s] = d, k
        return D, W


def _is_bvh(g) -> bool:
    import coal
    return isinstance(g, coal.BVHModelBase)


class _FakeModel:
    """What ExactScene reads of a model for the link pieces alone."""

    def __init__(self, cm):
        self.nq = int(cm.capsules.size1_in(0))


# -- scenes ----------------------------------------------------------------------------------
@dataclass
class Scene:
    robot: str
    index: int
    seed: int
    q_start: list
    q_goal: list
    obstacles: list
    self_collision: bool
    duration: float
    margin: float = 0.01
    line_clearance: float = math.nan        # oracle distance on the straight motion
    end_clearance: float = math.nan         # oracle distance at start and goal
    tries: int = 0
    notes: list = field(default_factory=list)

    @property
    def interesting(self) -> bool:
        return self.line_clearance < self.margin


def _base_problem(robot: str, q0, q1, T: float, obstacles, self_collision: bool, N: int,
                  package_dirs=()):
    from workbench.problem import problem_from_dict
    return problem_from_dict(scene_dict(robot, q0, q1, T, obstacles, self_collision, N,
                                        package_dirs), name=f"{robot} scene",
                             path=HERE / f"{robot}_scene.yaml")


def scene_dict(robot, q0, q1, T, obstacles, self_collision, N, package_dirs=()) -> dict:
    """The problem mapping of a scene: defaults everywhere but the task, ``model.collision.
    self`` (and where meshes are looked for), and the plan's method and intervals."""
    urdf, tip, lock = ROBOTS[robot]
    model = {"urdf": str(DIR / urdf), "tip": tip}
    if lock:
        model["lock"] = dict(lock)
    col = {"self": bool(self_collision)}
    if package_dirs:
        col["package_dirs"] = [str(Path(d).resolve()) for d in package_dirs]
    model["collision"] = col
    return {"model": model,
            "task": {"start": {"q": [float(x) for x in q0], "dq": 0.0},
                     "goal": {"q": [float(x) for x in q1], "dq": 0.0},
                     "duration": float(T), "objective": {"effort": 1.0},
                     "obstacles": [dict(o) for o in obstacles]},
            "plan": {"method": "hermite_simpson", "intervals": int(N)}}


def _ranges(bounds) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = np.asarray(bounds.q_lower, float), np.asarray(bounds.q_upper, float)
    wide = ~(np.isfinite(lo) & np.isfinite(hi)) | (hi - lo > 4 * math.pi)
    lo, hi = np.where(wide, -math.pi, lo), np.where(wide, math.pi, hi)
    return lo, hi


def _duration(bounds, q0, q1) -> float:
    """1.5 x the least rest-to-rest time of the speed and acceleration limits, >= 2 s."""
    d = np.abs(np.asarray(q1) - np.asarray(q0))
    v, a = np.asarray(bounds.dq_max, float), np.asarray(bounds.ddq_max, float)
    need = 0.0
    for di, vi, ai in zip(d, v, a):
        t = di / vi if np.isfinite(vi) and vi > 0 else 0.0
        if np.isfinite(ai) and ai > 0:
            t = max(t, 2 * math.sqrt(di / ai)) + (vi / ai if np.isfinite(vi) else 0.0)
        need = max(need, t)
    return float(max(2.0, math.ceil(1.5 * need * 2) / 2))


def _random_obstacle(rng, kind: str, center, size: float) -> dict:
    c = [float(x) for x in center]
    if kind == "sphere":
        return {"sphere": {"center": c, "radius": float(size)}}
    if kind == "box":
        return {"box": {"center": c, "size": [float(x) for x in size * rng.uniform(0.6, 2.0, 3)],
                        "rpy": [float(x) for x in rng.uniform(-math.pi, math.pi, 3)]}}
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    L = float(size * rng.uniform(1.5, 4.0))
    if kind == "capsule":
        a, b = np.asarray(c) - 0.5 * L * u, np.asarray(c) + 0.5 * L * u
        return {"capsule": {"a": a.tolist(), "b": b.tolist(), "radius": float(0.6 * size)}}
    return {"cylinder": {"center": c, "axis": u.tolist(), "radius": float(0.7 * size),
                         "length": L}}


def make_scene(robot: str, index: int, seed: int = 0, oracle: Oracle | None = None,
               self_prob: float = 0.3, package_dirs=(), N: int = 20,
               max_tries: int = 200) -> Scene:
    """Scene ``index`` of ``robot`` under ``seed`` (reproducible): see the module docstring."""
    rng = np.random.default_rng([seed, index, sum(map(ord, robot))])
    probe = probe_problem(robot, N, package_dirs)
    bounds = probe.bounds
    if oracle is None:
        oracle = Oracle(robot, package_dirs, fallback=probe.collision().links)
    margin = 0.01
    lo, hi = _ranges(bounds)
    self_c = bool(rng.random() < self_prob)
    tries = 0
    moving = np.flatnonzero(oracle.moving())
    s_line = np.linspace(0.0, 1.0, LINE_SAMPLES)
    for _ in range(max_tries):
        q0 = lo + (0.2 + 0.6 * rng.random(lo.size)) * (hi - lo)
        q1 = lo + (0.2 + 0.6 * rng.random(lo.size)) * (hi - lo)
        ends = np.column_stack([q0, q1])
        line = q0[:, None] + (q1 - q0)[:, None] * s_line[None, :]
        n_obs = int(rng.integers(1, 5))
        obstacles: list[dict] = []
        ok = True
        for k in range(n_obs):
            placed = None
            for _t in range(40):
                tries += 1
                if k == n_obs - 1 and n_obs > 1 and rng.random() < 0.35:
                    h = float(rng.uniform(0.03, 0.25))
                    ob = {"name": "floor", "half_space": {"point": [0.0, 0.0, -h],
                                                          "normal": [0.0, 0.0, 1.0]}}
                elif k < 2 and moving.size:
                    # on a link of the straight motion: it cuts that motion
                    s = rng.uniform(0.25, 0.75)
                    pts = oracle.link_points(q0 + s * (q1 - q0))
                    c = pts[rng.choice(moving)] + rng.normal(scale=0.04, size=3)
                    ob = _random_obstacle(rng, KINDS[int(rng.integers(len(KINDS)))], c,
                                          float(rng.uniform(0.03, 0.09)))
                else:
                    pts = oracle.link_points(q0)
                    reach = float(np.max(np.linalg.norm(pts, axis=1))) + 0.1
                    c = rng.uniform(-reach, reach, 3)
                    ob = _random_obstacle(rng, KINDS[int(rng.integers(len(KINDS)))], c,
                                          float(rng.uniform(0.04, 0.12)))
                ob.setdefault("name", f"{next(iter(ob))} {k + 1}")
                d_ends, _ = oracle.distances(ends, [ob])
                if d_ends.min() >= margin + END_SLACK:
                    placed = ob
                    break
            if placed is None:
                ok = False
                break
            obstacles.append(placed)
        if not ok:
            continue
        D, _ = oracle.distances(line, obstacles)
        T = _duration(bounds, q0, q1)
        d_end, _ = oracle.distances(ends, obstacles)
        return Scene(robot, index, seed, q0.tolist(), q1.tolist(), obstacles, self_c, T, margin,
                     line_clearance=float(D.min()), end_clearance=float(d_end.min()),
                     tries=tries)
    raise RuntimeError(f"{robot}: no scene found in {max_tries} tries")


def probe_problem(robot: str, N: int = 20, package_dirs=()):
    """The arm's problem at mid-range, no obstacles: its limits and link geometry."""
    from real_arms import task_ends
    urdf, _, lock = ROBOTS[robot]
    qm, _ = task_ends(urdf, lock, 0.5, 0.5)
    return _base_problem(robot, qm, qm, 2.0, [], False, N, package_dirs)


def scene_problem(scene: Scene, N: int, package_dirs=()):
    return _base_problem(scene.robot, scene.q_start, scene.q_goal, scene.duration,
                         scene.obstacles, scene.self_collision, N, package_dirs)


# -- running ---------------------------------------------------------------------------------
def dense_times(mesh, per_interval: int) -> np.ndarray:
    tk = np.asarray(mesh, float)
    s = np.arange(1, per_interval) / per_interval
    inner = (tk[:-1, None] + np.diff(tk)[:, None] * s[None, :]).reshape(-1)
    return np.sort(np.concatenate([tk, inner]))


def run_scene(scene: Scene, N: int = 20, samples: int = 50, oracle: Oracle | None = None,
              package_dirs=(), full: bool = False,
              keep_plan: bool = False) -> dict:
    """Plan one scene with default settings and measure the plan with the oracle."""
    import workbench as wb
    from workbench.plan import plan as make_plan
    out = {"robot": scene.robot, "scene": scene.index, "obstacles": len(scene.obstacles),
           "kinds": ",".join(next(k for k in o if k != "name") for o in scene.obstacles),
           "self": scene.self_collision, "T": scene.duration, "line": scene.line_clearance,
           "margin": scene.margin, "status": "", "success": False, "iterations": None,
           "wall_s": math.nan, "plan_clearance": math.nan, "project_exact": math.nan,
           "oracle": math.nan, "oracle_at": "", "geom": "", "error": ""}
    t0 = time.perf_counter()
    try:
        problem = scene_problem(scene, N, package_dirs)
        col = problem.collision()
        if oracle is None:
            oracle = Oracle(scene.robot, package_dirs, fallback=col.links)
        out["geom"] = oracle.source
        if full:
            r = wb.run(problem)
            p = r.plan
            out["run_status"] = r.status
        else:
            p = make_plan(problem)
    except wb.ConfigError as exc:
        out.update(status="refused", error=str(exc).splitlines()[0][:160],
                   wall_s=time.perf_counter() - t0)
        return out
    out["wall_s"] = time.perf_counter() - t0
    if p is None:
        out["status"] = "no plan"
        return out
    out.update(status=p.status, success=bool(p.success), iterations=p.iterations)
    pc = p.stats.get("plan_clearance") or {}
    ex = p.stats.get("exact_clearance") or {}
    out["plan_clearance"] = pc.get("distance", math.nan)
    out["project_exact"] = ex.get("distance", math.nan)
    out["project_pair"] = ex.get("pair", "")
    if p.violations:
        out["error"] = str(p.violations[0]).splitlines()[0][:160]
    t = dense_times(p.mesh, samples)
    q = np.asarray(p.trajectory.dense(t)["q"], float)
    D, W = oracle.distances(q, scene.obstacles)
    o, s = np.unravel_index(int(np.argmin(D)), D.shape)
    out["oracle"] = float(D[o, s])
    out["oracle_at"] = (f"{oracle.names[W[o, s]]} - {_obstacle_name(scene.obstacles[o])} "
                        f"t={t[s]:.3f}")
    out["violates"] = bool(out["success"] and out["oracle"] < scene.margin - TOL)
    # the same oracle on the project's own dense samples (verify.plan_samples): below the
    # margin there too is a geometry disagreement, only between them a sampling gap
    from workbench.collision.verify import plan_samples
    t16, q16 = plan_samples(p)
    out["oracle_own"] = float(oracle.distances(q16, scene.obstacles)[0].min())
    if keep_plan:
        out["plan"] = p
    return out


def summarize(rows: list[dict]) -> dict:
    ok = [r for r in rows if r["success"]]
    refused = [r for r in rows if r["status"] == "refused"]
    failed = {}
    for r in rows:
        if not r["success"] and r["status"] != "refused":
            failed[r["status"]] = failed.get(r["status"], 0) + 1
    times = [r["wall_s"] for r in rows if r["status"] != "refused" and np.isfinite(r["wall_s"])]
    return {"scenes": len(rows), "succeeded": len(ok), "refused": len(refused),
            "failed": failed, "violations": sum(1 for r in ok if r.get("violates")),
            "interesting": sum(1 for r in rows if r["line"] < r["margin"]),
            "median_s": float(np.median(times)) if times else math.nan,
            "max_s": float(np.max(times)) if times else math.nan}


def _f(v, fmt="{:.4g}"):
    return "-" if v is None or (isinstance(v, float) and v != v) else fmt.format(v)


# -- issue 26: named scenes, the targets and the peer ------------------------------------------
#: the targets of issue 26 (s; the verification as a fraction of the plan time)
TARGETS = {"median_run_s": 10.0, "median_plan_s": 5.0, "max_run_s": 60.0, "verify_frac": 0.20}
EXAMPLES = ROOT / "problems" / "collision"
RUN_BLOCK = {"retime": {"path": "plan", "constraints": ["dq", "tau"], "margin": 0.85},
             "track": {"trajectory": "retimed", "controller": "computed_torque", "rate": 1000,
                       "gains": {"kp": 400.0, "kd": 40.0}},
             "checks": {"max_tracking_error": 0.02, "max_tau_ratio": 1.0, "max_defect": 1e-6,
                        "min_clearance": 0.0},
             "report": {"plots": ["joints", "torques", "clearance"]}}


def _arm(robot: str):
    """The arm's model (no obstacles) for the scenes' inverse kinematics."""
    return probe_problem(robot).build_model()


def ik(model, target, q0, iters: int = 200) -> np.ndarray:
    """Joint positions whose tool is at ``target`` (base frame, m): damped least squares on
    the tool position from ``q0``, clipped to the position limits."""
    q = np.asarray(q0, float).copy()
    lo, hi = np.asarray(model.limits.q_lower, float), np.asarray(model.limits.q_upper, float)
    for _ in range(iters):
        e = np.asarray(target, float) - np.asarray(model.fk(q), float).ravel()
        if np.linalg.norm(e) < 1e-5:
            break
        J = np.asarray(model.J(q), float)[:3]
        q = np.clip(q + J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(3), e), lo + 1e-3, hi - 1e-3)
    return q


def _box(name, center, size):
    return {"name": name, "box": {"center": [float(c) for c in center],
                                  "size": [float(s) for s in size]}}


def _capsule(name, a, b, r):
    return {"name": name, "capsule": {"a": [float(x) for x in a], "b": [float(x) for x in b],
                                      "radius": float(r)}}


def named_scenes(seed: int = 0) -> list[tuple[str, dict]]:
    """The scenes of issue 26's kind, each jittered by ``seed`` (a few cm): Panda into a bin,
    through a gate, between the levels of a shelf; UR5 around a pole; UR5 folding to park
    with self-collision. Each a problem mapping: default geometry, the whole pipeline."""
    rng = np.random.default_rng([int(seed), 26])
    j = lambda s=0.02: float(rng.uniform(-s, s))  # noqa: E731
    out = []
    pm = _arm("panda")
    up = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785]
    # Panda bin: from beside the table into an open bin in front (tool 8 cm below its rim)
    bx, by = 0.5 + j(), 0.0 + j()
    q0 = ik(pm, [0.25, 0.45, 0.45], [0.9] + up[1:])
    q1 = ik(pm, [bx, by, 0.14], up)
    walls = [_box("bin +x", [bx + 0.16, by, 0.11], [0.02, 0.34, 0.22]),
             _box("bin -x", [bx - 0.16, by, 0.11], [0.02, 0.34, 0.22]),
             _box("bin +y", [bx, by + 0.16, 0.11], [0.34, 0.02, 0.22]),
             _box("bin -y", [bx, by - 0.16, 0.11], [0.34, 0.02, 0.22])]
    out.append(("panda bin", _scene_dict("panda", q0, q1, 3.0, walls, False)))
    # Panda gate: two posts and a lintel between the start's side and the goal's
    gx = 0.48 + j()
    q0 = ik(pm, [0.3, 0.42, 0.35], [0.9] + up[1:])
    q1 = ik(pm, [0.3, -0.42, 0.35], [-0.9] + up[1:])
    gate = [_capsule("post +y", [gx, 0.16, 0.0], [gx, 0.16, 0.6], 0.025),
            _capsule("post -y", [gx, -0.16, 0.0], [gx, -0.16, 0.6], 0.025),
            _capsule("lintel", [gx, 0.16, 0.6], [gx, -0.16, 0.6], 0.025)]
    out.append(("panda gate", _scene_dict("panda", q0, q1, 3.0, gate, False)))
    # Panda two-level shelf: the hand level, from the lower level to the upper one
    yaw = j(0.05)
    q0 = np.array([yaw, 0.25, 0.0, -2.29, 0.0, 3.5, 0.785])
    q1 = np.array([yaw, -0.25, 0.0, -2.29, 0.0, 3.25, 0.785])
    sx = 0.715 + j(0.01)
    shelf = [_box("shelf board low", [sx, 0.0, 0.17], [0.25, 0.6, 0.02]),
             _box("shelf board mid", [sx, 0.0, 0.45], [0.25, 0.6, 0.02]),
             _box("shelf board top", [sx, 0.0, 0.72], [0.25, 0.6, 0.02]),
             _box("shelf back", [sx + 0.135, 0.0, 0.45], [0.02, 0.6, 0.6])]
    out.append(("panda shelf", _scene_dict("panda", q0, q1, 3.0, shelf, False)))
    # UR5 pole: a pole between the start's side and the goal's
    um = _arm("ur5")
    u0 = [0.9, -1.2, 1.6, -1.9, -1.57, 0.0]
    px = 0.45 + j()
    q0 = ik(um, [0.3, 0.38, 0.25], u0)
    q1 = ik(um, [0.3, -0.38, 0.25], [-0.9] + u0[1:])
    pole = [_capsule("pole", [px, j(), -0.1], [px, 0.0, 1.0], 0.04)]
    out.append(("ur5 pole", _scene_dict("ur5", q0, q1, 3.0, pole, False)))
    # UR5 fold to park (self-collision on): from reaching out to folded, over a box
    q0 = np.array([0.0, -0.6, 0.8, -1.8, -1.57, 0.0])
    q1 = np.array([0.0 + j(0.1), -2.6, 2.5, -1.6, -1.57, 0.0])
    out.append(("ur5 fold (self)", _scene_dict(
        "ur5", q0, q1, 3.0, [_box("crate", [0.45, 0.0, -0.15], [0.3, 0.4, 0.3])], True)))
    return out


def _scene_dict(robot, q0, q1, T, obstacles, self_collision):
    d = scene_dict(robot, q0, q1, T, obstacles, self_collision, 20)
    d["task"]["obstacles"] = [dict(o) for o in obstacles]
    d.update({k: dict(v) for k, v in RUN_BLOCK.items()})
    return d


def _example(name: str) -> tuple[str, dict]:
    import yaml
    path = EXAMPLES / name
    d = yaml.safe_load(path.read_text())
    d["model"]["urdf"] = str((path.parent / d["model"]["urdf"]).resolve())
    return (f"example {path.stem}", d)


def run_workbench(d: dict, folder: Path, timeout: float = 600.0) -> dict:
    """``workbench run`` on the problem mapping ``d`` in a fresh process (what a user waits
    for): whole wall time, the stages' times from metrics.json, success, the true clearance
    (the min_clearance check: coal on the exact geometry), the plan's exact check time and
    the starts."""
    import subprocess
    import yaml
    folder.mkdir(parents=True, exist_ok=True)
    f = folder / "problem.yaml"
    f.write_text(yaml.safe_dump(d, sort_keys=False))
    import resource
    exe = Path(sys.executable).with_name("workbench")
    t0 = time.perf_counter()
    u0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    try:
        cp = subprocess.run([str(exe), "run", str(f), "--out", str(folder / "runs"), "--quiet"],
                            capture_output=True, text=True, timeout=timeout)
        rc, err = cp.returncode, (cp.stderr or cp.stdout).strip().splitlines()
    except subprocess.TimeoutExpired:
        rc, err = 124, [f"timeout after {timeout:g} s"]
    u1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    # the run's own CPU seconds (user + system): on a shared machine the wall time is
    # mostly the other processes' load, the CPU time is the run's work
    cpu = (u1.ru_utime - u0.ru_utime) + (u1.ru_stime - u0.ru_stime)
    out = {"run_s": time.perf_counter() - t0, "run_cpu_s": cpu, "rc": rc,
           "error": err[-1][:140] if err and rc else ""}
    mets = sorted((folder / "runs").glob("**/metrics.json"), key=lambda p: p.stat().st_mtime)
    if not mets:
        return out
    import json
    m = json.loads(mets[-1].read_text())
    times = m.get("times") or {}
    plan = m.get("plan") or {}
    st = plan.get("stats") or {}
    chk = (m.get("checks") or {}).get("min_clearance") or {}
    out.update(status=m.get("status"), plan_s=times.get("plan"), checks_s=times.get("checks"),
               report_s=times.get("report"), exact_s=st.get("exact_check_s"),
               iterations=plan.get("iterations"), objective=plan.get("objective"),
               clearance=chk.get("value"), starts=plan.get("starts") or [],
               plan_status=plan.get("status"), run_dir=str(mets[-1].parent),
               report_clearance_s=(m.get("report_times") or {}).get("clearance"))
    # the verification: the checks stage, the plan's exact check and the report (its
    # clearance plot's own time where metrics has it, else the whole report stage)
    rep = out["report_clearance_s"] if out["report_clearance_s"] is not None else out["report_s"]
    out["verify_s"] = sum(v for v in (out["checks_s"], out["exact_s"], rep) if v is not None)
    return out


# -- the peer: OMPL RRTConnect + shortcutting + toppra (what a MoveIt user gets) -------------
def peer(d: dict, oracle: Oracle, budget_s: float = 5.0, resolution: float = 0.01,
         seed: int = 0) -> dict:
    """RRTConnect (OMPL) on the oracle's exact geometry (a state is valid when every link
    shape is ``min_distance`` from every obstacle; self-collision not checked), OMPL's path
    simplification (shortcutting, then B-spline smoothing), then toppra with the joints'
    speed and acceleration limits, as MoveIt does (the shapes fixed to the base left out, as
    its allowed-collision matrix does for a base on its table): planning time, duration, effort
    ∫ τᵀτ dt (inverse dynamics of the project's model) and the most |τ|/τ_max, and the
    true clearance on 2000 samples."""
    from ompl import base as ob, geometric as og, util as ou
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint
    from workbench.problem import problem_from_dict
    ou.setLogLevel(ou.LOG_WARN)
    try:                                     # reproducible: OMPL's seed, once per process
        ou.RNG.setSeed(int(seed) + 1)
    except Exception:  # noqa: BLE001 - already seeded (its samplers exist): a note, not a stop
        pass
    pr = problem_from_dict(d, path=HERE / "peer.yaml")
    model = pr.build_model()
    lim = model.limits
    margin = float(d["model"].get("collision", {}).get("min_distance", 0.01))
    obstacles = d["task"]["obstacles"]
    qs, qg = np.asarray(d["task"]["start"]["q"], float), np.asarray(d["task"]["goal"]["q"], float)
    n = qs.size
    lo, hi = np.asarray(lim.q_lower, float).copy(), np.asarray(lim.q_upper, float).copy()
    wide = ~np.isfinite(lo) | ~np.isfinite(hi) | (hi - lo > 4 * math.pi)
    lo[wide], hi[wide] = np.minimum(qs, qg)[wide] - math.pi, np.maximum(qs, qg)[wide] + math.pi
    space = ob.RealVectorStateSpace(n)
    b = ob.RealVectorBounds(n)
    for i in range(n):
        b.setLow(i, float(lo[i]))
        b.setHigh(i, float(hi[i]))
    space.setBounds(b)
    ss = og.SimpleSetup(space)

    def clear(Q):
        return oracle.distances(np.asarray(Q, float).reshape(n, -1), obstacles,
                                moving_only=True)[0].min()

    def valid(s):
        return bool(clear([s[i] for i in range(n)]) >= margin)

    for what, q in (("start", qs), ("goal", qg)):
        if clear(q) < margin:
            return {"peer_solved": False, "peer_plan_s": 0.0,
                    "peer_error": f"the {what} is within the margin on the oracle's geometry"}

    ss.setStateValidityChecker(valid)
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(resolution)
    st, gl = space.allocState(), space.allocState()
    for i in range(n):
        st[i], gl[i] = float(qs[i]), float(qg[i])
    ss.setStartAndGoalStates(st, gl)
    ss.setPlanner(og.RRTConnect(si))
    t0 = time.perf_counter()
    solved = bool(ss.solve(budget_s))
    out = {"peer_solved": solved, "peer_plan_s": time.perf_counter() - t0}
    if not solved:
        return out
    ss.simplifySolution(1.0)
    path = ss.getSolutionPath()
    P = np.array([[path.getState(k)[i] for i in range(n)] for k in range(path.getStateCount())])
    t_s = time.perf_counter() - t0
    ss_ = np.linspace(0, 1, P.shape[0])
    spl = ta.SplineInterpolator(ss_, P) if P.shape[0] > 2 else ta.SplineInterpolator(
        ss_, P, bc_type="natural")
    v = np.asarray(lim.dq_max, float)
    a = np.asarray(lim.ddq_max, float)
    cons = [constraint.JointVelocityConstraint(np.column_stack([-v, v]))]
    if np.all(np.isfinite(a)):
        cons.append(constraint.JointAccelerationConstraint(np.column_stack([-a, a])))
    inst = algo.TOPPRA(cons, spl, parametrizer="ParametrizeConstAccel")
    jt = inst.compute_trajectory()
    out["peer_plan_s"] = time.perf_counter() - t0
    out["peer_path_s"] = t_s
    if jt is None:
        out["peer_solved"] = False
        out["peer_error"] = "toppra failed"
        return out
    T = float(jt.duration)
    t = np.linspace(0, T, 2000)
    q, dq, ddq = jt(t).T, jt(t, 1).T, jt(t, 2).T
    tau = np.column_stack([np.asarray(model.inverse_dynamics(q[:, k], dq[:, k], ddq[:, k]),
                                      float).ravel() for k in range(t.size)])
    tmax = np.asarray(lim.tau_max, float)[:, None]
    out.update(peer_T=T, peer_effort=float(np.trapezoid(np.sum(tau**2, axis=0), t)),
               peer_tau_ratio=float(np.max(np.abs(tau) / tmax)),
               peer_clearance=float(clear(q)))
    return out


def plan_effort(run_dir: str) -> tuple[float, float]:
    """(duration, ∫ τᵀτ dt) of the run's retimed motion (the one it executes)."""
    from workbench.trajectory import Trajectory
    f = Path(run_dir) / "retimed.npz"
    if not f.exists():
        return math.nan, math.nan
    tr = Trajectory.load(f)
    return float(tr.duration), float(np.trapezoid(np.sum(np.asarray(tr.tau) ** 2, axis=0), tr.t))


def targets_main(a) -> int:
    import tempfile
    scenes = named_scenes(a.seed) + [_example("panda_shelf.yaml"), _example("ur5_table_edge.yaml")]
    if a.quick or a.only:
        keep = (a.only.split(",") if a.only else ("panda bin", "ur5 pole", "ur5 fold (self)"))
        scenes = [s for s in scenes if s[0] in keep]
    tmp = Path(tempfile.mkdtemp(prefix="wb_scenes_"))
    print(f"# issue 26 scenes, seed {a.seed}: whole `workbench run` per scene (a fresh "
          f"process), and the peer (OMPL RRTConnect + simplify + toppra)")
    print("| scene | peer geom | status | starts (first solve it) | run s (CPU s) | plan s | "
          "verify s | "
          "verify / plan | true clearance mm | T s | effort | peer plan s | peer T s | "
          "peer effort | peer max τ/τmax | peer clearance mm |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    rows = []
    oracles = {}
    for k, (name, d) in enumerate(scenes):
        robot = "panda" if "panda" in d["model"]["urdf"] else "ur5"
        r = ({"run_s": math.nan} if a.peer_only
             else run_workbench(d, tmp / f"s{k}", timeout=a.timeout))
        T, eff = plan_effort(r["run_dir"]) if r.get("run_dir") else (math.nan, math.nan)
        r.update(name=name, T=T, effort=eff)
        if not a.no_peer:
            if robot not in oracles:
                oracles[robot] = Oracle(robot, (), fallback=probe_problem(robot).collision().links)
            try:
                r.update(peer(d, oracles[robot], seed=a.seed))
            except Exception as exc:  # noqa: BLE001 - the peer failing is a row
                r["peer_error"] = f"{type(exc).__name__}: {exc}"[:100]
            r["geom"] = oracles[robot].source
        rows.append(r)
        st = ", ".join(f"{s['start']} {s.get('iterations')}" + ("" if s.get("success") else " x")
                       for s in r.get("starts", []))
        mm = lambda v: _f(v * 1e3 if v is not None else None, "{:.1f}")  # noqa: E731
        frac = (r.get("verify_s") or math.nan) / r["plan_s"] if r.get("plan_s") else math.nan
        print(f"| {name} | {r.get('geom', '-')} | {r.get('status') or r.get('error')} | {st} | "
              f"{_f(r['run_s'], '{:.1f}')} ({_f(r.get('run_cpu_s'), '{:.1f}')}) | "
              f"{_f(r.get('plan_s'), '{:.1f}')} | "
              f"{_f(r.get('verify_s'), '{:.1f}')} | {_f(frac, '{:.2f}')} | "
              f"{mm(r.get('clearance'))} | {_f(T, '{:.2f}')} | {_f(eff, '{:.4g}')} | "
              f"{_f(r.get('peer_plan_s'), '{:.2f}')}"
              + ("" if r.get("peer_solved", True) else
                 f" unsolved ({r.get('peer_error', 'no path in its budget')})")
              + f" | {_f(r.get('peer_T'), '{:.2f}')} | "
              f"{_f(r.get('peer_effort'), '{:.4g}')} | {_f(r.get('peer_tau_ratio'), '{:.2f}')} | "
              f"{mm(r.get('peer_clearance'))} |", flush=True)
    if a.peer_only:
        return 0
    run_s = [r["run_s"] for r in rows]
    plan_s = [r["plan_s"] for r in rows if r.get("plan_s") is not None]
    fr = [r["verify_s"] / r["plan_s"] for r in rows if r.get("plan_s") and r.get("verify_s")]
    ok = sum(1 for r in rows if r.get("status") == "passed")
    med_run, med_plan = float(np.median(run_s)), float(np.median(plan_s)) if plan_s else math.nan
    print(f"\npassed {ok}/{len(rows)}; median whole run {med_run:.1f} s (target <= "
          f"{TARGETS['median_run_s']:g}), median plan {_f(med_plan, '{:.1f}')} s (<= "
          f"{TARGETS['median_plan_s']:g}), slowest run {max(run_s):.1f} s (<= "
          f"{TARGETS['max_run_s']:g}), verification / plan median "
          f"{_f(float(np.median(fr)) if fr else math.nan, '{:.2f}')} "
          f"(<= {TARGETS['verify_frac']:g})")
    met = (med_run <= TARGETS["median_run_s"] and med_plan <= TARGETS["median_plan_s"]
           and max(run_s) <= TARGETS["max_run_s"]
           and bool(fr) and float(np.median(fr)) <= TARGETS["verify_frac"])
    print("targets met" if met else "targets not met")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", default="ur5,panda,ur3")
    ap.add_argument("--scenes", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--intervals", type=int, default=20)
    ap.add_argument("--samples", type=int, default=50, help="oracle samples per interval")
    ap.add_argument("--self-prob", type=float, default=0.3)
    ap.add_argument("--package-dir", action="append", default=[],
                    help="where package:// meshes are (model.collision.package_dirs)")
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--plan-only", action="store_true", default=True)
    g.add_argument("--full", action="store_true", help="the whole pipeline (workbench.run)")
    ap.add_argument("--targets", action="store_true",
                    help="issue 26: the named scenes and the shipped examples, whole runs, the "
                         "targets and the peer")
    ap.add_argument("--quick", action="store_true", help="--targets on 3 scenes")
    ap.add_argument("--no-peer", action="store_true", help="--targets without the peer")
    ap.add_argument("--only", default="", help="--targets: these scenes (comma-separated names)")
    ap.add_argument("--peer-only", action="store_true",
                    help="--targets: the peer alone (no workbench runs)")
    ap.add_argument("--timeout", type=float, default=600.0, help="s per workbench run")
    a = ap.parse_args(argv)
    if a.targets or a.quick:
        return targets_main(a)
    rows = []
    print(f"# seed {a.seed}, N = {a.intervals}, oracle {a.samples} samples / interval")
    print("| robot | # | obstacles | self | T [s] | line [mm] | status | it | time [s] | "
          "plan cl. [mm] | project exact [mm] | oracle own samples [mm] | oracle [mm] | "
          "oracle closest | geom |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for robot in a.robots.split(","):
        oracle = Oracle(robot, a.package_dir,
                        fallback=probe_problem(robot, a.intervals, a.package_dir).collision().links)
        for k in range(a.scenes):
            sc = make_scene(robot, k, a.seed, oracle=oracle, self_prob=a.self_prob,
                            package_dirs=a.package_dir, N=a.intervals)
            r = run_scene(sc, a.intervals, a.samples, oracle, a.package_dir, full=a.full)
            rows.append(r)
            mm = lambda v: _f(v * 1e3 if v is not None else None, "{:.2f}")  # noqa: E731
            flag = " **VIOLATES**" if r.get("violates") else ""
            print(f"| {robot} | {k} | {r['kinds']} | {'y' if r['self'] else 'n'} | "
                  f"{r['T']:g} | {mm(r['line'])} | {r['status']}{flag} | "
                  f"{_f(r['iterations'])} | {_f(r['wall_s'], '{:.1f}')} | "
                  f"{mm(r['plan_clearance'])} | {mm(r['project_exact'])} | {mm(r.get('oracle_own'))} | "
                  f"{mm(r['oracle'])} | "
                  f"{r['oracle_at'] or r['error'][:60]} | {r['geom']} |", flush=True)
    s = summarize(rows)
    print(f"\nscenes {s['scenes']} (line within the margin: {s['interesting']}), succeeded "
          f"{s['succeeded']}, refused {s['refused']}, failed "
          f"{sum(s['failed'].values())} {s['failed'] or ''}")
    print(f"succeeded plans below margin - {TOL:g} m on the oracle: {s['violations']} "
          f"(must be 0)")
    print(f"plan time: median {_f(s['median_s'], '{:.1f}')} s, max {_f(s['max_s'], '{:.1f}')} s")
    return 1 if s["violations"] else 0


if __name__ == "__main__":
    sys.exit(main())
