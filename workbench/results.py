"""Run folders and the SQLite index (the only module that writes run folders).

Layout: ``results/<problem>/<run-id>/`` holding ``problem.yaml`` (resolved, overrides
applied), ``plan.npz``/``.csv``, ``retimed.npz``/``.csv``, ``tracked.npz``/``.csv``,
``phase.npz``, ``metrics.json``, ``plots/``, ``animation.gif`` and ``report.html``.
``<problem>`` is the problem's name reduced to a safe folder name (:func:`safe_name`:
``[A-Za-z0-9._-]``, never ``.``/``..``), so a run folder is always inside the results root.

A run writes into ``results/<problem>/.<run-id>.partial/`` and renames it to its final
name when it ends, whether it passed, failed its checks, or stopped on an error, Ctrl-C or
SIGTERM; a run that did not finish carries ``"status": "error"`` (or ``"interrupted"``) in
its ``metrics.json`` and a ``FAILED`` file saying why. The index is ``results/index.sqlite``
in WAL mode, so parallel runs and sweeps can add rows safely. It is a cache of the run
folders: paths in it are relative to its folder, a damaged index is moved aside
(``index.sqlite.corrupt-<time>``) and rebuilt from the folders (:func:`rebuild_index`),
and a failure to write it never changes a run's outcome.
"""
from __future__ import annotations

import datetime as _dt
import errno
import json
import logging
import os
import re
import sqlite3
import time
from contextlib import closing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .environment import new_run_id
from .errors import ConfigError
from .plain import to_plain

INDEX_NAME = "index.sqlite"
#: the largest metrics.json read back (a run writes tens of kB; a 3 GB sparse file is not read)
MAX_METRICS_BYTES = 50_000_000
#: seconds a run waits for an index another process holds locked before it gives up on
#: adding its row (a warning; the run folder is what counts)
INDEX_WAIT_S = 10.0
log = logging.getLogger(__name__)
Warn = Callable[[str], None]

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

_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")
_MAX_NAME = 100


def safe_name(name, default: str = "problem") -> str:
    """``name`` as one safe folder name: characters outside ``[A-Za-z0-9._-]`` collapsed to
    ``_``, leading dots stripped (never ``.``, ``..`` or a hidden folder), at most 100
    characters; ``default`` when nothing is left."""
    s = _UNSAFE.sub("_", str(name)).lstrip(".")[:_MAX_NAME].rstrip(".")
    return s if s.strip("_") else default


def write_json(path: Path, data) -> Path:
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    try:
        tmp.write_text(json.dumps(to_plain(data, strict_json=True), indent=2, sort_keys=False))
        os.replace(tmp, path)
    except BaseException:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise
    return path


def _default_warn(msg: str) -> None:
    log.warning(msg)


