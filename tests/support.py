"""Helpers shared by the tests (importable as ``support``: pyproject puts tests/ on the path).

``make(**sections)`` builds a small problem mapping from :data:`BASE`; ``two_link(...)`` a
retime problem on a waypoint path; ``real_arms`` the robot-corpus harness of
benchmarks/real_arms.py (one definition of the corpus task for the tests and the benchmark).
"""
from __future__ import annotations

import copy
import importlib.util
from functools import lru_cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"

BASE = {"model": {"builtin": "two_link_planar"},
        "task": {"start": {"q": [0.0, 0.0]}, "goal": {"q": [1.0, 1.0]}, "duration": 2.0}}


# the planar two-link arm whose straight joint motion from q = (0, 0) to (1.6, 0) sweeps its
# links through a box (the plan-clearance and seed tests' problem; deep-copy before editing)
BOX_BLOCK = {"name": "block", "box": {"center": [1.0, 0.9], "size": [0.3, 0.3]}}
BOX_ARM = {"model": {"builtin": "two_link_planar",
                     "collision": {"radius": 0.05, "min_distance": 0.02}},
           "limits": {"tau": {"max": 60.0}},
           "task": {"start": {"q": [0.0, 0.0], "dq": [0, 0]},
                    "goal": {"q": [1.6, 0.0], "dq": [0, 0]},
                    "duration": 2.0, "obstacles": [BOX_BLOCK]},
           "plan": {"method": "hermite_simpson", "intervals": 30}}


def make(**sections) -> dict:
    """BASE with whole sections replaced (``task=...``) or merged (``task__goal={...}``)."""
    d = copy.deepcopy(BASE)
    for key, val in sections.items():
        node = d
        parts = key.split("__")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = val
    return d


def two_link(method="toppra", constraints=("dq", "ddq", "tau"), gridpoints=300, margin=1.0,
             limits=None, task=None, params=None):
    """A two-link retime problem on a waypoint path (start, one waypoint, goal)."""
    from workbench.problem import problem_from_dict
    lim = {"dq": {"max": [2.0, 3.0]}, "ddq": {"max": [8.0, 8.0]}, "tau": {"max": 30.0}}
    lim.update(limits or {})
    tk = {"start": {"q": [-0.5, 0.3], "dq": [0, 0]}, "goal": {"q": [1.5, -0.8], "dq": [0, 0]},
          "duration": 1.0, "waypoints": [{"t": 0.5, "q": [0.6, 0.4]}]}
    tk.update(task or {})
    model = {"builtin": "two_link_planar"}
    if params:
        model["params"] = params
    return problem_from_dict({
        "model": model, "limits": lim, "task": tk,
        "retime": {"method": method, "path": "waypoints", "gridpoints": gridpoints,
                   "constraints": list(constraints), "margin": margin}})


@lru_cache(maxsize=None)
def real_arms():
    """benchmarks/real_arms.py as a module."""
    spec = importlib.util.spec_from_file_location("real_arms", ROOT / "benchmarks" / "real_arms.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


#: the shipped example problems (problems/*.yaml, by stem)
EXAMPLES = sorted(p.stem for p in PROBLEMS.glob("*.yaml"))


def example_param(name: str):
    """``name`` as a pytest parameter in the xdist group ``example-<name>``: under
    ``--dist loadgroup`` every test that plans that example runs on one worker and
    :func:`example_plan` solves it once there."""
    import pytest
    return pytest.param(name, id=name, marks=pytest.mark.xdist_group(f"example-{name}"))


@lru_cache(maxsize=None)
def example_plan(name: str):
    """(problem, model, plan) of ``problems/<name>.yaml`` as shipped, planned once per
    process: tests/plan/test_plan.py, tests/run/test_checks.py and tests/retime/
    test_stage.py each read the same plan (arm3_min_time alone takes ~10 s). Read only."""
    import workbench as wb
    from workbench.plan import plan
    prob = wb.load_problem(PROBLEMS / f"{name}.yaml")
    model = prob.build_model()
    return prob, model, plan(prob, model=model)


def needs_compiler():
    """Skip the calling test where no C compiler is found (what codegen would run)."""
    import shutil

    import pytest

    from workbench.plan import compiled
    if compiled.compiler() is None or shutil.which(compiled.compiler()) is None:
        pytest.skip("no C compiler")
