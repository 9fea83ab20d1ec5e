# expect: model\.urdf: urdf_mass_huge\.urdf: link 'link1' <mass value='1e300'>: must be at most
model: {urdf: urdf_mass_huge.urdf, tip: link2}
task: {duration: 2.0}
