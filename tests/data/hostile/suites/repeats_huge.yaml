# expect: repeats: expected at most 1,000, got 1,000,000,000
name: repeats_huge
repeats: 1000000000
problems:
  - file: ../../../../problems/mass_spring_damper.yaml
