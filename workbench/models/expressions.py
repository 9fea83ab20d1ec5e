"""Safe expression parser: text -> CasADi SX.

The grammar is a whitelist: numbers, names that are known symbols or parameters,
``+ - * / ^ **``, unary minus, parentheses, and calls of ``sin cos tan exp log sqrt abs``.
The text is parsed with :mod:`ast` (which only builds a syntax tree, it runs nothing) and
every node is checked against the whitelist before it is translated; nothing is ever passed
to ``eval``. An error quotes the offending piece of text, as the user wrote it.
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
_BLANKS = "\n\r\t\f\v"


def _to_python(src: str) -> tuple[str, list[int]]:
    """Python text for ``src`` and, for each UTF-8 byte of it (what ``ast`` offsets count),
    the index of the character of ``src`` it came from.

    '^' (power in the problem format; xor in Python) becomes '**'; line breaks and tabs
    (YAML block scalars) become spaces, so the text is one line; surrounding blanks go.
    """
    start = len(src) - len(src.lstrip())
    body = src.strip()
    out: list[str] = []
    where: list[int] = []
    for k, ch in enumerate(body):
        piece = "**" if ch == "^" else (" " if ch in _BLANKS else ch)
        out.append(piece)
        where.extend([start + k] * len(piece.encode("utf-8")))
    where.append(start + len(body))     # the end, for end offsets
    return "".join(out), where


def _short(src: str, n: int = 200) -> str:
    return src if len(src) <= n else src[:n] + "..."


def parse_expression(text: str, symbols: Mapping[str, object], path: str | None = None,
                     functions: Mapping[str, object] | None = None, number=float):
    """Translate ``text`` into an SX expression over ``symbols`` (name -> SX or float).

    ``functions`` replaces the CasADi function table (the LaTeX printer passes sympy's) and
    ``number`` converts numeric literals. Raises :class:`ExpressionError` (a ConfigError)
    naming ``path`` and quoting the offending text.
    """
    funcs = FUNCTIONS if functions is None else functions
    if not isinstance(text, (str, int, float)) or isinstance(text, bool):
        raise ExpressionError(f"expected an expression string, got {text!r}", path)
    src = str(text)
    if len(src) > MAX_LENGTH:
        raise ExpressionError(f"expression longer than {MAX_LENGTH} characters: "
                              f"{_short(src)!r}", path)
    if "#" in src:
        # Python would read the rest as a comment and drop it silently
        raise ExpressionError(f"'#' is not allowed in expression {src!r}", path)
    py, where = _to_python(src)
    if not py:
        raise ExpressionError(f"empty expression {src!r}", path)
    try:
        tree = ast.parse(py, mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"cannot parse expression {_short(src)!r}: {exc.msg}", path) from None
    except (RecursionError, MemoryError):
        raise ExpressionError(f"expression nested too deeply to parse: {_short(src)!r}",
                              path) from None

    def segment(node) -> str:
        try:
            return src[where[node.col_offset]:where[node.end_col_offset - 1] + 1]
        except (AttributeError, TypeError, IndexError):  # pragma: no cover - nodes have offsets
            return type(node).__name__

    def bad(node, why):
        raise ExpressionError(f"{why}: {segment(node)!r} in expression {_short(src)!r}", path)

    def checked(node, fn, *args):
        """Evaluate fn(*args); constant folding of numbers can fail (1/0, 10^400, (-8)^0.5)."""
        try:
            v = fn(*args)
        except (ZeroDivisionError, OverflowError, ValueError, TypeError) as exc:
            bad(node, f"cannot evaluate ({exc})")
        if isinstance(v, complex):
            bad(node, "the value is not a real number")
        return v

    def walk(node):
        if isinstance(node, ast.Expression):
            return walk(node.body)
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                bad(node, "only numbers are allowed as constants")
            return checked(node, number, node.value)
        if isinstance(node, ast.Name):
            if node.id in symbols:
                return symbols[node.id]
            if node.id in funcs:
                bad(node, f"function '{node.id}' must be called")
            bad(node, f"unknown name '{node.id}' (known: {', '.join(sorted(symbols))})")
        if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
            return checked(node, _BINOPS[type(node.op)], walk(node.left), walk(node.right))
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            v = walk(node.operand)
            return -v if isinstance(node.op, ast.USub) else v
        if isinstance(node, ast.Call):
            if isinstance(node.func, ast.Name) and node.func.id in funcs:
                if len(node.args) == 1 and not node.keywords \
                        and not isinstance(node.args[0], ast.Starred):
                    return checked(node, funcs[node.func.id], walk(node.args[0]))
                bad(node, f"function '{node.func.id}' takes exactly one argument")
            bad(node, "call not allowed (allowed: " + ", ".join(funcs) + " of one argument)")
        bad(node, "not allowed")

    try:
        return walk(tree)
    except RecursionError:
        raise ExpressionError(f"expression nested too deeply: {_short(src)!r}", path) from None
