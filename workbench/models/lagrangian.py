"""Models from energies: the Euler-Lagrange method of the seed chapter.

With the Lagrangian L = T − V and the Rayleigh dissipation function F(q̇):

    M(q)  = ∂²T/∂q̇²                       (T is quadratic in q̇)
    C_kj  = Σ_i c_ijk q̇_i,  c_ijk = ½(∂m_kj/∂q_i + ∂m_ki/∂q_j − ∂m_ij/∂q_k)
    g(q)  = ∂V/∂q
    d(q̇) = ∂F/∂q̇

so that d/dt ∂L/∂q̇ − ∂L/∂q + ∂F/∂q̇ = τ becomes M q̈ + C q̇ + g + ∂F/∂q̇ = τ.
"""
from __future__ import annotations

from typing import Mapping, Sequence

import casadi as ca
import numpy as np

from ..errors import ConfigError
from .expressions import parse_expression
from .model import Limits, Model


def from_energies(name: str, q: ca.SX, dq: ca.SX, T: ca.SX, V: ca.SX, F: ca.SX | None = None,
                  *, B=None, tip: ca.SX | None = None, joint_names=None, limits: Limits | None = None,
                  gravity=None, tip_R: ca.SX | None = None, params=None, latex=None,
                  joint_types=None, source=None) -> Model:
    """Build a :class:`Model` from T(q, q̇), V(q) and F(q̇) given as SX expressions."""
    nq = q.shape[0]
    M = ca.hessian(T, dq)[0]
    # T must be a quadratic form in q̇: its Hessian in q̇ must not depend on q̇.
    if ca.depends_on(M, dq):
        raise ConfigError("kinetic energy must be quadratic in the rates (its Hessian in dq "
                          "depends on dq)", "model.lagrangian.kinetic")
    if ca.depends_on(V, dq):
        raise ConfigError("potential energy must not depend on the rates",
                          "model.lagrangian.potential")
    g = ca.gradient(V, q)
    if F is None:
        D = ca.SX.zeros(nq, 1)
    else:
        if ca.depends_on(F, q):
            raise ConfigError("dissipation F must be a function of the rates only",
                              "model.lagrangian.dissipation")
        D = ca.gradient(F, dq)
    return Model(name=name, q=q, dq=dq, M_expr=M, g_expr=g, damping_expr=D, B=B,
                 tip_expr=tip, joint_names=joint_names, limits=limits, T_expr=T, V_expr=V,
                 gravity=None if gravity is None else np.asarray(gravity, float),
                 tip_R_expr=tip_R, params=dict(params or {}), latex=latex,
                 joint_types=joint_types, source=dict(source or {}))


def _check_names(names, what, path):
    import keyword
    seen = set()
    for n in names:
        if not isinstance(n, str) or not n.isidentifier() or keyword.iskeyword(n):
            raise ConfigError(f"{what} {n!r} is not a valid name", path)
        if n in seen:
            raise ConfigError(f"{what} {n!r} appears twice", path)
        seen.add(n)


