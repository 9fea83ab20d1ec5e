# expect: model\.params\.g: expected finite numbers
model: {builtin: pendulum, params: {g: .inf}}
task: {start: {q: [0.0], dq: [0.0]}, goal: {q: [3.14159], dq: [0.0]}, duration: 2.0}
