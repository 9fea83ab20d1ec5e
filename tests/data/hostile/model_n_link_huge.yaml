# expect: model\.params\.n: links = 200 is over the limit 30.*--allow-large
model: {builtin: n_link_planar, params: {n: 200}}
task: {duration: 2.0}
