"""The problem file's schema: pydantic models, their defaults and the checks of one section.

Everything a file can say is here, checked as far as it can be without the model (extra
keys are refused by :class:`~workbench.fields.Strict`); the checks that need the model
(lengths against nq and nu, values inside the limits) are in :mod:`.resolve`, which
:meth:`Problem.resolve` runs. The ``model:`` section itself is
:class:`~workbench.models.spec.ModelSpec`.
"""
from __future__ import annotations

import copy
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal, Mapping

import numpy as np
from pydantic import BeforeValidator, Field, PrivateAttr, field_validator, model_validator

from .. import choices
from ..fields import (FiniteScalarOrList, Int, Num, NumOrInf, ScalarOrList, Strict, Vector,
                      to_finite, to_vector)
from ..models.spec import LagrangianSpec, ModelSpec
from .. import limits
from .plan_options import check_plan_options, check_starts
from .resolve import build_model_cached, check_against_model, fill_from_model, resolve_limits

if TYPE_CHECKING:
    from ..models.model import Limits, Model

__all__ = ["LagrangianSpec", "ModelSpec", "Bounds", "MaxLimit", "ScalarMax", "LimitsSpec",
           "State", "FreeDuration", "Objective", "Waypoint", "EELoad", "Ball", "BoxSpec",
           "CapsuleSpec", "CylinderSpec", "HalfSpaceSpec", "OBSTACLE_KINDS", "Obstacle",
           "Surface", "Press", "Contact", "Task", "Refine", "PlanSpec", "RetimeSpec", "Gains",
           "Payload", "ModelError", "Noise", "MPCWeights", "MPCSpec", "Disturbance", "TrackSpec",
           "ChecksSpec",
           "PLOTS", "ReportSpec",
           "Problem"]


def _duration(v):
    if isinstance(v, Mapping):
        return v
    try:
        return to_finite(v)
    except ValueError:
        raise ValueError(f"expected a number (fixed final time) or a mapping "
                         f"{{free: true, min, max, guess}}, got {v!r}") from None


# ---------------------------------------------------------------------------------------
# limits
class Bounds(Strict):
    lower: ScalarOrList | None = None
    upper: ScalarOrList | None = None


class MaxLimit(Strict):
    max: ScalarOrList


class ScalarMax(Strict):
    max: NumOrInf


class LimitsSpec(Strict):
    q: Bounds | None = None
    dq: MaxLimit | None = None
    ddq: MaxLimit | None = None
    dddq: MaxLimit | None = None
    tau: MaxLimit | None = None
    ee_force: ScalarMax | None = None


# ---------------------------------------------------------------------------------------
# task
class State(Strict):
    q: FiniteScalarOrList | None = None
    dq: FiniteScalarOrList | None = None


class FreeDuration(Strict):
    free: bool = True
    min: Num = 0.05
    max: Num = 20.0
    guess: Num | None = None

    @model_validator(mode="after")
    def _order(self):
        if self.min <= 0:
            raise ValueError(f"min must be > 0, got {self.min}")
        if self.min > self.max:
            raise ValueError(f"min {self.min} > max {self.max}")
        if self.guess is None:
            self.guess = 0.5 * (self.min + self.max)
        if not self.min <= self.guess <= self.max:
            raise ValueError(f"guess {self.guess} outside [min, max] = [{self.min}, {self.max}]")
        return self


def _sane(cls, v, info):
    """A field validator: every number of ``v`` (a number, a vector or a list of vectors)
    within +-limits.MAX_MAGNITUDE (m, N or a weight), or +-limits.MAX_ANGLE (rad) for the
    fields ``rpy`` and ``angle``."""
    if v is None:
        return v
    angle = info.field_name in ("rpy", "angle")
    bound, unit = ((limits.MAX_ANGLE, " rad") if angle else (limits.MAX_MAGNITUDE, ""))
    x = np.abs(np.asarray(v, float))
    if x.size and not (x.max() <= bound):
        worst = np.ravel(v)[int(np.nanargmax(np.ravel(x)))] if np.isfinite(x).any() else "inf"
        raise ValueError(f"each number must be within +-{bound:g}{unit}, "
                         f"got {float(worst):g}")
    return v


