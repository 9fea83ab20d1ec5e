# Model-predictive tracking under a push (issue 28): the Panda (7 joints, fingers locked)
# moves rest to rest along the joint-space line through its midpoint, retimed to half the
# speed and torque its motors allow. The plant's links are 20 % heavier than the
# controller's model, and a 40 N push down on the tool for 0.1 s hits it mid-motion (felt by
# the plant only). The MPC tracker solves a QP over 0.5 s of the model's dynamics at 100 Hz
# (the plant at 1 kHz, the torque held between MPC ticks), the torque limits hard in it, the
# position and speed limits soft, and brings the arm back onto the reference inside every
# limit (computed torque with the default gains: 0.08 rad off during the push).
model:
  urdf: ../robots/panda.urdf
  tip: panda_hand_tcp
  lock: {panda_finger_joint1: 0.0, panda_finger_joint2: 0.0}
task:
  start: {q: [0.0, -0.6, 0.0, -2.2, 0.0, 1.6, 0.8], dq: 0.0}
  goal: {q: [0.8, -0.2, 0.4, -1.6, 0.3, 1.9, 0.2], dq: 0.0}
  duration: 2.0
  waypoints:                   # the joint-space line's midpoint
    - {t: 1.0, q: [0.4, -0.4, 0.2, -1.9, 0.15, 1.75, 0.5]}
  objective: {effort: 1.0}
plan: {method: hermite_simpson, intervals: 20}
# the path through start, midpoint and goal (the effort plan swings the wrist at its speed
# limits), at the fastest timing within half of each speed and torque limit
retime: {path: waypoints, constraints: [dq, tau], margin: 0.5}
track:
  trajectory: retimed
  controller: mpc
  rate: 1000
  model_error: {mass_scale: 1.2}
  disturbance: {start: 0.3, duration: 0.1, force: [0.0, 0.0, -40.0]}   # N, world z down
  mpc:
    rate: 100                  # Hz: a QP every 10 plant ticks
    horizon: 0.5               # s, in 25 intervals of 20 ms
    weights: {q: 1.0e+4}       # stiffer than the default 100: the heavier links leave 3 mrad, not 20
checks:
  max_tracking_error: 0.05     # rad, through the push
  max_final_error: 0.01        # rad, at the end of track.settle (no integral action: the
                               # heavier links' gravity leaves a few mrad)
  max_tau_ratio: 1.0
  max_dq_ratio: 1.0
  min_position_margin: 0.0
  max_defect: 1.0e-6
report:
  plots: [joints, torques, tracking]
