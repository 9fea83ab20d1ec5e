"""The report's interactive 3-D scene: the robot, its obstacles and its motions, drawn in the
browser by the vendored three.js (``static/three.wb.min.js``, inline in the page: no network).

:func:`scene_data` computes everything in Python and returns plain JSON-able data:

- ``geoms``: the robot's pieces, each ``{"link", "body", "local", "kind", ...}``: placed at
  ``local`` (position, quaternion x y z w) in the frame of body ``body``; ``mesh``
  (index into ``meshes``: vertices (n, 3) and triangles (m, 3), deduplicated, decimated by
  vertex clustering past :data:`MAX_TRIANGLES` per mesh), ``capsule`` / ``cylinder``
  (``r``, ``len``, axis z), ``sphere`` (``r``), ``box`` (``half``); from the links' exact
  collision geometry (:class:`~workbench.collision.geometry.LinkGeometry`.exact: the meshes
  found by the collision search, or the fallback capsules, flagged ``fallback``; a link's
  ``<visual>`` meshes instead where the same search finds them) and the planner's capsules
  (``plan`` True, hidden until asked for); a planar model's capsules from its ``capsules``
  Function;
- ``motions``: per trajectory (plan, retimed, tracked) ``t`` (F,), at most
  :data:`MAX_FRAMES` frames, ``pose``: base64 float32 (F, ``bodies``, 7) (position,
  quaternion x y z w of each body frame in the base frame: a URDF link's from pinocchio's
  forward kinematics, a planar model's capsule from its capsules Function), ``tool``: (F, 3) the tool path, ``warn``: base64 uint8 (F, L), 1 where
  link L is closer than the margin to something at that frame; a model without link
  geometry gets ``chain`` (F, P, 3), the joint points of ``model.link_points``;
- ``obstacles`` (:class:`~workbench.collision.shapes.Shape` as dicts), the contact surface
  (``contact``: point, normal, press point), ``pairs``: the closest approach of each moving
  pair (``checks["min_clearance"]["pairs"]``) with its witness points ``p1``, ``p2`` where
  known; ``events``: the worst-margin instants (the summary's cards) as (label, trajectory,
  t).

:func:`scene_section` writes the ``<section id="scene3d">`` with the data and the scripts.
"""
from __future__ import annotations

import base64
import logging
import math
from importlib import resources
from pathlib import Path
from typing import Mapping

import numpy as np

from ..collision.shapes import Shape
from .markup import esc, script_json
from .scene import link_capsules_at, obstacle_shapes, points_at, tool_positions

log = logging.getLogger(__name__)

MAX_FRAMES = 240            # frames per motion on the page
MAX_TRIANGLES = 4000        # per mesh, after deduplication (vertex clustering beyond)
MAX_PAIRS = 10              # closest moving pairs drawn with their witness segment
WARN_PAIRS = 12             # pairs under their margin measured per frame (warning colour)

__all__ = ["scene_data", "scene_section", "static_text", "MAX_FRAMES"]


def static_text(name: str) -> str:
    """A vendored asset of ``workbench/report/static`` as text (FileNotFoundError when the
    package was installed without it)."""
    return resources.files("workbench.report").joinpath("static", name).read_text("utf-8")


def _b64(a: np.ndarray, dtype) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype=dtype).tobytes()).decode("ascii")


def _r(x, nd=5):
    return [round(float(v), nd) for v in np.asarray(x, float).reshape(-1)]


