"""Link geometry of a model: what the planner keeps apart (capsules) and what the exact check
measures (coal shapes).

Where the geometry comes from, per link, in order of preference:

* a user override in ``model.collision.links`` (``{capsule: {radius, a?, b?}}`` or ``{sphere:
  {radius, center?}}``, in the link's frame) for the plan; the exact check keeps the URDF's own
  shapes when they can be loaded, else uses the user's;
* the URDF's ``<collision>`` primitives as given for the exact check, with an enclosing capsule
  for the plan: a sphere and a ``<capsule radius length>`` (coal's convention: ``length`` is the
  cylinder part, along the shape's z) are themselves; a cylinder (radius rho, length L) is
  enclosed by the capsule of radius rho on its axis from -L/2 to L/2; a box (half extents
  h1 <= h2 <= h3) by the capsule along its longest axis from -h3 to h3 of radius
  sqrt(h1^2 + h2^2) (every corner lies on the capsule's surface, the box is their hull);
* a ``<collision>`` mesh that can be found (:func:`resolve_mesh`): loaded with coal for the
  exact check and, for the plan, enclosed by at most ``model.collision.pieces`` (default
  :data:`DEFAULT_PIECES`) capsules fitted to its triangles (:func:`.fit.fit_capsules`: every
  triangle inside one of them, so the capsules' distance is a lower bound of the mesh's),
  with the fit's over-estimate kept per link (:attr:`LinkGeometry.fit`);
* otherwise (a mesh not found or unreadable, or a link with mass and no ``<collision>``
  between two joints) a capsule of radius ``model.collision.radius`` (0.05 m) from the link's
  origin to each child joint's origin (a last link: to the tool frame when it is on the same
  body, else a sphere at the origin), with a note naming the link, the file and the paths
  searched.

Builtin planar models (no URDF) get one capsule per link between consecutive points of
``model.link_points`` (lifted to z = 0), radius ``model.collision.radius`` when a collision
section is given, else 0 (the segments).
"""
from __future__ import annotations

import difflib
import os
import site
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import casadi as ca
import numpy as np

from ..errors import ConfigError

#: fallback capsule radius (m) when ``model.collision.radius`` is not given
DEFAULT_RADIUS = 0.05

#: capsules fitted to each collision mesh when ``model.collision.pieces`` is not given: one
#: (measured on problems/collision: two pieces tighten 6 of 17 meshes by 5-14 mm, but the
#: plans took 1.6x (UR5) and 2.4x (Panda) as long, with the same true clearance)
DEFAULT_PIECES = 1

PLAN_KEYS = ("links", "ignore", "self", "min_distance", "radius", "package_dirs", "pieces")

__all__ = ["CollisionModel", "LinkGeometry", "Piece", "collision_model", "enclosing_capsule",
           "resolve_mesh", "DEFAULT_RADIUS"]


# -- small geometry helpers ------------------------------------------------------------------
def _rpy(r, p, y) -> np.ndarray:
    from ..models.bodies import _rpy as rpy
    return rpy(r, p, y)


def _frame_z(axis) -> np.ndarray:
    """A rotation whose z column is the unit ``axis``."""
    from .shapes import frame_from_axis
    return frame_from_axis(axis)


def enclosing_capsule(V) -> tuple[np.ndarray, np.ndarray, float]:
    """A capsule (a, b, r) holding every point of ``V`` (m, 3), so the convex hull of the points.

    Axis: the principal direction u of the points (PCA about the centroid c). Radius r = the
    largest distance d_i from the axis line (plus 1e-12 relative round-off room). With t_i the
    axial coordinate, the segment is [t0, t1], t1 = max_i(t_i - sqrt(r^2 - d_i^2)),
    t0 = min_i(t_i + sqrt(r^2 - d_i^2)): a point beyond an end is within r of it exactly when
    those inequalities hold. When t0 > t1 every point is within r of any axis point between
    them: a sphere (a = b) at the middle.
    """
    V = np.asarray(V, float).reshape(-1, 3)
    if V.shape[0] == 0:
        raise ValueError("no vertices")
    c = V.mean(axis=0)
    X = V - c
    if V.shape[0] > 1 and np.any(X):
        _, _, Wt = np.linalg.svd(X, full_matrices=False)
        u = Wt[0]
    else:
        u = np.array([0.0, 0.0, 1.0])
    return _capsule_on_axis(V, c, u)


def _capsule_on_axis(V, c, u):
    t = (V - c) @ u
    radial = (V - c) - np.outer(t, u)
    d = np.linalg.norm(radial, axis=1)
    scale = max(float(np.max(np.abs(V - c))), 1e-300)
    r = float(d.max()) * (1 + 1e-12) + 1e-12 * scale
    s = np.sqrt(np.maximum(r * r - d * d, 0.0))
    t1 = float(np.max(t - s))
    t0 = float(np.min(t + s))
    if t0 > t1:
        tm = 0.5 * (t0 + t1)
        p = c + tm * u
        return p.copy(), p.copy(), r
    return c + t0 * u, c + t1 * u, r


def _box_corners(half) -> np.ndarray:
    s = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    return s * np.asarray(half, float)


