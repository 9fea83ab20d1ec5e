# expect: model\.urdf: urdf_5000_chain\.urdf: links \+ joints \(5000 \+ 4999\) = 9,999 is over the limit 1,000; raise it with --allow-large
model: {urdf: urdf_5000_chain.urdf, tip: l1}
task: {duration: 2.0}
