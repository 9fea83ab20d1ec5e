# expect: warmup: expected at most 100, got 100,000
name: warmup_huge
warmup: 100000
problems:
  - file: ../../../../problems/mass_spring_damper.yaml
