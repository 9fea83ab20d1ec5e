"""Models from energies: the Euler-Lagrange method of the seed chapter.

With the Lagrangian L = T − V and the Rayleigh dissipation function F(q̇):

    M(q)  = ∂²T/∂q̇²                       (T is quadratic in q̇)
    C_kj  = Σ_i c_ijk q̇_i,  c_ijk = ½(∂m_kj/∂q_i + ∂m_ki/∂q_j − ∂m_ij/∂q_k)
    g(q)  = ∂V/∂q
    d(q̇) = ∂F/∂q̇

so that d/dt ∂L/∂q̇ − ∂L/∂q + ∂F/∂q̇ = τ becomes M q̈ + C q̇ + g + ∂F/∂q̇ = τ.
"""
from __future__ import annotations

from typing import Mapping, NamedTuple, Sequence

import casadi as ca
import numpy as np

from .. import limits
from ..errors import ConfigError
from .expressions import FUNCTIONS, parse_expression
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
    names = list(joint_names) if joint_names is not None else [f"q{i + 1}" for i in range(nq)]
    for i in range(nq):
        # a rate missing from T leaves a zero row in M: forward dynamics would divide by 0
        if all(ca.SX(M[i, j]).is_zero() for j in range(nq)):
            raise ConfigError(f"kinetic energy does not depend on the rate 'd{names[i]}' "
                              "(the mass matrix would be singular)", "model.lagrangian.kinetic")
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
        if n in FUNCTIONS:
            raise ConfigError(f"{what} {n!r} is the name of a function "
                              f"({', '.join(FUNCTIONS)})", path)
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
    def latex():  # derived on first read of model.latex (sympy takes a while)
        return energy_latex(coordinates, kinetic, potential, dissipation, params, inputs)
    return from_energies(name, q, dq, T, V, F, B=B, tip=tip_expr, joint_names=coordinates,
                         params=params, latex=latex,
                         source={"lagrangian": {"kinetic": kinetic, "potential": potential,
                                                "dissipation": dissipation}})


class EnergyEquations(NamedTuple):
    """The Euler-Lagrange equations in sympy, one per coordinate i:

        d/dt ∂L/∂q̇_i − ∂L/∂q_i + ∂F/∂q̇_i = Σ_j a_ij q̈_j + r_i(q, q̇)

    ``a`` (nq × nq nested lists, the mass matrix) and ``r`` (nq) are sympy expressions in
    the symbols ``q``, ``dq``, ``ddq`` (lists, nq) and ``params`` (name -> Symbol);
    ``display`` maps each of those coordinate symbols to its LaTeX (x, \\dot{x}, \\ddot{x})."""

    q: list
    dq: list
    ddq: list
    params: dict
    a: list
    r: list
    display: dict


def _accent(accent: str, base: str) -> str:
    r"""``\theta_{1}`` -> ``\dot{\theta}_{1}`` (the accent goes on the head, not the index)."""
    head, sep, tail = base.partition("_")
    return f"{accent}{{{head}}}{sep}{tail}"


class LatexTooLarge(Exception):
    """The energies would expand to more terms than the printed equations may take."""

    def __init__(self, terms: int, bound: float):
        self.terms, self.bound = terms, bound
        super().__init__(f"{terms} > {bound:g}")


_TERM_CAP = 10 ** 12


def expanded_terms(e) -> int:
    """An upper estimate of the number of terms of ``sympy.expand(e)``, read from the tree
    without expanding it: a sum adds, a product multiplies, a power of a k-term sum to the n
    gives C(n + k - 1, k - 1) (capped at 10**12)."""
    import math as _m

    if e.is_Add:
        return min(_TERM_CAP, sum(expanded_terms(a) for a in e.args))
    if e.is_Mul:
        n = 1
        for a in e.args:
            n = min(_TERM_CAP, n * expanded_terms(a))
        return n
    if e.is_Pow and e.exp.is_Integer and e.exp > 0:
        k, n = expanded_terms(e.base), int(e.exp)
        if k == 1:
            return 1
        if n > 10 ** 6:
            return _TERM_CAP
        return min(_TERM_CAP, _m.comb(n + k - 1, k - 1))
    return 1


