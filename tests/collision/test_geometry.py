"""Link geometry (workbench/collision/geometry.py): URDF primitives, meshes, fallbacks, user
overrides, the capsules Function against pinocchio, self pairs, planar models."""
from __future__ import annotations

from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest

from workbench.collision import CollisionModel, collision_model
from workbench.collision.geometry import (enclosing_capsule, pin_configuration, resolve_mesh,
                                          segment_distance)
from workbench.errors import ConfigError
from workbench.models.library import build_model
from workbench.models.urdf import load_urdf

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data" / "collision"
ARM = DATA / "arm.urdf"
PANDA = ROOT / "robots" / "panda.urdf"
PANDA_LOCK = {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}
SPEC = {"package_dirs": ["pkgs"]}


@pytest.fixture(scope="module")
def arm():
    return load_urdf(ARM, tip="tcp", base="mount")


@pytest.fixture(scope="module")
def arm_cm(arm):
    return collision_model(arm, SPEC, problem_dir=DATA)


@pytest.fixture(scope="module")
def panda():
    return load_urdf(PANDA, "panda_hand_tcp", lock=PANDA_LOCK)


def _inside(a, b, r, V, tol=1e-12):
    """Every row of V within r (+ tol) of the segment a-b."""
    return all(segment_distance(a, b, v, v) <= r + tol for v in V)


# -- what each link is made of -------------------------------------------------------------
def test_sources_and_shapes(arm_cm):
    src = {lk.name: lk.source for lk in arm_cm.links}
    assert src["base_link"] == "urdf box"
    assert src["link1"].startswith("mesh capsule ") and "urdf cylinder" in src["link1"]
    assert src["link2"].startswith("mesh capsule ") and "testpkg" in src["link2"]
    assert src["link3"] == "urdf capsule, fallback capsule"
    assert src["link4"] == "fallback capsule"       # mass, no <collision>, between joints
    assert src["hand"] == "urdf sphere"
    assert "mount" not in src and "tcp" not in src  # massless, no geometry
    by = {lk.name: lk for lk in arm_cm.links}
    assert by["hand"].body == by["link5"].body      # fixed joint: one body
    assert by["base_link"].body == -1
    kinds = [pc.kind for pc in by["link1"].exact]
    assert kinds == ["mesh", "cylinder"]
    assert isinstance(by["link1"].exact[0].geometry(), coal.BVHModelOBBRSS)


def test_fallback_note_names_link_file_and_paths(arm_cm):
    notes = "\n".join(arm_cm.notes)
    (n3,) = [n for n in arm_cm.notes if n.startswith("link3:")]
    assert "missing_link3.stl" in n3 and "not found" in n3
    assert str(DATA / "meshes" / "missing_link3.stl") in n3       # the path searched
    assert "fallback capsule of radius 0.05 m" in n3 and "joint j4" in n3
    (n5,) = [n for n in arm_cm.notes if n.startswith("link5:")]
    assert "package://nowhere_pkg/meshes/link5.stl" in n5
    assert str(DATA / "pkgs") in n5                                # package_dirs searched
    assert "link4: no <collision> element" in notes
    text = arm_cm.describe()
    for name in ("base_link", "link1", "link2", "link3", "hand", "fallback capsule"):
        assert name in text
    assert "note: link3:" in text and "self-collision pairs:" in text


def test_fallback_capsule_follows_the_link(arm_cm):
    """link3's fallback: radius 0.05 from its origin to joint j4 (0.25 along z), body frame."""
    lk = arm_cm.links[arm_cm.link_index("link3")]
    Rl, pl = lk.frame
    a, b, r = lk.plan[1]
    np.testing.assert_allclose(a, pl, atol=1e-15)
    np.testing.assert_allclose(b, Rl @ [0, 0, 0.25] + pl, atol=1e-15)
    assert r == 0.05
    # the URDF capsule: radius 0.02, segment 0.08 along z around (0.04, 0, 0.1)
    a, b, r = lk.plan[0]
    np.testing.assert_allclose(Rl.T @ (a - pl), [0.04, 0, 0.06], atol=1e-15)
    np.testing.assert_allclose(Rl.T @ (b - pl), [0.04, 0, 0.14], atol=1e-15)
    assert r == 0.02


