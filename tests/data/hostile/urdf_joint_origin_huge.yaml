# expect: model\.urdf: urdf_joint_origin_huge\.urdf: joint 'j2' <origin xyz='1e300 0 0'>: each coordinate must be within
model: {urdf: urdf_joint_origin_huge.urdf, tip: link2}
task: {duration: 2.0}
