# expect: task\.objective\.effort: each number must be within \+-1e\+06, got 1e\+300
model: {builtin: two_link_planar}
task: {start: {q: [0.0, 0.0]}, goal: {q: [1.0, 1.0]}, duration: 2.0, objective: {effort: 1.0e300}}
