# expect: plan\.options: option 'tol': expected a number in \(0, 0\.01\]
# a tolerance of 1e10 ends every solve at its first iterate as Solve_Succeeded
model: {builtin: pendulum}
task: {start: {q: [0.0]}, goal: {q: [1.0]}, duration: 1.0}
plan: {options: {tol: 1.0e10}}
