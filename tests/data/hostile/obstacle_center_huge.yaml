# expect: task\.obstacles\[0\]\.circle\.center: each number must be within \+-1e\+06, got 1e\+300
model: {builtin: two_link_planar}
task: {start: {q: [0.0, 0.0]}, goal: {q: [1.0, 1.0]}, duration: 2.0, obstacles: [{circle: {center: [1.0e300, 0.0], radius: 0.1}}]}