# -- what the exact check measures ---------------------------------------------------------
@dataclass
class Piece:
    """One exact shape of a link, placed in its body's frame.

    ``kind``: sphere | box | cylinder | capsule | mesh. ``R``, ``p``: the shape frame in the
    body frame (a capsule/cylinder's axis is its z; a mesh's vertices are in its frame).
    sphere: ``radius``; box: ``half``; cylinder: ``radius``, ``length``; capsule: ``radius``,
    ``length`` (the segment, coal's ``lz``); mesh: ``path``, ``scale``, ``mesh`` (coal BVH).
    """

    kind: str
    R: np.ndarray
    p: np.ndarray
    radius: float = 0.0
    half: np.ndarray = field(default_factory=lambda: np.zeros(3))
    length: float = 0.0
    path: str = ""
    scale: np.ndarray = field(default_factory=lambda: np.ones(3))
    mesh: Any = None

    def geometry(self):
        """The coal collision geometry (in the shape frame)."""
        import coal
        if self.kind == "sphere":
            return coal.Sphere(self.radius)
        if self.kind == "box":
            return coal.Box(*(2 * self.half))
        if self.kind == "cylinder":
            return coal.Cylinder(self.radius, self.length)
        if self.kind == "capsule":
            if self.length <= 0:
                return coal.Sphere(self.radius)
            return coal.Capsule(self.radius, self.length)
        if self.kind == "mesh":
            return self.mesh
        raise ValueError(self.kind)

    def describe(self) -> str:
        if self.kind == "sphere":
            return f"sphere r={self.radius:.3g}"
        if self.kind == "box":
            return "box " + "x".join(f"{2 * h:.3g}" for h in self.half)
        if self.kind == "cylinder":
            return f"cylinder r={self.radius:.3g} l={self.length:.3g}"
        if self.kind == "capsule":
            return f"capsule r={self.radius:.3g} l={self.length:.3g}"
        n = getattr(self.mesh, "num_vertices", "?")
        return f"mesh {os.path.basename(self.path)} ({n} vertices)"

    @staticmethod
    def capsule(a, b, r) -> "Piece":
        a, b = np.asarray(a, float), np.asarray(b, float)
        L = float(np.linalg.norm(b - a))
        R = _frame_z(b - a) if L > 1e-12 else np.eye(3)
        return Piece("capsule", R, 0.5 * (a + b), radius=float(r), length=L)


# -- a link ----------------------------------------------------------------------------------
Capsule = tuple  # (a (3,), b (3,), r): segment ends in the body frame and the radius


@dataclass
class LinkGeometry:
    """One link's geometry.

    ``name``: the URDF link (``link1``, ... for a planar model). ``body``: its chain body (-1:
    the base). ``plan``: its capsules ``(a, b, r)`` in the body frame. ``exact``: what coal
    checks (:class:`Piece` list, body frame). ``source``: where the geometry came from.
    ``frame``: ``(R, p)``, the link frame in the body frame. ``fallback``: the exact geometry
    is (or includes) a stand-in (a fallback capsule: a mesh not found, no ``<collision>``;
    or the user's capsule where the mesh was not found). ``fit``: for a link whose plan
    capsules are fitted to meshes, ``{"pieces": k, "over_estimate": e (m), "single": e1
    (m)}``: the largest distance from the capsules' surface to the mesh (the plan's
    distance is at most that much below the mesh's), and the same for one capsule fitted
    to the vertices (:func:`enclosing_capsule`), for comparison.
    """

    name: str
    body: int
    plan: list
    exact: list
    source: str
    frame: tuple = field(default_factory=lambda: (np.eye(3), np.zeros(3)))
    fallback: bool = False
    fit: dict | None = None


