"""Jerk-limited retime on straight-line Panda moves: duration against the exact line optimum
and compute time.

    .venv/bin/python benchmarks/jerk_bench.py [--reps 5] [--grid 100 400] [--ocp] [--json out.json]

Each case is a rest-to-rest straight joint-space line (``retime.path: waypoints`` with no
waypoints, ``method: ocp``, constraints dq (the URDF's), ddq and dddq (Franka's datasheet
figures; a tenth or a hundredth of the jerk)).  Per case and grid size it reports

* ``T``: the stage's duration, and ``T / T*`` against the exact line optimum T*: ruckig on
  one axis λ ∈ [0, 1] (q = q0 + λ Δ) with the tightest scaled limits min_j L_j / |Δ_j|
  (margin applied as the stage does);
* ``T_phase``: ruckig's 7-joint solve with ``Synchronization.Phase`` (equal to T* where
  one joint binds every limit; where different joints bind velocity, acceleration and jerk
  ruckig cannot phase-synchronise and falls back to time synchronisation, off the line);
* ``T_indep``: ruckig's joint-independent optimum (the slowest joint alone; a lower bound);
* ``stage ms``: the whole ``retime`` call (median over ``reps`` after a warm-up), and its
  ``solve`` part; ``ruckig µs``: the oracle's own solve;
* ``q̈ ends``, ``jerk``: max |q̈| / ddq limit of the time law at t = 0 and T, and max |q⃛| /
  jerk limit on the dense check; ``dense_excess``: entries left (``Retimed.dense_excess``);
* with ``--ocp``: the same with the straight-line shortcut turned off (the path-following
  OCP, as on a curved path).

The machine these figures come from may be loaded: compare the ratios within one run.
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

DDQ = [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]
DDDQ = [7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0]
MOVES = {
    "reach": ([0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8], [1.5, 0.3, 0.5, -1.2, 0.6, 2.2, -0.3], 1.0),
    "short": ([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8], [0.2, -0.2, 0.1, -2.0, 0.1, 2.1, 0.9], 1.0),
    "wrist": ([0.0, -0.5, 0.0, -2.0, 0.0, 1.6, -2.0], [0.1, -0.4, 0.0, -1.9, 0.5, 2.5, 2.0], 0.1),
    "swing": ([-2.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0], [2.0, 0.5, 0.0, -2.5, 0.0, 3.0, 0.0], 0.1),
    "gentle": ([0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8], [1.5, 0.3, 0.5, -1.2, 0.6, 2.2, -0.3], 0.01),
}


def problem(name, N, margin=1.0):
    q0, q1, jerk_factor = MOVES[name]
    return problem_from_dict({
        "model": {"urdf": str(ROOT / "robots" / "panda.urdf"), "tip": "panda_hand_tcp",
                  "lock": {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}},
        "limits": {"ddq": {"max": DDQ}, "dddq": {"max": [jerk_factor * j for j in DDDQ]}},
        "task": {"start": {"q": q0}, "goal": {"q": q1}, "duration": 2.0},
        "retime": {"method": "ocp", "path": "waypoints", "gridpoints": N, "margin": margin,
                   "constraints": ["dq", "ddq", "dddq"]}})


def oracle(prob, model, sync="Phase"):
    """ruckig's duration rest to rest from start.q to goal.q under margin × the limits."""
    from ruckig import InputParameter, Result, Ruckig, Synchronization, Trajectory
    n = model.nq
    m = prob.retime.margin
    lim = model.limits
    inp = InputParameter(n)
    inp.current_position = list(map(float, prob.task.start.q))
    inp.target_position = list(map(float, prob.task.goal.q))
    inp.current_velocity = inp.target_velocity = [0.0] * n
    inp.current_acceleration = inp.target_acceleration = [0.0] * n
    inp.max_velocity = list(map(float, m * np.asarray(lim.dq_max)))
    inp.max_acceleration = list(map(float, m * np.asarray(lim.ddq_max)))
    inp.max_jerk = list(map(float, m * np.asarray(lim.dddq_max)))
    inp.synchronization = getattr(Synchronization, sync)
    tr = Trajectory(n)
    t0 = time.perf_counter()
    res = Ruckig(n).calculate(inp, tr)
    dt = time.perf_counter() - t0
    assert res in (Result.Working, Result.Finished), res
    # the line itself: one axis λ ∈ [0, 1], q = q0 + λ Δ, with the tightest scaled limits
    D = np.abs(np.asarray(inp.target_position) - np.asarray(inp.current_position))
    mv = D > 0
    one = InputParameter(1)
    one.current_position, one.target_position = [0.0], [1.0]
    one.current_velocity = one.target_velocity = [0.0]
    one.current_acceleration = one.target_acceleration = [0.0]
    one.max_velocity = [float(np.min(np.asarray(inp.max_velocity)[mv] / D[mv]))]
    one.max_acceleration = [float(np.min(np.asarray(inp.max_acceleration)[mv] / D[mv]))]
    one.max_jerk = [float(np.min(np.asarray(inp.max_jerk)[mv] / D[mv]))]
    tr1 = Trajectory(1)
    assert Ruckig(1).calculate(one, tr1) in (Result.Working, Result.Finished)
    return tr1.duration, dt, tr.duration, max(tr.independent_min_durations)


