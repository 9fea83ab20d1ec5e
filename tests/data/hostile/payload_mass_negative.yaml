# expect: track\.model_error\.payload\.mass: mass must be >= 0 kg, got -2
model: {builtin: two_link_planar}
task: {start: {q: [0.0, 0.0]}, goal: {q: [1.0, 1.0]}, duration: 2.0}
track: {model_error: {payload: {mass: -2.0, com: [0.05, 0.0]}}}
