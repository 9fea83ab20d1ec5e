"""One runner for suites and sweeps: each case is a fresh process with a time limit, run from
a local pool of worker threads (``jobs``) or on a Dask distributed cluster (``dask``).

:func:`execute_case` is the unit of work on both paths: it starts
``python -m workbench.bench.case`` under the case's time limit and returns its record (or a
``timeout`` / ``crashed`` record). Locally a ``ThreadPoolExecutor(jobs)`` calls it; with
Dask the same function is submitted to the cluster's workers, which start the process on
their machine, so the records are the same either way (timings aside). A Dask worker needs
the same workbench install and the problem files at the same paths (the same checkout, or a
shared file system), and for sweeps the results folder too, since each point writes its run
folder where it runs.

Each case process gets one BLAS/OpenMP thread (``OMP_NUM_THREADS`` etc. = 1) unless the
caller's environment sets them, so that ``jobs`` parallel cases do not oversubscribe cores.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path
from typing import Callable, Iterable

from ..text import compact, short_key
from ..environment import THREAD_VARS, new_run_id, usable_cores

TIMING_FIELDS = frozenset({
    "build_s", "build_s_cold", "solve_s", "solve_s_min", "solve_s_max", "total_s", "wall_s",
    "case_s", "plan_wall_s", "cold_s"})
# fields that legitimately differ between two runs of the same case (where, when)
VOLATILE_FIELDS = TIMING_FIELDS | {"run_dir", "traceback", "env", "env_id", "host", "stderr"}

_PKG_ROOT = str(Path(__file__).resolve().parents[2])
#: seconds a case process gets after SIGTERM (its run folder closed, marked FAILED) before
#: it is killed
TERM_GRACE_S = 5.0
_LIVE: set = set()          # case processes running now (killed if the runner is interrupted)
_LIVE_LOCK = threading.Lock()


def _kill_live() -> None:
    with _LIVE_LOCK:
        procs = list(_LIVE)
    for p in procs:
        try:
            p.terminate()
        except OSError:
            pass
    deadline = time.monotonic() + min(TERM_GRACE_S, 2.0)
    for p in procs:
        try:
            p.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            pass
        try:
            p.kill()
        except OSError:
            pass


def _stop(proc: subprocess.Popen) -> None:
    """SIGTERM, a grace period (the case closes its run folder, marked FAILED), then kill."""
    try:
        proc.terminate()
        proc.communicate(timeout=TERM_GRACE_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()


def _child_env() -> dict:
    env = dict(os.environ)
    for v in THREAD_VARS:
        env.setdefault(v, "1")
    env["PYTHONPATH"] = _PKG_ROOT + (os.pathsep + env["PYTHONPATH"]
                                     if env.get("PYTHONPATH") else "")
    env.setdefault("MPLBACKEND", "Agg")
    env["WB_BENCH_PARENT"] = str(os.getpid())   # the case ends itself if this process dies
    return env


def _base_record(spec: dict) -> dict:
    keep = ("case_id", "suite", "problem", "file", "stage", "params", "repeats", "warmup",
            "timeout_s", "point", "expected")
    return {k: spec[k] for k in keep if k in spec}


def execute_case(spec: dict) -> dict:
    """Run one case in a fresh Python process under ``spec['timeout_s']``; return its record.

    Never raises: a case that exceeds its limit is recorded with ``status: timeout``, one
    whose process dies without a record with ``status: crashed`` (and its stderr's tail).
    """
    rec = _base_record(spec)
    timeout = spec.get("timeout_s")
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="wb-case-") as tmp:
        spec_path, out_path = Path(tmp) / "spec.json", Path(tmp) / "record.json"
        spec_path.write_text(json.dumps(spec, default=str))
        cmd = [sys.executable, "-m", "workbench.bench.case", str(spec_path), str(out_path)]
        try:
            proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                    stderr=subprocess.PIPE, env=_child_env())
        except OSError as exc:
            rec.update(status="crashed", success=False, error=f"could not start: {exc}")
            proc = None
        if proc is not None:
            with _LIVE_LOCK:
                _LIVE.add(proc)
            try:
                _, err = proc.communicate(timeout=timeout)
            except subprocess.TimeoutExpired:
                _stop(proc)
                rec.update(status="timeout", success=False,
                           error=f"exceeded its time limit of {timeout:g} s")
            except BaseException:
                proc.kill()
                proc.wait()
                raise
            else:
                if out_path.is_file():
                    try:
                        rec.update(json.loads(out_path.read_text()))
                    except ValueError as exc:
                        rec.update(status="crashed", success=False,
                                   error=f"unreadable record: {exc}")
                else:
                    tail = err.decode(errors="replace")[-2000:] if err else ""
                    rec.update(status="crashed", success=False,
                               error=f"the case process exited with code {proc.returncode} "
                                     "and wrote no record", stderr=tail)
            finally:
                with _LIVE_LOCK:
                    _LIVE.discard(proc)
    rec["wall_s"] = time.perf_counter() - t0
    return rec


def local_jobs(jobs: int | None, log: Callable[[str], None] | None = None) -> int:
    """How many case processes run at once locally: ``jobs`` (default: the usable cores),
    at most the usable cores (each case is a process of one thread: more only queue for
    the same cores and time each other out); a ``log`` line says when ``jobs`` was cut."""
    cores = usable_cores()
    n = max(1, int(jobs or cores))
    if n > cores:
        if log is not None:
            log(f"note: --jobs {n} is more than the {cores} usable core(s); running {cores} "
                "case(s) at a time")
        n = cores
    return n


def run_cases(specs: Iterable[dict], *, jobs: int | None = None, dask=None,
              on_record: Callable[[dict], None] | None = None) -> list[dict]:
    """Run every case; call ``on_record(record)`` as each one finishes (in the caller's
    thread); return the records in the order of ``specs``.

    ``dask``: a scheduler address (``tcp://host:8786``), a ``distributed.Client`` or None
    (local worker processes, ``jobs`` at a time, at most the usable cores; default: those).
    """
    specs = list(specs)
    records: list[dict | None] = [None] * len(specs)
    if not specs:
        return []

    def done(i, rec):
        records[i] = rec
        if on_record is not None:
            on_record(rec)

    if dask is None:
        n = local_jobs(jobs)
        pool = ThreadPoolExecutor(max_workers=min(n, len(specs)), thread_name_prefix="wb-bench")
        try:
            futs = {pool.submit(execute_case, s): i for i, s in enumerate(specs)}
            for fut in as_completed(futs):
                done(futs[fut], fut.result())
        except BaseException:   # Ctrl-C: run nothing more, stop what runs
            pool.shutdown(wait=False, cancel_futures=True)
            _kill_live()
            raise
        pool.shutdown(wait=True)
    else:
        _run_dask(specs, dask, done)
    return records  # type: ignore[return-value]


#: seconds to reach a Dask scheduler (a closed port, a listener that never answers) before
#: the run is refused naming --dask
DASK_CONNECT_S = 5.0


def connect_dask(address: str):
    """A ``distributed.Client`` on ``address``, or a ConfigError naming ``--dask`` after
    :data:`DASK_CONNECT_S` seconds (distributed's own default waits 30 s and more)."""
    from distributed import Client

    from ..errors import ConfigError
    from ..text import safe
    got: dict = {}

    def connect():
        try:
            got["client"] = Client(address, timeout=max(1.0, DASK_CONNECT_S - 1.0))
        except BaseException as exc:       # noqa: BLE001 - handed to the caller below
            got["error"] = exc
    # distributed's handshake has no deadline of its own (a listener that accepts and never
    # answers holds Client() for minutes): wait for it in a thread, at most the deadline
    th = threading.Thread(target=connect, name="wb-dask-connect", daemon=True)
    th.start()
    th.join(DASK_CONNECT_S)
    if "client" in got:
        return got["client"]
    exc = got.get("error")
    why = "no answer" if exc is None else f"{type(exc).__name__}: {safe(exc)}"
    raise ConfigError(f"could not reach a Dask scheduler at {safe(address)!r} within "
                      f"{DASK_CONNECT_S:g} s ({why})"[:400], "--dask")


def _run_dask(specs: list[dict], dask, done) -> None:
    from distributed import as_completed as dask_completed

    own = not hasattr(dask, "submit")
    client = connect_dask(dask) if own else dask
    try:
        futs = [client.submit(execute_case, s, pure=False, key=f"wb-case-{s.get('case_id', i)}-"
                              f"{os.urandom(4).hex()}") for i, s in enumerate(specs)]
        index = {f.key: i for i, f in enumerate(futs)}
    except BaseException:
        if own:
            client.close()
        raise
    try:
        for fut in dask_completed(futs):
            i = index[fut.key]
            try:
                rec = fut.result()
            except Exception as exc:   # the worker died or lost the task
                rec = {**_base_record(specs[i]), "status": "crashed", "success": False,
                       "error": f"the Dask task failed: {type(exc).__name__}: {exc}"}
            done(i, rec)
    except BaseException:   # Ctrl-C: cancel what has not run
        client.cancel(futs)
        raise
    finally:
        if own:
            client.close()


def dask_address(dask) -> str | None:
    """The scheduler address of a ``dask`` argument (an address or a Client)."""
    if dask is None or isinstance(dask, str):
        return dask
    sched = getattr(dask, "scheduler", None)
    return str(getattr(sched, "address", dask))


def comparable(rec: dict) -> dict:
    """A record without the fields that differ between runs of the same case (timings,
    where it ran): two runners agree when these are equal."""
    return {k: v for k, v in rec.items() if k not in VOLATILE_FIELDS}


# ---------------------------------------------------------------------------------------
# suites
def _env_id(env: dict) -> str:
    import hashlib
    return hashlib.sha1(json.dumps(env, sort_keys=True).encode()).hexdigest()[:8]


def _latest_run(folder: Path) -> Path | None:
    runs = sorted(p for p in folder.iterdir() if p.is_dir()) if folder.is_dir() else []
    runs = [p for p in runs if (p / "cases.jsonl").is_file() or (p / "run.json").is_file()]
    return runs[-1] if runs else None


def repair_jsonl(path: Path, log: Callable[[str], None] | None = None) -> bool:
    """Drop a torn last line (a runner killed mid-write) of a records file: truncate it to
    its last full line, so that the case runs again and its record starts on a line of its
    own. True when something was dropped."""
    path = Path(path)
    if not path.is_file():
        return False
    with open(path, "rb+") as fh:
        data = fh.read()
        if not data or data.endswith(b"\n"):
            return False
        keep = data.rfind(b"\n") + 1
        fh.truncate(keep)
        fh.flush()
        os.fsync(fh.fileno())
    if log is not None:
        log(f"warning: {path.name}: dropped a torn last line ({len(data) - keep} bytes, a "
            "runner killed while writing it); its case runs again")
    return True


def _append_line(path: Path, line: str) -> None:
    """One full line, written in one call and fsync'd before the next."""
    data = (line.rstrip("\n") + "\n").encode()
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        view = memoryview(data)
        while view:
            n = os.write(fd, view)
            view = view[n:]
        os.fsync(fd)
    finally:
        os.close(fd)


class _Recorder:
    """Appends each record to ``cases.jsonl`` as it arrives (one fsync'd full line each, so
    a killed runner loses nothing finished) and keeps the environments in ``env.json``."""

    def __init__(self, out_dir: Path, log):
        self.out_dir = out_dir
        self.jsonl = out_dir / "cases.jsonl"
        self.env_path = out_dir / "env.json"
        self.envs = json.loads(self.env_path.read_text()) if self.env_path.is_file() else {}
        self.log = log
        self.count = 0
        self.total = 0

    def __call__(self, rec: dict) -> None:
        env = rec.pop("env", None)
        if env:
            eid = _env_id(env)
            rec["env_id"] = eid
            if eid not in self.envs:
                self.envs[eid] = env
                tmp = self.env_path.with_suffix(".json.tmp")
                tmp.write_text(json.dumps(self.envs, indent=1, sort_keys=True))
                os.replace(tmp, self.env_path)
        _append_line(self.jsonl, json.dumps(rec))
        self.count += 1
        if self.log is not None:
            self.log(describe(rec, self.count, self.total))


def describe(rec: dict, i: int | None = None, n: int | None = None) -> str:
    """One progress line for a finished case."""
    params = " ".join(f"{short_key(k)}={compact(v, none='None')}"
                      for k, v in (rec.get("params") or {}).items())
    head = f"[{i}/{n}] " if i is not None else ""
    what = rec.get("status", "?")
    t = rec.get("solve_s")
    if what == "ok" and isinstance(t, (int, float)):
        what += f" {t:.3g} s"
    elif rec.get("error"):
        what += f": {str(rec['error']).splitlines()[0][:160]}"
    return f"{head}{rec.get('problem', '')} {params}: {what}".strip()


def run_suite(suite_path, *, jobs: int | None = None, dask=None, resume: bool = False,
              results_root: Path = Path("results"), run_id: str | None = None,
              log: Callable[[str], None] | None = None, timeout_s: float | None = None,
              plots: bool = True, command: str | None = None,
              allow_custom_stages: bool = False) -> Path:
    """Run a benchmark suite; return its folder ``results_root/bench/<suite>/<run-id>/``.

    Writes there, as cases finish, ``cases.jsonl`` (one record per case) and ``env.json``;
    at the end ``cases.csv``, ``summary.md`` and the plots. ``resume``: continue the run
    ``run_id`` (default: the latest run of this suite), skipping every case already recorded
    (whatever its status; a torn last record is dropped, so its case runs again).
    ``timeout_s`` replaces every case's time limit. ``allow_custom_stages``: a suite whose
    ``stage`` is ``module:function`` imports and runs that code; it is refused unless this
    is set (``--allow-custom-stages``). Never prints; ``log`` receives one line per finished
    case.
    """
    from datetime import datetime, timezone

    from .suite import load_suite
    from .summary import load_records, write_csv, write_summary

    from .suite import check_stage_allowed
    suite = load_suite(suite_path)
    check_stage_allowed(suite, allow_custom_stages)
    from ..results import safe_name
    folder = Path(results_root) / "bench" / safe_name(suite.name, "suite")
    out_dir = None
    if resume:
        out_dir = folder / run_id if run_id else _latest_run(folder)
        if out_dir is not None and not out_dir.is_dir():
            from ..errors import ConfigError
            raise ConfigError(f"no run {run_id!r} of suite {suite.name!r} to resume "
                              f"(looked in {folder})", "--resume")
    if out_dir is None:
        out_dir = folder / (run_id or new_run_id())
    out_dir.mkdir(parents=True, exist_ok=True)
    if resume:
        repair_jsonl(out_dir / "cases.jsonl", log)
    specs, skipped = _skip_missing_peers(suite.cases())
    if timeout_s is not None:
        for s in specs:
            s["timeout_s"] = float(timeout_s)
    done = {r.get("case_id"): r for r in load_records(out_dir / "cases.jsonl")}
    todo = [s for s in specs if s["case_id"] not in done]
    n_jobs = local_jobs(jobs, None if dask else log)
    meta_path = out_dir / "run.json"
    meta = json.loads(meta_path.read_text()) if meta_path.is_file() else {}
    meta.setdefault("started", datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC"))
    if command is None:
        command = _command("bench", suite_path, jobs=None if dask else n_jobs,
                           dask=dask_address(dask), timeout=timeout_s)
    meta.update(suite=suite.name, run_id=out_dir.name, suite_file=str(suite.path),
                cases=len(specs), jobs=None if dask else n_jobs, dask=dask_address(dask),
                command=command or meta.get("command"))
    meta_path.write_text(json.dumps(meta, indent=1))
    (out_dir / "suite.yaml").write_text(suite.text)
    meta["skipped"] = skipped
    meta_path.write_text(json.dumps(meta, indent=1))
    if log is not None:
        recorded = len(specs) - len(todo)
        log(f"suite {suite.name}: {len(todo)} case(s) to run"
            + (f", {recorded} already recorded" if recorded else "") + f" -> {out_dir}")
        for r in skipped:
            log(f"skipped: {r['problem']} peer {r['peer']}: {r['error']}")
    rec = _Recorder(out_dir, log)
    rec.total = len(todo)
    run_cases(todo, jobs=n_jobs, dask=dask, on_record=rec)
    by_id = {r.get("case_id"): r for r in load_records(out_dir / "cases.jsonl")}
    records = [by_id[s["case_id"]] for s in specs if s["case_id"] in by_id]
    meta["finished"] = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")
    meta_path.write_text(json.dumps(meta, indent=1))
    write_csv(records, out_dir / "cases.csv", suite.grid_keys)
    envs = json.loads((out_dir / "env.json").read_text()) if (out_dir / "env.json").is_file() \
        else {}
    write_summary(suite, records, out_dir, meta=meta, envs=envs, plots=plots)
    return out_dir


def _skip_missing_peers(specs: list[dict]) -> tuple[list[dict], list[dict]]:
    """(cases to run, skipped) of a ``peers`` suite: a case whose peer's package is not
    installed here is not run (one ``skipped`` line each, in the log and the summary; not a
    failure: the run's case count leaves it out)."""
    from .case import split_settings
    from .peers import PEER_KEY, missing
    run, skipped = [], []
    for s in specs:
        peer = split_settings(s.get("overrides") or {})[1].get(PEER_KEY)
        why = missing(str(peer)) if s.get("stage") == "peers" and peer is not None else None
        if why is None:
            run.append(s)
        else:
            skipped.append({**_base_record(s), "status": "skipped", "peer": str(peer),
                            "error": why})
    return run, skipped


def _command(verb: str, path, *, extra: list[str] = (), **opts) -> str:
    """The ``workbench`` command line equivalent to a call (for the summaries)."""
    p = Path(path).resolve()
    try:
        shown = str(p.relative_to(Path.cwd()))
    except ValueError:
        shown = str(p)
    import shlex
    parts = ["workbench", verb, shown, *extra]
    for k, v in opts.items():
        if v is not None and v is not False:
            parts += [f"--{k}"] if v is True else [f"--{k}", f"{v:g}" if isinstance(v, float)
                                                   else str(v)]
    return shlex.join(parts)


def publish(out_dir: Path, dest: Path | None = None) -> Path:
    """Copy a suite run's summary, table and figures to ``results/bench/published/<suite>/``
    (the folder git keeps: the project's published figures)."""
    import shutil
    out_dir = Path(out_dir)
    suite = out_dir.parent.name
    dest = Path(dest) if dest is not None else out_dir.parents[1] / "published" / suite
    dest.mkdir(parents=True, exist_ok=True)
    for p in out_dir.iterdir():
        if p.suffix in (".md", ".csv", ".png", ".svg"):    # figures, not run records
            shutil.copy2(p, dest / p.name)
    return dest
