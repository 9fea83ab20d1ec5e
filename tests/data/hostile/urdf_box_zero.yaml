# expect: model\.urdf: urdf_box_zero\.urdf: link 'link1' <collision> 1 <box size='0 0 0'>: must be > 0
model: {urdf: urdf_box_zero.urdf, tip: link2}
task: {duration: 2.0}
