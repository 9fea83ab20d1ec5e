# expect: problems\[0\]\.file: names the suite file itself
name: includes_itself
problems:
  - file: includes_itself.yaml
