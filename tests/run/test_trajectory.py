"""Trajectory: sampling (cubic Hermite, exact for cubics), save/load round trip, CSV."""
from __future__ import annotations

import csv

import numpy as np
import pytest

from workbench.trajectory import Trajectory


def cubic(t):
    """q (2, K), dq, ddq of a cubic in t, one row per joint."""
    t = np.asarray(t, float)
    q = np.vstack([1.0 - 2.0 * t + 0.5 * t**2 + 0.3 * t**3, 0.2 + t**3 - 1.5 * t**2])
    dq = np.vstack([-2.0 + t + 0.9 * t**2, 3 * t**2 - 3.0 * t])
    ddq = np.vstack([1.0 + 1.8 * t, 6 * t - 3.0])
    return q, dq, ddq


@pytest.fixture
def traj():
    t = np.array([0.0, 0.3, 0.5, 1.2, 2.0])          # uneven knots
    q, dq, ddq = cubic(t)
    tau = np.vstack([np.sin(t)])
    return Trajectory(t, q, dq, ddq, tau=tau, meta={"source": "test", "N": 4},
                      extra={"defect": np.arange(5.0)})


def test_hermite_is_exact_for_cubics(traj):
    ts = np.linspace(0.0, 2.0, 41)
    s = traj.sample(ts)
    q, dq, ddq = cubic(ts)
    np.testing.assert_allclose(s.t, ts)
    np.testing.assert_allclose(s.q, q, atol=1e-12)
    np.testing.assert_allclose(s.dq, dq, atol=1e-12)      # Hermite through (dq, ddq)
    np.testing.assert_allclose(s.ddq, ddq, atol=1e-12)    # ddq of a cubic is linear
    assert s.q.shape == (2, 41) and s.tau.shape == (1, 41)
    assert s.meta == traj.meta


def test_sample_reproduces_the_knots_and_interpolates_the_rest_linearly(traj):
    s = traj.sample(traj.t)
    for k in ("q", "dq", "ddq", "tau"):
        np.testing.assert_allclose(getattr(s, k), getattr(traj, k), atol=1e-14)
    mid = traj.sample([0.4])
    assert mid.tau[0, 0] == pytest.approx(0.5 * (np.sin(0.3) + np.sin(0.5)))
    assert mid.extra["defect"][0, 0] == pytest.approx(1.5)


def test_sample_without_ddq_is_linear_in_dq():
    t = np.array([0.0, 1.0])
    tr = Trajectory(t, [[0.0, 1.0]], [[0.0, 2.0]])
    s = tr.sample([0.5])
    assert s.dq[0, 0] == pytest.approx(1.0)
    # Hermite through q(0)=0, q'(0)=0, q(1)=1, q'(1)=2: 3s² − 2s³ + (s³ − s²)·2 at s = ½
    assert s.q[0, 0] == pytest.approx(0.25)
    assert s.ddq is None and s.tau is None


def test_sample_clips_to_the_span(traj):
    s = traj.sample([-1.0, 5.0])
    np.testing.assert_allclose(s.q[:, 0], traj.q[:, 0])
    np.testing.assert_allclose(s.q[:, 1], traj.q[:, -1])
    assert traj.at(2.0)["q"].tolist() == pytest.approx(traj.q[:, -1].tolist())


def test_at_returns_vectors(traj):
    d = traj.at(0.3)
    assert set(d) == {"q", "dq", "ddq", "tau"}
    np.testing.assert_allclose(d["q"], traj.q[:, 1])
    assert d["tau"].shape == (1,)


def test_dense_interpolant_is_used_when_attached(traj):
    calls = []

    def dense(t):
        calls.append(t)
        q, dq, ddq = cubic(t)
        return {"q": q + 1.0, "dq": dq, "ddq": ddq}

    tr = Trajectory(traj.t, traj.q, traj.dq, traj.ddq, tau=traj.tau, dense=dense)
    s = tr.sample([0.1, 0.2])
    np.testing.assert_allclose(s.q, cubic([0.1, 0.2])[0] + 1.0)
    assert s.tau.shape == (1, 2)          # what the interpolant does not give is linear
    assert calls and s.dense is dense


def test_shapes_and_checks():
    t = np.linspace(0, 1, 4)
    tr = Trajectory(t, np.zeros(4), np.zeros(4), tau=np.ones(4))
    assert tr.q.shape == (1, 4) and tr.tau.shape == (1, 4)
    assert tr.nq == 1 and len(tr) == 4 and tr.duration == 1.0
    with pytest.raises(ValueError, match="Trajectory.dq has 3 samples, t has 4"):
        Trajectory(t, np.zeros((2, 4)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="t must be non-decreasing"):
        Trajectory([0.0, 2.0, 1.0], np.zeros(3), np.zeros(3))


def test_save_load_round_trip(tmp_path, traj):
    tr = Trajectory(traj.t, traj.q, traj.dq, traj.ddq, tau=traj.tau,
                    f_ee=np.ones((2, 5)), f_ee_hat=np.full((2, 5), 0.5),
                    meta={"solver": "ipopt", "objective": 1.25, "shape": [2, 5]},
                    extra={"defect": np.arange(5.0), "lam": np.ones((3, 5))})
    path = tr.save(tmp_path / "plan.npz")
    assert path.exists()
    back = Trajectory.load(path)
    for k in ("t", "q", "dq", "ddq", "tau", "f_ee", "f_ee_hat"):
        np.testing.assert_array_equal(getattr(back, k), getattr(tr, k))
    assert back.meta == tr.meta
    assert set(back.extra) == {"defect", "lam"}
    np.testing.assert_array_equal(back.extra["lam"], tr.extra["lam"])
    np.testing.assert_array_equal(back.extra["defect"], tr.extra["defect"].reshape(1, -1))


def test_save_returns_the_file_it_wrote(tmp_path, traj):
    path = traj.save(tmp_path / "plan")          # numpy adds .npz
    assert path.exists() and path.suffix == ".npz"
    np.testing.assert_array_equal(Trajectory.load(path).q, traj.q)


def test_save_load_without_optional_series(tmp_path):
    tr = Trajectory([0.0, 1.0], [[0.0, 1.0]], [[1.0, 1.0]])
    back = Trajectory.load(tr.save(tmp_path / "t.npz"))
    assert back.ddq is None and back.tau is None and back.f_ee is None
    assert back.meta == {} and back.extra == {}


def test_load_rejects_other_files(tmp_path):
    np.savez(tmp_path / "x.npz", t=np.zeros(3))
    with pytest.raises(ValueError, match="not a saved Trajectory"):
        Trajectory.load(tmp_path / "x.npz")


def test_to_csv(tmp_path, traj):
    path = traj.to_csv(tmp_path / "plan.csv", joint_names=["theta1", "theta2"])
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], np.array(rows[1:], float)
    assert header == ["t", "q_theta1", "q_theta2", "dq_theta1", "dq_theta2", "ddq_theta1",
                      "ddq_theta2", "tau_0", "defect_0"]
    assert body.shape == (5, len(header))
    np.testing.assert_allclose(body[:, 0], traj.t)
    np.testing.assert_allclose(body[:, 1:3].T, traj.q)
    np.testing.assert_allclose(body[:, 7], traj.tau[0])
    # without names, the joints are numbered
    header2 = next(csv.reader(open(traj.to_csv(tmp_path / "b.csv"))))
    assert header2[:3] == ["t", "q_0", "q_1"]
