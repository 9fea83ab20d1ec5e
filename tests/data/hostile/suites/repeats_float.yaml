# expect: repeats: expected a positive integer, got 1000000000\.0
name: repeats_float
repeats: 1e9
problems:
  - file: ../../../../problems/mass_spring_damper.yaml
