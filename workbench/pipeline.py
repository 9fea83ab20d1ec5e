"""``run(problem)``: every stage a problem file names, in order.

    model -> plan -> retime -> track -> checks -> report

Each stage takes what the stage before produced. Outcomes are values: a failed solve or an
infeasible path ends the run with ``status == "error"`` and its diagnostics in
``metrics``; nothing already written is lost. With ``out`` set, a run folder is written
through :mod:`workbench.results` (the only module that writes run folders).
"""
from __future__ import annotations

import datetime as _dt
import errno
import functools
import signal
import threading
import time
import traceback
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import yaml

from .assumptions import RETIME_TOLERANCE, dense_excess, excess_text  # noqa: F401 - API
from .environment import environment
from .errors import ConfigError, WorkbenchError
from .problem import Problem, load_problem
from .trajectory import Trajectory

Progress = Callable[..., None]


class Terminated(KeyboardInterrupt):
    """SIGTERM (``kill``, ``timeout``, a scheduler) during a run: handled like Ctrl-C, the
    run folder is marked ``FAILED`` ("terminated") and indexed."""

    def __init__(self, signum: int = signal.SIGTERM):
        super().__init__(f"signal {signum} ({signal.Signals(signum).name})")
        self.signum = signum


@contextmanager
def sigterm_as_interrupt():
    """While the block runs, SIGTERM raises :class:`Terminated` (only in the main thread;
    elsewhere, or when the caller installed its own handler, nothing changes)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    try:
        old = signal.getsignal(signal.SIGTERM)
    except (ValueError, OSError):
        old = None
    if old is not signal.SIG_DFL:       # the caller handles SIGTERM itself
        yield
        return

    def handler(signum, frame):
        _TERM["signum"] = signum        # raised again at the next progress event, since
        raise Terminated(signum)        # a solver may swallow this one (CasADi does)
    _TERM["signum"] = None
    signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)
        _TERM["signum"] = None


_TERM: dict = {"signum": None}


def _check_terminated() -> None:
    """Raise :class:`Terminated` if SIGTERM came during this run (and was swallowed)."""
    if _TERM["signum"] is not None:
        raise Terminated(_TERM["signum"])


#: OSError numbers that mean the run folder cannot be written (full disk, quota, ...)
_WRITE_ERRNOS = {errno.ENOSPC, getattr(errno, "EDQUOT", errno.ENOSPC), errno.EROFS, errno.EIO,
                 errno.EFBIG}


def _interrupt_reason(exc: BaseException, while_: str = "") -> str:
    if isinstance(exc, Terminated):
        return f"terminated by {exc}{while_}"
    return f"interrupted by the user (KeyboardInterrupt){while_}"


@dataclass
class RunResult:
    problem: Problem
    model: Any = None
    plan: Any = None                      # workbench.plan.Plan
    retime_result: Any = None             # workbench.retime.Retimed
    track_result: Any = None              # workbench.track.Tracked
    checks: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    status: str = "error"                 # passed | failed | error | interrupted
    error: str | None = None
    run_dir: Path | None = None

    @property
    def retimed(self) -> Trajectory | None:
        return None if self.retime_result is None else self.retime_result.trajectory

    @property
    def tracked(self) -> Trajectory | None:
        return None if self.track_result is None else self.track_result.trajectory

    @property
    def passed(self) -> bool:
        return self.status == "passed"

    @property
    def exit_code(self) -> int:
        """0: every check passed; 1: a check failed; 2: an error (solver failure, ...)."""
        return {"passed": 0, "failed": 1}.get(self.status, 2)

    @property
    def failed_checks(self) -> dict:
        return {k: v for k, v in self.checks.items() if not v.get("passed")}


def _plan_info(p) -> dict:
    keys = ("method", "status", "success", "objective", "iterations", "build_s", "solve_s",
            "max_defect", "max_residual", "max_bound_violation", "T", "violations",
            "refine_passes")
    info = {k: getattr(p, k, None) for k in keys}
    info["intervals"] = None if getattr(p, "mesh", None) is None else int(len(p.mesh) - 1)
    info["solver"] = (getattr(p, "stats", None) or {}).get("solver")
    info["stats"] = getattr(p, "stats", None)
    # plan.starts: every start's record and the distinct local optima (their paths are in
    # optima.npz), so that a review sees whether a better motion was found or looked for
    info["best_start"] = getattr(p, "best_start", None)
    info["starts"] = [dict(r) for r in getattr(p, "starts", None) or []]
    info["optima"] = [{k: v for k, v in o.items() if k not in ("q", "t")}
                      for o in getattr(p, "optima", None) or []]
    return info


def save_optima(path: Path, optima) -> None:
    """The distinct optima's knot paths (``optima.npz``: t_k, q_k, objective_k)."""
    arrays = {}
    for k, o in enumerate(optima or []):
        if o.get("q") is not None:
            arrays[f"t_{k}"], arrays[f"q_{k}"] = np.asarray(o["t"]), np.asarray(o["q"])
            arrays[f"objective_{k}"] = np.asarray(o["objective"])
    if arrays:
        np.savez_compressed(path, **arrays)


