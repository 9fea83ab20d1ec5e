# expect: plan.options.*'hsllib' is refused
model: {builtin: pendulum}
task: {start: {q: [0.0], dq: [0.0]}, goal: {q: [3.14159], dq: [0.0]}, duration: 2.0, objective: {effort: 1.0}}
plan: {intervals: 10, options: {hsllib: /tmp/evil.so}}
