"""Chain algorithms (RNEA, CRBA, FK in CasADi SX) and the URDF reader, against pinocchio."""
from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from workbench.errors import ConfigError
from workbench.models.chain import (FRICTION_EPS, Chain, Inertia, Joint, _rpy, chain_model, crba,
                                    frame_pose, generalized_gravity, n_link_planar, rnea)
from workbench.models.urdf import load_urdf

ROOT = Path(__file__).resolve().parents[2]
ARM3 = ROOT / "problems" / "robots" / "arm3.urdf"
PANDA = ROOT / "robots" / "panda.urdf"
UR5 = ROOT / "robots" / "ur5_robot.urdf"
PANDA_LOCK = {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}
TOL = 1e-9

ROBOTS = {
    "arm3": (ARM3, "tool0", None),
    "panda": (PANDA, "panda_hand_tcp", PANDA_LOCK),
    "ur5": (UR5, "tool0", None),
}


def _pin(path, lock=None):
    pm = pin.buildModelFromUrdf(str(path))
    if lock:
        q0 = pin.neutral(pm)
        pm = pin.buildReducedModel(pm, [pm.getJointId(k) for k in lock], q0)
    return pm


@pytest.fixture(scope="module", params=list(ROBOTS))
def robot(request):
    path, tip, lock = ROBOTS[request.param]
    model = load_urdf(path, tip, lock=lock)
    pm = _pin(path, lock)
    return request.param, model, pm, pm.createData(), tip


