# The double pendulum of example-robot-data (robots/double_pendulum.urdf, unedited; limits
# from the problem) swings up from hanging to upright, rest to rest, as fast as 85 % of a
# 1 N·m torque allows, on a coarse retime grid (100 points). Before the retimer refined its
# grid where the dense check finds an excess, τ exceeded 0.85 N·m between grid points by
# 4.6 %, and pinocchio's inverse dynamics of the stored (q, q̇, d(q̇)/dt) by 4.5 %.
model: {urdf: robots/double_pendulum.urdf, tip: link2}
limits:
  q: {lower: -7.0, upper: 7.0}
  dq: {max: 10.0}
  tau: {max: 1.0}
task:
  start: {q: [3.14159, 0.0], dq: [0.0, 0.0]}
  goal: {q: [0.0, 0.0], dq: [0.0, 0.0]}
  duration: 4.0
  objective: {effort: 1.0}
plan: {method: hermite_simpson, intervals: 30}
retime: {path: plan, gridpoints: 100, constraints: [dq, tau], margin: 0.85}
track:
  trajectory: retimed
  controller: computed_torque
  rate: 1000
  gains: {kp: 400.0, kd: 40.0}
checks:
  max_tracking_error: 0.05
  max_tau_ratio: 1.0
  max_defect: 1.0e-6
