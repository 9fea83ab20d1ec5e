"""The problem file: schema, YAML reading, overrides, loading and resolution against the model.

    from workbench.problem import load_problem
    problem = load_problem("problems/two_link_swingup.yaml", {"plan.intervals": "200"})

After loading, every per-joint list is broadcast to its full length (nq, or nu for ``tau``),
and ``problem.bounds`` holds the resolved :class:`~workbench.models.model.Limits` (model
defaults, e.g. from the URDF, overridden by the ``limits:`` section).

:mod:`.yaml_io` parses YAML (1.2 numbers: ``5.0e4`` is a float), :mod:`.overrides` applies
``--set`` keys, :mod:`.schema` is the pydantic schema (field types in
:mod:`workbench.fields`, the ``model:`` section in :mod:`workbench.models.spec`),
:mod:`.load` reads and validates, :mod:`.resolve` merges the limits and checks the file
against the model.
"""
from .load import load_problem, problem_from_dict
from .overrides import apply_overrides, parse_set_args
from .resolve import build_model_cached
from .schema import (PLOTS, Ball, Bounds, ChecksSpec, Contact, EELoad, FreeDuration, Gains,
                     LagrangianSpec, LimitsSpec, MaxLimit, ModelError, ModelSpec, Noise,
                     Objective, Obstacle, Payload, PlanSpec, Press, Problem, Refine, ReportSpec,
                     RetimeSpec, ScalarMax, State, Surface, Task, TrackSpec, Waypoint)
from .yaml_io import yaml_load

__all__ = ["Problem", "load_problem", "problem_from_dict", "apply_overrides", "parse_set_args",
           "yaml_load", "build_model_cached", "PLOTS", "Ball", "Bounds", "ChecksSpec", "Contact",
           "EELoad", "FreeDuration", "Gains", "LagrangianSpec", "LimitsSpec", "MaxLimit",
           "ModelError", "ModelSpec", "Noise", "Objective", "Obstacle", "Payload", "PlanSpec",
           "Press", "Refine", "ReportSpec", "RetimeSpec", "ScalarMax", "State", "Surface",
           "Task", "TrackSpec", "Waypoint"]
