"""The field types every schema of the workbench shares: the strict base model and numbers.

A problem file is read by :mod:`workbench.problem` and its ``model:`` section by
:mod:`workbench.models.spec` as well (``build_model`` takes a plain dict); both build on these,
which import nothing of the workbench, so neither package depends on the other through them.

The rules: YAML's true/false are not numbers, NaN is refused everywhere, inf only where a
limit may be unlimited, and an integer field takes 50.0 but not 50.5.
"""
from __future__ import annotations

import math
from typing import Annotated, Any

from pydantic import BaseModel, BeforeValidator, ConfigDict


class Strict(BaseModel):
    """Unknown keys are an error (they name their path, see ``format_validation_error``)."""

    model_config = ConfigDict(extra="forbid", validate_assignment=False)


def to_number(v):
    """A number, ±inf allowed (a limit of inf means "unlimited")."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"expected a number, got {v!r}")
    try:
        v = float(v)
    except OverflowError:
        raise ValueError(f"expected a number, got {v!r} (too large)") from None
    if math.isnan(v):
        raise ValueError("expected a number, got NaN")
    return v


def to_finite(v):
    """A finite number (times, weights, positions, gains: inf there is a mistake)."""
    v = to_number(v)
    if not math.isfinite(v):
        raise ValueError(f"expected a finite number, got {v}")
    return v


def to_whole(v):
    """An integer; YAML's true/false are not numbers, and 50.5 intervals is a mistake."""
    if isinstance(v, bool):
        raise ValueError(f"expected an integer, got {v!r}")
    if isinstance(v, float) and v.is_integer():
        return int(v)
    return v


def to_scalar_or_list(v, number=to_number):
    """A number, or a non-empty list of them (one per joint: broadcast once the model is known)."""
    if isinstance(v, (list, tuple)):
        if not v:
            raise ValueError("expected a number or a non-empty list of numbers, got []")
        return [number(x) for x in v]
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return number(v)            # its own message: NaN, inf
    raise ValueError(f"expected a number or a list of numbers, got {v!r}")


def to_finite_scalar_or_list(v):
    return to_scalar_or_list(v, to_finite)


def to_vector(v):
    """A non-empty list of finite numbers."""
    if not isinstance(v, (list, tuple)) or not v:
        raise ValueError(f"expected a list of numbers, got {v!r}")
    return [to_finite(x) for x in v]


Num = Annotated[float, BeforeValidator(to_finite)]
NumOrInf = Annotated[float, BeforeValidator(to_number)]
Int = Annotated[int, BeforeValidator(to_whole)]
ScalarOrList = Annotated[Any, BeforeValidator(to_scalar_or_list)]          # limits: inf allowed
FiniteScalarOrList = Annotated[Any, BeforeValidator(to_finite_scalar_or_list)]
Vector = Annotated[list, BeforeValidator(to_vector)]
