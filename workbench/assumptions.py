"""What a run's verdict rests on: the modelling choices and gaps a reviewer signs with it.

    verdict_assumptions(problem, model, result) -> [{"kind": str, "text": str}, ...]

One entry per assumption, in this order of kinds:

* ``geometry``: links whose exact geometry is a fallback capsule (mesh not found, no
  ``<collision>``; ``CollisionModel.fallback_links``, else the fallback sentences of
  ``Collision.notes``) and the other notes of the link geometry;
* ``locked_joints``: joints held at a fixed position (``model.lock``);
* ``dissipation``: what the plan's model leaves out or simplifies: the URDF's friction or
  damping turned off (``model.friction`` / ``model.damping: false``), Coulomb friction
  smoothed in the plan, a compliant contact surface only the tracking plant models;
* ``model_error``: how the tracking plant differs from the controller's model
  (``track.model_error``), or that it does not;
* ``retime``: a limit the retimed motion exceeds on the dense check;
* ``starts``: a start of ``plan.starts`` that failed, and why;
* ``clearance_pairs``: pairs left out of the clearance headline (status "fixed" or
  "excluded" in ``checks["min_clearance"]["pairs"]``);
* ``not_checked``: a limit the model has that no check covers (turned off, or no input).

``result`` is a :class:`~workbench.pipeline.RunResult` (or anything with ``checks``,
``plan`` and ``retime_result``); every part is read with ``getattr``, so a run that stopped
early lists what it has. Texts are plain sentences (no markup).
"""
from __future__ import annotations

import math

#: a retimed limit exceeded by more than this (relative) on the dense check fails the check
#: ``retime_dense_check`` (the retimer's own refinement aims below it)
RETIME_TOLERANCE = 0.01

#: the order kinds are listed in
KINDS = ("geometry", "locked_joints", "dissipation", "model_error", "retime", "starts",
         "clearance_pairs", "not_checked")


def _names(xs, most: int = 8) -> str:
    xs = [str(x) for x in xs]
    return ", ".join(xs[:most]) + (f" and {len(xs) - most} more" if len(xs) > most else "")


def _geometry(problem) -> list[str]:
    try:
        col = problem.collision()
    except Exception:  # noqa: BLE001 - no geometry to speak of
        return []
    links = getattr(col, "links", None) if col is not None else None
    if links is None:
        return []
    notes = list(getattr(col, "notes", None) or getattr(links, "notes", None) or [])
    fallback = getattr(links, "fallback_links", None)
    fb_notes = [n for n in notes if "fallback" in n or "no <collision>" in n]
    if fallback is None:
        fallback = [n.split(":", 1)[0] for n in fb_notes]
    out = []
    if fallback:
        out.append(f"fallback capsules stand in for the exact geometry of {len(fallback)} "
                   f"link{'s' if len(fallback) != 1 else ''} ({_names(fallback)}: collision "
                   "mesh not found or no <collision> element): the clearance is measured on "
                   "these capsules, not on the true geometry")
    out += [n for n in notes if n not in fb_notes]
    return out


def _locked(problem, model) -> list[str]:
    lock = (getattr(model, "source", None) or {}).get("lock") or getattr(problem.model, "lock",
                                                                          None)
    if not lock:
        return []
    return [f"joint{'s' if len(lock) != 1 else ''} locked at a fixed position (model.lock): "
            + ", ".join(f"{k} = {float(v):g}" for k, v in lock.items())
            + ": not planned, tracked or checked"]


def _dissipation(problem, model) -> list[str]:
    out = []
    spec = problem.model
    if getattr(spec, "urdf", None) is not None:
        if getattr(spec, "friction", None) is False:
            out.append("the URDF's joint Coulomb friction is left out of the model "
                       "(model.friction: false): plan, retime and tracking plant")
        if getattr(spec, "damping", None) is False:
            out.append("the URDF's joint viscous damping is left out of the model "
                       "(model.damping: false): plan, retime and tracking plant")
    if getattr(model, "has_friction", False):
        eps = getattr(model, "friction_eps", None)
        out.append("joint Coulomb friction is smoothed, f_c tanh(dq / eps)"
                   + (f" with eps = {float(eps):g}" if eps else "")
                   + ", in the plan and the retime; the tracking plant has the exact "
                     "f_c sign(dq)")
    contact = getattr(problem.task, "contact", None)
    if contact is not None and problem.track is not None:
        out.append("the plan holds the tool on a rigid contact surface; only the tracking "
                   f"plant models its compliance (stiffness {float(contact.stiffness):g} N/m, "
                   f"damping {float(contact.damping):g} N·s/m)")
    return out