def model_path(prob, model):
    from workbench.retime.path import waypoint_path
    return waypoint_path(prob, model)


def run_case(name, N, reps, no_line=False):
    import workbench.retime.methods as methods
    prob = problem(name, N)
    model = prob.build_model()
    saved = getattr(methods, "_run_line", None)
    if no_line and saved is not None:
        methods._run_line = lambda p: (None, "turned off by the benchmark")
    try:
        r = retime(prob, model=model)
        tot, sol = [], []
        for _ in range(reps):
            r = retime(prob, model=model)
            tot.append(r.total_s)
            sol.append(r.solve_s)
    finally:
        if saved is not None:
            methods._run_line = saved
    T_star, dt, T_phase, T_ind = oracle(prob, model)
    L = model.limits
    # q̈ = p' s̈ + p'' ṡ² of the time law itself at t = 0 and T (the stored samples carry its
    # mean over one sample period, J h / 2 at a rest end)
    s, sd, sdd, _ = r.law.eval(np.array([0.0, r.duration]))
    _, dp, ddp = model_path(prob, model).derivs(s)
    ddq_end = float(np.max(np.abs(dp * sdd + ddp * sd**2) / L.ddq_max[:, None]))
    return {"case": name, "N": N, "ocp": no_line, "T": r.duration, "T_star": T_star,
            "ratio": r.duration / T_star, "T_phase": T_phase, "T_indep": T_ind,
            "stage_ms": 1e3 * statistics.median(tot), "solve_ms": 1e3 * statistics.median(sol),
            "ruckig_us": 1e6 * dt, "ddq_ends": ddq_end,
            "jerk_ratio": float(r.stats["max_ratio"].get("dddq", float("nan"))),
            "dense_excess": r.dense_excess, "method": r.stats.get("line", r.stats.get("time_law"))}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--grid", type=int, nargs="+", default=[100, 400])
    ap.add_argument("--cases", nargs="+", default=list(MOVES))
    ap.add_argument("--ocp", action="store_true", help="also without the straight-line shortcut")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    rows = []
    for N in args.grid:
        for name in args.cases:
            rows.append(run_case(name, N, args.reps))
            if args.ocp:
                rows.append(run_case(name, N, max(1, args.reps // 5), no_line=True))
    print(f"{'case':7s} {'N':>4s} {'law':>5s} {'T [s]':>9s} {'T*':>9s} {'T/T*':>8s} "
          f"{'T_phase':>8s} {'T_indep':>8s} {'stage ms':>9s} {'solve ms':>9s} {'ruckig us':>9s} "
          f"{'ddq ends':>8s} {'jerk':>6s}  dense_excess")
    for r in rows:
        print(f"{r['case']:7s} {r['N']:4d} {'ocp' if r['ocp'] else 'auto':>5s} {r['T']:9.5f} "
              f"{r['T_star']:9.5f} {r['ratio']:8.5f} {r['T_phase']:8.5f} {r['T_indep']:8.5f} {r['stage_ms']:9.2f} "
              f"{r['solve_ms']:9.2f} {r['ruckig_us']:9.1f} {r['ddq_ends']:8.4f} "
              f"{r['jerk_ratio']:6.3f}  {len(r['dense_excess'])}")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
