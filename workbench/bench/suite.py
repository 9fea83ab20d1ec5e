"""Benchmark suites: the YAML format and its expansion into cases.

A suite names problems and the grid of cases to run on each. Every case is one fresh
process that loads a problem with a set of overrides, runs one stage ``warmup + repeats``
times and records what it measured (see :mod:`workbench.bench.case`).

Format (one YAML mapping; unknown keys are an error that names the key)::

    name: solvers                  # default: the file's stem; results go to results/bench/<name>/
    description: Ipopt vs ...      # optional, copied into summary.md
    stage: plan                    # plan (default) | retime | run | peers (grid key bench.peer:
                                   #   workbench.bench.peers) | module:function (a custom body:
                                   #   Python code, run only with --allow-custom-stages)
    repeats: 3                     # timed repeats (default 3); solve_s is their median
    warmup: 1                      # untimed runs before them (default 1)
    repeat_budget_s: 10            # optional: stop repeating (after at least one) once the
                                   #   timed repeats took this long (slow solvers)
    timeout_s: 120                 # per case, the whole process (default 300)
    overrides: {plan.options.tol: 1.0e-8}      # dotted keys, applied to every problem
    grid:                          # the cartesian product of these runs on every problem
      plan.solver: [ipopt, fatrop, sqp]
      plan.intervals: [50, 100]
    exclude:                       # optional: drop the points that match all keys of an entry
      - {plan.solver: fatrop, plan.intervals: 100}
    compare: plan.solver           # the key whose values are the "solvers" of the performance
                                   #   profile and the success-rate plot (default: guessed)
    scale: plan.intervals          # the key of the solve-time-against-N plot (default: guessed)
    metric: solve_s                # the time that profiles, slopes and "best" use (default solve_s)
    best: solve_s                  # the record field whose smallest value is bold per problem
    expect:                        # optional: cases that end otherwise by design, and why
      - {plan.solver: sqp, status: timeout, why: "SQP's QP per step is too slow here"}
    problems:
      - file: ../two_link_swingup.yaml     # relative to this suite file
        name: swingup                       # optional label (default: the file's stem)
        overrides: {plan.options.max_iter: 500}   # optional, on top of the suite's
        grid: {plan.intervals: [25, 50]}   # optional, replaces those keys of the suite grid
        exclude: [...]                      # optional, added to the suite's
        timeout_s: 60                       # optional, this problem's cases only
        expect: [...]                       # optional, added to the suite's (first match wins)

Grid values are YAML values (numbers, strings, lists, mappings) and are set with
:func:`workbench.problem.apply_overrides`, so ``plan.options: [{}, {hessian_approximation:
limited-memory}]`` swaps whole option sets. A case is identified by a hash of its problem
(label and file as written), stage, overrides, repeats and warm-ups: ``--resume`` skips every
case whose id already has a record in the run folder.

``expect``: an entry matches a case like an ``exclude`` entry (all its grid keys equal) and
says how that case ends by design: ``status`` (``timeout``, ``error``, ``crashed`` or
``failed``) and ``why`` (a sentence, required). The case still runs and is recorded as it
ends; one that ends as expected is reported as expected (``bench`` exits 0 for it, the
summary marks it), one that ends otherwise is what it is: a timeout expected but an error
got is a failure, an expected timeout that ran is a note.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ..errors import ConfigError
from .. import limits
from ..problem.yaml_io import read_yaml_file

SUITE_KEYS = {"name", "description", "stage", "repeats", "warmup", "repeat_budget_s",
              "timeout_s", "overrides",
              "grid", "exclude", "compare", "scale", "metric", "best", "problems", "expect"}
PROBLEM_KEYS = {"file", "name", "overrides", "grid", "exclude", "timeout_s", "expect"}
#: the statuses an ``expect`` entry may name (the case ends otherwise than ``ok`` by design)
EXPECT_STATUSES = ("timeout", "error", "crashed", "failed")
EXPECT_KEYS = {"status", "why"}
BUILTIN_STAGES = ("plan", "retime", "run", "peers")
DEFAULT_TIMEOUT_S = 300.0
#: the most timed repeats and warm-ups of a case (each one is a whole solve)
MAX_REPEATS = 1000
MAX_WARMUP = 100


@dataclass
class SuiteProblem:
    file: str                       # as written in the suite
    path: Path                      # resolved, absolute
    name: str
    overrides: dict[str, Any]
    grid: dict[str, list]
    exclude: list[dict]
    timeout_s: float
    expect: list[dict] = field(default_factory=list)


@dataclass
class Suite:
    name: str
    path: Path | None
    stage: str
    repeats: int
    warmup: int
    timeout_s: float
    overrides: dict[str, Any]
    grid: dict[str, list]
    exclude: list[dict]
    problems: list[SuiteProblem]
    description: str = ""
    compare: str | None = None
    scale: str | None = None
    metric: str = "solve_s"
    best: str = "solve_s"
    repeat_budget_s: float | None = None
    text: str = ""                  # the file's text (hashed into the run id)
    grid_keys: list[str] = field(default_factory=list)   # every swept key, in order
    expect: list[dict] = field(default_factory=list)      # {"match", "status", "why"}

    def cases(self) -> list[dict]:
        """Every case of the suite, in a stable order (problem, then grid order)."""
        out = []
        for prob in self.problems:
            grid = {**self.grid, **prob.grid}
            keys = list(grid)
            excl = _Matcher(self.exclude + prob.exclude)
            expect = prob.expect + self.expect
            for values in itertools.product(*(grid[k] for k in keys)):
                point = dict(zip(keys, values))
                if excl.matches(point):
                    continue
                overrides = {**self.overrides, **prob.overrides, **point}
                spec = {
                    "suite": self.name,
                    "problem": prob.name,
                    "file": prob.file,
                    "path": str(prob.path),
                    "stage": self.stage,
                    "params": point,
                    "overrides": overrides,
                    "repeats": self.repeats,
                    "warmup": self.warmup,
                    "repeat_budget_s": self.repeat_budget_s,
                    "timeout_s": prob.timeout_s,
                }
                spec["case_id"] = case_id(spec)
                for e in expect:
                    if all(k in point and point[k] == v for k, v in e["match"].items()):
                        spec["expected"] = {"status": e["status"], "why": e["why"]}
                        break
                out.append(spec)
        return out


def _hashable(v) -> tuple:
    """A value as a set member: numbers by value (50 and 50.0 alike), the rest by JSON."""
    if isinstance(v, bool):
        return ("b", v)
    if isinstance(v, (int, float)):
        return ("n", float(v))
    return ("j", json.dumps(v, sort_keys=True, default=str))


class _Matcher:
    """Whether a grid point matches one of many ``exclude`` entries (all of an entry's keys
    equal): the entries grouped by their key sets, each group a set of value tuples, so a
    point costs one look-up per group, not one comparison per entry (10,000 entries on
    1,000 points stay milliseconds)."""

    def __init__(self, entries: list[dict]):
        self.groups: dict[tuple, set] = {}
        for e in entries:
            keys = tuple(sorted(e))
            self.groups.setdefault(keys, set()).add(tuple(_hashable(e[k]) for k in keys))

    def matches(self, point: dict) -> bool:
        for keys, values in self.groups.items():
            if all(k in point for k in keys) and \
                    tuple(_hashable(point[k]) for k in keys) in values:
                return True
        return False


def case_id(spec: dict) -> str:
    """Short stable hash of what makes a case the same case (not its time limit)."""
    key = {k: spec.get(k) for k in ("problem", "file", "stage", "overrides", "repeats", "warmup")}
    text = json.dumps(key, sort_keys=True, default=str)
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def _as_dict(v, where: str) -> dict:
    if v is None:
        return {}
    if not isinstance(v, dict):
        raise ConfigError(f"expected a mapping, got {v!r}", where)
    return {str(k): val for k, val in v.items()}


def _as_grid(v, where: str) -> dict[str, list]:
    g = _as_dict(v, where)
    out = {}
    for k, vals in g.items():
        if not isinstance(vals, list):
            vals = [vals]
        if not vals:
            raise ConfigError(f"'{k}' has no values", where)
        out[k] = vals
    return out


def _as_excludes(v, where: str) -> list[dict]:
    if v is None:
        return []
    if not isinstance(v, list) or not all(isinstance(e, dict) for e in v):
        raise ConfigError("expected a list of mappings (key: value to drop)", where)
    return [{str(k): val for k, val in e.items()} for e in v]


def _as_expects(v, where: str) -> list[dict]:
    """``expect`` entries: ``{"match": {grid key: value}, "status": ..., "why": ...}``."""
    if v is None:
        return []
    if not isinstance(v, list) or not all(isinstance(e, dict) for e in v):
        raise ConfigError("expected a list of mappings (grid keys to match, status, why)", where)
    out = []
    for i, e in enumerate(v):
        at = f"{where}[{i}]"
        status = e.get("status")
        if status not in EXPECT_STATUSES:
            raise ConfigError(f"expected a status of {', '.join(EXPECT_STATUSES)}, got "
                              f"{status!r}", f"{at}.status")
        why = e.get("why")
        if not isinstance(why, str) or not why.strip():
            raise ConfigError("say why the case ends so (a sentence): an expected outcome "
                              "without a reason hides a failure", f"{at}.why")
        match = {str(k): val for k, val in e.items() if k not in EXPECT_KEYS}
        out.append({"match": match, "status": status, "why": why.strip()})
    return out


def _unknown(d: dict, allowed: set, where: str):
    from ..problem.suggest import did_you_mean
    for k in d:
        if k not in allowed:
            hint = did_you_mean(k, sorted(allowed))
            raise ConfigError(f"unknown key '{k}'" + (f"; {hint}" if hint else "")
                              + f" (expected one of {', '.join(sorted(allowed))})", where)


def _positive(v, where: str, integer=False, zero_ok=False, most: float | None = None):
    ok = isinstance(v, int) if integer else isinstance(v, (int, float))
    if isinstance(v, bool) or not ok or not math.isfinite(v) or v < 0 or (v == 0 and not zero_ok):
        raise ConfigError(f"expected a {'non-negative' if zero_ok else 'positive'} "
                          f"{'integer' if integer else 'number'}, got {v!r}", where)
    if most is not None and v > most:
        raise ConfigError(f"expected at most {most:,}, got {v:,} (each one is a whole solve "
                          "of every case)", where)
    return v


def is_suite(raw) -> bool:
    """Whether a YAML file's content is a bench suite (``problems:``, no ``model`` or
    ``task``), not a problem file."""
    return isinstance(raw, dict) and "problems" in raw and "task" not in raw \
        and "model" not in raw


def _check_problem_file(fpath: Path, suite_path: Path | None, where: str) -> None:
    """A suite's problem is a problem file: not the suite itself, not another suite, not a
    file of another kind (refused at load, exit 2, without echoing what the file holds)."""
    from ..problem.yaml_io import read_yaml_file
    if suite_path is not None and fpath.resolve() == suite_path.resolve():
        raise ConfigError("names the suite file itself; a suite names problem files", where)
    raw = read_yaml_file(fpath, "problem file")
    if is_suite(raw):
        raise ConfigError(f"{fpath} is a bench suite, not a problem file (a suite does not "
                          "include suites)", where)
    if not isinstance(raw, dict) or not ("model" in raw or "task" in raw):
        raise ConfigError(f"{fpath} is not a problem file (a mapping with 'model' and 'task' "
                          "sections)", where)


def load_suite(path: str | Path) -> Suite:
    """Read and validate a suite file (format: this module's docstring)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"suite file not found: {str(path)!r}")
    raw = read_yaml_file(path, "suite file")    # the size is checked before reading
    return suite_from_dict(raw, path=path, text=path.read_text())


def suite_from_dict(raw: Any, *, path: Path | None = None, text: str = "") -> Suite:
    if not isinstance(raw, dict):
        raise ConfigError("a suite file is a mapping (name, stage, grid, problems, ...)")
    _unknown(raw, SUITE_KEYS, "(suite)")
    base = path.resolve().parent if path is not None else Path.cwd()
    name = str(raw.get("name") or (path.stem if path is not None else "suite"))
    if "/" in name or name in (".", ".."):
        raise ConfigError(f"a suite name is a folder name, got {name!r}", "name")
    stage = str(raw.get("stage", "plan"))
    if stage not in BUILTIN_STAGES and ":" not in stage:
        raise ConfigError(f"expected one of {', '.join(BUILTIN_STAGES)} or module:function, "
                          f"got {stage!r}", "stage")
    repeats = _positive(raw.get("repeats", 3), "repeats", integer=True, most=MAX_REPEATS)
    warmup = _positive(raw.get("warmup", 1), "warmup", integer=True, zero_ok=True,
                       most=MAX_WARMUP)
    timeout_s = float(_positive(raw.get("timeout_s", DEFAULT_TIMEOUT_S), "timeout_s"))
    budget = raw.get("repeat_budget_s")
    budget = None if budget is None else float(_positive(budget, "repeat_budget_s"))
    overrides = _as_dict(raw.get("overrides"), "overrides")
    grid = _as_grid(raw.get("grid"), "grid")
    exclude = _as_excludes(raw.get("exclude"), "exclude")
    expect = _as_expects(raw.get("expect"), "expect")
    probs_raw = raw.get("problems")
    if not isinstance(probs_raw, list) or not probs_raw:
        raise ConfigError("expected a non-empty list of {file: ..., ...}", "problems")
    problems, names = [], set()
    for i, p in enumerate(probs_raw):
        where = f"problems[{i}]"
        if isinstance(p, str):
            p = {"file": p}
        if not isinstance(p, dict):
            raise ConfigError(f"expected a mapping with 'file', got {p!r}", where)
        _unknown(p, PROBLEM_KEYS, where)
        if "file" not in p:
            raise ConfigError("missing required key 'file'", where)
        fpath = Path(str(p["file"]))
        if not fpath.is_absolute():
            fpath = base / fpath
        if not fpath.is_file():
            raise ConfigError(f"problem file not found: {p['file']!r} (looked at {fpath})",
                              f"{where}.file")
        _check_problem_file(fpath, path, f"{where}.file")
        pname = str(p.get("name") or fpath.stem)
        if pname in names:
            raise ConfigError(f"two problems are named {pname!r}; give them distinct 'name's",
                              f"{where}.name")
        names.add(pname)
        t = p.get("timeout_s", timeout_s)
        problems.append(SuiteProblem(
            file=str(p["file"]), path=fpath.resolve(), name=pname,
            overrides=_as_dict(p.get("overrides"), f"{where}.overrides"),
            grid=_as_grid(p.get("grid"), f"{where}.grid"),
            exclude=_as_excludes(p.get("exclude"), f"{where}.exclude"),
            timeout_s=float(_positive(t, f"{where}.timeout_s")),
            expect=_as_expects(p.get("expect"), f"{where}.expect")))
    keys = list(grid)
    for p in problems:
        keys += [k for k in p.grid if k not in keys]
    suite = Suite(name=name, path=path.resolve() if path is not None else None, stage=stage,
                  repeats=repeats, warmup=warmup, repeat_budget_s=budget, timeout_s=timeout_s,
                  overrides=overrides,
                  grid=grid, exclude=exclude, problems=problems,
                  description=str(raw.get("description", "") or "").strip(),
                  compare=raw.get("compare"), scale=raw.get("scale"),
                  metric=str(raw.get("metric", "solve_s")), best=str(raw.get("best", "solve_s")),
                  text=text or json.dumps(raw, sort_keys=True, default=str), grid_keys=keys,
                  expect=expect)
    for opt in ("compare", "scale"):
        v = getattr(suite, opt)
        if v is not None and v not in keys:
            raise ConfigError(f"{v!r} is not a grid key (grid keys: {', '.join(keys) or 'none'})",
                              opt)
    for at, entries in [("expect", expect)] + [(f"problems[{i}].expect", p.expect)
                                                for i, p in enumerate(problems)]:
        for j, e in enumerate(entries):
            bad = [k for k in e["match"] if k not in keys]
            if bad:
                from ..problem.suggest import did_you_mean
                hint = did_you_mean(bad[0], keys + sorted(EXPECT_KEYS))
                raise ConfigError(f"'{bad[0]}' is not a grid key" + (f"; {hint}" if hint else "")
                                  + f" (grid keys: {', '.join(keys) or 'none'}; and status, "
                                  "why)", f"{at}[{j}]")
    # the product of the grid sizes, before the cases are listed (excludes only drop some)
    total = sum(math.prod(len(v) for v in {**grid, **p.grid}.values()) for p in problems)
    limits.check("sweep.points", total, "grid", "cases of the suite (the product of the grid "
                 "sizes, summed over the problems)")
    if not suite.cases():
        raise ConfigError("the grid and excludes leave no case to run", "grid")
    return suite


def check_stage_allowed(suite: Suite, allow_custom_stages: bool = False) -> None:
    """Refuse a ``stage: module:function`` (it imports and runs Python code, from the
    current folder too: such a suite is code, not data) unless the user allowed it."""
    if suite.stage not in BUILTIN_STAGES and not allow_custom_stages:
        raise ConfigError(f"'{suite.stage}' is a custom stage: it imports and runs Python code "
                          f"(from the current folder too); pass --allow-custom-stages to run "
                          f"it (built-in stages: {', '.join(BUILTIN_STAGES)})", "stage")


def varying_keys(cases: list[dict]) -> list[str]:
    """The grid keys that take more than one value among these cases, in grid order."""
    keys: list[str] = []
    for c in cases:
        keys += [k for k in c["params"] if k not in keys]
    out = []
    for k in keys:
        vals = {json.dumps(c["params"].get(k), sort_keys=True, default=str) for c in cases}
        if len(vals) > 1:
            out.append(k)
    return out


def default_compare(suite: Suite, cases: list[dict]) -> str | None:
    if suite.compare:
        return suite.compare
    vk = varying_keys(cases)
    for k in ("plan.solver", "retime.method", "plan.method"):
        if k in vk:
            return k
    return vk[0] if vk else None


def default_scale(suite: Suite, cases: list[dict]) -> str | None:
    if suite.scale:
        return suite.scale
    vk = varying_keys(cases)
    for k in ("plan.intervals", "retime.gridpoints"):
        if k in vk:
            return k
    return None
