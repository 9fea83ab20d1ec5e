# expect: model\.urdf: urdf_box_negative\.urdf: link 'link1' <collision> 1 <box size='-1 -1 -1'>: must be > 0
model: {urdf: urdf_box_negative.urdf, tip: link2}
task: {duration: 2.0}