class Objective(Strict):
    effort: Num = 0.0
    time: Num = 0.0
    energy: Num = 0.0
    smoothness: Num = 0.0

    check_magnitudes = field_validator("effort", "time", "energy", "smoothness")(_sane)

    @model_validator(mode="after")
    def _nonneg(self):
        for k in ("effort", "time", "energy", "smoothness"):
            if getattr(self, k) < 0:
                raise ValueError(f"weight '{k}' must be >= 0, got {getattr(self, k)}")
        return self


class Waypoint(Strict):
    t: Num
    q: FiniteScalarOrList | None = None
    ee: Vector | None = None
    tol: Num = 0.0

    @model_validator(mode="after")
    def _one(self):
        if (self.q is None) == (self.ee is None):
            raise ValueError("a waypoint needs exactly one of 'q' or 'ee'")
        if self.tol < 0:
            raise ValueError(f"tol must be >= 0, got {self.tol}")
        return self


class EELoad(Strict):
    force: list
    t: Vector | None = None

    @model_validator(mode="after")
    def _shape(self):
        if self.t is None:
            self.force = to_vector(self.force)
        else:
            if len(self.force) != len(self.t):
                raise ValueError(f"profile has {len(self.t)} times but {len(self.force)} forces")
            self.force = [to_vector(f) for f in self.force]
            if any(b < a for a, b in zip(self.t, self.t[1:])):
                raise ValueError("profile times must be increasing")
        f = np.abs(np.asarray(self.force, float))
        if f.size and not f.max() <= limits.MAX_MAGNITUDE:
            raise ValueError(f"force: each number must be within +-{limits.MAX_MAGNITUDE:g} N")
        return self

    def force_at(self, t) -> np.ndarray:
        """(dim,) or (dim, K) force the tool applies on the world at time(s) t."""
        if self.t is None:
            f = np.asarray(self.force, float)
            return f if np.ndim(t) == 0 else np.repeat(f[:, None], np.size(t), axis=1)
        F = np.asarray(self.force, float)  # (K, dim)
        out = np.vstack([np.interp(np.atleast_1d(t), self.t, F[:, i]) for i in range(F.shape[1])])
        return out[:, 0] if np.ndim(t) == 0 else out


class _Shape(Strict):
    """An obstacle shape: every field's numbers within the bounds of :func:`_sane`."""

    check_magnitudes = field_validator("*")(_sane)


class Ball(_Shape):
    center: Vector
    radius: Num

    @field_validator("radius")
    @classmethod
    def _pos(cls, v):
        if v <= 0:
            raise ValueError(f"radius must be > 0, got {v}")
        return v


def _positive(v, what="must be > 0"):
    if v <= 0:
        raise ValueError(f"{what}, got {v}")
    return v


def _nonneg(v, what="must be >= 0"):
    if v < 0:
        raise ValueError(f"{what}, got {v}")
    return v


def _dims(name: str, **vecs) -> int:
    """The common length (2 or 3) of a shape's vectors, or a message naming the odd one."""
    lens = {k: len(v) for k, v in vecs.items() if v is not None}
    bad = [k for k, n in lens.items() if n not in (2, 3)]
    if bad:
        raise ValueError(f"{name} {bad[0]} needs 2 (planar) or 3 numbers, got {lens[bad[0]]}")
    if len(set(lens.values())) > 1:
        raise ValueError(f"{name}: " + ", ".join(f"{k} has {n}" for k, n in lens.items())
                         + " numbers; all must be planar (2) or all 3-D (3)")
    return next(iter(lens.values()))


