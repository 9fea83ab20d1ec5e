# The workbench beside a plain CasADi Opti script and the tools a user would pick instead,
# on the same optimal control problems, from the same guess (q linear, dq = 0, tau = 0),
# with the same optimum checked (objective within 1 % of the workbench's):
#   pip install -e ".[peers]"          # rockit, and drake where its wheel exists
#   workbench bench problems/bench/peers.yaml --jobs 1
# A peer whose package is not installed is skipped with one line saying which to install.
name: peers
description: >
  The workbench (plan(), whole call less its build; the default implicit form and the
  explicit one), a plain CasADi Opti Hermite-Simpson
  script, rockit (multiple shooting RK4, direct collocation Legendre 3) and Drake's
  DirectCollocation on a MultibodyPlant, all with Ipopt (MUMPS, exact Hessian, tol 1e-8);
  median of up to 5 solves after a warm-up on a problem built once. Run it with --jobs 1
  for timings.
stage: peers
repeats: 5
warmup: 1
repeat_budget_s: 10
timeout_s: 300
grid:
  bench.peer: [workbench, workbench_explicit, plain_casadi, rockit_ms, rockit_dc, drake_dircol]
compare: bench.peer
problems:
  - file: two_link_peers.yaml
    name: two_link_hs100