def from_lagrangian_spec(coordinates: Sequence[str], kinetic: str, potential: str,
                         dissipation: str | None = None, params: Mapping[str, float] | None = None,
                         inputs: Sequence[str] | None = None, tip: Sequence[str] | None = None,
                         name: str = "lagrangian", mass_scale: float = 1.0) -> Model:
    """Build a model from the ``model: lagrangian:`` section (expression strings).

    ``mass_scale`` multiplies the kinetic energy (M and C); V is left as written, since a
    spring's potential is not a mass (documented in the README).
    """
    path = "model.lagrangian"
    coordinates = list(coordinates)
    params = dict(params or {})
    if not coordinates:
        raise ConfigError("needs at least one coordinate", f"{path}.coordinates")
    _check_names(coordinates, "coordinate", f"{path}.coordinates")
    rates = ["d" + c for c in coordinates]
    _check_names(list(params), "parameter", f"{path}.params")
    clash = (set(coordinates) | set(rates)) & set(params)
    if clash:
        raise ConfigError(f"parameter names clash with coordinates or rates: {sorted(clash)}",
                          f"{path}.params")
    q = ca.SX.sym("q", len(coordinates))
    dq = ca.SX.sym("dq", len(coordinates))
    sym: dict[str, object] = {}
    for i, c in enumerate(coordinates):
        sym[c] = q[i]
        sym["d" + c] = dq[i]
    for k, v in params.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f"expected a number, got {v!r}", f"{path}.params.{k}")
        sym[k] = float(v)
    T = mass_scale * parse_expression(kinetic, sym, f"{path}.kinetic")
    V = parse_expression(potential, sym, f"{path}.potential")
    F = parse_expression(dissipation, sym, f"{path}.dissipation") if dissipation else None
    T, V = ca.SX(T), ca.SX(V)
    F = None if F is None else ca.SX(F)
    if inputs is None:
        B = np.eye(len(coordinates))
    else:
        inputs = list(inputs)
        unknown = [i for i in inputs if i not in coordinates]
        if unknown:
            raise ConfigError(f"unknown input coordinate(s) {unknown}; coordinates are "
                              f"{coordinates}", f"{path}.inputs")
        B = np.zeros((len(coordinates), len(inputs)))
        for j, name_i in enumerate(inputs):
            B[coordinates.index(name_i), j] = 1.0
    tip_expr = None
    if tip is not None:
        tip = list(tip)
        if len(tip) not in (2, 3):
            raise ConfigError(f"tip needs 2 or 3 expressions, got {len(tip)}", f"{path}.tip")
        tip_expr = ca.vertcat(*[ca.SX(parse_expression(e, sym, f"{path}.tip[{i}]"))
                                for i, e in enumerate(tip)])
        if ca.depends_on(tip_expr, dq):
            raise ConfigError("tip position must not depend on the rates", f"{path}.tip")
    latex = energy_latex(coordinates, kinetic, potential, dissipation, params, inputs)
    return from_energies(name, q, dq, T, V, F, B=B, tip=tip_expr, joint_names=coordinates,
                         params=params, latex=latex,
                         source={"lagrangian": {"kinetic": kinetic, "potential": potential,
                                                "dissipation": dissipation}})


def energy_latex(coordinates, kinetic, potential, dissipation=None, params=None, inputs=None) -> str:
    """The derived equations of motion in LaTeX (sympy does the symbolic algebra here,
    independently of CasADi, so the printed equations are also a cross-check)."""
    try:
        import sympy as sp
    except ImportError:  # pragma: no cover - sympy is a dependency
        return ""
    def num(v):
        return sp.Integer(v) if isinstance(v, int) else sp.nsimplify(v, rational=True)

    t = sp.Symbol("t")
    qs = [sp.Function(c)(t) for c in coordinates]
    names = {}
    plain_q = [sp.Symbol(c) for c in coordinates]
    plain_dq = [sp.Symbol("d" + c) for c in coordinates]
    for c, s, ds in zip(coordinates, plain_q, plain_dq):
        names[c] = s
        names["d" + c] = ds
    for k in (params or {}):
        names[k] = sp.Symbol(k)
    funcs = {"sin": sp.sin, "cos": sp.cos, "tan": sp.tan, "exp": sp.exp, "log": sp.log,
             "sqrt": sp.sqrt, "abs": sp.Abs}
    T = sp.sympify(parse_expression(kinetic, names, functions=funcs, number=num))
    V = sp.sympify(parse_expression(potential, names, functions=funcs, number=num))
    F = sp.sympify(parse_expression(dissipation, names, functions=funcs, number=num)) if dissipation else 0
    subs = {}
    for s, ds, qf in zip(plain_q, plain_dq, qs):
        subs[s] = qf
        subs[ds] = sp.diff(qf, t)
    L = (T - V).subs(subs)
    Fq = sp.sympify(F).subs(subs)
    lines = []
    inputs = list(coordinates) if inputs is None else list(inputs)
    for c, qf in zip(coordinates, qs):
        dqf = sp.diff(qf, t)
        eom = sp.diff(sp.diff(L, dqf), t) - sp.diff(L, qf) + sp.diff(Fq, dqf)
        eom = sp.simplify(sp.expand(eom))
        rhs = sp.Symbol(f"\\tau_{{{c}}}") if c in inputs else 0
        lines.append(sp.latex(sp.Eq(eom, rhs)))
    return " \\\\\n".join(lines)
