"""Serial (and tree) kinematic chains with spatial rigid-body algorithms in CasADi SX.

pinocchio's PyPI wheel has no CasADi bindings, so the symbolic dynamics are built here,
following Featherstone, *Rigid Body Dynamics Algorithms* (2008), in body-local frames: RNEA
(inverse dynamics, gravity), CRBA (the joint-space inertia), frame poses, and
:func:`chain_model`, a :class:`~.model.Model` from a chain. The chain itself (joints, bodies,
frames) is in :mod:`.bodies`; the conventions and the SX building blocks in :mod:`.spatial`.
"""
from __future__ import annotations

from typing import Sequence

import casadi as ca
import numpy as np

from ..errors import ConfigError
from .bodies import JOINT_TYPES, Chain, Inertia, Joint, _clean, _rpy
from .model import Limits, Model
from .spatial import (_apply_inertia, _body_inertias, _cross, _dm, _is_zero, _S_dot, _S_times,
                      _stages, _subspace, _sxv)

#: ε (rad/s, or m/s for a prismatic joint) of the smooth Coulomb friction f_c tanh(q̇ / ε):
#: at |q̇| = 3ε it is within 0.5 % of f_c sign(q̇); the slope at rest, f_c / ε, stays small
#: enough for the planner's Newton steps through q̇ = 0 (a rest-to-rest plan crosses it)
FRICTION_EPS = 0.01

__all__ = ["FRICTION_EPS", "JOINT_TYPES", "Chain", "Inertia", "Joint", "chain_model", "crba", "frame_pose",
           "generalized_gravity", "joint_positions", "n_link_planar", "rnea", "_rpy"]


def _rnea(chain: Chain, stages, dq, ddq, gravity) -> ca.SX:
    n = chain.n
    zero = ca.SX.zeros(3, 1)
    use_dq = not _is_zero(dq)
    use_ddq = not _is_zero(ddq)
    w = [None] * n       # (3,) angular velocity of body i in frame i
    v = [None] * n       # (3,) linear velocity of frame i's origin, frame i
    aw = [None] * n      # (3,) angular acceleration (spatial), frame i
    al = [None] * n      # (3,) linear spatial acceleration, frame i (includes −gravity)
    nf = [None] * n      # (3,) moment about origin i of the force on body i from λ(i)
    ff = [None] * n      # (3,) force
    inert = _body_inertias(chain)
    a0 = -_sxv(gravity)  # base acceleration (0, −g): gravity as a fictitious acceleration
    for i, jt in enumerate(chain.joints):
        lam = chain.parents[i]
        S = _subspace(jt)
        st0, stj = stages[i]
        # v_i = iXλ v_λ + S q̇_i
        if lam < 0:
            wp, vp, awp, alp = zero, zero, zero, a0
        else:
            wp, vp, awp, alp = w[lam], v[lam], aw[lam], al[lam]
        if use_dq:
            wi, vi = stj.motion_in(*st0.motion_in(wp, vp))
            sw, sv = _S_times(S, dq[i])
            vJw, vJv = sw, sv
            # c_i = v_i × S q̇_i = (ω × S_ω q̇, ω × S_v q̇ + v × S_ω q̇)  (with v_i before S q̇)
            cw = _cross(wi, vJw)
            cv = _cross(wi, vJv) + _cross(vi, vJw)
            wi, vi = wi + vJw, vi + vJv
        else:
            wi = vi = zero
        awi, ali = stj.motion_in(*st0.motion_in(awp, alp))
        if use_ddq:
            sw, sv = _S_times(S, ddq[i])
            awi, ali = awi + sw, ali + sv
        if use_dq:
            awi, ali = awi + cw, ali + cv
        w[i], v[i], aw[i], al[i] = wi, vi, awi, ali
        # f_i = I_i a_i + v_i ×* I_i v_i
        ni, fi = _apply_inertia(inert[i], awi, ali)
        if use_dq:
            Lw, Lv = _apply_inertia(inert[i], wi, vi)
            ni = ni + _cross(wi, Lw) + _cross(vi, Lv)
            fi = fi + _cross(wi, Lv)
        nf[i], ff[i] = ni, fi
    tau = [None] * n
    for i in range(n - 1, -1, -1):
        jt = chain.joints[i]
        tau[i] = _S_dot(_subspace(jt), nf[i], ff[i])
        lam = chain.parents[i]
        if lam >= 0:
            st0, stj = stages[i]
            ni, fi = st0.force_out(*stj.force_out(nf[i], ff[i]))
            nf[lam], ff[lam] = nf[lam] + ni, ff[lam] + fi
    return ca.vertcat(*tau) if n else ca.SX(0, 1)


