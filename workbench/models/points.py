"""Points of a model's linkage, for stick-figure drawings and animations.

``points_function(model)`` returns a CasADi Function ``q -> P`` with ``P`` (dim, n_points):
the base, each joint and the tool, in the tool's (fk) coordinates, or ``None`` when the
model's geometry is not known (a model from energies with only a tip). It is what
:attr:`Model.link_points <workbench.models.model.Model.link_points>` holds.

Where the points come from: a model whose builder gave ``joint_positions`` (the URDF reader,
from its chain) uses those; a builtin model is drawn from its parameters; any other model
with a tool is drawn as the tool alone.
"""
from __future__ import annotations

import casadi as ca


def _planar(q, lengths):
    pts = [ca.SX.zeros(2, 1)]
    phi = 0
    for i, L in enumerate(lengths):
        phi = phi + q[i]
        pts.append(pts[-1] + L * ca.vertcat(ca.cos(phi), ca.sin(phi)))
    return ca.horzcat(*pts)


def _builtin_points(model, q) -> ca.SX | None:
    """The base, joints and tool of a builtin model, from its parameters (None if unknown)."""
    src = model.source or {}
    name = src.get("builtin")
    p = model.params or {}
    given = src.get("params") or {}
    if name in ("two_link_planar", "acrobot"):
        return _planar(q, [p.get("l1", 1.0), p.get("l2", 1.0)])
    if name == "n_link_planar":
        return _planar(q, given.get("lengths") or [1.0] * model.nq)
    if name == "pendulum":
        return ca.horzcat(ca.SX.zeros(2, 1), ca.substitute(model.tip_expr, model.q, q))
    if name == "cart_pole":
        return ca.horzcat(ca.vertcat(q[0], 0), ca.substitute(model.tip_expr, model.q, q))
    if name == "mass_spring_damper":
        return ca.horzcat(ca.DM([[-0.5], [0.0]]), ca.vertcat(q[0], 0))
    return None


def points_function(model) -> ca.Function | None:
    q = ca.SX.sym("q", model.nq)
    if model.joint_positions is not None:
        P = ca.horzcat(model.joint_positions(q), ca.substitute(model.tip_expr, model.q, q))
    else:
        P = _builtin_points(model, q)
    if P is None:
        if model.tip_expr is None:
            return None
        P = ca.substitute(model.tip_expr, model.q, q)
    return ca.Function("link_points", [q], [P], ["q"], ["P"])
