# expect: task\.obstacles\[0\]\.half_space\.normal: each number must be within \+-1e\+06, got 1e\+308
model: {builtin: two_link_planar}
task: {start: {q: [0.0, 0.0]}, goal: {q: [1.0, 1.0]}, duration: 2.0, obstacles: [{half_space: {point: [0.0, -1.0], normal: [0.0, 1.0e308]}}]}
