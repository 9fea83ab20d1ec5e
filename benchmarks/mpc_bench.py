"""MPC tracking (issue 28): the solve time per MPC tick against its period, and the trackers
side by side under model error.

    .venv/bin/python benchmarks/mpc_bench.py [--quick] [--json out.json]

* two-link (problems/two_link_swingup.yaml, planned and retimed): ``track.controller: mpc``
  at ``track.mpc.rate`` 1 kHz (the plant at 1 kHz), horizon 0.2 s in 20 intervals, OSQP and
  qrqp. Target: p99 of the per-tick solve ≤ 1 ms (the period).
* Panda (robots/panda.urdf, 7 joints, fingers locked, tool panda_hand_tcp) along a quintic
  joint-space move of 2 s with its inverse-dynamics torques: MPC at 100 Hz, horizon 0.5 s.
  Target: p99 ≤ 10 ms.
* pd, computed_torque, qp, tvlqr and mpc (defaults) on the same two-link reference with
  ``track.model_error.mass_scale`` 1.2 and 0.8 (and the Panda's, without --quick), and with
  a push on the tool (``track.disturbance``: 30 N down for 0.1 s from t = 0.5 s): the max
  tracking error |q − q_ref| (rad), the final error at the end of track.settle, the max
  |τ_cmd| / τ_max and the ticks the command saturated.
* (c) a reference that saturates τ: the two-link's plan retimed to the fastest motion under
  a τ limit ``scale`` x the file's (1.3 and 1.6; margin 1, so it rides that limit and the
  speed limit), tracked under the file's own τ limit with no model error: the same figures
  and max |q̇| / q̇_max.

A closing table says, case by case, whether each controller kept τ (commanded) and q̇
inside their limits and where MPC's tracking error ranks among the five.

The solve time is the controller's ``step`` on an MPC tick (filling the QP, the solve, the
shift), measured in the tracking loop (wall clock, and the thread's CPU time beside it:
the solve without the waits of a loaded machine); ``rtf_p99`` = p99 / period. ``--quick`` (< 60 s on
an idle machine): the two-link only, OSQP, mass_scale 1.2. The machine's load average is
printed beside the figures (timings on a loaded machine are longer; compare ratios).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import workbench as wb  # noqa: E402
from workbench.plan import plan  # noqa: E402
from workbench.track import track  # noqa: E402

CONTROLLERS = ("pd", "computed_torque", "qp", "tvlqr", "mpc")


def two_link_reference(retime: bool = True, overrides=None):
    """The two-link's plan (retimed unless ``retime`` is False), the file with ``overrides``."""
    prob = wb.load_problem(ROOT / "problems" / "two_link_swingup.yaml", overrides=overrides)
    model = prob.build_model()
    p = plan(prob, model=model)
    ref = p.trajectory
    if retime:
        from workbench.retime import retime as do_retime
        ref = do_retime(prob, model=model, path=p.trajectory).trajectory
    return ref


def figures(prob, ref, model=None) -> dict:
    model = model if model is not None else prob.build_model()
    t0 = time.perf_counter()
    tr = track(prob, ref, model=model)
    wall = time.perf_counter() - t0
    T = tr.trajectory
    lim = prob.bounds if model.limits is None else model.limits
    tmax = np.asarray(lim.tau_max, float)
    err = np.abs(T.q - T.extra["q_ref"])
    st = tr.stats
    vmax = np.asarray(lim.dq_max, float)
    out = {"max_error": float(np.nanmax(err)) if np.all(np.isfinite(err)) else float("inf"),
           "final_error": float(st["final_error"]),
           "tau_ratio": float(np.nanmax(np.abs(T.extra["tau_cmd"]) / tmax[:, None])),
           "dq_ratio": float(np.nanmax(np.abs(T.dq) / vmax[:, None])) if np.all(np.isfinite(T.dq))
           else float("inf"),
           "saturated_ticks": int(st["saturated_ticks"]), "wall_s": round(wall, 3)}
    for k in ("mpc_solve_us_median", "mpc_solve_us_p99", "mpc_solve_us_max", "mpc_period_us",
              "mpc_rtf_p99", "mpc_solve_cpu_us_median", "mpc_solve_cpu_us_p99",
              "mpc_late_ticks", "mpc_ticks", "mpc_qp_iter_median", "mpc_not_solved_ticks",
              "mpc_intervals", "mpc_step_s", "mpc_linearise_s"):
        if k in st:
            out[k] = st[k]
    return out


