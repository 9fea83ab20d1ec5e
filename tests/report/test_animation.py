"""The animation GIF framed on the robot: the axis limits hold every link point and capsule of
every frame and the obstacles, tightly (one scale, not a cube around the scene); a URDF arm
without a collision section still moves with its capsules; the 3-D camera looks across the
tool's sweep."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from workbench.problem import load_problem
from workbench.report import animation
from workbench.report.animation import PAD, camera_azimuth, gif_figure, gif_view, write_gif
from workbench.report.scene import capsule_extent_points, obstacle_shapes
from workbench.trajectory import Trajectory

ROOT = Path(__file__).resolve().parents[2]
PROBLEMS = ROOT / "problems"


def _start_to_goal(problem, n: int = 41, T: float = 2.0) -> dict:
    """A smooth joint-space motion from the task's start to its goal (no solve)."""
    t = np.linspace(0.0, T, n)
    q0 = np.asarray(problem.task.start.q, float)
    q1 = np.asarray(problem.task.goal.q, float)
    s = 3 * (t / T) ** 2 - 2 * (t / T) ** 3
    Q = q0[:, None] + (q1 - q0)[:, None] * s
    return {"plan": Trajectory(t, Q, np.gradient(Q, t, axis=1))}


def _limits(ax) -> tuple[np.ndarray, np.ndarray]:
    lims = [ax.get_xlim(), ax.get_ylim()] + ([ax.get_zlim()] if hasattr(ax, "zaxis") else [])
    lims = np.array(lims, float)
    return lims[:, 0], lims[:, 1]


@pytest.fixture(scope="module")
def panda():
    prob = load_problem(PROBLEMS / "collision" / "panda_shelf.yaml")
    return prob, prob.build_model(), prob.collision().links, _start_to_goal(prob)


def test_the_gif_frame_holds_every_link_and_obstacle_tightly(panda, tmp_path, monkeypatch):
    prob, model, cm, trajs = panda
    seen = []

    def recording(view, *a, **kw):
        out = gif_figure(view, *a, **kw)
        seen.append((view, out[2]))
        return out

    monkeypatch.setattr(animation, "gif_figure", recording)
    path = write_gif(tmp_path / "a.gif", trajs, model, problem=prob, collision=cm, max_frames=8,
                     size_px=200)
    with Image.open(path) as im:
        assert 2 <= im.n_frames <= 8
    (view, ax), = seen
    lo, hi = _limits(ax)
    assert lo.size == 3
    F = len(view.times)
    chain = view.chain.transpose(1, 0, 2).reshape(3, -1)              # every frame's joints
    A, B, radii = view.caps
    assert A.shape == (F, 3, len(cm.radii))
    caps = capsule_extent_points(A, B, radii)                          # every frame's capsules
    obst = np.hstack([s.extent_points() for s in obstacle_shapes(prob.task)
                      if s.kind != "halfspace"])
    assert obst.shape[1] >= 5 * 8                                      # the divider and the box
    pts = np.hstack([chain, caps, obst, view.trace])
    assert np.all(pts >= lo[:, None] - 1e-9) and np.all(pts <= hi[:, None] + 1e-9)
    # framed: each axis spans the points' box and a pad, no more (not a cube of the largest)
    box_lo, box_hi = pts.min(axis=1), pts.max(axis=1)
    pad = PAD * float(np.max(box_hi - box_lo))
    assert np.allclose(lo, box_lo - pad, atol=1e-6) and np.allclose(hi, box_hi + pad, atol=1e-6)
    assert (hi - lo)[2] < 0.8 * np.max(hi - lo)                        # a flat scene stays flat
    # one scale on every axis
    aspect = np.asarray(ax.get_box_aspect(), float)
    assert np.allclose(aspect / aspect.max(), (hi - lo) / np.max(hi - lo), rtol=1e-6)


def test_a_urdf_arm_without_a_collision_section_moves_with_its_capsules(tmp_path):
    prob = load_problem(PROBLEMS / "arm3_min_time.yaml")
    assert prob.collision() is None
    model = prob.build_model()
    trajs = _start_to_goal(prob)
    view = gif_view(trajs, model, problem=prob, max_frames=6)
    A, B, radii = view.caps
    assert A.shape == (len(view.times), 3, 3) and np.all(radii > 0)
    fig, _, ax, art = gif_figure(view, prob, model, size_px=200)
    assert len(art["caps"]) == 3
    lo, hi = _limits(ax)
    caps = capsule_extent_points(A, B, radii)
    assert np.all(caps >= lo[:, None] - 1e-9) and np.all(caps <= hi[:, None] + 1e-9)
    assert write_gif(tmp_path / "a.gif", trajs, model, problem=prob, max_frames=6,
                     size_px=200) is not None


def test_a_planar_frame_holds_the_chain_at_one_scale(tmp_path):
    prob = load_problem(PROBLEMS / "two_link_swingup.yaml")
    model = prob.build_model()
    trajs = _start_to_goal(prob)
    view = gif_view(trajs, model, problem=prob, max_frames=10)
    fig, _, ax, _ = gif_figure(view, prob, model, size_px=200)
    lo, hi = _limits(ax)
    chain = view.chain.transpose(1, 0, 2).reshape(2, -1)
    assert np.all(chain >= lo[:, None] - 1e-9) and np.all(chain <= hi[:, None] + 1e-9)
    w, h = fig.get_size_inches()
    assert (hi - lo)[1] / (hi - lo)[0] == pytest.approx(h / w, rel=1e-6)
    assert ax.get_aspect() == 1.0


def test_the_camera_looks_across_the_sweep_from_the_base_side():
    y = np.linspace(0.5, -0.5, 20)
    trace = np.vstack([0.4 + 0.0 * y, y, 0.3 + 0.0 * y])               # the tool sweeps along y
    obstacles = np.array([[0.5, 0.6], [0.0, 0.0], [0.2, 0.2]])         # beyond the base, at +x
    az = camera_azimuth(trace, np.zeros(3), obstacles)
    assert abs(((az - 180.0) + 180.0) % 360.0 - 180.0) < 1e-6          # from -x: base in front
    az = camera_azimuth(trace, np.zeros(3), -obstacles)
    assert abs(az) < 1e-6
    assert camera_azimuth(np.zeros((3, 5)), np.zeros(3), obstacles) == -60.0
