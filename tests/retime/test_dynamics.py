"""The model's Functions along a path (workbench.retime.dynamics) and the vectorised back
ends under them: numpy rows and compiled batches equal CasADi's own evaluation; the one-pass
piecewise-polynomial evaluation equals the path followed by the inverse dynamics."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import workbench as wb
from workbench.problem import problem_from_dict

ROOT = Path(__file__).resolve().parents[2]


from support import two_link  # noqa: E402  (the shared two-link waypoint problem)


def test_numpy_evaluator_matches_casadi():
    rng = np.random.default_rng(2)
    from workbench.retime.dynamics import path_dynamics_function
    from workbench.compute.numpy_source import vectorize
    model = wb.build_model({"urdf": str(ROOT / "robots" / "panda.urdf"), "tip": "panda_hand_tcp",
                            "lock": {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}})
    X = [rng.normal(size=(7, 50)) for _ in range(3)] + [rng.normal(size=(3, 50))]
    fn = path_dynamics_function(model)
    ref = fn(*X)
    got = vectorize(fn)(*X)
    for a, b in zip(got, ref):
        assert np.allclose(a, np.asarray(b), rtol=1e-12, atol=1e-12)


def test_compiled_batch_matches_casadi():
    from workbench.compute import codegen
    from workbench.retime.dynamics import path_dynamics_function
    if codegen.compiler() is None:
        pytest.skip("no C compiler")
    rng = np.random.default_rng(3)
    model = wb.build_model({"urdf": str(ROOT / "robots" / "panda.urdf"), "tip": "panda_hand_tcp",
                            "lock": {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}})
    fn = path_dynamics_function(model)
    g = codegen.batched(fn)
    assert g is not None
    X = [rng.normal(size=(7, 40)) for _ in range(3)] + [rng.normal(size=3)]   # f: one column
    ref = fn(*X[:3], np.repeat(X[3][:, None], 40, axis=1))
    got = g(*X)
    for a, b in zip(got, ref):
        assert a.shape == (7, 40)
        assert np.allclose(a, np.asarray(b), rtol=1e-12, atol=1e-11)
    with pytest.raises(ValueError, match="input 1"):
        g(X[0], X[1][:, :5], X[2], X[3])


@pytest.mark.parametrize("which", ["two_link", "panda"])
def test_spline_pass_equals_path_then_inverse_dynamics(which):
    """The one-pass spline evaluation (coefficients -> q, q̇, q̈, τ) equals scipy's spline
    derivatives followed by the inverse dynamics."""
    from workbench.retime.dynamics import eval_piecewise_motion, eval_tau_gen
    from workbench.retime.path import waypoint_path
    from workbench.retime.timelaw import joint_motion
    if which == "two_link":
        p = two_link()
    else:
        p = problem_from_dict({
            "model": {"urdf": str(ROOT / "robots" / "panda.urdf"), "tip": "panda_hand_tcp",
                      "lock": {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}},
            "task": {"start": {"q": [0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8]},
                     "goal": {"q": [1.5, 0.3, 0.5, -1.2, 0.6, 2.2, -0.3]}, "duration": 2.0,
                     "waypoints": [{"t": 1.0, "q": [0.8, 0.2, 0.2, -1.8, 0.3, 1.8, 0.2]}]},
            "retime": {"path": "waypoints"}})
    model = p.build_model()
    path = waypoint_path(p, model)
    rng = np.random.default_rng(5)
    s = np.sort(rng.uniform(path.s0 - 0.05, path.s1 + 0.05, 300))    # past the ends too
    sd, sdd = rng.uniform(0, 2, 300), rng.normal(size=300)
    q, dq, ddq, _ = joint_motion(path, s, sd, sdd)
    tau = eval_tau_gen(model, q, dq, ddq)
    got = eval_piecewise_motion(model, *path.pieces(s), sd, sdd)
    for a, b in zip(got, (q, dq, ddq, tau)):
        assert np.allclose(a, b, rtol=1e-12, atol=1e-10)


def test_without_a_compiler_the_stage_uses_numpy_rows(tmp_path, monkeypatch):
    from workbench.compute import codegen
    from workbench.retime.dynamics import fast_rows, path_dynamics_function
    monkeypatch.setenv("WORKBENCH_CACHE", str(tmp_path))
    monkeypatch.setattr(codegen, "compiler", lambda: "/bin/false")
    model = wb.build_model({"urdf": str(ROOT / "robots" / "panda.urdf"), "tip": "panda_hand_tcp",
                            "lock": {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}})
    fn = path_dynamics_function(model)
    g = fast_rows(fn)                       # the build fails quietly: numpy rows instead
    X = [np.random.default_rng(4).normal(size=(7, 30)) for _ in range(3)] + [np.zeros((3, 30))]
    for a, b in zip(g(*X), fn(*X)):
        assert np.allclose(a, np.asarray(b), rtol=1e-12, atol=1e-11)
    assert not list(tmp_path.rglob("*.so"))


def test_compiled_batch_reads_any_layout_and_writes_rows():
    """Inputs of any float64 layout (row-major, column-major, strided views, one column for
    all); outputs row-major, one-row outputs included."""
    import casadi as ca

    from workbench.compute import codegen
    if codegen.compiler() is None:
        pytest.skip("no C compiler")
    x, y = ca.SX.sym("x", 3), ca.SX.sym("y", 2)
    fn = ca.Function("layouts", [x, y], [ca.vertcat(x[0] * y[1], ca.sin(x[2])), ca.sumsqr(x) + y[0]])
    g = codegen.batched(fn)
    rng = np.random.default_rng(9)
    X = rng.normal(size=(3, 50))
    Y = rng.normal(size=(2, 50))
    ref = [np.asarray(o) for o in fn(X, Y)]
    for xin, yin in ((X, Y), (np.asfortranarray(X), Y), (rng.normal(size=(50, 3)).T, Y[:, 0]),
                     (np.vstack([X, X])[::2][:3], Y)):
        r0, r1 = (np.asarray(o) for o in fn(xin, np.broadcast_to(np.reshape(yin, (2, -1)), (2, 50))))
        a, b = g(xin, yin)
        assert a.shape == (2, 50) and b.shape == (1, 50) and a.flags.c_contiguous
        assert np.allclose(a, r0, rtol=1e-13) and np.allclose(b, r1, rtol=1e-13)
    assert np.allclose(g(X, Y)[1], ref[1])


@pytest.mark.parametrize("method", ["trapezoidal", "hermite_simpson", "radau"])
def test_planned_path_pieces_equal_the_plan_interpolant(method, problems_dir):
    """A trapezoidal or Hermite-Simpson plan as polynomial pieces gives the plan's own q
    (its position interpolant), p' and p'' its derivatives (one curve: not the plan's
    separate q̇, q̈ interpolants), equal to the plan's q̇ at the knots, and their inverse
    dynamics; Radau's are not cubics: None."""
    from workbench.plan import plan
    from workbench.retime.dynamics import eval_piecewise_motion, eval_tau_gen
    from workbench.retime.path import TrajectoryPath
    p = wb.load_problem(problems_dir / "two_link_swingup.yaml",
                        overrides={"plan.method": method, "plan.intervals": 15})
    pl = plan(p)
    path = TrajectoryPath(pl.trajectory)
    rng = np.random.default_rng(6)
    s = np.sort(rng.uniform(path.s0, path.s1, 200))
    got = path.pieces(s)
    if method == "radau":
        assert got is None
        return
    model = p.build_model()
    sd, sdd = rng.uniform(0, 2, 200), rng.normal(size=200)
    smp = pl.trajectory.sample(s)                     # the plan's dense interpolant itself
    P, dP, ddP = path.derivs(s)
    assert np.allclose(P, smp.q, rtol=1e-11, atol=1e-11)
    tk = pl.trajectory.t
    assert np.allclose(path.derivs(tk)[1], pl.trajectory.dq, rtol=1e-9, atol=1e-9)
    q, dq, ddq = P, dP * sd, dP * sdd + ddP * sd**2
    ref = (q, dq, ddq, eval_tau_gen(model, q, dq, ddq))
    for a, b in zip(eval_piecewise_motion(model, *got, sd, sdd), ref):
        assert np.allclose(a, b, rtol=1e-11, atol=1e-10)


