# expect: model\.urdf: M\(q\) is not positive definite at q = .*link 'link2' has zero mass
model: {urdf: zero_mass.urdf, tip: link2}
task: {duration: 2.0}