class BoxSpec(_Shape):
    center: Vector
    size: Vector
    rpy: Vector | None = None       # 3-D: roll, pitch, yaw (rad) of the box's axes
    angle: Num | None = None        # planar: rotation of the rectangle (rad)

    @model_validator(mode="after")
    def _check(self):
        d = _dims("box", center=self.center, size=self.size)
        if any(x <= 0 for x in self.size):
            raise ValueError(f"box size must be > 0 in every direction, got {self.size}")
        if d == 2 and self.rpy is not None:
            raise ValueError("a planar box (2 numbers) takes 'angle', not 'rpy'")
        if d == 3 and self.angle is not None:
            raise ValueError("a 3-D box takes 'rpy' (3 numbers), not 'angle'")
        if self.rpy is not None and len(self.rpy) != 3:
            raise ValueError(f"rpy needs 3 numbers (roll, pitch, yaw), got {len(self.rpy)}")
        return self


class CapsuleSpec(_Shape):
    a: Vector
    b: Vector
    radius: Num

    @model_validator(mode="after")
    def _check(self):
        _dims("capsule", a=self.a, b=self.b)
        _positive(self.radius, "capsule radius must be > 0")
        return self


class CylinderSpec(_Shape):
    center: Vector
    axis: Vector
    radius: Num
    length: Num

    @model_validator(mode="after")
    def _check(self):
        if len(self.center) != 3 or len(self.axis) != 3:
            raise ValueError("a cylinder is 3-D: center and axis need 3 numbers each "
                             "(planar: use a box or a capsule)")
        if np.linalg.norm(np.asarray(self.axis, float)) < 1e-12:
            raise ValueError("cylinder axis must not be zero")
        _positive(self.radius, "cylinder radius must be > 0")
        _positive(self.length, "cylinder length must be > 0")
        return self


class HalfSpaceSpec(_Shape):
    point: Vector
    normal: Vector       # towards the free side; the solid is where (x - point)·normal < 0

    @model_validator(mode="after")
    def _check(self):
        _dims("half_space", point=self.point, normal=self.normal)
        if np.linalg.norm(np.asarray(self.normal, float)) < 1e-12:
            raise ValueError("half_space normal must not be zero")
        return self


OBSTACLE_KINDS = ("circle", "sphere", "box", "capsule", "cylinder", "half_space")