def _composites(chain: Chain, stages):
    """Composite inertias I^c_i (m, h, Ī) of each subtree, in body i's frame."""
    Ic = _body_inertias(chain)
    for i in range(chain.n - 1, -1, -1):
        lam = chain.parents[i]
        if lam >= 0:
            st0, stj = stages[i]
            m, h, Ib = st0.inertia_out(*stj.inertia_out(*Ic[i]))
            ml, hl, Il = Ic[lam]
            Ic[lam] = (ml + m, hl + h, Il + Ib)
    return Ic


def _crba(chain: Chain, stages, Ic=None) -> ca.SX:
    n = chain.n
    Ic = _composites(chain, stages) if Ic is None else Ic
    M = ca.SX(n, n)
    for i, jt in enumerate(chain.joints):
        S = _subspace(jt)
        # F = I^c_i S_i, a force in frame i;  M_ii = S_iᵀ F
        Fn, Ff = _apply_inertia(Ic[i], *_S_times(S, 1.0))
        M[i, i] = _S_dot(S, Fn, Ff)
        j = i
        while chain.parents[j] >= 0:
            st0, stj = stages[j]
            Fn, Ff = st0.force_out(*stj.force_out(Fn, Ff))   # F ← λ(j)X*_j F
            j = chain.parents[j]
            Mij = _S_dot(_subspace(chain.joints[j]), Fn, Ff)
            M[i, j] = Mij
            M[j, i] = Mij
    return M


def _tip_pose(chain: Chain, stages, body: int, R_off, p_off):
    """Tool position (3,) and rotation (3, 3) in the base frame by a backward sweep.

    p = λ(b)M_b (… (R_off, p_off)): x ← R0 (Rj x + pj) + p0 up to the base.
    """
    p = _sxv(p_off)
    R = ca.SX(_dm(_clean(R_off)))
    b = body
    while b >= 0:
        st0, stj = stages[b]
        p = st0.point_out(stj.point_out(p))
        R = st0.rot_out(stj.rot_out(R))
        b = chain.parents[b]
    return p, R


def _total_first_moment(chain: Chain, stages, Ic):
    """Σ m_i p_com,i over the moving bodies (base frame), from the root subtrees' composites.

    (3,).  Mass merged into the base is left out (its potential energy is constant).
    """
    h = ca.SX.zeros(3, 1)
    for i in range(chain.n):
        if chain.parents[i] < 0:
            st0, stj = stages[i]
            _, hi, _ = st0.inertia_out(*stj.inertia_out(Ic[i][0], Ic[i][1], ca.SX.zeros(3, 3)))
            h = h + hi
    return h


# -- public functional API ---------------------------------------------------------------
def rnea(chain: Chain, q, dq, ddq, gravity=(0.0, 0.0, -9.81)) -> ca.SX:
    """Inverse dynamics τ = M(q) q̈ + C(q, q̇) q̇ + g(q) by the recursive Newton–Euler method.

    Forward:  v_i = iXλ v_λ + S_i q̇_i,
              a_i = iXλ a_λ + S_i q̈_i + v_i × S_i q̇_i,     a_0 = (0, −g_vec),
              f_i = I_i a_i + v_i ×* I_i v_i.
    Backward: τ_i = S_iᵀ f_i,   f_λ(i) += λX*_i f_i.
    ``q``, ``dq``, ``ddq``: (n,) SX (``dq``/``ddq`` may be 0).  Returns (n, 1) SX.
    """
    q = ca.SX(q)
    return _rnea(chain, _stages(chain, q), dq, ddq, np.asarray(gravity, float))


def crba(chain: Chain, q) -> ca.SX:
    """Joint-space inertia M(q) (n, n) by the composite-rigid-body algorithm.

    I^c_i = I_i + Σ_{j: λ(j)=i} iX*_j I^c_j jX_i;   F = I^c_i S_i,  M_ii = S_iᵀ F,
    then M_ij = M_ji = S_jᵀ (jX*_… F) for every ancestor j of i.
    """
    q = ca.SX(q)
    return _crba(chain, _stages(chain, q))


def generalized_gravity(chain: Chain, q, gravity=(0.0, 0.0, -9.81)) -> ca.SX:
    """g(q) = rnea(q, 0, 0).  (n, 1)"""
    return rnea(chain, q, 0, 0, gravity)


