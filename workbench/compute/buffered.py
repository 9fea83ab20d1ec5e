"""Numeric calls of CasADi Functions in a hot loop.

A CasADi ``Function`` called with the ordinary syntax costs about 25 µs of Python overhead
per call (argument conversion, DM creation); through ``Function.buffer()`` with numpy
arrays bound once it costs about 1 µs. :class:`NumFn` binds one contiguous float64 array
per input and per output; a tick writes the inputs in place, calls, and reads the outputs.

``compile=True`` generates C code once (``CodeGenerator`` + the system C compiler) into a
cache folder and loads it with ``casadi.external``; when no compiler is found or the build
fails, the SX virtual machine is used instead (same numbers, a few times slower).
"""
from __future__ import annotations

import logging

import casadi as ca
import numpy as np

from . import codegen

log = logging.getLogger(__name__)


def dense_outputs(fn: ca.Function) -> ca.Function:
    """The same Function with every input and output dense (so nonzeros = column-major)."""
    if all(fn.sparsity_in(i).is_dense() for i in range(fn.n_in())) and all(
            fn.sparsity_out(i).is_dense() for i in range(fn.n_out())):
        return fn
    args = [ca.SX.sym(fn.name_in(i), fn.size1_in(i), fn.size2_in(i)) for i in range(fn.n_in())]
    outs = fn(*args)
    outs = [outs] if fn.n_out() == 1 else list(outs)
    return ca.Function(fn.name(), args, [ca.densify(o) for o in outs], fn.name_in(),
                       fn.name_out())


def compiled(fn: ca.Function) -> ca.Function:
    """``fn`` as generated C code in a shared library (cached by content, see
    :mod:`workbench.compute.codegen`); ``fn`` itself when that is not possible."""
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)   # a slower tick, not an error
        ext = codegen.compiled(fn, flags=("-O2",))
    if ext is None:
        log.info("code generation for %s failed; using the SX virtual machine", fn.name())
        return fn
    return ext


class NumFn:
    """``fn`` bound to numpy buffers: ``args[i]`` (nnz_in(i),), ``res[i]`` (nnz_out(i),).

    ``f(a0, a1, ...)`` copies the given inputs into the bound arrays (``None`` keeps the
    bound values), evaluates, and returns the list of output arrays (views, overwritten by
    the next call: copy what you keep).
    """

    def __init__(self, fn: ca.Function, compile: bool = False):
        fn = dense_outputs(fn)
        if compile:
            fn = compiled(fn)
        self.fn = fn
        self.args = [np.zeros(fn.nnz_in(i)) for i in range(fn.n_in())]
        self.res = [np.zeros(fn.nnz_out(i)) for i in range(fn.n_out())]
        self._buf, self._eval = fn.buffer()
        for i, a in enumerate(self.args):
            self._buf.set_arg(i, memoryview(a))
        for i, r in enumerate(self.res):
            self._buf.set_res(i, memoryview(r))

    def __call__(self, *inputs):
        for a, v in zip(self.args, inputs):
            if v is not None:
                a[:] = v
        self._eval()
        return self.res

    def eval(self):
        """Evaluate with the values already written into ``args``."""
        self._eval()
        return self.res
