# a problem with terminal escapes in names (an obstacle, OSC retitle + clear screen): valid,
# so `validate` and `model` print it, with the control bytes escaped (test_hostile.py)
model: {builtin: two_link_planar, collision: {radius: 0.05, min_distance: 0.02}}
task:
  start: {q: [0.0, 0.0]}
  goal: {q: [1.6, 0.0]}
  duration: 2.0
  obstacles: [{name: "ball\e]0;pwned\a\e[2J", circle: {center: [1.0, 0.9], radius: 0.1}}]
