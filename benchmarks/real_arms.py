"""Real arms end to end (issue 12): every robot of robots/example-robot-data/ (URDFs of
example-robot-data 6.0.0, unedited) rest to rest with default settings.

The task: start at 35 % and goal at 65 % of every limited joint's range (±0.5 rad for
continuous ones), T = 2 s, minimum effort, Hermite-Simpson; retime the plan with [dq, tau] at
margin 0.85; computed-torque tracking at 1 kHz (kp 400, kd 40); checks: tracking ≤ 0.02 rad,
τ ratio ≤ 1, defect ≤ 1e-6.

    python benchmarks/real_arms.py [ROBOT,ROBOT,...|all] [N,N,...]

Prints one row per robot and N: plan iterations, objective, retimed duration, the worst
limit ratio on the retimed dense samples (value ÷ margin × limit), tracking error, final error, verdict.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DIR = ROOT / "robots" / "example-robot-data"
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

# robot: (URDF file, tip frame, locked joints)
ROBOTS = {
    "ur3": ("ur3_robot.urdf", "tool0", {}),
    "ur5": ("ur5_robot.urdf", "tool0", {}),
    "ur10": ("ur10_robot.urdf", "tool0", {}),
    "xarm7": ("xarm7.urdf", "link_eef", {}),
    "kinova": ("kinova.urdf", "j2s6s200_end_effector", {}),
    "talos_left_arm": ("talos_left_arm.urdf", "gripper_left_base_link", {}),
    "double_pendulum": ("double_pendulum.urdf", "link2", {}),
    "double_pendulum_continuous": ("double_pendulum_continuous.urdf", "link2", {}),
    "double_pendulum_simple": ("double_pendulum_simple.urdf", "link3", {}),
    "finger_edu": ("finger_edu.urdf", "finger_tip_link", {}),
    "z1": ("z1.urdf", "link06", {}),
    "so100": ("so100.urdf", "gripper", {}),
    "so101": ("so101.urdf", "gripper_frame_link", {}),
    "panda": ("panda.urdf", "panda_hand_tcp",
              {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}),
    "panda9": ("panda.urdf", "panda_hand_tcp", {}),
    "twodofs": ("TwoDofs.urdf", "Tip", {}),
}


def task_ends(urdf: str, lock: dict, a: float = 0.35, b: float = 0.65):
    """Start and goal at fractions a, b of each moving joint's range (±0.5 rad unbounded)."""
    import pinocchio as pin
    m = pin.buildModelFromUrdf(str(DIR / urdf))
    qs, qg = [], []
    for j in range(1, m.njoints):
        if m.names[j] in lock:
            continue
        jm = m.joints[j]
        if jm.nq == 0:
            continue
        lo, hi = m.lowerPositionLimit[jm.idx_q], m.upperPositionLimit[jm.idx_q]
        if jm.nq == 2 or not (np.isfinite(lo) and np.isfinite(hi)) or hi - lo > 100:
            qs.append(-0.5)
            qg.append(0.5)
        else:
            qs.append(float(lo + a * (hi - lo)))
            qg.append(float(lo + b * (hi - lo)))
    return qs, qg


def problem(name: str, N: int = 40, T: float = 2.0, extra: dict | None = None,
            ends: tuple[float, float] = (0.35, 0.65)):
    """The corpus task on robot ``name``; ``ends``: start and goal as fractions of each
    joint's range (other tasks on the same arm)."""
    from workbench.problem import problem_from_dict
    urdf, tip, lock = ROBOTS[name]
    qs, qg = task_ends(urdf, lock, *ends)
    model = {"urdf": urdf}
    if tip:
        model["tip"] = tip
    if lock:
        model["lock"] = lock
    d = {"model": model,
         "task": {"start": {"q": qs, "dq": 0.0}, "goal": {"q": qg, "dq": 0.0}, "duration": T,
                  "objective": {"effort": 1.0}},
         "plan": {"method": "hermite_simpson", "intervals": N},
         "retime": {"path": "plan", "constraints": ["dq", "tau"], "margin": 0.85},
         "track": {"trajectory": "retimed", "controller": "computed_torque", "rate": 1000,
                   "gains": {"kp": 400.0, "kd": 40.0}},
         "checks": {"max_tracking_error": 0.02, "max_tau_ratio": 1.0, "max_defect": 1e-6}}
    for k, v in (extra or {}).items():
        d.setdefault(k, {}).update(v)
    return problem_from_dict(d, name=name, path=DIR / f"{name}.yaml")


def row(name: str, N: int) -> dict:
    import workbench as wb
    t0 = time.perf_counter()
    try:
        r = wb.run(problem(name, N))
    except wb.ConfigError as exc:            # refused at load: a row, not a crash
        return {"robot": name, "N": N, "status": "refused", "error": str(exc),
                "wall_s": time.perf_counter() - t0, "warnings": ""}
    out = {"robot": name, "N": N, "status": r.status, "error": r.error or "",
           "wall_s": time.perf_counter() - t0}
    p = r.plan
    if p is not None:
        out.update(iterations=p.iterations, objective=p.objective, plan_status=p.status)
    if r.retime_result is not None:
        out["T_retimed"] = r.retime_result.duration
        ratios = (r.metrics.get("retime") or {}).get("stats", {}).get("max_ratio") or {}
        out["worst_ratio"] = max([v for v in ratios.values() if isinstance(v, (int, float))],
                                 default=float("nan"))
    ch = r.checks or {}
    out["tracking"] = (ch.get("max_tracking_error") or {}).get("value")
    out["final"] = (r.track_result.stats.get("final_error")
                    if r.track_result is not None else None)
    out["warnings"] = "; ".join(r.metrics.get("warnings") or [])
    return out


def _f(v, fmt="{:.4g}"):
    return "-" if v is None or (isinstance(v, float) and v != v) else fmt.format(v)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    names = list(ROBOTS) if not argv or argv[0] == "all" else argv[0].split(",")
    Ns = [int(x) for x in argv[1].split(",")] if len(argv) > 1 else [40, 100]
    print("| robot | N | plan it | objective | retimed T [s] | worst dense ratio | "
          "tracking [rad] | final [rad] | verdict |")
    print("|---|---|---|---|---|---|---|---|---|")
    for n in names:
        for N in Ns:
            o = row(n, N)
            why = o["error"].splitlines()[0][:90] if o["error"] else o["warnings"][:90]
            print(f"| {n} | {N} | {o.get('iterations', '-')} | {_f(o.get('objective'))} | "
                  f"{_f(o.get('T_retimed'))} | {_f(o.get('worst_ratio'), '{:.5f}')} | "
                  f"{_f(o.get('tracking'))} | {_f(o.get('final'))} | {o['status']}"
                  + (f": {why}" if why else "") + " |", flush=True)


if __name__ == "__main__":
    main()
