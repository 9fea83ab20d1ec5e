"""What the plots draw besides the trajectories: the tool and the linkage at given q (forward
kinematics), the arm's collision capsules, and the task's scene (obstacles, waypoints, contact
surface) in 2-D and 3-D.

Every obstacle is drawn from its :class:`~workbench.collision.shapes.Shape` (see
:func:`obstacle_shapes`): in a planar scene (the model's tool is 2-D) its outline in the x–y
plane, in a spatial one a translucent surface, and in the top and side views of a spatial
scene its projection onto that coordinate plane. A half-space is the part of the scene on its
solid side: hatched in 2-D, a translucent patch of its plane clipped to the scene in 3-D.
"""
from __future__ import annotations

import casadi as ca
import numpy as np
from matplotlib.patches import Circle, Polygon
from mpl_toolkits.mplot3d import proj3d
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from ..collision.shapes import Shape, frame_from_axis
from ..text import safe

OBSTACLE_FACE = "#7f7f7f"
OBSTACLE_EDGE = "#404040"
SOLID_FACE = "#c7a27c"          # a half-space's solid side (as the contact surface's)
SOLID_EDGE = "#8c6d4f"
LINK_COLOR = "#555555"
_RING = 32                      # points on a circle of an outline


# -- forward kinematics -----------------------------------------------------------------
def tool_positions(model, q: np.ndarray) -> np.ndarray | None:
    """(dim, K) tool positions fk(q) for q (nq, K), or None when the model has no tool."""
    fk = getattr(model, "fk", None)
    if fk is None:
        return None
    q = np.asarray(q, float).reshape(getattr(model, "nq", q.shape[0]), -1)
    try:
        out = fk.map(q.shape[1])(q)
    except AttributeError:      # a plain Python callable
        out = np.column_stack([np.asarray(fk(q[:, k]), float).reshape(-1)
                               for k in range(q.shape[1])])
    return np.asarray(out, float).reshape(-1, q.shape[1])


def points_at(model, q: np.ndarray) -> np.ndarray | None:
    """(K, dim, n_points) joint and tool positions along the chain for q (nq, K), from the
    model's optional ``link_points`` (q -> (dim, n_points)); None where it has none."""
    lp = getattr(model, "link_points", None)
    if lp is None:
        return None
    q = np.asarray(q, float).reshape(getattr(model, "nq", q.shape[0]), -1)
    if isinstance(lp, ca.Function) and q.shape[1] > 1:
        out = np.asarray(lp.map(q.shape[1])(q), float)     # (dim, n_points * K)
        return out.reshape(out.shape[0], q.shape[1], -1).transpose(1, 0, 2)
    pts = []
    for k in range(q.shape[1]):
        p = np.asarray(lp(q[:, k]), float)
        if p.ndim == 1:
            p = p.reshape(-1, 1)
        if p.shape[0] not in (2, 3) and p.shape[1] in (2, 3):
            p = p.T
        pts.append(p)
    return np.stack(pts)


# -- scene: obstacles, waypoints, contact surface ---------------------------------------
def _task(problem):
    return getattr(problem, "task", None) if problem is not None else None


def obstacle_shapes(task) -> list[Shape]:
    """The task's obstacles as :class:`Shape` objects (base frame, planar ones in z = 0):
    ``task.obstacle_shapes()`` where the task has it, else its ``obstacles`` converted (a
    :class:`Shape` as it is; an older circle/sphere obstacle, ``ob.ball``, a sphere named
    ``obstacle k`` unless it has a ``name``)."""
    if task is None:
        return []
    fn = getattr(task, "obstacle_shapes", None)
    if callable(fn):
        return list(fn())
    out = []
    for k, ob in enumerate(getattr(task, "obstacles", None) or []):
        if isinstance(ob, Shape):
            out.append(ob)
            continue
        ball = getattr(ob, "ball", None)
        if ball is None:
            raise TypeError(f"task.obstacles[{k}] ({type(ob).__name__}) is neither a Shape nor "
                            "a circle/sphere obstacle, and the task has no obstacle_shapes()")
        name = getattr(ob, "name", None) or f"obstacle {k + 1}"
        out.append(Shape.sphere(ball.center, ball.radius, name=name))
    return out


