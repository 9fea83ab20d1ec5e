"""Tracking speed: the controller's per-tick cost and the simulation's wall time.

    .venv/bin/python benchmarks/track_bench.py [--json out.json]

* Panda (7 joints, fingers locked, tool panda_hand_tcp), 2 s at 1 kHz along a quintic
  joint-space move with its inverse-dynamics torques: QP tracker (OSQP) and computed
  torque, the controller's Functions as generated C (``compile``) and in the SX VM.
  Per tick = the controller's ``step`` (model terms + OSQP update and solve), timed alone.
  Targets: median ≤ 60 µs (QP), ≤ 15 µs (computed torque).
* two_link_swingup planned over 5 s, simulated at 1 kHz with computed torque (the file's
  model error): the whole ``track()`` call and its tick loop. Target ≤ 1 s.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import workbench as wb
from workbench.problem import problem_from_dict
from workbench.track import track
from workbench.trajectory import Trajectory

ROOT = Path(__file__).resolve().parents[1]


def panda_problem(controller: str):
    raw = {"model": {"urdf": str(ROOT / "robots" / "panda.urdf"), "tip": "panda_hand_tcp",
                     "lock": {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}},
           "task": {"start": {"q": [0.0, -0.6, 0.0, -2.2, 0.0, 1.6, 0.8]},
                    "goal": {"q": [0.8, -0.2, 0.4, -1.6, 0.3, 1.9, 0.2]}, "duration": 2.0},
           "track": {"controller": controller, "trajectory": "plan", "rate": 1000,
                     "gains": {"kp": 400.0, "kd": 40.0},
                     "model_error": {"mass_scale": 1.05}}}
    return problem_from_dict(raw, path=ROOT / "benchmarks" / "panda.yaml")


def quintic_reference(prob, K=201) -> Trajectory:
    model = prob.build_model()
    q0 = np.asarray(prob.task.start.q, float)
    q1 = np.asarray(prob.task.goal.q, float)
    T = prob.task.T_guess
    t = np.linspace(0.0, T, K)
    s = t / T
    p = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
    dp = (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / T
    ddp = (60 * s - 180 * s ** 2 + 120 * s ** 3) / T ** 2
    dq_ = q1 - q0
    q = q0[:, None] + dq_[:, None] * p
    dq = dq_[:, None] * dp
    ddq = dq_[:, None] * ddp
    tau = np.asarray(model.inverse_dynamics.map(K)(q, dq, ddq))
    return Trajectory(t, q, dq, ddq, tau, meta={"source": "quintic"})


def bench_panda(controller: str, compile: bool) -> dict:
    prob = panda_problem(controller)
    ref = quintic_reference(prob)
    track(prob, ref, controller=controller, compile=compile)      # warm: build + codegen
    tr = track(prob, ref, controller=controller, compile=compile)
    T = tr.trajectory
    st = tr.stats
    return {"robot": "panda (7 joints)", "controller": controller, "compiled": compile,
            "tick_us_median": st["tick_us_median"], "tick_us_p99": st["tick_us_p99"],
            "loop_us_per_tick": st["loop_us_per_tick"], "ticks": st["ticks"],
            "max_tracking_error": float(np.max(np.abs(T.q - T.extra["q_ref"]))),
            "osqp_not_solved_ticks": st.get("osqp_not_solved_ticks"),
            "osqp_iter_median": st.get("osqp_iter_median")}


def bench_swingup_5s() -> dict:
    from workbench.plan import plan
    prob = wb.load_problem(ROOT / "problems" / "two_link_swingup.yaml",
                           overrides={"task.duration": 5.0})
    ref = plan(prob).trajectory
    track(prob, ref, controller="computed_torque")                # warm
    t0 = time.perf_counter()
    tr = track(prob, ref, controller="computed_torque")
    total = time.perf_counter() - t0
    st = tr.stats
    return {"problem": "two_link_swingup, 5 s at 1 kHz", "controller": "computed_torque",
            "track_call_s": total, "loop_s": st["wall_s"], "ticks": st["ticks"],
            "tick_us_median": st["tick_us_median"], "tick_us_p99": st["tick_us_p99"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the results here")
    args = ap.parse_args(argv)
    rows = []
    for controller in ("qp", "computed_torque"):
        for comp in (True, False):
            rows.append(bench_panda(controller, comp))
    rows.append(bench_swingup_5s())
    for r in rows:
        print(json.dumps(r))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
