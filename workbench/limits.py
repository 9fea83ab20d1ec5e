"""The limits on everything in a file that sizes memory or time: one table, checked at load.

A problem file is data from anywhere; a number in it must not be able to take gigabytes or
hours before the first error. Each entry of :data:`LIMITS` bounds one such number; the
message of a refusal names the key, the limit, a memory or time estimate where that is the
reason, and how to raise it:

* ``--allow-large`` on ``validate``, ``run``, ``sweep`` and ``bench`` (or the environment
  variable ``WORKBENCH_ALLOW_LARGE=1``, which worker processes inherit) lifts every limit to
  its ``large`` value (``None``: no limit);
* ``WORKBENCH_LIMIT_<NAME>=value`` sets one limit (``<NAME>`` is the key upper-cased with
  ``.`` as ``_``: ``WORKBENCH_LIMIT_PLAN_INTERVALS=20000``).

The table is documented in ``docs/limits.md`` (a test checks that every key is there).
What is never allowed (``refine.tol <= 0``, a negative seed, fewer than a few tracking
samples) is not a limit and is not lifted.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING

from .errors import ConfigError

if TYPE_CHECKING:
    from .problem.schema import Problem

ENV_ALLOW = "WORKBENCH_ALLOW_LARGE"
ENV_PREFIX = "WORKBENCH_LIMIT_"
HOW = "raise it with --allow-large (or WORKBENCH_ALLOW_LARGE=1), or set {env}=<value>"


@dataclass(frozen=True)
class Limit:
    key: str
    value: float              # the default bound
    what: str                 # what it bounds (for the message and docs/limits.md)
    large: float | None       # the bound under --allow-large (None: none)
    bytes_each: float | None = None   # a memory estimate per unit, for the message
    lower: bool = False       # a lower bound (the value must be >= it) instead of an upper

    @property
    def env(self) -> str:
        return ENV_PREFIX + self.key.upper().replace(".", "_")


LIMITS: dict[str, Limit] = {lim.key: lim for lim in [
    Limit("yaml.bytes", 1_000_000, "size of a problem or suite file, in bytes (checked "
          "before reading)", None),
    Limit("yaml.nodes", 100_000, "YAML nodes of a file with every alias expanded", 10_000_000),
    Limit("plan.intervals", 5_000, "plan.intervals (collocation intervals)", None,
          bytes_each=35e3),
    Limit("plan.mesh_intervals", 20_000, "intervals of the refined mesh "
          "(plan.refine.max_intervals)", None, bytes_each=35e3),
    Limit("refine.max_passes", 10, "plan.refine.max_passes", 100),
    Limit("refine.tol", 1e-12, "plan.refine.tol (smallest; each pass can split an interval "
          "in 4)", 1e-300, lower=True),
    Limit("retime.gridpoints", 10_000, "retime.gridpoints", None, bytes_each=5e3),
    Limit("track.samples", 1_000_000, "tracking samples: track.rate x (the task duration + track.settle)",
          None, bytes_each=400.0),
    Limit("track.substeps", 100, "track.substeps (plant steps per tick)", None),
    Limit("sweep.points", 1_000, "points of a sweep (the product of the --grid sizes) or "
          "cases of a bench suite", None),
    Limit("model.joints", 30, "joints of a model built symbolically (URDF, n_link_planar, "
          "lagrangian coordinates)", None),
    Limit("urdf.bytes", 20_000_000, "size of a URDF file, in bytes (checked before reading)",
          None),
    Limit("urdf.elements", 1_000, "links + joints of a URDF file (counted in its XML before "
          "pinocchio parses it; pinocchio's parser crashes on a 5,000-link chain)", 3_000),
    Limit("task.obstacles", 200, "task.obstacles (obstacles of one task)", None),
    Limit("collision.pairs", 2_000, "pairs the plan and the exact check keep apart (link "
          "capsules x obstacles + self pairs)", None, bytes_each=2e5),
    Limit("collision.mesh_bytes", 50_000_000, "size of one collision mesh file, in bytes "
          "(checked before loading)", None),
    Limit("latex.terms", 100, "terms of the expanded energies for the printed equations "
          "(model.latex); above it the LaTeX is skipped with a note", None),
]}

# never lifted: a tracking run needs a few samples over the motion to measure anything
MIN_TRACK_SAMPLES = 10

# never lifted: magnitudes beyond which a number in a file is an error, not a size (1e300
# overflows the solver's products; an angle of 1e6 rad is noise)
#: largest |length| (m), |coordinate| of a point or direction, |force| (N), objective weight
MAX_MAGNITUDE = 1e6
#: largest |angle| (rad) of an rpy or a planar angle (16 turns)
MAX_ANGLE = 100.0
#: largest |mass| (kg) or |inertia entry| (kg m^2) of a URDF link
MAX_MASS = 1e9


def allow_large() -> bool:
    return os.environ.get(ENV_ALLOW, "").strip().lower() in ("1", "true", "yes", "on")


def set_allow_large(on: bool = True) -> None:
    """What ``--allow-large`` does (through the environment, so that workers see it too)."""
    if on:
        os.environ[ENV_ALLOW] = "1"
    else:
        os.environ.pop(ENV_ALLOW, None)


def bound(key: str) -> float | None:
    """The limit in force for ``key`` (None: none): the environment, else the table."""
    lim = LIMITS[key]
    text = os.environ.get(lim.env)
    if text:
        try:
            return float(text)
        except ValueError:
            raise ConfigError(f"expected a number, got {text!r}", lim.env) from None
    if allow_large():
        return lim.large
    return lim.value


def _size(n: float) -> str:
    for unit, k in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= k:
            return f"{n / k:.3g} {unit}"
    return f"{n:.0f} B"


def _num(x: float) -> str:
    return f"{int(x):,}" if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


def message(key: str, value: float, what: str | None = None, extra: str = "") -> str:
    """``<what> = <value> is over the limit <bound> (about 3.5 GB); raise it with ...``."""
    lim = LIMITS[key]
    b = bound(key)
    rel = "under" if lim.lower else "over"
    est = ""
    if lim.bytes_each is not None:
        est = f" (about {_size(value * lim.bytes_each)} of memory)"
    return (f"{what or lim.what} = {_num(value)} is {rel} the limit {_num(b)}{est}{extra}; "
            + HOW.format(env=lim.env))


def exceeds(key: str, value: float) -> bool:
    b = bound(key)
    if b is None:
        return False
    return value < b if LIMITS[key].lower else value > b


def check(key: str, value: float, path: str | None = None, what: str | None = None,
          extra: str = "") -> None:
    """Raise :class:`ConfigError` at ``path`` when ``value`` is beyond the limit ``key``."""
    if exceeds(key, value):
        raise ConfigError(message(key, value, what, extra), path)


def field_check(key: str, value: float, what: str | None = None) -> None:
    """For a pydantic validator: a ValueError (pydantic adds the key path)."""
    if exceeds(key, value):
        raise ValueError(message(key, value, what))


def _durations(prob: "Problem") -> tuple[float, float]:
    d = prob.task.duration
    if prob.task.free_time:
        return float(d.min), float(d.max)
    return float(prob.task.T_guess), float(prob.task.T_max)


def _samples_blame(prob: "Problem", changed) -> str:
    """The key a refusal of track.samples names: the one of task.duration and track.rate
    that ``changed`` (the ``--set`` keys) set, else the rate when it is above its default
    1000 Hz, else the duration."""
    dur = "task.duration.max" if prob.task.free_time else "task.duration"
    keys = {str(k).strip(".") for k in changed or ()}
    dur_set = any(k in ("task", "task.duration") or k.startswith("task.duration.")
                  for k in keys)
    rate_set = any(k in ("track", "track.rate") for k in keys)
    if dur_set != rate_set:
        return dur if dur_set else "track.rate"
    return "track.rate" if prob.track.rate > 1000.0 else dur


def check_problem(prob: "Problem", changed=()) -> None:
    """The limits that need more than one key (run by the loader, before the model is built):
    tracking samples over the motion, and the refined mesh. ``changed``: the keys set on
    the command line (a refusal names the one that made it)."""
    pl = prob.plan
    if pl.refine is not None and pl.intervals > pl.refine.max_intervals:
        raise ConfigError(f"plan.intervals = {pl.intervals} is more than the refined mesh may "
                          f"have (max_intervals = {pl.refine.max_intervals})",
                          "plan.refine.max_intervals")
    tr = prob.track
    if tr is not None:
        t_min, t_max = _durations(prob)
        settle = float(getattr(tr, "settle", 0.0) or 0.0)     # s held after the motion
        n_max = tr.rate * (t_max + settle)
        span = f"({t_max:g} + {settle:g}) s" if settle else f"{t_max:g} s"
        if not math.isfinite(n_max) or exceeds("track.samples", n_max):
            raise ConfigError(message("track.samples", n_max,
                                      f"track.rate x (task duration + settle) = {tr.rate:g} Hz"
                                      f" x {span}"), _samples_blame(prob, changed))
        n_min = tr.rate * t_min
        if n_min < MIN_TRACK_SAMPLES:
            raise ConfigError(f"{tr.rate:g} Hz gives {n_min:.3g} samples over the "
                              f"{t_min:g} s motion; a tracking run needs at least "
                              f"{MIN_TRACK_SAMPLES} (rate >= {MIN_TRACK_SAMPLES / t_min:g} Hz)",
                              "track.rate")
