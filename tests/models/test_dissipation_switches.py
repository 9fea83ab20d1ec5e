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
