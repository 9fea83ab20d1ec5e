# NLP solvers on the same transcription: Ipopt (interior point, MUMPS), Fatrop (interior
# point for OCPs, given the stage structure of the transcription) and
# CasADi's SQP method (exact Hessian clipped convex, qrqp), on the five shipped problems at 50 intervals. A solver that
# does not finish within the time limit is recorded as a timeout (a failure in the profile);
# SQP on arm3 does so by design (its `expect` entry), which `bench` reports as expected.
#   workbench bench problems/bench/solvers.yaml
name: solvers
description: >
  Ipopt vs Fatrop vs SQP (CasADi sqpmethod) on the five shipped problems, Hermite-Simpson,
  implicit dynamics, 50 intervals; median of up to 3 solves after a warm-up (fewer once
  they took 3 s), 60 s per case.
stage: plan
repeats: 3
warmup: 1
repeat_budget_s: 3
timeout_s: 60
overrides: {plan.method: hermite_simpson, plan.dynamics: implicit}
grid:
  plan.solver: [ipopt, fatrop, sqp]
  plan.intervals: [50]
compare: plan.solver
problems:
  - file: ../mass_spring_damper.yaml
  - file: ../two_link_swingup.yaml
  - file: ../cart_pole_swingup.yaml
  - file: ../two_link_press.yaml
  - file: ../arm3_min_time.yaml
    # kept in the grid: the timeout is the profile's failure for SQP, the point of the suite
    expect:
      - plan.solver: sqp
        status: timeout
        why: >-
          CasADi's SQP (a qrqp QP per step) does not finish arm3's minimum-time NLP (1213
          variables, 1881 rows) within the 60 s limit; it counts as a failure in the profile
