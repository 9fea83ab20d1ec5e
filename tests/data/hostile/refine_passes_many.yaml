# expect: plan\.refine\.max_passes.*over the limit 10
model: {builtin: pendulum}
task: {start: {q: [0.0], dq: [0.0]}, goal: {q: [3.14159], dq: [0.0]}, duration: 2.0}
plan: {intervals: 10, refine: {max_passes: 100}}