def _states(n, k=4, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(k):
        yield rng.uniform(-2, 2, n), rng.normal(size=n) * 2, rng.normal(size=n) * 3


def _a(x):
    return np.array(ca.DM(x), dtype=float).squeeze()


# -- against pinocchio ---------------------------------------------------------------------
def test_urdf_matches_pinocchio(robot):
    name, m, pm, pd, tip = robot
    assert m.nq == pm.nq
    assert m.joint_names == [pm.names[i] for i in range(1, pm.njoints)]
    fid = pm.getFrameId(tip)
    for q, dq, ddq in _states(m.nq):
        # pinocchio's rnea leaves out the URDF's <dynamics>: ∂F/∂q̇ added by hand
        dFddq = pm.damping * dq + pm.friction * np.tanh(dq / FRICTION_EPS)
        np.testing.assert_allclose(_a(m.inverse_dynamics(q, dq, ddq)),
                                   pin.rnea(pm, pd, q, dq, ddq) + dFddq, atol=TOL, rtol=0)
        np.testing.assert_allclose(_a(m.M(q)), pin.crba(pm, pd, q), atol=TOL, rtol=0)
        np.testing.assert_allclose(_a(m.g(q)), pin.computeGeneralizedGravity(pm, pd, q),
                                   atol=TOL, rtol=0)
        np.testing.assert_allclose(_a(m.bias(q, dq)),
                                   pin.nonLinearEffects(pm, pd, q, dq) + dFddq, atol=TOL, rtol=0)
        pin.framesForwardKinematics(pm, pd, q)
        np.testing.assert_allclose(_a(m.fk(q)), pd.oMf[fid].translation, atol=TOL, rtol=0)
        R = ca.Function("R", [m.q], [m.tip_R_expr])(q)
        np.testing.assert_allclose(_a(R), pd.oMf[fid].rotation, atol=TOL, rtol=0)
        J = pin.computeFrameJacobian(pm, pd, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(_a(m.J(q)), J[:3], atol=TOL, rtol=0)


def test_structure_M_spd_skew_and_christoffel(robot):
    name, m, pm, pd, tip = robot
    n = m.nq
    Mdot_expr = ca.reshape(ca.mtimes(ca.jacobian(ca.vec(m.M_expr), m.q), m.dq), n, n)
    Mdot = ca.Function("Mdot", [m.q, m.dq], [Mdot_expr])
    for q, dq, ddq in _states(n, seed=1):
        M = _a(m.M(q))
        np.testing.assert_allclose(M, M.T, atol=1e-12)
        assert np.linalg.eigvalsh(M).min() > 0
        N = _a(Mdot(q, dq)) - 2 * _a(m.C(q, dq))
        np.testing.assert_allclose(N, -N.T, atol=1e-9)
        # the Christoffel C agrees with RNEA
        lhs = M @ ddq + _a(m.C(q, dq)) @ dq + _a(m.g(q)) + _a(m.damping(dq)) + _a(m.friction(dq))
        np.testing.assert_allclose(_a(m.inverse_dynamics(q, dq, ddq)), lhs, atol=1e-9)
        # forward dynamics inverts inverse dynamics
        tau = _a(m.inverse_dynamics(q, dq, ddq))
        np.testing.assert_allclose(_a(m.forward_dynamics(q, dq, tau)), ddq, atol=1e-7)


def test_energies(robot):
    name, m, pm, pd, tip = robot
    dV = ca.Function("dV", [m.q], [ca.gradient(m.V_expr, m.q)])
    for q, dq, _ in _states(m.nq, k=2, seed=2):
        np.testing.assert_allclose(_a(dV(q)), _a(m.g(q)), atol=1e-9)        # ∂V/∂q = g
        T, V = m.energy(q, dq)
        np.testing.assert_allclose(float(T), 0.5 * dq @ _a(m.M(q)) @ dq, atol=1e-9)
        pin.centerOfMass(pm, pd, q)
        # V = −m gᵀ c of the moving bodies (pinocchio's com excludes the fixed base too)
        V_pin = -pd.mass[0] * np.dot([0, 0, -9.81], pd.com[0])
        np.testing.assert_allclose(float(V), V_pin, atol=1e-9)


def test_urdf_limits_and_source():
    m = load_urdf(ARM3, "tool0")
    lim = m.limits
    np.testing.assert_allclose(lim.q_lower, [-3.0, -2.0, -2.6])
    np.testing.assert_allclose(lim.q_upper, [3.0, 2.0, 2.6])
    np.testing.assert_allclose(lim.dq_max, [3.0, 2.5, 3.5])
    np.testing.assert_allclose(lim.tau_max, [60, 80, 40])
    assert np.all(np.isinf(lim.ddq_max)) and np.all(np.isinf(lim.dddq_max))
    assert m.source == {"urdf": str(ARM3), "tip": "tool0"}
    assert m.joint_types == ["revolute"] * 3
    np.testing.assert_allclose(m.gravity, [0, 0, -9.81])
    p = load_urdf(PANDA, "panda_hand_tcp", lock=PANDA_LOCK)
    assert p.joint_names == [f"panda_joint{i}" for i in range(1, 8)]
    np.testing.assert_allclose(p.limits.tau_max, [87, 87, 87, 87, 12, 12, 12])
    np.testing.assert_allclose(p.limits.q_upper[3], -0.0698)


def test_mass_scale():
    m = load_urdf(ARM3, "tool0")
    m2 = load_urdf(ARM3, "tool0", mass_scale=1.3)
    for q, dq, ddq in _states(3, k=2):
        np.testing.assert_allclose(_a(m2.M(q)), 1.3 * _a(m.M(q)), atol=1e-12)
        np.testing.assert_allclose(_a(m2.inverse_dynamics(q, dq, ddq)),
                                   1.3 * _a(m.inverse_dynamics(q, dq, ddq)), atol=1e-10)
        np.testing.assert_allclose(_a(m2.fk(q)), _a(m.fk(q)), atol=1e-14)


def test_base_link_fixed_to_root():
    m = load_urdf(UR5, "tool0", base="base")     # 'base' is base_link rotated by π about z
    m0 = load_urdf(UR5, "tool0")
    pm = _pin(UR5)
    pd = pm.createData()
    oMb = pm.frames[pm.getFrameId("base")].placement
    for q, dq, ddq in _states(6, k=2):
        pin.framesForwardKinematics(pm, pd, q)
        bMt = oMb.inverse() * pd.oMf[pm.getFrameId("tool0")]
        np.testing.assert_allclose(_a(m.fk(q)), bMt.translation, atol=TOL)
        np.testing.assert_allclose(_a(m.M(q)), _a(m0.M(q)), atol=TOL)
        # gravity along the base z axis: same torques
        np.testing.assert_allclose(_a(m.inverse_dynamics(q, dq, ddq)),
                                   _a(m0.inverse_dynamics(q, dq, ddq)), atol=TOL)
    with pytest.raises(ConfigError, match="forearm_link"):
        load_urdf(UR5, "tool0", base="forearm_link")


_ODD = """<?xml version="1.0"?>
<robot name="odd">
  <link name="root"/>
  <joint name="spin" type="continuous">
    <parent link="root"/><child link="l1"/>
    <origin xyz="0.1 0 0.2" rpy="0.3 -0.2 0.1"/><axis xyz="0 0.6 0.8"/>
  </joint>
  <link name="l1"><inertial><origin xyz="0.1 0.02 -0.03" rpy="0.1 0.2 0.3"/><mass value="1.5"/>
    <inertia ixx="0.02" iyy="0.03" izz="0.025" ixy="0.001" ixz="-0.002" iyz="0.0015"/></inertial></link>
  <joint name="mid" type="fixed">
    <parent link="l1"/><child link="lm"/><origin xyz="0.3 0 0" rpy="0 1.0 0"/>
  </joint>
  <link name="lm"><inertial><origin xyz="0.05 0 0"/><mass value="0.7"/>
    <inertia ixx="0.001" iyy="0.002" izz="0.002" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="slide" type="prismatic">
    <parent link="lm"/><child link="l2"/>
    <origin xyz="0 0.1 0.05" rpy="0 0 0.4"/><axis xyz="1 1 0"/>
    <limit lower="-0.2" upper="0.3" effort="50" velocity="0.5"/>
  </joint>
  <link name="l2"><inertial><origin xyz="0.0 0.05 0.02"/><mass value="0.9"/>
    <inertia ixx="0.004" iyy="0.003" izz="0.005" ixy="0.0002" ixz="0" iyz="0"/></inertial></link>
  <joint name="tilt" type="revolute">
    <parent link="l2"/><child link="l3"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1.5" upper="1.5" effort="20" velocity="2"/>
  </joint>
  <link name="l3"><inertial><origin xyz="0.15 0 0"/><mass value="0.5"/>
    <inertia ixx="0.0005" iyy="0.004" izz="0.004" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="endj" type="fixed">
    <parent link="l3"/><child link="end"/><origin xyz="0.3 0 0.01" rpy="0.5 0 0"/>
  </joint>
  <link name="end"/>
</robot>
"""


def test_continuous_unaligned_prismatic(tmp_path):
    path = tmp_path / "odd.urdf"
    path.write_text(_ODD)
    m = load_urdf(path, "end")
    pm = _pin(path)
    pd = pm.createData()
    assert m.joint_types == ["continuous", "prismatic", "revolute"]
    assert pm.nq == 4 and m.nq == 3
    assert np.isinf(m.limits.q_lower[0]) and np.isinf(m.limits.q_upper[0])
    np.testing.assert_allclose(m.limits.q_lower[1:], [-0.2, -1.5])
    np.testing.assert_allclose(m.limits.dq_max[1:], [0.5, 2])
    fid = pm.getFrameId("end")
    for q, dq, ddq in _states(3):
        qp = np.r_[np.cos(q[0]), np.sin(q[0]), q[1:]]     # pinocchio: (cos, sin) for continuous
        np.testing.assert_allclose(_a(m.inverse_dynamics(q, dq, ddq)),
                                   pin.rnea(pm, pd, qp, dq, ddq), atol=TOL)
        np.testing.assert_allclose(_a(m.M(q)), pin.crba(pm, pd, qp), atol=TOL)
        pin.framesForwardKinematics(pm, pd, qp)
        np.testing.assert_allclose(_a(m.fk(q)), pd.oMf[fid].translation, atol=TOL)
        J = pin.computeFrameJacobian(pm, pd, qp, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(_a(m.J(q)), J[:3], atol=TOL)


def test_lock_continuous_and_unknown(tmp_path):
    path = tmp_path / "odd.urdf"
    path.write_text(_ODD)
    m = load_urdf(path, "end", lock={"spin": 0.7})
    assert m.joint_names == ["slide", "tilt"]
    full = load_urdf(path, "end")
    q = np.array([0.1, -0.4])
    np.testing.assert_allclose(_a(m.fk(q)), _a(full.fk(np.r_[0.7, q])), atol=1e-12)
    with pytest.raises(ConfigError, match="nope"):
        load_urdf(path, "end", lock={"nope": 0.0})


# -- the chain API directly (tree with fixed joints) against a hand-built pinocchio model --
def test_chain_tree_with_fixed_joints():
    rng = np.random.default_rng(5)

    def rand_inertia():
        A = rng.normal(size=(3, 3))
        return Inertia(rng.uniform(0.5, 2), rng.normal(size=3) * 0.1, A @ A.T * 0.01 + 0.01 * np.eye(3))

    def rand_R():
        return _rpy(*rng.uniform(-1, 1, 3))

    specs = [  # name, type, axis, parent (index into this list)
        ("a", "revolute", [0, 0, 1], -1),
        ("f", "fixed", [0, 0, 1], 0),
        ("b", "prismatic", [0.3, -0.5, 0.8], 1),
        ("c", "revolute", [1, 0, 0], 2),
        ("d", "revolute", [0.2, 0.9, -0.1], 1),   # a branch off the fixed body
    ]
    joints, pm = [], pin.Model()
    pin_of = {}
    where = {}  # list index -> (pin joint id, SE3 of that frame in the pin joint)
    for k, (nm, tp, ax, par) in enumerate(specs):
        R, p, I = rand_R(), rng.normal(size=3) * 0.2, rand_inertia()
        joints.append(Joint(nm, tp, ax, R, p, I, parent=par, child=nm + "_link"))
        pj, Xp = (0, pin.SE3.Identity()) if par < 0 else where[par]
        X = Xp * pin.SE3(R, p)
        pI = pin.Inertia(I.mass, I.com, I.inertia)
        if tp == "fixed":
            pm.appendBodyToJoint(pj, pI, X)
            where[k] = (pj, X)
        else:
            a = np.asarray(ax, float) / np.linalg.norm(ax)
            jm = pin.JointModelRevoluteUnaligned(a) if tp == "revolute" else \
                pin.JointModelPrismaticUnaligned(a)
            jid = pm.addJoint(pj, jm, X, nm)
            pm.appendBodyToJoint(jid, pI, pin.SE3.Identity())
            where[k] = (jid, pin.SE3.Identity())
            pin_of[nm] = jid
    chain = Chain(joints)
    assert chain.joint_names == ["a", "b", "c", "d"] and chain.parents == [-1, 0, 1, 0]
    pd = pm.createData()
    q_s, dq_s, ddq_s = ca.SX.sym("q", 4), ca.SX.sym("dq", 4), ca.SX.sym("ddq", 4)
    grav = np.array([0.0, 0.0, -9.81])
    f = ca.Function("f", [q_s, dq_s, ddq_s],
                    [rnea(chain, q_s, dq_s, ddq_s, grav), crba(chain, q_s),
                     generalized_gravity(chain, q_s, grav), frame_pose(chain, q_s, "f_link")[0],
                     frame_pose(chain, q_s, "c", offset=[0.1, 0.2, 0.3])[0]])
    pj_f, X_f = where[1]
    for q, dq, ddq in _states(4):
        tau, M, g, pf, pc = (_a(x) for x in f(q, dq, ddq))
        np.testing.assert_allclose(tau, pin.rnea(pm, pd, q, dq, ddq), atol=TOL)
        np.testing.assert_allclose(M, pin.crba(pm, pd, q), atol=TOL)
        np.testing.assert_allclose(g, pin.computeGeneralizedGravity(pm, pd, q), atol=TOL)
        pin.forwardKinematics(pm, pd, q)
        np.testing.assert_allclose(pf, (pd.oMi[pj_f] * X_f).translation, atol=TOL)
        np.testing.assert_allclose(pc, pd.oMi[pin_of["c"]].act(np.array([0.1, 0.2, 0.3])),
                                   atol=TOL)
    model = chain_model(chain, "tree", tip="c_link")
    assert model.nq == 4 and model.tip_dim == 3


# -- planar arms ---------------------------------------------------------------------------
def test_two_link_closed_form():
    m1, m2, l1, l2, lc1, lc2, I1, I2, g = 1.3, 0.8, 0.9, 0.7, 0.4, 0.3, 0.05, 0.03, 9.81
    m = n_link_planar(2, [m1, m2], [l1, l2], lcs=[lc1, lc2], inertias=[I1, I2], g=g)
    a = I1 + m1 * lc1 ** 2 + I2 + m2 * (l1 ** 2 + lc2 ** 2)
    b = m2 * l1 * lc2
    d = I2 + m2 * lc2 ** 2
    assert m.joint_names == ["theta1", "theta2"] and m.tip_dim == 2
    np.testing.assert_allclose(m.gravity, [0, -g])
    for q, dq, ddq in _states(2):
        c2 = np.cos(q[1])
        M = np.array([[a + 2 * b * c2, d + b * c2], [d + b * c2, d]])
        gg = np.array([(m1 * lc1 + m2 * l1) * g * np.cos(q[0]) + m2 * lc2 * g * np.cos(q.sum()),
                       m2 * lc2 * g * np.cos(q.sum())])
        np.testing.assert_allclose(_a(m.M(q)), M, atol=1e-12)
        np.testing.assert_allclose(_a(m.g(q)), gg, atol=1e-12)
        h = -b * np.sin(q[1])
        cor = np.array([h * (2 * dq[0] * dq[1] + dq[1] ** 2), -h * dq[0] ** 2])
        np.testing.assert_allclose(_a(m.inverse_dynamics(q, dq, ddq)), M @ ddq + cor + gg,
                                   atol=1e-12)
        tip = [l1 * np.cos(q[0]) + l2 * np.cos(q.sum()), l1 * np.sin(q[0]) + l2 * np.sin(q.sum())]
        np.testing.assert_allclose(_a(m.fk(q)), tip, atol=1e-12)
        R = _a(ca.Function("R", [m.q], [m.tip_R_expr])(q))
        np.testing.assert_allclose(R, [[np.cos(q.sum()), -np.sin(q.sum())],
                                       [np.sin(q.sum()), np.cos(q.sum())]], atol=1e-12)


def test_planar_defaults_and_damping():
    m = n_link_planar(3, [1.0, 1.0, 0.5], [1.0, 0.8, 0.5], damping=[0.1, 0.2, 0.3])
    assert m.joint_names == ["theta1", "theta2", "theta3"]
    q, dq, ddq = np.array([0.3, -0.2, 0.5]), np.array([1.0, -2.0, 0.5]), np.array([0.1, 0.2, 0.3])
    tau = _a(m.inverse_dynamics(q, dq, ddq))
    lhs = _a(m.M(q)) @ ddq + _a(m.C(q, dq)) @ dq + _a(m.g(q)) + np.array([0.1, 0.2, 0.3]) * dq
    np.testing.assert_allclose(tau, lhs, atol=1e-12)
    # single link: rod about its end, I = m l² / 3
    one = n_link_planar(1, [2.0], [1.5])
    np.testing.assert_allclose(_a(one.M([0.4])), 2.0 * 1.5 ** 2 / 3, atol=1e-12)
    np.testing.assert_allclose(_a(one.g([0.4])), 2.0 * 9.81 * 0.75 * np.cos(0.4), atol=1e-12)


# -- errors --------------------------------------------------------------------------------
def test_missing_file(tmp_path):
    p = tmp_path / "nowhere.urdf"
    with pytest.raises(ConfigError, match="nowhere.urdf"):
        load_urdf(p, "tool0")


def test_unknown_tip_lists_frames():
    with pytest.raises(ConfigError) as e:
        load_urdf(ARM3, "gripper")
    assert "gripper" in str(e.value) and "tool0" in str(e.value)


@pytest.mark.parametrize("jtype", ["floating", "planar"])
def test_unsupported_joint_type(tmp_path, jtype):
    path = tmp_path / "bad.urdf"
    path.write_text(f"""<?xml version="1.0"?>
<robot name="bad">
  <link name="a"/>
  <joint name="weird_joint" type="{jtype}"><parent link="a"/><child link="b"/>
    <axis xyz="0 0 1"/></joint>
  <link name="b"><inertial><mass value="1"/>
    <inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
</robot>
""")
    with pytest.raises(ConfigError) as e:
        load_urdf(path, "b")
    assert "weird_joint" in str(e.value) and jtype in str(e.value)
