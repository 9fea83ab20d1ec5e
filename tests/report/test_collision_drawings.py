"""Issue 17, report side: every obstacle Shape drawn in 2-D and 3-D, the old circle/sphere
obstacles still drawn, the scene extent, the arm's capsules, and the clearance plot."""
from __future__ import annotations

import io
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PathCollection, PolyCollection
from matplotlib.figure import Figure
from PIL import Image

import workbench as wb
from workbench.collision.shapes import Shape, frame_from_axis, rotation_2d
from workbench.models.model import Model
from workbench.problem import problem_from_dict
from workbench.report import plots
from workbench.report.animation import write_gif
from workbench.report.clearance_plot import clearance, clearance_figure, plot_clearance
from workbench.report.scene import (capsule_extent_points, draw_link_capsules, draw_scene_2d,
                                    draw_scene_3d, draw_shape_2d, draw_shape_3d,
                                    halfspace_patch, halfspace_polygon, link_capsules_at, obstacle_shapes,
                                    points_per_meter, scene_points, shape_outline)
from workbench.trajectory import Trajectory

R3 = frame_from_axis([1.0, 2.0, 0.5])
PLANAR = {
    "sphere": Shape.sphere([0.3, 1.2], 0.2, name="ball"),
    "box": Shape.box([1.0, 0.4], [0.4, 0.2], R=rotation_2d(0.5), name="crate"),
    "capsule": Shape.capsule([-0.5, 0.8], [0.2, 1.5], 0.08, name="pipe"),
    "cylinder": Shape.cylinder([-0.8, -0.4], [1.0, 0.3], 0.1, 0.6, name="post"),
    "halfspace": Shape.halfspace([0.0, -0.3], [0.2, 1.0], name="floor"),
}
SPATIAL = {
    "sphere": Shape.sphere([0.3, 0.2, 0.5], 0.15, name="ball"),
    "box": Shape.box([0.6, -0.2, 0.3], [0.3, 0.2, 0.4], R=R3, name="crate"),
    "capsule": Shape.capsule([-0.3, 0.4, 0.2], [0.1, 0.6, 0.7], 0.06, name="pipe"),
    "cylinder": Shape.cylinder([-0.4, -0.4, 0.3], [0.3, 0.1, 1.0], 0.1, 0.5, name="post"),
    "halfspace": Shape.halfspace([0.0, 0.0, 0.05], [0.1, -0.2, 1.0], name="table"),
}
BOUNDS_2D = (-1.5, 2.0, -1.0, 2.0)
BOUNDS_3D = (np.array([-1.0, -1.0, -0.2]), np.array([1.2, 1.0, 1.2]))


def _seg_dist(p, a, b):
    """Distance of the points p (n, 2) to the segment a-b (oracle for the stadium)."""
    ab = b - a
    s = np.clip((p - a) @ ab / (ab @ ab), 0, 1)
    return np.linalg.norm(p - (a + s[:, None] * ab), axis=1)


# -- each shape kind, 2-D and 3-D --------------------------------------------------------
@pytest.mark.parametrize("kind", list(PLANAR))
def test_every_kind_draws_in_2d(kind):
    fig = Figure()
    ax = fig.add_subplot()
    n_patch, n_line = len(ax.patches), len(ax.lines)
    draw_shape_2d(ax, PLANAR[kind], (0, 1), BOUNDS_2D)
    assert len(ax.patches) == n_patch + 1
    assert len(ax.lines) == n_line + (kind == "halfspace")        # its boundary line
    assert [t.get_text() for t in ax.texts] == [PLANAR[kind].name]


@pytest.mark.parametrize("kind", list(SPATIAL))
def test_every_kind_draws_in_3d_and_its_projections(kind):
    fig = Figure()
    ax = fig.add_subplot(projection="3d")
    draw_shape_3d(ax, SPATIAL[kind], BOUNDS_3D)
    assert len(ax.collections) == (2 if kind == "cylinder" else 1)  # side and caps
    for ij in ((0, 1), (0, 2)):
        a2 = fig.add_axes((0, 0, 0.2, 0.2))
        lo, hi = BOUNDS_3D
        view = (lo[ij[0]], hi[ij[0]], lo[ij[1]], hi[ij[1]])
        draw_shape_2d(a2, SPATIAL[kind], ij, view, depth=0.5)
        if kind == "halfspace" and ij == (0, 1):
            continue           # the plane's section at z = 0.5 may miss this small view
        assert len(a2.patches) == 1


