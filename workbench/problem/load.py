"""Loading: a YAML file or a mapping -> overrides applied -> paths resolved -> validated.

``load_problem(path, overrides)`` reads a YAML problem (see the README and the format
spec), applies ``--set`` style overrides, validates every key (unknown keys are an error
naming their path), resolves paths relative to the file, builds the model once to check
list lengths and limits against it, and returns a :class:`~.schema.Problem`.
"""
from __future__ import annotations

import copy
from pathlib import Path
from typing import Any, Mapping

from pydantic import ValidationError

from ..errors import ConfigError, format_validation_error
from .overrides import apply_overrides
from .schema import Problem
from ..limits import check_problem
from .yaml_io import read_yaml_file


def _resolve_paths(data: dict, base: Path, overrides: Mapping[str, Any] | None) -> None:
    """Make ``model.urdf`` and a ``plan.guess`` file absolute (in place), or refuse a missing
    file: relative to the problem file, or to the working directory for a ``--set`` value."""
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


#: characters of one line of a validation message (a value it quotes is cut to fit)
MAX_LINE = 400


def _cut(line: str) -> str:
    return line if len(line) <= MAX_LINE else \
        line[:MAX_LINE - 40] + f"... ({len(line):,} characters in all)"


def _with_hints(exc: ValidationError) -> ConfigError:
    """The ConfigError of a validation error, each unknown key followed by the known keys
    close to it (``task: unknown key 'duraton'; did you mean 'duration'?``)."""
    from .suggest import unknown_key_hints
    err = format_validation_error(exc)
    lines = [_cut(ln) for ln in getattr(err, "errors", [str(err)])]
    hints = unknown_key_hints(exc, Problem)
    if len(hints) != len(lines):
        hints = [""] * len(lines)
    lines = [ln if not h else f"{ln} {h}" if h.startswith("(") else f"{ln}; {h}"
             for ln, h in zip(lines, hints)]
    # a typo first: it explains the "missing required key" of the key it meant
    lines = sorted(lines, key=lambda ln: "did you mean" not in ln)
    out = ConfigError("\n".join(lines))
    out.errors = lines
    return out


def problem_from_dict(raw: Mapping, *, name: str = "problem", path: str | Path | None = None,
                      overrides: Mapping[str, Any] | None = None, resolve: bool = True) -> Problem:
    """Validate a problem mapping (``path``, when given, is the file it came from: relative
    paths are resolved against its folder); ``resolve=False`` leaves the model unbuilt."""
    if not isinstance(raw, Mapping):
        raise ConfigError(f"a problem file is a mapping of sections, got {type(raw).__name__}")
    raw = apply_overrides(dict(raw), overrides)
    base = Path(path).resolve().parent if path is not None else Path.cwd()
    data = copy.deepcopy(raw)
    _resolve_paths(data, base, overrides)
    try:
        prob = Problem.model_validate(data)
    except ValidationError as exc:
        raise _with_hints(exc) from None
    check_problem(prob, changed=overrides or ())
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
    if path.is_dir():
        raise ConfigError(f"{str(path)!r} is a folder, not a problem file: name one of its "
                          f"*.yaml files (`workbench validate {path}` validates each)")
    if not path.is_file():
        raise ConfigError(f"problem file not found: {str(path)!r}")
    raw = read_yaml_file(path, "problem file")
    if raw is None:
        raise ConfigError(f"{path}: the file is empty")
    if (isinstance(raw, dict) and ("problems" in raw or "cases" in raw)
            and "task" not in raw and "model" not in raw):
        # a bench suite handed to validate/model/run: say what it is, not 13 unknown keys
        raise ConfigError(f"{path} is a bench suite (it names 'problems', no 'model' or "
                          f"'task'), not a problem file: run it with `workbench bench {path}`")
    if isinstance(raw, dict) and raw and not _looks_like_a_problem(raw):
        # a file of another kind (a password file read as YAML): say so, echo none of it
        raise ConfigError(f"{path} is not a problem file: none of its {len(raw):,} top-level "
                          f"keys is a section of the format ({', '.join(Problem.model_fields)})")
    return problem_from_dict(raw, name=path.stem, path=path, overrides=overrides, resolve=resolve)


def _looks_like_a_problem(raw: dict) -> bool:
    """Some top-level key is a section, or close to one (a typo gets its 'did you mean')."""
    from .suggest import did_you_mean
    sections = list(Problem.model_fields)
    return any(str(k) in sections or did_you_mean(k, sections) for k in raw)
