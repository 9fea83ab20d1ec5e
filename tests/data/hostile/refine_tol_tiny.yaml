# expect: plan\.refine\.tol.*under the limit 1e-12.*WORKBENCH_LIMIT_REFINE_TOL
model: {builtin: pendulum}
task: {start: {q: [0.0], dq: [0.0]}, goal: {q: [3.14159], dq: [0.0]}, duration: 2.0}
plan: {intervals: 10, refine: {tol: 1.0e-300}}