class Obstacle(Strict):
    """One obstacle: exactly one shape key, and an optional ``name``."""

    name: str | None = None
    circle: Ball | None = None
    sphere: Ball | None = None
    box: BoxSpec | None = None
    capsule: CapsuleSpec | None = None
    cylinder: CylinderSpec | None = None
    half_space: HalfSpaceSpec | None = None

    @model_validator(mode="after")
    def _one(self):
        given = [k for k in OBSTACLE_KINDS if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("an obstacle is exactly one of " + ", ".join(OBSTACLE_KINDS)
                             + (f", got {', '.join(given)}" if given else ""))
        if self.circle is not None or self.sphere is not None:
            b = self.circle or self.sphere
            want = 2 if self.circle is not None else 3
            if len(b.center) != want:
                raise ValueError(f"{'circle' if want == 2 else 'sphere'} center needs {want} "
                                 f"numbers, got {len(b.center)}")
        return self

    @property
    def kind(self) -> str:
        return next(k for k in OBSTACLE_KINDS if getattr(self, k) is not None)

    @property
    def ball(self) -> Ball | None:
        """The circle or sphere (None for the other shapes)."""
        return self.circle or self.sphere

    @property
    def dim(self) -> int:
        """2 for a planar obstacle, 3 in space."""
        v = getattr(self, self.kind)
        first = getattr(v, "center", None) or getattr(v, "a", None) or getattr(v, "point")
        return len(first)

    def shape(self, index: int):
        """This obstacle as a :class:`~workbench.collision.shapes.Shape` (base frame; planar
        ones lifted to z = 0), named by ``name`` or ``obstacle <index + 1>``."""
        from ..collision.shapes import Shape, rotation_2d
        from ..models.bodies import _rpy

        nm = self.name or f"obstacle {index + 1}"
        k = self.kind
        v = getattr(self, k)
        if k in ("circle", "sphere"):
            return Shape.sphere(v.center, v.radius, nm)
        if k == "box":
            if len(v.center) == 2:
                R = rotation_2d(float(v.angle or 0.0))
            else:
                R = _rpy(*v.rpy) if v.rpy is not None else np.eye(3)
            return Shape.box(v.center, v.size, R, nm)
        if k == "capsule":
            return Shape.capsule(v.a, v.b, v.radius, nm)
        if k == "cylinder":
            return Shape.cylinder(v.center, v.axis, v.radius, v.length, nm)
        return Shape.halfspace(v.point, v.normal, nm)


class Surface(Strict):
    point: Vector
    normal: Vector

    @model_validator(mode="after")
    def _unit(self):
        if len(self.point) != len(self.normal):
            raise ValueError("point and normal need the same length")
        n = np.asarray(self.normal, float)
        if np.linalg.norm(n) < 1e-12:
            raise ValueError("normal must not be zero")
        self.normal = [float(x) for x in n / np.linalg.norm(n)]
        return self


class Press(Strict):
    start: Num
    end: Num
    force: Num
    at: Vector | None = None

    @model_validator(mode="after")
    def _order(self):
        if self.end <= self.start:
            raise ValueError(f"end {self.end} must be after start {self.start}")
        if self.force < 0:
            raise ValueError(f"force must be >= 0 (it pushes along -normal), got {self.force}")
        return self


class Contact(Strict):
    surface: Surface
    stiffness: Num = 5.0e4      # N/m, > 0: the surface pushes back
    damping: Num = 500.0        # N·s/m, >= 0
    press: Press | None = None

    @field_validator("stiffness")
    @classmethod
    def _stiff(cls, v):
        if not v > 0:
            raise ValueError(f"stiffness must be > 0 N/m (a negative one pulls the tool into "
                             f"the surface), got {v}")
        return v

    @field_validator("damping")
    @classmethod
    def _damp(cls, v):
        return _nonneg(v, "damping must be >= 0 N·s/m (a negative one adds energy)")


class Task(Strict):
    start: State = Field(default_factory=State)
    goal: State = Field(default_factory=State)
    duration: Annotated[Any, BeforeValidator(_duration)]
    objective: Objective = Field(default_factory=lambda: Objective(effort=1.0))
    waypoints: list[Waypoint] = Field(default_factory=list)
    ee_load: EELoad | None = None
    obstacles: list[Obstacle] = Field(default_factory=list)
    contact: Contact | None = None

    @field_validator("obstacles", mode="before")
    @classmethod
    def _n_obstacles(cls, v):
        if isinstance(v, (list, tuple)):
            limits.field_check("task.obstacles", len(v))
        return v

    @field_validator("duration", mode="after")
    @classmethod
    def _dur(cls, v):
        if isinstance(v, Mapping):
            v = FreeDuration(**v)
        elif v <= 0:
            raise ValueError(f"duration must be > 0, got {v}")
        return v

    @property
    def free_time(self) -> bool:
        return isinstance(self.duration, FreeDuration) and self.duration.free

    def obstacle_shapes(self) -> list:
        """The obstacles as :class:`~workbench.collision.shapes.Shape` (base frame)."""
        return [ob.shape(k) for k, ob in enumerate(self.obstacles)]

    @property
    def T_guess(self) -> float:
        d = self.duration
        return float(d.guess) if isinstance(d, FreeDuration) else float(d)

    @property
    def T_max(self) -> float:
        d = self.duration
        return float(d.max) if isinstance(d, FreeDuration) else float(d)


# ---------------------------------------------------------------------------------------
# stages
class Refine(Strict):
    tol: Num = 1.0e-6
    max_passes: Int = Field(5, ge=1)
    # the refined mesh stops growing here (the planner reads it); at most plan.mesh_intervals
    max_intervals: Int = Field(default_factory=lambda: int(limits.LIMITS["plan.mesh_intervals"].value),
                               ge=1)

    @field_validator("tol")
    @classmethod
    def _tol(cls, v):
        if not v > 0:
            raise ValueError(f"tol must be > 0 (the error each interval may keep), got {v}")
        limits.field_check("refine.tol", v)
        return v

    @field_validator("max_passes")
    @classmethod
    def _passes(cls, v):
        limits.field_check("refine.max_passes", v)
        return v

    @field_validator("max_intervals")
    @classmethod
    def _mesh(cls, v):
        limits.field_check("plan.mesh_intervals", v)
        return v


class PlanSpec(Strict):
    method: Literal[choices.PLAN_METHODS] = "hermite_simpson"  # type: ignore[valid-type]
    intervals: Int = Field(50, ge=1)
    degree: Int = Field(3, ge=1, le=9)
    dynamics: Literal["implicit", "explicit"] = "implicit"
    solver: Literal[choices.PLAN_SOLVERS] = "ipopt"  # type: ignore[valid-type]
    options: dict[str, Any] = Field(default_factory=dict)
    guess: str = "linear"
    refine: Refine | None = None
    substeps: Int = Field(4, ge=1, le=1000)   # multiple_shooting: RK4 steps per interval
    # starts: auto | a count | a list of strategies (workbench/plan/starts.py)
    starts: int | list[str] | Literal["auto"] = "auto"
    seed: Int = Field(0, ge=0, le=2**31 - 1)   # of the random detour starts
    workers: Int = Field(0, ge=0, le=256)      # processes for the starts (0: automatic)

    @model_validator(mode="after")
    def _degree(self):
        if self.method == "radau" and not 2 <= self.degree <= 5:
            raise ValueError(f"radau degree must be 2..5, got {self.degree}")
        return self

    @field_validator("starts", mode="before")
    @classmethod
    def _starts(cls, v):
        # before pydantic's int: YAML's yes/true would be read as the count 1
        return check_starts(v)

    @field_validator("intervals")
    @classmethod
    def _intervals(cls, v):
        limits.field_check("plan.intervals", v)
        return v

    @field_validator("options")
    @classmethod
    def _options(cls, v, info):
        # an allow-list per solver: nothing that compiles, loads or writes (a file is data)
        return check_plan_options(v, info.data.get("solver", "ipopt"))


class RetimeSpec(Strict):
    method: Literal[choices.RETIME_METHODS] = "toppra"  # type: ignore[valid-type]
    path: Literal["plan", "waypoints"] = "plan"
    path_ends: Literal["natural", "clamped"] = "natural"
    gridpoints: Int = Field(400, ge=10)
    constraints: list[Literal["dq", "ddq", "tau", "dddq"]] = Field(
        default_factory=lambda: ["dq", "ddq", "tau"])
    margin: Num = 1.0

    @field_validator("gridpoints")
    @classmethod
    def _grid(cls, v):
        limits.field_check("retime.gridpoints", v)
        return v

    @model_validator(mode="after")
    def _check(self):
        if not 0 < self.margin <= 1:
            raise ValueError(f"margin must be in (0, 1], got {self.margin}")
        if "dddq" in self.constraints and self.method != "ocp":
            raise ValueError("'dddq' (jerk) limits need method: ocp; toppra cannot take them")
        return self


class Gains(Strict):
    kp: FiniteScalarOrList = 400.0
    kd: FiniteScalarOrList = 40.0

    @field_validator("kp", "kd")
    @classmethod
    def _nonneg(cls, v, info):
        vals = v if isinstance(v, list) else [v]
        for i, x in enumerate(vals):
            if x < 0:
                at = f" at index {i}" if isinstance(v, list) else ""
                raise ValueError(f"gains must be >= 0 (a negative gain pushes away from the "
                                 f"reference), got {x}{at}")
        return v


class Payload(Strict):
    mass: Num                   # kg, >= 0
    com: Vector | None = None

    @field_validator("mass")
    @classmethod
    def _mass(cls, v):
        return _nonneg(v, "mass must be >= 0 kg")


class ModelError(Strict):
    mass_scale: Num = 1.0
    payload: Payload | None = None

    @field_validator("mass_scale")
    @classmethod
    def _pos(cls, v):
        if v <= 0:
            raise ValueError(f"mass_scale must be > 0, got {v}")
        return v


class Noise(Strict):
    q: Num = 0.0
    dq: Num = 0.0


class MPCWeights(Strict):
    """``track.mpc.weights``: stage cost h (w_q |δq|² + w_dq |δq̇|² + w_tau |δτ / τ_max|²)."""

    q: Num = 100.0
    dq: Num = 1.0
    tau: Num = 1.0

    @field_validator("q", "dq", "tau")
    @classmethod
    def _w(cls, v, info):
        if not v >= 0:
            raise ValueError(f"weights.{info.field_name} must be >= 0, got {v}")
        return v

    @model_validator(mode="after")
    def _tau_pos(self):
        if not self.tau > 0:
            raise ValueError("weights.tau must be > 0 (the QP needs a torque cost), got "
                             f"{self.tau}")
        return self


class MPCSpec(Strict):
    """``track.mpc``: the receding-horizon tracker (:mod:`workbench.track.mpc`).

    ``horizon``: seconds (a number with a point, 0.2) or intervals (an integer, 20);
    ``step`` (s): the interval length, a whole number of MPC ticks (default: the horizon in
    20 intervals; with an integer horizon, one MPC tick); ``rate`` (Hz): how often the QP is
    solved, dividing ``track.rate`` (default ``track.rate`` / 10; with a contact surface
    ``track.rate`` and 20 intervals of one tick); ``iterations``: QPs a
    tick (1: the real-time iteration on the reference's linearisation; more: re-linearised
    along each prediction, an SQP); ``state_bounds``: soft | hard | off (q and q̇ limits);
    ``warm_start``: from the previous solution shifted by one tick."""

    horizon: int | float = 0.2
    step: Num | None = None
    rate: Num | None = None
    solver: Literal["osqp", "qrqp"] = "osqp"
    iterations: Int = Field(1, ge=1, le=50)
    weights: MPCWeights = Field(default_factory=MPCWeights)
    state_bounds: Literal["soft", "hard", "off"] = "soft"
    warm_start: bool = True

    @field_validator("horizon", mode="before")
    @classmethod
    def _horizon(cls, v):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"horizon must be seconds (0.2) or a number of intervals (20), "
                             f"got {v!r}")
        if isinstance(v, float) and not (np.isfinite(v) and 0 < v <= 60):
            raise ValueError(f"horizon must be in (0, 60] s, got {v}")
        if isinstance(v, int) and not 1 <= v <= 2000:
            raise ValueError(f"horizon must be 1..2000 intervals, got {v}")
        return v

    @field_validator("state_bounds", mode="before")
    @classmethod
    def _off(cls, v):
        return "off" if v is False else v         # YAML reads a bare off as false

    @field_validator("step", "rate")
    @classmethod
    def _positive(cls, v, info):
        if v is not None and not v > 0:
            raise ValueError(f"{info.field_name} must be > 0, got {v}")
        return v