def _model_error(problem) -> list[str]:
    tr = problem.track
    if tr is None:
        return []
    me = getattr(tr, "model_error", None)
    parts = []
    if me is not None and float(me.mass_scale) != 1.0:
        parts.append(f"every mass and inertia x{float(me.mass_scale):g}")
    if me is not None and me.payload is not None:
        parts.append(f"a payload of {float(me.payload.mass):g} kg at the tool")
    push = getattr(tr, "disturbance", None)
    pushed = []
    if push is not None:
        f = [float(x) for x in push.force]
        pushed = [f"a push of {math.hypot(*f):.3g} N on the tool, unknown to the controller, "
                  f"from t = {float(push.start):g} s for {float(push.duration):g} s "
                  "(track.disturbance)"]
    if not parts:
        return ["the tracking plant is the controller's own model (no track.model_error): "
                "the tracking checks assume a perfect model"] + pushed
    return [f"the tracking plant differs from the controller's model by "
            f"{' and '.join(parts)} (track.model_error); no other model error is simulated"
            ] + pushed


def _retime(result) -> list[str]:
    out = []
    for e in dense_excess(getattr(result, "retime_result", None)):
        at = f" of {e['joint']}" if e.get("joint") else ""
        t = e.get("t")
        when = f" at t = {t:.4g} s" if t is not None and math.isfinite(t) else ""
        out.append(f"the retimed motion exceeds its {e['limit']} limit{at} by "
                   f"{100 * float(e['excess']):.1f} %{when} between grid points on the dense "
                   "check (retime_dense_check fails)")
    return out


def _starts(result) -> list[str]:
    plan = getattr(result, "plan", None)
    out = []
    for r in getattr(plan, "starts", None) or []:
        if not r.get("success"):
            out.append(f"plan start {r.get('start', '?')} failed: {r.get('status', '?')}")
        if r.get("note"):
            out.append(f"plan.starts: {r['note']}")
    return out


def _pairs(result) -> list[str]:
    checks = getattr(result, "checks", None) or {}
    pairs = (checks.get("min_clearance") or {}).get("pairs") or []
    out = []
    for status, what in (("fixed", "fixed pairs are left out of the clearance headline"),
                         ("excluded", "pairs excluded from the clearance check")):
        rows = [p for p in pairs if p.get("status") == status]
        if rows:
            whys = {p.get("why") or "" for p in rows}
            one = len(whys) == 1                  # one reason for all: said once
            out.append(f"{what}" + (f" ({whys.pop()})" if one and "" not in whys else "")
                       + ": " + "; ".join(
                f"{p.get('a')} – {p.get('b')} {float(p.get('min', math.nan)):.3g} m"
                + (f" ({p['why']})" if p.get("why") and not one else "") for p in rows))
    return out


def _not_checked(problem, model, result) -> list[str]:
    from .checks import default_limits

    checks = getattr(result, "checks", None) or {}
    try:
        has = {k for k, (lim, _) in default_limits(problem, model).items() if lim is not None}
        if math.isfinite(float(getattr(problem.bounds, "ee_force_max", math.inf))):
            has.add("max_ee_force")            # a force limit, checked or not
    except Exception:  # noqa: BLE001 - without the limits, nothing to say
        return []
    out = []
    for name, c in checks.items():
        if name in has and not c.get("checked", True):
            why = str(c.get("detail", "")).removeprefix("not checked: ")
            out.append(f"{name} is not checked although the model has that limit: {why}")
    return out


def verdict_assumptions(problem, model, result) -> list[dict]:
    """What the verdict rests on: ``[{"kind", "text"}]`` in :data:`KINDS`' order."""
    got = {"geometry": _geometry(problem), "locked_joints": _locked(problem, model),
           "dissipation": _dissipation(problem, model), "model_error": _model_error(problem),
           "retime": _retime(result), "starts": _starts(result), "clearance_pairs": _pairs(result),
           "not_checked": _not_checked(problem, model, result)}
    return [{"kind": k, "text": t} for k in KINDS for t in got[k]]


def excess_text(e: dict, with_time: bool = True) -> str:
    """One :func:`dense_excess` record as ``"<limit>[ of <joint>] by <pct> %[ at t = <t> s]"``
    (the time only where known and ``with_time``)."""
    at = f" of {e['joint']}" if e.get("joint") else ""
    t = e.get("t")
    when = (f" at t = {t:.4g} s" if with_time and t is not None and math.isfinite(t)
            else "")
    return f"{e['limit']}{at} by {100 * float(e['excess']):.1f} %{when}"


def dense_excess(r) -> list[dict]:
    """The limits a retimed motion exceeds on the dense check, each ``{limit, joint, t,
    excess}`` (excess relative: 0.824 = 82.4 % over): ``r.dense_excess`` where the retimer
    records it, else one entry per limit of ``r.max_violation`` over
    :data:`RETIME_TOLERANCE` (joint and time then unknown: "" and NaN)."""
    if r is None:
        return []
    got = getattr(r, "dense_excess", None)
    if got is not None:
        return [dict(e) for e in got]
    return [{"limit": k, "joint": "", "t": float("nan"), "excess": float(v)}
            for k, v in (getattr(r, "max_violation", None) or {}).items()
            if v is not None and v > RETIME_TOLERANCE]
