"""model.damping / model.friction: false switch the URDF's <dynamics> terms off in the model
a problem file builds (planning, retiming and simulation all read that model)."""
from pathlib import Path

import numpy as np

from workbench.problem import problem_from_dict

ARM = Path(__file__).resolve().parents[2] / "robots" / "example-robot-data" / "xarm7.urdf"


def _model(**switches):
    raw = {"model": {"urdf": str(ARM), "tip": "link_eef", **switches},
           "task": {"duration": 1.0}}
    return problem_from_dict(raw).build_model()


def test_switches_reach_the_model():
    dq = np.linspace(0.2, 1.4, 7)
    on, off = _model(), _model(damping=False, friction=False)
    assert np.all(np.asarray(on.damping(dq)).ravel() > 1.0)          # xArm7: d = 2..10
    assert np.allclose(np.asarray(off.damping(dq)).ravel(), 0.0)
    assert np.allclose(np.asarray(off.friction(dq)).ravel(), 0.0)
    only_d = _model(friction=False)
    assert np.allclose(np.asarray(only_d.friction(dq)).ravel(), 0.0)
    assert np.allclose(np.asarray(only_d.damping(dq)), np.asarray(on.damping(dq)))


def test_friction_reserve_for_planning_and_retiming():
    """The planner and the retimer see no friction term and torque limits lowered by f_c;
    |τ + f_c sign(q̇)| ≤ τ_max then holds for every plan inside the lowered limits."""
    import pytest

    from workbench.errors import ConfigError
    on = _model()
    res = on.friction_reserve()
    assert on.has_friction and not res.has_friction
    np.testing.assert_allclose(res.limits.tau_max, on.limits.tau_max - on.coulomb)
    q, dq, ddq = np.full(7, 0.3), np.linspace(0.2, 1.4, 7), np.full(7, 0.5)
    np.testing.assert_allclose(np.asarray(res.inverse_dynamics(q, dq, ddq)).ravel(),
                               np.asarray(on.inverse_dynamics(q, dq, ddq)).ravel()
                               - np.asarray(on.friction(dq)).ravel(), atol=1e-12)
    off = _model(friction=False)
    assert off.friction_reserve() is off
    tight = on.with_limits(type(on.limits)(**{**on.limits.__dict__,
                                              "tau_max": np.full(7, 0.5)}))
    with pytest.raises(ConfigError, match="model.friction.*leaves nothing"):
        tight.friction_reserve()
