"""Link geometry that fits (issue 26): capsules fitted to the shipped collision meshes hold
every triangle and bound the mesh distance from below within their reported over-estimate;
the shipped meshes are found without example-robot-data installed; fallback and fixed links;
a table under the base is a fixed pair, not a refusal; a self pair whose capsules overlap at
the start is kept when the true meshes are clear there, else recorded as dropped."""
from __future__ import annotations

from pathlib import Path

import coal
import numpy as np
import pytest

from workbench.collision import collision_model
from workbench.collision.fit import fit_capsules, mesh_arrays
from workbench.collision.geometry import segment_distance
from workbench.errors import ConfigError
from workbench.models.urdf import load_urdf
from workbench.plan.ocp import OCP
from workbench.problem import problem_from_dict

ROOT = Path(__file__).resolve().parents[2]
ERD = ROOT / "robots" / "example-robot-data" / "robots"
UR5_MESHES = ERD / "ur_description" / "meshes" / "ur5" / "collision"
PANDA_MESHES = ERD / "panda_description" / "meshes" / "collision"
DATA = ROOT / "tests" / "data" / "collision"
UR5_START = [0.5, -1.0, 1.6, -2.2, -1.57, 0.0]


def _union_distance(caps, x):
    return min(segment_distance(a, b, x, x) - r for a, b, r in caps)


@pytest.mark.parametrize("path", [UR5_MESHES / "forearm.stl", PANDA_MESHES / "link1.stl"])
def test_fitted_capsules_hold_every_triangle_and_bound_the_mesh_distance(path):
    mesh = coal.MeshLoader().load(str(path), np.ones(3))
    V, F = mesh_arrays(mesh)
    fit = fit_capsules(V, F, max_pieces=2)
    caps = fit.capsules
    D = np.array([[segment_distance(a, b, v, v) - r for v in V] for a, b, r in caps])
    assert np.all((D[:, F] <= 1e-12).all(axis=2).any(axis=0))    # each triangle in one
    assert 0 < fit.over < fit.single                              # tighter than one capsule
    # points around the mesh: capsules' distance <= mesh distance <= it + the over-estimate
    rng = np.random.default_rng(3)
    c = V.mean(axis=0)
    ball = coal.Sphere(1e-9)
    for _ in range(60):
        u = rng.normal(size=3)
        x = c + u / np.linalg.norm(u) * rng.uniform(0.08, 0.35)
        dc = _union_distance(caps, x)
        if dc <= 1e-3:
            continue
        req, res = coal.DistanceRequest(), coal.DistanceResult()
        dm = coal.distance(mesh, coal.Transform3s(), ball,
                           coal.Transform3s(np.eye(3), x), req, res)
        assert dc <= dm + 1e-9
        assert dm <= dc + fit.over + 0.004 + 1e-9                   # + the sampling step


@pytest.fixture(scope="module")
def ur5():
    return load_urdf(ROOT / "robots" / "ur5_robot.urdf", tip="ee_link")


@pytest.fixture(scope="module")
def ur5_cm(ur5):
    return collision_model(ur5, {})


def test_shipped_meshes_are_found_without_the_wheel_and_the_fit_is_reported(ur5_cm):
    """robots/example-robot-data holds the UR5's and the Panda's collision meshes: the
    package:// paths resolve there (no fallback), and the model lists each link's fit."""
    cm = ur5_cm
    assert cm.fallback_links == []
    assert not any("not found" in n for n in cm.notes)
    meshes = [lk for lk in cm.links if any(pc.kind == "mesh" for pc in lk.exact)]
    assert len(meshes) == 7
    assert all(str(ERD) in lk.exact[0].path for lk in meshes)
    fits = cm.fit_metrics()
    assert set(fits) == {lk.name for lk in meshes}
    for f in fits.values():
        assert 1 <= f["pieces"] <= 2 and 0 < f["over_estimate"] <= f["single"] + 1e-9
    assert fits["upper_arm_link"]["over_estimate"] < fits["upper_arm_link"]["single"] - 0.01
    text = cm.describe()
    assert "over-estimate" in text and "mesh fit" in text
    assert f"{fits['forearm_link']['over_estimate'] * 1e3:.1f} mm" in text
    assert cm.fixed_links == {"base_link"}