@dataclass
class RunFolder:
    """A run's folder while it is written (``work``) and once it is done (``final``)."""

    root: Path
    problem: str
    run_id: str
    work: Path
    final: Path
    closed: bool = False
    #: what went wrong while closing (a file not written, the index not updated)
    warnings: list = field(default_factory=list)
    #: metrics.json could not be written: the run's outcome is not saved
    unsaved: str | None = None

    @staticmethod
    def create(results_root: str | Path, problem: str, run_id: str | None = None) -> "RunFolder":
        root = Path(results_root)
        run_id = safe_name(run_id, "run") if run_id else new_run_id()
        parent = root / safe_name(problem)
        if parent.is_symlink() or (root.is_dir() and parent.exists()
                                   and parent.resolve().parent != root.resolve()):
            raise ConfigError(f"the problem's results folder {parent} is a symbolic link; run "
                              "folders are not written through links (remove it, or name "
                              "another --out)")
        parent.mkdir(parents=True, exist_ok=True)
        work = parent / f".{run_id}.partial"
        final = parent / run_id
        taken = f"run id {run_id!r} is taken in {parent} (a run of that id exists or runs); " \
                "give another id"
        if final.exists() or final.is_symlink():
            raise ConfigError(taken)
        try:
            work.mkdir()
        except FileExistsError:
            raise ConfigError(taken) from None
        return RunFolder(root, str(problem), run_id, work, final)

    @property
    def dir(self) -> Path:
        return self.final if self.closed else self.work

    def path(self, name: str) -> Path:
        p = self.dir / name
        if self.dir.resolve() not in p.resolve().parents:
            raise ValueError(f"{name!r} is not a file name inside the run folder")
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
        """Write metrics.json (and FAILED), rename to the final name, add to the index.

        Never raises for a file it cannot write (a full disk) or an index it cannot update:
        what went wrong is in :attr:`warnings` (and :attr:`unsaved` when metrics.json is
        not written); the folder is renamed all the same, keeping what was written."""
        if self.closed:
            return self.final
        if reason:
            try:
                self.write_text("FAILED", reason.rstrip() + "\n")
            except OSError as exc:
                self.warnings.append(f"FAILED not written: {_os_error(exc)}")
        try:
            self.write_json("metrics.json", metrics)
        except OSError as exc:
            self.unsaved = f"metrics.json not written: {_os_error(exc)}"
            self.warnings.append(self.unsaved)
            if not reason:      # mark the folder as not finished, if anything can be written
                try:
                    self.write_text("FAILED", self.unsaved + "\n")
                except OSError:
                    pass
        try:
            os.replace(self.work, self.final)
        except OSError as exc:
            self.warnings.append(f"the run folder keeps its name {self.work.name} "
                                 f"({_os_error(exc)})")
            self.final = self.work
        self.closed = True
        if self.unsaved is None:
            index_add(self.root, self.run_id, self.problem, self.final, status, metrics,
                      warn=self.warnings.append)
        return self.final


def _os_error(exc: OSError) -> str:
    what = exc.strerror or str(exc)
    if exc.errno in (errno.ENOSPC, getattr(errno, "EDQUOT", -1)):
        what += " (the disk is full)"
    where = f": {exc.filename}" if exc.filename else ""
    return f"[Errno {exc.errno}] {what}{where}" if exc.errno else f"{type(exc).__name__}: {exc}"


# ---------------------------------------------------------------------------------------
# the index
def _is_corrupt(exc: BaseException) -> bool:
    """A DatabaseError that says the file is damaged (not: locked, busy, read-only)."""
    if not isinstance(exc, sqlite3.DatabaseError):
        return False
    msg = str(exc).lower()
    return any(s in msg for s in ("not a database", "malformed", "corrupt", "file is encrypted"))


def _check_index_path(root: Path) -> None:
    """Refuse an index that is a symbolic link (to another database, to /etc/passwd) or not a
    file (a folder): it is not opened, so nothing is written through it."""
    index = root / INDEX_NAME
    for p in (index, Path(str(index) + "-wal"), Path(str(index) + "-shm")):
        if p.is_symlink():
            raise OSError(errno.ELOOP, "the run index (or its -wal/-shm file) is a symbolic "
                          "link; it is not opened (remove the link: 'workbench runs "
                          "--rebuild-index' makes the index again)", str(p))
        if p.exists() and not p.is_file():
            raise OSError(errno.EISDIR, "the run index is not a file (a folder?); it is not "
                          "opened (move it away: 'workbench runs --rebuild-index' makes the "
                          "index again)", str(p))


def _is_locked(exc: BaseException) -> bool:
    return "locked" in str(exc).lower() or "busy" in str(exc).lower()


def _open(root: Path) -> sqlite3.Connection:
    root.mkdir(parents=True, exist_ok=True)
    _check_index_path(root)
    try:
        con = sqlite3.connect(root / INDEX_NAME, timeout=INDEX_WAIT_S / 2)
    except sqlite3.OperationalError as exc:       # a read-only folder, no permission
        raise OSError(errno.EACCES, f"the run index cannot be opened ({exc})",
                      str(root / INDEX_NAME)) from None
    try:
        con.execute(f"PRAGMA busy_timeout={int(INDEX_WAIT_S / 2 * 1000)}")
        con.execute("PRAGMA journal_mode=WAL")
        con.execute(_SCHEMA)
        ok = con.execute("PRAGMA quick_check").fetchone()
        if not ok or ok[0] != "ok":
            raise sqlite3.DatabaseError(f"database disk image is malformed ({ok and ok[0]})")
    except BaseException:
        con.close()
        raise
    return con


