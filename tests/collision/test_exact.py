"""The exact check (workbench/collision/exact.py) against coal by hand, pinocchio placements,
an analytic planar distance, self-collision of a folded Panda, and the query budget."""
from __future__ import annotations

from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest

from workbench.collision import exact as exact_mod
from workbench.collision import ExactScene, Shape, collision_model
from workbench.collision.exact import coal_shape, segment_distances
from workbench.collision.geometry import pin_configuration, segment_distance
from workbench.models.library import build_model
from workbench.models.urdf import load_urdf

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data" / "collision"
PANDA_LOCK = {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}
OBSTACLES = [Shape.sphere([0.25, 0.1, 0.7], 0.08, name="ball"),
             Shape.box([-0.3, 0.2, 0.5], [0.1, 0.4, 0.05], R=pin.rpy.rpyToMatrix(0.3, 0.1, 0.5),
                       name="shelf"),
             Shape.cylinder([0.0, -0.35, 0.4], [1, 0, 1], 0.05, 0.3, name="post"),
             Shape.capsule([0.3, -0.3, 0.9], [0.3, 0.3, 1.0], 0.04),
             Shape.halfspace([0, 0, 0.02], [0, 0, 1], name="floor")]


@pytest.fixture(scope="module")
def arm_scene():
    m = load_urdf(DATA / "arm.urdf", tip="tcp", base="mount")
    cm = collision_model(m, {"package_dirs": ["pkgs"]}, problem_dir=DATA)
    return m, cm, ExactScene(cm, OBSTACLES, m)


_PIN = {}


def _by_hand(cm, m, obstacles, q):
    """{(a, b): min coal distance} at one q, every shape placed from pinocchio FK."""
    if id(cm) not in _PIN:
        _PIN[id(cm)] = cm.pinocchio()
    pm, base_M = _PIN[id(cm)]
    data = pm.createData()
    pin.forwardKinematics(pm, data, pin_configuration(pm, q))
    out = {}
    req = coal.DistanceRequest()
    for lk in cm.links:
        oMi = data.oMi[lk.body + 1] if lk.body >= 0 else base_M
        for k, s in enumerate(obstacles):
            g2, R2, p2 = coal_shape(s)
            T2 = base_M * pin.SE3(R2, p2)
            for pc in lk.exact:
                T1 = oMi * pin.SE3(pc.R, pc.p)
                d = coal.distance(pc.geometry(), coal.Transform3s(T1.rotation, T1.translation),
                                  g2, coal.Transform3s(T2.rotation, T2.translation), req,
                                  coal.DistanceResult())
                key = (lk.name, s.name or f"obstacle {k + 1}")
                out[key] = min(out.get(key, np.inf), d)
    return out


def test_obstacle_distances_equal_coal_by_hand(arm_scene):
    m, cm, sc = arm_scene
    rng = np.random.default_rng(11)
    Q = rng.uniform(-1.5, 1.5, (m.nq, 40))
    t = np.linspace(0, 2, 40)
    c = sc.clearance(t, Q, rel_tol=0.0)           # every pair's minimum coal's own
    assert c.complete
    hand = [_by_hand(cm, m, OBSTACLES, Q[:, k]) for k in range(Q.shape[1])]
    got = {(p.a, p.b): p for p in c.pairs if p.kind == "obstacle"}
    assert set(got) == set(hand[0])
    kinds = {pc.kind for lk in cm.links for pc in lk.exact}
    assert {"mesh", "box", "cylinder", "capsule", "sphere"} <= kinds
    for key, p in got.items():
        # GJK on curved shapes (cylinder, mesh vs box) stops at coal's tolerance (~1e-6):
        # the same query with the placements composed in another order differs by ~1e-7
        ref = np.array([h[key] for h in hand])
        assert p.d_min == pytest.approx(ref.min(), abs=1e-6), key
        assert ref[p.k_at] == pytest.approx(p.d_min, abs=1e-6) and p.t_at == t[p.k_at]
    # something touches: the check is not vacuous
    assert min(p.d_min for p in got.values()) < 0 < max(p.d_min for p in got.values())
    # the witness points are d apart (outside contact), in the base frame
    p = max(got.values(), key=lambda p: p.d_min)
    assert np.linalg.norm(p.witness[0] - p.witness[1]) == pytest.approx(p.d_min, abs=1e-7)


def test_series_and_summary(arm_scene):
    m, cm, sc = arm_scene
    Q = np.linspace([0.0, -1.0, 0.0, 0.5, 0.0], [1.0, 1.0, 2.0, -0.5, 1.0], 25).T
    t = np.linspace(0, 1, 25)
    c = sc.clearance(t, Q, margin=0.01)
    ser = c.series(3, points=0)                    # every sample
    assert len(ser) == 3
    keys = list(ser)
    assert keys[0] == (c.minimum.a, c.minimum.b)
    for (a, b), (ts, d) in ser.items():
        assert d.shape == (25,) and not np.any(np.isnan(d)) and np.array_equal(ts, t)
        if (a, b) in [(x.a, x.b) for x in c.pairs if x.kind == "obstacle"]:
            k = 7
            assert d[k] == pytest.approx(_by_hand(cm, m, OBSTACLES, Q[:, k])[(a, b)], abs=1e-6)
    assert c.ok() == (c.minimum.d_min >= 0.01) and c.ok(-10.0)
    text = c.summary()
    assert c.minimum.a in text and "margin 10 mm" in text