def load_optima(path: Path, infos) -> list | None:
    """The optima of ``optima.npz`` merged with their metrics.json records."""
    if not Path(path).exists():
        return None
    out = []
    with np.load(path) as z:
        for k, info in enumerate(infos or []):
            if f"q_{k}" in z.files:
                out.append({**info, "t": z[f"t_{k}"], "q": z[f"q_{k}"]})
    return out


def _sigterm_safe(fn):
    """``fn`` with SIGTERM raising :class:`Terminated` while it runs (see
    :func:`sigterm_as_interrupt`): a killed run ends like an interrupted one. A run folder
    that cannot be written (a full disk) ends the run as an ``error`` that says so."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with sigterm_as_interrupt():
            return fn(*args, **kwargs)
    return wrapper


def _resolved_yaml(problem: Problem) -> str:
    raw = problem.raw
    m = raw.get("model")
    if isinstance(m, dict) and problem.model.urdf is not None:
        m["urdf"] = problem.model.urdf          # absolute, so the saved file loads anywhere
    return yaml.safe_dump(raw, sort_keys=False, default_flow_style=None)


def _run(problem: Problem | str | Path, *, out: str | Path | None = None,
        progress: Progress | None = None, overrides: dict | None = None,
        run_id: str | None = None, dask=None) -> RunResult:
    """Run every stage the problem names and return a :class:`RunResult`.

    ``out``: a results root (``results/``); the run then gets a folder
    ``<out>/<problem>/<run-id>/`` and a row in ``<out>/index.sqlite``. ``progress`` is
    called as ``progress(event, **info)`` with events ``stage`` (name), ``plan_iter``
    (iteration, objective, inf_pr), ``track`` (fraction) and ``done``. ``dask``: a
    scheduler address (or Client) on which the starts of ``plan.starts`` are solved.
    """
    from .results import RunFolder
    if not isinstance(problem, Problem):
        problem = load_problem(problem, overrides=overrides)
    elif overrides:
        from .problem import problem_from_dict
        problem = problem_from_dict(problem.raw, name=problem.name, path=problem.path,
                                    overrides=overrides)
    report_progress = progress or (lambda *a, **k: None)

    def emit(event, **info):
        _check_terminated()
        report_progress(event, **info)
    folder = RunFolder.create(out, problem.name, run_id) if out is not None else None
    res = RunResult(problem=problem)
    created = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    metrics: dict = {"problem": problem.name, "created": created,
                     "run_id": folder.run_id if folder else None,
                     "source": str(problem.path) if problem.path else None,
                     "stages": [], "times": {}}
    metrics.update(environment())
    res.metrics = metrics
    phase = None

    def stage(name):
        metrics["stages"].append(name)
        emit("stage", name=name)
        return time.perf_counter()

    def done(name, t0):
        metrics["times"][name] = time.perf_counter() - t0

    try:
        if folder:
            folder.write_text("problem.yaml", _resolved_yaml(problem))
        t0 = stage("model")
        model = problem.build_model()
        res.model = model
        metrics["model"] = {"name": model.name, "nq": model.nq, "nu": model.nu,
                            "joint_names": model.joint_names, "source": model.source}
        done("model", t0)

        # -- plan ---------------------------------------------------------------------
        from .plan import plan as make_plan
        t0 = stage("plan")

        def on_iter(it, obj, inf_pr=None, **_):
            emit("plan_iter", iteration=it, objective=obj, inf_pr=inf_pr)

        guess = None
        if problem.plan.guess == "toppra":     # done here too, to record what it became
            from .plan.guess import toppra_guess
            guess, note = toppra_guess(problem, model)
            metrics["plan_guess"] = note
        p = make_plan(problem, model=model, guess=guess, progress=on_iter, dask=dask)
        res.plan = p
        metrics["plan"] = _plan_info(p)
        done("plan", t0)
        if folder:
            folder.save_trajectory("plan", p.trajectory, model.joint_names)
            if len(getattr(p, "optima", None) or []) > 1:
                save_optima(folder.path("optima.npz"), p.optima)
            try:
                p.save(folder.path("plan_solution.npz"))
            except Exception as exc:  # noqa: BLE001 - the csv/npz trajectory is already saved
                metrics.setdefault("warnings", []).append(
                    f"plan_solution.npz not written ({type(exc).__name__}: {exc})")
        if not p.success:
            why = "; ".join(getattr(p, "violations", []) or [])
            raise _StageFailed(f"plan failed: {p.status}" + (f" ({why})" if why else ""))

        # -- retime -------------------------------------------------------------------
        if problem.retime is not None:
            from .retime import retime
            t0 = stage("retime")
            r = retime(problem, model=model, path=p.trajectory)
            res.retime_result = r
            phase = getattr(r, "phase", None)
            metrics["retime"] = {"method": r.method, "duration": r.duration, "solve_s": r.solve_s,
                                 "total_s": r.total_s, "max_violation": r.max_violation,
                                 "stats": getattr(r, "stats", {})}
            # the same excess the check retime_dense_check fails on (and the path's own
            # excursion past a position limit, which min_position_margin judges)
            over = [excess_text(e, with_time=False) for e in dense_excess(r)]
            q_over = (r.max_violation or {}).get("q")
            if getattr(r, "dense_excess", None) is not None and q_over and \
                    q_over > RETIME_TOLERANCE:
                over.append(f"q by {100 * q_over:.1f} % of its range")
            if over:
                metrics.setdefault("warnings", []).append(
                    "retime: limits exceeded between grid points on the dense check: "
                    + ", ".join(over))
            done("retime", t0)
            if folder:
                folder.save_trajectory("retimed", r.trajectory, model.joint_names)
                if phase:
                    folder.save_arrays("phase", phase)

        # -- track --------------------------------------------------------------------
        if problem.track is not None:
            from .track import track
            t0 = stage("track")
            ref = res.retimed if problem.track.trajectory == "retimed" else p.trajectory
            tracked = track(problem, ref, model=model,
                            progress=lambda f: emit("track", fraction=f))
            res.track_result = tracked
            metrics["track"] = {"controller": problem.track.controller,
                                "reference": problem.track.trajectory, "stats": tracked.stats}
            done("track", t0)
            if folder:
                folder.save_trajectory("tracked", tracked.trajectory, model.joint_names)

        # -- checks -------------------------------------------------------------------
        # every limit the model has is checked unless the file turns it off (checks.py)
        from .checks import evaluate_checks
        t0 = stage("checks")
        res.checks = evaluate_checks(problem, plan=p, tracked=res.track_result, model=model,
                                     retimed=res.retimed)
        dense = retime_dense_check(res.retime_result)
        if dense is not None:
            res.checks["retime_dense_check"] = dense
        metrics["checks"] = res.checks
        done("checks", t0)
        _check_terminated()
        res.status = "passed" if all(c.get("passed") for c in res.checks.values()) else "failed"
    except KeyboardInterrupt as exc:
        res.status, res.error = "interrupted", _interrupt_reason(exc)
        metrics["status"], metrics["error"] = res.status, res.error
        if folder:
            res.run_dir = _close(folder, res, metrics)
        raise
    except _StageFailed as exc:
        res.status, res.error = "error", str(exc)
    except Exception as exc:  # noqa: BLE001 - any stage failure is an outcome, recorded
        res.status = "error"
        where = f"{metrics['stages'][-1] if metrics['stages'] else 'setup'} stage"
        if isinstance(exc, OSError) and exc.errno in _WRITE_ERRNOS:
            from .results import _os_error
            res.error = f"{where}: the run folder could not be written: {_os_error(exc)}"
        elif isinstance(exc, WorkbenchError):      # a refusal: its message names the key
            res.error = f"{where}: {exc}"
        else:
            res.error = f"{where}: {type(exc).__name__}: {exc}"
        metrics["traceback"] = traceback.format_exc()

    metrics["status"] = res.status
    metrics["error"] = res.error
    _add_margins(metrics, problem, res)
    _add_assumptions(metrics, problem, res)
    # -- report (also after a failure: a review wants to see what went wrong) --------------
    if folder and problem.report is not None and res.model is not None and res.plan is not None:
        t0 = stage("report")
        try:
            _write_report(folder.dir, problem, res, phase)
        except KeyboardInterrupt as exc:
            res.status, res.error = "interrupted", _interrupt_reason(exc, " while reporting")
            metrics["status"], metrics["error"] = res.status, res.error
            res.run_dir = _close(folder, res, metrics)
            raise
        except Exception as exc:  # noqa: BLE001 - the run's data is saved; note and go on
            metrics["report_error"] = f"{type(exc).__name__}: {exc}"
            metrics["report_traceback"] = traceback.format_exc()
        done("report", t0)
    if folder:
        res.run_dir = _close(folder, res, metrics)
    report_progress("done", status=res.status)
    return res


run = _sigterm_safe(_run)


def _close(folder, res: RunResult, metrics: dict) -> Path:
    """Close the run folder; what could not be written becomes warnings, and a run whose
    metrics.json could not be written is an error (its outcome is not saved)."""
    reason = res.error if res.status in ("error", "interrupted") else None
    run_dir = folder.close(res.status, metrics, reason=reason)
    if folder.warnings:
        metrics.setdefault("warnings", []).extend(folder.warnings)
    if folder.unsaved and res.status != "interrupted":
        res.status = "error"
        res.error = (f"{res.error}; " if res.error else "") + \
            f"the run's outcome is not saved ({folder.unsaved})"
        metrics["status"], metrics["error"] = res.status, res.error
    return run_dir


def _add_margins(metrics: dict, problem: Problem, res: RunResult) -> None:
    """``metrics["margins"]``: each trajectory's margins to its limits (also after a failed
    stage, for what there is); a failure here is a warning, never the run's outcome."""
    if res.model is None or res.plan is None or getattr(res.plan, "trajectory", None) is None:
        return
    try:
        from .checks import margins
        metrics["margins"] = margins({"plan": res.plan.trajectory, "retimed": res.retimed,
                                      "tracked": res.tracked}, res.model, problem.bounds)
    except Exception as exc:  # noqa: BLE001 - the margins are a summary; note and go on
        metrics.setdefault("warnings", []).append(
            f"margins not computed ({type(exc).__name__}: {exc})")