def test_last_link_fallback_reaches_the_tool(panda, monkeypatch):
    import workbench.collision.geometry as geometry
    monkeypatch.setattr(geometry, "PROJECT_ROBOTS", ROOT / "no-such-folder")
    monkeypatch.setattr(geometry, "share_dirs", lambda: [])
    cm = collision_model(panda, None)
    (note,) = [n for n in cm.notes if n.startswith("panda_hand:")]
    assert "hand.stl not found" in note and "panda_hand_tcp_joint" in note
    # the finger joints' origins lie on the segment to the tcp: one capsule, not three
    hand = cm.links[cm.link_index("panda_hand")]
    assert len(hand.plan) == 1
    assert np.linalg.norm(hand.plan[0][1] - hand.plan[0][0]) == pytest.approx(0.1034)


def test_radius_option(arm):
    cm = collision_model(arm, {**SPEC, "radius": 0.02}, problem_dir=DATA)
    lk = cm.links[cm.link_index("link4")]
    assert [r for _, _, r in lk.plan] == [0.02]
    assert "radius 0.02 m" in "\n".join(cm.notes)


# -- enclosures ------------------------------------------------------------------------------
def test_mesh_capsules_enclose_every_triangle(arm_cm):
    """Each triangle of a mesh lies in one of its link's fitted capsules (a capsule is
    convex: its three vertices inside), and each capsule is tight (a vertex on its
    surface)."""
    from workbench.collision.fit import mesh_arrays
    for name in ("link1", "link2"):
        lk = arm_cm.links[arm_cm.link_index(name)]
        pc = lk.exact[0]
        V, F = mesh_arrays(pc.mesh)
        Vb = V @ pc.R.T + pc.p                     # body frame
        caps = lk.plan[:len(lk.plan) - (name == "link1")]     # link1: + its cylinder's
        D = np.array([[segment_distance(a, b, v, v) - r for v in Vb] for a, b, r in caps])
        assert np.all((D[:, F] <= 1e-12).all(axis=2).any(axis=0))
        assert np.all(np.abs(D).min(axis=1) <= 1e-9 * np.abs(Vb).max())
    # link2's mesh is scaled by 2 along z: its capsule is longer than the file's extent
    raw = coal.MeshLoader().load(str(DATA / "pkgs/testpkg/meshes/link2.stl"), np.ones(3))
    zr = np.ptp(np.array(raw.vertices())[:, 2])
    zs = np.ptp(np.array(arm_cm.links[arm_cm.link_index("link2")].exact[0].mesh.vertices())[:, 2])
    assert zs == pytest.approx(2 * zr)


@pytest.mark.parametrize("seed", range(6))
def test_enclosing_capsule_random_clouds(seed):
    rng = np.random.default_rng(seed)
    V = rng.normal(size=(200, 3)) * rng.uniform(0.01, 1.0, 3)
    if seed == 5:
        V = rng.normal(size=(50, 3))
        V /= np.linalg.norm(V, axis=1, keepdims=True)   # a round cloud: a sphere comes out
    a, b, r = enclosing_capsule(V)
    assert _inside(a, b, r, V)
    if seed == 5:
        assert np.linalg.norm(b - a) < 0.5


