"""Design sweeps: the pipeline over the cartesian product of overrides.

``run_sweep("problems/two_link_swingup.yaml", ["task.duration=0.8:2.0:7",
"limits.tau.max=20,40,80"])`` runs 21 ordinary pipeline runs (each lands in the results
index, like ``workbench run``), on the same runner as the benchmark suites (a fresh process
per point; local jobs or a Dask cluster), and writes to
``results/sweep/<problem>/<run-id>/``:

- ``sweep.csv``: one row per point: the swept keys, status, passed, run folder, and every
  metric of the run (nested metrics flattened with dots; checks as ``check.<name>`` and
  ``check.<name>.passed``);
- ``metrics_vs_<key>.png``: each metric against each swept key (a line per setting of the
  other keys; points whose checks failed ringed);
- ``pareto.png``: the Pareto front of two quantities, both minimized, over the points that
  passed their checks (default: the first numeric swept key against the plan's objective;
  ``--pareto a,b`` for another pair, e.g. the shortest move against the smallest torque
  limit that still passes);
- ``sweep.md``: the table and the front.

Grid items: ``key=v1,v2,...`` (each value read as YAML, as ``--set`` does; commas inside
brackets do not split: ``task.goal.q=[0,1],[1,1]``) or ``key=a:b:n`` (n values from a to b,
``numpy.linspace``).
"""
from __future__ import annotations

import itertools
import json
import math
import re
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable

import numpy as np

from ..environment import new_run_id
from ..errors import ConfigError
from .. import limits
from ..problem import load_problem, yaml_load
from ..results import safe_name
from ..text import number, short_key
from .runner import _Recorder, run_cases
from .summary import _cell, _md_table, load_records

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_LINSPACE = re.compile(rf"^\s*({_NUM})\s*:\s*({_NUM})\s*:\s*(\d+)\s*$")
BOOKKEEPING = ("status", "passed", "run_dir", "error", "trend", "basin", "neighbours")
# metrics of a run that describe where and when, not the design: left out of the table
NOT_METRICS = ("problem", "created", "run_id", "source", "stages", "versions", "machine",
               "host", "python", "platform", "cpu", "cpu_count", "cpu_affinity", "blas",
               "threads", "packages",
               "model", "checks", "status", "error", "traceback", "report_error", "report_traceback",
               "plan.stats", "plan.violations", "plan.method", "plan.solver", "plan.starts",
               "plan.optima", "retime.stats",
               "retime.method", "track.stats", "track.controller", "track.reference")
# how telling a metric is, by its name: the first of these its last part contains
METRIC_PRIORITY = ("objective", "duration", "tau", "tracking", "force", "defect", "violation",
                   "iterations")


def _split_top(text: str) -> list[str]:
    """Split on commas outside brackets and quotes."""
    out, depth, cur, quote = [], 0, [], None
    for ch in text:
        if quote:
            cur.append(ch)
            if ch == quote:
                quote = None
            continue
        if ch in "\"'":
            quote = ch
        elif ch in "[{(":
            depth += 1
        elif ch in "]})":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append("".join(cur).strip())
            cur = []
            continue
        cur.append(ch)
    out.append("".join(cur).strip())
    return out


def parse_grid(items: list[str]) -> list[tuple[str, list[str]]]:
    """``["a.b=1,2", "c=0:1:3"]`` -> ``[("a.b", ["1", "2"]), ("c", ["0", "0.5", "1"])]``."""
    out: list[tuple[str, list[str]]] = []
    for item in items or []:
        if "=" not in item:
            raise ConfigError(f"expected key=v1,v2,... or key=start:stop:count, got {item!r}",
                              "--grid")
        key, text = (s.strip() for s in item.split("=", 1))
        if not key:
            raise ConfigError(f"empty key in {item!r}", "--grid")
        if any(k == key for k, _ in out):
            raise ConfigError(f"'{key}' is swept twice", "--grid")
        m = _LINSPACE.match(text)
        if m:
            a, b, n = float(m.group(1)), float(m.group(2)), int(m.group(3))
            if n < 1:
                raise ConfigError(f"{key}: a linspace needs a count >= 1, got {n}", "--grid")
            limits.check("sweep.points", n, "--grid", f"{key}: a linspace of count")
            vals = [f"{x:.10g}" for x in np.linspace(a, b, n)]
        else:
            vals = _split_top(text)
        if not vals or any(v == "" for v in vals):
            raise ConfigError(f"{key}: empty value in {text!r}", "--grid")
        out.append((key, vals))
    if not out:
        raise ConfigError("a sweep needs at least one --grid key=values", "--grid")
    total = math.prod(len(v) for _, v in out)
    limits.check("sweep.points", total, "--grid", "points of the sweep ("
                 + " x ".join(f"{k}: {len(v)}" for k, v in out) + ")")
    return out