# -- the model's geometry --------------------------------------------------------------------
@dataclass
class CollisionModel:
    """Link geometry of a model (see the module docstring).

    ``capsules``: Function q (nq,) -> A (3, k), B (3, k), the k plan capsules' segment ends in
    the base frame; ``radii`` (k,); ``owner`` (k,) capsule -> link index; ``self_pairs``: link
    index pairs to keep apart; ``ignored``: (link a, link b, reason) pairs left out;
    ``notes``: every fallback taken; ``dim``: 2 (planar) or 3.
    Extra: ``kind`` ("urdf" | "planar"), ``urdf`` (path), ``base`` (the base link or None),
    ``lock``, ``neutral`` (q of the model's neutral configuration).

    :attr:`fallback_links`: the links whose exact geometry is a stand-in (never "true
    geometry"); :attr:`fixed_links`: the links rigid to the base (their pose does not depend
    on q); :meth:`fit_metrics`: the mesh fit's over-estimate per link.
    """

    links: list
    capsules: ca.Function
    radii: np.ndarray
    owner: list
    self_pairs: list
    ignored: list
    notes: list
    dim: int
    kind: str = "urdf"
    urdf: str | None = None
    base: str | None = None
    lock: dict = field(default_factory=dict)
    neutral: np.ndarray | None = None
    self_enabled: bool = True

    def pinocchio(self):
        """The (reduced) pinocchio model of the URDF, its joints in the chain's order, and
        the base link's placement in pinocchio's universe (``pin.SE3``)."""
        import pinocchio as pin

        from ..models.urdf import _lock, frame_of, pin_model
        if self.kind != "urdf":
            raise ValueError("a planar model has no pinocchio model")
        pm = _lock(pin_model(self.urdf), self.lock)
        base_M = pin.SE3.Identity()
        if self.base is not None:
            base_M = frame_of(pm, self.base).placement
        return pm, base_M

    @property
    def names(self) -> list[str]:
        return [lk.name for lk in self.links]

    @property
    def fallback_links(self) -> list[str]:
        """The links whose exact geometry is a fallback capsule (a mesh not found or
        unreadable, a link with mass and no ``<collision>``), or the user's capsule where the
        mesh was not found: what the exact check measures there is not the true geometry."""
        return [lk.name for lk in self.links if lk.fallback]

    @property
    def fixed_links(self) -> set[str]:
        """The links rigid to the base (chain body -1: the base link and what is welded to
        it, locked joints included): their pose does not depend on q, so a pair of one of
        them with an obstacle (or of two of them) has the same distance at every q."""
        if self.kind != "urdf":
            return set()
        return {lk.name for lk in self.links if lk.body < 0}

    def fit_metrics(self) -> dict:
        """``{link: {"pieces", "over_estimate" (m), "single" (m)}}`` for the links whose plan
        capsules are fitted to meshes (see :class:`LinkGeometry`)."""
        return {lk.name: dict(lk.fit) for lk in self.links if lk.fit}

    def link_index(self, name: str) -> int:
        return self.names.index(name)

    def ends(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Numeric A, B (3, k) at one configuration ``q`` (nq,)."""
        A, B = self.capsules(np.asarray(q, float).reshape(-1))
        return np.array(A, float).reshape(3, -1), np.array(B, float).reshape(3, -1)

    def self_distance(self, q, i: int, j: int) -> float:
        """Signed distance between links ``i`` and ``j``'s plan capsules at ``q`` (the
        smallest over their capsules)."""
        A, B = self.ends(q)
        best = np.inf
        for ci in np.flatnonzero(np.asarray(self.owner) == i):
            for cj in np.flatnonzero(np.asarray(self.owner) == j):
                best = min(best, segment_distance(A[:, ci], B[:, ci], A[:, cj], B[:, cj])
                           - self.radii[ci] - self.radii[cj])
        return float(best)

    def overlapping_pairs(self, q=None, margin: float = 0.0) -> list[tuple[int, int, float]]:
        """Self pairs whose plan capsules are closer than ``margin`` at ``q`` (default: the
        neutral configuration): ``[(i, j, distance)]``."""
        q = self.neutral if q is None else q
        out = []
        for i, j in self.self_pairs:
            d = self.self_distance(q, i, j)
            if d < margin:
                out.append((i, j, d))
        return out

    def describe(self) -> str:
        rows = [("link", "body", "plan capsule (r, length)", "over-estimate", "exact shape",
                 "source")]
        for lk in self.links:
            body = "base" if lk.body < 0 else str(lk.body)
            caps = [f"{r:.3g}, {np.linalg.norm(np.asarray(b) - np.asarray(a)):.3g}"
                    for a, b, r in lk.plan]
            ex = [pc.describe() for pc in lk.exact]
            fit = f"{lk.fit['over_estimate'] * 1e3:.1f} mm" if lk.fit else "-"
            n = max(len(caps), len(ex), 1)
            for k in range(n):
                rows.append((lk.name if k == 0 else "", body if k == 0 else "",
                             caps[k] if k < len(caps) else "", fit if k == 0 else "",
                             ex[k] if k < len(ex) else "", lk.source if k == 0 else ""))
        nc = len(rows[0])
        w = [max(len(r[c]) for r in rows) for c in range(nc)]
        lines = ["  ".join(r[c].ljust(w[c]) for c in range(nc)).rstrip() for r in rows]
        lines.insert(1, "  ".join("-" * w[c] for c in range(nc)))
        k = len(self.radii)
        lines.append(f"{len(self.links)} links, {k} capsules")
        fits = self.fit_metrics()
        if fits:
            worst = max(fits, key=lambda n: fits[n]["over_estimate"])
            lines.append(
                "mesh fit (capsules holding every triangle): over-estimate = the largest "
                "distance from the capsules' surface to the mesh; worst "
                f"{fits[worst]['over_estimate'] * 1e3:.1f} mm ({worst}); one capsule per mesh: "
                + ", ".join(f"{n} {f['single'] * 1e3:.1f}" for n, f in fits.items()) + " mm")
        if self.fixed_links:
            lines.append("fixed to the base (pairs with obstacles not planned or checked): "
                         + ", ".join(sorted(self.fixed_links)))
        if self.self_enabled:
            lines.append(f"self-collision pairs: {len(self.self_pairs)}")
        else:
            lines.append("self-collision: off")
        user = [(a, b) for a, b, why in self.ignored if why == "model.collision.ignore"]
        auto = {}
        for _, _, why in self.ignored:
            if why != "model.collision.ignore":
                auto[why] = auto.get(why, 0) + 1
        for why, n in auto.items():
            lines.append(f"pairs left out ({why}): {n}")
        if user:
            lines.append("ignored (model.collision.ignore): "
                         + ", ".join(f"{a}-{b}" for a, b in user))
        for note in self.notes:
            lines.append(f"note: {note}")
        return "\n".join(lines)


def pin_configuration(pm, q) -> np.ndarray:
    """pinocchio's configuration (nq_pin,) of the chain's coordinates ``q`` (nq,) (a
    continuous joint is (cos, sin) there); ``q`` (nq, n) gives (nq_pin, n)."""
    q = np.asarray(q, float)
    one = q.ndim == 1
    Q = q.reshape(q.shape[0], -1)
    out = np.zeros((pm.nq, Q.shape[1]))
    for i in range(1, pm.njoints):
        jm = pm.joints[i]
        iq = jm.idx_q
        if jm.nq == 2:
            out[iq], out[iq + 1] = np.cos(Q[i - 1]), np.sin(Q[i - 1])
        else:
            out[iq] = Q[i - 1]
    return out[:, 0] if one else out


def segment_distance(p1, q1, p2, q2) -> float:
    """Distance between segments [p1, q1] and [p2, q2] (3,) (Ericson, Real-Time Collision
    Detection, 5.1.9), numeric."""
    p1, q1, p2, q2 = (np.asarray(x, float) for x in (p1, q1, p2, q2))
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f = d1 @ d1, d2 @ d2, d2 @ r
    eps = 1e-18
    if a <= eps and e <= eps:
        return float(np.linalg.norm(r))
    if a <= eps:
        s, t = 0.0, np.clip(f / e, 0.0, 1.0)
    else:
        c = d1 @ r
        if e <= eps:
            t, s = 0.0, np.clip(-c / a, 0.0, 1.0)
        else:
            b = d1 @ d2
            den = a * e - b * b
            s = np.clip((b * f - c * e) / den, 0.0, 1.0) if den > eps * a * e else 0.0
            t = (b * s + f) / e
            if t < 0:
                t, s = 0.0, np.clip(-c / a, 0.0, 1.0)
            elif t > 1:
                t, s = 1.0, np.clip((b - c) / a, 0.0, 1.0)
    return float(np.linalg.norm((p1 + d1 * s) - (p2 + d2 * t)))


# -- mesh paths ------------------------------------------------------------------------------
def share_dirs() -> list[str]:
    """Installed cmeel / example-robot-data share folders (``<site-packages>/cmeel.prefix/share``)."""
    out = []
    roots = list(dict.fromkeys([*sys.path, *_site_packages()]))
    for sp in roots:
        if not sp:
            continue
        d = os.path.join(sp, "cmeel.prefix", "share")
        if os.path.isdir(d) and d not in out:
            out.append(d)
    return out


def _site_packages() -> list[str]:
    try:
        return list(site.getsitepackages())
    except Exception:  # noqa: BLE001 - some virtualenvs lack it
        return []


#: the project's robot folder (``robots/`` beside the package in a checkout or an editable
#: install): its ``example-robot-data/robots/...`` holds the collision meshes of the URDFs
#: shipped there, so ``package://example-robot-data/...`` resolves without the wheel
PROJECT_ROBOTS = Path(__file__).resolve().parents[2] / "robots"


def project_dirs() -> list[str]:
    """The project's robot folder (:data:`PROJECT_ROBOTS`) when it exists (a checkout or an
    editable install; an installed wheel has none)."""
    return [str(PROJECT_ROBOTS)] if PROJECT_ROBOTS.is_dir() else []


def search_dirs(package_dirs: Sequence[str] = (), problem_dir=None) -> list[str]:
    """Where ``package://`` is looked up, in order: the problem's ``package_dirs`` (relative to
    ``problem_dir``), ``ROS_PACKAGE_PATH``, the project's robot folder
    (:func:`project_dirs`), the installed share folders."""
    out = []
    for d in package_dirs or ():
        d = os.fspath(d)
        if not os.path.isabs(d) and problem_dir is not None:
            d = os.path.join(os.fspath(problem_dir), d)
        out.append(os.path.abspath(d))
    for d in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep):
        if d.strip():
            out.append(d.strip())
    out.extend(project_dirs())
    out.extend(share_dirs())
    return list(dict.fromkeys(out))


def resolve_mesh(filename: str, urdf_dir: str, dirs: Sequence[str]) -> tuple[str | None, list[str]]:
    """The file a URDF mesh ``filename`` names, and the places tried (``(None, tried)`` when
    none exists)."""
    tried = []
    if filename.startswith("package://"):
        rest = filename[len("package://"):]
        for d in dirs:
            cand = os.path.join(d, rest)
            tried.append(d)
            if os.path.isfile(cand):
                return cand, tried
        # a package folder itself on the path (ROS 1 style: D is the package)
        pkg, _, sub = rest.partition("/")
        for d in dirs:
            if os.path.basename(os.path.normpath(d)) == pkg:
                cand = os.path.join(d, sub)
                if os.path.isfile(cand):
                    return cand, tried
        return None, tried
    path = filename[len("file://"):] if filename.startswith("file://") else filename
    if not os.path.isabs(path):
        path = os.path.join(urdf_dir, path)
    tried.append(path)
    return (path if os.path.isfile(path) else None), tried


# -- the URDF text ---------------------------------------------------------------------------
def _floats(text, n, default, what):
    if text is None:
        return np.array(default, float)
    try:
        v = np.array([float(x) for x in text.split()], float)
    except ValueError:
        raise ConfigError(f"{what}: expected {n} numbers, got {text!r}", "model.urdf") from None
    if v.size != n or not np.all(np.isfinite(v)):
        raise ConfigError(f"{what}: expected {n} finite numbers, got {text!r}", "model.urdf")
    return v


def _origin(el, what):
    o = el.find("origin")
    if o is None:
        return np.eye(3), np.zeros(3)
    xyz = _floats(o.get("xyz"), 3, [0, 0, 0], f"{what} origin xyz")
    rpy = _floats(o.get("rpy"), 3, [0, 0, 0], f"{what} origin rpy")
    return _rpy(*rpy), xyz


@dataclass
class _UrdfLink:
    name: str
    collisions: list          # (kind, R, p, params dict)
    mass: float
    children: list            # (joint name, R, p) of child joints, in the link frame
    parent_joint: str | None


def parse_urdf(path) -> dict[str, _UrdfLink]:
    """Per link: its ``<collision>`` elements, mass, and child joints' origins."""
    try:
        root = ET.parse(os.fspath(path)).getroot()
    except (ET.ParseError, OSError) as exc:
        raise ConfigError(f"cannot read URDF {path}: {exc}", "model.urdf") from None
    links = {}
    for le in root.findall("link"):
        name = le.get("name")
        cols = []
        for k, ce in enumerate(le.findall("collision")):
            what = f"link '{name}' <collision> {k + 1}"
            R, p = _origin(ce, what)
            ge = ce.find("geometry")
            if ge is None or len(ge) == 0:
                continue
            g = ge[0]
            kind = g.tag
            if kind == "sphere":
                prm = {"radius": _floats(g.get("radius"), 1, [np.nan], what)[0]}
            elif kind == "box":
                prm = {"size": _floats(g.get("size"), 3, [np.nan] * 3, what)}
            elif kind in ("cylinder", "capsule"):
                prm = {"radius": _floats(g.get("radius"), 1, [np.nan], what)[0],
                       "length": _floats(g.get("length"), 1, [np.nan], what)[0]}
            elif kind == "mesh":
                prm = {"filename": g.get("filename") or "",
                       "scale": _floats(g.get("scale"), 3, [1, 1, 1], what)}
            else:
                continue
            bad = [k2 for k2, v in prm.items() if k2 not in ("filename",)
                   and not np.all(np.isfinite(np.asarray(v, float)))]
            if bad:
                raise ConfigError(f"{what}: <{kind}> needs {', '.join(bad)}", "model.urdf")
            cols.append((kind, R, p, prm))
        ie = le.find("inertial")
        mass = 0.0
        if ie is not None and ie.find("mass") is not None:
            try:
                mass = float(ie.find("mass").get("value", "0"))
            except ValueError:
                mass = 0.0
        links[name] = _UrdfLink(name, cols, mass, [], None)
    for je in root.findall("joint"):
        par, chi = je.find("parent"), je.find("child")
        if par is None or chi is None:
            continue
        R, p = _origin(je, f"joint '{je.get('name')}'")
        pl, cl = par.get("link"), chi.get("link")
        if pl in links:
            links[pl].children.append((je.get("name"), R, p))
        if cl in links:
            links[cl].parent_joint = je.get("name")
    return links