def test_fallback_and_fixed_links():
    arm = load_urdf(DATA / "arm.urdf", tip="tcp", base="mount")
    cm = collision_model(arm, {"package_dirs": ["pkgs"]}, problem_dir=DATA)
    assert set(cm.fallback_links) == {"link3", "link4", "link5"}
    assert cm.fixed_links == {"base_link"}
    # a user capsule where the mesh is missing: still not the true geometry, and the note
    # says what stands in
    cm2 = collision_model(arm, {"package_dirs": ["pkgs"],
                                "links": {"link5": {"capsule": {"radius": 0.04}}}},
                          problem_dir=DATA)
    assert "link5" in cm2.fallback_links
    (note,) = [n for n in cm2.notes if n.startswith("link5:")]
    assert "not found" in note and "user's capsule" in note and "fallback" not in note


def test_pieces_option_is_checked(ur5):
    with pytest.raises(ConfigError) as e:
        collision_model(ur5, {"pieces": 0})
    assert e.value.path == "model.collision.pieces"
    one = collision_model(ur5, {"pieces": 1})
    assert all(f["pieces"] == 1 for f in one.fit_metrics().values())


def _ur5_problem(collision, obstacles=(), goal=(-0.681, 0.031, 1.782, -1.253, -1.566, 0.0)):
    return problem_from_dict({
        "model": {"urdf": str(ROOT / "robots" / "ur5_robot.urdf"), "tip": "ee_link",
                  "collision": collision},
        "task": {"start": {"q": UR5_START, "dq": 0.0},
                 "goal": {"q": list(goal), "dq": 0.0},
                 "duration": 3.0, "obstacles": list(obstacles)},
        "plan": {"method": "hermite_simpson", "intervals": 10}})


def test_a_table_under_the_base_is_a_fixed_pair_not_a_refusal():
    """Every arm's base mesh sits at z = 0: a table at z = 0 touches it at every q, which
    nothing the plan does can change; the pair is left out with a note."""
    table = {"name": "table", "half_space": {"point": [0, 0, 0], "normal": [0, 0, 1]}}
    wall = {"name": "wall", "box": {"center": [0.0, -0.9, 0.5], "size": [2.0, 0.1, 1.0]}}
    pr = _ur5_problem({"self": False, "min_distance": 0.01}, [table, wall],
                      goal=[-0.5] + UR5_START[1:])
    pc = OCP(pr, pr.build_model()).plan_collision
    col = pr.collision()
    assert {"a": "base_link", "b": "table"} in [{k: r[k] for k in ("a", "b")}
                                                for r in col.fixed_pairs]
    assert not any(p.a == "base_link" for p in pc.pairs)
    assert any(p.a == "upper_arm_link" and p.b == "table" for p in pc.pairs)
    assert any("base_link is fixed to the base" in n for n in pc.notes)


def _fat_wrist(ur5_cm, overlap):
    """The radius of a sphere at wrist_2's origin whose surface reaches ``overlap`` m into
    the forearm's capsules at the start."""
    import pinocchio as pin
    cm = ur5_cm
    A, B = cm.ends(np.array(UR5_START))
    fo = [k for k, o in enumerate(cm.owner) if cm.links[o].name == "forearm_link"]
    pm, _ = cm.pinocchio()
    data = pm.createData()
    pin.framesForwardKinematics(pm, data, np.array(UR5_START))
    x = data.oMf[pm.getFrameId("wrist_2_link")].translation
    gap = min(segment_distance(A[:, k], B[:, k], x, x) - cm.radii[k] for k in fo)
    return float(gap + overlap)


