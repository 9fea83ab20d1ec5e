"""The plant's tick compiled (issue 14): RK4 around its right-hand side as generated C
(cached by the code's hash), the same numbers as the SX virtual machine's tick."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import workbench as wb
from workbench.compute import codegen
from workbench.models.urdf import load_urdf
from workbench.problem import problem_from_dict
from workbench.track import Plant, track
from workbench.track import simulate
from workbench.trajectory import Trajectory

ROOT = Path(__file__).resolve().parents[2]
needs_cc = pytest.mark.skipif(codegen.compiler() is None, reason="no C compiler")
Q0 = [0.0, -0.6, 0.0, -2.2, 0.0, 1.6, 0.8]


def _simulate(plant: Plant, x0, ticks: int, kp=5.0, kd=0.5):
    """A PD law on the plant, tick by tick: the states, f_env and q̈ logged."""
    nq = x0.size // 2
    x, out = x0.copy(), []
    q_ref = x0[:nq] + 0.2
    fl = np.zeros(plant.fn.nnz_in(2))
    for _ in range(ticks):
        tau = kp * (q_ref - x[:nq]) - kd * x[nq:]
        xn, fe, ddq = (np.array(v, copy=True) for v in plant.num(x, tau, fl))
        out.append(np.concatenate([xn, fe, ddq]))
        x = xn
    return np.array(out)


def _models():
    yield "panda (URDF damping)", load_urdf(ROOT / "robots" / "panda.urdf", "panda_hand_tcp",
                                            lock={"panda_finger_joint1": 0.0,
                                                  "panda_finger_joint2": 0.0})
    yield "two_link", wb.build_model({"builtin": "two_link_planar"})
    xarm = ROOT / "robots" / "example-robot-data" / "xarm7.urdf"
    if xarm.is_file():
        yield "xarm7 (stiff damping, Coulomb friction)", load_urdf(xarm, "link_eef",
                                                                   friction=True)


@needs_cc
@pytest.mark.parametrize("name,model", list(_models()), ids=lambda v: v if isinstance(v, str) else "")
def test_compiled_plant_equals_the_interpreted_one(name, model):
    nq = model.nq
    qs = np.zeros((nq, 1)) + 0.3
    vm = Plant(model, 1e-3, 4, q_samples=qs)
    cc = Plant(model, 1e-3, 4, q_samples=qs, compile=True)
    assert not vm.compiled and cc.compiled and cc.substeps == vm.substeps
    x0 = np.concatenate([np.full(nq, 0.3), np.full(nq, 0.2)])
    a, b = _simulate(vm, x0, 150), _simulate(cc, x0, 150)
    assert np.all(np.isfinite(a))
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-12)


def test_auto_compiles_only_a_large_plant():
    small = Plant(wb.build_model({"builtin": "two_link_planar"}), 1e-3, 4, compile="auto")
    assert not small.compiled and small.tick_fn is small.fn


@needs_cc
def test_track_with_the_compiled_plant_equals_the_vm(monkeypatch):
    """A short Panda computed-torque run: the plant compiled by default (stats say so), the
    same logged trajectory as with the interpreted plant."""
    q1 = [0.2, -0.5, 0.1, -2.0, 0.1, 1.7, 0.6]
    raw = {"model": {"urdf": str(ROOT / "robots" / "panda.urdf"), "tip": "panda_hand_tcp",
                     "lock": {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}},
           "task": {"start": {"q": Q0}, "goal": {"q": q1}, "duration": 0.2},
           "track": {"controller": "computed_torque", "settle": 0.05,
                     "model_error": {"mass_scale": 1.05}}}
    prob = problem_from_dict(raw)
    m = prob.build_model()
    t = np.linspace(0, 0.2, 21)
    s = t / 0.2
    p, dp = 10 * s**3 - 15 * s**4 + 6 * s**5, (30 * s**2 - 60 * s**3 + 30 * s**4) / 0.2
    ddp = (60 * s - 180 * s**2 + 120 * s**3) / 0.04
    d = np.subtract(q1, Q0)[:, None]
    q, dq, ddq = np.asarray(Q0)[:, None] + d * p, d * dp, d * ddp
    tau = np.asarray(m.inverse_dynamics.map(t.size)(q, dq, ddq))
    ref = Trajectory(t, q, dq, ddq, tau)
    on = track(prob, ref, model=m)
    assert on.stats["plant_compiled"] is True
    monkeypatch.setattr(simulate.codegen, "compiled", lambda *a, **k: None)   # no compiler
    off = track(prob, ref, model=m)
    assert off.stats["plant_compiled"] is False
    for key in ("q", "dq", "ddq", "tau"):
        np.testing.assert_allclose(getattr(on.trajectory, key), getattr(off.trajectory, key),
                                   rtol=0, atol=1e-12)
