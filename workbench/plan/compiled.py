"""The planner's per-point Functions compiled to C (see :mod:`workbench.compute.codegen`).

A large model (a 7-joint arm's RNEA is ~1000 SX instructions) makes the NLP's exact
Hessian dear in CasADi's SX virtual machine: every Ipopt iteration evaluates the per-point
Hessian at every point. :func:`compiled` generates C for one per-point Function together
with the derivatives CasADi asks for when it differentiates an MX graph that calls it
(its Jacobian, its reverse derivative and that one's Jacobian, which is the per-point
Hessian of the Lagrangian). The library does not depend on the horizon N, so one
compilation serves every mesh, every refinement pass and every later run of the same model.
"""
from __future__ import annotations

import casadi as ca

from ..compute import codegen
from ..compute.codegen import LOG, MIN_INSTRUCTIONS, compiler, worth_compiling  # noqa: F401

CFLAGS = ("-O1",)


def compiled(fn: ca.Function, derivatives: bool | str = True, optimize_all: bool = False
             ) -> ca.Function | None:
    """``fn`` with its first and second derivatives from one compiled library (first ones
    only when ``derivatives`` is ``"first"``); None when it cannot be compiled here (the
    caller keeps the interpreted Function). A library beyond
    :data:`~workbench.compute.codegen.MAX_OPTIMIZED` instructions compiles with -O0 unless
    ``optimize_all`` (``compile: true``)."""
    return codegen.compiled(fn, derivatives=derivatives, flags=CFLAGS,
                            max_optimized=None if optimize_all else codegen.MAX_OPTIMIZED)


def max_optimized(nlp) -> int | None:
    """The ``max_optimized`` of :func:`workbench.compute.codegen.compiled` for ``nlp``'s
    per-point libraries: none with ``compile: true`` (every library at -O1, however long
    gcc takes), else :data:`~workbench.compute.codegen.MAX_OPTIMIZED`."""
    return None if nlp.compile is True else codegen.MAX_OPTIMIZED
