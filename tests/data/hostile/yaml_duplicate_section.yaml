# expect: duplicate key 'task' \(lines 3 and 4\)
model: {builtin: pendulum}
task: {start: {q: [0.0], dq: [0.0]}, goal: {q: [3.14159], dq: [0.0]}, duration: 2.0}
task: {duration: 5.0}
