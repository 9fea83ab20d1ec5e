"""The problem file: pydantic schema, defaults, broadcasting, overrides, validation.

``load_problem(path, overrides)`` reads a YAML problem (see ``docs``/README and the
format spec), applies ``--set`` style overrides, validates every key (unknown keys are an
error naming their path), resolves paths relative to the file, builds the model once to
check list lengths and limits against it, and returns a :class:`Problem`.

After loading, every per-joint list is broadcast to its full length (nq, or nu for ``tau``),
and ``problem.bounds`` holds the resolved :class:`~workbench.models.model.Limits` (model
defaults, e.g. from the URDF, overridden by the ``limits:`` section).
"""
from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Annotated, Any, Literal, Mapping

import numpy as np
import yaml
from pydantic import (BaseModel, BeforeValidator, ConfigDict, Field, PrivateAttr, ValidationError,
                      field_validator, model_validator)

from .errors import ConfigError
from .plan.options import check_plan_options
from .models.model import Limits, Model


# ---------------------------------------------------------------------------------------
# YAML: PyYAML follows YAML 1.1, which reads `5.0e4` and `1e-6` as strings; engineers write
# them as numbers, so the loader resolves YAML 1.2 floats.
import re


class _Loader(yaml.SafeLoader):
    pass


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
    |\.[0-9_]+(?:[eE][-+][0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."))


def yaml_load(text: str):
    """Parse YAML text with YAML 1.2 number rules (``5.0e4`` is a float)."""
    return yaml.load(text, Loader=_Loader)


# ---------------------------------------------------------------------------------------
# field types
def _number(v):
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


def _finite(v):
    """A finite number (times, weights, positions, gains: inf there is a mistake)."""
    v = _number(v)
    if not math.isfinite(v):
        raise ValueError(f"expected a finite number, got {v}")
    return v


def _whole(v):
    """An integer; YAML's true/false are not numbers, and 50.5 intervals is a mistake."""
    if isinstance(v, bool):
        raise ValueError(f"expected an integer, got {v!r}")
    if isinstance(v, float) and v.is_integer():
        return int(v)
    return v


def _scalar_or_list(v, number=_number):
    if isinstance(v, (list, tuple)):
        if not v:
            raise ValueError("expected a number or a non-empty list of numbers, got []")
        return [number(x) for x in v]
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return number(v)            # its own message: NaN, inf
    raise ValueError(f"expected a number or a list of numbers, got {v!r}")


def _finite_scalar_or_list(v):
    return _scalar_or_list(v, _finite)


def _vector(v):
    if not isinstance(v, (list, tuple)) or not v:
        raise ValueError(f"expected a list of numbers, got {v!r}")
    return [_finite(x) for x in v]


def _duration(v):
    if isinstance(v, Mapping):
        return v
    try:
        return _finite(v)
    except ValueError:
        raise ValueError(f"expected a number (fixed final time) or a mapping "
                         f"{{free: true, min, max, guess}}, got {v!r}") from None


Num = Annotated[float, BeforeValidator(_finite)]
NumOrInf = Annotated[float, BeforeValidator(_number)]
Int = Annotated[int, BeforeValidator(_whole)]
ScalarOrList = Annotated[Any, BeforeValidator(_scalar_or_list)]          # limits: inf allowed
FiniteScalarOrList = Annotated[Any, BeforeValidator(_finite_scalar_or_list)]
Vector = Annotated[list, BeforeValidator(_vector)]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=False)


# ---------------------------------------------------------------------------------------
# model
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

    @model_validator(mode="after")
    def _one_form(self):
        forms = [k for k in ("builtin", "urdf", "lagrangian") if getattr(self, k) is not None]
        if len(forms) != 1:
            raise ValueError("exactly one of 'builtin', 'urdf', 'lagrangian' is required, got "
                             + (", ".join(forms) if forms else "none"))
        if self.params is not None and self.builtin is None:
            raise ValueError("'params' goes with 'builtin' (a lagrangian model has its own params)")
        if self.urdf is None:
            for key in ("base", "tip", "lock", "gravity"):
                if getattr(self, key) is not None:
                    raise ValueError(f"'{key}' goes with 'urdf'")
        elif self.gravity is not None and len(self.gravity) != 3:
            raise ValueError(f"gravity needs 3 numbers, got {len(self.gravity)}")
        return self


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


class Objective(Strict):
    effort: Num = 0.0
    time: Num = 0.0
    energy: Num = 0.0
    smoothness: Num = 0.0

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
            self.force = _vector(self.force)
        else:
            if len(self.force) != len(self.t):
                raise ValueError(f"profile has {len(self.t)} times but {len(self.force)} forces")
            self.force = [_vector(f) for f in self.force]
            if any(b < a for a, b in zip(self.t, self.t[1:])):
                raise ValueError("profile times must be increasing")
        return self

    def force_at(self, t) -> np.ndarray:
        """(dim,) or (dim, K) force the tool applies on the world at time(s) t."""
        if self.t is None:
            f = np.asarray(self.force, float)
            return f if np.ndim(t) == 0 else np.repeat(f[:, None], np.size(t), axis=1)
        F = np.asarray(self.force, float)  # (K, dim)
        out = np.vstack([np.interp(np.atleast_1d(t), self.t, F[:, i]) for i in range(F.shape[1])])
        return out[:, 0] if np.ndim(t) == 0 else out


class Ball(Strict):
    center: Vector
    radius: Num

    @field_validator("radius")
    @classmethod
    def _pos(cls, v):
        if v <= 0:
            raise ValueError(f"radius must be > 0, got {v}")
        return v


class Obstacle(Strict):
    circle: Ball | None = None
    sphere: Ball | None = None

    @model_validator(mode="after")
    def _one(self):
        if (self.circle is None) == (self.sphere is None):
            raise ValueError("an obstacle is exactly one of 'circle' (planar) or 'sphere' (3-D)")
        b = self.circle or self.sphere
        want = 2 if self.circle is not None else 3
        if len(b.center) != want:
            raise ValueError(f"{'circle' if want == 2 else 'sphere'} center needs {want} numbers,"
                             f" got {len(b.center)}")
        return self

    @property
    def ball(self) -> Ball:
        return self.circle or self.sphere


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
    stiffness: Num = 5.0e4
    damping: Num = 500.0
    press: Press | None = None


class Task(Strict):
    start: State = Field(default_factory=State)
    goal: State = Field(default_factory=State)
    duration: Annotated[Any, BeforeValidator(_duration)]
    objective: Objective = Field(default_factory=lambda: Objective(effort=1.0))
    waypoints: list[Waypoint] = Field(default_factory=list)
    ee_load: EELoad | None = None
    obstacles: list[Obstacle] = Field(default_factory=list)
    contact: Contact | None = None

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
    max_passes: Int = Field(5, ge=1, le=100)


class PlanSpec(Strict):
    method: Literal["trapezoidal", "hermite_simpson", "radau", "multiple_shooting"] = "hermite_simpson"
    intervals: Int = Field(50, ge=1, le=100000)
    degree: Int = Field(3, ge=1, le=9)
    dynamics: Literal["implicit", "explicit"] = "implicit"
    solver: Literal["ipopt", "fatrop", "sqp"] = "ipopt"
    options: dict[str, Any] = Field(default_factory=dict)
    guess: str = "linear"
    refine: Refine | None = None
    substeps: Int = Field(4, ge=1, le=1000)   # multiple_shooting: RK4 steps per interval

    @model_validator(mode="after")
    def _degree(self):
        if self.method == "radau" and not 2 <= self.degree <= 5:
            raise ValueError(f"radau degree must be 2..5, got {self.degree}")
        return self

    @field_validator("options")
    @classmethod
    def _options(cls, v, info):
        # an allow-list per solver: nothing that compiles, loads or writes (a file is data)
        return check_plan_options(v, info.data.get("solver", "ipopt"))


class RetimeSpec(Strict):
    method: Literal["toppra", "ocp"] = "toppra"
    path: Literal["plan", "waypoints"] = "plan"
    gridpoints: Int = Field(400, ge=10, le=100000)
    constraints: list[Literal["dq", "ddq", "tau", "dddq"]] = Field(
        default_factory=lambda: ["dq", "ddq", "tau"])
    margin: Num = 1.0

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


class Payload(Strict):
    mass: Num
    com: Vector | None = None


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


class TrackSpec(Strict):
    trajectory: Literal["plan", "retimed"] | None = None
    controller: Literal["pd", "computed_torque", "qp", "tvlqr"] = "computed_torque"
    rate: Num = 1000.0
    gains: Gains = Field(default_factory=Gains)
    model_error: ModelError = Field(default_factory=ModelError)
    noise: Noise = Field(default_factory=Noise)
    seed: Int = 0
    substeps: Int = Field(4, ge=1, le=100)   # RK4 plant steps per controller tick

    @field_validator("rate")
    @classmethod
    def _rate(cls, v):
        if v <= 0:
            raise ValueError(f"rate must be > 0 Hz, got {v}")
        return v


class ChecksSpec(Strict):
    max_tracking_error: Num | None = None
    max_tau_ratio: Num | None = None
    max_ee_force: Num | None = None
    max_defect: Num | None = None


PLOTS = ("joints", "torques", "phase", "ee_path", "velocity_profile", "tracking", "ee_force")


class ReportSpec(Strict):
    plots: list[Literal[PLOTS]] = Field(default_factory=lambda: list(PLOTS))  # type: ignore[valid-type]
    animation: bool = False
    formats: list[Literal["png", "svg", "pdf"]] = Field(default_factory=lambda: ["png"])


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
        model = build_model_cached(self.model)
        self._bounds = _resolve_limits(self, model)
        self._model = model.with_limits(self._bounds)
        _check_against_model(self, self._model)
        return self


# ---------------------------------------------------------------------------------------
_TYPE_LOCS = ("float", "int", "str", "list", "dict", "bool")


def _fmt_loc(loc) -> str:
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


def _format_validation_error(exc: ValidationError, prefix: tuple = ()) -> ConfigError:
    """One ConfigError for a pydantic error: ``path: message (got value)`` per problem,
    the first on the first line; ``prefix`` is prepended to every location."""
    lines = []
    for err in exc.errors(include_url=False):
        loc = list(prefix) + list(err.get("loc", ()))
        if err["type"] == "extra_forbidden":
            parent = _fmt_loc(loc[:-1]) or "(top level)"
            lines.append(f"{parent}: unknown key '{loc[-1]}'")
            continue
        path = _fmt_loc(loc) or "(top level)"
        msg = err.get("msg", "invalid")
        msg = msg.removeprefix("Value error, ").removeprefix("Assertion failed, ")
        if err["type"] == "missing":
            parent = _fmt_loc(loc[:-1]) or "(top level)"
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


def _parse_override_value(text: str):
    try:
        return yaml_load(text)
    except yaml.YAMLError:
        return text


def apply_overrides(raw: dict, overrides: Mapping[str, Any] | None) -> dict:
    """Set dotted keys (``plan.intervals``) in a copy of ``raw``; values given as strings
    are read as YAML (``200`` -> int, ``[1, 2]`` -> list)."""
    out = copy.deepcopy(raw)
    for key, value in (overrides or {}).items():
        if isinstance(value, str):
            value = _parse_override_value(value)
        parts = [p for p in str(key).split(".") if p]
        if not parts:
            raise ConfigError(f"empty override key {key!r}")
        node = out
        for i, p in enumerate(parts[:-1]):
            nxt = node.get(p) if isinstance(node, dict) else None
            if nxt is None:
                nxt = {}
                node[p] = nxt
            elif not isinstance(nxt, dict):
                raise ConfigError(f"cannot set '{key}': '{'.'.join(parts[:i + 1])}' is not a "
                                  f"mapping (it is {nxt!r})", "--set")
            node = nxt
        node[parts[-1]] = value
    return out


def parse_set_args(items) -> dict:
    """``["plan.intervals=200", ...]`` -> ``{"plan.intervals": "200"}``."""
    out = {}
    for item in items or []:
        if "=" not in item:
            raise ConfigError(f"expected key=value, got {item!r}", "--set")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def problem_from_dict(raw: Mapping, *, name: str = "problem", path: str | Path | None = None,
                      overrides: Mapping[str, Any] | None = None, resolve: bool = True) -> Problem:
    if not isinstance(raw, Mapping):
        raise ConfigError(f"a problem file is a mapping of sections, got {type(raw).__name__}")
    raw = apply_overrides(dict(raw), overrides)
    base = Path(path).resolve().parent if path is not None else Path.cwd()
    data = copy.deepcopy(raw)
    m = data.get("model")
    if (isinstance(m, dict) and isinstance(m.get("urdf"), str)
            and m.get("builtin") is None and m.get("lagrangian") is None):
        p = Path(m["urdf"])
        if not p.is_absolute():
            p = base / p
        if not p.is_file():
            raise ConfigError(f"URDF file not found: {m['urdf']!r} (looked at {p})", "model.urdf")
        m["urdf"] = str(p)
    plan = data.get("plan")
    if isinstance(plan, dict) and isinstance(plan.get("guess"), str) and plan["guess"] not in (
            "linear", "toppra"):
        gp = Path(plan["guess"]).expanduser()
        if not gp.is_absolute():
            # a path typed on the command line is relative to where it was typed; one in the
            # file is relative to the file
            from_cli = any(k.strip(".") == "plan.guess" for k in (overrides or {}))
            gp = (Path.cwd() if from_cli else base) / gp
        if not gp.is_file():
            raise ConfigError(f"expected 'linear', 'toppra' or the path of a saved plan or "
                              f"trajectory (.npz); no file {str(gp)!r}", "plan.guess")
        plan["guess"] = str(gp)
    try:
        prob = Problem.model_validate(data)
    except ValidationError as exc:
        raise _format_validation_error(exc) from None
    prob._name = name
    prob._path = Path(path).resolve() if path is not None else None
    prob._raw = raw
    if resolve:
        prob.resolve()
    return prob


def load_problem(path: str | Path, overrides: Mapping[str, Any] | None = None,
                 resolve: bool = True) -> Problem:
    """Read, validate and resolve a problem file. Raises :class:`ConfigError`."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"problem file not found: {str(path)!r}")
    try:
        raw = yaml_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from None
    if raw is None:
        raise ConfigError(f"{path}: the file is empty")
    return problem_from_dict(raw, name=path.stem, path=path, overrides=overrides, resolve=resolve)


# ---------------------------------------------------------------------------------------
_MODEL_CACHE: dict = {}


def build_model_cached(spec: ModelSpec, mass_scale: float = 1.0) -> Model:
    """Build (once per spec, file contents and mass scale) the model a spec names."""
    from .models.library import build_model
    key_spec = spec.model_dump_json()
    stamp = None
    if spec.urdf is not None:
        try:
            stamp = Path(spec.urdf).stat().st_mtime_ns
        except OSError:
            stamp = None
    key = (key_spec, stamp, float(mass_scale))
    if key not in _MODEL_CACHE:
        _MODEL_CACHE[key] = build_model(spec, mass_scale=mass_scale)
    return _MODEL_CACHE[key]


def _broadcast(value, n: int, path: str, what: str) -> np.ndarray:
    if isinstance(value, list):
        if len(value) != n:
            raise ConfigError(f"expected {n} values ({what}), got {len(value)}: {value}", path)
        return np.asarray(value, float)
    return np.full(n, float(value))


def _resolve_limits(prob: Problem, model: Model) -> Limits:
    lim = model.limits
    nq, nu = model.nq, model.nu
    spec = prob.limits
    kw = {}
    if spec is not None:
        what_q = f"one per joint, nq = {nq}"
        if spec.q is not None:
            if spec.q.lower is not None:
                kw["q_lower"] = _broadcast(spec.q.lower, nq, "limits.q.lower", what_q)
            if spec.q.upper is not None:
                kw["q_upper"] = _broadcast(spec.q.upper, nq, "limits.q.upper", what_q)
        for key, attr in (("dq", "dq_max"), ("ddq", "ddq_max"), ("dddq", "dddq_max")):
            sec = getattr(spec, key)
            if sec is not None:
                kw[attr] = _broadcast(sec.max, nq, f"limits.{key}.max", what_q)
        if spec.tau is not None:
            kw["tau_max"] = _broadcast(spec.tau.max, nu, "limits.tau.max",
                                       f"one per actuator, nu = {nu}")
        if spec.ee_force is not None:
            if spec.ee_force.max <= 0:
                raise ConfigError(f"must be > 0, got {spec.ee_force.max}", "limits.ee_force.max")
            model.require_tip("limits.ee_force")
            kw["ee_force_max"] = spec.ee_force.max
    out = lim.updated(**kw)
    lo, hi = out.q_lower, out.q_upper
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        i = int(bad[0])
        raise ConfigError(f"lower > upper for joint {i} ({model.joint_names[i]}): "
                          f"{lo[i]} > {hi[i]}", "limits.q")
    for attr, key in (("dq_max", "dq"), ("ddq_max", "ddq"), ("dddq_max", "dddq"),
                      ("tau_max", "tau")):
        v = getattr(out, attr)
        if np.any(v <= 0):
            i = int(np.flatnonzero(v <= 0)[0])
            raise ConfigError(f"max must be > 0, got {v[i]} at index {i}", f"limits.{key}.max")
    return out


def _check_against_model(prob: Problem, model: Model) -> None:
    """Lengths against nq/nu/tip dimension, and start/goal/waypoints inside the limits."""
    nq = model.nq
    lim = model.limits
    task = prob.task
    what = f"one per joint, nq = {nq}"
    for sname in ("start", "goal"):
        st = getattr(task, sname)
        for key in ("q", "dq"):
            v = getattr(st, key)
            if v is None:
                continue
            arr = _broadcast(v, nq, f"task.{sname}.{key}", what)
            setattr(st, key, arr.tolist())
            if key == "q":
                for i in range(nq):
                    if not lim.q_lower[i] <= arr[i] <= lim.q_upper[i]:
                        raise ConfigError(
                            f"q[{i}] = {arr[i]} ({model.joint_names[i]}) is outside the limits "
                            f"[{lim.q_lower[i]}, {lim.q_upper[i]}]", f"task.{sname}.q")
            else:
                for i in range(nq):
                    if abs(arr[i]) > lim.dq_max[i]:
                        raise ConfigError(f"dq[{i}] = {arr[i]} exceeds the limit {lim.dq_max[i]}",
                                          f"task.{sname}.dq")
    T = task.T_max
    for k, wp in enumerate(task.waypoints):
        p = f"task.waypoints[{k}]"
        if not 0 <= wp.t <= T:
            raise ConfigError(f"t = {wp.t} is outside [0, {T}]", f"{p}.t")
        if wp.q is not None:
            arr = _broadcast(wp.q, nq, f"{p}.q", what)
            wp.q = arr.tolist()
            for i in range(nq):
                if not lim.q_lower[i] - wp.tol <= arr[i] <= lim.q_upper[i] + wp.tol:
                    raise ConfigError(f"q[{i}] = {arr[i]} is outside the limits "
                                      f"[{lim.q_lower[i]}, {lim.q_upper[i]}]", f"{p}.q")
        else:
            model.require_tip(f"{p}.ee")
            if len(wp.ee) != model.tip_dim:
                raise ConfigError(f"expected {model.tip_dim} coordinates (the tool's dimension), "
                                  f"got {len(wp.ee)}", f"{p}.ee")
    if task.ee_load is not None:
        model.require_tip("task.ee_load")
        forces = [task.ee_load.force] if task.ee_load.t is None else task.ee_load.force
        for f in forces:
            if len(f) != model.tip_dim:
                raise ConfigError(f"expected {model.tip_dim} components, got {len(f)}",
                                  "task.ee_load.force")
    for k, ob in enumerate(task.obstacles):
        model.require_tip(f"task.obstacles[{k}]")
        if len(ob.ball.center) != model.tip_dim:
            kind = "circle" if ob.circle is not None else "sphere"
            raise ConfigError(f"a {kind} does not fit a {model.tip_dim}-D tool "
                              f"(use {'circle' if model.tip_dim == 2 else 'sphere'})",
                              f"task.obstacles[{k}]")
    if task.contact is not None:
        model.require_tip("task.contact")
        c = task.contact
        if len(c.surface.point) != model.tip_dim:
            raise ConfigError(f"expected {model.tip_dim} coordinates, got {len(c.surface.point)}",
                              "task.contact.surface")
        if c.press is not None:
            if c.press.end > T + 1e-12:
                raise ConfigError(f"end = {c.press.end} is after the final time {T}",
                                  "task.contact.press.end")
            if c.press.at is not None and len(c.press.at) != model.tip_dim:
                raise ConfigError(f"expected {model.tip_dim} coordinates, got {len(c.press.at)}",
                                  "task.contact.press.at")
    if prob.track is not None:
        tr = prob.track
        for key in ("kp", "kd"):
            v = getattr(tr.gains, key)
            setattr(tr.gains, key, _broadcast(v, nq, f"track.gains.{key}", what).tolist())
        if tr.model_error.payload is not None:
            model.require_tip("track.model_error.payload")
        if tr.trajectory is None:
            tr.trajectory = "retimed" if prob.retime is not None else "plan"
        if tr.trajectory == "retimed" and prob.retime is None:
            raise ConfigError("'retimed' needs a retime: section", "track.trajectory")
        if tr.controller != "tvlqr" and model.nu < nq:
            raise ConfigError(f"controller '{tr.controller}' needs every joint driven; model "
                              f"'{model.name}' is underactuated (nu = {model.nu} < nq = {nq}): "
                              "use tvlqr", "track.controller")
    if prob.checks is not None and prob.checks.max_ee_force is not None:
        model.require_tip("checks.max_ee_force")
    if prob.checks is not None and prob.track is None:
        need = [k for k in ("max_tracking_error", "max_tau_ratio", "max_ee_force")
                if getattr(prob.checks, k) is not None]
        if need:
            raise ConfigError(f"{', '.join(need)} judge a tracking run: add a track: section "
                              "or remove them", "checks")
    if prob.retime is not None:
        rt = prob.retime
        table = {"dq": lim.dq_max, "ddq": lim.ddq_max, "tau": lim.tau_max, "dddq": lim.dddq_max}
        explicit = "constraints" in rt.model_fields_set
        for c in rt.constraints:
            if not np.any(np.isfinite(table[c])) and (explicit or c == "dddq"):
                raise ConfigError(f"constraint '{c}' has no finite limit on this model: set "
                                  f"limits.{c}.max or leave '{c}' out", "retime.constraints")
        if rt.path == "waypoints" and any(w.ee is not None for w in task.waypoints):
            raise ConfigError("path: waypoints is a spline through joint-space waypoints; "
                              "task.waypoints has tool-space (ee) ones: use path: plan",
                              "retime.path")
    if prob.retime is not None and prob.retime.path == "waypoints":
        if task.start.q is None or task.goal.q is None:
            raise ConfigError("path: waypoints needs task.start.q and task.goal.q", "retime.path")
