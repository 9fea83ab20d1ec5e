"""The exact clearance check's cost (workbench/collision/exact.py) on the shipped collision
scenes' arms with their collision meshes: ``ExactScene.clearance`` over a smooth motion of
``--samples`` samples (a cubic through the scene's start, a lifted midpoint and its goal),
beside coal on every sample and every pair (what the check did before it bounded and
skipped samples), on ``--brute`` samples of the same motion.

    python benchmarks/verify_bench.py [--samples 20000] [--brute 2000] [--scene panda_shelf]

Prints per scene: the check's time and coal queries, the brute-force time and queries
(scaled to the full sample count), their ratio, and whether the two agree on the closest
pair's distance (the check never reports more clearance than coal measures).
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from workbench.collision.exact import ExactScene
from workbench.collision.verify import exact_scene
from workbench.problem import load_problem

ROOT = Path(__file__).resolve().parents[1]
SCENES = ("panda_shelf", "ur5_table_edge")


def motion(problem, model, n: int, T: float = 3.0):
    """(t (n,), Q (nq, n)): a clamped cubic through start, a lifted midpoint and goal."""
    qs = np.asarray(problem.task.start.q, float)
    qg = np.asarray(problem.task.goal.q, float)
    mid = 0.5 * (qs + qg)
    mid[1] -= 0.4
    mid[3 if model.nq > 6 else 2] += 0.3
    t = np.linspace(0.0, T, n)
    return t, CubicSpline([0, T / 2, T], np.vstack([qs, mid, qg]), bc_type="clamped")(t).T


def run(name: str, samples: int, brute: int) -> dict:
    p = load_problem(ROOT / "problems" / "collision" / f"{name}.yaml")
    m = p.build_model()
    col = p.collision()
    sc = exact_scene(col, m)
    meshes = sum(pc.kind == "mesh" for _, pc in sc.pieces)
    t, Q = motion(p, m, samples)
    t0 = time.perf_counter()
    c = sc.clearance(t, Q, col.margin)
    t_check = time.perf_counter() - t0
    # coal on every sample and pair of a coarser copy of the motion, scaled to `samples`
    tb, Qb = motion(p, m, brute)
    fresh = ExactScene(col.links, col.obstacles, m)
    t0 = time.perf_counter()
    cb = fresh.clearance(tb, Qb, col.margin, rel_tol=0.0)
    series = cb.series(n=len(cb.pairs), points=0)
    t_brute = (time.perf_counter() - t0) * samples / brute
    q_brute = len(sc.shape_pairs) * samples
    mb = min(float(np.nanmin(d)) for _, d in series.values())
    mc = c.minimum.d_min
    return {"scene": name, "pieces": len(sc.pieces), "meshes": meshes, "pairs": len(c.pairs),
            "samples": samples, "check_s": t_check, "queries": c.queries,
            "brute_s": t_brute, "brute_queries": q_brute, "ratio": t_check / t_brute,
            "min_check": mc, "min_brute": mb, "conservative": mc <= mb + 2e-6}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=20_000)
    ap.add_argument("--brute", type=int, default=2_000)
    ap.add_argument("--scene", action="append", choices=SCENES)
    a = ap.parse_args()
    print("scene            pieces meshes pairs samples  check s  queries   every-sample s  "
          "queries     ratio   min check / every sample [m]")
    for name in a.scene or SCENES:
        r = run(name, a.samples, a.brute)
        print(f"{r['scene']:<16} {r['pieces']:>6} {r['meshes']:>6} {r['pairs']:>5} "
              f"{r['samples']:>7} {r['check_s']:>8.2f} {r['queries']:>8}   "
              f"{r['brute_s']:>14.1f}  {r['brute_queries']:>9}  {r['ratio']:>7.3f}   "
              f"{r['min_check']:.6f} / {r['min_brute']:.6f}"
              + ("" if r["conservative"] else "  MORE THAN COAL"))


if __name__ == "__main__":
    main()
