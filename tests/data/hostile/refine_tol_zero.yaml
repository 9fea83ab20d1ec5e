# expect: plan\.refine\.tol: tol must be > 0
model: {builtin: pendulum}
task: {start: {q: [0.0], dq: [0.0]}, goal: {q: [3.14159], dq: [0.0]}, duration: 2.0}
plan: {intervals: 10, refine: {tol: 0}}
