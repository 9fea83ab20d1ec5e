"""Retime stage speed: the whole stage vs toppra's own solve, on the same path.

    .venv/bin/python benchmarks/retime_bench.py [--reps 21] [--json out.json]

For each case (two-link at 500 and 1000 grid points, the 7-joint Panda at 500, on a spline
through waypoints; then both at 500 on their planned paths, Hermite-Simpson with 60 intervals,
as ``workbench run`` retimes them; limits dq, ddq, tau), it runs ``retime`` ``reps`` times
after a warm-up and reports medians of

* ``solve``: toppra's own solve inside the stage (``TOPPRA(...)`` construction with its
  default solver wrapper + ``compute_parameterization``: controllable sets, forward pass);
* ``total``: the whole stage (path, constraints, feasibility, solve, time law, sampling at
  1 kHz, the dense 10× check), and ``total / solve`` per run (target ≤ 1.5 at 500 points);
* ``toppra-classes``: for reference, plain toppra on the same path with its own constraint
  classes (``JointVelocityConstraint``, ``JointAccelerationConstraint``,
  ``JointTorqueConstraint`` calling the inverse dynamics per grid point from Python) and
  ``ParametrizeConstAccel``, sampled at 1 kHz (waypoint paths only).

Timings on a shared machine are noisy: medians over many runs, and the ratio is taken run by
run (numerator and denominator measured in the same call).
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT)) if str(ROOT) not in sys.path else None

from workbench.problem import problem_from_dict  # noqa: E402
from workbench.retime import retime  # noqa: E402
from workbench.retime.path import waypoint_path  # noqa: E402


def two_link(N):
    return problem_from_dict({
        "model": {"builtin": "two_link_planar"},
        "limits": {"dq": {"max": [2.0, 3.0]}, "ddq": {"max": [8.0, 8.0]}, "tau": {"max": 30.0}},
        "task": {"start": {"q": [-0.5, 0.3], "dq": [0, 0]}, "goal": {"q": [1.5, -0.8], "dq": [0, 0]},
                 "duration": 1.0, "waypoints": [{"t": 0.5, "q": [0.6, 0.4]}]},
        "retime": {"path": "waypoints", "gridpoints": N, "constraints": ["dq", "ddq", "tau"]}})


def panda(N):
    return problem_from_dict({
        "model": {"urdf": str(ROOT / "robots" / "panda.urdf"), "tip": "panda_hand_tcp",
                  "lock": {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}},
        "limits": {"ddq": {"max": 15.0}},
        "task": {"start": {"q": [0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8]},
                 "goal": {"q": [1.5, 0.3, 0.5, -1.2, 0.6, 2.2, -0.3]}, "duration": 2.0,
                 "waypoints": [{"t": 1.0, "q": [0.8, 0.2, 0.2, -1.8, 0.3, 1.8, 0.2]}]},
        "retime": {"path": "waypoints", "gridpoints": N, "constraints": ["dq", "ddq", "tau"]}})


def planned(name, N):
    """The path a run retimes by default: the problem's plan (``retime.path: plan``). (The
    two-link task takes 1.5 s: 2 rad at 2 rad/s and 8 rad/s² from rest to rest needs at
    least 1.25 s, and the plan refuses a shorter one.)"""
    from workbench.plan import plan
    if name == "two_link":
        base = problem_from_dict({
            "model": {"builtin": "two_link_planar"},
            "limits": {"dq": {"max": [2.0, 3.0]}, "ddq": {"max": [8.0, 8.0]}, "tau": {"max": 30.0}},
            "task": {"start": {"q": [-0.5, 0.3], "dq": [0, 0]},
                     "goal": {"q": [1.5, -0.8], "dq": [0, 0]}, "duration": 1.5,
                     "objective": {"effort": 1.0}},
            "plan": {"intervals": 60},
            "retime": {"path": "plan", "gridpoints": N, "constraints": ["dq", "ddq", "tau"]}})
    else:
        base = problem_from_dict({
            "model": {"urdf": str(ROOT / "robots" / "panda.urdf"), "tip": "panda_hand_tcp",
                      "lock": {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}},
            "limits": {"ddq": {"max": 15.0}},
            "task": {"start": {"q": [0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8], "dq": 0.0},
                     "goal": {"q": [1.5, 0.3, 0.5, -1.2, 0.6, 2.2, -0.3], "dq": 0.0},
                     "duration": 2.0, "objective": {"effort": 1.0}},
            "plan": {"intervals": 60},
            "retime": {"path": "plan", "gridpoints": N, "constraints": ["dq", "ddq", "tau"]}})
    return base, plan(base).trajectory


def toppra_classes(problem, rate=1000.0):
    """Plain toppra on the stage's own path (its constraint classes, per-point inv. dyn.)."""

    import toppra.algorithm as algo
    import toppra.constraint as tc
    from toppra.interpolator import AbstractGeometricPath

    model = problem.build_model()
    gp = waypoint_path(problem, model)

    class P(AbstractGeometricPath):
        def __call__(self, s, order=0):
            s_ = np.atleast_1d(np.asarray(s, float))
            out = (gp.derivs(s_)[order]).T
            return out[0] if np.ndim(s) == 0 else out

        @property
        def dof(self):
            return gp.nq

        @property
        def path_interval(self):
            return np.array([gp.s0, gp.s1])

    lim = model.limits
    ID = model.inverse_dynamics

    def inv_dyn(q, dq, ddq):
        return np.asarray(ID(q, dq, ddq)).ravel()

    t0 = time.perf_counter()
    cons = [tc.JointVelocityConstraint(lim.dq_max),
            tc.JointAccelerationConstraint(np.column_stack([-lim.ddq_max, lim.ddq_max])),
            tc.JointTorqueConstraint(inv_dyn, np.column_stack([-lim.tau_max, lim.tau_max]),
                                     np.zeros(model.nq), discretization_scheme=1)]
    inst = algo.TOPPRA(cons, P(), gridpoints=np.linspace(gp.s0, gp.s1, problem.retime.gridpoints),
                       parametrizer="ParametrizeConstAccel")
    traj = inst.compute_trajectory(0, 0)
    t = np.arange(0, traj.duration, 1 / rate)
    traj(t), traj(t, 1), traj(t, 2)
    return time.perf_counter() - t0, traj.duration


