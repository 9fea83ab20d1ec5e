"""One table of solver defaults, read by every adapter (in the style of python-control's
``config.defaults``): the planner's Ipopt / Fatrop / sqpmethod settings and the retime
OCP's Ipopt settings. A problem file's ``plan.options`` override the planner's entries
(checked against :mod:`workbench.problem.plan_options`); nothing else does.

Why these values:

- planner ``tol`` 1e-8: the collocation defects reach 1e-10 on every shipped example.
- MUMPS ``mumps_scaling`` 0 / ``mumps_permuting_scaling`` 0: MUMPS's own permuting and
  scaling passes (ICNTL 6, 8) cost ~10 % of a collocation solve and changed no iteration
  count in the tests and benchmarks (Ipopt's defaults are 77 and 7).
- ``mumps_pivot_order`` 2 (AMF) instead of MUMPS's automatic choice, which takes METIS on
  the larger collocation KKT systems whose ordering and fill cost more than they save.
- ``mumps_mem_percent`` 100 instead of Ipopt's 1000: the larger workspace is allocated and
  touched at every factorization; Ipopt enlarges it should MUMPS run short.
- retime OCP ``tol`` 1e-9: its objective (the motion time) is O(1) and its variables
  (path speeds squared) are O(1) to O(100); a tighter tolerance than the planner's keeps
  the retimed duration within 1e-6 of toppra's on the shipped paths.
"""
from __future__ import annotations

import copy

DEFAULTS: dict[str, dict] = {
    "plan.ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-8, "linear_solver": "mumps",
                   "mumps_scaling": 0, "mumps_permuting_scaling": 0, "mumps_pivot_order": 2,
                   "mumps_mem_percent": 100},
    "plan.fatrop": {"print_level": 0, "tol": 1e-8},
    "plan.sqp": {"tol_pr": 1e-8, "tol_du": 1e-8, "max_iter": 1000,
                 "convexify_strategy": "eigen-clip", "qpsol": "qrqp"},
    "plan.nlpsol": {"expand": True, "print_time": False},
    "retime.ocp.ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-9, "max_iter": 3000},
}


def defaults(name: str) -> dict:
    """A fresh copy of one entry of :data:`DEFAULTS` (callers may update it)."""
    return copy.deepcopy(DEFAULTS[name])
