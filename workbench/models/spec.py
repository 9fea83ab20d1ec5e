"""The ``model:`` section of a problem file: one of ``builtin``, ``urdf`` or ``lagrangian``.

A URDF model also takes ``base``, ``tip``, ``lock``, ``gravity`` and the switches ``damping``
and ``friction`` (default true: the joints' ``<dynamics damping="" friction="">`` enter the
model as viscous damping and Coulomb friction; false leaves the term out).

:func:`~workbench.models.library.build_model` checks a plain dict against it, so it lives with
the models (the problem schema, :mod:`workbench.problem.schema`, includes it from here).
"""
from __future__ import annotations

from typing import Any

from pydantic import Field, StrictBool, field_validator, model_validator

from ..fields import Num, Strict, Vector


class LagrangianSpec(Strict):
    coordinates: list[str]
    params: dict[str, Num] = Field(default_factory=dict)
    kinetic: str
    potential: str = "0"
    dissipation: str | None = None
    inputs: list[str] | None = None
    tip: list[str] | None = None

    @field_validator("kinetic", "potential", "dissipation", mode="before")
    @classmethod
    def _expr_text(cls, v):
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            return str(v)
        return v

    @field_validator("tip", mode="before")
    @classmethod
    def _tip_text(cls, v):
        if isinstance(v, list):
            return [str(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else x
                    for x in v]
        return v


class ModelSpec(Strict):
    builtin: str | None = None
    params: dict[str, Any] | None = None
    urdf: str | None = None
    base: str | None = None
    tip: str | None = None
    lock: dict[str, Num] | None = None
    gravity: Vector | None = None
    lagrangian: LagrangianSpec | None = None
    #: a URDF's ``<dynamics damping>``: viscous damping, F = ½ Σ dᵢ q̇ᵢ² (default true)
    damping: StrictBool | None = None
    #: a URDF's ``<dynamics friction>``: Coulomb friction, smooth f_c tanh(q̇/ε) in planning
    #: and retiming, exact f_c sign(q̇) in the tracking plant (default true)
    friction: StrictBool | None = None

    @model_validator(mode="after")
    def _one_form(self):
        forms = [k for k in ("builtin", "urdf", "lagrangian") if getattr(self, k) is not None]
        if len(forms) != 1:
            raise ValueError("exactly one of 'builtin', 'urdf', 'lagrangian' is required, got "
                             + (", ".join(forms) if forms else "none"))
        if self.params is not None and self.builtin is None:
            raise ValueError("'params' goes with 'builtin' (a lagrangian model has its own params)")
        if self.urdf is None:
            for key in ("base", "tip", "lock", "gravity", "damping", "friction"):
                if getattr(self, key) is not None:
                    raise ValueError(f"'{key}' goes with 'urdf'")
        elif self.gravity is not None and len(self.gravity) != 3:
            raise ValueError(f"gravity needs 3 numbers, got {len(self.gravity)}")
        return self