# -- building --------------------------------------------------------------------------------
def _check_spec(spec) -> dict:
    if spec is None:
        return {}
    if not isinstance(spec, Mapping):
        raise ConfigError(f"expected a mapping, got {spec!r}", "model.collision")
    unknown = [k for k in spec if k not in PLAN_KEYS]
    if unknown:
        raise ConfigError(f"unknown key(s) {', '.join(map(str, unknown))}; known: "
                          f"{', '.join(PLAN_KEYS)}", "model.collision")
    r = spec.get("radius", DEFAULT_RADIUS)
    if r is None:
        r = DEFAULT_RADIUS
    _positive(r, "model.collision.radius", allow_zero=True)
    k = spec.get("pieces")
    if k is not None and (isinstance(k, bool) or not isinstance(k, (int, np.integer))
                          or not 1 <= int(k) <= 8):
        raise ConfigError(f"expected a whole number of capsules per mesh from 1 to 8, got {k!r}",
                          "model.collision.pieces")
    return dict(spec)


#: largest length or coordinate (m) of a model.collision value (limits.MAX_MAGNITUDE)
_MAX_M = 1e6


def _positive(x, path, allow_zero=False) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise ConfigError(f"expected a number, got {x!r}", path) from None
    if not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        raise ConfigError(f"expected a finite number {'>=' if allow_zero else '>'} 0, got {x!r}",
                          path)
    if v > _MAX_M:
        raise ConfigError(f"expected at most {_MAX_M:g} m, got {v:g}", path)
    return v


