"""Exceptions of the workbench.

Validation at the boundary raises these; they subclass builtins so that callers who only
know ``ValueError`` or ``RuntimeError`` still catch them (python-control does the same).
"""
from __future__ import annotations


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