def test_outlines_are_the_shapes_seen_in_the_plane():
    box = PLANAR["box"]
    corners = box.center[:2] + (rotation_2d(0.5)[:2, :2] @ (box.half[:2, None]
                                                            * np.array([[1, 1, -1, -1],
                                                                        [1, -1, -1, 1]]))).T
    out = shape_outline(box)
    assert len(out) == 4
    for c in corners:
        assert np.min(np.linalg.norm(out - c, axis=1)) < 1e-12
    cap = PLANAR["capsule"]
    d = _seg_dist(shape_outline(cap), cap.a[:2], cap.b[:2])
    assert np.allclose(d, cap.radius, atol=1e-12)
    # a cylinder along z is a disc from above, its side a rectangle 2r x length
    cyl = Shape.cylinder([0.2, 0.1, 0.0], [0, 0, 1], 0.3, 0.8)
    rim = np.linalg.norm(shape_outline(cyl, (0, 1)) - [0.2, 0.1], axis=1)
    assert np.allclose(rim, 0.3 / np.cos(np.pi / 32))           # circumscribed
    side = shape_outline(cyl, (0, 2))
    assert np.allclose(side.min(axis=0), [0.2 - rim[0], -0.4])
    assert np.allclose(side.max(axis=0), [0.2 + rim[0], 0.4])


def test_halfspace_drawn_on_its_solid_side_and_plane_inside_the_scene():
    hs = PLANAR["halfspace"]
    solid, line = halfspace_polygon(hs, BOUNDS_2D)
    n = hs.normal[:2]
    assert np.all(solid @ n <= hs.offset + 1e-12)            # the solid side only
    assert np.allclose(line @ n, hs.offset)                  # the boundary
    assert np.allclose(np.sort(line[:, 0]), [BOUNDS_2D[0], BOUNDS_2D[1]])   # across the whole view
    # a floor seen from above (normal along the line of sight) is not a line
    assert halfspace_polygon(Shape.halfspace([0, 0, 0], [0, 0, 1]), BOUNDS_2D) == (None, None)
    fig = Figure()
    ax = fig.add_subplot(projection="3d")
    assert len(draw_shape_3d(ax, SPATIAL["halfspace"], BOUNDS_3D, annotate=False)) == 1
    P = halfspace_patch(SPATIAL["halfspace"], *BOUNDS_3D)    # the patch's vertices
    assert np.allclose(P @ SPATIAL["halfspace"].normal, SPATIAL["halfspace"].offset)
    assert np.all(P >= BOUNDS_3D[0] - 1e-12) and np.all(P <= BOUNDS_3D[1] + 1e-12)
    assert 3 <= len(P) <= 6
    on = np.hstack([np.isclose(P, BOUNDS_3D[0]), np.isclose(P, BOUNDS_3D[1])])   # (m, 6) faces
    assert np.all(on.any(axis=1))
    for i in range(len(P)):      # in order: each edge of the section lies on one face of the box
        assert np.any(on[i] & on[(i + 1) % len(P)]), i


# -- the task's obstacles: old Obstacle objects, Shapes, the scene extent ------------------
OLD = {"model": {"builtin": "two_link_planar"},
       "task": {"start": {"q": [0.5, -1.0]}, "goal": {"q": [1.0, -0.5]}, "duration": 1.0,
                "obstacles": [{"circle": {"center": [0.3, 1.2], "radius": 0.2}},
                              {"circle": {"center": [1.1, 0.2], "radius": 0.1}}]}}


