"""Track: replay a plan (or the retimed trajectory) on a simulated plant with a controller.

    from workbench.track import track, Tracked, CONTROLLERS
    tracked = track(problem, reference)   # Tracked: .trajectory (per tick), .stats
    tracked.trajectory.f_ee, tracked.trajectory.f_ee_hat   # true tool force and its Jᵀ read-back

Controllers (a registry, ``track.controller``): ``pd``, ``computed_torque``, ``qp`` (OSQP,
force limit enforced through Jᵀ), ``tvlqr`` (underactuated models), ``mpc`` (a receding-
horizon QP on the plan's dynamics, :mod:`workbench.track.mpc`).
"""
from .base import Controller
from .controllers import CONTROLLERS, PD, ComputedTorque
from .qp import QPTracker, force_polytope
from .simulate import (Plant, Surface, TickReference, TrackContext, Tracked,
                       estimate_tool_force, plant_model, tick_reference, track)
from .tvlqr import TVLQR
from .mpc import MPCTracker

__all__ = ["track", "Tracked", "CONTROLLERS", "Controller", "PD", "ComputedTorque",
           "QPTracker", "TVLQR", "MPCTracker", "Plant", "Surface", "TickReference", "TrackContext",
           "estimate_tool_force", "plant_model", "tick_reference", "force_polytope"]