def _parsed(v: str):
    try:
        return yaml_load(v)
    except Exception:
        return v


def flatten(d, prefix: str = "") -> dict:
    """Nested mappings -> dotted keys; lists kept as they are."""
    out = {}
    for k, v in (d or {}).items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, name + "."))
        else:
            out[name] = v
    return out


def row_of(rec: dict, keys: list[str]) -> dict:
    """One table row of a sweep record: swept values, bookkeeping, metrics, checks."""
    row = {k: rec.get("point", {}).get(k) for k in keys}
    for k in BOOKKEEPING:
        row[k] = rec.get(k)
    row["passed"] = bool(rec.get("passed", False))
    for k, v in flatten(rec.get("metrics") or {}).items():
        if any(k == p or k.startswith(p + ".") for p in NOT_METRICS):
            continue
        if k not in row:
            row[k] = v
    for name, c in (rec.get("checks") or {}).items():
        if isinstance(c, dict):
            row.setdefault(f"check.{name}", c.get("value"))
            row.setdefault(f"check.{name}.limit", c.get("limit"))
            row.setdefault(f"check.{name}.passed", c.get("passed"))
    return row


def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def numeric_metrics(rows: list[dict], keys: list[str], limit: int = 12) -> list[str]:
    """Metric columns with at least two distinct finite numbers, most telling first."""
    cols: list[str] = []
    for r in rows:
        cols += [c for c in r if c not in cols and c not in keys and c not in BOOKKEEPING]
    good = [c for c in cols if len({r.get(c) for r in rows if _is_num(r.get(c))}) >= 2]

    def rank(c):
        leaf = c.rsplit(".", 1)[-1]
        if c.startswith("check."):
            return -1 if leaf not in ("passed", "limit") else len(METRIC_PRIORITY) + 2
        if leaf == "T":
            return 1
        if c.startswith("times.") or leaf.endswith("_s"):
            return len(METRIC_PRIORITY) + 1     # timings: last
        for i, word in enumerate(METRIC_PRIORITY):
            if word in leaf.lower():
                return i
        return len(METRIC_PRIORITY)
    return sorted(good, key=lambda c: (rank(c), good.index(c)))[:limit]


def pareto_front(rows: list[dict], x: str, y: str) -> list[dict]:
    """Non-dominated rows, both x and y minimized, sorted by x."""
    pts = sorted((r for r in rows if _is_num(r.get(x)) and _is_num(r.get(y))),
                 key=lambda r: (r[x], r[y]))
    front, best_y = [], math.inf
    for r in pts:
        if r[y] < best_y:
            front.append(r)
            best_y = r[y]
    return front


def default_pareto(rows: list[dict], keys: list[str]) -> tuple[str, str] | None:
    """The design trade-off a sweep is read for: the first numeric swept key (an input)
    against the plan's objective (the outcome); two inputs against each other say nothing
    about the design, so they are only the front when asked for (``--pareto a,b``)."""
    numeric_keys = [k for k in keys if any(_is_num(r.get(k)) for r in rows)]
    metrics = numeric_metrics(rows, keys, limit=100)
    if numeric_keys and metrics:
        objective = [m for m in metrics if "objective" in m.lower()]
        return numeric_keys[0], (objective or metrics)[0]
    if len(metrics) >= 2:
        return metrics[0], metrics[1]
    return None


