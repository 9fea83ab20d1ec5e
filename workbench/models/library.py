"""The built-in models of the problem format, and ``build_model``.

Every library model except ``n_link_planar`` is written as energies and goes through
:func:`from_energies` (the Euler-Lagrange route); ``n_link_planar`` goes through the
serial-chain route (spatial RNEA/CRBA), and the tests check the two routes agree.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable, Mapping

import casadi as ca
import numpy as np
from pydantic import ValidationError

from .. import limits
from ..errors import ConfigError, format_validation_error
from .lagrangian import energy_latex, from_energies, from_lagrangian_spec
from .model import Model
from .sanity import check_model
from .spec import ModelSpec


def _rot2(a):
    return ca.vertcat(ca.horzcat(ca.cos(a), -ca.sin(a)), ca.horzcat(ca.sin(a), ca.cos(a)))


# The energies of the energy-route builtins as problem-file text: the source of their printed
# equations of motion (model.latex, derived by sympy); tests check that these texts give the
# same model as the SX below.
_TWO_LINK_TEXT = {
    "coordinates": ["theta1", "theta2"],
    "kinetic": "0.5*(m1*lc1^2 + I1)*dtheta1^2 + 0.5*I2*(dtheta1 + dtheta2)^2"
               " + 0.5*m2*(l1^2*dtheta1^2 + lc2^2*(dtheta1 + dtheta2)^2"
               " + 2*l1*lc2*dtheta1*(dtheta1 + dtheta2)*cos(theta2))",
    "potential": "g*(m1*lc1*sin(theta1) + m2*(l1*sin(theta1) + lc2*sin(theta1 + theta2)))",
    "dissipation": "0.5*b1*dtheta1^2 + 0.5*b2*dtheta2^2",
}
ENERGY_TEXT: dict[str, dict] = {
    "mass_spring_damper": {"coordinates": ["x"], "kinetic": "0.5*m*dx^2",
                           "potential": "0.5*k*x^2", "dissipation": "0.5*c*dx^2"},
    "pendulum": {"coordinates": ["theta"], "kinetic": "0.5*(I + m*lc^2)*dtheta^2",
                 "potential": "-m*g*lc*cos(theta)", "dissipation": "0.5*b*dtheta^2"},
    "two_link_planar": dict(_TWO_LINK_TEXT),
    "acrobot": dict(_TWO_LINK_TEXT, inputs=["theta2"]),
    "cart_pole": {"coordinates": ["x", "theta"],
                  "kinetic": "0.5*(mc + mp)*dx^2 + mp*l*dx*dtheta*cos(theta)"
                             " + 0.5*mp*l^2*dtheta^2",
                  "potential": "-mp*g*l*cos(theta)", "inputs": ["x"]},
}


def _latex(name: str, params: Mapping[str, Any]):
    """model.latex of a builtin, derived on first read (see :class:`Model`)."""
    text = ENERGY_TEXT[name]
    return lambda: energy_latex(text["coordinates"], text["kinetic"], text["potential"],
                                text.get("dissipation"), params, text.get("inputs"))


def planar_chain_energies(q, dq, masses, lengths, lcs, inertias, g):
    """T, V and the tip of a planar chain, angles relative, the first from the +x axis,
    gravity along −y:  p_ci = Σ_{j<i} l_j e(φ_j) + lc_i e(φ_i),  φ_i = q_1 + … + q_i,
    T = Σ ½ m_i |ṗ_ci|² + ½ I_i φ̇_i²,   V = Σ m_i g y_ci.

    |ṗ_ci|² is written with relative angles only,
    |ṗ_ci|² = Σ_j a_j² φ̇_j² + 2 Σ_{k<j} a_j a_k φ̇_j φ̇_k cos(φ_j − φ_k)
    (a_j = l_j for j < i, a_i = lc_i), so that M comes out in the compact textbook form
    (a + 2b cos q2 for two links) rather than as cos² + sin² sums that SX never cancels:
    the planner evaluates these expressions and their Hessians thousands of times.
    """
    n = q.shape[0]
    dphi = [ca.sum1(dq[: i + 1]) for i in range(n)]          # absolute angular rates
    # cos(φ_j − φ_k) for k < j: relative angle q_{k+1} + … + q_j
    crel = {(j, k): ca.cos(ca.sum1(q[k + 1: j + 1])) for j in range(n) for k in range(j)}
    T = 0
    V = 0
    base = ca.SX.zeros(2, 1)
    phi = 0
    for i in range(n):
        a = [lengths[j] for j in range(i)] + [lcs[i]]
        v2 = 0
        for j in range(i + 1):
            v2 = v2 + a[j] ** 2 * dphi[j] ** 2
            for k in range(j):
                v2 = v2 + 2 * a[j] * a[k] * dphi[j] * dphi[k] * crel[(j, k)]
        T = T + 0.5 * masses[i] * v2 + 0.5 * inertias[i] * dphi[i] ** 2
        phi = phi + q[i]
        e = ca.vertcat(ca.cos(phi), ca.sin(phi))
        V = V + masses[i] * g * (base[1] + lcs[i] * e[1])
        base = base + lengths[i] * e
    return T, V, base, _rot2(phi)


def _params(defaults: dict, given: Mapping[str, Any] | None, model: str) -> dict:
    given = dict(given or {})
    unknown = sorted(set(given) - set(defaults))
    if unknown:
        raise ConfigError(f"unknown parameter(s) {unknown} for builtin '{model}'; known: "
                          f"{sorted(defaults)}", "model.params")
    out = dict(defaults)
    for k, v in given.items():
        if isinstance(defaults[k], list):
            if not isinstance(v, (list, tuple)):
                raise ConfigError(f"expected a list, got {v!r}", f"model.params.{k}")
            out[k] = [float(x) for x in v]
        else:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ConfigError(f"expected a number, got {v!r}", f"model.params.{k}")
            out[k] = float(v)
    for k in given:
        vals = out[k] if isinstance(out[k], list) else [out[k]]
        if not all(math.isfinite(x) for x in vals):
            raise ConfigError(f"expected finite numbers, got {out[k]!r}", f"model.params.{k}")
        positive = k in _POSITIVE or k.rstrip("0123456789") in _POSITIVE
        nonneg = k in _NONNEGATIVE or k.rstrip("0123456789") in _NONNEGATIVE
        if positive and any(not x > 0 for x in vals):
            raise ConfigError(f"must be > 0 (a mass or a length), got {out[k]!r}",
                              f"model.params.{k}")
        if nonneg and any(not x >= 0 for x in vals):
            raise ConfigError(f"must be >= 0, got {out[k]!r}", f"model.params.{k}")
    return out


# physical parameters of the library: masses and lengths are positive, inertias, damping
# and stiffness are not negative (a negative mass would make M indefinite)
_POSITIVE = {"m", "mc", "mp", "l", "masses", "lengths"}
_NONNEGATIVE = {"lc", "I", "b", "c", "k", "lcs", "inertias", "damping"}


def mass_spring_damper(params=None, mass_scale=1.0) -> Model:
    """m ẍ + c ẋ + k x = u   (T = ½ m ẋ², V = ½ k x², F = ½ c ẋ²)."""
    p = _params({"m": 1.0, "k": 40.0, "c": 0.8}, params, "mass_spring_damper")
    q, dq = ca.SX.sym("q", 1), ca.SX.sym("dq", 1)
    m = p["m"] * mass_scale
    T = 0.5 * m * dq[0] ** 2
    V = 0.5 * p["k"] * q[0] ** 2
    F = 0.5 * p["c"] * dq[0] ** 2
    return from_energies("mass_spring_damper", q, dq, T, V, F, tip=ca.vertcat(q[0], 0),
                         joint_names=["x"], params=p, joint_types=["prismatic"],
                         gravity=[0.0, 0.0], tip_R=ca.SX.eye(2),
                         latex=_latex("mass_spring_damper", p))


def pendulum(params=None, mass_scale=1.0) -> Model:
    """θ = 0 hanging down: (I + m lc²) θ̈ + b θ̇ + m g lc sin θ = τ."""
    p = _params({"m": 1.0, "l": 1.0, "lc": 1.0, "I": 0.0, "b": 0.0, "g": 9.81}, params,
                "pendulum")
    q, dq = ca.SX.sym("q", 1), ca.SX.sym("dq", 1)
    m, inertia = p["m"] * mass_scale, p["I"] * mass_scale
    th = q[0]
    T = 0.5 * (inertia + m * p["lc"] ** 2) * dq[0] ** 2
    V = -m * p["g"] * p["lc"] * ca.cos(th)
    F = 0.5 * p["b"] * dq[0] ** 2
    tip = ca.vertcat(p["l"] * ca.sin(th), -p["l"] * ca.cos(th))
    R = _rot2(th - math.pi / 2)
    return from_energies("pendulum", q, dq, T, V, F, tip=tip, joint_names=["theta"],
                         params=p, gravity=[0.0, -p["g"]], tip_R=R, latex=_latex("pendulum", p))


_TWO_LINK = {"m1": 1.0, "m2": 1.0, "l1": 1.0, "l2": 1.0, "lc1": 0.5, "lc2": 0.5,
             "I1": None, "I2": None, "b1": 0.0, "b2": 0.0, "g": 9.81}


def _two_link(name, params, mass_scale, B):
    defaults = {k: (0.0 if v is None else v) for k, v in _TWO_LINK.items()}
    given = dict(params or {})
    p = _params(defaults, given, name)
    # rod inertias about the centre of mass unless given
    if "I1" not in given:
        p["I1"] = p["m1"] * p["l1"] ** 2 / 12.0
    if "I2" not in given:
        p["I2"] = p["m2"] * p["l2"] ** 2 / 12.0
    s = mass_scale
    q, dq = ca.SX.sym("q", 2), ca.SX.sym("dq", 2)
    T, V, tip, R = planar_chain_energies(q, dq, [s * p["m1"], s * p["m2"]], [p["l1"], p["l2"]],
                                         [p["lc1"], p["lc2"]], [s * p["I1"], s * p["I2"]], p["g"])
    F = 0.5 * (p["b1"] * dq[0] ** 2 + p["b2"] * dq[1] ** 2)
    return from_energies(name, q, dq, T, V, F, B=B, tip=tip, joint_names=["theta1", "theta2"],
                         params=p, gravity=[0.0, -p["g"]], tip_R=R, latex=_latex(name, p))


def two_link_planar(params=None, mass_scale=1.0) -> Model:
    """Seed Lagrange example 2; angles from the +x axis (θ2 relative), gravity along −y."""
    return _two_link("two_link_planar", params, mass_scale, np.eye(2))


def acrobot(params=None, mass_scale=1.0) -> Model:
    """The two-link arm with only the elbow (θ2) driven."""
    return _two_link("acrobot", params, mass_scale, np.array([[0.0], [1.0]]))


def cart_pole(params=None, mass_scale=1.0) -> Model:
    """Kelly (2017): cart x, pole angle θ (0 = hanging down), point mass mp at distance l.

    T = ½ (mc + mp) ẋ² + mp l ẋ θ̇ cos θ + ½ mp l² θ̇²,   V = −mp g l cos θ;  only x driven.
    """
    p = _params({"mc": 1.0, "mp": 0.3, "l": 0.5, "g": 9.81}, params, "cart_pole")
    q, dq = ca.SX.sym("q", 2), ca.SX.sym("dq", 2)
    mc, mp = p["mc"] * mass_scale, p["mp"] * mass_scale
    x, th = q[0], q[1]
    pole = ca.vertcat(x + p["l"] * ca.sin(th), -p["l"] * ca.cos(th))
    vp = ca.mtimes(ca.jacobian(pole, q), dq)
    T = 0.5 * mc * dq[0] ** 2 + 0.5 * mp * ca.dot(vp, vp)
    V = mp * p["g"] * pole[1]
    return from_energies("cart_pole", q, dq, T, V, None, B=np.array([[1.0], [0.0]]), tip=pole,
                         joint_names=["x", "theta"], params=p, gravity=[0.0, -p["g"]],
                         tip_R=_rot2(th - math.pi / 2), joint_types=["prismatic", "continuous"],
                         latex=_latex("cart_pole", p))


def n_link_planar(params=None, mass_scale=1.0) -> Model:
    """A planar chain of n links, built with the spatial chain algorithms (RNEA/CRBA)."""
    given = dict(params or {})
    n = given.get("n")
    if n is None:
        # n follows the first list given (masses, lengths, ...), else 3 links
        lists = [given[k] for k in ("masses", "lengths", "lcs", "inertias", "damping")
                 if isinstance(given.get(k), (list, tuple))]
        n = len(lists[0]) if lists else 3
    elif (isinstance(n, bool) or not isinstance(n, (int, float)) or not math.isfinite(n)
          or n != int(n)):
        raise ConfigError(f"expected a whole number of links, got {n!r}", "model.params.n")
    n = int(n)
    if n < 1:
        raise ConfigError(f"n must be >= 1, got {n}", "model.params.n")
    limits.check("model.joints", n, "model.params.n", "links",
                 " (the symbolic dynamics grow as the cube of it)")
    defaults = {"n": float(n), "masses": [1.0] * n, "lengths": [1.0] * n, "lcs": [],
                "inertias": [], "damping": [], "g": 9.81}
    p = _params(defaults, given, "n_link_planar")
    for key in ("masses", "lengths", "lcs", "inertias", "damping"):
        if p[key] and len(p[key]) != n:
            raise ConfigError(f"expected {n} values (n = {n}), got {len(p[key])}",
                              f"model.params.{key}")
    from .chain import n_link_planar as chain_n_link
    masses = [m * mass_scale for m in p["masses"]]
    inertias = [i * mass_scale for i in p["inertias"]] or None
    return chain_n_link(n, masses, p["lengths"], lcs=p["lcs"] or None, inertias=inertias,
                        g=p["g"], damping=p["damping"] or None)


LIBRARY: dict[str, Callable[..., Model]] = {
    "mass_spring_damper": mass_spring_damper,
    "pendulum": pendulum,
    "two_link_planar": two_link_planar,
    "cart_pole": cart_pole,
    "acrobot": acrobot,
    "n_link_planar": n_link_planar,
}


def _validated(spec: Mapping) -> dict:
    """A ``model:`` mapping checked against :class:`.spec.ModelSpec` (unknown keys and wrong
    types are errors naming their path, as in a problem file)."""
    try:
        return ModelSpec.model_validate(dict(spec)).model_dump(exclude_none=True)
    except ValidationError as exc:
        raise format_validation_error(exc, prefix=("model",)) from None


_URDF_PATHS = {None: "model.urdf", "urdf": "model.urdf", "tip": "model.tip", "base": "model.base",
               "lock": "model.lock"}


def build_model(spec, base_dir: str | Path | None = None, *, mass_scale: float = 1.0) -> Model:
    """Build a model from a ``model:`` section (a dict, or the validated ``ModelSpec``).

    ``base_dir`` resolves a relative URDF path (the problem file's folder; a validated spec
    already holds an absolute path). ``mass_scale`` multiplies every mass and inertia (used
    for a tracking plant with model error).
    """
    if hasattr(spec, "model_dump"):
        spec = spec.model_dump(exclude_none=True)
    if not isinstance(spec, Mapping):
        raise ConfigError(f"expected a mapping with one of builtin/urdf/lagrangian, got {spec!r}",
                          "model")
    spec = _validated(spec)
    forms = [k for k in ("builtin", "urdf", "lagrangian") if spec.get(k) is not None]
    if len(forms) != 1:
        raise ConfigError(f"exactly one of builtin, urdf, lagrangian is needed, got {forms or 'none'}",
                          "model")
    form = forms[0]
    if form == "builtin":
        name = spec["builtin"]
        if name not in LIBRARY:
            raise ConfigError(f"unknown builtin {name!r}; known: {', '.join(LIBRARY)}",
                              "model.builtin")
        model = LIBRARY[name](spec.get("params"), mass_scale=mass_scale)
        model.source = {"builtin": name, "params": dict(spec.get("params") or {})}
        check_model(model, paths={"model": "model.params"})
        return model
    if form == "urdf":
        from .urdf import load_urdf
        path = Path(spec["urdf"])
        if not path.is_absolute() and base_dir is not None:
            path = Path(base_dir) / path
        if spec.get("tip") is None:
            raise ConfigError("a URDF model needs 'tip' (the end-effector link or frame)",
                              "model.tip")
        try:
            return load_urdf(str(path), tip=spec["tip"], base=spec.get("base"),
                             lock=spec.get("lock"),
                             gravity=spec.get("gravity", (0.0, 0.0, -9.81)),
                             mass_scale=mass_scale,
                             damping=spec.get("damping") is not False,
                             friction=spec.get("friction") is not False)
        except ConfigError as exc:
            # the reader names its own arguments (tip, base, lock); name the problem-file keys
            if exc.path not in _URDF_PATHS:
                raise
            msg = str(exc)
            if exc.path is not None:
                msg = msg.removeprefix(f"{exc.path}: ")
            raise ConfigError(msg, _URDF_PATHS[exc.path]) from None
    lag = spec["lagrangian"]
    limits.check("model.joints", len(lag["coordinates"]), "model.lagrangian.coordinates",
                 "coordinates", " (the symbolic dynamics grow as the cube of it)")
    model = from_lagrangian_spec(lag["coordinates"], lag["kinetic"], lag.get("potential", "0"),
                                 lag.get("dissipation"), lag.get("params"), lag.get("inputs"),
                                 lag.get("tip"), mass_scale=mass_scale)
    p = "model.lagrangian"
    check_model(model, paths={"M": f"{p}.kinetic", "T": f"{p}.kinetic", "V": f"{p}.potential",
                              "D": f"{p}.dissipation", "model": p})
    return model