def scene_points(problem, model, dim: int, collision_points=None) -> np.ndarray:
    """(dim, n) points the scene must show: the obstacles' extents (not a half-space's: it
    is unbounded), waypoints, contact points, and ``collision_points`` ((3 or dim, m), e.g.
    :func:`capsule_extent_points`) where given."""
    task = _task(problem)
    pts = []
    if collision_points is not None and np.size(collision_points):
        cp = np.asarray(collision_points, float)
        pts.extend(cp[:dim].T)
    if task is None:
        return np.array(pts, float).T.reshape(dim, -1) if pts else np.zeros((dim, 0))
    for shape in obstacle_shapes(task):
        if shape.kind != "halfspace":
            pts.extend(shape.extent_points()[:dim].T)
    for wp in getattr(task, "waypoints", []) or []:
        p = _waypoint_position(wp, model)
        if p is not None and p.size == dim:
            pts.append(p)
    contact = getattr(task, "contact", None)
    if contact is not None:
        pts.append(np.asarray(contact.surface.point, float)[:dim])
        if contact.press is not None and contact.press.at is not None:
            pts.append(np.asarray(contact.press.at, float)[:dim])
    return np.array(pts, float).T.reshape(dim, -1) if pts else np.zeros((dim, 0))


def _waypoint_position(wp, model):
    if getattr(wp, "ee", None) is not None:
        return np.asarray(wp.ee, float)
    if getattr(wp, "q", None) is not None:
        q = np.asarray(wp.q, float).reshape(-1, 1)
        if q.shape[0] == getattr(model, "nq", -1):
            p = tool_positions(model, q)
            return None if p is None else p[:, 0]
    return None


# -- shapes: outlines (2-D), surfaces (3-D) -----------------------------------------------
def _turn(o, a, b) -> float:
    """z of (a - o) x (b - o): > 0 for a left turn."""
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def _hull(P: np.ndarray) -> np.ndarray:
    """(m, 2) convex hull of the points P (n, 2), counter-clockwise (Andrew's monotone
    chain; collinear points dropped)."""
    P = np.unique(np.asarray(P, float).reshape(-1, 2), axis=0)
    if len(P) <= 2:
        return P

    def half(points):
        out = []
        for p in points:
            while len(out) >= 2 and _turn(out[-2], out[-1], p) <= 1e-15:
                out.pop()
            out.append(p)
        return out
    lower, upper = half(P), half(P[::-1])
    return np.array(lower[:-1] + upper[:-1])


def _ring(center, e1, e2, r, n=_RING) -> np.ndarray:
    """(3, n) points of the circle of radius r about center in the plane of e1, e2."""
    u = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return center[:, None] + r * (np.outer(e1, np.cos(u)) + np.outer(e2, np.sin(u)))


def _box_corners(shape: Shape, reach: float | None = None) -> np.ndarray:
    """(3, 8) corners of a box; half extents longer than ``reach`` cut to it (a planar
    rectangle's depth, a wall far larger than the scene)."""
    h = shape.half if reach is None else np.minimum(shape.half, reach)
    s = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1)
    return shape.center[:, None] + shape.R @ (h[:, None] * s)


def _reach(shape: Shape, lo, hi) -> float | None:
    """How far a shape need reach from its centre to cover the scene box [lo, hi] (3-D)."""
    if lo is None:
        return None
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return float(np.linalg.norm(shape.center - 0.5 * (lo + hi))) + 2.0 * float(np.max(hi - lo))


