<?xml version="1.0"?>
<!-- A small arm for the collision tests: every kind of <collision> element, a mesh by a
     relative path, one through package:// (tests/data/collision/pkgs), one that is missing,
     a continuous joint, a link without <collision>, fixed links and a mount frame. -->
<robot name="test_arm">
  <link name="base_link">
    <inertial><mass value="2.0"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision>
      <origin xyz="0 0 0.05" rpy="0 0 0.3"/>
      <geometry><box size="0.2 0.16 0.1"/></geometry>
    </collision>
  </link>
  <link name="mount">
    <inertial><mass value="0"/><inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="mount_joint" type="fixed">
    <parent link="base_link"/><child link="mount"/>
    <origin xyz="0.1 -0.2 0.02" rpy="0 0 1.2"/>
  </joint>
  <joint name="j1" type="revolute">
    <parent link="base_link"/><child link="link1"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/>
  </joint>
  <link name="link1">
    <inertial><mass value="1.5"/><inertia ixx="0.01" iyy="0.01" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision>
      <geometry><mesh filename="meshes/link1.stl"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.02 0 0.15" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="0.12"/></geometry>
    </collision>
  </link>
  <joint name="j2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0.3" rpy="0.2 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="10" velocity="2"/>
  </joint>
  <link name="link2">
    <inertial><mass value="1.0"/><inertia ixx="0.01" iyy="0.01" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision>
      <origin xyz="0 0 0.01" rpy="0 0 0.5"/>
      <geometry><mesh filename="package://testpkg/meshes/link2.stl" scale="1 1 2"/></geometry>
    </collision>
  </link>
  <joint name="j3" type="continuous">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>
  <link name="link3">
    <inertial><mass value="0.5"/><inertia ixx="0.005" iyy="0.005" izz="0.002" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision>
      <geometry><mesh filename="meshes/missing_link3.stl"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.04 0 0.1" rpy="0 0 0"/>
      <geometry><capsule radius="0.02" length="0.08"/></geometry>
    </collision>
  </link>
  <joint name="j4" type="revolute">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="0 0 0.25" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2" upper="2" effort="5" velocity="2"/>
  </joint>
  <link name="link4">
    <inertial><mass value="0.4"/><inertia ixx="0.002" iyy="0.002" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="j5" type="revolute">
    <parent link="link4"/><child link="link5"/>
    <origin xyz="0 0.02 0.12" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="5" velocity="2"/>
  </joint>
  <link name="link5">
    <inertial><mass value="0.3"/><inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision>
      <geometry><mesh filename="package://nowhere_pkg/meshes/link5.stl"/></geometry>
    </collision>
  </link>
  <joint name="hand_joint" type="fixed">
    <parent link="link5"/><child link="hand"/>
    <origin xyz="0 0 0.08" rpy="0 0 0.7"/>
  </joint>
  <link name="hand">
    <inertial><mass value="0.2"/><inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><sphere radius="0.035"/></geometry>
    </collision>
  </link>
  <link name="tcp">
    <inertial><mass value="0"/><inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="tcp_joint" type="fixed">
    <parent link="hand"/><child link="tcp"/>
    <origin xyz="0 0 0.07" rpy="0 0 0"/>
  </joint>
</robot>
