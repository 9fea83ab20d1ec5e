# expect: retime: retime needs every joint driven.*underactuated
model: {builtin: acrobot}
task: {start: {q: [0.0, 0.0], dq: [0.0, 0.0]}, goal: {q: [3.14159, 0.0], dq: [0.0, 0.0]}, duration: 4.0, objective: {effort: 1.0}}
plan: {intervals: 10}
retime: {path: plan, constraints: [dq]}