def _vec3(x, path) -> np.ndarray:
    try:
        v = np.asarray(x, float).reshape(-1)
    except (TypeError, ValueError):
        raise ConfigError(f"expected 3 numbers, got {x!r}", path) from None
    if v.size != 3 or not np.all(np.isfinite(v)):
        raise ConfigError(f"expected 3 finite numbers, got {x!r}", path)
    if np.max(np.abs(v)) > _MAX_M:
        raise ConfigError(f"expected 3 numbers within +-{_MAX_M:g} m, got {x!r}", path)
    return v


def _unknown_link(name, known, path) -> ConfigError:
    close = difflib.get_close_matches(str(name), known, n=3, cutoff=0.5)
    hint = f"did you mean {', '.join(repr(c) for c in close)}? " if close else ""
    return ConfigError(f"unknown link {name!r}; {hint}links: {', '.join(known)}", path)


def _override(entry, path, default_segments, frame):
    """A user override -> (plan capsules in the body frame, source)."""
    if not isinstance(entry, Mapping) or len(entry) != 1 or \
            next(iter(entry)) not in ("capsule", "sphere"):
        raise ConfigError(f"expected {{capsule: {{radius, a?, b?}}}} or {{sphere: {{radius, "
                          f"center?}}}}, got {entry!r}", path)
    kind, body = next(iter(entry.items()))
    body = dict(body or {})
    allowed = ("radius", "a", "b") if kind == "capsule" else ("radius", "center")
    extra = [k for k in body if k not in allowed]
    if extra:
        raise ConfigError(f"unknown key(s) {', '.join(map(str, extra))}; known: "
                          f"{', '.join(allowed)}", f"{path}.{kind}")
    if "radius" not in body:
        raise ConfigError("radius is required", f"{path}.{kind}.radius")
    r = _positive(body["radius"], f"{path}.{kind}.radius", allow_zero=True)
    R, p = frame
    if kind == "sphere":
        c = _vec3(body.get("center", [0, 0, 0]), f"{path}.sphere.center")
        cb = R @ c + p
        return [(cb, cb.copy(), r)], "user sphere"
    if ("a" in body) != ("b" in body):
        raise ConfigError("give both a and b (the segment in the link frame) or neither",
                          f"{path}.capsule")
    if "a" in body:
        a = R @ _vec3(body["a"], f"{path}.capsule.a") + p
        b = R @ _vec3(body["b"], f"{path}.capsule.b") + p
        return [(a, b, r)], "user capsule"
    return [(a, b, r) for a, b in default_segments], "user capsule"


def _distinct_segments(segs, tol=1e-9):
    """The segments, without those lying on another one (a zero-length one at the origin
    when a longer one starts there, a duplicate, a shorter collinear one)."""
    def on(x, a, b):
        d = b - a
        L2 = d @ d
        t = 0.0 if L2 <= 0 else float(np.clip((x - a) @ d / L2, 0.0, 1.0))
        return np.linalg.norm(a + t * d - x) <= tol

    order = sorted(range(len(segs)), key=lambda k: -np.linalg.norm(segs[k][1] - segs[k][0]))
    kept = []
    for k in order:
        a, b = segs[k][:2]
        if not any(on(a, *segs[j][:2]) and on(b, *segs[j][:2]) for j in kept):
            kept.append(k)
    return [segs[k] for k in sorted(kept)]


