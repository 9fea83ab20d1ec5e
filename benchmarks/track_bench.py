"""Tracking speed: the controller's per-tick cost and the simulation's wall time.

    .venv/bin/python benchmarks/track_bench.py [--json out.json]

* Panda (7 joints, fingers locked, tool panda_hand_tcp), 2 s at 1 kHz along a quintic
  joint-space move with its inverse-dynamics torques: QP tracker (OSQP) and computed
  torque, the controller's Functions as generated C (``compile``) and in the SX VM.
  Per tick = the controller's ``step`` (model terms + OSQP update and solve), timed alone.
  Targets: median ≤ 60 µs (QP), ≤ 15 µs (computed torque).
* two_link_swingup planned over 5 s, simulated at 1 kHz with computed torque (the file's
  model error): the whole ``track()`` call and its tick loop. Target ≤ 1 s.
* Panda computed torque, 5 s at 1 kHz, the plant compiled (generated C around RK4, cached
  by the code's hash), beside a plain pinocchio loop (pin.aba + RK4, 4 substeps, the same
  gains and reference), interleaved: the tick loops' ratio. Target ≤ 0.5×.
  ``--panda5`` runs only that.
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


def panda_problem(controller: str, duration: float = 2.0):
    raw = {"model": {"urdf": str(ROOT / "robots" / "panda.urdf"), "tip": "panda_hand_tcp",
                     "lock": {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}},
           "task": {"start": {"q": [0.0, -0.6, 0.0, -2.2, 0.0, 1.6, 0.8]},
                    "goal": {"q": [0.8, -0.2, 0.4, -1.6, 0.3, 1.9, 0.2]},
                    "duration": float(duration)},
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


def _quintic(q0, q1, T, t):
    s = np.clip(t / T, 0.0, 1.0)[:, None]
    d = (q1 - q0)[None, :]
    return (q0[None, :] + d * (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5),
            d * (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / T * (t[:, None] <= T),
            d * (60 * s - 180 * s ** 2 + 120 * s ** 3) / T ** 2 * (t[:, None] <= T))


def plain_pinocchio_loop(prob, K: int, substeps: int = 4) -> dict:
    """The baseline: the same computed-torque law (the state predicted to the middle of
    the hold, the reference there, kp, kd), the plant pin.aba (masses × mass_scale, the
    URDF's viscous damping) with RK4, ``substeps`` per tick, written directly in Python."""
    import pinocchio as pin
    full = pin.buildModelFromUrdf(str(ROOT / "robots" / "panda.urdf"))
    lock = [full.getJointId(n) for n in ("panda_finger_joint1", "panda_finger_joint2")]
    ctrl_m = pin.buildReducedModel(full, lock, pin.neutral(full))
    plant_m = pin.buildReducedModel(full, lock, pin.neutral(full))
    sc = float(prob.track.model_error.mass_scale)
    for i in range(1, plant_m.njoints):
        I = plant_m.inertias[i]
        plant_m.inertias[i] = pin.Inertia(I.mass * sc, I.lever, I.inertia * sc)
    cd, pd = ctrl_m.createData(), plant_m.createData()
    damp = np.asarray(plant_m.damping, float)
    kp = np.broadcast_to(np.asarray(prob.track.gains.kp, float), (ctrl_m.nv,)).copy()
    kd = np.broadcast_to(np.asarray(prob.track.gains.kd, float), (ctrl_m.nv,)).copy()
    q0 = np.asarray(prob.task.start.q, float)
    q1 = np.asarray(prob.task.goal.q, float)
    T, dt = prob.task.T_guess, 1.0 / float(prob.track.rate)
    qr, dqr, ddqr = _quintic(q0, q1, T, np.arange(K) * dt + 0.5 * dt)
    h = dt / substeps
    aba, rnea = pin.aba, pin.rnea

    def f(q, dq, tau):
        return aba(plant_m, pd, q, dq, tau - damp * dq)

    q, dq = q0.copy(), np.zeros_like(q0)
    Q = np.empty((K, q.size))
    t0 = time.perf_counter()
    for k in range(K):
        qm = q + 0.5 * dt * dq + dt ** 2 / 8 * ddqr[k]       # predicted to mid-hold
        dqm = dq + 0.5 * dt * ddqr[k]
        a = ddqr[k] + kd * (dqr[k] - dqm) + kp * (qr[k] - qm)
        tau = rnea(ctrl_m, cd, qm, dqm, a) + np.asarray(ctrl_m.damping) * dqm
        for _ in range(substeps):
            a1 = f(q, dq, tau)
            q2, dq2 = q + 0.5 * h * dq, dq + 0.5 * h * a1
            a2 = f(q2, dq2, tau)
            q3, dq3 = q + 0.5 * h * dq2, dq + 0.5 * h * a2
            a3 = f(q3, dq3, tau)
            q4, dq4 = q + h * dq3, dq + h * a3
            a4 = f(q4, dq4, tau)
            q = q + h / 6 * (dq + 2 * dq2 + 2 * dq3 + dq4)
            dq = dq + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        Q[k] = q
    wall = time.perf_counter() - t0
    return {"loop_s": wall, "ticks": K, "max_tracking_error": float(np.max(np.abs(Q - qr)))}


def bench_panda_5s(rounds: int = 3) -> list[dict]:
    """Panda computed torque, 5 s at 1 kHz (and the settle): the workbench simulation (its
    tick loop, ``stats['wall_s']``) beside the plain pinocchio loop, interleaved; the ratio
    per round, medians. The plant is compiled (generated C around RK4, cached); the
    controller in the VM (``compile`` default) and compiled."""
    import statistics
    prob = panda_problem("computed_torque", duration=5.0)
    ref = quintic_reference(prob, K=501)
    model = prob.build_model()
    out = []
    for comp in (None, True):
        tr = track(prob, ref, model=model, controller="computed_torque", compile=comp)  # warm
        K = tr.stats["ticks"]
        plain_pinocchio_loop(prob, 200)
        wb_s, pl_s, ratios = [], [], []
        for _ in range(rounds):
            pl = plain_pinocchio_loop(prob, K)
            tr = track(prob, ref, model=model, controller="computed_torque", compile=comp)
            wb_s.append(tr.stats["wall_s"])
            pl_s.append(pl["loop_s"])
            ratios.append(wb_s[-1] / pl_s[-1])
        T = tr.trajectory
        out.append({"problem": "panda computed torque, 5 s at 1 kHz (+ settle)",
                    "controller_compiled": bool(comp), "ticks": K,
                    "plant_compiled": tr.stats.get("plant_compiled"),
                    "plant_substeps": tr.stats.get("plant_substeps"),
                    "workbench_loop_s": statistics.median(wb_s),
                    "plain_pinocchio_loop_s": statistics.median(pl_s),
                    "ratio": statistics.median(ratios), "target_ratio": 0.5,
                    "tick_us_median": tr.stats["tick_us_median"],
                    "workbench_max_tracking_error": float(np.max(np.abs(T.q - T.extra["q_ref"]))),
                    "plain_max_tracking_error": pl["max_tracking_error"]})
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the results here")
    ap.add_argument("--panda5", action="store_true",
                    help="only the 5 s Panda computed-torque run vs the plain pinocchio loop")
    args = ap.parse_args(argv)
    rows = []
    if args.panda5:
        for r in bench_panda_5s():
            print(json.dumps(r))
            print(f"panda 5 s computed torque (controller compiled: "
                  f"{r['controller_compiled']}): workbench loop {r['workbench_loop_s']:.3f} s, "
                  f"plain pinocchio loop {r['plain_pinocchio_loop_s']:.3f} s, ratio "
                  f"{r['ratio']:.2f}x (target <= 0.5x)")
        return 0
    for controller in ("qp", "computed_torque"):
        for comp in (True, False):
            rows.append(bench_panda(controller, comp))
    rows.append(bench_swingup_5s())
    rows += bench_panda_5s()
    for r in rows:
        print(json.dumps(r))
    for r in rows[-2:]:
        print(f"panda 5 s computed torque (controller compiled: {r['controller_compiled']}): "
              f"workbench loop / plain pinocchio loop = {r['ratio']:.2f}x (target <= 0.5x)")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
