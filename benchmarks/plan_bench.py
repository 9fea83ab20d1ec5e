"""Planner benchmark: build seconds, solve seconds (median of 5 after a warm-up),
iterations and objective per case, with the plain CasADi Opti Hermite-Simpson script
(``benchmarks/plain_casadi_hs.py``, copied from the issue's baseline) run beside it.

    python benchmarks/plan_bench.py            # every case
    python benchmarks/plan_bench.py --quick    # N = 100, 200 only
    python benchmarks/plan_bench.py --whole    # only the whole plan() call vs plain (both forms)
    python benchmarks/plan_bench.py --build    # only the explicit build, assembled vs CasADi's

Cases: the two-link arm (both joints driven, m = l = 1), hanging at rest -> upright at rest,
T = 2 s, |tau| <= 20, minimum effort, Ipopt tol 1e-8, from the "swing-back" guess
q1 = -pi/2 + pi s - 1.5 sin(pi s), q2 = 3 sin(pi s), s = t/T (the baseline's guess), for
N = 50..800 and every transcription; a 7-joint Panda (URDF, fingers locked) rest to rest.
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from workbench.plan import OCP, Built, make_transcription
from workbench.problem import problem_from_dict
from workbench.trajectory import Trajectory

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def two_link(N, method="hermite_simpson", dynamics="implicit", **options):
    return problem_from_dict({
        "model": {"builtin": "two_link_planar"}, "limits": {"tau": {"max": 20.0}},
        "task": {"start": {"q": [-np.pi / 2, 0.0], "dq": [0.0, 0.0]},
                 "goal": {"q": [np.pi / 2, 0.0], "dq": [0.0, 0.0]}, "duration": 2.0,
                 "objective": {"effort": 1.0}},
        "plan": {"method": method, "intervals": N, "dynamics": dynamics, "substeps": 2,
                 "options": {"tol": 1e-8, **options}}})


def swing_guess(T=2.0, K=801):
    t = np.linspace(0.0, T, K)
    s, w = t / T, np.pi / T
    q = np.vstack([-np.pi / 2 + np.pi * s - 1.5 * np.sin(np.pi * s), 3 * np.sin(np.pi * s)])
    dq = np.vstack([(np.pi - 1.5 * np.pi * np.cos(np.pi * s)) / T, 3 * w * np.cos(np.pi * s)])
    ddq = np.vstack([1.5 * np.pi * w * np.sin(np.pi * s) / T, -3 * w**2 * np.sin(np.pi * s)])
    return Trajectory(t, q, dq, ddq=ddq, tau=np.zeros((2, K)))


def panda(N=100):
    return problem_from_dict({
        "model": {"urdf": "robots/panda.urdf", "tip": "panda_hand",
                  "lock": {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}},
        "task": {"start": {"q": [0.0, -0.6, 0.0, -2.2, 0.0, 1.6, 0.8], "dq": 0.0},
                 "goal": {"q": [1.2, 0.2, -0.5, -1.4, 0.6, 2.0, 0.0], "dq": 0.0},
                 "duration": 2.0, "objective": {"effort": 1.0}},
        "plan": {"method": "hermite_simpson", "intervals": N, "options": {"tol": 1e-8}}},
        path=ROOT / "bench.yaml")


def run_case(problem, guess=None, reps=5):
    model = problem.build_model()
    t0 = time.perf_counter()
    ocp = OCP(problem, model)
    built = Built(ocp, make_transcription(problem.plan), ocp.initial_mesh(problem.plan.intervals),
                  problem.plan)
    build_s = time.perf_counter() - t0
    p = built.solve(guess)                     # warm-up
    times = []
    for _ in range(reps):
        p = built.solve(guess)
        times.append(p.solve_s)
    return build_s, statistics.median(times), p


def plain(N):
    out = subprocess.run([sys.executable, str(HERE / "plain_casadi_hs.py"), str(N), "swing"],
                         capture_output=True, text=True, check=True).stdout.split()
    return float(out[0]), float(out[1]), int(out[2])


def solver_own_s(plan) -> float:
    """A solve's time less the NLP's function evaluations (CasADi's t_wall_nlp_* counters):
    the solver's own work, mostly the KKT factorizations. No change to the NLP's functions
    can take a solve below it."""
    ev = sum(v for k, v in plan.stats.items()
             if k.startswith("t_wall_nlp") and isinstance(v, (int, float)))
    return float(plan.solve_s) - ev


def whole_call(N=100, rounds=3, reps=5, dynamics="implicit"):
    """The whole ``plan()`` call (two-link HS, the swing-back guess given: one start) less
    its build (``build_s``: the transcription and the solver), ÷ the plain script's solve,
    each round beside a fresh run of the plain script; and the share of the solve that the
    verification after it takes (``PlanSolver._make_plan``: the constraint values, the
    interval errors, the bounds on the 10× grid; ``hold_bounds``: the limits between the
    knots). Medians over the rounds. Returns (wall, plain, ratio, share, plan, own): ``own``
    the median over every call of its solve less the NLP's function evaluations (CasADi's
    t_wall_nlp_* counters), the solver's own work."""
    from workbench.plan import dense_bounds
    from workbench.plan import solve as solve_mod
    pr, g = two_link(N, dynamics=dynamics), swing_guess()
    model = pr.build_model()
    spent = []
    make, hold = solve_mod.PlanSolver._make_plan, solve_mod.hold_bounds

    def timed(fn):
        def run(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                spent.append(time.perf_counter() - t0)
        return run

    ratios, shares, walls, plains, owns = [], [], [], [], []
    solve_mod.PlanSolver._make_plan = timed(make)
    solve_mod.hold_bounds = timed(hold)
    try:
        solve_mod.plan(pr, model=model, guess=g)                 # warm-up
        for _ in range(rounds):
            ps = plain(N)[0]
            rows = []
            for _ in range(reps):
                spent.clear()
                t0 = time.perf_counter()
                p = solve_mod.plan(pr, model=model, guess=g)
                wall = time.perf_counter() - t0
                rows.append((wall - p.build_s, sum(spent) / p.solve_s))
                owns.append(solver_own_s(p))
            w = statistics.median(r[0] for r in rows)
            ratios.append(w / ps)
            shares.append(statistics.median(r[1] for r in rows))
            walls.append(w)
            plains.append(ps)
    finally:
        solve_mod.PlanSolver._make_plan, solve_mod.hold_bounds = make, hold
    assert dense_bounds.hold_bounds is hold
    return (statistics.median(walls), statistics.median(plains), statistics.median(ratios),
            statistics.median(shares), p, statistics.median(owns))


def build_compare(Ns=(100, 200, 400), reps=5, method="hermite_simpson"):
    """The explicit form's build and solve with its assembled derivatives
    (``workbench.plan.derivatives``: per-point blocks for collocation, per-interval blocks
    for multiple shooting) beside CasADi's own derivatives of the expanded NLP, in this
    process, interleaved: median build of 3, median solve of ``reps`` (wall seconds) after
    a warm-up."""
    import contextlib

    from workbench.plan import derivatives
    g = swing_guess()
    out = []
    for N in Ns:
        pr = two_link(N, method=method, dynamics="explicit")
        model = pr.build_model()
        row = {}
        for mode in ("assembled", "casadi"):
            with derivatives.casadis_own() if mode == "casadi" else contextlib.nullcontext():
                bs = []
                for _ in range(3):
                    t0 = time.perf_counter()
                    ocp = OCP(pr, model)
                    b = Built(ocp, make_transcription(pr.plan), ocp.initial_mesh(N), pr.plan)
                    bs.append(time.perf_counter() - t0)
            b.solve(g)
            row[mode] = (statistics.median(bs), b)
        solves, last = {m: [] for m in row}, {}
        for _ in range(reps):
            for mode, (_, b) in row.items():
                last[mode] = p = b.solve(g)
                solves[mode].append(p.solve_s)
        out.append((N, {m: (row[m][0], statistics.median(solves[m]), last[m].iterations,
                            last[m].objective) for m in row}))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--whole", action="store_true",
                    help="only the whole plan() call ÷ the plain solve, and the verification")
    ap.add_argument("--build", action="store_true",
                    help="only the explicit build: assembled derivatives vs CasADi's own")
    a = ap.parse_args(argv)
    if a.build:
        import casadi as ca
        x = ca.SX.sym("x")
        ca.nlpsol("warm", "ipopt", {"x": x, "f": x**2},
                  {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes"}})
        for method, tag, Ns_b in (("hermite_simpson", "HS", (100, 200, 400)),
                                  ("multiple_shooting", "MS", (100, 200))):
            for N, r in build_compare(Ns=Ns_b, method=method):
                (ba, sa, ia, oa), (bc, sc, ic, oc) = r["assembled"], r["casadi"]
                print(f"explicit {tag} N={N}: build {ba:.3f} s assembled vs {bc:.3f} s "
                      f"CasADi's ({ba / bc:.2f}x" + ("; target <= 0.2 s at N=200" if tag == "HS"
                                                     else "") +
                      f"); solve {sa:.4f} vs {sc:.4f} s ({sa / sc:.2f}x); {ia} / {ic} "
                      f"iterations, objective {oa:.6f} / {oc:.6f}")
        return
    if a.whole:
        for dyn in ("implicit", "explicit"):
            w, ps, ratio, share, p, _ = whole_call(dynamics=dyn)
            print(f"whole plan() two-link HS N=100 {dyn} (swing guess), build excluded: "
                  f"{w:.4f} s; plain solve {ps:.4f} s; ratio {ratio:.2f}x (target <= 0.8x); "
                  f"verification {100 * share:.1f} % of the solve (target <= 10 %); "
                  f"{p.iterations} iterations, objective {p.objective:.6f}, solver "
                  f"{p.solve_s:.4f} s")
        return
    Ns = (100, 200) if a.quick else (50, 100, 200, 400, 800)
    g = swing_guess()
    # load the Ipopt plugin once (a per-process cost, not part of building a problem)
    import casadi as ca
    x = ca.SX.sym("x")
    ca.nlpsol("warm", "ipopt", {"x": x, "f": x**2}, {"print_time": False,
                                                      "ipopt": {"print_level": 0, "sb": "yes"}})
    fmt = "{:<44} {:>8} {:>9} {:>6} {:>11} {:>8}"
    print(fmt.format("case", "build_s", "solve_s", "iters", "objective", "vs plain"))
    hs = {}
    for N in Ns:
        ps, pobj, pit = plain(N)
        print(fmt.format(f"plain CasADi Opti HS (baseline) N={N}", "-", f"{ps:.4f}", pit,
                         f"{pobj:.4f}", ""))
        for dyn in ("implicit", "explicit"):
            b, s, p = run_case(two_link(N, dynamics=dyn), g)
            hs[(N, dyn)] = s
            print(fmt.format(f"workbench hermite_simpson {dyn} N={N}", f"{b:.3f}", f"{s:.4f}",
                             p.iterations, f"{p.objective:.4f}", f"{s / ps:.2f}x"))
    for dyn in ("implicit", "explicit"):
        n0, n1 = Ns[0], Ns[-1]
        k = np.log(hs[(n1, dyn)] / hs[(n0, dyn)]) / np.log(n1 / n0)
        print(f"solve-time growth, {dyn}: ~N^{k:.2f} from N={n0} to N={n1}")
    if not a.quick:
        for method in ("trapezoidal", "radau", "multiple_shooting"):
            b, s, p = run_case(two_link(100, method=method), g)
            print(fmt.format(f"workbench {method} implicit N=100", f"{b:.3f}", f"{s:.4f}",
                             p.iterations, f"{p.objective:.4f}", ""))
    from workbench.plan import compiled
    n0 = len(compiled.LOG)
    b, s, p = run_case(panda(100))
    print(fmt.format("workbench panda (7 joints, URDF) HS N=100", f"{b:.3f}", f"{s:.4f}",
                     p.iterations, f"{p.objective:.4f}", p.status))
    for e in compiled.LOG[n0:]:
        print(f"  compiled {e['function']}: {'cached' if e['cached'] else 'compiled now'}, "
              f"{e['total_s']:.2f} s (code generation + compile + load)")
    t0 = time.perf_counter()
    pr = panda(100)
    ocp = OCP(pr, pr.build_model())
    Built(ocp, make_transcription(pr.plan), ocp.initial_mesh(100), pr.plan)
    print(f"  panda build again (new OCP, library cached): {time.perf_counter() - t0:.3f} s")
    w, ps, ratio, share, p, _ = whole_call()
    print(f"  whole plan() two-link HS N=100 (swing guess, one start), build excluded: "
          f"{w:.4f} s = {ratio:.2f}x the plain solve ({ps:.4f} s, same run; target <= 0.8x); "
          f"verification after the solve {100 * share:.1f} % of the solve ({p.iterations} "
          f"iterations; target <= 10 %)")
    # limits between the knots (workbench.plan.dense_bounds): plan() re-solves only where
    # the interpolant leaves them; bound_passes 0 means the plan above is the one shipped
    from workbench.plan import plan
    for name, pr in (("two-link HS N=100", two_link(100)), ("panda HS N=100", panda(100))):
        p = plan(pr)
        print(f"  plan() {name}: bound_passes={p.bound_passes} dense_violation="
              f"{p.dense_violation:.2e} objective={p.objective:.4f} iterations={p.iterations}")


if __name__ == "__main__":
    main()