def shape_outline(shape: Shape, axes_ij=(0, 1), reach: float | None = None) -> np.ndarray:
    """(m, 2) convex polygon: the shape projected onto the coordinate plane ``axes_ij``
    (in a planar scene, (0, 1), its outline in the plane: a rectangle, a stadium, a circle).
    A sphere's circle is inscribed (:data:`_RING` points on it), a capsule's stadium has all
    its vertices on the boundary, a cylinder's end discs are circumscribed polygons (the
    outline holds the true projection). Not for a half-space (see
    :func:`halfspace_polygon`)."""
    a, b = axes_ij
    if shape.kind == "sphere":
        P = _ring(shape.center, np.eye(3)[a], np.eye(3)[b], shape.radius)
    elif shape.kind == "box":
        P = _box_corners(shape, reach)
    elif shape.kind == "capsule":
        # rings aligned with the projected segment: their tangent points are samples, so
        # every vertex lies on the stadium's boundary
        d = np.zeros(3)
        d[[a, b]] = (shape.b - shape.a)[[a, b]]
        nd = float(np.linalg.norm(d))
        e1 = d / nd if nd > 1e-12 else np.eye(3)[a]
        e2 = np.zeros(3)
        e2[[a, b]] = -e1[b], e1[a]
        P = np.hstack([_ring(shape.a, e1, e2, shape.radius), _ring(shape.b, e1, e2, shape.radius)])
    elif shape.kind == "cylinder":
        # end discs as circumscribed polygons: the outline holds the true projection
        z = shape.R[:, 2] * 0.5 * shape.length
        r = shape.radius / np.cos(np.pi / _RING)
        P = np.hstack([_ring(shape.center + s * z, shape.R[:, 0], shape.R[:, 1], r)
                       for s in (-1, 1)])
    else:
        raise ValueError("a half-space has no outline; use halfspace_polygon")
    return _hull(P[[a, b]].T)


def _clip(poly: np.ndarray, n: np.ndarray, off: float) -> np.ndarray:
    """The part of the convex polygon (m, d) with n·x <= off (Sutherland–Hodgman, one plane)."""
    out = []
    m = len(poly)
    for i in range(m):
        p, q = poly[i], poly[(i + 1) % m]
        fp, fq = n @ p - off, n @ q - off
        if fp <= 0:
            out.append(p)
        if fp * fq < 0:
            out.append(p + fp / (fp - fq) * (q - p))
    return np.array(out).reshape(-1, poly.shape[1])


def halfspace_polygon(shape: Shape, bounds, axes_ij=(0, 1), depth: float = 0.0):
    """(solid, line) of a half-space in the view ``axes_ij`` cut to ``bounds`` (xmin, xmax,
    ymin, ymax): ``solid`` (m, 2) the polygon of the view on its solid side, ``line`` (2, 2)
    the ends of its boundary (or None when it does not cross the view). The section is
    taken at ``depth`` along the third axis (0 for a planar scene). (None, None) where the
    plane faces the view (its normal along the third axis)."""
    a, b = axes_ij
    k = 3 - a - b
    n2 = shape.normal[[a, b]]
    nn = float(np.linalg.norm(n2))
    if nn < 1e-9:
        return None, None
    off = (shape.offset - shape.normal[k] * depth) / nn
    n2 = n2 / nn
    xmin, xmax, ymin, ymax = bounds
    rect = np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]], float)
    solid = _clip(rect, n2, off)
    on = solid[np.abs(solid @ n2 - off) <= 1e-9 * max(1.0, abs(off), float(np.max(np.abs(rect))))]
    line = None
    if len(on) >= 2:
        t = np.array([-n2[1], n2[0]])
        on = on[np.argsort(on @ t)]
        line = on[[0, -1]]
    return (solid if len(solid) >= 3 else None), line


def _anchor(shape: Shape) -> np.ndarray:
    """Where a shape's name is written (3-D)."""
    if shape.kind == "capsule":
        return 0.5 * (shape.a + shape.b)
    if shape.kind == "halfspace":
        return shape.offset * shape.normal
    return shape.center


