# Whole-arm collision avoidance (issue 17): the Panda reaches from one side of a divider
# wall into an open box on the other side, keeping every link 1 cm clear of the wall, the
# box's walls and the table. A straight joint-space motion between the two configurations sweeps
# the hand through the wall; the plan goes over it. Link geometry: the URDF's collision
# meshes when example-robot-data is installed (a capsule fitted to each mesh), otherwise
# capsules along the links (radius model.collision.radius), with the overrides below.
model:
  urdf: ../../robots/panda.urdf
  tip: panda_hand_tcp
  lock: {panda_finger_joint1: 0.0, panda_finger_joint2: 0.0}
  collision:
    min_distance: 0.01
    self: false                # the UR5 example keeps its links apart too
    radius: 0.06
    links:
      panda_link0: {capsule: {radius: 0.07, a: [0.0, 0.0, 0.08], b: [0.0, 0.0, 0.25]}}
      panda_link1: {capsule: {radius: 0.07, a: [0.0, 0.0, -0.19], b: [0.0, 0.0, 0.0]}}
      panda_leftfinger: {sphere: {radius: 0.045, center: [0.0, 0.0122, 0.0217]}}    # encloses
      panda_rightfinger: {sphere: {radius: 0.045, center: [0.0, -0.0122, 0.0217]}}  # its boxes
task:
  start: {q: [0.9, 0.5, 0.0, -2.0, 0.0, 2.5, 0.785], dq: 0.0}
  goal: {q: [-0.9, 0.5, 0.0, -2.0, 0.0, 2.5, 0.785], dq: 0.0}     # the tool 10 cm deep in the box
  duration: 3.0
  objective: {effort: 1.0}
  obstacles:
    - {name: divider, box: {center: [0.5, 0.0, 0.2], size: [0.4, 0.03, 0.4]}}
    - {name: box wall +x, box: {center: [0.508, -0.476, 0.07], size: [0.02, 0.28, 0.14]}}
    - {name: box wall -x, box: {center: [0.248, -0.476, 0.07], size: [0.02, 0.28, 0.14]}}
    - {name: box wall +y, box: {center: [0.378, -0.346, 0.07], size: [0.28, 0.02, 0.14]}}
    - {name: box wall -y, box: {center: [0.378, -0.606, 0.07], size: [0.28, 0.02, 0.14]}}
    - {name: table, half_space: {point: [0.0, 0.0, 0.0], normal: [0.0, 0.0, 1.0]}}
plan: {method: hermite_simpson, intervals: 20}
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
  plots: [joints, torques, ee_path, tracking]