def test_box_and_cylinder_enclosures(arm_cm):
    base = arm_cm.links[arm_cm.link_index("base_link")]
    box = base.exact[0]
    s = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    corners = (s * box.half) @ box.R.T + box.p
    a, b, r = base.plan[0]
    assert _inside(a, b, r, corners)
    assert r == pytest.approx(np.hypot(0.08, 0.05))
    l1 = arm_cm.links[arm_cm.link_index("link1")]
    cyl = l1.exact[1]
    ang = np.linspace(0, 2 * np.pi, 64)
    rim = np.concatenate([np.c_[0.03 * np.cos(ang), 0.03 * np.sin(ang), np.full(64, z)]
                          for z in (-0.06, 0.06)])
    a, b, r = l1.plan[-1]
    assert _inside(a, b, r, rim @ cyl.R.T + cyl.p)


# -- capsules Function against pinocchio ----------------------------------------------------
def _pin_ends(cm: CollisionModel, pm, base_M, q):
    data = pm.createData()
    pin.framesForwardKinematics(pm, data, pin_configuration(pm, q))
    bMo = base_M.inverse()
    A, B = [], []
    for lk in cm.links:                      # the Function's columns: links, then capsules
        Rl, pl = lk.frame
        M = bMo * data.oMf[pm.getFrameId(lk.name, pin.FrameType.BODY)]
        for a, b, _ in lk.plan:
            A.append(M.act(Rl.T @ (a - pl)))
            B.append(M.act(Rl.T @ (b - pl)))
    return np.array(A).T, np.array(B).T


@pytest.mark.parametrize("which", ["arm", "panda"])
def test_capsules_function_matches_pinocchio(which, arm_cm, panda):
    cm = arm_cm if which == "arm" else collision_model(panda, {})
    pm, base_M = cm.pinocchio()
    if which == "arm":
        assert not base_M.isIdentity()                # the mount frame is the base
    rng = np.random.default_rng(3)
    n = cm.capsules.size_in(0)[0]
    for _ in range(5):
        q = rng.uniform(-2.5, 2.5, n)
        A, B = cm.ends(q)
        Ap, Bp = _pin_ends(cm, pm, base_M, q)
        assert np.max(np.abs(A - Ap)) <= 1e-12
        assert np.max(np.abs(B - Bp)) <= 1e-12
    assert cm.capsules.size_out(0) == (3, len(cm.radii)) and len(cm.owner) == len(cm.radii)


# -- self pairs ------------------------------------------------------------------------------
def test_self_pairs(arm_cm, arm):
    names = arm_cm.names
    pairs = {(names[i], names[j]) for i, j in arm_cm.self_pairs}
    assert ("base_link", "link2") in pairs and ("link1", "link3") in pairs
    assert ("base_link", "link1") not in pairs           # parent/child bodies
    assert ("link4", "hand") not in pairs                # link5 + hand: one body, child of 4
    assert ("link5", "hand") not in pairs                # same body
    assert ("link3", "hand") in pairs
    why = {(a, b): w for a, b, w in arm_cm.ignored}
    assert why[("link5", "hand")] == "same body"
    assert why[("link1", "link2")] == "parent/child bodies"
    n_all = len(names) * (len(names) - 1) // 2
    assert len(arm_cm.self_pairs) + len(arm_cm.ignored) == n_all
    cm = collision_model(arm, {**SPEC, "ignore": [["link3", "hand"], ["base_link", "mount"]]},
                         problem_dir=DATA)
    got = {(names[i], names[j]) for i, j in cm.self_pairs}
    assert got == pairs - {("link3", "hand")}
    assert ("link3", "hand", "model.collision.ignore") in cm.ignored
    assert any("'mount' has no collision geometry" in n for n in cm.notes)
    assert "ignored (model.collision.ignore): link3-hand" in cm.describe()
    assert collision_model(arm, {**SPEC, "self": False}, problem_dir=DATA).self_pairs == []
    none = collision_model(arm, None, package_dirs=["pkgs"], problem_dir=DATA)
    assert none.self_pairs == [] and len(none.links) == len(arm_cm.links)