def draw_shape_2d(ax, shape: Shape, axes_ij=(0, 1), bounds=None, *, depth: float = 0.0,
                  label=None, annotate: bool = True, face=OBSTACLE_FACE, edge=OBSTACLE_EDGE,
                  alpha: float = 0.35) -> list:
    """Draw one shape on a 2-D axis as seen along the third axis: its outline
    (:func:`shape_outline`) filled, or for a half-space its solid side hatched and its
    boundary line (:func:`halfspace_polygon`, in ``bounds`` or the axis' limits). Its name
    is written beside it when ``annotate``. Returns the artists added."""
    a, b = axes_ij
    if bounds is None:
        bounds = (*ax.get_xlim(), *ax.get_ylim())
    artists = []
    if shape.kind == "halfspace":
        solid, line = halfspace_polygon(shape, bounds, axes_ij, depth)
        if solid is not None:
            artists.append(ax.add_patch(Polygon(solid, closed=True, facecolor=SOLID_FACE,
                                                alpha=0.3, hatch="///", edgecolor=SOLID_EDGE,
                                                lw=0, label=label)))
        if line is not None:
            artists += ax.plot(line[:, 0], line[:, 1], color=SOLID_EDGE, lw=2)
            at = line.mean(axis=0)
        else:
            at = None
    else:
        lo = np.array([bounds[0], bounds[2]], float)
        hi = np.array([bounds[1], bounds[3]], float)
        mid = 0.5 * (lo + hi)
        reach = float(np.linalg.norm(shape.center[[a, b]] - mid)) + 2 * float(np.max(hi - lo))
        if shape.kind == "sphere":
            patch = Circle((shape.center[a], shape.center[b]), shape.radius)
        else:
            patch = Polygon(shape_outline(shape, axes_ij, reach), closed=True)
        patch.set(facecolor=face, alpha=alpha, edgecolor=edge, lw=1.0, label=label)
        artists.append(ax.add_patch(patch))
        at = _anchor(shape)[[a, b]]
    if annotate and shape.name and at is not None:
        artists.append(ax.annotate(safe(shape.name), at, fontsize="x-small", color=edge,
                                   ha="center", va="center", annotation_clip=True))
    return artists


def _surface(ax, X, Y, Z, color, alpha, label=None):
    return ax.plot_surface(X, Y, Z, color=color, alpha=alpha, lw=0.3, edgecolor=color,
                           shade=False, label=label)


def _capsule_mesh(a, b, r, n_around: int = 16, n_cap: int = 5):
    """(X, Y, Z) grid of the capsule surface (segment a-b, radius r): one sheet over both
    hemispheres and the cylinder between them."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    ax_ = b - a
    L = float(np.linalg.norm(ax_))
    R = frame_from_axis(ax_ if L > 1e-12 else np.array([0.0, 0.0, 1.0]))
    phi = np.r_[np.linspace(0, np.pi / 2, n_cap), np.linspace(np.pi / 2, np.pi, n_cap)]
    along = np.r_[-r * np.cos(phi[:n_cap]), L - r * np.cos(phi[n_cap:])]
    rho = r * np.sin(phi)
    u = np.linspace(0, 2 * np.pi, n_around)
    U, A = np.meshgrid(u, along)
    Rho = np.meshgrid(u, rho)[1]
    P = (a[:, None, None] + R[:, 2, None, None] * A
         + Rho * (R[:, 0, None, None] * np.cos(U) + R[:, 1, None, None] * np.sin(U)))
    return P[0], P[1], P[2]


def halfspace_patch(shape: Shape, lo, hi) -> np.ndarray | None:
    """(m, 3) the polygon where a half-space's plane crosses the box [lo, hi], in order."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    n, off = shape.normal, shape.offset
    C = np.array(np.meshgrid([0, 1], [0, 1], [0, 1], indexing="ij")).reshape(3, -1).T
    corners = lo + C * (hi - lo)
    f = corners @ n - off
    pts = []
    for i in range(8):
        for j in range(i + 1, 8):
            if np.sum(C[i] != C[j]) != 1:
                continue                      # not an edge of the box
            if f[i] == 0:
                pts.append(corners[i])
            if f[i] * f[j] < 0:
                pts.append(corners[i] + f[i] / (f[i] - f[j]) * (corners[j] - corners[i]))
    if len(pts) < 3:
        return None
    P = np.unique(np.round(np.array(pts), 12), axis=0)
    if len(P) < 3:
        return None
    c = P.mean(axis=0)
    R = frame_from_axis(n)
    ang = np.arctan2((P - c) @ R[:, 1], (P - c) @ R[:, 0])
    return P[np.argsort(ang)]