def test_old_circle_obstacles_become_spheres_and_still_draw():
    prob = problem_from_dict(OLD, name="old")
    shapes = obstacle_shapes(prob.task)
    assert [(s.kind, s.name) for s in shapes] == [("sphere", "obstacle 1"), ("sphere", "obstacle 2")]
    assert np.allclose(shapes[0].center, [0.3, 1.2, 0.0]) and shapes[0].radius == 0.2
    fig = Figure()
    ax = fig.add_subplot()
    draw_scene_2d(ax, prob, prob.build_model(), BOUNDS_2D)
    assert len(ax.patches) == 2
    assert np.allclose(ax.patches[0].center, [0.3, 1.2]) and ax.patches[0].radius == 0.2
    pts = scene_points(prob, prob.build_model(), 2)
    assert np.allclose(pts.min(axis=1), [0.1, 0.1]) and np.allclose(pts.max(axis=1), [1.2, 1.4])
    # a spatial sphere obstacle (old schema) in a 3-D scene
    task3 = SimpleNamespace(obstacles=[SimpleNamespace(ball=SimpleNamespace(center=[0, 0, 1.0],
                                                                            radius=0.3))])
    fig = Figure()
    ax3 = fig.add_subplot(projection="3d")
    draw_scene_3d(ax3, SimpleNamespace(task=task3), None, BOUNDS_3D)
    assert len(ax3.collections) == 1
    with pytest.raises(TypeError, match=r"task.obstacles\[0\]"):
        obstacle_shapes(SimpleNamespace(obstacles=[object()]))


def _task_with(shapes):
    return SimpleNamespace(task=SimpleNamespace(obstacle_shapes=lambda: list(shapes),
                                                obstacles=["not used"], waypoints=[],
                                                contact=None))


def test_scene_extent_holds_a_box_and_ignores_a_halfspace():
    box = SPATIAL["box"]
    s = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1)
    corners = box.center[:, None] + R3 @ (box.half[:, None] * s)
    pts = scene_points(_task_with([box, SPATIAL["halfspace"]]), None, 3)
    assert np.allclose(pts.min(axis=1), corners.min(axis=1))
    assert np.allclose(pts.max(axis=1), corners.max(axis=1))
    # the planar rectangle: its four corners in the plane
    rect = PLANAR["box"]
    c2 = rect.center[:2, None] + rotation_2d(0.5)[:2, :2] @ (rect.half[:2, None] * np.array([[1, 1, -1, -1], [1, -1, -1, 1]]))
    pts2 = scene_points(_task_with([rect, PLANAR["halfspace"]]), None, 2)
    assert np.allclose(pts2.min(axis=1), c2.min(axis=1))
    assert np.allclose(pts2.max(axis=1), c2.max(axis=1))


def test_scene_draws_all_kinds_through_task_obstacle_shapes():
    prob = _task_with(PLANAR.values())
    fig = Figure()
    ax = fig.add_subplot()
    draw_scene_2d(ax, prob, None, BOUNDS_2D)
    assert len(ax.patches) == 5
    assert ax.get_legend_handles_labels()[1] == ["obstacle"]
    fig = Figure()
    ax3 = fig.add_subplot(projection="3d")
    draw_scene_3d(ax3, _task_with(SPATIAL.values()), None, BOUNDS_3D)
    assert len(ax3.collections) == 6                     # the cylinder: side and caps
    fig.savefig(io.BytesIO(), format="png", dpi=30)      # all of them render


# -- the arm's capsules --------------------------------------------------------------------
def _planar_collision():
    """Two capsules along the unit links of two_link_planar (z = 0)."""
    q = ca.SX.sym("q", 2)
    p1 = ca.vertcat(ca.cos(q[0]), ca.sin(q[0]), 0)
    p2 = p1 + ca.vertcat(ca.cos(q[0] + q[1]), ca.sin(q[0] + q[1]), 0)
    f = ca.Function("capsules", [q], [ca.horzcat(ca.DM.zeros(3, 1), p1), ca.horzcat(p1, p2)])
    return SimpleNamespace(capsules=f, radii=np.array([0.08, 0.05]))


def _spatial_arm():
    """A 3-joint arm (yaw, shoulder, elbow; 0.5 m links), its links as two capsules."""
    q, dq = ca.SX.sym("q", 3), ca.SX.sym("dq", 3)
    base = ca.DM([0, 0, 0.3])

    def dirn(a):
        return ca.vertcat(ca.cos(q[0]) * ca.cos(a), ca.sin(q[0]) * ca.cos(a), ca.sin(a))
    p1 = base + 0.5 * dirn(q[1])
    p2 = p1 + 0.5 * dirn(q[1] + q[2])
    m = Model("arm3", q, dq, ca.DM.eye(3), ca.DM.zeros(3), tip_expr=p2)
    m.link_points = ca.Function("lp", [q], [ca.horzcat(ca.DM.zeros(3, 1), base, p1, p2)])
    col = SimpleNamespace(capsules=ca.Function("caps", [q], [ca.horzcat(base, p1),
                                                             ca.horzcat(p1, p2)]),
                          radii=np.array([0.06, 0.04]))
    return m, col


