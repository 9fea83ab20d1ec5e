"""What needs the model: its limits merged with the file's, and the file checked against it.

:meth:`~workbench.problem.schema.Problem.resolve` runs, in this order,
:func:`build_model_cached`, :func:`resolve_limits`, :func:`check_against_model` (raises,
changes nothing) and :func:`fill_from_model` (writes the broadcast per-joint lists and the
defaults that depend on other sections).
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ConfigError
from ..models.library import build_model

if TYPE_CHECKING:
    from ..models.model import Limits, Model
    from ..models.spec import ModelSpec
    from .schema import Problem

_MODEL_CACHE: dict = {}


def build_model_cached(spec: ModelSpec, mass_scale: float = 1.0) -> Model:
    """Build (once per spec, file contents and mass scale) the model a spec names."""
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
    """A scalar repeated n times, or a list that must have n values."""
    if isinstance(value, list):
        if len(value) != n:
            raise ConfigError(f"expected {n} values ({what}), got {len(value)}: {value}", path)
        return np.asarray(value, float)
    return np.full(n, float(value))


def resolve_limits(prob: Problem, model: Model) -> Limits:
    """The model's limits (e.g. from the URDF) overridden by the file's ``limits:`` section."""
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


def _trajectory(prob: Problem) -> str:
    """What track follows: as written, else the retimed trajectory when there is one."""
    tr = prob.track
    if tr.trajectory is not None:
        return tr.trajectory
    return "retimed" if prob.retime is not None else "plan"


def check_against_model(prob: Problem, model: Model) -> None:
    """Lengths against nq/nu/tip dimension, start/goal/waypoints inside the limits, and the
    sections that need one another. Raises the first :class:`ConfigError`; changes nothing."""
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
        if ob.dim != model.tip_dim:
            kind = ob.kind
            hint = (f" (use {'circle' if model.tip_dim == 2 else 'sphere'})"
                    if kind in ("circle", "sphere") else
                    f" (give {model.tip_dim} numbers per point)")
            raise ConfigError(f"a {ob.dim}-D {kind} does not fit a {model.tip_dim}-D model"
                              + hint, f"task.obstacles[{k}].{kind}")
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
            _broadcast(getattr(tr.gains, key), nq, f"track.gains.{key}", what)
        if tr.model_error.payload is not None:
            model.require_tip("track.model_error.payload")
        if _trajectory(prob) == "retimed" and prob.retime is None:
            raise ConfigError("'retimed' needs a retime: section", "track.trajectory")
        if tr.controller not in ("tvlqr", "mpc") and model.nu < nq:
            raise ConfigError(f"controller '{tr.controller}' needs every joint driven; model "
                              f"'{model.name}' is underactuated (nu = {model.nu} < nq = {nq}): "
                              "use tvlqr or mpc", "track.controller")
    if prob.retime is not None and model.nu < nq and (
            "tau" in prob.retime.constraints or prob.retime.path == "plan"):
        # along a fixed path the unactuated rows are equality constraints no time law meets
        # in general: refused here, before planning, not when the retimer reaches them
        raise ConfigError(f"retime needs every joint driven; model '{model.name}' is "
                          f"underactuated (nu = {model.nu} < nq = {nq}): leave out the "
                          "retime: section (track the plan with tvlqr)", "retime")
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


def fill_from_model(prob: Problem, model: Model) -> None:
    """After :func:`check_against_model`: every per-joint list of the task and the gains at
    full length (nq), and ``track.trajectory`` defaulted."""
    nq = model.nq
    what = f"one per joint, nq = {nq}"
    task = prob.task
    for sname in ("start", "goal"):
        st = getattr(task, sname)
        for key in ("q", "dq"):
            v = getattr(st, key)
            if v is not None:
                setattr(st, key, _broadcast(v, nq, f"task.{sname}.{key}", what).tolist())
    for k, wp in enumerate(task.waypoints):
        if wp.q is not None:
            wp.q = _broadcast(wp.q, nq, f"task.waypoints[{k}].q", what).tolist()
    if prob.track is not None:
        tr = prob.track
        for key in ("kp", "kd"):
            v = getattr(tr.gains, key)
            setattr(tr.gains, key, _broadcast(v, nq, f"track.gains.{key}", what).tolist())
        tr.trajectory = _trajectory(prob)