def draw_shape_3d(ax, shape: Shape, bounds, *, label=None, annotate: bool = True,
                  color=OBSTACLE_FACE, alpha: float = 0.25) -> list:
    """Draw one shape on a 3-D axis as a translucent surface (a box's faces, a capsule's
    sheet, a cylinder's side and caps); a half-space as the patch of its plane inside the
    scene box ``bounds`` = (lo, hi) (nothing where the plane misses it). Returns the
    artists added."""
    lo = hi = None
    if bounds is not None:
        lo, hi = np.asarray(bounds[0], float), np.asarray(bounds[1], float)
    artists = []
    if shape.kind == "sphere":
        u, v = np.mgrid[0:2 * np.pi:16j, 0:np.pi:9j]
        c, r = shape.center, shape.radius
        X = c[0] + r * np.cos(u) * np.sin(v)
        Y = c[1] + r * np.sin(u) * np.sin(v)
        artists.append(_surface(ax, X, Y, c[2] + r * np.cos(v), color, alpha, label))
    elif shape.kind == "box":
        P = _box_corners(shape, _reach(shape, lo, hi)).T   # corner 4 [y+] + 2 [x+] + [z+]
        faces = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4],
                 [1, 3, 7, 5]]
        pc = Poly3DCollection([P[f] for f in faces], facecolor=color, edgecolor=OBSTACLE_EDGE,
                              alpha=alpha, lw=0.6, label=label)
        artists.append(ax.add_collection3d(pc))
    elif shape.kind == "capsule":
        X, Y, Z = _capsule_mesh(shape.a, shape.b, shape.radius)
        artists.append(_surface(ax, X, Y, Z, color, alpha, label))
    elif shape.kind == "cylinder":
        u, w = np.meshgrid(np.linspace(0, 2 * np.pi, 24), [-0.5, 0.5])
        R, c, r = shape.R, shape.center, shape.radius
        P = (c[:, None, None]
             + r * (R[:, 0, None, None] * np.cos(u) + R[:, 1, None, None] * np.sin(u))
             + R[:, 2, None, None] * w * shape.length)
        artists.append(_surface(ax, P[0], P[1], P[2], color, alpha, label))
        caps = [_ring(c + s * 0.5 * shape.length * R[:, 2], R[:, 0], R[:, 1], r, 24).T
                for s in (-1, 1)]
        artists.append(ax.add_collection3d(Poly3DCollection(caps, facecolor=color, alpha=alpha,
                                                            edgecolor=OBSTACLE_EDGE, lw=0.4)))
    else:
        if lo is None:
            return artists
        P = halfspace_patch(shape, lo, hi)
        if P is None:
            return artists
        artists.append(ax.add_collection3d(Poly3DCollection(
            [P], facecolor=SOLID_FACE, edgecolor=SOLID_EDGE, alpha=0.3, lw=1.0, label=label)))
    if annotate and shape.name:
        at = (halfspace_patch(shape, lo, hi).mean(axis=0) if shape.kind == "halfspace"
              else _anchor(shape))
        artists.append(ax.text(*at, safe(shape.name), fontsize="x-small", color=OBSTACLE_EDGE))
    return artists


