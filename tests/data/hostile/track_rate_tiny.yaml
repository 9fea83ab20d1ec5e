# expect: track\.rate: 1e-06 Hz gives .* samples.*at least 10
model: {builtin: pendulum}
task: {start: {q: [0.0], dq: [0.0]}, goal: {q: [3.14159], dq: [0.0]}, duration: 2.0}
track: {rate: 1.0e-6}