def _add_assumptions(metrics: dict, problem: Problem, res: RunResult) -> None:
    """``metrics["assumptions"]``: what the verdict rests on (see :mod:`.assumptions`); a
    failure here is a warning, never the run's outcome."""
    if res.model is None:
        return
    try:
        from .assumptions import verdict_assumptions
        metrics["assumptions"] = verdict_assumptions(problem, res.model, res)
    except Exception as exc:  # noqa: BLE001 - a summary; note and go on
        metrics.setdefault("warnings", []).append(
            f"assumptions not listed ({type(exc).__name__}: {exc})")


def retime_dense_check(r) -> dict | None:
    """The FAILED check ``retime_dense_check`` when the retimed motion exceeds a limit on
    the dense check (:func:`dense_excess`), else None: value the largest excess (relative),
    limit :data:`RETIME_TOLERANCE`, where the limit and joint, when its time."""
    ex = dense_excess(r)
    if not ex:
        return None
    w = max(ex, key=lambda e: e["excess"])
    where = f"{w['limit']} {w['joint']}".strip()
    t = w.get("t")
    return {"value": float(w["excess"]), "limit": RETIME_TOLERANCE, "passed": False,
            "where": where, "when": float(t) if t is not None else float("nan"),
            "detail": ("the retimed motion exceeds its limits between grid points on the dense "
                       "check, after the retimer's own refinement: " + "; ".join(map(excess_text, ex))),
            "checked": True}