# -- link geometry: the arm's capsules ---------------------------------------------------
def link_capsules_at(collision, q: np.ndarray):
    """(A, B, radii): the collision model's capsule ends A, B (K, 3, k) at the
    configurations q (nq, K) and their radii (k,), from ``collision.capsules``
    (q -> (A (3, k), B (3, k)); a ca.Function or a Python callable) and ``collision.radii``;
    None without a collision model. Planar ends (2, k) are lifted to z = 0."""
    if collision is None or getattr(collision, "capsules", None) is None:
        return None
    radii = np.asarray(collision.radii, float).reshape(-1)
    q = np.asarray(q, float)
    q = q.reshape(q.shape[0], -1)
    K, k = q.shape[1], radii.size
    fn = collision.capsules
    if isinstance(fn, ca.Function):
        A, B = fn.map(K)(q)
        A, B = np.asarray(A, float), np.asarray(B, float)          # (d, K k)
        A = A.reshape(A.shape[0], K, k).transpose(1, 0, 2)
        B = B.reshape(B.shape[0], K, k).transpose(1, 0, 2)
    else:
        pairs = [fn(q[:, j]) for j in range(K)]
        A = np.stack([np.asarray(p[0], float).reshape(-1, k) for p in pairs])
        B = np.stack([np.asarray(p[1], float).reshape(-1, k) for p in pairs])
    if A.shape[1] == 2:
        A = np.concatenate([A, np.zeros((K, 1, k))], axis=1)
        B = np.concatenate([B, np.zeros((K, 1, k))], axis=1)
    return A, B, radii


def capsule_extent_points(A, B, radii) -> np.ndarray:
    """(3, m) points whose bounding box holds the capsules (A, B (3, k) or (K, 3, k))."""
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    if A.ndim == 2:
        A, B = A[None], B[None]
    r = np.asarray(radii, float)
    e = np.hstack([np.eye(3), -np.eye(3)])                            # (3, 6)
    pts = [(P[:, :, None] + r[None, :, None] * e[:, None, :]).reshape(3, -1)
           for X in (A, B) for P in X]
    return np.hstack(pts) if pts else np.zeros((3, 0))


def draw_link_capsules(ax, A, B, radii, *, axes_ij=(0, 1), color=LINK_COLOR, alpha: float = 0.25,
                       label=None) -> list:
    """The arm's capsules (segment ends A, B (3, k), radii (k,)) at one configuration: on a
    3-D axis translucent capsule surfaces, on a 2-D one their outlines (stadiums) in the
    view ``axes_ij``. Returns the artists added."""
    A, B = np.asarray(A, float), np.asarray(B, float)
    if A.shape[0] == 2:
        A, B = np.vstack([A, np.zeros(A.shape[1])]), np.vstack([B, np.zeros(B.shape[1])])
    out = []
    for i, r in enumerate(np.asarray(radii, float).reshape(-1)):
        cap = Shape.capsule(A[:, i], B[:, i], r)
        lab = label if i == 0 else None
        if hasattr(ax, "zaxis"):
            out.append(_surface(ax, *_capsule_mesh(cap.a, cap.b, r, 12, 4), color, alpha, lab))
        else:
            out.append(ax.add_patch(Polygon(shape_outline(cap, axes_ij), closed=True,
                                            facecolor=color, edgecolor=color, alpha=alpha,
                                            lw=0.8, label=lab)))
    return out