class Disturbance(Strict):
    """``track.disturbance``: a push on the tool that only the plant feels, the world's force
    ``force`` (N, in the tool's coordinates, one entry per tool dimension) from ``start`` (s)
    for ``duration`` (s)."""

    start: Num
    duration: Num
    force: Vector

    @field_validator("start")
    @classmethod
    def _start(cls, v):
        return _nonneg(v, "start must be >= 0 s")

    @field_validator("duration")
    @classmethod
    def _duration(cls, v):
        if not v > 0:
            raise ValueError(f"duration must be > 0 s, got {v}")
        return v


class TrackSpec(Strict):
    """The ``track:`` section: a controller at ``rate`` Hz on the simulated plant.

    ``settle`` (s, default 0.5, at most 60): after the reference ends the simulation goes on
    holding its final point (q held, q̇ = q̈ = 0, the holding torque) for this long, so that
    the state the motion leaves behind is simulated (``checks.max_final_error`` reads the
    joint error at its end).  0.5 s is 10 / ω_n for the default gains (kp = 400 s⁻², kd =
    40 s⁻¹: ω_n = 20 rad/s, critically damped), where the error dynamics e'' + kd e' + kp e = 0
    have decayed to (1 + 10) e⁻¹⁰ ≈ 5·10⁻⁴ of the error left at the end; 0 stops at the end.
    """

    trajectory: Literal["plan", "retimed"] | None = None
    controller: Literal[choices.TRACK_CONTROLLERS] = "computed_torque"  # type: ignore[valid-type]
    rate: Num = 1000.0
    gains: Gains = Field(default_factory=Gains)
    model_error: ModelError = Field(default_factory=ModelError)
    noise: Noise = Field(default_factory=Noise)
    seed: Int = Field(0, ge=0)
    substeps: Int = Field(4, ge=1)   # RK4 plant steps per controller tick
    settle: Num = 0.5                 # s of holding the final reference after it ends
    mpc: MPCSpec = Field(default_factory=MPCSpec)   # controller: mpc
    disturbance: Disturbance | None = None          # a push on the tool (the plant only)

    @field_validator("settle")
    @classmethod
    def _settle(cls, v):
        if not (0 <= v <= 60):
            raise ValueError(f"settle must be between 0 and 60 s, got {v}")
        return v

    @field_validator("rate")
    @classmethod
    def _rate(cls, v):
        if v <= 0:
            raise ValueError(f"rate must be > 0 Hz, got {v}")
        return v

    @field_validator("substeps")
    @classmethod
    def _substeps(cls, v):
        limits.field_check("track.substeps", v)
        return v

    @model_validator(mode="after")
    def _kp(self):
        if self.controller == "computed_torque":
            kp = self.gains.kp if isinstance(self.gains.kp, list) else [self.gains.kp]
            if any(not x > 0 for x in kp):
                raise ValueError("gains.kp must be > 0 for computed_torque (the error dynamics "
                                 f"e'' + kd e' + kp e = 0 need kp > 0), got {self.gains.kp}")
        return self