def _move_aside(root: Path, warn: Warn, why: str) -> Path | None:
    stamp = _dt.datetime.now().strftime("%Y%m%dT%H%M%S")
    index = root / INDEX_NAME
    dest = root / f"{INDEX_NAME}.corrupt-{stamp}"
    n = 1
    while dest.exists():
        n += 1
        dest = root / f"{INDEX_NAME}.corrupt-{stamp}-{n}"
    try:
        os.replace(index, dest)
    except FileNotFoundError:       # another process moved it already
        return None
    for suffix in ("-wal", "-shm"):
        side = root / (INDEX_NAME + suffix)
        try:
            if suffix == "-wal":
                os.replace(side, Path(str(dest) + suffix))
            else:
                side.unlink()
        except OSError:
            pass
    warn(f"the run index {index} is damaged ({why}); moved it to {dest.name} and rebuilt it "
         "from the run folders")
    return dest


def _connect(root: Path, warn: Warn | None = None) -> sqlite3.Connection:
    """The index, opened; a damaged one is moved aside and rebuilt from the folders."""
    warn = warn or _default_warn
    try:
        return _open(root)
    except sqlite3.DatabaseError as exc:
        if not _is_corrupt(exc):
            if isinstance(exc, sqlite3.OperationalError) and not _is_locked(exc):
                # read-only, no permission: a file problem, said as one
                raise OSError(errno.EACCES, f"the run index cannot be used ({exc})",
                              str(root / INDEX_NAME)) from None
            raise
        _move_aside(root, warn, str(exc))
    con = _open(root)
    try:
        _fill_from_folders(con, root)
    except BaseException:
        con.close()
        raise
    return con


def _row(run_id, problem, path: Path, root: Path, status, metrics: dict) -> tuple:
    checks = metrics.get("checks") or {}
    if not isinstance(checks, dict):
        checks = {}
    passed = None if not checks else int(all(bool(c.get("passed")) for c in checks.values()
                                             if isinstance(c, dict)))
    plan = metrics.get("plan") or {}
    objective = plan.get("objective")
    duration = (metrics.get("retime") or {}).get("duration") or plan.get("T")
    created = metrics.get("created") or _dt.datetime.now(_dt.timezone.utc).isoformat(
        timespec="seconds")

    def num(v):
        try:
            return None if v is None else float(v)
        except (TypeError, ValueError):
            return None
    return (str(run_id), str(problem), _stored_path(path, root), str(created), str(status),
            num(objective), num(duration), passed,
            json.dumps(to_plain(checks, strict_json=True)),
            json.dumps(to_plain(metrics, strict_json=True)))


def _stored_path(path: Path, root: Path) -> str:
    """A run folder's path relative to the index's folder (absolute if it is elsewhere)."""
    path = Path(path)
    try:
        return path.relative_to(root).as_posix()
    except ValueError:
        pass
    try:
        return path.resolve().relative_to(root.resolve()).as_posix()
    except ValueError:
        return str(path.resolve())


def _resolve_path(stored: str, root: Path, problem: str | None = None,
                  run_id: str | None = None) -> Path:
    """A stored path, read against the index's folder (old rows: against the folder the
    run was started from, or found by problem and run id)."""
    p = Path(stored)
    if p.is_absolute():
        return p
    cands = [root / p, p]
    if problem is not None and run_id is not None:
        cands.append(root / safe_name(problem) / run_id)
    for c in cands:
        if c.is_dir():
            return c.resolve()
    return (root / p).resolve()


