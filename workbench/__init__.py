"""workbench: trajectory optimization and control design for robot manipulators.

    import workbench as wb
    problem = wb.load_problem("problems/two_link_swingup.yaml")
    result = wb.run(problem)
"""
import logging

from .errors import ConfigError, ExpressionError, SolverError, WorkbenchError
from .models import Limits, Model, build_model, from_energies
from .problem import Problem, load_problem
from .trajectory import Trajectory

__version__ = "0.1.0"

logging.getLogger(__name__).addHandler(logging.NullHandler())


def run(problem, **kwargs):
    """Run every stage the problem names; see :func:`workbench.pipeline.run`."""
    from .pipeline import run as _run
    return _run(problem, **kwargs)


__all__ = ["ConfigError", "ExpressionError", "SolverError", "WorkbenchError", "Limits", "Model",
           "build_model", "from_energies", "Problem", "load_problem", "Trajectory", "run",
           "__version__"]