def test_panda_folded_self_collision():
    m = load_urdf(ROOT / "robots" / "panda.urdf", "panda_hand_tcp", lock=PANDA_LOCK)
    cm = collision_model(m, {})
    obs = [Shape.box([0.5, 0, 0.3], [0.2, 0.6, 0.02], name="shelf"),
           Shape.sphere([0.4, 0.3, 0.6], 0.1, name="ball"),
           Shape.box([0.5, -0.3, 0.1], [0.2, 0.2, 0.2], name="crate")]
    sc = ExactScene(cm, obs, m)
    ready = np.array([0, -0.785, 0, -2.356, 0, 1.571, 0.785])
    fold = np.array([0, 0.3, 0, -3.0, 0, 0.2, 0])
    c = sc.clearance([0.0, 1.0], np.c_[ready, fold])
    (p,) = [p for p in c.pairs if (p.a, p.b) == ("panda_link2", "panda_hand")]
    i, j = cm.link_index("panda_link2"), cm.link_index("panda_hand")
    kinds = {pc.kind for k in (i, j) for pc in cm.links[k].exact}
    if kinds == {"capsule"}:          # no meshes found: the capsules' own distance
        assert p.d_min < -0.02 and p.k_at == 1
        assert p.d_min == pytest.approx(cm.self_distance(fold, i, j), abs=1e-9)
    else:                             # the meshes (robots/example-robot-data) in contact
        assert p.d_min <= 0 and p.k_at == 1
    assert cm.self_distance(ready, i, j) > 0.03
    assert not c.ok()


def test_planar_against_analytic():
    m = build_model({"builtin": "n_link_planar", "params": {"n": 3, "lengths": [1, 0.8, 0.5]}})
    cm = collision_model(m, {"radius": 0.05, "self": True})
    circle = Shape.sphere([1.2, 0.9], 0.2, name="c")
    wall = Shape.halfspace([0, -0.3], [0, 1], name="ground")
    sc = ExactScene(cm, [circle, wall], m)
    n = 60
    t = np.linspace(0, 3, n)
    Q = np.vstack([np.linspace(-0.2, 1.8, n), np.linspace(0.3, -2.4, n), np.linspace(0, 2.8, n)])
    c = sc.clearance(t, Q, rel_tol=0.0)
    P = np.array([np.array(m.link_points(Q[:, k])) for k in range(n)])     # (n, 2, 4)
    c3 = np.array([1.2, 0.9, 0.0])
    for p in c.pairs:
        if p.b == "c":
            li = int(p.a[4:]) - 1
            ref = [segment_distance(np.r_[P[k, :, li], 0], np.r_[P[k, :, li + 1], 0], c3, c3)
                   - 0.25 for k in range(n)]
            assert p.d_min == pytest.approx(min(ref), abs=1e-9)
        elif p.b == "ground":
            li = int(p.a[4:]) - 1
            ref = [min(P[k, 1, li], P[k, 1, li + 1]) + 0.3 - 0.05 for k in range(n)]
            assert p.d_min == pytest.approx(min(ref), abs=1e-9)
        else:
            assert p.kind == "self" and (p.a, p.b) == ("link1", "link3")
            ref = [segment_distance(*(np.r_[P[k, :, i], 0] for i in (0, 1, 2, 3))) - 0.1
                   for k in range(n)]
            assert p.d_min == pytest.approx(min(ref), abs=1e-9)


def test_budget_is_conservative(arm_scene, monkeypatch):
    m, cm, sc = arm_scene
    rng = np.random.default_rng(2)
    Q = rng.uniform(-1.5, 1.5, (m.nq, 30))
    t = np.arange(30.0)
    full = sc.clearance(t, Q, rel_tol=0.0)
    monkeypatch.setattr(exact_mod, "MAX_QUERIES", 40)
    cut = sc.clearance(t, Q)
    assert not cut.complete and cut.queries <= 40 and "budget" in cut.summary()
    ref = {(p.a, p.b): p.d_min for p in full.pairs}
    for p in cut.pairs:
        assert p.d_min <= ref[(p.a, p.b)] + 1e-12          # never more clearance than there is


def test_segment_distances_vectorised():
    rng = np.random.default_rng(0)
    N = 600
    P = rng.normal(size=(4, 3, N))
    P[1, :, :100] = P[0, :, :100]                      # point - segment
    P[3, :, 100:200] = P[2, :, 100:200]                # segment - point
    P[1, :, 200:250] = P[0, :, 200:250]
    P[3, :, 200:250] = P[2, :, 200:250]                # point - point
    P[3, :, 250:300] = P[2, :, 250:300] + 2 * (P[1, :, 250:300] - P[0, :, 250:300])  # parallel
    v = segment_distances(*P)
    req = coal.DistanceRequest()
    for k in range(0, N, 7):                          # coal capsules of radius 0 as the oracle
        caps = [coal_shape(Shape.capsule(P[2 * i, :, k], P[2 * i + 1, :, k], 0.0)) for i in (0, 1)]
        d = coal.distance(caps[0][0], coal.Transform3s(caps[0][1], caps[0][2]), caps[1][0],
                          coal.Transform3s(caps[1][1], caps[1][2]), req, coal.DistanceResult())
        assert v[k] == pytest.approx(d, abs=1e-9)
