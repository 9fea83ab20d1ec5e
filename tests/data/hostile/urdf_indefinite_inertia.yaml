# expect: model\.urdf: link 'link2' has an indefinite inertia
model: {urdf: indefinite.urdf, tip: link2}
task: {duration: 2.0}
