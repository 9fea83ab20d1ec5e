# expect: track\.gains\.kp: gains must be >= 0
model: {builtin: pendulum}
task: {start: {q: [0.0], dq: [0.0]}, goal: {q: [3.14159], dq: [0.0]}, duration: 2.0}
track: {controller: pd, gains: {kp: -400}}
