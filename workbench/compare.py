"""What `workbench compare` says beyond the table: the problem-file settings that differ
between two runs, and whether their plans ended in the same local optimum."""
from __future__ import annotations

import numpy as np

from .bench.sweep import flatten
from .plan.starts import same_optimum
from .problem import yaml_load
from .trajectory import Trajectory


def differing_settings(dirs) -> list[tuple[str, list]]:
    """The problem-file keys (dotted) whose values differ between the runs' problem.yaml."""
    flats = []
    for d in dirs:
        try:
            flats.append(flatten(yaml_load((d / "problem.yaml").read_text()) or {}))
        except Exception:  # noqa: BLE001 - a run without its problem file: nothing to say
            return []
    keys = sorted(set().union(*flats))
    return [(k, [f.get(k) for f in flats]) for k in keys
            if len({repr(f.get(k)) for f in flats}) > 1]


def optimum_verdict(dirs, mets, fmt=str) -> str | None:
    """Whether two successful plans of the same problem ended in the same local optimum
    (paths within 0.05 rad on 101 common samples, objectives within 1 %)."""
    plans = [m.get("plan") or {} for m in mets]
    if len(dirs) != 2 or not all(p.get("success") for p in plans):
        return None
    if mets[0].get("problem") != mets[1].get("problem"):
        return None
    recs = []
    for d, p in zip(dirs, plans):
        f = d / "plan.npz"
        traj = Trajectory.load(f) if f.exists() else None
        q = None
        if traj is not None:
            q = traj.sample(np.linspace(traj.t[0], traj.t[-1], 101)).q
        recs.append({"objective": float(p.get("objective", float("nan"))), "q": q})
    # runs of other settings (intervals, limits) differ in objective by their discretisation:
    # the same optimum is the same path (within 0.05 rad) at objectives within 1 %
    same = same_optimum(recs[0], recs[1], rtol=1e-2, qtol=0.05)
    a, b = recs[0]["objective"], recs[1]["objective"]
    if same:
        return f"optimum: both plans ended in the same local optimum (objective {fmt(a)})"
    dq = ""
    if recs[0]["q"] is not None and recs[1]["q"] is not None and \
            recs[0]["q"].shape == recs[1]["q"].shape:
        dq = f", paths up to {fmt(float(np.max(np.abs(recs[0]['q'] - recs[1]['q']))))} rad apart"
    return (f"optimum: the two plans ended in different local optima (objective {fmt(a)} vs "
            f"{fmt(b)}{dq}); plan.starts searches several")
