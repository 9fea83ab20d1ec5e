# expect: model\.urdf: urdf_sphere_negative\.urdf: link 'link1' <collision> 1 <sphere radius='-0\.05'>: must be > 0
model: {urdf: urdf_sphere_negative.urdf, tip: link2}
task: {duration: 2.0}
