# expect: model\.lagrangian\.potential: the potential energy V\(q\) is (NaN|infinite) at q = 
model:
  lagrangian:
    coordinates: [x]
    kinetic: "0.5*dx^2"
    potential: "log(x)"
task: {start: {q: [0.0], dq: [0.0]}, goal: {q: [1.0], dq: [0.0]}, duration: 2.0}