def frame_pose(chain: Chain, q, tip, offset=None) -> tuple[ca.SX, ca.SX]:
    """Position (3, 1) and rotation (3, 3) of a tool frame in the base frame.

    ``tip``: a frame name of the chain, or a body index (-1 = base).  ``offset``: an extra
    fixed placement in that frame, ``(R, p)`` or just ``p`` (3,).
    """
    body, R_off, p_off = _resolve_tip(chain, tip, offset)
    q = ca.SX(q)
    return _tip_pose(chain, _stages(chain, q), body, R_off, p_off)


def joint_positions(chain: Chain, q) -> ca.SX:
    """The base origin and each body's origin in the base frame, (3, n + 1)."""
    q = ca.SX(q)
    return ca.horzcat(ca.SX.zeros(3, 1), *[frame_pose(chain, q, b)[0] for b in range(chain.n)])


def _resolve_tip(chain: Chain, tip, offset):
    if isinstance(tip, str):
        body, R_off, p_off = chain.frame(tip)
    else:
        body, R_off, p_off = int(tip), np.eye(3), np.zeros(3)
        if body < -1 or body >= chain.n:
            raise ConfigError(f"tip body index {body} out of range [-1, {chain.n})")
    if offset is not None:
        if isinstance(offset, tuple) and len(offset) == 2:
            Ro, po = np.asarray(offset[0], float), np.asarray(offset[1], float).reshape(3)
        else:
            Ro, po = np.eye(3), np.asarray(offset, float).reshape(3)
        R_off, p_off = R_off @ Ro, R_off @ po + p_off
    return body, np.asarray(R_off, float), np.asarray(p_off, float)


def chain_model(chain: Chain, name: str, joint_names: Sequence[str] | None = None,
                limits: Limits | None = None, tip=None, tip_offset=None,
                gravity=(0.0, 0.0, -9.81), damping=None, tip_axes: Sequence[int] | None = None,
                params: dict | None = None, source: dict | None = None,
                cse: bool = True, friction=None, friction_eps: float = FRICTION_EPS) -> Model:
    """Build a :class:`Model` from a chain.

    M from CRBA; g = rnea(q, 0, 0); C from the Christoffel symbols of M (in Model);
    inverse dynamics (O(n)) = rnea(q, q̇, q̈) + ∂F/∂q̇ with ``ddq_sym``,
    ∂F/∂q̇ = d ⊙ q̇ + f_c ⊙ tanh(q̇ / ε) (viscous damping and smooth Coulomb friction);
    tip = position of the tool frame (``tip`` frame name or body index, plus ``tip_offset``),
    tip_R its rotation; T = ½ q̇ᵀ M q̇; V = −g_vecᵀ Σ m_i p_com,i (moving bodies).

    ``gravity`` (3,) in the base frame.  ``damping``: viscous coefficients d (scalar or (n,)),
    the Rayleigh dissipation F = ½ Σ dᵢ q̇ᵢ², ∂F/∂q̇ = d ⊙ q̇ (None: the joints' own
    ``Joint.damping``).  ``friction``: Coulomb forces f_c (scalar or (n,); None: the joints'
    ``Joint.friction``) as f_c ⊙ tanh(q̇ / ``friction_eps``) (see :data:`FRICTION_EPS`; the
    model keeps f_c and ε, ``Model.coulomb`` / ``friction_eps``, for the exact sign form).
    Zero coefficients add no term.  ``tip_axes``: keep only these base axes in the tool coordinates
    (e.g. (0, 1) for a planar arm: tip (2,), tip_R (2, 2), Model.gravity (2,)).
    ``cse``: run CasADi's common-subexpression elimination on the expressions.
    """
    n = chain.n
    if n == 0:
        raise ConfigError(f"model '{name}' has no moving joints")
    gravity = np.asarray(gravity, float).reshape(3)
    q = ca.SX.sym("q", n)
    dq = ca.SX.sym("dq", n)
    ddq = ca.SX.sym("ddq", n)
    st = _stages(chain, q)
    Ic = _composites(chain, st)
    M = _crba(chain, st, Ic)
    g = _rnea(chain, st, 0, 0, gravity)
    tau = _rnea(chain, st, dq, ddq, gravity)
    D = Ff = fc = None
    b = chain.damping if damping is None else np.broadcast_to(np.asarray(damping, float), (n,))
    if np.any(b != 0):
        D = ca.DM(b) * dq
        tau = tau + D
    fc_all = (chain.friction if friction is None
              else np.broadcast_to(np.asarray(friction, float), (n,)).copy())
    if np.any(fc_all != 0):
        friction_eps = float(friction_eps)
        if not (np.isfinite(friction_eps) and friction_eps > 0):
            raise ConfigError(f"friction_eps must be > 0, got {friction_eps}")
        fc = fc_all
        Ff = ca.DM(fc) * ca.tanh(dq / friction_eps)
        tau = tau + Ff
    tip_p = tip_R = None
    if tip is not None:
        body, R_off, p_off = _resolve_tip(chain, tip, tip_offset)
        tip_p, tip_R = _tip_pose(chain, st, body, R_off, p_off)
    h = _total_first_moment(chain, st, Ic)
    V = -ca.dot(ca.DM(gravity), h)
    T = 0.5 * ca.dot(dq, ca.mtimes(M, dq))
    grav_out = gravity
    if tip_axes is not None:
        ax = [int(a) for a in tip_axes]
        if tip_p is not None:
            tip_p, tip_R = tip_p[ax], tip_R[ax, ax]
        grav_out = gravity[ax]
    if cse:
        M, g, tau = ca.cse(M), ca.cse(g), ca.cse(tau)
        if tip_p is not None:
            tip_p, tip_R = ca.cse(tip_p), ca.cse(tip_R)
    names = list(joint_names) if joint_names is not None else chain.joint_names
    return Model(name=name, q=q, dq=dq, M_expr=M, g_expr=g, damping_expr=D, C_expr=None,
                 tip_expr=tip_p, joint_names=names,
                 limits=limits if limits is not None else chain.limits(),
                 T_expr=T, V_expr=V, id_expr=tau, ddq_sym=ddq, gravity=grav_out,
                 tip_R_expr=tip_R, params=dict(params or {}), joint_types=chain.joint_types,
                 source=dict(source or {"chain": name}), friction_expr=Ff, coulomb=fc,
                 friction_eps=friction_eps if fc is not None else None)


