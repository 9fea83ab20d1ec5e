"""What the plots draw besides the trajectories: the tool and the linkage at given q (forward
kinematics), and the task's scene (obstacles, waypoints, contact surface) in 2-D and 3-D."""
from __future__ import annotations

import casadi as ca
import numpy as np
from matplotlib.patches import Circle, Polygon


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


def scene_points(problem, model, dim: int) -> np.ndarray:
    """(dim, n) points the scene must show (obstacle extents, waypoints, contact points)."""
    task = _task(problem)
    pts = []
    if task is None:
        return np.zeros((dim, 0))
    for ob in getattr(task, "obstacles", []) or []:
        b = ob.ball
        c = np.asarray(b.center, float)
        if c.size == dim:
            for s in (-1, 1):
                for i in range(dim):
                    e = np.zeros(dim)
                    e[i] = s * b.radius
                    pts.append(c + e)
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


def draw_scene_2d(ax, problem, model, bounds):
    """Obstacles (circles), waypoints (with their tolerance), the contact surface (a line
    with the solid side hatched) and the press point, on a planar axis. ``bounds``:
    (xmin, xmax, ymin, ymax) the scene should cover."""
    task = _task(problem)
    if task is None:
        return
    for k, ob in enumerate(getattr(task, "obstacles", []) or []):
        b = ob.ball
        if len(b.center) != 2:
            continue
        ax.add_patch(Circle(b.center, b.radius, facecolor="#7f7f7f", alpha=0.35,
                            edgecolor="#404040", lw=1.0, label="obstacle" if k == 0 else None))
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


def _sphere(ax, center, r, **kw):
    u, v = np.mgrid[0:2 * np.pi:16j, 0:np.pi:9j]
    ax.plot_wireframe(center[0] + r * np.cos(u) * np.sin(v), center[1] + r * np.sin(u) * np.sin(v),
                      center[2] + r * np.cos(v), **kw)


def draw_scene_3d(ax, problem, model, bounds):
    """The same scene on a 3-D axis: obstacles as wire spheres, the surface as a plane."""
    task = _task(problem)
    if task is None:
        return
    for k, ob in enumerate(getattr(task, "obstacles", []) or []):
        b = ob.ball
        if len(b.center) == 3:
            _sphere(ax, np.asarray(b.center, float), b.radius, color="#7f7f7f", lw=0.5,
                    alpha=0.6, label="obstacle" if k == 0 else None)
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


def _draw_scene_projection(ax, problem, model, axes_ij):
    """A 3-D scene projected onto the coordinate plane axes_ij (spheres become discs)."""
    task = _task(problem)
    if task is None:
        return
    a, b = axes_ij
    for ob in getattr(task, "obstacles", []) or []:
        ball = ob.ball
        if len(ball.center) == 3:
            ax.add_patch(Circle((ball.center[a], ball.center[b]), ball.radius,
                                facecolor="#7f7f7f", alpha=0.35, edgecolor="#404040"))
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