def test_overlapping_pairs(arm_cm):
    """At q = 0 the arm is straight up: link1's and link3's capsules are 0.3 m apart along z,
    radii 0.0533 and 0.05 -> no overlap; folding j2 and j3 brings link3 down onto link1."""
    pairs = arm_cm.overlapping_pairs()
    for i, j, d in pairs:
        assert d < 0 and (i, j) in arm_cm.self_pairs
    i, j = arm_cm.link_index("link1"), arm_cm.link_index("link3")
    assert (i, j) not in [(a, b) for a, b, _ in pairs]
    q = np.array([0.0, 0.0, 2.9, 0.0, 0.0])
    d_folded = arm_cm.self_distance(q, i, j)
    assert d_folded < 0
    assert (i, j, d_folded) in arm_cm.overlapping_pairs(q)


# -- user overrides and errors ---------------------------------------------------------------
def test_user_overrides(arm):
    spec = {**SPEC, "links": {"link4": {"capsule": {"radius": 0.07}},
                              "link1": {"capsule": {"radius": 0.06, "a": [0, 0, 0],
                                                    "b": [0, 0, 0.25]}},
                              "tcp": {"sphere": {"radius": 0.01, "center": [0, 0, 0.02]}}}}
    cm = collision_model(arm, spec, problem_dir=DATA)
    by = {lk.name: lk for lk in cm.links}
    assert by["link4"].source == "user capsule" and by["link4"].plan[0][2] == 0.07
    assert by["link1"].source == "user capsule" and len(by["link1"].plan) == 1
    Rl, pl = by["link1"].frame
    np.testing.assert_allclose(by["link1"].plan[0][1], Rl @ [0, 0, 0.25] + pl)
    assert [pc.kind for pc in by["link1"].exact] == ["mesh", "cylinder"]   # exact stays
    assert by["tcp"].source == "user sphere"
    assert by["tcp"].exact[0].kind == "capsule" and by["tcp"].exact[0].length == 0


@pytest.mark.parametrize("spec, path, hint", [
    ({"links": {"link_3": {"capsule": {"radius": 0.1}}}}, "model.collision.links.link_3",
     "did you mean 'link3'"),
    ({"ignore": [["link1", "link3"], ["hnad", "link1"]]}, "model.collision.ignore[1]",
     "did you mean 'hand'"),
    ({"ignore": [["link1"]]}, "model.collision.ignore[0]", "pair of link names"),
    ({"links": {"link3": {"box": {"size": 1}}}}, "model.collision.links.link3", "capsule"),
    ({"links": {"link3": {"capsule": {"radius": -1}}}},
     "model.collision.links.link3.capsule.radius", ">= 0"),
    ({"links": {"link3": {"capsule": {"radius": 0.1, "a": [0, 0]}}}},
     "model.collision.links.link3.capsule", "both a and b"),
    ({"radius": "big"}, "model.collision.radius", "number"),
    ({"colour": 1}, "model.collision", "unknown key"),
])
def test_bad_spec_names_the_key(arm, spec, path, hint):
    with pytest.raises(ConfigError) as e:
        collision_model(arm, spec)
    assert e.value.path == path and hint in str(e.value)


def test_mesh_paths(tmp_path, monkeypatch, arm):
    mesh = tmp_path / "pk" / "m" / "x.stl"
    mesh.parent.mkdir(parents=True)
    mesh.write_text("solid x\nendsolid x\n")
    assert resolve_mesh(str(mesh), "/nowhere", [])[0] == str(mesh)
    assert resolve_mesh("file://" + str(mesh), "/nowhere", [])[0] == str(mesh)
    assert resolve_mesh("pk/m/x.stl", str(tmp_path), [])[0] == str(tmp_path / "pk/m/x.stl")
    found, tried = resolve_mesh("package://pk/m/x.stl", "/nowhere", ["/a", str(tmp_path)])
    assert found == str(tmp_path / "pk/m/x.stl") and tried == ["/a", str(tmp_path)]
    assert resolve_mesh("package://pk/m/y.stl", "/", [str(tmp_path)])[0] is None
    # ROS_PACKAGE_PATH: the arm's package mesh found without package_dirs
    monkeypatch.setenv("ROS_PACKAGE_PATH", "/does/not/exist" + ":" + str(DATA / "pkgs"))
    cm = collision_model(arm, {})
    assert cm.links[cm.link_index("link2")].source.startswith("mesh capsule")
    assert not any(n.startswith("link2:") for n in cm.notes)