def n_link_planar(n: int, masses, lengths, lcs=None, inertias=None, g: float = 9.81,
                  damping=None, name: str | None = None) -> Model:
    """A planar n-link arm in the x–y plane, revolute joints about z, gravity along −y.

    θ_i is link i's angle relative to link i−1 (θ_1 from the +x axis); link i has length l_i,
    mass m_i, centre of mass at lc_i along it (default l_i/2) and inertia I_i about its
    centre of mass and the z axis (default the rod's m_i l_i²/12).  Tip = end of the last
    link, (x, y) = Σ_i l_i (cos Σ_{k≤i} θ_k, sin Σ_{k≤i} θ_k); tip_R the 2×2 rotation of the
    last link; Model.gravity = (0, −g).  Joint names theta1..thetan.
    """
    n = int(n)
    if n < 1:
        raise ConfigError(f"n_link_planar needs n >= 1, got {n}")

    def vec(x, what):
        a = np.broadcast_to(np.asarray(x, float), (n,)).copy() if np.ndim(x) == 0 else \
            np.asarray(x, float).reshape(-1)
        if a.size != n:
            raise ConfigError(f"n_link_planar: {what} has {a.size} entries for n = {n}")
        return a

    m = vec(masses, "masses")
    ls = vec(lengths, "lengths")
    lc = ls / 2 if lcs is None else vec(lcs, "lcs")
    Iz = m * ls ** 2 / 12 if inertias is None else vec(inertias, "inertias")
    joints = []
    for i in range(n):
        inert = Inertia(m[i], [lc[i], 0.0, 0.0], np.diag([0.0, Iz[i], Iz[i]]))
        joints.append(Joint(f"theta{i + 1}", "revolute", [0, 0, 1], np.eye(3),
                            [0.0 if i == 0 else ls[i - 1], 0.0, 0.0], inert,
                            child=f"link{i + 1}"))
    chain = Chain(joints)
    params = {"n": n, "masses": m.tolist(), "lengths": ls.tolist(), "lcs": lc.tolist(),
              "inertias": Iz.tolist(), "g": float(g)}
    if damping is not None:
        params["damping"] = np.broadcast_to(np.asarray(damping, float), (n,)).tolist()
    return chain_model(chain, name or f"planar_{n}link", tip=n - 1,
                       tip_offset=[ls[-1], 0.0, 0.0], gravity=[0.0, -float(g), 0.0],
                       damping=damping, tip_axes=(0, 1), params=params,
                       source={"builtin": "n_link_planar", "n": n})