def _trajs(nq, q0, q1, K=41):
    t = np.linspace(0, 1, K)
    q = np.asarray(q0)[:, None] + np.outer(np.subtract(q1, q0), t)
    return {"plan": Trajectory(t, q, np.tile(np.subtract(q1, q0)[:, None], (1, K)))}


def test_link_capsules_at_configurations():
    col = _planar_collision()
    q = np.array([[0.3, 1.0, -0.4], [-0.5, 0.2, 0.9]])
    A, B, r = link_capsules_at(col, q)
    assert A.shape == B.shape == (3, 3, 2) and np.allclose(r, [0.08, 0.05])
    for j in range(3):
        a, b = (np.asarray(x) for x in col.capsules(q[:, j]))
        assert np.allclose(A[j], a) and np.allclose(B[j], b)
    # a Python callable with planar (2, k) ends: lifted to z = 0
    py = SimpleNamespace(capsules=lambda qq: (np.zeros((2, 1)), np.array([[qq[0]], [qq[1]]])),
                         radii=[0.1])
    A2, B2, _ = link_capsules_at(py, q)
    assert np.allclose(B2[1, :, 0], [1.0, 0.2, 0.0])
    assert link_capsules_at(None, q) is None
    ext = capsule_extent_points(A[0], B[0], r)
    assert ext.shape == (3, 24)
    assert np.isclose(ext[0].max(), np.max(np.maximum(A[0, 0], B[0, 0]) + r))   # each its radius


def test_capsules_drawn_in_2d_and_3d():
    col = _planar_collision()
    A, B, r = link_capsules_at(col, np.array([[0.3], [0.6]]))
    fig = Figure()
    ax = fig.add_subplot()
    assert len(draw_link_capsules(ax, A[0], B[0], r)) == 2 and len(ax.patches) == 2
    d = _seg_dist(ax.patches[1].get_xy()[:-1], A[0, :2, 1], B[0, :2, 1])
    assert np.allclose(d, 0.05)                          # a stadium of the capsule's radius
    ax3 = fig.add_subplot(projection="3d")
    draw_link_capsules(ax3, A[0], B[0], r)
    assert len(ax3.collections) == 2


def test_points_per_meter_makes_a_line_as_thick_as_the_capsule():
    """Rendered: a horizontal line of width 2 r · points_per_meter covers 2 r in pixels."""
    fig = Figure(figsize=(4, 4), dpi=100)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(0, 2)
    ax.set_ylim(0, 2)
    ax.axis("off")
    r = 0.1
    canvas.draw()
    ax.plot([0.5, 1.5], [1.0, 1.0], color="k", lw=2 * r * points_per_meter(ax),
            solid_capstyle="butt")
    canvas.draw()
    img = np.asarray(canvas.buffer_rgba())[..., 0]
    dark = np.count_nonzero(img[:, 200] < 128)          # one pixel column through the line
    assert abs(dark - 2 * r / 2.0 * 400) <= 2             # 20 px of the 400 for 2 m


def test_ee_path_and_animation_show_the_capsules(tmp_path):
    model = wb.build_model({"builtin": "two_link_planar"})
    col = _planar_collision()
    trajs = _trajs(2, [0.3, 0.6], [1.2, -0.4])
    prob = _task_with(PLANAR.values())
    fig = plots.ee_path(trajs, model, problem=prob, collision=col)
    ax = fig.axes[0]
    assert len(ax.patches) == 5 + 2 * 2                  # obstacles, capsules at start and end
    assert "link capsules" in ax.get_legend_handles_labels()[1]
    fig.savefig(io.BytesIO(), format="png", dpi=30)
    arm, col3 = _spatial_arm()
    trajs3 = _trajs(3, [0.2, 0.3, 0.5], [1.0, 0.8, -0.3])
    fig = plots.ee_path(trajs3, arm, problem=_task_with(SPATIAL.values()), collision=col3)
    assert len(fig.axes[0].collections) >= 6 + 4 and len(fig.axes[1].patches) >= 4
    for m, c, tr, p in ((model, col, trajs, prob), (arm, col3, trajs3, None)):
        path = write_gif(tmp_path / "a.gif", tr, m, problem=p, collision=c, max_frames=6,
                         size_px=240)
        with Image.open(path) as im:
            assert 2 <= im.n_frames <= 6


