# expect: track\.rate: track\.rate x \(?task duration.*over the limit 1,000,000 \(about .* [GT]B
model: {builtin: pendulum}
task: {start: {q: [0.0], dq: [0.0]}, goal: {q: [3.14159], dq: [0.0]}, duration: 2.0}
track: {rate: 1.0e9}
