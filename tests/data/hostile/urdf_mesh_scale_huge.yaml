# expect: model\.urdf: urdf_mesh_scale_huge\.urdf: link 'link1' <collision> 1 <mesh scale='1e300 1e300 1e300'>: each scale must be non-zero
model: {urdf: urdf_mesh_scale_huge.urdf, tip: link2}
task: {duration: 2.0}
