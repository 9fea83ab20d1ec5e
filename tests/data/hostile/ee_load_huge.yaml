# expect: task\.ee_load: force: each number must be within \+-1e\+06 N
model: {builtin: two_link_planar}
task: {start: {q: [0.0, 0.0]}, goal: {q: [1.0, 1.0]}, duration: 2.0, ee_load: {force: [1.0e300, 0.0]}}
