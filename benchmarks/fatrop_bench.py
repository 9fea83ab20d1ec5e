"""Fatrop beside Ipopt on the two-link arm (issue 14, "Fatrop's structure"): the same
problem, built once per solver, solved from the swing-back guess.

    python benchmarks/fatrop_bench.py                 # N = 100, the four cases
    python benchmarks/fatrop_bench.py --N 50 --rounds 1

Cases: Hermite-Simpson and multiple shooting (RK4, 2 substeps), implicit and explicit
dynamics (``plan_bench.two_link``). For each case both solvers are built once and warmed
up; then ``--rounds`` interleaved rounds, each the median ``solve_s`` of ``--reps``
solves per solver, the ratio Fatrop / Ipopt per round, and the median of the ratios.
Also: iterations, objectives (they must agree to 1e-6, relative; a mismatch is printed
loudly) and the stage structure Fatrop was given (``stats['stage_structure']``).
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from plan_bench import swing_guess, two_link          # noqa: E402

from workbench.plan import OCP, Built, make_transcription   # noqa: E402
from workbench.problem import problem_from_dict     # noqa: E402

CASES = [("hermite_simpson", "implicit"), ("hermite_simpson", "explicit"),
         ("multiple_shooting", "implicit"), ("multiple_shooting", "explicit")]


def build(N, method, dynamics, solver):
    raw = two_link(N, method=method, dynamics=dynamics).raw
    raw = {**raw, "plan": {**raw["plan"], "solver": solver}}
    pr = problem_from_dict(raw)
    ocp = OCP(pr, pr.build_model())
    t0 = time.perf_counter()
    b = Built(ocp, make_transcription(pr.plan), ocp.initial_mesh(pr.plan.intervals), pr.plan)
    return b, time.perf_counter() - t0


def median_solve(b, guess, reps):
    times, p = [], None
    for _ in range(reps):
        p = b.solve(guess)
        times.append(p.solve_s)
    return statistics.median(times), p


def run(N=100, rounds=3, reps=5, cases=CASES):
    guess = swing_guess()
    rows = []
    for method, dyn in cases:
        ip, ip_build = build(N, method, dyn, "ipopt")
        fa, fa_build = build(N, method, dyn, "fatrop")
        ip.solve(guess)
        fa.solve(guess)                          # warm-ups
        ratios, ti, tf = [], [], []
        for _ in range(rounds):
            a, pi = median_solve(ip, guess, reps)
            b, pf = median_solve(fa, guess, reps)
            ti.append(a)
            tf.append(b)
            ratios.append(b / a)
        ss = pf.stats.get("stage_structure", {})
        rel = abs(pf.objective - pi.objective) / max(1.0, abs(pi.objective))
        rows.append(dict(case=f"{method} {dyn}", ipopt_s=statistics.median(ti),
                         fatrop_s=statistics.median(tf), ratio=statistics.median(ratios),
                         ratios=ratios, it_i=pi.iterations, it_f=pf.iterations,
                         J_i=pi.objective, J_f=pf.objective, rel=rel,
                         ok=pi.success and pf.success, nx=ss.get("nx"), nu=ss.get("nu"),
                         build_i=ip_build, build_f=fa_build))
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, default=100)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--reps", type=int, default=5)
    a = ap.parse_args(argv)
    rows = run(a.N, a.rounds, a.reps)
    print(f"two-link arm, N = {a.N}, median of {a.reps} solves, {a.rounds} interleaved rounds")
    print(f"{'case':28s} {'nx/nu':>6s} {'ipopt s':>8s} {'fatrop s':>9s} {'ratio':>6s} "
          f"{'(rounds)':>18s} {'it ip/fa':>9s} {'build ip/fa s':>13s} {'objective':>12s}")
    bad = []
    for r in rows:
        rs = " ".join(f"{x:.2f}" for x in r["ratios"])
        print(f"{r['case']:28s} {r['nx']}/{r['nu']:<3} {r['ipopt_s']:8.4f} {r['fatrop_s']:9.4f} "
              f"{r['ratio']:6.2f} {rs:>18s} {r['it_i']:>4d}/{r['it_f']:<4d} "
              f"{r['build_i']:6.2f}/{r['build_f']:<6.2f} {r['J_i']:12.6f}")
        if not r["ok"] or r["rel"] > 1e-6:
            bad.append(r)
    for r in bad:
        print(f"!!! {r['case']}: OBJECTIVES DIFFER or a solve failed: ipopt {r['J_i']!r}, "
              f"fatrop {r['J_f']!r} (relative {r['rel']:.2e}, success {r['ok']})")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
