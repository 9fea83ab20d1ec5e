# expect: problems\[1\]\.file: .*includes_itself\.yaml is a bench suite, not a problem file
name: includes_a_suite
problems:
  - file: ../../../../problems/mass_spring_damper.yaml
  - file: includes_itself.yaml
