"""Run folders and the SQLite index (the only module that writes run folders).

Layout: ``results/<problem>/<run-id>/`` holding ``problem.yaml`` (resolved, overrides
applied), ``plan.npz``/``.csv``, ``retimed.npz``/``.csv``, ``tracked.npz``/``.csv``,
``phase.npz``, ``metrics.json``, ``plots/``, ``animation.gif`` and ``report.html``.

A run writes into ``results/<problem>/.<run-id>.partial/`` and renames it to its final
name when it ends, whether it passed, failed its checks, or stopped on an error or Ctrl-C;
a run that did not finish carries ``"status": "error"`` (or ``"interrupted"``) in its
``metrics.json`` and a ``FAILED`` file saying why. The index is ``results/index.sqlite`` in
WAL mode, so parallel runs and sweeps can add rows safely.
"""
from __future__ import annotations

import datetime as _dt
import json
import os
import sqlite3
import time
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .environment import new_run_id
from .plain import to_plain

INDEX_NAME = "index.sqlite"

_SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    run_id      TEXT PRIMARY KEY,
    problem     TEXT NOT NULL,
    path        TEXT NOT NULL,
    created     TEXT NOT NULL,
    status      TEXT NOT NULL,
    objective   REAL,
    duration    REAL,
    checks_passed INTEGER,
    checks      TEXT,
    metrics     TEXT
)
"""


def write_json(path: Path, data) -> Path:
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(to_plain(data, strict_json=True), indent=2, sort_keys=False))
    os.replace(tmp, path)
    return path


@dataclass
class RunFolder:
    """A run's folder while it is written (``work``) and once it is done (``final``)."""

    root: Path
    problem: str
    run_id: str
    work: Path
    final: Path
    closed: bool = False

    @staticmethod
    def create(results_root: str | Path, problem: str, run_id: str | None = None) -> "RunFolder":
        root = Path(results_root)
        run_id = run_id or new_run_id()
        parent = root / problem
        parent.mkdir(parents=True, exist_ok=True)
        work = parent / f".{run_id}.partial"
        work.mkdir()
        return RunFolder(root, problem, run_id, work, parent / run_id)

    @property
    def dir(self) -> Path:
        return self.final if self.closed else self.work

    def path(self, name: str) -> Path:
        p = self.dir / name
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def write_text(self, name: str, text: str) -> Path:
        p = self.path(name)
        p.write_text(text)
        return p

    def write_json(self, name: str, data) -> Path:
        return write_json(self.path(name), data)

    def save_trajectory(self, name: str, traj, joint_names=None) -> list[Path]:
        return [traj.save(self.path(f"{name}.npz")), traj.to_csv(self.path(f"{name}.csv"), joint_names)]

    def save_arrays(self, name: str, arrays: dict) -> Path:
        p = self.path(f"{name}.npz")
        clean = {}
        for k, v in arrays.items():
            a = np.asarray(v)
            if a.dtype == object:
                a = a.astype(str)
            clean[k] = a
        np.savez_compressed(p, **clean)
        return p

    def close(self, status: str, metrics: dict, reason: str | None = None) -> Path:
        """Write metrics.json (and FAILED), rename to the final name, add to the index."""
        if self.closed:
            return self.final
        if reason:
            self.write_text("FAILED", reason.rstrip() + "\n")
        self.write_json("metrics.json", metrics)
        os.replace(self.work, self.final)
        self.closed = True
        index_add(self.root, self.run_id, self.problem, self.final, status, metrics)
        return self.final


# ---------------------------------------------------------------------------------------
def _connect(root: Path) -> sqlite3.Connection:
    root.mkdir(parents=True, exist_ok=True)
    con = sqlite3.connect(root / INDEX_NAME, timeout=30.0)
    con.execute("PRAGMA journal_mode=WAL")
    con.execute("PRAGMA busy_timeout=30000")
    con.execute(_SCHEMA)
    return con


def index_add(root: str | Path, run_id: str, problem: str, path: Path, status: str, metrics: dict):
    root = Path(root)
    checks = metrics.get("checks") or {}
    passed = None if not checks else int(all(bool(c.get("passed")) for c in checks.values()))
    plan = metrics.get("plan") or {}
    objective = plan.get("objective")
    duration = (metrics.get("retime") or {}).get("duration") or plan.get("T")
    created = metrics.get("created") or _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    row = (run_id, problem, str(path), created, status,
           None if objective is None else float(objective),
           None if duration is None else float(duration), passed,
           json.dumps(to_plain(checks, strict_json=True)),
           json.dumps(to_plain(metrics, strict_json=True)))
    for attempt in range(20):
        try:
            with closing(_connect(root)) as con, con:
                con.execute("INSERT OR REPLACE INTO runs VALUES (?,?,?,?,?,?,?,?,?,?)", row)
            return
        except sqlite3.OperationalError:
            if attempt == 19:
                raise
            time.sleep(0.05 * (attempt + 1))


def list_runs(root: str | Path, problem: str | None = None, limit: int = 50) -> list[dict]:
    root = Path(root)
    if not (root / INDEX_NAME).exists():
        return []
    with closing(_connect(root)) as con:
        q = ("SELECT run_id, problem, path, created, status, objective, duration, checks_passed, "
             "checks FROM runs")
        args: tuple = ()
        if problem:
            q += " WHERE problem = ?"
            args = (problem,)
        q += " ORDER BY created DESC, run_id DESC LIMIT ?"
        rows = con.execute(q, args + (limit,)).fetchall()
    keys = ["run_id", "problem", "path", "created", "status", "objective", "duration",
            "checks_passed", "checks"]
    out = []
    for r in rows:
        d = dict(zip(keys, r))
        d["checks"] = json.loads(d["checks"] or "{}")
        out.append(d)
    return out


def find_run(root: str | Path, ref: str) -> Path:
    """A run folder from a path, a run id, or a unique prefix of a run id."""
    p = Path(ref)
    if p.is_dir() and (p / "metrics.json").exists():
        return p
    root = Path(root)
    if (root / INDEX_NAME).exists():
        with closing(_connect(root)) as con:
            rows = con.execute("SELECT path FROM runs WHERE run_id LIKE ? ORDER BY created DESC",
                               (ref + "%",)).fetchall()
        if len(rows) == 1 or (rows and rows[0][0].endswith(ref)):
            return Path(rows[0][0])
        if len(rows) > 1:
            raise FileNotFoundError(f"run id prefix {ref!r} is ambiguous: "
                                    + ", ".join(Path(r[0]).name for r in rows[:5]))
    raise FileNotFoundError(f"no run {ref!r} (give a run folder or a run id from "
                            f"'workbench runs')")


def load_metrics(run_dir: Path) -> dict:
    return json.loads((Path(run_dir) / "metrics.json").read_text())