def points_per_meter(ax) -> float:
    """Typographic points per metre of the axis at its current limits and layout (on a
    3-D axis, across the line of sight at the scene's centre): a line of width
    2 r · points_per_meter(ax) draws a capsule of radius r."""
    fig = ax.get_figure()
    if hasattr(ax, "zaxis"):
        lo = np.array([ax.get_xlim()[0], ax.get_ylim()[0], ax.get_zlim()[0]])
        hi = np.array([ax.get_xlim()[1], ax.get_ylim()[1], ax.get_zlim()[1]])
        c = 0.5 * (lo + hi)
        s = 0.1 * float(np.max(hi - lo))
        az = np.deg2rad(ax.azim)
        e = np.array([-np.sin(az), np.cos(az), 0.0])       # horizontal, across the view
        M = ax.get_proj()
        p = [np.array(proj3d.proj_transform(*x, M)[:2]) for x in (c, c + s * e)]
        px = np.diff(ax.transData.transform(np.array(p)), axis=0)
        per_m = float(np.linalg.norm(px)) / s
    else:
        px = ax.transData.transform(np.array([[0.0, 0.0], [1.0, 0.0]]))
        per_m = float(abs(px[1, 0] - px[0, 0]))
    return per_m * 72.0 / fig.dpi


def draw_scene_2d(ax, problem, model, bounds):
    """Obstacles (:func:`draw_shape_2d`: outlines in the x–y plane, half-planes hatched),
    waypoints (with their tolerance), the contact surface (a line with the solid side
    hatched) and the press point, on a planar axis. ``bounds``: (xmin, xmax, ymin, ymax)
    the scene should cover."""
    task = _task(problem)
    if task is None:
        return
    for k, shape in enumerate(obstacle_shapes(task)):
        draw_shape_2d(ax, shape, (0, 1), bounds, label="obstacle" if k == 0 else None)
    for k, wp in enumerate(getattr(task, "waypoints", []) or []):
        p = _waypoint_position(wp, model)
        if p is None or p.size != 2:
            continue
        ax.plot(p[0], p[1], marker="D", ms=7, color="#9467bd", ls="none",
                label="waypoint" if k == 0 else None, zorder=5)
        ax.annotate(f"t={wp.t:g}", p, textcoords="offset points", xytext=(6, 6),
                    fontsize="x-small", color="#9467bd")
        if wp.tol > 0:
            ax.add_patch(Circle(p, wp.tol, fill=False, ls=":", edgecolor="#9467bd"))
    contact = getattr(task, "contact", None)
    if contact is not None and len(contact.surface.point) == 2:
        p0 = np.asarray(contact.surface.point, float)
        n = np.asarray(contact.surface.normal, float)
        tng = np.array([-n[1], n[0]])
        xmin, xmax, ymin, ymax = bounds
        corners = np.array([[xmin, ymin], [xmin, ymax], [xmax, ymin], [xmax, ymax]])
        along = (corners - p0) @ tng
        a0, a1 = along.min(), along.max()
        size = max(xmax - xmin, ymax - ymin)
        depth = 0.06 * size
        line = np.array([p0 + a0 * tng, p0 + a1 * tng])
        solid = np.array([p0 + a0 * tng, p0 + a1 * tng, p0 + a1 * tng - depth * n,
                          p0 + a0 * tng - depth * n])
        ax.add_patch(Polygon(solid, closed=True, facecolor="#c7a27c", alpha=0.5,
                             hatch="///", edgecolor="#8c6d4f", lw=0))
        ax.plot(line[:, 0], line[:, 1], color="#8c6d4f", lw=2, label="contact surface")
        press = contact.press
        if press is not None and press.at is not None:
            at = np.asarray(press.at, float)
            ax.plot(at[0], at[1], marker="v", ms=9, color="#d62728", ls="none",
                    label=f"press {press.force:g} N, t∈[{press.start:g}, {press.end:g}] s",
                    zorder=6)


