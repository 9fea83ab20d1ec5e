# expect: model\.urdf: urdf_cylinder_length_negative\.urdf: link 'link1' <collision> 1 <cylinder length='-5'>: must be > 0
model: {urdf: urdf_cylinder_length_negative.urdf, tip: link2}
task: {duration: 2.0}
