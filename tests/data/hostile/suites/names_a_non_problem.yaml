# expect: problems\[0\]\.file: .*not_a_problem\.yaml is not a problem file
# a file of another kind (here a password-file look-alike): refused at load, not run and
# recorded case by case, and none of its lines echoed
name: names_a_non_problem
problems:
  - file: ../not_a_problem.yaml