def run_sweep(problem_path, grid: list[str], *, jobs: int | None = None, dask=None,
              results_root: Path = Path("results"), log: Callable[[str], None] | None = None,
              overrides: dict | None = None, timeout_s: float | None = None,
              pareto: tuple[str, str] | list[str] | None = None, run_id: str | None = None,
              plots: bool = True, report: bool = False, metrics: list[str] | None = None,
              command: str | None = None, follow: bool = True) -> Path:
    """Run the pipeline on every point of the grid; return ``results_root/sweep/<problem>/
    <run-id>/`` (see the module docstring). ``overrides`` apply to every point (under the
    swept keys). ``metrics``: the columns to plot (default: up to 12 numeric metrics that
    vary, check values first, timings last). ``report``: keep the problem's ``report:``
    section (plots, animation) in every point's run; by default it is dropped, since a sweep
    is read from its table. ``follow``: after the points ran, flag the points whose
    objective breaks the trend of their neighbours, and re-plan each point from its
    neighbours' solutions (continuation along every axis) to find the points that ended in
    a worse basin (:mod:`.neighbours`; columns ``trend`` and ``basin``).
    Points whose overrides do not validate are recorded as errors without a run; if none
    validates, :class:`ConfigError` is raised. Never prints."""
    problem_path = Path(problem_path)
    base = dict(overrides or {})
    if not report:
        base.setdefault("report", None)
    load_problem(problem_path, overrides=base, resolve=False)   # the file itself must be valid
    axes = parse_grid(grid)
    keys = [k for k, _ in axes]
    results_root = Path(results_root).resolve()
    text = json.dumps({"problem": str(problem_path.resolve()), "grid": axes, "base": base})
    out_dir = results_root / "sweep" / safe_name(problem_path.stem) / (run_id or new_run_id())
    out_dir.mkdir(parents=True, exist_ok=True)

    specs, invalid, first_error = [], [], None
    for values in itertools.product(*(vals for _, vals in axes)):
        point_text = dict(zip(keys, values))
        point = {k: _parsed(v) for k, v in point_text.items()}
        spec = {"suite": "sweep", "problem": problem_path.stem, "file": str(problem_path),
                "path": str(problem_path.resolve()), "stage": "run", "point": point,
                "params": point, "overrides": {**base, **point_text},
                "results_root": str(results_root), "timeout_s": timeout_s,
                "case_id": f"p{len(specs) + len(invalid):04d}"}
        try:
            load_problem(problem_path, overrides=spec["overrides"], resolve=False)
        except ConfigError as exc:
            first_error = first_error or exc
            invalid.append({**{k: spec[k] for k in ("case_id", "problem", "stage", "point",
                                                    "params")},
                            "status": "error", "success": False, "passed": False,
                            "error": f"ConfigError: {exc}"})
            continue
        specs.append(spec)
    if not specs:
        raise ConfigError(f"no point of the sweep is a valid problem; the first: {first_error}",
                          "--grid")
    if dask is None:
        from .runner import local_jobs
        jobs = local_jobs(jobs, log)
    if command is None:
        from .runner import _command
        extra = [t for g in grid for t in ("--grid", g)] + [
            t for k, v in base.items() if not (k == "report" and v is None)
            for t in ("--set", f"{k}={v}")]
        command = _command("sweep", problem_path, extra=extra, jobs=jobs,
                           dask=dask if isinstance(dask, str) else None)
    meta = {"problem": str(problem_path), "grid": grid, "overrides": base,
            "points": len(specs) + len(invalid), "run_id": out_dir.name,
            "started": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC"),
            "jobs": None if dask else jobs, "dask": dask if isinstance(dask, str) else None,
            "command": command}
    (out_dir / "sweep.json").write_text(json.dumps(meta, indent=1))
    rec = _Recorder(out_dir, log)
    rec.jsonl = out_dir / "sweep.jsonl"
    rec.total = len(specs) + len(invalid)
    if log is not None:
        log(f"sweep {problem_path.stem}: {rec.total} point(s) over {', '.join(keys)} -> "
            f"{out_dir}")
    for r in invalid:
        rec(r)
    run_cases(specs, jobs=jobs, dask=dask, on_record=rec)
    by_id = {r["case_id"]: r for r in load_records(out_dir / "sweep.jsonl")}
    records = [by_id[i] for i in sorted(by_id)]
    rows = [row_of(r, keys) for r in records]
    if follow and len(records) > 1:
        from .neighbours import follow as follow_neighbours
        flags = follow_neighbours(records, keys, problem_path, base,
                                  workdir=out_dir / "follow")
        for r, row in zip(records, rows):
            f = flags.get(r.get("case_id"), {})
            row["trend"] = bool(f.get("trend"))
            row["basin"] = (f["basin"]["objective"] if f.get("basin") else None)
            row["neighbours"] = f.get("note", "")
        meta["off_neighbours"] = {cid: f["note"] for cid, f in flags.items() if f["note"]}
        (out_dir / "sweep.json").write_text(json.dumps(meta, indent=1))
    write_table(rows, out_dir / "sweep.csv")
    metrics = list(metrics) if metrics else numeric_metrics(rows, keys)
    pair = tuple(pareto) if pareto else default_pareto(rows, keys)
    front: list[dict] = []
    front_of = "passed"
    if pair:
        cand = [r for r in rows if r["passed"]]
        if not cand:
            cand, front_of = [r for r in rows if r.get("status") != "error"], "not in error"
        front = pareto_front(cand, *pair)
    if plots:
        from .plots import plot_metrics_vs_key, plot_pareto
        for k in keys:
            if metrics and any(_is_num(r.get(k)) for r in rows):
                plot_metrics_vs_key(rows, k, metrics, [o for o in keys if o != k],
                                    out_dir / f"metrics_vs_{_slug(k)}.png")
        if pair and front:
            plot_pareto(rows, front, pair[0], pair[1], out_dir / "pareto.png")
    _write_md(out_dir, meta, rows, keys, metrics, pair, front, front_of, plots)
    return out_dir