def test_unreadable_mesh_falls_back(tmp_path, arm):
    text = ARM.read_text().replace("meshes/link1.stl", str(tmp_path / "bad.stl"))
    (tmp_path / "bad.stl").write_text("this is not an STL file")
    p = tmp_path / "arm.urdf"
    p.write_text(text)
    cm = collision_model(arm, {}, urdf_path=p)        # same kinematics, another mesh
    lk = cm.links[cm.link_index("link1")]
    assert "fallback capsule" in lk.source
    (note,) = [n for n in cm.notes if n.startswith("link1:")]
    assert "bad.stl" in note


# -- planar models ---------------------------------------------------------------------------
def test_planar_model():
    m = build_model({"builtin": "n_link_planar", "params": {"n": 4, "lengths": [1, 0.8, 0.6, 0.4]}})
    cm = collision_model(m, {"radius": 0.1, "links": {"link2": {"capsule": {"radius": 0.2}}}})
    assert cm.dim == 2 and cm.kind == "planar"
    assert cm.names == ["link1", "link2", "link3", "link4"]
    np.testing.assert_array_equal(cm.radii, [0.1, 0.2, 0.1, 0.1])
    assert cm.self_pairs == [(0, 2), (0, 3), (1, 3)]
    q = np.array([0.3, -0.5, 1.0, 0.2])
    A, B = cm.ends(q)
    P = np.array(m.link_points(q))
    np.testing.assert_allclose(A[:2], P[:, :-1], atol=1e-15)
    np.testing.assert_allclose(B[:2], P[:, 1:], atol=1e-15)
    assert np.all(A[2] == 0) and np.all(B[2] == 0)
    plain = collision_model(m, None)
    assert np.all(plain.radii == 0) and plain.self_pairs == []
    with pytest.raises(ConfigError) as e:
        collision_model(m, {"links": {"link9": {"capsule": {"radius": 0.1}}}})
    assert e.value.path == "model.collision.links.link9"
    two = collision_model(build_model({"builtin": "two_link_planar"}), {})
    assert two.names == ["link1", "link2"] and two.self_pairs == []


def test_no_link_geometry():
    m = build_model({"builtin": "mass_spring_damper"})     # two points: one segment
    assert collision_model(m, None).names == ["link1"]
    energy = build_model({"lagrangian": {"coordinates": ["x"], "kinetic": "0.5*dx**2",
                                         "potential": "0.5*x**2"}})
    assert collision_model(energy, {}) is None


def test_a_tip_named_like_a_joint_and_a_link_is_the_link():
    """SO-100's ``gripper`` is a link and a joint: pinocchio's getFrameId(name) raises on
    that; the link geometry takes the link (it raised a ValueError before)."""
    from workbench.problem import problem_from_dict
    urdf = ROOT / "robots" / "example-robot-data" / "so100.urdf"
    p = problem_from_dict({
        "model": {"urdf": str(urdf), "tip": "gripper", "base": "base"},
        "task": {"start": {"q": [0.0, 0.5, -0.5, 0.5, 0.0, 0.5]}, "goal": {"q": [0.1, 0.6, -0.6, 0.6, 0.1, 0.6]}, "duration": 2.0,
                 "obstacles": [{"sphere": {"center": [2.0, 2.0, 2.0], "radius": 0.1}}]},
        "plan": {"intervals": 6}})
    col = p.collision()
    assert col is not None and col.links is not None and len(col.links.owner) > 0