def _quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a rotation matrix (Shepperd: from its largest of
    trace, R00, R11, R22, so that a half turn keeps its axis's signs)."""
    R = np.asarray(R, float)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > max(R[0, 0], R[1, 1], R[2, 2]):
        s = 2.0 * math.sqrt(1.0 + tr)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, s / 4]
    elif R[0, 0] >= R[1, 1] and R[0, 0] >= R[2, 2]:
        s = 2.0 * math.sqrt(max(1e-300, 1.0 + R[0, 0] - R[1, 1] - R[2, 2]))
        q = [s / 4, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s, (R[2, 1] - R[1, 2]) / s]
    elif R[1, 1] >= R[2, 2]:
        s = 2.0 * math.sqrt(max(1e-300, 1.0 + R[1, 1] - R[0, 0] - R[2, 2]))
        q = [(R[0, 1] + R[1, 0]) / s, s / 4, (R[1, 2] + R[2, 1]) / s, (R[0, 2] - R[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(max(1e-300, 1.0 + R[2, 2] - R[0, 0] - R[1, 1]))
        q = [(R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, s / 4, (R[1, 0] - R[0, 1]) / s]
    q = np.array(q)
    return q / np.linalg.norm(q)


def _frame_z(u) -> np.ndarray:
    u = np.asarray(u, float)
    n = np.linalg.norm(u)
    if n < 1e-12:
        return np.eye(3)
    z = u / n
    a = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(a, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


# -- meshes ------------------------------------------------------------------------------
def mesh_arrays(bvh) -> tuple[np.ndarray, np.ndarray]:
    """(V (n, 3), F (m, 3)) of a coal BVH mesh, vertices merged within 0.1 mm, degenerate
    and repeated triangles dropped, and clustered on a grid until at most
    :data:`MAX_TRIANGLES` remain."""
    V = np.asarray(bvh.vertices(), float).reshape(-1, 3)
    F = np.array([[t[0], t[1], t[2]] for t in (bvh.tri_indices(k) for k in range(bvh.num_tris))],
                 int).reshape(-1, 3)
    return decimate(V, F)


def decimate(V, F, max_triangles: int = MAX_TRIANGLES, cell: float = 1e-4):
    """Vertex clustering: vertices snapped to a grid of ``cell`` (m) merged, degenerate and
    repeated triangles dropped; the cell doubled until at most ``max_triangles`` remain."""
    V, F = np.asarray(V, float), np.asarray(F, int)
    while True:
        key = np.round(V / cell).astype(np.int64)
        _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
        inv = inv.reshape(-1)
        G = inv[F]
        ok = (G[:, 0] != G[:, 1]) & (G[:, 1] != G[:, 2]) & (G[:, 0] != G[:, 2])
        G = G[ok]
        _, keep = np.unique(np.sort(G, axis=1), axis=0, return_index=True)
        G = G[np.sort(keep)]
        if len(G) <= max_triangles or cell > 1.0:
            used, G = np.unique(G, return_inverse=True)
            return V[first][used], G.reshape(-1, 3)
        cell *= 2


# -- the robot's pieces and their poses ----------------------------------------------------
def _pieces(cm):
    """[(link index, geom dict, (R, p) in the body frame)] of the links' exact geometry."""
    out, meshes = [], []
    for li, lk in enumerate(cm.links):
        Rl, pl = (np.asarray(x, float) for x in (lk.frame if lk.frame else (np.eye(3), 0 * np.ones(3))))
        for pc in lk.exact:
            g = {"link": li}
            if pc.kind == "mesh":
                try:
                    V, F = mesh_arrays(pc.mesh)
                except Exception as exc:        # noqa: BLE001 - drawn as its hull's box
                    log.warning("mesh %s not drawn: %s", pc.path, exc)
                    continue
                g.update(kind="mesh", mesh=len(meshes))
                meshes.append({"v": _r(V, 4), "f": [int(i) for i in F.reshape(-1)]})
            elif pc.kind in ("capsule", "cylinder"):
                g.update(kind=pc.kind, r=round(float(pc.radius), 5), len=round(float(pc.length), 5))
            elif pc.kind == "sphere":
                g.update(kind="sphere", r=round(float(pc.radius), 5))
            elif pc.kind == "box":
                g.update(kind="box", half=_r(pc.half))
            else:
                continue
            out.append((li, g, (np.asarray(pc.R, float), np.asarray(pc.p, float))))
    return out, meshes


def _visual_pieces(cm, package_dirs=(), problem_dir=None):
    """[(link index, geom dict, (R, p) in the body frame)] and the meshes of the links'
    ``<visual>`` meshes found by the collision geometry's search
    (:func:`~workbench.collision.geometry.search_dirs`, :func:`resolve_mesh`); links
    without one: an empty list for them (``{link index: []}`` is not returned)."""
    import xml.etree.ElementTree as ET

    import coal

    from ..collision.geometry import _origin, resolve_mesh, search_dirs
    try:
        root = ET.parse(str(cm.urdf)).getroot()
    except (ET.ParseError, OSError, TypeError):
        return {}, []
    dirs = search_dirs(package_dirs, problem_dir)
    urdf_dir = str(Path(cm.urdf).parent)
    index = {lk.name: li for li, lk in enumerate(cm.links)}
    found, meshes, loader = {}, [], coal.MeshLoader()
    for le in root.findall("link"):
        li = index.get(le.get("name"))
        if li is None:
            continue
        Rf, pf = (np.asarray(x, float) for x in cm.links[li].frame)
        for ve in le.findall("visual"):
            g = ve.find("geometry")
            m = None if g is None else g.find("mesh")
            if m is None:
                continue
            path, _ = resolve_mesh(m.get("filename") or "", urdf_dir, dirs)
            if path is None:
                continue
            try:
                R, p = _origin(ve, "visual")
                scale = np.array([float(x) for x in (m.get("scale") or "1 1 1").split()], float)
                V, F = mesh_arrays(loader.load(path, scale if scale.size == 3 else np.ones(3)))
            except Exception as exc:            # noqa: BLE001 - the collision geometry then
                log.warning("visual mesh %s not drawn: %s", path, exc)
                continue
            found.setdefault(li, []).append(
                ({"link": li, "kind": "mesh", "mesh": len(meshes)}, (Rf @ R, pf + Rf @ p)))
            meshes.append({"v": _r(V, 4), "f": [int(i) for i in F.reshape(-1)]})
    return found, meshes


def _with_visuals(cm, pieces, meshes, problem):
    """The pieces with each link's visual meshes in place of its collision geometry where
    the search finds them; and the number of links drawn from visual meshes."""
    spec = getattr(getattr(problem, "model", None), "collision", None)
    try:
        vis, vmeshes = _visual_pieces(cm, tuple(getattr(spec, "package_dirs", None) or ()),
                                      getattr(problem, "base_dir", None))
    except Exception as exc:                    # noqa: BLE001 - the collision geometry
        log.warning("visual meshes not read: %s", exc)
        return pieces, meshes, 0
    if not vis:
        return pieces, meshes, 0
    out, new = [], []
    for li, g, Rp in pieces:
        if li in vis:
            continue
        if g["kind"] == "mesh":
            new.append(meshes[g["mesh"]])
            g = dict(g, mesh=len(new) - 1)
        out.append((li, g, Rp))
    for li, items in vis.items():
        for g, Rp in items:
            new.append(vmeshes[g["mesh"]])
            out.append((li, dict(g, mesh=len(new) - 1, visual=True), Rp))
    return out, new, len(vis)


def _urdf_poses(cm, Q) -> np.ndarray:
    """(F, L, 7) base-frame poses of the links' body frames at the configurations Q (nq, F)
    (a link rigid to the base: the base frame)."""
    import pinocchio as pin

    from ..collision.geometry import pin_configuration
    pm, base_M = cm.pinocchio()
    data = pm.createData()
    bMo = base_M.inverse()
    out = np.zeros((Q.shape[1], len(cm.links), 7))
    out[:, :, 6] = 1.0
    for k in range(Q.shape[1]):
        pin.forwardKinematics(pm, data, pin_configuration(pm, Q[:, k]))
        for li, lk in enumerate(cm.links):
            if lk.body < 0:
                continue
            M = bMo * data.oMi[lk.body + 1]
            out[k, li, :3] = M.translation
            out[k, li, 3:] = _quat(M.rotation)
    return out


def _local(R, p) -> list:
    """A pose (position, quaternion x y z w) as the page reads it."""
    return _r(p, 6) + _r(_quat(R), 7)


def _plan_capsules(cm) -> list:
    """The planner's capsules of each link (body frame) as geoms, ``plan`` True."""
    out = []
    for li, lk in enumerate(cm.links):
        for a, b, r in lk.plan:
            a, b = np.asarray(a, float), np.asarray(b, float)
            out.append({"link": li, "body": li, "kind": "capsule", "r": round(float(r), 5),
                        "len": round(float(np.linalg.norm(b - a)), 5), "plan": True,
                        "fallback": False, "local": _local(_frame_z(b - a), 0.5 * (a + b))})
    return out


def _capsule_poses(A, B) -> np.ndarray:
    """(F, k, 7) poses of capsules (axis z, centred) from their ends A, B (F, 3, k)."""
    F, _, k = A.shape
    out = np.zeros((F, k, 7))
    for f in range(F):
        for j in range(k):
            out[f, j, :3] = 0.5 * (A[f, :, j] + B[f, :, j])
            out[f, j, 3:] = _quat(_frame_z(B[f, :, j] - A[f, :, j]))
    return out


def _frames(traj, n=MAX_FRAMES):
    t = np.asarray(traj.t, float)
    q = np.asarray(traj.q, float).reshape(-1, t.size)
    if t.size > n:
        idx = np.unique(np.linspace(0, t.size - 1, n).round().astype(int))
        t, q = t[idx], q[:, idx]
    return t, q


def _lift3(P: np.ndarray) -> np.ndarray:
    """(3, K) from (2 or 3, K)."""
    P = np.asarray(P, float)
    if P.shape[0] == 2:
        P = np.vstack([P, np.zeros((1, P.shape[1]))])
    return P[:3]


def _q_at(traj, t: float) -> np.ndarray:
    tt = np.asarray(traj.t, float)
    q = np.asarray(traj.q, float).reshape(-1, tt.size)
    return np.array([np.interp(t, tt, row) for row in q])


# -- obstacles ------------------------------------------------------------------------------
def shape_dict(s: Shape, planar: bool = False) -> dict:
    """An obstacle as the page draws it (a planar box's depth cut to 0.1 m)."""
    d = {"kind": s.kind, "name": s.name}
    if s.kind == "sphere":
        d.update(c=_r(s.center), r=round(s.radius, 5))
    elif s.kind == "box":
        half = np.array(s.half, float)
        if planar:
            half[2] = min(half[2], 0.05)
        d.update(c=_r(s.center), half=_r(half), q=_r(_quat(s.R), 6))
    elif s.kind == "capsule":
        d.update(a=_r(s.a), b=_r(s.b), r=round(s.radius, 5))
    elif s.kind == "cylinder":
        d.update(c=_r(s.center), q=_r(_quat(s.R), 6), r=round(s.radius, 5),
                 len=round(s.length, 5))
    elif s.kind == "halfspace":
        d.update(n=_r(s.normal), offset=round(s.offset, 6))
    return d


# -- pairs: witnesses, per-frame distances ----------------------------------------------------
def _pair_distance(sc, q, a: str, b: str):
    """(signed distance, p1, p2) of the pair (link a, link or obstacle b) at q on the exact
    scene ``sc``: the shape pair that comes closest, its nearest points in the base frame
    (coal's, as :meth:`ExactScene._witness`); None when the scene has no such pair."""
    group = next((g for g in sc.groups if g[0] == a and g[1] == b), None)
    if group is None or not group[3]:
        return None
    q = np.asarray(q, float)
    best = (np.inf, None, None)
    if sc.cm.kind == "urdf":
        import pinocchio as pin

        from ..collision.geometry import pin_configuration
        sc._placed = None                  # the placements below are not a sample's
        sc._placements_pin(pin_configuration(sc.pm, q))
        for sp in group[3]:
            res = pin.computeDistance(sc.gm, sc.gdata, sc.shape_pairs.index(sp))
            if res.min_distance < best[0]:
                best = (float(res.min_distance),
                        sc._bMo.act(np.asarray(res.getNearestPoint1())),
                        sc._bMo.act(np.asarray(res.getNearestPoint2())))
    else:
        import coal
        A, B = sc._planar_poses(q.reshape(-1, 1))
        geo = sc._planar_geometry(A[:, :, 0], B[:, :, 0])
        for gi, gj in group[3]:
            res = coal.DistanceResult()
            (g1, T1), (g2, T2) = geo[gi], geo[gj]
            d = coal.distance(g1, T1, g2, T2, coal.DistanceRequest(), res)
            if d < best[0]:
                best = (float(d), np.asarray(res.getNearestPoint1()),
                        np.asarray(res.getNearestPoint2()))
    return None if best[1] is None else best


def _witness_of(col, pair, trajs, sc):
    """(p1, p2, where): the closest points of a moving pair at its closest approach: the
    verdict's own witness (``col.last_clearances``) where it has it, else measured once at
    the pair's time on its trajectory."""
    last = (getattr(col, "last_clearances", None) or {}).get(pair.get("trajectory"))
    for pc in getattr(last, "pairs", None) or []:
        if pc.a == pair["a"] and pc.b == pair["b"] and pc.witness[0] is not None:
            return np.asarray(pc.witness[0], float), np.asarray(pc.witness[1], float), "verdict"
    tr = trajs.get(pair.get("trajectory"))
    if sc is None or tr is None or not np.isfinite(pair.get("t", np.nan)):
        return None
    res = _pair_distance(sc, _q_at(tr, float(pair["t"])), pair["a"], pair["b"])
    return None if res is None else (res[1], res[2], "measured")


# -- the page's data ------------------------------------------------------------------------------
def scene_data(problem, model, trajs: Mapping, checks: Mapping | None = None,
               collision=None, margins_cards=None) -> dict | None:
    """The scene's data (see the module docstring), or None when no trajectory has
    joint positions. ``collision``: the links' CollisionModel; ``margins_cards``: the
    summary's worst-margin cards (``summary.worst_margins``)."""
    trajs = {k: v for k, v in (trajs or {}).items() if v is not None and k in
             ("plan", "retimed", "tracked")}
    if not trajs:
        return None
    col = problem.collision() if problem is not None and hasattr(problem, "collision") else None
    cm = collision if collision is not None else getattr(col, "links", None)
    task = getattr(problem, "task", None)
    tool_dim = None
    try:
        first = next(iter(trajs.values()))
        p0 = tool_positions(model, np.asarray(first.q, float)[:, :1])
        tool_dim = None if p0 is None else p0.shape[0]
    except Exception:                    # noqa: BLE001 - no tool on the page
        pass
    planar = (cm is not None and getattr(cm, "dim", 3) == 2) or tool_dim == 2
    out = {"planar": bool(planar), "links": [], "geoms": [], "meshes": [], "motions": {},
           "obstacles": [], "pairs": [], "events": [], "notes": [], "geometry": "none"}
    pieces = []
    if cm is not None:
        out["links"] = [{"name": lk.name, "fallback": bool(lk.fallback)} for lk in cm.links]
        if getattr(cm, "kind", "") == "urdf":
            pieces, out["meshes"] = _pieces(cm)
            pieces, out["meshes"], n_vis = _with_visuals(cm, pieces, out["meshes"], problem)
            out["geoms"] = [dict(g, body=li, local=_local(R, p)) for li, g, (R, p) in pieces]
            for g in out["geoms"]:
                g["fallback"] = bool(cm.links[g["link"]].fallback) and not g.get("visual")
            out["geoms"] += _plan_capsules(cm)
            meshes = any(g["kind"] == "mesh" for g in out["geoms"])
            out["geometry"] = ("visual meshes" if n_vis == len(cm.links) else
                               "visual and collision meshes" if n_vis else
                               "collision meshes" if meshes else "collision shapes")
        else:
            radii = np.asarray(cm.radii, float).reshape(-1)
            out["geoms"] = [{"link": int(o), "body": j, "kind": "capsule",
                             "r": round(float(r), 5), "len": 0.0, "fallback": False,
                             "local": [0, 0, 0, 0, 0, 0, 1]}
                            for j, (o, r) in enumerate(zip(cm.owner, radii))]
            out["geometry"] = "capsules"
        fb = [lk.name for lk in cm.links if lk.fallback]
        if fb:
            out["notes"].append("fallback capsules (no mesh found) for " + ", ".join(fb))
    # the motions
    for name, tr in trajs.items():
        t, Q = _frames(tr)
        if not np.all(np.isfinite(Q)):
            out["notes"].append(f"{name}: not finite, not drawn")
            continue
        m = {"t": _r(t, 5)}
        if cm is not None and getattr(cm, "kind", "") == "urdf" and out["geoms"]:
            P = _urdf_poses(cm, Q)
        elif cm is not None:
            A, B, _ = link_capsules_at(cm, Q)
            P = _capsule_poses(A, B)
            for j, g in enumerate(out["geoms"]):
                g["len"] = round(float(np.linalg.norm(B[0, :, j] - A[0, :, j])), 5)
        else:
            P = None
            pts = points_at(model, Q)
            if pts is not None:
                ch = np.stack([_lift3(pts[k]) for k in range(pts.shape[0])]).transpose(0, 2, 1)
                m["chain"] = _b64(ch, np.float32)
                m["chain_n"] = int(ch.shape[1])
        if P is not None:
            m["pose"] = _b64(P, np.float32)
            out["bodies"] = int(P.shape[1])
        tp = tool_positions(model, Q) if tool_dim else None
        if tp is not None:
            m["tool"] = _b64(_lift3(tp).T, np.float32)
        out["motions"][name] = m
    if not out["motions"]:
        return None
    if cm is None and not any("chain" in m for m in out["motions"].values()):
        if not any("tool" in m for m in out["motions"].values()):
            return None
        out["notes"].append("the model gives neither link geometry nor joint points: the tool "
                            "path alone")
    # obstacles, contact
    shapes = obstacle_shapes(task) if task is not None else []
    out["obstacles"] = [shape_dict(s, planar) for s in shapes]
    contact = getattr(task, "contact", None) if task is not None else None
    if contact is not None:
        press = getattr(contact, "press", None)
        out["contact"] = {"point": _r(_lift3(np.reshape(contact.surface.point, (-1, 1)))[:, 0]),
                          "normal": _r(_lift3(np.reshape(contact.surface.normal, (-1, 1)))[:, 0]),
                          "press": None if press is None or press.at is None else
                          _r(_lift3(np.reshape(press.at, (-1, 1)))[:, 0]),
                          "force": None if press is None else float(press.force)}
    # pairs: witnesses and the warning colour
    clearance = (checks or {}).get("min_clearance") or {}
    rows = [r for r in clearance.get("pairs") or [] if isinstance(r, Mapping)
            and r.get("status") == "moving"]
    rows.sort(key=lambda r: float(r.get("min", np.inf)))
    if clearance and "pairs" not in clearance:
        out["notes"].append("the clearance verdict has no per-pair records (a run saved "
                            "before them): no closest-pair segments")
    sc = None
    if col is not None and getattr(col, "links", None) is not None:
        try:
            from ..collision.verify import exact_scene
            sc = exact_scene(col, model)
        except Exception as exc:          # noqa: BLE001 - no witness segments then
            log.warning("exact scene for the 3-D view failed: %s", exc)
    no_witness = []
    names = [lk["name"] for lk in out["links"]]
    for r in rows[:MAX_PAIRS]:
        rec = {"a": r["a"], "b": r["b"], "kind": r.get("kind", ""), "d": float(r["min"]),
               "t": float(r.get("t", np.nan)), "trajectory": r.get("trajectory", ""),
               "margin": float(r.get("margin", 0.0))}
        w = None
        if r.get("kind") != "tool":
            try:
                w = _witness_of(col, r, trajs, sc) if col is not None else None
            except Exception as exc:      # noqa: BLE001 - the segment is left out, said so
                log.warning("witness of %s – %s failed: %s", r["a"], r["b"], exc)
        if w is not None:
            rec["p1"], rec["p2"], rec["witness"] = _r(w[0]), _r(w[1]), w[2]
        else:
            no_witness.append(f"{r['a']} – {r['b']}")
        out["pairs"].append(rec)
    if no_witness:
        out["notes"].append("no closest points known for " + ", ".join(no_witness)
                            + " (no segment drawn)")
    _warnings(out, rows, trajs, sc, names)
    # the worst instants
    for c in margins_cards or []:
        t = c.get("t")
        if t is None or not np.isfinite(float(t)) or c.get("trajectory") not in out["motions"]:
            continue
        out["events"].append({"label": f"{c.get('title')}: {c.get('value')}"
                              + (f" ({c['joint']})" if c.get("joint") else ""),
                              "trajectory": c["trajectory"], "t": float(t)})
    if rows and rows[0].get("trajectory") in out["motions"]:
        r = rows[0]
        label = f"closest pair: {r['a']} – {r['b']} {1e3 * float(r['min']):.1f} mm"
        if not any(e["label"].startswith("closest") for e in out["events"]):
            out["events"].append({"label": label, "trajectory": r["trajectory"],
                                  "t": float(r.get("t", 0.0))})
    return out


def _warnings(out, rows, trajs, sc, names):
    """``warn`` per motion: links under their pair's margin at each frame (the pairs whose
    closest approach is under the margin, measured on the frames drawn)."""
    if sc is None or not names:
        return
    under = [r for r in rows if float(r.get("min", np.inf)) < float(r.get("margin", 0.0))
             and r.get("kind") != "tool"][:WARN_PAIRS]
    if not under:
        return
    for name, m in out["motions"].items():
        t, Q = _frames(trajs[name])
        flags = np.zeros((t.size, len(names)), np.uint8)
        for r in under:
            for k in range(t.size):
                try:
                    res = _pair_distance(sc, Q[:, k], r["a"], r["b"])
                except Exception:             # noqa: BLE001
                    res = None
                if res is not None and res[0] < float(r["margin"]):
                    for n in (r["a"], r["b"]):
                        if n in names:
                            flags[k, names.index(n)] = 1
        m["warn"] = _b64(flags, np.uint8)


# -- the section -------------------------------------------------------------------------------
def _finite(obj):
    """NaN/inf replaced by None (JSON has no NaN)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def scene_section(data: dict | None) -> str:
    """``<section id="scene3d">``: the canvas, the controls and the scripts (three.js inline,
    then the scene's data and :data:`SCENE_JS`); empty without data."""
    if not data:
        return ""
    lib = static_text("three.wb.min.js")
    js = static_text("scene3d.js")
    notes = "".join(f"<li>{esc(n)}</li>" for n in data.get("notes", []))
    what = {"visual meshes": "the links' visual meshes (found by the collision search)",
            "visual and collision meshes": "the links' visual meshes where the collision "
                                           "search finds them, else their collision geometry",
            "collision meshes": "the links' collision meshes (found by the collision search; "
                                "no visual mesh found)",
            "collision shapes": "the links' collision shapes",
            "capsules": "the links' collision capsules (planar model)",
            "none": "the model's joint points (no link geometry)"}[data.get("geometry", "none")]
    if any(g.get("fallback") for g in data.get("geoms", [])):
        what += "; orange: fallback capsules, not the true geometry"
    return f"""<section id="scene3d"><h2>3-D scene</h2>
<p class="muted">The robot drawn from {esc(what)}; obstacles grey, the start and goal as ghosts,
the tool path as a trail; a link closer than the margin turns red at the frames it is.
Drag to orbit, right-drag to pan, wheel to zoom.</p>
<div class="s3d-controls">
<label>motion <select id="s3d-motion"></select></label>
<button type="button" id="s3d-play">play</button>
<label>speed <select id="s3d-speed"><option>0.25</option><option>0.5</option>
<option selected>1</option><option>2</option><option>4</option></select></label>
<input type="range" id="s3d-slider" min="0" max="0" value="0" step="1">
<span id="s3d-time">t = 0 s</span>
<label><input type="checkbox" id="s3d-caps"> the planner's capsules</label></div>
<div class="s3d-controls" id="s3d-events"></div>
<div id="s3d-view"><canvas id="s3d-canvas" width="960" height="560"></canvas>
<div id="s3d-labels"></div></div>
<ul class="s3d-pairs" id="s3d-pairs"></ul>
{f'<ul class="muted">{notes}</ul>' if notes else ''}
<script id="s3d-data" type="application/json">{script_json(_finite(data), default=float)}</script>
<script>/*! three.js 0.188.0, (c) 2010-2026 three.js authors, MIT licence (workbench/report/static/three.LICENSE) */
{lib}</script>
<script>{js}</script>
</section>"""


SCENE_CSS = """
#scene3d .s3d-controls { display:flex; flex-wrap:wrap; gap:10px; align-items:center; margin:6px 0; }
#scene3d #s3d-slider { flex:1 1 300px; }
#scene3d #s3d-events button { font-size:12px; }
#s3d-view { position:relative; width:100%; max-width:960px; border:1px solid var(--line);
            border-radius:6px; overflow:hidden; background:#f4f6f9; }
#s3d-canvas { display:block; width:100%; height:auto; }
#s3d-labels { position:absolute; left:0; top:0; pointer-events:none; }
#s3d-labels span { position:absolute; font-size:12px; background:rgba(255,255,255,.85);
                   border:1px solid #d7dce3; border-radius:3px; padding:0 3px; white-space:nowrap; }
ul.s3d-pairs { font-size:13px; columns:2; }
"""
