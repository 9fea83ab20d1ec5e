# expect: plan\.starts: expected 'auto', a count or a list of strategies, got True \(a YAML boolean
# YAML 1.1 reads `yes` as true; pydantic would take true as the count 1
model: {builtin: pendulum}
task: {start: {q: [0.0]}, goal: {q: [1.0]}, duration: 1.0}
plan: {starts: yes}
