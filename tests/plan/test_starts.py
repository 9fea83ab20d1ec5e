"""plan.starts: a seeded family of starts, every result kept, the best feasible one the plan.

The two-link swing-up with |τ| ≤ 20 and no speed limit (T = 2 s, minimum effort, HS) has
several local optima: 58.893 (the plain CasADi Opti script's, from its linear guess) and
69.840 (the implicit form's from the linear guess with q̇ its slope), among others. Each
objective the multi-start reports is checked independently: a plain CasADi Opti script
(explicit HS, written here from the textbook formulas, not the workbench's transcription)
started from that optimum's knots converges to the same objective.
"""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from workbench.errors import ConfigError
from workbench.plan import plan
from workbench.plan.starts import Ends, distinct_optima, parse_starts, start_trajectory
from workbench.problem import problem_from_dict

BASE = dict(model={"builtin": "two_link_planar"}, limits={"tau": {"max": 20.0}},
            task={"start": {"q": [-1.5708, 0.0], "dq": [0, 0]},
                  "goal": {"q": [1.5708, 0.0], "dq": [0, 0]},
                  "duration": 2.0, "objective": {"effort": 1.0}})


def _problem(N=40, **plan_kw):
    return problem_from_dict({**BASE, "plan": {"intervals": N, **plan_kw}})


def _plain_opti_objective(q, dq, N, T=2.0, umax=20.0):
    """An independent plain Opti HS (explicit) solve started from the knots (q, dq)."""
    m1 = m2 = 1.0; l1 = 1.0; lc1 = lc2 = 0.5; I1 = I2 = 1.0 / 12; g = 9.81
    x = ca.SX.sym("x", 4); u = ca.SX.sym("u", 2)
    q2, d1, d2 = x[1], x[2], x[3]
    a = I1 + m1 * lc1**2 + I2 + m2 * (l1**2 + lc2**2); b = m2 * l1 * lc2; d = I2 + m2 * lc2**2
    M = ca.vertcat(ca.horzcat(a + 2 * b * ca.cos(q2), d + b * ca.cos(q2)),
                   ca.horzcat(d + b * ca.cos(q2), d))
    h = ca.vertcat(-b * ca.sin(q2) * (2 * d1 * d2 + d2**2), b * ca.sin(q2) * d1**2)
    G = ca.vertcat((m1 * lc1 + m2 * l1) * g * ca.cos(x[0]) + m2 * lc2 * g * ca.cos(x[0] + q2),
                   m2 * lc2 * g * ca.cos(x[0] + q2))
    f = ca.Function("f", [x, u], [ca.vertcat(d1, d2, ca.solve(M, u - h - G))])
    opti = ca.Opti()
    X = opti.variable(4, N + 1); U = opti.variable(2, N + 1)
    Xm = opti.variable(4, N); Um = opti.variable(2, N)
    dt = T / N
    Fk = f.map(N + 1)(X, U); Fm = f.map(N)(Xm, Um)
    opti.subject_to(ca.vec(Xm - (X[:, :-1] + X[:, 1:]) / 2 - dt / 8 * (Fk[:, :-1] - Fk[:, 1:])) == 0)
    opti.subject_to(ca.vec(X[:, 1:] - X[:, :-1] - dt / 6 * (Fk[:, :-1] + 4 * Fm + Fk[:, 1:])) == 0)
    opti.subject_to(opti.bounded(-umax, ca.vec(U), umax))
    opti.subject_to(opti.bounded(-umax, ca.vec(Um), umax))
    opti.subject_to(X[:, 0] == [-1.5708, 0, 0, 0])
    opti.subject_to(X[:, -1] == [1.5708, 0, 0, 0])
    J = dt / 6 * (ca.sumsqr(U[:, :-1]) + 4 * ca.sumsqr(Um) + ca.sumsqr(U[:, 1:]))
    opti.minimize(J)
    guess = np.vstack([q, dq])
    opti.set_initial(X, guess)
    opti.set_initial(Xm, (guess[:, :-1] + guess[:, 1:]) / 2)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "tol": 1e-10,
                                                "warm_start_init_point": "no"})
    sol = opti.solve()
    return float(sol.value(J))


def test_default_reaches_the_plain_scripts_optimum():
    """The default (auto: linear and rest) is not worse than the plain script from its
    linear guess (q linear, q̇ = 0, τ = 0): 58.893 where the linear start alone gives 69.84."""
    single = plan(_problem(100, starts=["linear"]))
    default = plan(_problem(100))
    assert single.objective == pytest.approx(69.84, rel=1e-3)
    assert default.success and default.objective == pytest.approx(58.8935, rel=1e-4)
    assert [r["start"] for r in default.starts] == ["linear", "rest"]
    assert default.best_start == "rest"
    assert len(default.optima) == 2


def test_multistart_finds_the_distinct_optima_and_picks_the_best():
    p = plan(_problem(50, starts=8, workers=1))
    objs = [o["objective"] for o in p.optima]
    assert len(objs) >= 2 and objs == sorted(objs)
    assert p.objective == pytest.approx(objs[0], rel=1e-9)
    assert sum(o["count"] for o in p.optima) == sum(r["success"] for r in p.starts) == 8
    assert any(abs(o - 58.893) < 1e-3 for o in objs) and any(abs(o - 69.81) < 0.05 for o in objs)
    for o in p.optima[:2]:                 # each optimum confirmed by an independent solve
        dq = np.gradient(o["q"], o["t"], axis=1)
        assert _plain_opti_objective(o["q"], dq, 50) == pytest.approx(o["objective"], rel=2e-3)