class _StageFailed(WorkbenchError):
    pass


def _write_report(out_dir: Path, problem: Problem, res: RunResult, phase) -> dict:
    from .report import make_report
    trajs = {"plan": res.plan.trajectory}
    if res.retimed is not None:
        trajs["retimed"] = res.retimed
    if res.tracked is not None:
        trajs["tracked"] = res.tracked
    rep = problem.report
    return make_report(Path(out_dir), problem=problem, model=res.model, trajs=trajs,
                       plan_info=res.metrics.get("plan", {}), checks=res.checks, phase=phase,
                       metrics=res.metrics, plots=list(rep.plots), formats=list(rep.formats),
                       animation=bool(rep.animation), optima=getattr(res.plan, "optima", None))


def rebuild_report(run_dir: str | Path) -> dict:
    """Rebuild ``report.html`` and the plots of a saved run without re-solving."""
    from .problem import problem_from_dict, yaml_load
    from .report import make_report
    from .results import load_metrics
    run_dir = Path(run_dir)
    metrics = load_metrics(run_dir)
    raw = yaml_load((run_dir / "problem.yaml").read_text())
    src = metrics.get("source")
    problem = problem_from_dict(raw, name=metrics.get("problem", run_dir.parent.name),
                                path=src if src and Path(src).exists() else run_dir / "problem.yaml")
    model = problem.build_model()
    trajs = {}
    for name in ("plan", "retimed", "tracked"):
        f = run_dir / f"{name}.npz"
        if f.exists():
            trajs[name] = Trajectory.load(f)
    if "plan" not in trajs:
        raise ConfigError(f"{run_dir} has no saved plan to report on")
    phase = None
    if (run_dir / "phase.npz").exists():
        with np.load(run_dir / "phase.npz") as z:
            phase = {k: z[k] for k in z.files}
    from .problem import ReportSpec
    rep = problem.report or ReportSpec()
    return make_report(run_dir, problem=problem, model=model, trajs=trajs,
                       plan_info=metrics.get("plan", {}), checks=metrics.get("checks", {}),
                       phase=phase, metrics=metrics, plots=list(rep.plots),
                       formats=list(rep.formats), animation=bool(rep.animation),
                       optima=load_optima(run_dir / "optima.npz",
                                          (metrics.get("plan") or {}).get("optima")))