def bench(name, problem, reps, path=None):
    model = problem.build_model()
    for _ in range(3):
        retime(problem, model=model, path=path)
    solve, total, ratio = [], [], []
    for _ in range(reps):
        r = retime(problem, model=model, path=path)
        solve.append(r.solve_s)
        total.append(r.total_s)
        ratio.append(r.total_s / r.solve_s)
    base = ([toppra_classes(problem) for _ in range(max(3, reps // 4))] if path is None
            else [(float("nan"), float("nan"))])
    out = {"case": name, "gridpoints": problem.retime.gridpoints, "duration": r.duration,
           "solve_ms": 1e3 * statistics.median(solve), "total_ms": 1e3 * statistics.median(total),
           "ratio_median": statistics.median(ratio), "ratio_min": min(ratio),
           "toppra_classes_ms": 1e3 * statistics.median(b[0] for b in base),
           "toppra_classes_duration": base[0][1],
           "breakdown_ms": {k: 1e3 * v for k, v in r.stats["timings"].items()},
           "samples": r.stats["samples"], "dense_samples": r.stats["dense_samples"],
           "max_violation": r.max_violation}
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=21)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    cases = [("two_link", two_link(500), None), ("two_link", two_link(1000), None),
             ("panda_7dof", panda(500), None),
             ("two_link plan", *planned("two_link", 500)), ("panda plan", *planned("panda", 500))]
    rows = [bench(n, p, args.reps, path) for n, p, path in cases]
    print(f"{'case':14s} {'N':>5s} {'solve ms':>9s} {'total ms':>9s} {'total/solve':>11s} "
          f"{'toppra-classes ms':>17s}  T [s]")
    for r in rows:
        print(f"{r['case']:14s} {r['gridpoints']:5d} {r['solve_ms']:9.2f} {r['total_ms']:9.2f} "
              f"{r['ratio_median']:11.2f} {r['toppra_classes_ms']:17.2f}  {r['duration']:.4f}"
              f" (toppra-classes {r['toppra_classes_duration']:.4f})")
        print("               breakdown ms: " + ", ".join(f"{k} {v:.2f}" for k, v in r["breakdown_ms"].items()))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
