# A tiny suite for the tests: two transcriptions at two mesh sizes on the mass-spring-damper,
# one case that raises (an invalid radau degree) and one that exceeds its time limit.
name: tiny
stage: plan
repeats: 1
warmup: 1
timeout_s: 60
grid:
  plan.method: [trapezoidal, hermite_simpson]
  plan.intervals: [10, 20]
problems:
  - file: ../../problems/mass_spring_damper.yaml
  - file: ../../problems/mass_spring_damper.yaml
    name: raises
    overrides: {plan.degree: 9}
    grid: {plan.method: [radau], plan.intervals: [10]}
  - file: ../../problems/mass_spring_damper.yaml
    name: too_slow
    timeout_s: 0.05
    grid: {plan.method: [trapezoidal], plan.intervals: [10]}