@pytest.mark.parametrize("method", ["trapezoidal", "hermite_simpson"])
def test_planned_path_is_one_curve(method, problems_dir):
    """p' is the derivative of p and p'' that of p' (central differences, to round-off),
    on a planned path: the retimed velocity is the change of the retimed position."""
    from workbench.plan import plan
    from workbench.retime.path import TrajectoryPath
    p = wb.load_problem(problems_dir / "two_link_swingup.yaml",
                        overrides={"plan.method": method, "plan.intervals": 15})
    pl = plan(p)
    path = TrajectoryPath(pl.trajectory)
    tk = pl.trajectory.t
    h = 1e-6 * (path.s1 - path.s0)
    # inside the pieces (p'' jumps at the knots: keep clear of them by more than h)
    s = np.sort(np.concatenate([tk[:-1] + f * np.diff(tk) for f in (0.13, 0.37, 0.5, 0.81)]))
    P, dP, ddP = path.derivs(s)
    fd1 = (path.derivs(s + h)[0] - path.derivs(s - h)[0]) / (2 * h)
    fd2 = (path.derivs(s + h)[1] - path.derivs(s - h)[1]) / (2 * h)
    assert np.max(np.abs(fd1 - dP)) <= 1e-6 * (1 + np.max(np.abs(dP)))
    assert np.max(np.abs(fd2 - ddP)) <= 1e-6 * (1 + np.max(np.abs(ddP)))
    # the plan's own q̇ interpolant is another polynomial: it is not what the path uses
    if method == "hermite_simpson":
        assert np.max(np.abs(pl.trajectory.sample(s).dq - dP)) > 1e-6
    assert np.allclose(path.velocity(s), dP, rtol=0, atol=1e-12)


def test_compiled_batch_picks_table_columns_per_point():
    import casadi as ca

    from workbench.compute import codegen
    if codegen.compiler() is None:
        pytest.skip("no C compiler")
    x = ca.SX.sym("x", 3)
    fn = ca.Function("picks", [x, ca.SX.sym("y")], [ca.vertcat(x[0] * x[2], ca.cos(x[1]))])
    g = codegen.batched(fn)
    rng = np.random.default_rng(10)
    table = rng.normal(size=(7, 3))                   # 7 pieces, row-major: (3, 7) view
    idx = rng.integers(0, 7, size=40)
    y = rng.normal(size=(1, 40))
    (got,) = g(codegen.Picked(table.T, idx), y)
    (ref,) = g(table.T[:, idx], y)
    assert np.array_equal(got, ref)
    assert np.allclose(ref, np.asarray(fn(table.T[:, idx], y)), rtol=1e-14)
    with pytest.raises(ValueError, match="out of range"):
        g(codegen.Picked(table.T, np.append(idx, 7)[1:]), y)
