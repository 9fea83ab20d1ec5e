"""toppra's own robustness suite (tests/data/toppra_suite) through the workbench retimer.

Every problem is a clamped spline through waypoints with per-joint speed and acceleration
limits; the retimer must reach the optimum whatever the task's nominal duration (the path's
parameter scale), and match toppra's recorded results at the suite's own grid sizes.
"""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
import yaml

from workbench.problem import problem_from_dict
from workbench.retime import retime

DATA = Path(__file__).resolve().parents[1] / "data" / "toppra_suite"
SUITE = yaml.safe_load((DATA / "problem_suite_1.yaml").read_text())
OPTIMA = yaml.safe_load((DATA / "optima.yaml").read_text())


def suite_problem(name: str, gridpoints: int, duration: float = 1.0, ends: str = "clamped"):
    p = SUITE[name]
    W = np.array(p["waypoints"], float)
    t = np.linspace(0.0, duration, len(W))
    return problem_from_dict({
        "model": {"builtin": "n_link_planar", "params": {"n": W.shape[1]}},
        "limits": {"dq": {"max": p["vlim"]}, "ddq": {"max": p["alim"]}},
        "task": {"start": {"q": W[0].tolist()}, "goal": {"q": W[-1].tolist()},
                 "duration": duration,
                 "waypoints": [{"t": float(tk), "q": w.tolist()} for tk, w in zip(t[1:-1], W[1:-1])]},
        "retime": {"path": "waypoints", "path_ends": ends, "gridpoints": gridpoints,
                   "constraints": ["dq", "ddq"]}})


@pytest.mark.parametrize("name", list(SUITE))
def test_suite_problem_reaches_its_optimum_whatever_the_nominal_duration(name):
    opt = float(OPTIMA[name])
    durations = []
    for nominal in (1.0, 1e-3, 1e3, 10 * opt):
        r = retime(suite_problem(name, 2001, nominal))
        durations.append(r.duration)
        assert r.stats["active_counts"], "time-optimal: some limit is active"
    assert durations[0] == pytest.approx(opt, rel=0.01)
    # invariant to the parameter's scale: the same curve gives the same motion
    assert np.ptp(durations) <= 1e-6 * durations[0]


def test_suite_matches_toppras_recorded_results_at_its_grid_sizes():
    """toppra's own results (test_robustness_main.py.result, desired_duration 0) at the
    same grid sizes: the same discrete problem, so the same duration."""
    rows = list(csv.DictReader((DATA / "test_robustness_main.py.result").open()))
    seen = set()
    for row in rows:
        if float(row["desired_duration"]) != 0.0 or row["status"] != "SUCCESS":
            continue
        key = (row["name"], int(row["nb_gridpoints"]))
        if key in seen:
            continue
        seen.add(key)
        r = retime(suite_problem(*key))
        assert r.duration == pytest.approx(float(row["duration"]), rel=1e-3), key
    assert len(seen) >= 10


def test_clamped_ends_are_the_zero_slope_spline_and_natural_stays_the_default():
    nat = suite_problem("two_points_1", 201, ends="natural")
    assert nat.retime.path_ends == "natural"
    from workbench.retime.path import waypoint_path
    model = nat.build_model()
    pn = waypoint_path(nat, model)
    pc = waypoint_path(suite_problem("two_points_1", 201), model)
    ends = np.array([pn.s0, pn.s1])
    assert np.allclose(pc.derivs(ends)[1], 0.0)
    assert np.all(np.abs(pn.derivs(ends)[1][1]) > 0.5)      # the straight line: slope 1
    assert retime(nat).duration == pytest.approx(0.2, rel=1e-6)   # bang-bang on the line


def test_tiny_path_is_retimed_not_refused():
    """small_joint_2 (a 1e-5 rad move) at the default nominal time used to leave every
    controllable set empty; small_joint_3 stopped at 2.0e-4 s with no limit active."""
    for name in ("small_joint_2", "small_joint_3"):
        r = retime(suite_problem(name, 101))
        assert r.duration == pytest.approx(OPTIMA[name], rel=0.05)
        assert r.stats["active_counts"].get("ddq", 0) > 50