def index_add(root: str | Path, run_id: str, problem: str, path: Path, status: str,
              metrics: dict, warn: Warn | None = None) -> bool:
    """Add (or replace) a run's row; True when it was written. Never raises: an index that
    cannot be written is a warning (``warn``), the run folder is what counts."""
    root = Path(root)
    warn = warn or _default_warn
    try:
        row = _row(run_id, problem, path, root, status, metrics)
    except (TypeError, ValueError) as exc:
        warn(f"the run was not added to the index ({exc})")
        return False
    moved = False
    deadline = time.monotonic() + INDEX_WAIT_S
    for attempt in range(20):
        try:
            with closing(_connect(root, warn)) as con, con:
                con.execute("INSERT OR REPLACE INTO runs VALUES (?,?,?,?,?,?,?,?,?,?)", row)
            return True
        except sqlite3.DatabaseError as exc:
            if _is_corrupt(exc) and not moved:     # damage the check on opening missed
                moved = True
                _move_aside(root, warn, str(exc))
                try:
                    rebuild_index(root, warn)
                except (sqlite3.Error, OSError):
                    pass
                continue
            if isinstance(exc, sqlite3.OperationalError) and attempt < 19 and \
                    _is_locked(exc) and time.monotonic() < deadline:
                time.sleep(0.05 * (attempt + 1))
                continue
            warn(f"the run was not added to the index {root / INDEX_NAME} ({exc}); "
                 "'workbench runs --rebuild-index' adds it from its folder")
            return False
        except (sqlite3.Error, OSError) as exc:
            warn(f"the run was not added to the index {root / INDEX_NAME} ({exc}); "
                 "'workbench runs --rebuild-index' adds it from its folder")
            return False
    return False


# ---------------------------------------------------------------------------------------
# rebuilding
def run_folders(root: str | Path) -> list[Path]:
    """Every finished run folder under ``root``: ``<root>/<problem>/<run-id>/`` holding a
    ``metrics.json`` or a ``FAILED`` (``.partial`` and other hidden folders left out)."""
    root = Path(root)
    out = []
    if not root.is_dir():
        return out
    for parent in sorted(root.iterdir()):
        if not parent.is_dir() or parent.name.startswith("."):
            continue
        try:
            kids = sorted(parent.iterdir())
        except OSError:
            continue
        for d in kids:
            if d.is_dir() and not d.name.startswith(".") and (
                    (d / "metrics.json").is_file() or (d / "FAILED").is_file()):
                out.append(d)
    return out


def _folder_row(d: Path, root: Path) -> tuple:
    metrics: dict = {}
    try:
        metrics = load_metrics(d)
    except (OSError, ValueError):      # ConfigError is a ValueError
        pass
    status = metrics.get("status")
    if not status:
        status = "error"
        why = ""
        try:
            why = (d / "FAILED").read_text().strip()
        except OSError:
            pass
        metrics = {**metrics, "status": status,
                   "error": why or "metrics.json missing or unreadable"}
    if not metrics.get("created"):
        try:
            mtime = (d / "FAILED" if (d / "FAILED").exists() else d).stat().st_mtime
            metrics["created"] = _dt.datetime.fromtimestamp(
                mtime, _dt.timezone.utc).isoformat(timespec="seconds")
        except OSError:
            pass
    problem = metrics.get("problem") or d.parent.name
    run_id = metrics.get("run_id") or d.name
    if run_id != d.name:          # a copied or renamed folder: its name is its id
        run_id = d.name
    return _row(run_id, problem, d, root, status, metrics)


def _fill_from_folders(con: sqlite3.Connection, root: Path, replace_all: bool = False) -> int:
    rows = [_folder_row(d, root) for d in run_folders(root)]
    with con:
        if replace_all:
            con.execute("DELETE FROM runs")
        con.executemany("INSERT OR REPLACE INTO runs VALUES (?,?,?,?,?,?,?,?,?,?)", rows)
    return len(rows)


def rebuild_index(root: str | Path, warn: Warn | None = None) -> int:
    """Rebuild ``<root>/index.sqlite`` from the run folders (a damaged index is moved aside
    first); return how many runs it holds now."""
    root = Path(root)
    warn = warn or _default_warn
    with closing(_connect(root, warn)) as con:
        return _fill_from_folders(con, root, replace_all=True)


