"""The standard form every model is put in.

    M(q) q̈ + C(q, q̇) q̇ + g(q) + ∂F/∂q̇ = B u + J(q)ᵀ f_env

A :class:`Model` holds CasADi ``Function`` objects (SX inside) for each term. They are
callable with numbers (returning ``DM``) and with CasADi symbols (returning expressions),
so the planner, retimer and trackers all share one graph.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Callable, ClassVar

import casadi as ca
import numpy as np

from ..errors import ConfigError
from .points import points_function


def christoffel_C(M: ca.SX, q: ca.SX, dq: ca.SX) -> ca.SX:
    """Coriolis matrix from the Christoffel symbols of the first kind.

    c_ijk = ½(∂m_kj/∂q_i + ∂m_ki/∂q_j − ∂m_ij/∂q_k),   C_kj = Σ_i c_ijk q̇_i.

    With this choice Ṁ − 2C is skew-symmetric.
    """
    n = q.shape[0]
    # dM[i] = ∂M/∂q_i, (n, n)
    dM = [ca.jacobian(ca.vec(M), q[i]).reshape((n, n)) for i in range(n)]
    C = ca.SX.zeros(n, n)
    for k in range(n):
        for j in range(n):
            acc = 0
            for i in range(n):
                c_ijk = 0.5 * (dM[i][k, j] + dM[j][k, i] - dM[k][i, j])
                acc = acc + c_ijk * dq[i]
            C[k, j] = acc
    return ca.simplify(C) if n <= 3 else C


@dataclass(frozen=True)
class Limits:
    """Per-joint limits. Arrays have length nq except ``tau_max`` (nu). inf = unlimited."""

    q_lower: np.ndarray
    q_upper: np.ndarray
    dq_max: np.ndarray
    ddq_max: np.ndarray
    dddq_max: np.ndarray
    tau_max: np.ndarray
    ee_force_max: float = np.inf

    @staticmethod
    def unlimited(nq: int, nu: int) -> "Limits":
        inf = np.full(nq, np.inf)
        return Limits(-inf.copy(), inf.copy(), inf.copy(), inf.copy(), inf.copy(),
                      np.full(nu, np.inf))

    def updated(self, **kw) -> "Limits":
        kw = {k: (np.asarray(v, dtype=float) if k != "ee_force_max" else float(v))
              for k, v in kw.items()}
        return replace(self, **kw)


@dataclass
class Model:
    """A mechanical system in standard form, as named CasADi Functions.

    Build one with :func:`workbench.build_model`, :func:`from_energies` or the URDF reader;
    the constructor takes the SX expressions in the symbols ``q`` and ``dq`` (each (nq, 1)).

    The dissipation ∂F/∂q̇ has two parts: ``damping(dq)``, the viscous (linear) one, D q̇
    from F = ½ Σ dᵢ q̇ᵢ² (or a Lagrangian model's own ``dissipation``), and ``friction(dq)``,
    joint Coulomb friction in a smooth form, f_c ⊙ tanh(q̇ / ε) (the derivative of
    F_c = Σ f_c,i ε log cosh(q̇ᵢ / ε); ``coulomb`` (nq,) holds f_c and ``friction_eps`` ε, so
    that a simulator can use the exact f_c sign(q̇) instead).  Both are in ``bias``, the
    inverse and the forward dynamics (so in planning); the retimer's torque rows take
    ``damping`` as the coefficient of ṡ.

    Functions (all SX, named inputs and outputs):
      M(q) (nq, nq); C(q, dq) (nq, nq); g(q) (nq,); damping(dq) (nq,); friction(dq) (nq,);
      bias(q, dq) = C q̇ + g + ∂F/∂q̇; fk(q) (dim,); J(q) (dim, nq);
      inverse_dynamics(q, dq, ddq) = M q̈ + C q̇ + g + ∂F/∂q̇   (generalized force, nq);
      inverse_dynamics_ext(q, dq, ddq, f_env) = inverse_dynamics − Jᵀ f_env;
      forward_dynamics(q, dq, u) = M⁻¹(B u − bias);
      forward_dynamics_ext(q, dq, u, f_env) = M⁻¹(B u + Jᵀ f_env − bias);
      energy(q, dq) -> (T, V)   when the kinetic and potential energies are known.
    """

    name: str
    q: ca.SX
    dq: ca.SX
    M_expr: ca.SX
    g_expr: ca.SX
    damping_expr: ca.SX | None = None
    C_expr: ca.SX | None = None
    B: np.ndarray | None = None
    tip_expr: ca.SX | None = None
    joint_names: list[str] | None = None
    limits: Limits | None = None
    T_expr: ca.SX | None = None
    V_expr: ca.SX | None = None
    id_expr: ca.SX | None = None          # optional O(n) inverse dynamics (RNEA) in q, dq, ddq_sym
    ddq_sym: ca.SX | None = None
    gravity: np.ndarray | None = None      # in the tool (fk) coordinates, for payloads
    tip_R_expr: ca.SX | None = None        # tool orientation (dim, dim), for payload offsets
    params: dict = field(default_factory=dict)
    latex: str | None = None               # equations of motion, for energy models (or a
                                           # zero-argument callable giving them, run on first read)
    joint_types: list[str] | None = None   # revolute | continuous | prismatic
    source: dict = field(default_factory=dict)  # how it was built, for reports
    friction_expr: ca.SX | None = None     # smooth Coulomb friction in dq (nq, 1), in ∂F/∂q̇
    coulomb: np.ndarray | None = None      # (nq,) f_c of friction_expr (None: no friction)
    friction_eps: float | None = None      # ε of friction_expr's tanh(q̇ / ε)
    #: optional q (SX) -> (dim, k) positions of the base and the joints, from a builder that
    #: knows the linkage (the URDF reader); :attr:`link_points` adds the tool
    joint_positions: ClassVar[Callable[[ca.SX], ca.SX] | None] = None

    def __post_init__(self):
        q, dq = self.q, self.dq
        self.nq = int(q.shape[0])
        if self.B is None:
            self.B = np.eye(self.nq)
        self.B = np.asarray(self.B, dtype=float).reshape(self.nq, -1)
        self.nu = int(self.B.shape[1])
        if self.joint_names is None:
            self.joint_names = [f"q{i + 1}" for i in range(self.nq)]
        if len(self.joint_names) != self.nq:
            raise ConfigError(f"{len(self.joint_names)} joint names for nq = {self.nq}")
        if self.joint_types is None:
            self.joint_types = ["revolute"] * self.nq
        if self.limits is None:
            self.limits = Limits.unlimited(self.nq, self.nu)
        if self.damping_expr is None:
            self.damping_expr = ca.SX.zeros(self.nq, 1)
        if self.friction_expr is None:
            self.friction_expr = ca.SX.zeros(self.nq, 1)
        if self.coulomb is not None:
            self.coulomb = np.asarray(self.coulomb, float).reshape(self.nq)
        if self.C_expr is None:
            self.C_expr = christoffel_C(self.M_expr, q, dq)
        self.tip_dim = 0 if self.tip_expr is None else int(self.tip_expr.shape[0])

        M, C, g, D = self.M_expr, self.C_expr, self.g_expr, self.damping_expr
        ddq = self.ddq_sym if self.ddq_sym is not None else ca.SX.sym("ddq", self.nq)
        u = ca.SX.sym("u", self.nu)
        self.M = ca.Function("M", [q], [M], ["q"], ["M"])
        self.C = ca.Function("C", [q, dq], [C], ["q", "dq"], ["C"])
        self.g = ca.Function("g", [q], [g], ["q"], ["g"])
        self.damping = ca.Function("damping", [dq], [D], ["dq"], ["dFddq"])
        Ff = self.friction_expr
        self.friction = ca.Function("friction", [dq], [Ff], ["dq"], ["f_fric"])
        bias = ca.mtimes(C, dq) + g + D + Ff
        self.bias = ca.Function("bias", [q, dq], [bias], ["q", "dq"], ["h"])
        tau_id = self.id_expr if self.id_expr is not None else ca.mtimes(M, ddq) + bias
        self.inverse_dynamics = ca.Function("inverse_dynamics", [q, dq, ddq], [tau_id],
                                            ["q", "dq", "ddq"], ["tau"])
        rhs_u = ca.mtimes(ca.DM(self.B), u) - bias
        self.forward_dynamics = ca.Function("forward_dynamics", [q, dq, u],
                                            [ca.solve(M, rhs_u)], ["q", "dq", "u"], ["ddq"])
        if self.tip_expr is not None:
            tip = self.tip_expr
            Jt = ca.jacobian(tip, q)
            f = ca.SX.sym("f_env", self.tip_dim)
            self.fk = ca.Function("fk", [q], [tip], ["q"], ["p"])
            self.J = ca.Function("J", [q], [Jt], ["q"], ["J"])
            self.inverse_dynamics_ext = ca.Function(
                "inverse_dynamics_ext", [q, dq, ddq, f], [tau_id - ca.mtimes(Jt.T, f)],
                ["q", "dq", "ddq", "f_env"], ["tau"])
            self.forward_dynamics_ext = ca.Function(
                "forward_dynamics_ext", [q, dq, u, f],
                [ca.solve(M, rhs_u + ca.mtimes(Jt.T, f))], ["q", "dq", "u", "f_env"], ["ddq"])
        else:
            self.fk = self.J = self.inverse_dynamics_ext = self.forward_dynamics_ext = None
        if self.T_expr is not None and self.V_expr is not None:
            self.energy = ca.Function("energy", [q, dq], [self.T_expr, self.V_expr],
                                      ["q", "dq"], ["T", "V"])
        else:
            self.energy = None

    # -- conveniences -----------------------------------------------------------------
    @cached_property
    def link_points(self) -> ca.Function | None:
        """CasADi Function q -> (dim, n_points): base, joints and tool (None if unknown).
        Built on first read; a drawing may also assign its own."""
        try:
            return points_function(self)
        except Exception:  # noqa: BLE001 - a drawing aid; the model works without it
            return None

    @cached_property
    def viscous_matrix(self) -> np.ndarray | None:
        """D (nq, nq) when ∂F/∂q̇'s viscous part is D q̇ with a constant D (else None; None
        too without damping)."""
        Dx = self.damping_expr
        if Dx.is_zero() or ca.depends_on(Dx, self.q):
            return None
        J = ca.jacobian(Dx, self.dq)
        if ca.depends_on(J, self.dq):
            return None
        D = np.asarray(ca.evalf(J), float)
        return D if np.any(D != 0) else None

    @property
    def has_friction(self) -> bool:
        """Whether the model has joint Coulomb friction (``coulomb`` not all zero)."""
        return self.coulomb is not None and bool(np.any(self.coulomb != 0))

    @property
    def nx(self) -> int:
        return 2 * self.nq

    @property
    def has_tip(self) -> bool:
        return self.tip_expr is not None

    @property
    def actuated(self) -> np.ndarray:
        """Indices of the joints an actuator drives directly (B is a selection matrix)."""
        return np.flatnonzero(np.abs(self.B).sum(axis=1) > 0)

    def require_tip(self, what: str) -> None:
        if self.tip_expr is None:
            raise ConfigError(f"{what} needs an end-effector: model '{self.name}' has no tip "
                              "(set model.tip, or model.lagrangian.tip)")

    def without_friction(self) -> "Model":
        """The same model without its Coulomb friction term (Functions rebuilt)."""
        if not self.has_friction:
            return self
        idx = None if self.id_expr is None else self.id_expr - self.friction_expr
        new = replace(self, friction_expr=None, coulomb=None, friction_eps=None, id_expr=idx)
        if self.joint_positions is not None:
            new.joint_positions = self.joint_positions
        return new

    @property
    def coordinate_types(self) -> list[str]:
        """revolute / prismatic / continuous per coordinate for a URDF, chain or builtin
        model; "generalized" for an energy-defined one (its energies say what q is)."""
        src = self.source or {}
        if any(k in src for k in ("urdf", "chain", "builtin")):
            return list(self.joint_types)
        return ["generalized"] * self.nq

    @property
    def coordinate_units(self) -> list[str]:
        """The unit of each coordinate: m (prismatic), rad (revolute, continuous), "-"."""
        return ["m" if t == "prismatic" else "rad" if t in ("revolute", "continuous") else "-"
                for t in self.coordinate_types]

    def friction_reserve(self) -> "Model":
        """The model the planner and the retimer optimise on when the joints have Coulomb
        friction: no friction term, and each actuator's torque limit lowered by its joint's
        f_c, so that |τ + f_c sign(q̇)| ≤ τ_max holds for any plan that keeps |τ| ≤ τ_max − f_c.

        Why a reserve and not the smooth f_c tanh(q̇/ε) in the NLP: rest-to-rest plans cross
        q̇ = 0 on every joint, where tanh(q̇/ε) turns in ε; Ipopt needed 299 iterations on the
        xArm7 and 940 on the TALOS arm with it (ε = 0.01; 139-509 with ε = 0.05-0.2) against
        19 and 47 without it. The tracking controller and the simulated plant keep the
        friction (the plant in its exact sign form). Underactuated models keep the smooth
        term (a reserve needs an actuator on the joint)."""
        if not self.has_friction:
            return self
        B = np.asarray(self.B, float)
        if B.shape != (self.nq, self.nq) or not np.allclose(B, np.eye(self.nq)):
            return self
        fc = np.asarray(self.coulomb, float)
        lim = self.limits
        left = np.asarray(lim.tau_max, float) - fc
        bad = np.flatnonzero(left <= 0)
        if bad.size:
            i = int(bad[0])
            raise ConfigError(f"joint '{self.joint_names[i]}': its Coulomb friction "
                              f"f_c = {fc[i]:g} leaves nothing of its torque limit "
                              f"{lim.tau_max[i]:g}: no motion can move it (set "
                              f"model.friction: false, raise limits.tau.max, or lock the "
                              f"joint: model.lock: {{{self.joint_names[i]}: <position>}})",
                              "model.friction")
        return self.without_friction().with_limits(replace(lim, tau_max=left))

    def with_limits(self, limits: Limits) -> "Model":
        """The same model with other limits (Functions are shared, not rebuilt)."""
        new = object.__new__(Model)
        new.__dict__.update(self.__dict__)
        new.limits = limits
        return new

    def with_payload(self, mass: float, com=None) -> "Model":
        """This model plus a point mass at the tool (``com`` in the tool frame, m).

        M' = M + m Jpᵀ Jp,  g' = g − m Jpᵀ g_vec, C' from the Christoffel symbols of M',
        where p(q) = fk(q) + R_tool(q) com is the payload's position.
        """
        self.require_tip("model_error.payload")
        if self.gravity is None:
            raise ConfigError(f"model '{self.name}' has no gravity vector for a payload")
        p = self.tip_expr
        if com is not None and np.any(np.asarray(com, float) != 0):
            com = np.asarray(com, float).reshape(-1)
            if self.tip_R_expr is None or com.size != self.tip_dim:
                raise ConfigError(f"payload com needs {self.tip_dim} entries and a tool frame",
                                  "track.model_error.payload.com")
            p = p + ca.mtimes(self.tip_R_expr, ca.DM(com))
        Jp = ca.jacobian(p, self.q)
        M2 = self.M_expr + mass * ca.mtimes(Jp.T, Jp)
        g2 = self.g_expr - mass * ca.mtimes(Jp.T, ca.DM(self.gravity))
        T2 = V2 = None
        if self.T_expr is not None and self.V_expr is not None:
            v = ca.mtimes(Jp, self.dq)
            T2 = self.T_expr + 0.5 * mass * ca.dot(v, v)
            V2 = self.V_expr - mass * ca.dot(ca.DM(self.gravity), p)
        loaded = Model(name=self.name + "+payload", q=self.q, dq=self.dq, M_expr=M2, g_expr=g2,
                     damping_expr=self.damping_expr, B=self.B, tip_expr=self.tip_expr,
                     joint_names=self.joint_names, limits=self.limits, T_expr=T2, V_expr=V2,
                     gravity=self.gravity, tip_R_expr=self.tip_R_expr, params=self.params,
                     joint_types=self.joint_types, source=self.source,
                     friction_expr=self.friction_expr, coulomb=self.coulomb,
                     friction_eps=self.friction_eps)
        if self.joint_positions is not None:
            loaded.joint_positions = self.joint_positions
        return loaded

    def describe(self) -> str:
        return (f"Model '{self.name}': nq={self.nq}, nu={self.nu}, "
                f"joints={self.joint_names}, tip_dim={self.tip_dim}")

    def __repr__(self) -> str:
        return f"<{self.describe()}>"


class _LazyText:
    """A data descriptor for ``Model.latex``: the value may be given as a zero-argument
    callable, which is called once, on first read: deriving the printed equations with sympy
    costs more than building the model, and most models are never printed.

    Not a ``cached_property``: ``latex`` is also a dataclass field (a constructor argument,
    set by builders), and the value kept is either what was given or what its callable gave."""

    _key = "_latex_value"

    def __get__(self, obj, objtype=None):
        if obj is None:
            return None
        v = obj.__dict__.get(self._key)
        if callable(v):
            v = v()
            obj.__dict__[self._key] = v
        return v

    def __set__(self, obj, value):
        obj.__dict__[self._key] = value


# installed after @dataclass has read the field's default (None) for __init__
Model.latex = _LazyText()
