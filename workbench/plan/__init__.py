"""Plan: direct collocation on the standard-form dynamics (CasADi + Ipopt).

    from workbench.plan import plan, Plan, TRANSCRIPTIONS
    p = plan(problem)              # Plan: status, objective, trajectory, error estimates

The OCP (:mod:`.ocp`) is separate from the method (:mod:`.transcriptions`, a registry) and
from the solver (:mod:`.solve`, a registry too).
"""
from .ocp import OCP, Dynamics, Transcribed
from .solve import SOLVERS, Built, DenseInterpolant, Plan, plan
from .transcriptions import TRANSCRIPTIONS, Transcription, make_transcription

__all__ = ["plan", "Plan", "TRANSCRIPTIONS", "SOLVERS", "OCP", "Dynamics", "Transcribed",
           "Built", "DenseInterpolant", "Transcription", "make_transcription"]
