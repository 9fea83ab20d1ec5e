# expect: retime\.gridpoints.*over the limit 10,000
model: {builtin: pendulum}
task: {start: {q: [0.0], dq: [0.0]}, goal: {q: [3.14159], dq: [0.0]}, duration: 2.0}
retime: {gridpoints: 100000}
