# expect: task\.start\.q.*alias bomb.*yaml\.nodes.*--allow-large
model: {builtin: pendulum}
task:
  duration: 2.0
  goal: {q: [3.14159], dq: [0.0]}
  start:
    dq: [0.0]
    q:
      - &l0 [0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0]
      - &l1 [*l0,*l0,*l0,*l0,*l0,*l0,*l0,*l0,*l0,*l0]
      - &l2 [*l1,*l1,*l1,*l1,*l1,*l1,*l1,*l1,*l1,*l1]
      - &l3 [*l2,*l2,*l2,*l2,*l2,*l2,*l2,*l2,*l2,*l2]
      - &l4 [*l3,*l3,*l3,*l3,*l3,*l3,*l3,*l3,*l3,*l3]
      - &l5 [*l4,*l4,*l4,*l4,*l4,*l4,*l4,*l4,*l4,*l4]
