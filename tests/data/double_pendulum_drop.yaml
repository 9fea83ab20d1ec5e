# The double pendulum of example-robot-data (robots/double_pendulum.urdf, unedited: its URDF
# gives no limits, so the problem does) falls from upright to hanging as fast as 85 % of a
# 1 N·m torque allows. The plan's knots put a point b − ε before each break b of the retime
# grid; before the retimer kept toppra's s̈ on those intervals, s̈ = Δx / 2ε there was the
# solver's tolerance over 10⁻⁸ and the dense check found τ 164 % over the limit. Leaving
# rest p' = 0, so s̈ is ~10⁴ on the first grid intervals (shorter than a sample period): the
# samples stored q̈ = 0 at t = 0 where d(q̇)/dt of their own velocities is −561, 1051 rad/s².
model: {urdf: robots/double_pendulum.urdf, tip: link2}
limits:
  q: {lower: -7.0, upper: 7.0}
  dq: {max: 10.0}
  tau: {max: 1.0}
task:
  start: {q: [0.0, 0.0], dq: [0.0, 0.0]}
  goal: {q: [3.14159, 0.0], dq: [0.0, 0.0]}
  duration: 4.0
  objective: {effort: 1.0}
plan: {method: hermite_simpson, intervals: 60}
retime: {path: plan, gridpoints: 400, constraints: [dq, tau], margin: 0.85}
track:
  trajectory: retimed
  controller: computed_torque
  rate: 1000
  gains: {kp: 400.0, kd: 40.0}
checks:
  max_tracking_error: 0.05
  max_tau_ratio: 1.0
  max_defect: 1.0e-6
