# expect: track: gains\.kp must be > 0 for computed_torque
model: {builtin: pendulum}
task: {start: {q: [0.0], dq: [0.0]}, goal: {q: [3.14159], dq: [0.0]}, duration: 2.0}
track: {controller: computed_torque, gains: {kp: 0}}
