# The plain CasADi script's problem (benchmarks/plain_casadi_hs.py): the two-link arm (both
# joints driven, m = l = 1, rod inertias) from hanging at rest to upright at rest in T = 2 s,
# |tau| <= 20, minimum effort, Hermite-Simpson N = 100, Ipopt tol 1e-8. The peer suite
# (peers.yaml) solves it with the workbench and each peer.
model: {builtin: two_link_planar}
limits:
  tau: {max: 20.0}
task:
  start: {q: [-1.5707963267948966, 0.0], dq: [0.0, 0.0]}
  goal: {q: [1.5707963267948966, 0.0], dq: [0.0, 0.0]}
  duration: 2.0
  objective: {effort: 1.0}
plan: {method: hermite_simpson, intervals: 100, starts: [rest], options: {tol: 1.0e-8}}
