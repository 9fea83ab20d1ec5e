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


class LinkCapsule(Strict):
    radius: Num
    a: Vector | None = None      # segment ends in the link frame (default: the link segment)
    b: Vector | None = None

    @model_validator(mode="after")
    def _check(self):
        if self.radius < 0:
            raise ValueError(f"radius must be >= 0, got {self.radius}")
        if (self.a is None) != (self.b is None):
            raise ValueError("give both 'a' and 'b' (the segment ends) or neither")
        for k in ("a", "b"):
            v = getattr(self, k)
            if v is not None and len(v) != 3:
                raise ValueError(f"{k} needs 3 numbers (link frame), got {len(v)}")
        return self


class LinkSphere(Strict):
    radius: Num
    center: Vector | None = None  # in the link frame (default: its origin)

    @model_validator(mode="after")
    def _check(self):
        if self.radius <= 0:
            raise ValueError(f"radius must be > 0, got {self.radius}")
        if self.center is not None and len(self.center) != 3:
            raise ValueError(f"center needs 3 numbers (link frame), got {len(self.center)}")
        return self


class LinkShape(Strict):
    capsule: LinkCapsule | None = None
    sphere: LinkSphere | None = None

    @model_validator(mode="after")
    def _one(self):
        if (self.capsule is None) == (self.sphere is None):
            raise ValueError("a link's geometry is exactly one of 'capsule' or 'sphere'")
        return self


class CollisionSpec(Strict):
    """``model.collision``: the links' geometry for whole-arm collision avoidance.

    ``links``: per link, a capsule or sphere that replaces what the URDF gives; ``ignore``:
    link pairs never checked against each other; ``self``: keep non-adjacent links apart
    (default true); ``min_distance``: the clearance (m) every link keeps from every obstacle
    and from the other links; ``radius``: the capsule radius (m) used where a link has no
    usable geometry (a mesh not found, no collision element; a builtin model's links);
    ``package_dirs``: where ``package://`` meshes are looked for (relative to the file);
    ``pieces``: at most this many capsules fitted to each collision mesh (1-8; default 1,
    :data:`workbench.collision.geometry.DEFAULT_PIECES`): more hug the mesh closer and add
    rows to the plan."""

    links: dict[str, LinkShape] = Field(default_factory=dict)
    ignore: list[list[str]] = Field(default_factory=list)
    self_collision: StrictBool = Field(default=True, alias="self")
    min_distance: Num = 0.01
    radius: Num = 0.05
    package_dirs: list[str] = Field(default_factory=list)
    pieces: int | None = Field(default=None, ge=1, le=8)

    model_config = {"extra": "forbid", "populate_by_name": True}

    @field_validator("ignore")
    @classmethod
    def _pairs(cls, v):
        for k, p in enumerate(v):
            if len(p) != 2 or not all(isinstance(x, str) for x in p):
                raise ValueError(f"ignore[{k}] must be a pair of link names, got {p!r}")
        return v

    @field_validator("min_distance", "radius")
    @classmethod
    def _nonneg(cls, v, info):
        if v < 0:
            raise ValueError(f"{info.field_name} must be >= 0 (m), got {v}")
        if v > 10:
            raise ValueError(f"{info.field_name} = {v} m is not a robot's clearance "
                             "(at most 10 m)")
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
    #: link geometry for whole-arm collision avoidance (see :class:`CollisionSpec`)
    collision: CollisionSpec | None = None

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