def energy_equations(coordinates, kinetic, potential, dissipation=None,
                     params=None, max_terms: float | None = None) -> EnergyEquations:
    """Derive the equations of motion from the energy texts with sympy (independently of
    CasADi, so that they are a cross-check of :func:`from_lagrangian_spec`).

    ``max_terms``: refuse (:class:`LatexTooLarge`, before anything is expanded) energies whose
    expansion, times the number of coordinates, would have more terms than that."""
    import sympy as sp

    def num(v):
        return sp.Integer(v) if isinstance(v, int) else sp.nsimplify(v, rational=True)

    coordinates = list(coordinates)
    # The coordinate symbols' names start with '~' so that sympy, which orders the factors
    # of a product by name, prints coefficients first (m \ddot{x}, not \ddot{x} m); the
    # printed names come from ``display``.
    q = [sp.Symbol(f"~1{c}") for c in coordinates]
    dq = [sp.Symbol(f"~2{c}") for c in coordinates]
    ddq = [sp.Symbol(f"~3{c}") for c in coordinates]
    par = {k: sp.Symbol(k) for k in (params or {})}
    names: dict[str, object] = dict(par)
    display = {}
    for c, s, ds, dds in zip(coordinates, q, dq, ddq):
        names[c], names["d" + c] = s, ds
        base = sp.latex(sp.Symbol(c))
        display[s], display[ds], display[dds] = base, _accent(r"\dot", base), _accent(r"\ddot", base)
    funcs = {"sin": sp.sin, "cos": sp.cos, "tan": sp.tan, "exp": sp.exp, "log": sp.log,
             "sqrt": sp.sqrt, "abs": sp.Abs}

    def parse(text):
        return sp.sympify(parse_expression(text, names, functions=funcs, number=num))

    T, V = parse(kinetic), parse(potential)
    F = parse(dissipation) if dissipation else sp.Integer(0)
    if max_terms is not None:
        size = len(coordinates) * sum(expanded_terms(e) for e in (T, V, F))
        if size > max_terms:
            raise LatexTooLarge(size, max_terms)
    L = T - V
    n = len(coordinates)
    a, r = [], []
    for i in range(n):
        p = sp.diff(L, dq[i])
        # d/dt ∂L/∂q̇_i by the chain rule (L has no explicit time dependence)
        e = sum(sp.diff(p, q[j]) * dq[j] + sp.diff(p, dq[j]) * ddq[j] for j in range(n))
        e = sp.expand(e - sp.diff(L, q[i]) + sp.diff(F, dq[i]))
        row = [sp.factor(sp.trigsimp(e.coeff(ddq[j]))) for j in range(n)]
        a.append(row)
        r.append(sp.trigsimp(sp.expand(e - sum(c * d for c, d in zip(row, ddq)))))
    return EnergyEquations(q, dq, ddq, par, a, r, display)


def latex_skipped(terms: int, bound: float) -> str:
    """The note printed instead of equations too large to derive and print."""
    env = limits.LIMITS["latex.terms"].env
    return (r"\text{(equations of motion not printed: the energies expand to about "
            f"{terms:,} terms, over the limit latex.terms = {bound:g}; raise it with {env}"
            r" or --allow-large)}")


def energy_latex(coordinates, kinetic, potential, dissipation=None, params=None, inputs=None) -> str:
    """The derived equations of motion in LaTeX, one line per coordinate, mass-matrix terms
    first: ``m \\ddot{x} + c \\dot{x} + k x = \\tau_{x}`` (lines joined by ``\\\\``).
    Kept between runs (:mod:`workbench.compute.memo`): sympy takes seconds for an arm."""
    from ..compute.memo import memo
    args = (list(coordinates), kinetic, potential, dissipation,
            sorted((params or {}).items()), None if inputs is None else list(inputs),
            limits.bound("latex.terms"))
    out = memo("energy_latex", tuple(repr(a) for a in args),
               lambda: _energy_latex(coordinates, kinetic, potential, dissipation, params,
                                     inputs).encode("utf-8"), libraries=("sympy",))
    return out.decode("utf-8")


def _energy_latex(coordinates, kinetic, potential, dissipation=None, params=None,
                  inputs=None) -> str:
    try:
        import sympy as sp
    except ImportError:  # pragma: no cover - sympy is a dependency
        return ""
    bound = limits.bound("latex.terms")
    try:
        eq = energy_equations(coordinates, kinetic, potential, dissipation, params,
                              max_terms=bound)
    except LatexTooLarge as exc:
        return latex_skipped(exc.terms, exc.bound)
    inputs = list(coordinates) if inputs is None else list(inputs)

    def tex(e):
        return sp.latex(e, symbol_names=eq.display)

    lines = []
    for i, c in enumerate(coordinates):
        parts = []
        for coef, dd in zip(eq.a[i], eq.ddq):
            if coef == 0:
                continue
            d = eq.display[dd]
            if coef == 1:
                parts.append(d)
            elif coef == -1:
                parts.append("-" + d)
            elif isinstance(coef, sp.Add):
                parts.append(rf"\left({tex(coef)}\right) {d}")
            else:
                parts.append(f"{tex(coef)} {d}")
        if eq.r[i] != 0:
            parts.append(tex(eq.r[i]))
        lhs = parts[0] if parts else "0"
        for part in parts[1:]:
            lhs += f" - {part[1:].lstrip()}" if part.startswith("-") else f" + {part}"
        rhs = f"\\tau_{{{eq.display[eq.q[i]]}}}" if c in inputs else "0"
        lines.append(f"{lhs} = {rhs}")
    return " \\\\\n".join(lines)