def saturating_reference(scale: float):
    """The two-link's plan retimed (margin 1) under a τ limit ``scale`` x the file's 40 N·m:
    a reference whose torque is up to ``scale`` x what the tracked plant's motors give."""
    return two_link_reference(overrides={"limits.tau.max": 40.0 * scale, "retime.margin": 1.0})


def broken(f: dict, tol: float = 1e-6) -> list[str]:
    """The limits a run broke (commanded τ, measured q̇) by more than ``tol`` (relative), each
    with its excess in percent."""
    return [f"{name} +{(f[k] - 1) * 100:.2g} %" for name, k in (("τ", "tau_ratio"),
                                                               ("q̇", "dq_ratio"))
            if k in f and f[k] > 1 + tol]


def holds(f: dict) -> str:
    b = broken(f)
    return "keeps τ, q̇" if not b else "breaks " + ", ".join(b)


def verdicts(cmp: dict) -> list[str]:
    """One line per case (the keys' prefix before the controller): each controller's limits
    kept or broken, and MPC's error rank among them (1 = smallest max |q − q_ref|), and the
    smallest error of those that kept τ."""
    cases = {}
    for key, f in cmp.items():
        for c in CONTROLLERS:
            tag = f"_{c}_"
            if tag in key:
                pre, post = key.split(tag, 1)
                cases.setdefault(f"{pre} {post}", {})[c] = f
                break
    lines = []
    for case, runs in cases.items():
        if "mpc" not in runs:
            continue
        order = sorted(runs, key=lambda c: runs[c]["max_error"])
        rank = order.index("mpc") + 1
        keep = [c for c in order if not any(x.startswith("τ") for x in broken(runs[c]))]
        best_keep = keep[0] if keep else "none"
        parts = [f"{c}: {holds(runs[c])}, err {runs[c]['max_error']:.3g}" for c in CONTROLLERS
                 if c in runs]
        lines.append(f"{case}: mpc error rank {rank}/{len(runs)} (smallest: {order[0]}; "
                     f"smallest keeping τ: {best_keep})\n      " + "; ".join(parts))
    return lines


def two_link(ref, controller, rate=None, solver="osqp", mass_scale=1.1, push=None):
    ov = {"track.controller": controller, "track.model_error.mass_scale": mass_scale}
    if push is not None:
        ov["track.disturbance"] = push
    if controller == "mpc":
        ov["track.mpc.solver"] = solver
        if rate is not None:
            ov["track.mpc.rate"] = rate
    prob = wb.load_problem(ROOT / "problems" / "two_link_swingup.yaml", overrides=ov)
    return figures(prob, ref)


_PANDA_REF = {}


def panda(controller, mass_scale=1.05, solver="osqp", rate=100.0, horizon=0.5, duration=2.0):
    """The Panda along track_bench's quintic move, the plant's masses scaled."""
    from track_bench import panda_problem, quintic_reference
    from workbench.problem import problem_from_dict
    if duration not in _PANDA_REF:
        _PANDA_REF[duration] = quintic_reference(panda_problem("pd", duration))
    raw = {"model": {"urdf": str(ROOT / "robots" / "panda.urdf"), "tip": "panda_hand_tcp",
                     "lock": {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}},
           "task": {"start": {"q": [0.0, -0.6, 0.0, -2.2, 0.0, 1.6, 0.8]},
                    "goal": {"q": [0.8, -0.2, 0.4, -1.6, 0.3, 1.9, 0.2]},
                    "duration": float(duration)},
           "track": {"controller": controller, "trajectory": "plan", "rate": 1000,
                     "gains": {"kp": 400.0, "kd": 40.0},
                     "model_error": {"mass_scale": float(mass_scale)},
                     "mpc": {"rate": float(rate), "horizon": float(horizon), "solver": solver}}}
    prob = problem_from_dict(raw, path=ROOT / "benchmarks" / "panda.yaml")
    return figures(prob, _PANDA_REF[duration])


