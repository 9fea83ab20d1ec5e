"""Task-space path constraints: tool waypoints, obstacles, the contact surface and the
press point, each a :class:`~.layout.Block` of rows on the tool positions at the points."""
from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from .layout import Block

if TYPE_CHECKING:
    from .nlp import TranscribedNLP


def task_space_blocks(nlp: "TranscribedNLP", Pp, t_nom, fixed) -> list[Block]:
    """Obstacles, tool waypoints and contact, minus the rows a fixed q already decides.

    A task-space constraint at a point whose q is fixed (start, goal, exact waypoint)
    has a zero Jacobian row there: with an equality that makes the constraint Jacobian
    rank-deficient (Ipopt then reports an infeasible problem), so it is left out when the
    fixed q satisfies it, and kept (to fail by name) when it does not."""
    ocp, task, model = nlp.ocp, nlp.ocp.task, nlp.ocp.model
    P, ne = nlp.P, nlp.ne
    out = []
    fk = model.fk

    def p_fixed(j):
        return np.array(fk(fixed[j])).reshape(-1)

    def keep_mask(js, check):
        keep = []
        for j in js:
            if j in fixed:
                ok = check(p_fixed(j))
                if ok:
                    nlp.dropped.append(f"at t={t_nom[j]:.4g} s (q fixed there)")
                    continue
            keep.append(j)
        return keep

    # tool waypoints
    press = task.contact.press if task.contact is not None else None
    at = np.asarray(press.at, float) if press is not None and press.at is not None else None
    for k, wp in enumerate(task.waypoints):
        if wp.ee is None:
            continue
        j = nlp.point_at(wp.t)
        ee = np.asarray(wp.ee, float)
        tol = float(wp.tol)
        if at is not None and ocp.in_window([t_nom[j]])[0] and np.allclose(ee, at, atol=max(tol, 1e-9)):
            nlp.dropped.append(f"waypoint {k} (the press point fixes it)")
            continue
        js = keep_mask([j], lambda p: np.all(np.abs(p - ee) <= tol + 1e-9))
        if not js:
            nlp.dropped[-1] = f"waypoint {k} " + nlp.dropped[-1]
            continue
        e = Pp[:, j] - ca.DM(ee)
        out.append(Block(f"waypoint{k}", e, np.full((ne, 1), -tol), np.full((ne, 1), tol),
                         [f"waypoint {k} ee[{i}]" for i in range(ne)], np.array([j]), "path"))
    # obstacles: the tool point keeps out of each (collision.distance's rows with a = b = p,
    # r = 0: for a sphere |p − c|² ≥ R², as before); the links' own rows are in .clearance
    col = getattr(ocp, "collision", None)
    shapes = col.obstacles if col is not None else task.obstacle_shapes()
    if shapes:
        from ..collision import distance as dist

        margin = float(col.tool_margin) if col is not None else 0.0
        p = ca.SX.sym("p", ne)
        p3 = ca.vertcat(p, ca.SX.zeros(3 - ne, 1)) if ne < 3 else p
        for k, sh in enumerate(shapes):
            g, lb = dist.clearance_rows(p3, p3, 0.0, sh, margin)
            lb = np.asarray(lb, float).reshape(-1)
            gf = ca.Function("tool_clearance", [p], [ca.vec(g)])
            js = keep_mask(range(P), lambda x: bool(np.all(
                np.asarray(gf(x), float).reshape(-1) >= lb - 1e-12)))
            if not js:
                continue
            e = gf.map(len(js))(Pp[:, js])
            out.append(Block(f"obstacle{k}", e, np.repeat(lb[:, None], len(js), axis=1),
                             np.full(e.shape, np.inf), [f"tool clearance to {sh.name}"] * e.shape[0],
                             np.array(js), "path"))
    # contact surface
    c = task.contact
    if c is not None:
        n = np.asarray(c.surface.normal, float)
        pt = np.asarray(c.surface.point, float)
        win = ocp.in_window(t_nom)
        outside = [j for j in range(P) if not win[j]]
        inside = [j for j in range(P) if win[j]]
        js = keep_mask(outside, lambda p: n @ (p - pt) >= -1e-9)
        if js:
            e = ca.mtimes(ca.DM(n).T, Pp[:, js] - ca.repmat(ca.DM(pt), 1, len(js)))
            out.append(Block("surface", e, np.zeros(e.shape), np.full(e.shape, np.inf),
                             ["surface clearance"], np.array(js), "path"))
        if inside:
            # p = at already puts the tool on the surface when `at` lies on it: then
            # n·(p − p_s) = 0 would be a redundant row and is left out
            if at is None or abs(n @ (at - pt)) > 1e-9:
                js = keep_mask(inside, lambda p: abs(n @ (p - pt)) <= 1e-8)
                if js:
                    e = ca.mtimes(ca.DM(n).T, Pp[:, js] - ca.repmat(ca.DM(pt), 1, len(js)))
                    out.append(Block("on_surface", e, np.zeros(e.shape), np.zeros(e.shape),
                                     ["on surface"], np.array(js), "path"))
            if at is not None:
                js = keep_mask(inside, lambda p: np.all(np.abs(p - at) <= 1e-8))
                if js:
                    e = Pp[:, js] - ca.repmat(ca.DM(at), 1, len(js))
                    out.append(Block("press_at", e, np.zeros(e.shape), np.zeros(e.shape),
                                     [f"press point ee[{i}]" for i in range(ne)],
                                     np.array(js), "path"))
    return out
