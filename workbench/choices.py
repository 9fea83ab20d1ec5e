"""The names each extension point registers: the one list the problem file's choices and the
registries both read.

The schema (:mod:`workbench.problem.schema`) offers exactly these names as ``Literal``
choices, and each registry checks at import, with :func:`check_registry`, that its keys are
these names in this order (so adding a scheme, a solver, a retimer, a controller, a plot or a
check means adding its name here and its entry in the registry). This module imports
nothing, so the schema reads the names without loading CasADi schemes or matplotlib.

=====================  ==========================================  ==========================
key                    registry                                    names
=====================  ==========================================  ==========================
``plan.method``        :data:`workbench.plan.transcriptions.TRANSCRIPTIONS`  :data:`PLAN_METHODS`
``plan.solver``        :data:`workbench.plan.solvers.SOLVERS`      :data:`PLAN_SOLVERS`
``retime.method``      :data:`workbench.retime.methods.METHODS`    :data:`RETIME_METHODS`
``track.controller``   :data:`workbench.track.controllers.CONTROLLERS`  :data:`TRACK_CONTROLLERS`
``report.plots``       :data:`workbench.report.plots.PLOT_FUNCTIONS`  :data:`PLOTS`
``checks``             :data:`workbench.checks.CHECKS`, the fields of ``ChecksSpec``  :data:`CHECKS`
=====================  ==========================================  ==========================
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
