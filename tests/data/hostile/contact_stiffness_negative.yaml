# expect: task\.contact\.stiffness: stiffness must be > 0 N/m .*got -50000
model: {builtin: two_link_planar}
task:
  start: {q: [1.4, -2.2]}
  goal: {q: [0.9, -1.9]}
  duration: 2.0
  contact: {surface: {point: [0.0, 0.0], normal: [0.0, 1.0]}, stiffness: -5.0e4}
