# Whole-arm collision avoidance with self-collision (issue 17): the UR5, mounted beside a
# table, moves its tool from above the table to below the table's near edge. A straight
# joint-space motion drives the forearm through the table's edge; the plan keeps every link
# 1 cm clear of the table and of the other links (non-adjacent pairs). Link geometry: the
# URDF's collision meshes when example-robot-data is installed, otherwise capsules along the
# links (radius model.collision.radius).
model:
  urdf: ../../robots/ur5_robot.urdf
  tip: ee_link
  collision:
    self: true
    min_distance: 0.01
    radius: 0.05
task:
  start: {q: [0.5, -1.0, 1.6, -2.2, -1.57, 0.0], dq: 0.0}
  goal: {q: [-0.681, 0.031, 1.782, -1.253, -1.566, 0.0], dq: 0.0}   # upper arm mesh 18 mm above the table
  duration: 3.0
  objective: {effort: 1.0}
  obstacles:
    - {name: table, box: {center: [0.75, 0.0, -0.2], size: [0.6, 1.4, 0.4]}}
plan: {method: hermite_simpson, intervals: 30}
retime: {path: plan, constraints: [dq, tau], margin: 0.85}
track:
  trajectory: retimed
  controller: computed_torque
  rate: 1000
  gains: {kp: 400.0, kd: 40.0}
checks:
  max_tracking_error: 0.02
  max_tau_ratio: 1.0
  max_defect: 1.0e-6
  min_position_margin: 0.0
  max_dq_ratio: 1.0
  min_clearance: 0.01          # m, the design margin (model.collision.min_distance)
report:
  plots: [joints, torques, ee_path, tracking, clearance]
