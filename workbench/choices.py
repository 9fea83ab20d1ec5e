"""The names each extension point registers: the one list the problem file's choices and the
registries both read.

The schema (:mod:`workbench.problem.schema`) offers exactly these names as ``Literal``
choices, and each registry checks at import, with :func:`check_registry`, that its keys are
these names in this order (so adding a scheme, a solver, a retimer, a controller, a plot or a
check means adding its name here and its entry in the registry). This module imports
nothing, so the schema reads the names without loading CasADi schemes or matplotlib.

* ``plan.method``: :data:`PLAN_METHODS`, the schemes of
  :data:`workbench.plan.transcriptions.TRANSCRIPTIONS`;
* ``plan.solver``: :data:`PLAN_SOLVERS`, :data:`workbench.plan.solvers.SOLVERS`;
* ``retime.method``: :data:`RETIME_METHODS`, :data:`workbench.retime.methods.METHODS`;
* ``track.controller``: :data:`TRACK_CONTROLLERS`,
  :data:`workbench.track.controllers.CONTROLLERS`;
* ``report.plots``: :data:`PLOTS`, :data:`workbench.report.plots.PLOT_FUNCTIONS`;
* ``checks``: :data:`CHECKS`, :data:`workbench.checks.CHECKS` and the fields of
  :class:`~workbench.problem.schema.ChecksSpec` (besides ``press_settle``).
"""
from __future__ import annotations

from typing import Iterable

PLAN_METHODS = ("trapezoidal", "hermite_simpson", "radau", "multiple_shooting")
PLAN_SOLVERS = ("ipopt", "fatrop", "sqp")
RETIME_METHODS = ("toppra", "ocp")
TRACK_CONTROLLERS = ("pd", "computed_torque", "qp", "tvlqr", "mpc")
PLOTS = ("joints", "torques", "phase", "ee_path", "velocity_profile", "tracking", "ee_force",
         "clearance")
CHECKS = ("max_tracking_error", "max_final_error", "max_tau_ratio", "max_ee_force", "max_defect",
          "min_position_margin", "max_dq_ratio", "press_force_tolerance", "min_clearance")


def check_registry(key: str, registry: Iterable[str], names: tuple[str, ...]) -> None:
    """Raise ``RuntimeError`` unless ``registry``'s keys are ``names``, in order (``key`` is
    the problem file's key whose choices they are)."""
    keys = tuple(registry)
    if keys != names:
        raise RuntimeError(f"the registry of {key} has {list(keys)}, but workbench.choices "
                           f"lists {list(names)}: add or remove the name in both")
