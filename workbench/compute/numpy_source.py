"""An SX Function as a vectorised numpy function: the same instructions, on whole rows.

CasADi's SX virtual machine evaluates a mapped Function one column at a time (a few ns per
instruction and column).  Along a path the stage evaluates the same small graph at thousands
of points; translating the instruction list once into numpy statements on (n,) rows does the
work per instruction instead of per point, which for n in the thousands is several times
faster, with no compiler involved.

    fast = vectorize(ca_function)        # built once (cache it)
    a, b = fast(P, DP)                    # inputs (rows_i, n) arrays, outputs (rows_o, n)

Only the operations listed in ``_BINARY`` / ``_UNARY`` are translated; a Function with any
other instruction falls back to CasADi's own mapped evaluation (same results).
"""
from __future__ import annotations

import casadi as ca
import numpy as np

_BLOCK = 2048   # columns per block

_BINARY = {ca.OP_ADD: "({a} + {b})", ca.OP_SUB: "({a} - {b})", ca.OP_MUL: "({a} * {b})",
           ca.OP_DIV: "({a} / {b})", ca.OP_POW: "np.power({a}, {b})",
           ca.OP_CONSTPOW: "np.power({a}, {b})", ca.OP_ATAN2: "np.arctan2({a}, {b})",
           ca.OP_FMIN: "np.minimum({a}, {b})", ca.OP_FMAX: "np.maximum({a}, {b})",
           ca.OP_LT: "1.0 * ({a} < {b})", ca.OP_LE: "1.0 * ({a} <= {b})",
           ca.OP_EQ: "1.0 * ({a} == {b})", ca.OP_NE: "1.0 * ({a} != {b})",
           ca.OP_IF_ELSE_ZERO: "np.where({a} != 0, {b}, 0.0)",
           ca.OP_AND: "1.0 * (({a} != 0) & ({b} != 0))", ca.OP_OR: "1.0 * (({a} != 0) | ({b} != 0))"}
_UNARY = {ca.OP_ASSIGN: "{a}", ca.OP_NEG: "(-{a})", ca.OP_SQ: "({a} * {a})",
          ca.OP_TWICE: "(2.0 * {a})", ca.OP_INV: "(1.0 / {a})", ca.OP_SQRT: "np.sqrt({a})",
          ca.OP_SIN: "np.sin({a})", ca.OP_COS: "np.cos({a})", ca.OP_TAN: "np.tan({a})",
          ca.OP_EXP: "np.exp({a})", ca.OP_LOG: "np.log({a})", ca.OP_FABS: "np.abs({a})",
          ca.OP_SIGN: "np.sign({a})", ca.OP_ASIN: "np.arcsin({a})",
          ca.OP_ACOS: "np.arccos({a})", ca.OP_ATAN: "np.arctan({a})",
          ca.OP_SINH: "np.sinh({a})", ca.OP_COSH: "np.cosh({a})", ca.OP_TANH: "np.tanh({a})",
          ca.OP_FLOOR: "np.floor({a})", ca.OP_CEIL: "np.ceil({a})", ca.OP_NOT: "1.0 * ({a} == 0)"}


def _source(f: ca.Function) -> str | None:
    n_in, n_out = f.n_in(), f.n_out()
    rows_in = [np.asarray(f.sparsity_in(i).row()) for i in range(n_in)]
    lines = [f"def {f.name()}_np({', '.join(f'x{i}' for i in range(n_in))}, _n):"]
    for i in range(n_out):
        lines.append(f"    y{i} = np.zeros(({f.size1_out(i)}, _n))")
    rows_out = [np.asarray(f.sparsity_out(i).row()) for i in range(n_out)]
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        ins, outs = f.instruction_input(k), f.instruction_output(k)
        if op == ca.OP_INPUT:
            lines.append(f"    w{outs[0]} = x{ins[0]}[{int(rows_in[ins[0]][ins[1]])}]")
        elif op == ca.OP_OUTPUT:
            lines.append(f"    y{outs[0]}[{int(rows_out[outs[0]][outs[1]])}] = w{ins[0]}")
        elif op == ca.OP_CONST:
            c = float(f.instruction_constant(k))
            lit = repr(c) if np.isfinite(c) else ("np.nan" if np.isnan(c) else
                                                   ("np.inf" if c > 0 else "-np.inf"))
            lines.append(f"    w{outs[0]} = {lit}")
        elif op in _BINARY:
            lines.append(f"    w{outs[0]} = " + _BINARY[op].format(a=f"w{ins[0]}", b=f"w{ins[1]}"))
        elif op in _UNARY:
            lines.append(f"    w{outs[0]} = " + _UNARY[op].format(a=f"w{ins[0]}"))
        else:
            return None
    lines.append(f"    return ({', '.join(f'y{i}' for i in range(n_out))},)")
    return "\n".join(lines)


def vectorize(f: ca.Function):
    """A callable ``g(*inputs) -> tuple of (rows, n) arrays`` equal to ``f`` mapped over n
    columns.  Inputs are (rows, n) arrays (or (rows,) for n = 1)."""
    src = _source(f)
    if src is None:
        def fallback(*xs):
            out = f(*xs)
            out = out if isinstance(out, tuple) else (out,)
            return tuple(np.asarray(o, float) for o in out)
        return fallback
    ns = {"np": np}
    exec(compile(src, f"<vectorized {f.name()}>", "exec"), ns)  # noqa: S102 - generated from
    fn = ns[f"{f.name()}_np"]                                   # CasADi's instruction list

    def call(*xs):
        xs = [np.asarray(x, float) for x in xs]
        n = max((x.shape[-1] for x in xs if x.ndim == 2 and x.shape[0] > 0), default=1)
        xs = [x.reshape(-1, 1) if x.ndim == 1 else x for x in xs]
        if n <= _BLOCK:
            return fn(*xs, n)
        # blocks of columns keep the temporaries in cache (about 20 % faster at n ~ 5000)
        parts = [fn(*(x[:, i:i + _BLOCK] if x.shape[1] == n else x for x in xs),
                    min(_BLOCK, n - i)) for i in range(0, n, _BLOCK)]
        return tuple(np.hstack(p) for p in zip(*parts))

    return call
