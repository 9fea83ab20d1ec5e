# expect: plan\.intervals.*100,000 is over the limit 5,000 \(about 3\.5 GB.*--allow-large
model: {builtin: pendulum}
task: {start: {q: [0.0], dq: [0.0]}, goal: {q: [3.14159], dq: [0.0]}, duration: 2.0}
plan: {intervals: 100000}
