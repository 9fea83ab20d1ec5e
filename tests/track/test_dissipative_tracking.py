"""Computed torque on a joint with stiff URDF damping and Coulomb friction (the xArm7's
wrist: d / m ~ 1e4 1/s, f_c / m ~ 7000 rad/s²): the damping torque is taken at the speed the
tick should end with and friction is fed forward on the reference speed; with the damping
and friction held at the mid-tick prediction of the measured speed, the same run tracked
to 0.96 rad."""
from __future__ import annotations


import workbench as wb
from support import real_arms



def test_xarm7_with_its_urdf_damping_and_friction_tracks():
    arms = real_arms()
    r = wb.run(arms.problem("xarm7", 30, extra={"plan": {"starts": ["linear"]}}))
    assert r.plan.success and r.track_result is not None
    err = r.checks["max_tracking_error"]["value"]
    assert err < 0.1, r.checks["max_tracking_error"]["detail"]
    assert r.track_result.stats["final_error"] < 0.02
