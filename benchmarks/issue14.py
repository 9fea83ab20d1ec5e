"""Issue 14's targets in one run: each comparison of the issue, its two sides measured
in this run (interleaved where the issue says so), and one line per target with the figure,
the bar and whether it is met. About a minute on 2 cores (47 s on 2026-12-23).

    python benchmarks/issue14.py              # every target, 3 rounds where interleaved
    python benchmarks/issue14.py --quick      # one round each

The comparisons are the benchmarks' own functions (plan_bench, fatrop_bench,
track_bench); see those for what each measures. Nothing here is a threshold test: it
prints what it measured, and exits 0.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import fatrop_bench                                       # noqa: E402
import plan_bench                                         # noqa: E402
import track_bench                                        # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one round per comparison")
    a = ap.parse_args(argv)
    rounds = 1 if a.quick else 3
    rows = []                                   # (what, figure, bar, met)
    t_all = time.perf_counter()

    # the whole plan() call, build excluded, ÷ the plain script's solve; the verification's
    # share; the default form's iterations beside the explicit form's
    whole = {}
    for dyn in ("implicit", "explicit"):
        w, ps, ratio, share, p, own = plan_bench.whole_call(rounds=rounds, dynamics=dyn)
        whole[dyn] = (w, ps, ratio, share, p)
        rows.append((f"whole plan() ÷ plain solve, two-link HS N=100, {dyn}"
                     + (" (the default)" if dyn == "implicit" else ""),
                     f"{ratio:.2f}x ({w:.4f} s / {ps:.4f} s)", "<= 0.8x", ratio <= 0.8))
        rows.append((f"  verification after the solve, {dyn}", f"{100 * share:.1f} % of the solve",
                     "<= 10 %", share <= 0.10))
        rows.append((f"  of which the solver's own time (no function evaluations), {dyn}",
                     f"{own:.4f} s = {own / ps:.2f}x the plain solve", "(a floor)", None))
    it_i, it_e = whole["implicit"][4].iterations, whole["explicit"][4].iterations
    rows.append(("default form's iterations (swing guess) vs explicit's", f"{it_i} vs {it_e}",
                 "<=", it_i <= it_e))

    # the tracking plant: Panda computed torque 5 s at 1 kHz ÷ a plain pinocchio loop
    tr = track_bench.bench_panda_5s(rounds=rounds)[0]
    rows.append(("Panda 5 s computed torque ÷ plain pinocchio loop",
                 f"{tr['ratio']:.2f}x ({tr['workbench_loop_s']:.3f} s / "
                 f"{tr['plain_pinocchio_loop_s']:.3f} s)", "<= 0.5x", tr["ratio"] <= 0.5))

    # the explicit form's build at N = 200 (beside CasADi's own derivatives)
    (_, r), = plan_bench.build_compare(Ns=(200,), reps=3)
    b_own, b_cas = r["assembled"][0], r["casadi"][0]
    rows.append(("explicit build, two-link HS N=200", f"{b_own:.3f} s (CasADi's own: "
                 f"{b_cas:.3f} s)", "<= 0.2 s", b_own <= 0.2))

    # Fatrop ÷ Ipopt on the two-link, N = 100
    for r in fatrop_bench.run(rounds=rounds):
        rows.append((f"Fatrop ÷ Ipopt, {r['case']} ({r['nx']}/{r['nu']})",
                     f"{r['ratio']:.2f}x ({r['fatrop_s']:.4f} s / {r['ipopt_s']:.4f} s; "
                     f"it {r['it_f']}/{r['it_i']})", "<= 0.8x",
                     r["ratio"] <= 0.8 and r["ok"] and r["rel"] <= 1e-6))

    # the Panda HS N = 100 solve (median of 5 after a warm-up)
    _, s, p = plan_bench.run_case(plan_bench.panda(100))
    rows.append(("Panda HS N=100 solve", f"{s:.3f} s ({p.iterations} it, objective "
                 f"{p.objective:.2f})", "<= 0.3 s", s <= 0.3))
    own = plan_bench.solver_own_s(p)
    rows.append(("  of which the solver's own time (no function evaluations)",
                 f"{own:.3f} s ({1e3 * own / max(p.iterations, 1):.1f} ms an iteration)",
                 "(a floor)", None))

    w = max(len(r[0]) for r in rows)
    print(f"issue 14 targets, {rounds} round(s), {time.perf_counter() - t_all:.0f} s in all")
    for what, fig, bar, met in rows:
        if met is None:                     # a measured floor, not a target
            print(f"{what:<{w}}  {fig:<44} {bar}")
        else:
            print(f"{what:<{w}}  {fig:<44} target {bar:<8} {'met' if met else 'NOT met'}")
    targets = [r for r in rows if r[3] is not None]
    print(f"{sum(r[3] for r in targets)} of {len(targets)} lines met")
    return 0


if __name__ == "__main__":
    sys.exit(main())
