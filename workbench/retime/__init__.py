"""The retime stage: the fastest time law s(t) along a fixed geometric path.

    r = retime(problem, path=plan.trajectory)      # problem.retime: method, path, gridpoints, ...
    r.trajectory        # Trajectory sampled at `rate` (q, dq, ddq, tau = actuator inputs)
    r.duration, r.phase, r.max_violation, r.stats

Along q = p(s) every limit is linear in (u = s̈, x = ṡ²):  |p'_j| ṡ ≤ v_j,
|p'_j u + p''_j x| ≤ a_j,  |a(s) u + b(s) x + c(s)| ≤ τ_max  (the path dynamics, from the
model's inverse dynamics with the tool force), each limit × ``margin``.  Two methods solve
the same discrete problem (see :data:`METHODS`):

* ``toppra``: TOPP-RA (Pham & Pham 2018): controllable sets backwards, a greedy forward pass;
* ``ocp``: a CasADi/Ipopt NLP in (s, ṡ, s̈), which also takes jerk limits (rest ends at
  s̈ = 0 through a phase of constant jerk); with jerk limits on a straight joint-space line,
  ruckig's exact one-axis optimum instead (:mod:`.line`).

The trajectory follows the constant-acceleration time law (or, with jerk limits, the C¹ one)
exactly in q and q̇; its q̈ is the mean over the neighbouring samples (the derivative of the
stored q̇) and τ the inverse dynamics of those.  The stage re-evaluates every limit on
samples 10× denser than the grid and on the stored ones (``max_violation``), because the
grid alone does not show what happens between its points; where a limit is exceeded by
more than 1 % it adds grid points inside the offending intervals, then backs the limit off
there, and solves again (bounded passes); what is left is ``Retimed.dense_excess``.

Modules: :mod:`.stage` (``retime``, ``Retimed``), :mod:`.methods` (the method table),
:mod:`.toppra_method` (the only importer of toppra), :mod:`.ocp_method`, :mod:`.jerk` (the
OCP's jerk rows, the grid at rest ends), :mod:`.line` (straight lines by ruckig, its only
importer), :mod:`.path`, :mod:`.dynamics` (the model's Functions along a path),
:mod:`.constraints` (the limits on the grid), :mod:`.feasible` (the speeds each grid point
admits), :mod:`.timelaw`, :mod:`.samples` (the motion at given times, its limit ratios).
"""

# the public names are __all__; the others were importable from here before the stage moved
# to .stage, and stay so
from .constraints import (PathConstraints, active_names, build_constraints, check_positions,
                          describe_point, position_overshoot)
from .dynamics import actuation_inverse, eval_piecewise_motion, eval_tau_gen
from .feasible import feasible_sets, raise_if_infeasible
from .jerk import JERK_FRACTIONS
from .methods import METHODS
from .path import GeometricPath, QuinticPath, SplinePath, TrajectoryPath, end_speeds, task_force_fn, waypoint_path
from .stage import DENSE_FACTOR, Retimed, retime
from .timelaw import TimeLaw, check_times, joint_motion

__all__ = ["retime", "Retimed", "METHODS", "GeometricPath", "QuinticPath", "TrajectoryPath", "SplinePath",
           "TimeLaw", "DENSE_FACTOR"]