def _check_limit(v):
    """A check's limit, or None for a check turned off (``off``, ``false`` or ``null``)."""
    if v is None or v is False or (isinstance(v, str) and v.strip().lower() == "off"):
        return None
    if v is True:
        raise ValueError("expected a number (the limit) or off, got true")
    return to_finite(v)


CheckLimit = Annotated[float | None, BeforeValidator(_check_limit)]


class ChecksSpec(Strict):
    """The ``checks:`` section: each named check against its limit (see :mod:`workbench.checks`).

    ``max_tracking_error`` (rad or m): max over ticks and joints of |q − q_ref|;
    ``max_final_error`` (rad or m): max over joints of |q − q_ref| at the last tick, the end of
    ``track.settle``; ``max_tau_ratio``: max |τ_cmd| / τ_max; ``max_ee_force`` (N); and
    ``max_defect``: the plan's collocation defect; ``min_position_margin`` (rad or m, at
    least): the smallest distance to a position limit; ``max_dq_ratio``: max |q̇| / q̇_max;
    ``press_force_tolerance`` (N): max |f − target| in the press window after
    ``press_settle`` (s, default 0.1); ``min_clearance`` (m, at least): the links and the
    tool point to every obstacle and to the contact surface outside the press window.

    The limits the model has are checked when the file does not name them (see
    :data:`workbench.checks.DEFAULT_CHECKS`); ``off`` (or ``false``, or ``null``) turns a
    check off: it is then listed as not checked.
    """

    max_tracking_error: CheckLimit = None
    max_final_error: CheckLimit = None
    max_tau_ratio: CheckLimit = None
    max_ee_force: CheckLimit = None
    max_defect: CheckLimit = None
    min_position_margin: CheckLimit = None
    max_dq_ratio: CheckLimit = None
    press_force_tolerance: CheckLimit = None
    min_clearance: CheckLimit = None
    press_settle: Num | None = None     # s; None: 0.1 s

    @field_validator("press_settle")
    @classmethod
    def _settle(cls, v):
        if v is not None and v < 0:
            raise ValueError(f"press_settle must be >= 0 s, got {v}")
        return v

    def turned_off(self, name: str) -> bool:
        """Whether the file turns check ``name`` off (names it with ``off`` / ``null``)."""
        return name in self.model_fields_set and getattr(self, name, None) is None


