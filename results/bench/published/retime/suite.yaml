# Retimers against grid size: toppra (reachability analysis, a sequence of small LPs) and the
# path-following minimum-time OCP, on the planned path of two problems. Each case plans once
# (untimed), then times the retimer; `duration` is the motion time each one finds.
#   workbench bench problems/bench/retime.yaml
name: retime
description: >
  toppra vs the OCP retimer on the planned path, 50 ... 800 grid points, velocity and torque
  limits; median of 3 retimes after a warm-up.
stage: retime
repeats: 3
warmup: 1
repeat_budget_s: 3
timeout_s: 60
overrides: {retime.path: plan, retime.constraints: [dq, tau], retime.margin: 1.0}
grid:
  retime.method: [toppra, ocp]
  retime.gridpoints: [50, 100, 200, 400, 800]
compare: retime.method
scale: retime.gridpoints
metric: total_s             # the wall time a user waits (toppra: its LPs are a small part)
best: total_s
problems:
  - file: ../two_link_swingup.yaml
  - file: ../arm3_min_time.yaml