def test_same_seed_same_result_other_seed_other_detours():
    a = plan(_problem(20, starts=["detour:1", "detour:2", "detour:3"], seed=7))
    b = plan(_problem(20, starts=["detour:1", "detour:2", "detour:3"], seed=7))
    assert [r["objective"] for r in a.starts] == [r["objective"] for r in b.starts]
    np.testing.assert_array_equal(a.trajectory.q, b.trajectory.q)
    e = Ends(np.array([-1.5708, 0.0]), np.array([1.5708, 0.0]), np.full(2, -np.inf),
             np.full(2, np.inf), 2.0, 2)
    t1 = start_trajectory("detour:1", e, seed=7)
    t2 = start_trajectory("detour:1", e, seed=8)
    assert not np.allclose(t1.q, t2.q)
    np.testing.assert_allclose(t1.q[:, [0, -1]], np.column_stack([e.qs, e.qg]), atol=1e-12)


def test_local_processes_give_the_same_plans_as_one_process():
    starts = ["linear", "rest", "mirror:0+", "mirror:1-"]
    one = plan(_problem(20, starts=starts, workers=1))
    two = plan(_problem(20, starts=starts, workers=2))
    assert [r["start"] for r in two.starts] == starts
    np.testing.assert_allclose([r["objective"] for r in two.starts],
                               [r["objective"] for r in one.starts], rtol=1e-9)
    assert two.best_start == one.best_start
    np.testing.assert_allclose(two.trajectory.q, one.trajectory.q, atol=1e-9)
    assert two.max_defect == pytest.approx(one.max_defect, abs=1e-9)


def test_dask_local_cluster_gives_the_same_plans():
    distributed = pytest.importorskip("distributed")
    starts = ["linear", "rest", "mirror:0+"]
    one = plan(_problem(20, starts=starts, workers=1))
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        d = plan(_problem(20, starts=starts), dask=client)
    np.testing.assert_allclose([r["objective"] for r in d.starts],
                               [r["objective"] for r in one.starts], rtol=1e-9)
    np.testing.assert_allclose(d.trajectory.q, one.trajectory.q, atol=1e-9)


def test_parse_starts_and_bad_names():
    assert parse_starts("auto", 2, False) == ["linear", "rest"]
    assert parse_starts("auto", 2, True) == ["user"]
    assert parse_starts(["rest"], 2, True) == ["user", "rest"]     # a guess is never ignored
    assert parse_starts(5, 2, False) == ["linear", "rest", "coarse", "mirror:0+", "mirror:0-"]
    assert parse_starts(8, 2, False)[-2:] == ["mirror:1-", "detour:1"]
    with pytest.raises(ConfigError, match="plan.starts.*mirror:5"):
        parse_starts(["mirror:5+"], 2, False)
    with pytest.raises(ConfigError, match="plan.starts"):
        _problem(10, starts=["sideways"])
    with pytest.raises(ConfigError, match="plan.starts"):
        _problem(10, starts=0)
    with pytest.raises(ConfigError, match="plan.starts"):
        _problem(10, starts=100000)


def test_distinct_optima_groups_by_objective_and_path():
    q1, q2 = np.zeros((2, 5)), np.ones((2, 5))
    recs = [{"start": "a", "objective": 2.0, "iterations": 9, "success": True, "q": q1},
            {"start": "b", "objective": 2.0 + 1e-9, "iterations": 5, "success": True, "q": q1},
            {"start": "c", "objective": 1.0, "iterations": 7, "success": True, "q": q2},
            {"start": "d", "objective": 0.5, "iterations": 7, "success": False, "q": q2}]
    opt = distinct_optima(recs)
    assert [o["objective"] for o in opt] == [1.0, 2.0]
    assert opt[1]["count"] == 2 and opt[1]["best_start"] == "a" and opt[1]["iterations"] == 9
    assert opt[1]["starts"] == ["a", "b"]


def test_refinement_stops_at_max_intervals_and_says_so():
    p = plan(_problem(10, starts=["rest"], refine={"tol": 1e-12, "max_passes": 10,
                                                   "max_intervals": 40}))
    assert p.success and p.mesh.size - 1 <= 40
    assert any("plan.refine.max_intervals = 40" in v for v in p.violations)


def test_sixteen_starts_find_the_whirling_optimum():
    """The best known optimum of the swing-up (33.97: the forearm whirls a full turn and
    unwinds) lies behind a full-turn start; 16 starts reach it, the default does not look."""
    names = parse_starts(16, 2, False, ranges=[np.inf, np.inf])
    assert names[7:11] == ["turn:0+", "turn:0-", "turn:1+", "turn:1-"]
    assert not any(n.startswith("turn") for n in parse_starts(16, 2, False, ranges=[3.0, 3.0]))
    p = plan(_problem(100, starts=16, workers=1))
    assert p.objective == pytest.approx(33.968, rel=1e-3) and p.best_start == "turn:1+"
    assert p.max_defect < 1e-8


def test_a_script_without_a_main_guard_loses_no_start(tmp_path):
    """Spawned workers re-import the calling script; without `if __name__ == "__main__":`
    they fail, and their starts are solved in the calling process instead."""
    import subprocess
    import sys
    f = tmp_path / "noguard.py"
    f.write_text(
        "from workbench.problem import problem_from_dict\n"
        "from workbench.plan import plan\n"
        f"base = {BASE!r}\n"
        "p = plan(problem_from_dict({**base, 'plan': {'intervals': 20, 'starts': 4, "
        "'workers': 2}}))\n"
        "print('RESULT', len(p.starts), sum(r['success'] for r in p.starts))\n")
    out = subprocess.run([sys.executable, str(f)], capture_output=True, text=True, timeout=240,
                         cwd=tmp_path).stdout
    assert "RESULT 4 4" in out, out
