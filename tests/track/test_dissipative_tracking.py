"""Computed torque on a joint with stiff URDF damping and Coulomb friction (the xArm7's
wrist: d / m ~ 1e4 1/s, f_c / m ~ 7000 rad/s²): the damping torque is taken at the speed the
tick should end with and friction is fed forward on the reference speed; with the damping
and friction held at the mid-tick prediction of the measured speed, the same run tracked
to 0.96 rad."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import workbench as wb

ROOT = Path(__file__).resolve().parents[2]


def _arms():
    spec = importlib.util.spec_from_file_location("real_arms", ROOT / "benchmarks" / "real_arms.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_xarm7_with_its_urdf_damping_and_friction_tracks():
    arms = _arms()
    r = wb.run(arms.problem("xarm7", 30, extra={"plan": {"starts": ["linear"]}}))
    assert r.plan.success and r.track_result is not None
    err = r.checks["max_tracking_error"]["value"]
    assert err < 0.1, r.checks["max_tracking_error"]["detail"]
    assert r.track_result.stats["final_error"] < 0.02
