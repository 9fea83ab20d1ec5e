# Two commands a new user needs: `make demo` and `make test`. Both set themselves up.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DEMO ?= problems/two_link_swingup.yaml

.PHONY: demo test test-slow test-all bench install clean

$(STAMP): pyproject.toml
	@echo "workbench: first use: creating $(VENV) and installing the project and its dependencies"
	@echo "workbench: (casadi, pinocchio, coal, toppra, osqp, matplotlib, dask; about 1-2 min, once)"
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test,dask]"
	touch $(STAMP)
	@echo "workbench: installed in $(VENV); next time this step is skipped"

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/workbench run $(DEMO)

# the everyday tier: everything but the tests marked slow (the robot corpus end to end, the
# seeded collision scenes, the peer tools, the longest bench and sweep runs)
test: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 -m "not slow" tests

# the slow tier alone; CI (.ci/run) runs both tiers
test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 -m slow tests

test-all: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 tests

bench: $(STAMP)
	$(BIN)/python benchmarks/plan_bench.py

clean:
	rm -rf $(VENV) build *.egg-info
