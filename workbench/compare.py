"""What `workbench compare` says beyond the table: whether the runs are comparable (the same
problem, the same joints), the problem-file settings that differ between them (one per
line), whether their plans ended in the same local optimum, and each run's trajectory,
model and limits for the overlay figure."""
from __future__ import annotations

import numpy as np

from .bench.sweep import flatten
from .plan.starts import same_optimum
from .problem import yaml_load
from .trajectory import Trajectory


def _problem_text(d) -> str:
    """A run folder's problem.yaml, bounded like a problem file and not through a link."""
    from .limits import bound
    from .results import read_run_file
    return read_run_file(d, "problem.yaml", int(bound("yaml.bytes") or 1e9)).decode(
        "utf-8", errors="replace")


def _trajectory(d, name: str):
    """A run folder's ``<name>.npz`` (not through a link, bounded), or None when absent."""
    from .results import MAX_TRAJECTORY_BYTES, run_file
    if not ((d / f"{name}.npz").exists() or (d / f"{name}.npz").is_symlink()):
        return None
    return Trajectory.load(run_file(d, f"{name}.npz", MAX_TRAJECTORY_BYTES))


def differing_settings(dirs) -> list[tuple[str, list]]:
    """The problem-file keys (dotted) whose values differ between the runs' problem.yaml."""
    flats = []
    for d in dirs:
        try:
            flats.append(flatten(yaml_load(_problem_text(d)) or {}))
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
        traj = _trajectory(d, "plan")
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


#: settings listed one per line; past this many, a count (runs of different problems differ
#: in nearly every key)
MAX_SETTING_LINES = 25
#: characters of one value in a settings line
MAX_VALUE_CHARS = 60


def _short(text: str, n: int = MAX_VALUE_CHARS) -> str:
    return text if len(text) <= n else text[:n - 1] + "…"


def settings_lines(differ: list[tuple[str, list]], fmt=str,
                   limit: int = MAX_SETTING_LINES) -> list[str]:
    """``key: a vs b``, one line per differing setting (values cut at 60 characters), at
    most ``limit`` lines, then ``... and N more``."""
    lines = [f"  {k}: " + " vs ".join(_short(fmt(v)) for v in vals) for k, vals in differ[:limit]]
    if len(differ) > limit:
        lines.append(f"  ... and {len(differ) - limit} more (see each run's problem.yaml)")
    return lines


def load_side(d) -> dict:
    """One run for the comparison: ``label`` (its folder's name), ``traj`` (its most faithful
    trajectory: tracked, retimed, then plan; None without one), ``kind`` (which),
    ``model`` and ``limits`` (from its problem.yaml; None when it does not load)."""
    from pathlib import Path
    d = Path(d)
    side = {"label": d.name, "traj": None, "kind": None, "model": None, "limits": None}
    for name in ("tracked", "retimed", "plan"):
        traj = _trajectory(d, name)
        if traj is not None:
            side["traj"], side["kind"] = traj, name
            break
    try:       # joint names, units and limits from the run's own problem, when it loads
        from .problem import problem_from_dict
        pr = problem_from_dict(yaml_load(_problem_text(d)), path=d / "problem.yaml")
        side["model"], side["limits"] = pr.build_model(), pr.bounds
    except Exception:  # noqa: BLE001 - the plot still draws, with q[i] labels
        pass
    return side


def _joints(side: dict) -> list[str] | None:
    m = side.get("model")
    if m is not None:
        return list(m.joint_names)
    t = side.get("traj")
    return None if t is None else [f"q{i + 1}" for i in range(t.q.shape[0])]


def comparability(mets: list[dict], sides: list[dict]) -> list[str]:
    """Warnings, one sentence each, of what the two runs do not share: a different problem,
    a different number of joints or other joint names (the overlay then draws each run's
    own joints; the table sets their numbers side by side, not like for like)."""
    out = []
    names = [str(m.get("problem", "?")) for m in mets]
    labels = [s["label"] for s in sides]
    if len(set(names)) > 1:
        out.append("the runs are of different problems (" + ", ".join(
            f"{lab}: {n}" for lab, n in zip(labels, names)) + "): the table sets their numbers "
            "side by side, but they are not the same task; the optimum is not compared")
    joints = [_joints(s) for s in sides]
    if all(j is not None for j in joints) and len({tuple(j) for j in joints}) > 1:
        counts = [len(j) for j in joints]
        desc = "; ".join(f"{lab} has {len(j)} ({', '.join(j[:8])}{', ...' if len(j) > 8 else ''})"
                         for lab, j in zip(labels, joints))
        if len(set(counts)) > 1:
            lo, hi = min(counts) + 1, max(counts)
            rows = f"row {lo} shows" if lo == hi else f"rows {lo}..{hi} show"
            out.append(f"the runs have different joints: {desc}; the overlay draws joint i of "
                       f"each run on row i, and {rows} the longer run alone")
        else:
            out.append(f"the runs' joints have other names: {desc}; the overlay draws joint i "
                       "of each run on row i")
    return out
