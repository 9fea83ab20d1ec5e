# expect: model\.lagrangian\.kinetic: negative kinetic energy: M\(q\) is not positive definite at q = \[.*\] \(eigenvalue -
model:
  lagrangian:
    coordinates: [x]
    kinetic: "-0.5*dx^2"
    potential: "0.5*x^2"
task: {start: {q: [0.0], dq: [0.0]}, goal: {q: [1.0], dq: [0.0]}, duration: 2.0}
