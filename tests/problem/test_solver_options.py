"""Every solver option a problem file may set (workbench/problem/plan_options.py) is one the
installed solver takes: each Fatrop option is solved with once, on a small problem (an
option Ipopt has and Fatrop has not is refused at load, naming the key); sqpmethod's are
the ones CasADi documents. (Ipopt checks its own when the solver is built: a wrong one is
a ConfigError there.)"""
from __future__ import annotations

import pytest

from workbench.errors import ConfigError
from workbench.plan import plan
from workbench.problem import problem_from_dict
from workbench.problem.plan_options import FATROP

VALUES = {"tol": 1e-8, "max_iter": 200, "tol_acceptable": 1e-6, "acceptable_iter": 15,
          "constr_viol_tol": 1e-6, "print_level": 0, "mu_init": 0.1, "bound_push": 0.01,
          "bound_frac": 0.01, "max_soc": 4, "linsol_it_ref": True, "linsol_lu_fact_tol": 1e-5,
          "structure_detection": "manual", "convexify_strategy": "regularize",
          "convexify_margin": 1e-4}


def _problem(**options):
    return problem_from_dict({
        "model": {"builtin": "mass_spring_damper"},
        "limits": {"tau": {"max": 60.0}},
        "task": {"start": {"q": [0.0], "dq": [0.0]}, "goal": {"q": [1.0], "dq": [0.0]},
                 "duration": 2.0, "objective": {"effort": 1.0}},
        "plan": {"method": "hermite_simpson", "intervals": 10, "solver": "fatrop",
                 "options": options}})


def test_every_allowed_option_has_a_value_here():
    assert set(VALUES) == set(FATROP)


@pytest.mark.parametrize("name", sorted(FATROP))
def test_fatrop_takes_every_allowed_option(name):
    p = plan(_problem(**{name: VALUES[name]}))
    assert p.success or name == "convexify_strategy", (name, p.status)


@pytest.mark.parametrize("name", ["acceptable_tol", "iterative_refinement", "kappa_d",
                                  "warm_start_init_point"])
def test_an_ipopt_only_option_is_refused_at_load(name):
    with pytest.raises(ConfigError, match=name) as exc:
        _problem(**{name: 1e-6 if name in ("acceptable_tol", "kappa_d") else True})
    assert str(exc.value).startswith("plan.options") and "fatrop" in str(exc.value)


def test_every_allowed_sqpmethod_option_is_one_casadi_documents():
    """sqpmethod's options are CasADi's own: the allow-list names only documented ones (it
    had so_corr, which this CasADi calls second_order_corrections: a file validated, then
    the solver's build refused it)."""
    import re

    import casadi as ca

    from workbench.problem.plan_options import SQP
    doc = ca.doc_nlpsol("sqpmethod")
    names = set(re.findall(r"^\| ([a-z_0-9]+) +\| OT_", doc, re.M))
    generic = {"error_on_fail", "tol"}          # Nlpsol's own, taken by every plugin
    assert names and set(SQP) - names <= generic, sorted(set(SQP) - names - generic)


def test_sqpmethod_takes_second_order_corrections():
    p = plan(problem_from_dict({**_problem().raw, "plan": {
        "method": "hermite_simpson", "intervals": 10, "solver": "sqp",
        "options": {"second_order_corrections": True}}}))
    assert p.success, p.status
