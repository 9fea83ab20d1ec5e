"""Plan: direct collocation on the standard-form dynamics (CasADi + Ipopt).

    from workbench.plan import plan, Plan, TRANSCRIPTIONS
    p = plan(problem)              # Plan: status, objective, trajectory, error estimates

The problem (:mod:`.ocp`) is separate from the method (:mod:`.transcriptions`, a registry,
laid out as an NLP by :mod:`.nlp`) and from the solver (:mod:`.solvers`, a registry too);
:mod:`.solve` puts them together.
"""
from .interpolant import DenseInterpolant
from .nlp import Transcribed, TranscribedNLP
from .ocp import OCP, Dynamics
from .result import Plan
from .solve import Built, plan
from .solver import PlanSolver
from .solvers import SOLVERS
from .transcriptions import TRANSCRIPTIONS, Transcription, make_transcription

__all__ = ["plan", "Plan", "TRANSCRIPTIONS", "SOLVERS", "OCP", "Dynamics", "Transcribed",
           "Built", "DenseInterpolant", "Transcription", "make_transcription",
           "PlanSolver", "TranscribedNLP"]
