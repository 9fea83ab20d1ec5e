# The four transcriptions at N = 25 ... 400 intervals, with explicit (q'' = M^-1 (...)) and
# implicit (M q'' + C q' + g = tau as constraints) dynamics, Ipopt. The slope of solve time
# against N on log-log axes is the figure to read (a banded KKT system: about 1).
#   workbench bench problems/bench/transcriptions.yaml
name: transcriptions
description: >
  trapezoidal, Hermite-Simpson, Radau (degree 3) and multiple shooting (RK4, 4 substeps) at
  N = 25 ... 400, explicit and implicit dynamics, Ipopt with MUMPS, on the two-link
  swing-up; median of up to 3 solves after a warm-up (fewer once they took 3 s), 60 s per
  case.
stage: plan
repeats: 3
warmup: 1
repeat_budget_s: 3
timeout_s: 60
overrides: {plan.solver: ipopt}
grid:
  plan.method: [trapezoidal, hermite_simpson, radau, multiple_shooting]
  plan.dynamics: [explicit, implicit]
  plan.intervals: [25, 50, 100, 200, 400]
compare: plan.method
scale: plan.intervals
problems:
  - file: ../two_link_swingup.yaml
