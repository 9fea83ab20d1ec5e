"""Points of a model's linkage, for stick-figure drawings and animations.

``link_points(model)`` returns a CasADi Function ``q -> P`` with ``P`` (dim, n_points): the
base, each joint and the tool, in the tool's (fk) coordinates, or ``None`` when the model's
geometry is not known (a model from energies with only a tip).
"""
from __future__ import annotations

import casadi as ca
import numpy as np


def _planar(q, lengths):
    pts = [ca.SX.zeros(2, 1)]
    phi = 0
    for i, L in enumerate(lengths):
        phi = phi + q[i]
        pts.append(pts[-1] + L * ca.vertcat(ca.cos(phi), ca.sin(phi)))
    return ca.horzcat(*pts)


def link_points(model) -> ca.Function | None:
    src = model.source or {}
    q = ca.SX.sym("q", model.nq)
    P = None
    if "urdf" in src:
        from .chain import frame_pose
        from .urdf import _lock, pin_model, urdf_chain
        pm = _lock(pin_model(src["urdf"]), dict(src.get("lock") or {}))
        chain = urdf_chain(pm, base=src.get("base"))
        cols = [ca.SX.zeros(3, 1)]
        for b in range(chain.n):
            cols.append(frame_pose(chain, q, b)[0])
        cols.append(ca.substitute(model.tip_expr, model.q, q))
        P = ca.horzcat(*cols)
    else:
        name = src.get("builtin")
        p = model.params or {}
        given = src.get("params") or {}
        if name in ("two_link_planar", "acrobot"):
            P = _planar(q, [p.get("l1", 1.0), p.get("l2", 1.0)])
        elif name == "n_link_planar":
            lengths = given.get("lengths") or [1.0] * model.nq
            P = _planar(q, lengths)
        elif name == "pendulum":
            P = ca.horzcat(ca.SX.zeros(2, 1), ca.substitute(model.tip_expr, model.q, q))
        elif name == "cart_pole":
            P = ca.horzcat(ca.vertcat(q[0], 0), ca.substitute(model.tip_expr, model.q, q))
        elif name == "mass_spring_damper":
            P = ca.horzcat(ca.DM([[-0.5], [0.0]]), ca.vertcat(q[0], 0))
    if P is None:
        if model.tip_expr is None:
            return None
        P = ca.substitute(model.tip_expr, model.q, q)
    return ca.Function("link_points", [q], [P], ["q"], ["P"])