# ---------------------------------------------------------------------------------------
# reading
def list_runs(root: str | Path, problem: str | None = None, limit: int = 50,
              warn: Warn | None = None) -> list[dict]:
    root = Path(root)
    if not (root / INDEX_NAME).exists():
        if not run_folders(root):
            return []
        rebuild_index(root, warn)        # folders but no index (deleted): make it again
    with closing(_connect(root, warn)) as con:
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
        try:
            d["checks"] = json.loads(d["checks"] or "{}")
        except ValueError:
            d["checks"] = {}
        d["path"] = str(_resolve_path(d["path"], root, d["problem"], d["run_id"]))
        out.append(d)
    return out


def find_run(root: str | Path, ref: str, warn: Warn | None = None) -> Path:
    """A run folder from a path, a run id, or a unique prefix of a run id."""
    p = Path(ref)
    if p.is_dir() and (p / "metrics.json").exists():
        return p
    root = Path(root)
    if (root / INDEX_NAME).exists() or run_folders(root):
        if not (root / INDEX_NAME).exists():
            rebuild_index(root, warn)
        like = ref.replace("\\", "\\\\").replace("%", "\\%").replace("_", "\\_") + "%"
        with closing(_connect(root, warn)) as con:
            rows = con.execute("SELECT run_id, path, problem FROM runs WHERE run_id LIKE ? "
                               "ESCAPE '\\' ORDER BY created DESC", (like,)).fetchall()
        exact = [r for r in rows if r[0] == ref]
        if exact:
            rows = exact
        if len(rows) == 1:
            return _resolve_path(rows[0][1], root, rows[0][2], rows[0][0])
        if len(rows) > 1:
            raise FileNotFoundError(f"run id prefix {ref!r} is ambiguous: "
                                    + ", ".join(r[0] for r in rows[:5]))
    raise FileNotFoundError(f"no run {ref!r} (give a run folder or a run id from "
                            f"'workbench runs')")


#: the largest trajectory (.npz) of a run folder read back
MAX_TRAJECTORY_BYTES = 500_000_000


def run_file(run_dir: Path, name: str, max_bytes: int = MAX_METRICS_BYTES) -> Path:
    """The path of a file of a run folder, once it is known to be a plain file (not a
    symbolic link: a ``plan.npz`` linked to /etc/shadow is not opened) of at most
    ``max_bytes``. Raises ConfigError (FileNotFoundError when it is not there)."""
    p = Path(run_dir) / name
    if p.is_symlink():
        raise ConfigError(f"{p} is a symbolic link; files of a run folder are not read "
                          "through links")
    size = p.stat().st_size
    if not p.is_file():
        raise ConfigError(f"{p} is not a file")
    if size > max_bytes:
        raise ConfigError(f"{p} is {size:,} bytes, over the {max_bytes:,} a run file may have; "
                          "not read")
    return p


def read_run_file(run_dir: Path, name: str, max_bytes: int = MAX_METRICS_BYTES) -> bytes:
    """A file of a run folder, read bounded (:func:`run_file`)."""
    with open(run_file(run_dir, name, max_bytes), "rb") as fh:
        return fh.read(max_bytes + 1)


def load_metrics(run_dir: Path) -> dict:
    """A run's metrics.json: bounded in size, not through a link, a JSON mapping (nested
    too deeply, an integer of thousands of digits: refused, naming the file)."""
    p = Path(run_dir) / "metrics.json"
    data = read_run_file(run_dir, "metrics.json")
    try:
        out = json.loads(data)
    except RecursionError:
        raise ConfigError(f"{p}: nested too deeply to be a run's metrics") from None
    except ValueError as exc:
        raise ConfigError(f"{p}: not valid JSON ({str(exc)[:200]})") from None
    if not isinstance(out, dict):
        raise ConfigError(f"{p}: expected a JSON mapping, got {type(out).__name__}")
    return out