def _slug(key: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", key)


def write_table(rows: list[dict], path: Path) -> Path:
    import csv
    cols: list[str] = []
    for r in rows:
        cols += [c for c in r if c not in cols]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in rows:
            w.writerow([_cell(r.get(c)) for c in cols])
    return path


def _write_md(out_dir, meta, rows, keys, metrics, pair, front, front_of, plots):
    shown = metrics[:6]
    md = [f"# Sweep of `{meta['problem']}`, run `{meta['run_id']}`", "",
          f"{len(rows)} point(s): " + " × ".join(f"`{k}`" for k in keys)
          + f"; {sum(r['passed'] for r in rows)} passed their checks. Each point is an ordinary "
            "run in the results index (its folder in `run_dir`).", ""]
    if meta.get("command"):
        md += ["```", meta["command"], "```", ""]
    header = keys + ["status", "passed"] + shown
    md += [_md_table([short_key(h) if h in keys else h for h in header],
                     [[number(r.get(h)) for h in header] for r in rows]), ""]
    if pair:
        md += [f"## Pareto front: `{pair[0]}` and `{pair[1]}` (both minimized, points "
               f"{front_of})", ""]
        if front:
            cols = list(dict.fromkeys(keys + list(pair)))
            md += [_md_table(cols, [[number(r.get(c)) for c in cols] for r in front]), ""]
            if plots:
                md += ["![Pareto front](pareto.png)", ""]
        else:
            md += ["No point qualifies.", ""]
    if plots:
        for k in keys:
            p = out_dir / f"metrics_vs_{_slug(k)}.png"
            if p.is_file():
                md += [f"![metrics against {k}]({p.name})", ""]
    off = [r for r in rows if r.get("neighbours")]
    if off:
        md += ["## Points off their neighbours", "",
               "A point whose objective breaks the trend of its neighbours, or which reaches a "
               "lower objective when re-planned from a neighbour's solution, ended in another "
               "local optimum (see `plan.starts`).", ""] + [
            "- " + ", ".join(f"{short_key(k)}={number(r.get(k))}" for k in keys)
            + f": {r['neighbours']}" for r in off] + [""]
    bad = [r for r in rows if r.get("error")]
    if bad:
        md += ["## Errors", ""] + [
            "- " + ", ".join(f"{short_key(k)}={number(r.get(k))}" for k in keys)
            + f": {str(r['error']).splitlines()[0][:300]}" for r in bad] + [""]
    (out_dir / "sweep.md").write_text("\n".join(md))