# -- the clearance plot --------------------------------------------------------------------
def _series():
    t = np.linspace(0.0, 2.0, 201)
    return {("link4", "shelf"): (t, 0.05 + 0.1 * (t - 1.2) ** 2),
            ("hand", "box"): (t, -0.01 + 0.2 * (t - 0.5) ** 2),
            ("link2", "link6"): (t, 0.2 + 0.02 * np.sin(3 * t))}


def test_plot_clearance_lines_margin_minima_and_penetration():
    series = _series()
    fig = Figure()
    ax = fig.add_subplot()
    minima = plot_clearance(ax, series, 0.02, title="clearance")
    lines = ax.get_lines()
    assert len(lines) == len(series) + 1
    assert [ln.get_label() for ln in lines[:3]] == ["link4 – shelf", "hand – box", "link2 – link6"]
    margin = lines[-1]
    assert margin.get_linestyle() == "--" and np.allclose(margin.get_ydata(), 0.02)
    marks = [c for c in ax.collections if isinstance(c, PathCollection)]
    assert len(marks) == 3
    for mark, ((a, b), (t, d)) in zip(marks, series.items()):
        k = int(np.argmin(d))
        assert np.allclose(mark.get_offsets()[0], [t[k], d[k]])
        assert minima[(a, b)] == (t[k], d[k])
    assert minima[("link4", "shelf")][0] == pytest.approx(1.2)
    assert minima[("hand", "box")] == pytest.approx((0.5, -0.01))
    # the penetration shaded: the hand–box dip below zero, and only there
    fills = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert len(fills) == 1
    v = np.vstack([p.vertices for p in fills[0].get_paths()])
    assert v[:, 0].min() == pytest.approx(0.5 - np.sqrt(0.05), abs=1e-3)   # linear between samples
    assert v[:, 1].max() <= 1e-12 and v[:, 1].min() == pytest.approx(-0.01)
    assert ax.get_ylim()[0] < -0.01


def test_clearance_figure_and_the_report_plot():
    fig = clearance_figure(_series(), 0.0)
    assert isinstance(fig, Figure) and len(fig.axes[0].get_lines()) == 4
    fig.savefig(io.BytesIO(), format="png", dpi=30)
    clear = {k: v for k, v in _series().items() if k != ("hand", "box")}
    fig = Figure()
    ax = fig.add_subplot()
    plot_clearance(ax, clear, 0.01)
    assert len(ax.collections) == 2                    # minima only: nothing below zero
    assert clearance({}, None) is None and clearance({}, None, clearance={}) is None
    # an exact Clearance's shape: series(n) gives distances only, t the sample times
    t = _series()[("hand", "box")][0]
    obj = SimpleNamespace(t=t, series=lambda n=3: {k: d for k, (_, d) in
                                                   list(_series().items())[:n]})
    prob = SimpleNamespace(checks=SimpleNamespace(min_clearance=0.03), name="p")
    fig = clearance({}, None, clearance=obj, problem=prob, n_pairs=2)
    lines = fig.axes[0].get_lines()
    assert len(lines) == 3 and np.allclose(lines[-1].get_ydata(), 0.03)
    assert np.array_equal(lines[1].get_xdata(), t)
    obj.margin = 0.005                                  # the margin the Clearance was asked for
    fig = clearance({}, None, clearance=obj, problem=prob)
    assert np.allclose(fig.axes[0].get_lines()[-1].get_ydata(), 0.005)
    with pytest.raises(ValueError, match="link4 – shelf"):
        plot_clearance(ax, {("link4", "shelf"): (np.zeros(3), np.zeros(4))}, 0.0)
