"""Exceptions of the workbench.

Validation at the boundary raises these; they subclass builtins so that callers who only
know ``ValueError`` or ``RuntimeError`` still catch them (python-control does the same).
:func:`format_validation_error` turns a pydantic error (a problem file, a ``model:``
mapping) into one :class:`ConfigError` naming every key path; it lives here, importing
nothing of the workbench, so that the models and the problem file can both use it.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from pydantic import ValidationError


class WorkbenchError(Exception):
    """Base class of every error the workbench raises on purpose."""


class ConfigError(WorkbenchError, ValueError):
    """A problem file, a model description or an argument is invalid.

    ``path`` is the dotted key path into the problem file (``task.goal.q``) when known.
    """

    def __init__(self, message: str, path: str | None = None):
        self.path = path
        super().__init__(f"{path}: {message}" if path else message)


class ExpressionError(ConfigError):
    """An energy or tip expression could not be parsed; the message quotes the bad text."""


class SolverError(WorkbenchError, RuntimeError):
    """A numerical stage could not produce a result (used where no outcome value fits)."""


class InfeasiblePathError(SolverError):
    """A path cannot be followed within the limits; names the grid point and constraint."""


# pydantic's location entries that name a validator or a union member, not a key
_TYPE_LOCS = ("float", "int", "str", "list", "dict", "bool")


def _dotted(loc) -> str:
    """('task', 'waypoints', 0, 't') -> 'task.waypoints[0].t' (pydantic's validator and
    union-member entries dropped)."""
    out = ""
    for p in loc:
        if isinstance(p, int):
            out += f"[{p}]"
        elif isinstance(p, str) and (p.startswith("function-") or p in _TYPE_LOCS
                                     or p.startswith(("list[", "dict[", "json-or-python["))):
            continue
        else:
            out += ("." if out else "") + str(p)
    return out


def format_validation_error(exc: "ValidationError", prefix: tuple = ()) -> ConfigError:
    """One ConfigError for a pydantic error: ``path: message (got value)`` per problem,
    the first on the first line; ``prefix`` is prepended to every location. The lines are
    also in ``.errors``."""
    lines = []
    for err in exc.errors(include_url=False):
        loc = list(prefix) + list(err.get("loc", ()))
        if err["type"] == "extra_forbidden":
            parent = _dotted(loc[:-1]) or "(top level)"
            lines.append(f"{parent}: unknown key '{loc[-1]}'")
            continue
        path = _dotted(loc) or "(top level)"
        msg = err.get("msg", "invalid")
        msg = msg.removeprefix("Value error, ").removeprefix("Assertion failed, ")
        if err["type"] == "missing":
            parent = _dotted(loc[:-1]) or "(top level)"
            lines.append(f"{parent}: missing required key '{loc[-1]}'")
            continue
        inp = err.get("input")
        shown = "" if isinstance(inp, (dict, list)) and len(repr(inp)) > 80 else f" (got {inp!r})"
        if repr(inp) in msg or str(inp) in msg or (isinstance(inp, (dict, list)) and "got" in msg):
            shown = ""              # the message already shows the value
        lines.append(f"{path}: {msg}{shown}")
    first = lines[0]
    err = ConfigError(first if len(lines) == 1 else first + "\n" + "\n".join(lines[1:]))
    err.errors = lines
    return err
