# expect: task\.contact\.damping: damping must be >= 0 .*got -1
model: {builtin: two_link_planar}
task:
  start: {q: [1.4, -2.2]}
  goal: {q: [0.9, -1.9]}
  duration: 2.0
  contact: {surface: {point: [0.0, 0.0], normal: [0.0, 1.0]}, damping: -1.0}
