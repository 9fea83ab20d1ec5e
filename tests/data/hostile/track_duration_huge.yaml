# expect: task\.duration: track\.rate x \(task duration \+ settle\) = 1000 Hz x \(?1e\+07.*over the limit
model: {builtin: pendulum}
task: {start: {q: [0.0], dq: [0.0]}, goal: {q: [3.14159], dq: [0.0]}, duration: 1.0e7}
track: {rate: 1000}
