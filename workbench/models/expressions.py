"""Safe expression parser: text -> CasADi SX.

The grammar is a whitelist: numbers, names that are known symbols or parameters,
``+ - * / ^ **``, unary minus, parentheses, and calls of ``sin cos tan exp log sqrt abs``.
The text is parsed with :mod:`ast` (which only builds a syntax tree, it runs nothing) and
every node is checked against the whitelist before it is translated; nothing is ever passed
to ``eval``. An error quotes the offending piece of text.
"""
from __future__ import annotations

import ast
from typing import Mapping

import casadi as ca

from ..errors import ExpressionError

FUNCTIONS = {
    "sin": ca.sin, "cos": ca.cos, "tan": ca.tan, "exp": ca.exp,
    "log": ca.log, "sqrt": ca.sqrt, "abs": ca.fabs,
}
_BINOPS = {
    ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b, ast.Div: lambda a, b: a / b,
    ast.Pow: lambda a, b: a ** b,
}
MAX_LENGTH = 10_000


def parse_expression(text: str, symbols: Mapping[str, object], path: str | None = None,
                     functions: Mapping[str, object] | None = None, number=float):
    """Translate ``text`` into an SX expression over ``symbols`` (name -> SX or float).

    ``functions`` replaces the CasADi function table (the LaTeX printer passes sympy's).
    """
    funcs = FUNCTIONS if functions is None else functions
    if not isinstance(text, (str, int, float)) or isinstance(text, bool):
        raise ExpressionError(f"expected an expression string, got {text!r}", path)
    src = str(text)
    if len(src) > MAX_LENGTH:
        raise ExpressionError(f"expression longer than {MAX_LENGTH} characters", path)
    # '^' is power in the problem format; Python's ast reads it as xor, so swap it first.
    py = src.replace("^", "**")
    try:
        tree = ast.parse(py.strip(), mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"cannot parse expression {src!r}: {exc.msg}", path) from None

    def bad(node, why):
        seg = ast.get_source_segment(py, node) or type(node).__name__
        raise ExpressionError(f"{why}: {seg!r} in expression {src!r}", path)

    def walk(node):
        if isinstance(node, ast.Expression):
            return walk(node.body)
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                bad(node, "only numbers are allowed as constants")
            return number(node.value)
        if isinstance(node, ast.Name):
            if node.id in symbols:
                return symbols[node.id]
            if node.id in funcs:
                bad(node, f"function '{node.id}' must be called")
            bad(node, f"unknown name '{node.id}' (known: {', '.join(sorted(symbols))})")
        if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
            return _BINOPS[type(node.op)](walk(node.left), walk(node.right))
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            v = walk(node.operand)
            return -v if isinstance(node.op, ast.USub) else v
        if isinstance(node, ast.Call):
            if (isinstance(node.func, ast.Name) and node.func.id in funcs
                    and len(node.args) == 1 and not node.keywords):
                return funcs[node.func.id](walk(node.args[0]))
            bad(node, "call not allowed (allowed: " + ", ".join(funcs) + " of one argument)")
        bad(node, "not allowed")

    return walk(tree)
