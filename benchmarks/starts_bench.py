"""Multi-start benchmark (issue 13): the default (plan.starts: auto) against 8 and 16 starts,
and 16 starts on one process against two worker processes (the 2-core speed-up).

    python benchmarks/starts_bench.py [--quick]

For each problem: objective, the winning start and its iterations, the distinct optima,
and the wall time of the whole plan() call; beside it, the plain CasADi Opti script from
its own linear guess (q linear, q̇ = 0, τ = 0) on the two-link swing-up it implements.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from workbench import load_problem  # noqa: E402
from workbench.plan import plan  # noqa: E402
from workbench.problem import problem_from_dict  # noqa: E402

SWING20 = dict(model={"builtin": "two_link_planar"}, limits={"tau": {"max": 20.0}},
               task={"start": {"q": [-1.5708, 0.0], "dq": [0, 0]},
                     "goal": {"q": [1.5708, 0.0], "dq": [0, 0]},
                     "duration": 2.0, "objective": {"effort": 1.0}})
PANDA = {"model": {"urdf": "robots/panda.urdf", "tip": "panda_hand",
                   "lock": {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}},
         "task": {"start": {"q": [0.0, -0.6, 0.0, -2.2, 0.0, 1.6, 0.8], "dq": 0.0},
                  "goal": {"q": [1.2, 0.2, -0.5, -1.4, 0.6, 2.0, 0.0], "dq": 0.0},
                  "duration": 2.0, "objective": {"effort": 1.0}}}


def cases(quick: bool):
    yield "two-link |τ|≤20 HS N=100", lambda **kw: problem_from_dict(
        {**SWING20, "plan": {"intervals": 100, **kw}})
    yield "two-link |τ|≤20 explicit N=100", lambda **kw: problem_from_dict(
        {**SWING20, "plan": {"intervals": 100, "dynamics": "explicit", **kw}})
    for name in ("two_link_swingup", "cart_pole_swingup", "two_link_press", "arm3_min_time",
                 "mass_spring_damper"):
        f = ROOT / "problems" / f"{name}.yaml"
        yield name, (lambda f=f, **kw: load_problem(
            f, overrides={"report": None, **{f"plan.{k}": v for k, v in kw.items()}}))
    if not quick:
        yield "panda HS N=100", lambda **kw: problem_from_dict(
            {**PANDA, "plan": {"intervals": 100, **kw}}, path=ROOT / "bench.yaml")


def one(make, **kw):
    t0 = time.perf_counter()
    p = plan(make(**kw))
    wall = time.perf_counter() - t0
    opt = ", ".join(f"{o['objective']:.5g}×{o['count']}" for o in p.optima)
    return p, wall, opt


def plain_linear(N=100):
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "plain_casadi_hs.py"),
                          str(N), "linear"], capture_output=True, text=True, check=True)
    s, obj, it = out.stdout.split()
    return float(s), float(obj), int(it)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="leave out the Panda")
    args = ap.parse_args()
    s, obj, it = plain_linear(100)
    print(f"plain CasADi Opti HS N=100 from its linear guess: objective {obj:.6g}, {it} "
          f"iterations, solve {s:.4f} s")
    print(f"{'problem':34s} {'starts':>8s} {'objective':>11s} {'winner':>10s} {'it':>4s} "
          f"{'wall s':>7s}  distinct optima")
    for name, make in cases(args.quick):
        for label, kw in (("auto", {}), ("8", {"starts": 8, "workers": 1}),
                          ("16", {"starts": 16, "workers": 1}),
                          ("16 ×2p", {"starts": 16, "workers": 2})):
            p, wall, opt = one(make, **kw)
            print(f"{name:34s} {label:>8s} {p.objective:11.6g} {p.best_start:>10s} "
                  f"{p.iterations:4d} {wall:7.2f}  {opt}", flush=True)


if __name__ == "__main__":
    main()