def draw_scene_3d(ax, problem, model, bounds):
    """The same scene on a 3-D axis (``bounds`` = (lo, hi)): obstacles as translucent
    surfaces (:func:`draw_shape_3d`), the contact surface as a plane."""
    task = _task(problem)
    if task is None:
        return
    for k, shape in enumerate(obstacle_shapes(task)):
        draw_shape_3d(ax, shape, bounds, label="obstacle" if k == 0 else None)
    for k, wp in enumerate(getattr(task, "waypoints", []) or []):
        p = _waypoint_position(wp, model)
        if p is not None and p.size == 3:
            ax.scatter(*p, marker="D", s=36, color="#9467bd",
                       label="waypoint" if k == 0 else None)
    contact = getattr(task, "contact", None)
    if contact is not None and len(contact.surface.point) == 3:
        p0 = np.asarray(contact.surface.point, float)
        n = np.asarray(contact.surface.normal, float)
        a = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
        a /= np.linalg.norm(a)
        b = np.cross(n, a)
        lo, hi = np.asarray(bounds[0]), np.asarray(bounds[1])
        c = 0.5 * (lo + hi)
        c = c - np.dot(c - p0, n) * n            # centre projected onto the plane
        h = 0.6 * float(np.max(hi - lo))
        g = np.linspace(-h, h, 2)
        A, Bm = np.meshgrid(g, g)
        P = c[:, None, None] + a[:, None, None] * A + b[:, None, None] * Bm
        ax.plot_surface(P[0], P[1], P[2], color="#c7a27c", alpha=0.35, lw=0)
        press = contact.press
        if press is not None and press.at is not None:
            ax.scatter(*np.asarray(press.at, float), marker="v", s=50, color="#d62728",
                       label=f"press {press.force:g} N")


def _equal_bounds(pts: np.ndarray, pad: float = 0.08):
    """(lo, hi) (dim,) of a cube-ish box around pts (dim, n)."""
    lo, hi = np.nanmin(pts, axis=1), np.nanmax(pts, axis=1)
    span = max(float(np.max(hi - lo)), 1e-3)
    c = 0.5 * (lo + hi)
    half = 0.5 * span * (1 + 2 * pad)
    return c - half, c + half


def _draw_scene_projection(ax, problem, model, axes_ij, bounds=None):
    """A 3-D scene projected onto the coordinate plane axes_ij: each obstacle's projection
    (spheres become discs, boxes and cylinders polygons, capsules stadiums), a half-space
    as its section at the middle of the scene's depth (``bounds`` = (lo, hi) 3-D; without
    them the axis' current limits and depth 0)."""
    task = _task(problem)
    if task is None:
        return
    a, b = axes_ij
    view, depth = None, 0.0
    if bounds is not None:
        lo, hi = np.asarray(bounds[0], float), np.asarray(bounds[1], float)
        view = (lo[a], hi[a], lo[b], hi[b])
        depth = 0.5 * (lo[3 - a - b] + hi[3 - a - b])
    for shape in obstacle_shapes(task):
        draw_shape_2d(ax, shape, axes_ij, view, depth=depth)
    for wp in getattr(task, "waypoints", []) or []:
        p = _waypoint_position(wp, model)
        if p is not None and p.size == 3:
            ax.plot(p[a], p[b], "D", color="#9467bd", ms=6)
    contact = getattr(task, "contact", None)
    if contact is not None and len(contact.surface.point) == 3:
        n = np.asarray(contact.surface.normal, float)
        p0 = np.asarray(contact.surface.point, float)
        if abs(n[3 - a - b]) > 0.99:       # the plane is seen edge-on only in other views
            return
        # the plane's trace in this view: points x with n·(x - p0) = 0 and the third
        # coordinate at p0's value
        t2 = np.array([-n[b], n[a]])
        if np.linalg.norm(t2) < 1e-9:
            return
        t2 /= np.linalg.norm(t2)
        c = np.array([p0[a], p0[b]])
        L = 10.0
        ax.plot([c[0] - L * t2[0], c[0] + L * t2[0]], [c[1] - L * t2[1], c[1] + L * t2[1]],
                color="#8c6d4f", lw=2)
        if contact.press is not None and contact.press.at is not None:
            at = contact.press.at
            ax.plot(at[a], at[b], "v", color="#d62728", ms=8)