def _place(R, p, Rl, pl):
    """(R, p) of a shape given in the link frame (Rl, pl: the link in the body frame)."""
    return Rl @ R, Rl @ p + pl


def _check_vertices(V, path, link) -> None:
    """A mesh's vertices (scaled, (n, 3)) finite and within ``MAX_LENGTH`` m of the origin
    (a NaN or overflowing vertex leaves the capsule fit's SVD without an answer)."""
    from ..models.urdf import MAX_LENGTH
    ok = np.isfinite(V).all(axis=1) & (np.abs(V) <= MAX_LENGTH).all(axis=1)
    if not ok.all():
        k = int(np.flatnonzero(~ok)[0])
        raise ConfigError(f"link '{link}': collision mesh {path}: {int((~ok).sum())} of "
                          f"{len(V)} vertices are not finite or beyond +-{MAX_LENGTH:g} m "
                          f"(vertex {k}: {np.array2string(V[k], precision=3)})", "model.urdf")


def _urdf_model(model, spec, urdf_path, package_dirs, problem_dir):
    import pinocchio as pin

    from ..models.urdf import _lock, frame_of, pin_model, urdf_chain

    src = model.source or {}
    path = os.fspath(urdf_path or src["urdf"])
    base = src.get("base")
    lock = dict(src.get("lock") or {})
    pm = _lock(pin_model(path), lock)
    chain = urdf_chain(pm, base=base)
    given = spec is not None
    spec = _check_spec(spec)
    radius = float(spec.get("radius", DEFAULT_RADIUS) if spec.get("radius") is not None
                   else DEFAULT_RADIUS)
    pieces = int(spec.get("pieces") or DEFAULT_PIECES)
    pkg = spec.get("package_dirs") or package_dirs or ()
    dirs = search_dirs(pkg, problem_dir)
    urdf_dir = os.path.dirname(os.path.abspath(path))
    ulinks = parse_urdf(path)
    overrides = dict(spec.get("links") or {})
    for name in overrides:
        if name not in ulinks:
            raise _unknown_link(name, list(ulinks), f"model.collision.links.{name}")

    base_M = pin.SE3.Identity()
    if base is not None:
        base_M = frame_of(pm, base).placement
    bMo = base_M.inverse()
    tip = src.get("tip")
    tip_body = tip_in_body = None
    if tip is not None and pm.existFrame(tip):
        ft = frame_of(pm, tip)
        Mt = ft.placement if ft.parentJoint != 0 else bMo * ft.placement
        tip_body, tip_in_body = int(ft.parentJoint) - 1, np.asarray(Mt.translation)

    links, notes = [], []
    for name, ul in ulinks.items():
        if not pm.existFrame(name, pin.FrameType.BODY):
            continue
        f = pm.frames[pm.getFrameId(name, pin.FrameType.BODY)]
        body = int(f.parentJoint) - 1
        Mf = f.placement if f.parentJoint != 0 else bMo * f.placement
        Rl, pl = np.asarray(Mf.rotation), np.asarray(Mf.translation)

        # the link's segments (link frame): to each child joint, else to the tool
        segs_l = [(np.zeros(3), pj, f"joint {jn}") for jn, _, pj in ul.children]
        if not segs_l and tip_body is not None and tip_body == body:
            segs_l = [(np.zeros(3), Rl.T @ (tip_in_body - pl), f"the tool frame {tip}")]
        segs_l = _distinct_segments(segs_l)
        if not segs_l or all(np.linalg.norm(b - a) <= 1e-12 for a, b, _ in segs_l):
            segs_l, seg_what = [(np.zeros(3), np.zeros(3), "")], ""
        else:
            seg_what = ", ".join(w for _, _, w in segs_l)
        segs = [(Rl @ a + pl, Rl @ b + pl) for a, b, _ in segs_l]

        def fallback_text():
            if seg_what:
                return (f"a fallback capsule of radius {radius:g} m from the link origin to "
                        f"{seg_what}")
            return f"a fallback sphere of radius {radius:g} m at the link origin"

        plan, exact, sources, missing, fits = [], [], [], [], []
        for kind, Rc, pc, prm in ul.collisions:
            R, p = _place(Rc, pc, Rl, pl)
            if kind == "sphere":
                exact.append(Piece("sphere", R, p, radius=prm["radius"]))
                plan.append((p.copy(), p.copy(), prm["radius"]))
                sources.append("urdf sphere")
            elif kind in ("capsule", "cylinder"):      # both along their own z
                L = prm["length"]
                exact.append(Piece(kind, R, p, radius=prm["radius"], length=L))
                z = R[:, 2] * (L / 2)
                plan.append((p - z, p + z, prm["radius"]))
                sources.append(f"urdf {kind}")
            elif kind == "box":
                half = 0.5 * np.asarray(prm["size"], float)
                exact.append(Piece("box", R, p, half=half))
                order = np.argsort(half)
                u = np.zeros(3)
                u[order[2]] = 1.0
                a, b, r = _capsule_on_axis(_box_corners(half), np.zeros(3), u)
                plan.append((R @ a + p, R @ b + p, r))
                sources.append("urdf box")
            elif kind == "mesh":
                fname = prm["filename"]
                found, tried = resolve_mesh(fname, urdf_dir, dirs)
                mesh, err = None, ""
                if found is not None:
                    _check_mesh_size(found)
                    try:
                        import coal
                        mesh = coal.MeshLoader().load(found, np.asarray(prm["scale"], float))
                        V = np.array(mesh.vertices(), float).reshape(-1, 3)
                        if V.shape[0] == 0:
                            raise ValueError("no vertices")
                    except Exception as exc:  # noqa: BLE001 - any unreadable file
                        mesh, err = None, f"{found} could not be read ({exc})"
                    if mesh is not None:
                        _check_vertices(V, found, name)
                if mesh is None:
                    where = err or (f"{fname} not found (searched: "
                                    f"{', '.join(tried) if tried else 'no search paths'})")
                    missing.append(where)
                    continue
                exact.append(Piece("mesh", R, p, path=found, scale=np.asarray(prm["scale"]),
                                   mesh=mesh))
                ft = mesh_fit(found, prm["scale"], mesh, pieces)
                for a, b, r in ft.capsules:
                    plan.append((R @ a + p, R @ b + p, r))
                fits.append(ft)
                sources.append(f"mesh capsule {found}")
        fallback = []
        if missing:
            fallback = [(a, b, radius) for a, b in segs]
            for where in missing:
                notes.append(f"{name}: collision mesh {where}; using {fallback_text()}")
            sources.append("fallback capsule")
        elif not ul.collisions and ul.mass > 0 and ul.parent_joint and ul.children:
            fallback = [(a, b, radius) for a, b in segs]
            notes.append(f"{name}: no <collision> element (mass {ul.mass:g} kg); using "
                         f"{fallback_text()}")
            sources.append("fallback capsule")
        elif not ul.collisions and ul.mass > 0 and name not in overrides:
            notes.append(f"{name}: no <collision> element (mass {ul.mass:g} kg) and "
                         f"{'no child joint' if ul.parent_joint else 'no parent joint'}: no "
                         "geometry; the plan and the exact check leave it out")
        plan_fb = plan + fallback
        exact_all = exact + [Piece.capsule(a, b, r) for a, b, r in fallback]
        stand_in = bool(fallback)
        if name in overrides:
            plan_fb, src_txt = _override(overrides[name], f"model.collision.links.{name}",
                                         segs, (Rl, pl))
            # the exact check keeps what the URDF gives that loaded; a mesh that was not
            # found leaves the user's capsule as the best geometry there is (not the
            # fallback capsule the override replaces)
            if missing:
                notes[len(notes) - len(missing):] = [
                    f"{name}: collision mesh {where}; using the user's "
                    f"{src_txt.split()[-1]} (model.collision.links.{name}) for the plan and "
                    "the exact check" for where in missing]
            stand_in = bool(missing) or not exact
            exact_all = exact or [Piece.capsule(a, b, r) for a, b, r in plan_fb]
            sources = [src_txt]
            fits = []
        if not plan_fb:
            continue
        fit_rec = None
        if fits and not fallback:
            fit_rec = {"pieces": sum(len(f.capsules) for f in fits),
                       "over_estimate": max(f.over for f in fits),
                       "single": max(f.single for f in fits)}
        links.append(LinkGeometry(name, body, plan_fb, exact_all,
                                  ", ".join(dict.fromkeys(sources)), (Rl, pl),
                                  fallback=stand_in, fit=fit_rec))
    if not links:
        return None

    q = ca.SX.sym("q", chain.n)
    from ..models.chain import _tip_pose
    from ..models.spatial import _stages
    st = _stages(chain, q)
    poses = {}
    As, Bs, radii, owner = [], [], [], []
    for li, lk in enumerate(links):
        if lk.body not in poses:
            if lk.body < 0:
                poses[lk.body] = (ca.SX.zeros(3, 1), ca.SX.eye(3))
            else:
                poses[lk.body] = _tip_pose(chain, st, lk.body, np.eye(3), np.zeros(3))
        p0, R0 = poses[lk.body]
        for a, b, r in lk.plan:
            As.append(p0 + ca.mtimes(R0, ca.DM(np.asarray(a, float))))
            Bs.append(p0 + ca.mtimes(R0, ca.DM(np.asarray(b, float))))
            radii.append(float(r))
            owner.append(li)
    A, B = ca.cse(ca.horzcat(*As)), ca.cse(ca.horzcat(*Bs))
    fn = ca.Function("capsules", [q], [A, B], ["q"], ["A", "B"])

    parents = list(chain.parents)
    self_on = given and bool(spec.get("self", True))
    pairs, ignored = _self_pairs(links, lambda bi, bj: _adjacent(parents, bi, bj), self_on,
                                 spec.get("ignore") or [], list(ulinks), notes)
    return CollisionModel(links, fn, np.asarray(radii, float), owner, pairs, ignored, notes,
                          3, kind="urdf", urdf=path, base=base, lock=lock,
                          neutral=np.zeros(chain.n), self_enabled=self_on)


