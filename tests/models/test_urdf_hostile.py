"""Hostile URDFs: refused with a ConfigError naming the link or joint and its element, before
pinocchio parses them (a 5,000-link chain crashes pinocchio's parser) or before a capsule is
fitted to a mesh whose vertices are not finite."""
from __future__ import annotations

import re
import time
from pathlib import Path

import pytest

from workbench.errors import ConfigError
from workbench.models.urdf import check_urdf_xml, load_urdf

HOSTILE = Path(__file__).resolve().parents[1] / "data" / "hostile"

TWO = """<?xml version="1.0"?>
<robot name="two">
  <link name="base"/>
  <link name="link1"><inertial><mass value="1.0"/><origin xyz="0.5 0 0"/>
    <inertia ixx="0.01" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry>{geometry}</geometry></collision></link>
  <link name="link2"><inertial><mass value="1.0"/>
    <inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="link1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="5"/></joint>
  <joint name="j2" type="revolute"><parent link="link1"/><child link="link2"/>
    <origin xyz="1 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="5"/></joint>
</robot>
"""


def _stl(vertices) -> str:
    rows = ["solid bad"]
    for tri in vertices:
        rows += [" facet normal 0 0 1", "  outer loop"]
        rows += [f"   vertex {x} {y} {z}" for x, y, z in tri]
        rows += ["  endloop", " endfacet"]
    return "\n".join(rows + ["endsolid bad"]) + "\n"


@pytest.mark.parametrize("shape", ["chain", "fan"])
def test_a_5000_link_urdf_is_refused_before_pinocchio_reads_it(shape):
    t0 = time.monotonic()
    with pytest.raises(ConfigError, match=r"links \+ joints \(5000 \+ 4999\) = 9,999 is over "
                                          r"the limit 1,000; raise it with --allow-large"):
        load_urdf(HOSTILE / f"urdf_5000_{shape}.urdf", tip="l1")
    assert time.monotonic() - t0 < 2.0


def test_allow_large_lifts_the_element_limit_to_a_bound_under_the_crash(monkeypatch):
    from workbench import limits
    monkeypatch.setenv(limits.ENV_ALLOW, "1")
    with pytest.raises(ConfigError, match="is over the limit 3,000"):
        check_urdf_xml(HOSTILE / "urdf_5000_chain.urdf")


def test_a_huge_urdf_file_is_not_read(tmp_path):
    f = tmp_path / "big.urdf"
    with open(f, "wb") as fh:
        fh.write(b'<?xml version="1.0"?>\n<robot name="big">')
        fh.truncate(3_000_000_000)               # sparse: 3 GB that take no disk
    t0 = time.monotonic()
    with pytest.raises(ConfigError, match=r"big\.urdf: size in bytes = 3,000,000,000 is over "
                                          r"the limit 20,000,000"):
        load_urdf(f, tip="l1")
    assert time.monotonic() - t0 < 2.0


@pytest.mark.parametrize("geometry, match", [
    ('<sphere radius="-0.05"/>', "<sphere radius='-0.05'>: must be > 0"),
    ('<box size="0 0 0"/>', "<box size='0 0 0'>: must be > 0"),
    ('<box size="-1 -1 -1"/>', "<box size='-1 -1 -1'>: must be > 0"),
    ('<cylinder radius="0.05" length="-5"/>', "<cylinder length='-5'>: must be > 0"),
    ('<capsule radius="0.05" length="0"/>', None),             # a sphere: allowed
    ('<mesh filename="m.stl" scale="1e300 1 1"/>', "<mesh scale='1e300 1 1'>: each scale"),
    ('<mesh filename="m.stl" scale="0 1 1"/>', "<mesh scale='0 1 1'>: each scale"),
    ('<sphere radius="2e6"/>', "<sphere radius='2e6'>: must be > 0 and at most 1e+06 m"),
])
def test_collision_shapes_of_no_size_are_refused_naming_link_and_element(tmp_path, geometry,
                                                                          match):
    f = tmp_path / "two.urdf"
    f.write_text(TWO.format(geometry=geometry))
    if match is None:
        check_urdf_xml(f)
        return
    with pytest.raises(ConfigError, match=r"two\.urdf: link 'link1' <collision> 1 "
                                          + re.escape(match)):
        check_urdf_xml(f)


@pytest.mark.parametrize("old, new, match", [
    ('<mass value="1.0"/><origin', '<mass value="1e300"/><origin',
     "link 'link1' <mass value='1e300'>: must be at most 1e+09 kg"),
    ('ixx="0.01"', 'ixx="1e300"', "link 'link1' <inertia ixx='1e300'>"),
    ('<origin xyz="1 0 0"/>', '<origin xyz="1e300 0 0"/>',
     "joint 'j2' <origin xyz='1e300 0 0'>: each coordinate must be within +-1e+06 m"),
    ('<origin xyz="1 0 0"/>', '<origin xyz="1 0 0" rpy="1e6 0 0"/>',
     "joint 'j2' <origin rpy='1e6 0 0'>: each angle must be within +-100 rad"),
    ('<origin xyz="1 0 0"/>', '<origin xyz="nan 0 0"/>', "joint 'j2' <origin> xyz='nan 0 0'"),
])
def test_huge_masses_and_origins_are_refused_naming_link_or_joint(tmp_path, old, new, match):
    f = tmp_path / "two.urdf"
    text = TWO.format(geometry='<sphere radius="0.05"/>')
    assert old in text
    f.write_text(text.replace(old, new, 1))
    with pytest.raises(ConfigError, match=re.escape(match)):
        load_urdf(f, tip="link2")


@pytest.mark.parametrize("bad", ["nan", "1e300", "-inf"])
def test_a_mesh_with_vertices_not_finite_is_refused_naming_file_and_link(tmp_path, bad):
    from workbench.collision import collision_model
    tri = [[(0, 0, 0), (0.1, 0, 0), (0, 0.1, 0)], [(0, 0, 0), (0, 0.1, 0), (bad, 0, 0.1)]]
    (tmp_path / "m.stl").write_text(_stl(tri))
    f = tmp_path / "two.urdf"
    f.write_text(TWO.format(geometry='<mesh filename="m.stl"/>'))
    model = load_urdf(f, tip="link2")
    with pytest.raises(ConfigError, match=r"link 'link1': collision mesh .*m\.stl: 1 of \d+ "
                                          r"vertices are not finite"):
        collision_model(model, {}, urdf_path=str(f), problem_dir=tmp_path)


@pytest.mark.parametrize("entry, match", [
    ({"sphere": {"radius": 0.1, "center": [1e300, 0, 0]}}, r"links\.link1\.sphere\.center: "
     r"expected 3 numbers within \+-1e\+06 m"),
    ({"capsule": {"radius": 1e300, "a": [0, 0, 0], "b": [1, 0, 0]}},
     r"links\.link1\.capsule\.radius: expected at most 1e\+06 m, got 1e\+300"),
])
def test_collision_overrides_of_huge_size_are_refused_by_key(tmp_path, entry, match):
    from workbench.collision import collision_model
    f = tmp_path / "two.urdf"
    f.write_text(TWO.format(geometry='<sphere radius="0.05"/>'))
    model = load_urdf(f, tip="link2")
    with pytest.raises(ConfigError, match=match):
        collision_model(model, {"links": {"link1": entry}}, urdf_path=str(f),
                        problem_dir=tmp_path)
