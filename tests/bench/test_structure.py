"""What structure each solver was given, in the bench records and the summary."""
from __future__ import annotations

from pathlib import Path

import workbench as wb
from workbench.bench.case import solver_structure
from workbench.bench.summary import _structure_lines
from workbench.plan import plan

ROOT = Path(__file__).resolve().parents[2]


def _plan(solver):
    return plan(wb.load_problem(ROOT / "problems" / "mass_spring_damper.yaml",
                                overrides={"plan.solver": solver, "plan.intervals": 10,
                                           "plan.method": "hermite_simpson",
                                           "plan.dynamics": "implicit"}))


def test_structure_of_each_solver_reaches_the_summary():
    fat, ip = _plan("fatrop"), _plan("ipopt")
    ss = fat.stats["stage_structure"]
    s_f, s_i = solver_structure(fat), solver_structure(ip)
    assert s_f == f"10 stages, nx/nu {ss['nx']}/{ss['nu']}, ≤{ss['ng_max']} path rows"
    # one joint, implicit Hermite-Simpson: the knot's q, dq, ddq, tau; the midpoint's ddq
    # and tau (its q, dq solved out), the copies of ddq and tau
    assert (ss["nx"], ss["nu"]) == (4, 4)
    assert s_i == (f"whole sparse NLP (MUMPS on the KKT), {ip.stats['n_variables']} vars / "
                   f"{ip.stats['n_constraints']} rows")
    recs = [{"problem": "msd", "params": {"plan.solver": "ipopt"}, "structure": s_i},
            {"problem": "msd", "params": {"plan.solver": "fatrop"}, "structure": s_f}]
    lines = _structure_lines(recs, "plan.solver")
    assert f"- ipopt: `msd` {s_i}" in lines and f"- fatrop: `msd` {s_f}" in lines
    assert _structure_lines([{k: v for k, v in r.items() if k != "structure"} for r in recs],
                            "plan.solver") == []
