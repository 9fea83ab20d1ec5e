# expect: task\.obstacles\[0\]\.box\.rpy: each number must be within \+-100 rad, got 1e\+06
model: {urdf: ../collision/arm.urdf, tip: tcp, base: mount}
task: {duration: 2.0, obstacles: [{box: {center: [1.0, 0.0, 0.0], size: [0.1, 0.1, 0.1], rpy: [1.0e6, 0.0, 0.0]}}]}