def _adjacent(parents, bi, bj) -> str | None:
    if bi == bj:
        return "same body"
    if (bj >= 0 and parents[bj] == bi) or (bi >= 0 and parents[bi] == bj):
        return "parent/child bodies"
    return None


def _self_pairs(links, adjacent, self_on, ignore, known, notes):
    names = [lk.name for lk in links]
    user = set()
    for k, item in enumerate(ignore):
        path = f"model.collision.ignore[{k}]"
        if not isinstance(item, (list, tuple)) or len(item) != 2:
            raise ConfigError(f"expected a pair of link names [a, b], got {item!r}", path)
        for nm in item:
            if nm not in known:
                raise _unknown_link(nm, known, path)
            if nm not in names:
                notes.append(f"{path}: link {nm!r} has no collision geometry; nothing to ignore")
        user.add(frozenset(item))
    pairs, ignored = [], []
    if not self_on:
        return pairs, ignored
    for i in range(len(links)):
        for j in range(i + 1, len(links)):
            why = adjacent(links[i].body, links[j].body)
            if why is None and frozenset((names[i], names[j])) in user:
                why = "model.collision.ignore"
            if why is None:
                pairs.append((i, j))
            else:
                ignored.append((names[i], names[j], why))
    return pairs, ignored


def _planar_model(model, spec):
    P_fn = model.link_points
    if P_fn is None:
        return None
    npts = int(P_fn.size_out(0)[1])
    dim = int(P_fn.size_out(0)[0])
    if npts < 2:
        return None
    given = spec is not None
    spec = _check_spec(spec)
    radius = float(spec.get("radius", DEFAULT_RADIUS) if spec.get("radius") is not None
                   else DEFAULT_RADIUS) if given else 0.0
    names = [f"link{i + 1}" for i in range(npts - 1)]
    overrides = dict(spec.get("links") or {})
    radii_by_link = [radius] * len(names)
    sources = ["link segment"] * len(names)
    for name, entry in overrides.items():
        path = f"model.collision.links.{name}"
        if name not in names:
            raise _unknown_link(name, names, path)
        if not isinstance(entry, Mapping) or list(entry) != ["capsule"] or \
                not isinstance(entry["capsule"], Mapping) or set(entry["capsule"]) != {"radius"}:
            raise ConfigError(f"a planar link takes {{capsule: {{radius}}}} only (its segment "
                              f"is fixed by the model), got {entry!r}", path)
        i = names.index(name)
        radii_by_link[i] = _positive(entry["capsule"]["radius"], f"{path}.capsule.radius",
                                     allow_zero=True)
        sources[i] = "user capsule"
    nq = model.nq
    q = ca.SX.sym("q", nq)
    P = P_fn(q)
    if dim == 2:
        P = ca.vertcat(P, ca.SX.zeros(1, npts))
    A, B = P[:, :-1], P[:, 1:]
    fn = ca.Function("capsules", [q], [ca.cse(A), ca.cse(B)], ["q"], ["A", "B"])
    A0, B0 = (np.array(x, float) for x in fn(np.zeros(nq)))
    links = []
    for i, nm in enumerate(names):
        # a planar link is the segment between two of the model's points: ``plan`` holds it
        # at q = 0 in the base frame (the ends move with q through ``capsules``)
        cap = (A0[:, i], B0[:, i], radii_by_link[i])
        links.append(LinkGeometry(nm, i, [cap], [Piece.capsule(*cap)], sources[i]))
    self_on = given and bool(spec.get("self", True))
    pairs, ignored = _self_pairs(
        links, lambda bi, bj: "parent/child bodies" if abs(bi - bj) == 1 else None,
        self_on, spec.get("ignore") or [], names, [])
    return CollisionModel(links, fn, np.asarray(radii_by_link, float), list(range(len(names))),
                          pairs, ignored, [], dim if dim == 3 else 2, kind="planar",
                          neutral=np.zeros(nq), self_enabled=self_on)


