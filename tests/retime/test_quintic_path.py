"""The jerk-limited retime's path on a plan (issue 12): the C² quintic Hermite curve through
the plan's knots (q, q̇, q̈ there), one curve whose derivatives are its own. Oracles: a
degree-5 polynomial is reproduced exactly (the interpolant's order), the knot data and C²
continuity on random data, and a retimed plan whose velocity is the derivative of its
positions while the jerk limit holds on the dense samples."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import workbench as wb
from workbench.retime import QuinticPath, retime
from workbench.trajectory import Trajectory

ROOT = Path(__file__).resolve().parents[2]


def test_a_quintic_polynomial_is_reproduced_with_its_derivatives():
    rng = np.random.default_rng(1)
    c = rng.normal(size=(2, 6))                   # two joints, q(t) = Σ c_k t^k
    P = [np.polynomial.Polynomial(ci) for ci in c]
    t = np.sort(np.concatenate([[0.0, 2.0], rng.uniform(0, 2, 7)]))
    ev = lambda k, s: np.array([p.deriv(k)(s) if k else p(s) for p in P])  # noqa: E731
    path = QuinticPath(Trajectory(t, ev(0, t), ev(1, t), ev(2, t), None))
    s = np.linspace(0, 2, 301)
    p, dp, ddp = path.derivs(s)
    for k, got in enumerate((p, dp, ddp, path.third(s))):
        np.testing.assert_allclose(got, ev(k, s), atol=1e-9 * (1 + np.abs(ev(k, s)).max()))


def test_the_curve_is_c2_through_the_knot_data():
    rng = np.random.default_rng(2)
    t = np.cumsum(rng.uniform(0.05, 0.3, 12))
    q, dq, ddq = (rng.normal(size=(3, 12)) for _ in range(3))
    path = QuinticPath(Trajectory(t, q, dq, ddq, None))
    for side in (-1e-9, 0.0, 1e-9):                 # both sides of every knot
        s = np.clip(t + side, t[0], t[-1])
        p, dp, ddp = path.derivs(s)
        np.testing.assert_allclose(p, q, atol=1e-7)
        np.testing.assert_allclose(dp, dq, atol=1e-6)
        np.testing.assert_allclose(ddp, ddq, atol=1e-5 * np.abs(path.third(s)).max() + 1e-8)
    assert path.breaks().size == 0


@pytest.mark.slow
def test_a_jerk_limited_retimed_plan_is_one_curve_and_holds_its_jerk():
    from workbench.plan import plan
    p = wb.load_problem(ROOT / "problems" / "two_link_swingup.yaml",
                        overrides={"retime.method": "ocp",
                                   "retime.constraints": "[dq, tau, dddq]",
                                   "limits.dddq.max": 200, "plan.intervals": 40,
                                   "retime.gridpoints": 200})
    pl = plan(p)
    r = retime(p, path=pl.trajectory)
    assert r.stats["max_ratio"]["dddq"] <= 1.01
    tr = r.trajectory
    # the retimed velocity is the change of the retimed positions (central differences)
    fd = (tr.q[:, 2:] - tr.q[:, :-2]) / (tr.t[2:] - tr.t[:-2])
    scale = np.abs(tr.dq).max()
    assert np.abs(fd - tr.dq[:, 1:-1]).max() <= 2e-3 * scale
    # and its ends are the plan's
    np.testing.assert_allclose(tr.q[:, [0, -1]], pl.trajectory.q[:, [0, -1]], atol=1e-9)
