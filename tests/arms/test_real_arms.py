"""The robot corpus end to end (issue 12): URDFs of example-robot-data 6.0.0, unedited
(robots/example-robot-data/), rest to rest with default settings — the task of
benchmarks/real_arms.py: HS, T = 2 s, minimum effort, retime [dq, tau] at margin 0.85,
computed torque 1 kHz kp 400 kd 40, checks tracking ≤ 0.02 rad, τ ratio ≤ 1, defect ≤ 1e-6.

Arms that do not pass yet are strict xfails with the reason measured (a fix shows up as an
XPASS and must move them up); refusals at load are checked for a message naming the key."""
from __future__ import annotations


import pytest

import workbench as wb
from support import real_arms

arms = real_arms()

PASSING = ["ur3", "ur5", "ur10", "panda", "panda9", "so100", "so101", "twodofs"]
NOT_YET = {
    "xarm7": "tracking 0.05 rad > 0.02: URDF wrist friction f_c / m ~ 7000 rad/s², no armature",
    "z1": "tracking ~1 rad on the gripper joint (damping = friction = 1 on a light link)",
    "finger_edu": "the retimed motion lasts 25 ms; kp 400 cannot follow it (tracking 4.3 rad)",
    "kinova": "plan infeasible (Infeasible_Problem_Detected) from the default guesses",
}
REFUSED = {
    "talos_left_arm": "model.friction.*gripper_left_joint.*leaves nothing",
    "double_pendulum": "retime.constraints.*'dq' has no finite limit",
}


@pytest.mark.slow
@pytest.mark.parametrize("N", [40, 100])
@pytest.mark.parametrize("robot", PASSING)
def test_arm_passes_end_to_end(robot, N):
    r = wb.run(arms.problem(robot, N))
    assert r.status == "passed", (r.error, r.checks)
    p = r.plan
    assert p.success and p.max_defect <= 1e-6
    # the plan holds its limits between knots; the retimed samples hold theirs (the margin
    # absorbs the last 0.2 %)
    assert p.dense_violation <= 2.5e-3
    ratios = r.metrics["retime"]["stats"]["max_ratio"]
    assert max(ratios.values()) <= 1.002, ratios
    assert r.track_result.stats["final_error"] < 0.01


@pytest.mark.slow
@pytest.mark.parametrize("robot", sorted(NOT_YET))
def test_arm_not_passing_yet(robot):
    r = wb.run(arms.problem(robot, 40))
    if r.status != "passed":
        pytest.xfail(NOT_YET[robot])
    pytest.fail(f"{robot} now passes: move it to PASSING")


@pytest.mark.parametrize("robot", sorted(REFUSED))
def test_arm_refused_with_a_message_naming_the_key(robot):
    try:
        r = wb.run(arms.problem(robot, 40))
        msg = r.error or ""
        assert r.status == "error"
    except wb.ConfigError as exc:
        msg = str(exc)
    import re
    assert re.search(REFUSED[robot], msg), msg
    assert "Traceback" not in msg
