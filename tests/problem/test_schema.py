"""The schema's defaults: of every section, of a stage given as {}, of a free duration."""
from __future__ import annotations


import numpy as np

from workbench.problem import problem_from_dict

from support import BASE, make  # noqa: E402


def test_defaults_of_the_spec():
    p = problem_from_dict(BASE)
    assert (p.plan.method, p.plan.intervals, p.plan.solver) == ("hermite_simpson", 50, "ipopt")
    assert (p.plan.dynamics, p.plan.guess, p.plan.degree, p.plan.refine) == ("implicit", "linear", 3, None)
    assert p.plan.options == {}
    # a missing stage is skipped
    assert p.retime is None and p.track is None and p.checks is None and p.report is None
    assert p.limits is None
    assert p.bounds.q_lower.tolist() == [-np.inf, -np.inf]
    assert p.bounds.tau_max.tolist() == [np.inf, np.inf]
    assert p.bounds.ee_force_max == np.inf
    # no objective: least effort; a given objective's missing weights are 0
    ob = p.task.objective
    assert (ob.effort, ob.time, ob.energy, ob.smoothness) == (1.0, 0.0, 0.0, 0.0)
    ob = problem_from_dict(make(task__objective={"time": 1.0})).task.objective
    assert (ob.effort, ob.time, ob.energy, ob.smoothness) == (0.0, 1.0, 0.0, 0.0)
    assert p.task.waypoints == [] and p.task.obstacles == []
    assert p.task.ee_load is None and p.task.contact is None
    assert not p.task.free_time and p.task.T_guess == 2.0


def test_stage_defaults():
    p = problem_from_dict(make(retime={}, track={}, checks={}, report={}))
    r = p.retime
    assert (r.method, r.path, r.gridpoints, r.margin) == ("toppra", "plan", 400, 1.0)
    assert r.constraints == ["dq", "ddq", "tau"]
    assert p.track.trajectory == "retimed"          # the retimed one when there is one
    assert p.track.rate == 1000.0 and p.track.model_error.mass_scale == 1.0
    assert p.track.model_error.payload is None and p.track.noise.q == 0.0
    assert p.checks.max_tracking_error is None
    assert "joints" in p.report.plots and p.report.formats == ["png"]
    assert problem_from_dict(make(track={})).track.trajectory == "plan"


def test_free_duration_defaults():
    p = problem_from_dict(make(task__duration={"free": True, "min": 0.5, "max": 4.0}))
    assert p.task.free_time and p.task.T_guess == 2.25 and p.task.T_max == 4.0


def test_guess_keywords_are_not_paths():
    for g in ("linear", "toppra"):
        assert problem_from_dict(make(plan={"guess": g})).plan.guess == g
