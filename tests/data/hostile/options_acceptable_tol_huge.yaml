# expect: plan\.options: option 'acceptable_tol': expected a number in \(0, 0\.01\]
model: {builtin: pendulum}
task: {start: {q: [0.0]}, goal: {q: [1.0]}, duration: 1.0}
plan: {options: {acceptable_tol: 1.0e10, acceptable_iter: 1}}