PLOTS = choices.PLOTS


class ReportSpec(Strict):
    plots: list[Literal[PLOTS]] = Field(default_factory=lambda: list(PLOTS))  # type: ignore[valid-type]
    animation: bool = False
    formats: list[Literal["png", "svg", "pdf"]] = Field(default_factory=lambda: ["png"])


class _Cache:
    """A built value a copy or a pickle of the problem does not carry (it is rebuilt there:
    CasADi Functions and coal shapes need not copy)."""

    __slots__ = ("value", "filled")

    def __init__(self):
        self.value, self.filled = None, False

    def set(self, v):
        self.value, self.filled = v, True

    def __deepcopy__(self, memo):
        return _Cache()

    def __reduce__(self):
        return (_Cache, ())


class Problem(Strict):
    model: ModelSpec
    limits: LimitsSpec | None = None
    task: Task
    plan: PlanSpec = Field(default_factory=PlanSpec)
    retime: RetimeSpec | None = None
    track: TrackSpec | None = None
    checks: ChecksSpec | None = None
    report: ReportSpec | None = None

    _name: str = PrivateAttr("problem")
    _path: Path | None = PrivateAttr(None)
    _raw: dict = PrivateAttr(default_factory=dict)
    _model: Any = PrivateAttr(None)
    _bounds: Any = PrivateAttr(None)
    _collision: Any = PrivateAttr(default_factory=lambda: _Cache())

    @property
    def name(self) -> str:
        return self._name

    @property
    def path(self) -> Path | None:
        return self._path

    @property
    def base_dir(self) -> Path:
        return self._path.parent if self._path is not None else Path.cwd()

    @property
    def raw(self) -> dict:
        """The problem as a plain dict, overrides applied (what a run folder saves)."""
        return copy.deepcopy(self._raw)

    @property
    def bounds(self) -> Limits:
        if self._bounds is None:
            self.resolve()
        return self._bounds

    def build_model(self) -> Model:
        """The model this problem names, with its resolved limits (built once, cached)."""
        if self._model is None:
            self.resolve()
        return self._model

    def resolve(self) -> "Problem":
        """Build the model, resolve the limits, check the file against both, then broadcast
        every per-joint list to its full length (see :mod:`.resolve`)."""
        model = build_model_cached(self.model)
        self._bounds = resolve_limits(self, model)
        self._model = model.with_limits(self._bounds)
        check_against_model(self, self._model)
        fill_from_model(self, self._model)
        self._collision = _Cache()
        self.collision()          # link geometry errors (names, meshes) at load
        return self

    def collision(self):
        """What the task keeps clear (:class:`~workbench.collision.setup.Collision`: the
        obstacles, the links' geometry, the margin), or None; built once."""
        if not self._collision.filled:
            from ..collision.setup import collision_setup

            self._collision.set(collision_setup(self, self.build_model()))
        return self._collision.value