_FITS: dict = {}

#: the fits of the project's shipped meshes (:data:`PROJECT_ROBOTS`), computed once by
#: :func:`.fit.shipped_fits` and looked up by the file's SHA-1, its scale and the pieces
SHIPPED_FITS = PROJECT_ROBOTS / "example-robot-data" / "robots" / "capsule_fits.json"


def _shipped(path, digest, scale, pieces):
    from .fit import FIT_VERSION, Fit
    try:
        import json
        table = _shipped.table if hasattr(_shipped, "table") else \
            json.loads(SHIPPED_FITS.read_text())
        _shipped.table = table
    except (OSError, ValueError):
        return None
    for e in table.get("fits", []):
        if (e["sha1"] == digest and e["version"] == FIT_VERSION and e["pieces"] == pieces
                and np.allclose(e["scale"], scale, rtol=0, atol=0)):
            caps = [(np.array(a, float), np.array(b, float), float(r)) for a, b, r in e["capsules"]]
            return Fit(caps, float(e["over"]), float(e["single"]))
    return None


def mesh_fit(path, scale, mesh, pieces):
    """The capsules fitted to a mesh file (:func:`.fit.fit_capsules`), in its frame: the
    shipped fit of the same file (:data:`SHIPPED_FITS`, by content) when there is one, else
    computed, and kept for the process per (file content, scale, pieces)."""
    import hashlib

    from .fit import fit_capsules, mesh_arrays
    scale_t = tuple(np.asarray(scale, float).tolist())
    try:
        digest = hashlib.sha1(Path(path).read_bytes()).hexdigest()
    except OSError:
        digest = None
    key = (digest, scale_t, int(pieces))
    if digest is not None and key in _FITS:
        return _FITS[key]
    ft = _shipped(path, digest, scale_t, int(pieces)) if digest else None
    if ft is None:
        V, F = mesh_arrays(mesh)
        ft = fit_capsules(V, F, max_pieces=pieces)
    if digest is not None:
        _FITS[key] = ft
    return ft


def _check_mesh_size(path) -> None:
    """A mesh file over the ``collision.mesh_bytes`` limit is refused before coal reads it."""
    import os

    from .. import limits
    try:
        size = os.path.getsize(path)
    except OSError:
        return                      # unreadable: coal's error says so, the fallback applies
    limits.check("collision.mesh_bytes", size, "model.urdf",
                 f"{path}: the collision mesh's size in bytes")


def collision_model(model, spec=None, urdf_path=None, package_dirs=(), problem_dir=None
                    ) -> CollisionModel | None:
    """The link geometry of ``model`` (see the module docstring), or None when it has none.

    ``spec``: the problem's ``model.collision`` section as a dict (None: defaults, and no
    self-collision pairs). ``urdf_path``: the URDF (default ``model.source['urdf']``).
    ``package_dirs``: folders searched for ``package://`` meshes (relative to
    ``problem_dir``), before ``ROS_PACKAGE_PATH`` and the installed share folders
    (``spec['package_dirs']`` wins when given).
    """
    src = model.source or {}
    if urdf_path is not None or src.get("urdf"):
        return _urdf_model(model, spec, urdf_path, package_dirs, problem_dir)
    return _planar_model(model, spec)