@pytest.mark.parametrize("margin,kept", [(0.01, True), (0.02, False)])
def test_a_self_pair_overlapping_at_the_start_is_kept_when_the_meshes_are_clear(
        ur5_cm, margin, kept):
    """wrist_2 given a sphere 5 mm into the forearm's capsules at the start, its mesh
    (what the exact check keeps) 14 mm from the forearm's: with min_distance 0.01 the pair
    keeps its rows (no closer than at the start); with 0.02 the meshes are within the
    margin there and the pair is dropped, recorded in Collision.dropped_pairs with why."""
    r = _fat_wrist(ur5_cm, 0.005)
    pr = _ur5_problem({"self": True, "min_distance": margin,
                       "links": {"wrist_2_link": {"sphere": {"radius": r}}}})
    pc = OCP(pr, pr.build_model()).plan_collision
    col = pr.collision()
    ws = [w for w, p in enumerate(pc.pairs) if p.kind == "self"
          and {p.a, p.b} == {"forearm_link", "wrist_2_link"}]
    assert ws
    dropped = [d for d in col.dropped_pairs if {d["a"], d["b"]} == {"forearm_link",
                                                                    "wrist_2_link"}]
    if kept:
        assert not set(ws) & pc.skip and not dropped
        d = pc.values(np.array(UR5_START).reshape(-1, 1))[ws, 0]
        assert d.min() < 0 and np.all(pc.planned[ws] <= np.maximum(d, margin))
    else:
        assert set(ws) & pc.skip
        (rec,) = dropped
        assert "true geometry" in rec["why"] and "start" in rec["why"]


def test_the_shipped_fits_match_the_shipped_meshes():
    """capsule_fits.json has every shipped mesh's fit (1 and 2 pieces) for its content, and
    recomputing one gives the same capsules (a stale table would be used silently)."""
    import hashlib
    import json

    from workbench.collision.fit import FIT_VERSION
    from workbench.collision.geometry import SHIPPED_FITS
    table = json.loads(SHIPPED_FITS.read_text())["fits"]
    have = {(e["path"], e["pieces"]): e for e in table}
    for f in sorted(ERD.rglob("*.stl")):
        for k in (1, 2):
            e = have[(str(f.relative_to(ERD)), k)]
            assert e["sha1"] == hashlib.sha1(f.read_bytes()).hexdigest()
            assert e["version"] == FIT_VERSION
    e = have[("panda_description/meshes/collision/hand.stl", 2)]
    mesh = coal.MeshLoader().load(str(ERD / e["path"]), np.ones(3))
    fit = fit_capsules(*mesh_arrays(mesh), max_pieces=2)
    assert len(fit.capsules) == len(e["capsules"])
    for (a, b, r), (a2, b2, r2) in zip(fit.capsules, e["capsules"]):
        np.testing.assert_allclose(np.r_[a, b, r], np.r_[a2, b2, r2], atol=1e-9)
    assert fit.over == pytest.approx(e["over"], abs=1e-9)


def test_a_moving_link_whose_mesh_is_within_the_margin_at_the_goal_is_refused():
    """The UR5 example's earlier goal (shoulder lift 0.091): the upper arm's mesh touches the
    table (-0.1 mm), its capsule deeper: refused naming the key and the true distance."""
    table = {"name": "table", "box": {"center": [0.75, 0.0, -0.2], "size": [0.6, 1.4, 0.4]}}
    pr = _ur5_problem({"self": False, "min_distance": 0.01}, [table],
                      goal=[-0.681, 0.091, 1.782, -1.253, -1.566, 0.0])
    with pytest.raises(ConfigError, match=r"upper_arm_link is too close to table: its true "
                                          r"geometry -0.000") as e:
        OCP(pr, pr.build_model())
    assert e.value.path == "task.goal.q"