def load() -> str:
    try:
        return "load average %.1f %.1f %.1f on %d cores" % (*os.getloadavg(), os.cpu_count())
    except OSError:
        return "load average unknown"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    out = {"load_before": load()}
    print(out["load_before"])
    ref = two_link_reference(retime=True)

    def line(name, f):
        keys = ("max_error", "final_error", "tau_ratio", "dq_ratio", "saturated_ticks",
                "mpc_solve_us_median",
                "mpc_solve_us_p99", "mpc_solve_us_max", "mpc_period_us", "mpc_rtf_p99",
                "mpc_solve_cpu_us_median", "mpc_solve_cpu_us_p99", "mpc_late_ticks",
                "mpc_qp_iter_median", "mpc_not_solved_ticks")
        print(f"{name:44s} " + "  ".join(
            f"{k.replace('mpc_', '')}={f[k]:.4g}" if isinstance(f[k], float) else f"{k}={f[k]}"
            for k in keys if k in f), flush=True)

    # 1. the real-time factor
    rt = {}
    for solver in (("osqp",) if a.quick else ("osqp", "qrqp")):
        f = two_link(ref, "mpc", rate=1000.0, solver=solver)
        rt[f"two_link_1kHz_{solver}"] = f
        line(f"two-link mpc 1 kHz {solver} (target p99 <= 1 ms)", f)
    if not a.quick:
        for solver in ("osqp", "qrqp"):
            f = panda("mpc", solver=solver)
            rt[f"panda_100Hz_{solver}"] = f
            line(f"Panda mpc 100 Hz h=0.5 s {solver} (target p99 <= 10 ms)", f)
    out["real_time"] = rt
    # 2. the trackers under model error
    cmp = {}
    for ms in ((1.2,) if a.quick else (1.2, 0.8)):
        for c in CONTROLLERS:
            f = two_link(ref, c, mass_scale=ms)
            cmp[f"two_link_{c}_{ms}"] = f
            line(f"two-link {c} mass_scale {ms}", f)
    # 3. a push on the tool (30 N down for 0.1 s, from t = 0.5 s; the file's model error)
    push = {"start": 0.5, "duration": 0.1, "force": [0.0, -30.0]}
    for c in CONTROLLERS:
        f = two_link(ref, c, push=push)
        cmp[f"two_link_{c}_push"] = f
        line(f"two-link {c} push 30 N x 0.1 s", f)
    if not a.quick:
        for ms in (1.2, 0.8):
            for c in CONTROLLERS:
                f = panda(c, mass_scale=ms)
                cmp[f"panda_{c}_{ms}"] = f
                line(f"Panda {c} mass_scale {ms}", f)
    # (c) a reference that saturates τ: retimed under scale x the τ limit, tracked under it
    for scale in ((1.3,) if a.quick else (1.3, 1.6)):
        sref = saturating_reference(scale)
        for c in CONTROLLERS:
            f = two_link(sref, c, mass_scale=1.0)
            cmp[f"two_link_{c}_tau_x{scale}"] = f
            line(f"two-link {c} reference at {scale} x tau_max", f)
    out["model_error"] = cmp
    out["verdicts"] = verdicts(cmp)
    print("\nlimits kept (commanded τ, measured q̇) and MPC's error rank, case by case:")
    for v in out["verdicts"]:
        print("  " + v)
    out["load_after"] = load()
    print(out["load_after"])
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1))
    return 0



if __name__ == "__main__":
    raise SystemExit(main())
