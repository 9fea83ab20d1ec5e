"""The exact check that scales (workbench/collision/exact.py): the branch and bound over the
samples never reports more clearance than coal measures on every sample (meshes and
primitives, random smooth motions), its motion bound holds, and it measures a small part of
the samples."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from workbench.collision import ExactScene, Shape, collision_model
from workbench.collision.exact import ABS_TOL, POLISH, REL_TOL
from workbench.collision.geometry import pin_configuration
from workbench.models.urdf import load_urdf

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data" / "collision"
PANDA_LOCK = {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}
ARM_OBSTACLES = [Shape.sphere([0.25, 0.1, 0.7], 0.08, name="ball"),
                 Shape.box([-0.3, 0.2, 0.5], [0.1, 0.4, 0.05],
                           R=pin.rpy.rpyToMatrix(0.3, 0.1, 0.5), name="shelf"),
                 Shape.cylinder([0.0, -0.35, 0.4], [1, 0, 1], 0.05, 0.3, name="post"),
                 Shape.halfspace([0, 0, 0.02], [0, 0, 1], name="floor")]
PANDA_OBSTACLES = [Shape.box([0.5, 0.0, 0.2], [0.2, 0.015, 0.2], name="divider"),
                   Shape.box([0.38, -0.48, 0.07], [0.14, 0.01, 0.07], name="wall"),
                   Shape.halfspace([0, 0, 0], [0, 0, 1], name="table")]


def _arm():
    m = load_urdf(DATA / "arm.urdf", tip="tcp", base="mount")
    cm = collision_model(m, {"package_dirs": ["pkgs"]}, problem_dir=DATA)
    return m, cm, ARM_OBSTACLES


def _panda():
    m = load_urdf(ROOT / "robots" / "panda.urdf", "panda_hand_tcp", lock=PANDA_LOCK)
    cm = collision_model(m, {})
    if not any(pc.kind == "mesh" for lk in cm.links for pc in lk.exact):
        pytest.skip("the Panda's collision meshes are not installed")
    return m, cm, PANDA_OBSTACLES


def _motion(nq, n, seed, lo=-1.2, hi=1.2, knots=4):
    """A smooth random motion: a cubic through ``knots`` random configurations."""
    from scipy.interpolate import CubicSpline
    rng = np.random.default_rng(seed)
    K = rng.uniform(lo, hi, (knots, nq))
    t = np.linspace(0.0, 2.0, n)
    return t, CubicSpline(np.linspace(0, 2, knots), K, bc_type="clamped")(t).T


def _brute(m, cm, obstacles, t, Q):
    """{(a, b): coal's distance on every sample} from a fresh scene."""
    sc = ExactScene(cm, obstacles, m)
    c = sc.clearance(t, Q, rel_tol=0.0)
    return {k: d for k, (_, d) in c.series(n=len(c.pairs), points=0).items()}


@pytest.mark.parametrize("which, seed, n", [("arm", 0, 300), ("arm", 1, 300),
                                            ("panda", 2, 120), ("panda", 3, 120)])
def test_never_more_clearance_than_coal_on_every_sample(which, seed, n):
    m, cm, obstacles = _arm() if which == "arm" else _panda()
    t, Q = _motion(m.nq, n, seed)
    brute = _brute(m, cm, obstacles, t, Q)
    margin = 0.01
    exact = ExactScene(cm, obstacles, m).clearance(t, Q, margin, rel_tol=0.0)
    loose = ExactScene(cm, obstacles, m).clearance(t, Q, margin)
    kinds = {pc.kind for lk in cm.links for pc in lk.exact}
    assert "mesh" in kinds
    for c, rel in ((exact, 0.0), (loose, REL_TOL)):
        assert c.complete
        for p in c.pairs:
            ref = float(brute[(p.a, p.b)].min())
            # conservative: never above coal's minimum over every sample
            assert p.d_min <= ref + 1e-9, (p.a, p.b)
            # the verdict against the margin is coal's
            assert (p.d_min >= margin - 1e-9) == (ref >= margin - 1e-9), (p.a, p.b)
            # and at most the tolerance below it (exact at the margin)
            gap = abs(ref - margin)
            slack = min(0.5 * gap, max(ABS_TOL, rel * gap)) if rel else 0.0
            assert p.d_min >= ref - slack - 2e-6, (p.a, p.b, p.d_min, ref)
            if p.exact:
                assert p.found == pytest.approx(brute[(p.a, p.b)][p.k_at], abs=1e-12)
        for p in sorted(loose.pairs, key=lambda p: p.d_min)[:POLISH]:   # the closest: coal's
            assert p.exact and p.d_min == pytest.approx(float(brute[(p.a, p.b)].min()), abs=2e-6)
        for p in exact.pairs:              # rel_tol = 0: coal's own minimum
            assert p.d_min == pytest.approx(float(brute[(p.a, p.b)].min()), abs=2e-6)


def test_motion_bound_holds_for_every_vertex():
    """A piece's points move at most sum_j |q'_j - q_j| W_j between two configurations."""
    m, cm, _ = _arm()
    sc = ExactScene(cm, ARM_OBSTACLES, m)
    W = sc._piece_weights()
    assert W is not None and np.all(np.isfinite(W))
    rng = np.random.default_rng(5)
    pm, data = sc.pm, sc.pm.createData()

    def points(q):
        pin.forwardKinematics(pm, data, pin_configuration(pm, q))
        out = []
        for gi, (li, pc) in enumerate(sc.pieces):
            body = cm.links[li].body + 1
            M = data.oMi[body] if body > 0 else pin.SE3.Identity()
            if pc.kind == "mesh":
                V = np.array(pc.mesh.vertices(), float).reshape(-1, 3)
            else:
                from workbench.collision.exact import _enclosure
                a, b, _ = _enclosure(pc)
                V = np.vstack([pc.R.T @ (a - pc.p), pc.R.T @ (b - pc.p)])
            X = (pc.R @ V.T).T + pc.p
            out.append(np.asarray(M.rotation) @ X.T + np.asarray(M.translation)[:, None])
        return out

    for _ in range(20):
        q = rng.uniform(-3, 3, m.nq)
        q2 = q + rng.normal(0, 0.3, m.nq)
        P1, P2 = points(q), points(q2)
        for gi in range(len(sc.pieces)):
            moved = np.linalg.norm(P2[gi] - P1[gi], axis=0).max()
            assert moved <= np.abs(q2 - q) @ W[gi] + 1e-12


def test_a_fine_motion_is_measured_on_few_samples():
    """2000 samples of a smooth Panda motion (through the table: pairs in contact are
    measured on every sample near their minimum): a few percent of the samples x shape pairs
    go to coal (every sample of a pair whose capsule bound does not change with q went
    before: the base on the table, a link turning about its own axis)."""
    m, cm, obstacles = _panda()
    t, Q = _motion(m.nq, 2000, 7, lo=-0.8, hi=0.8)
    sc = ExactScene(cm, obstacles, m)
    c = sc.clearance(t, Q, 0.01)
    total = len(sc.shape_pairs) * t.size
    assert c.complete
    assert c.queries < 0.06 * total, (c.queries, total)
    assert c.queries + c.hull_queries < 0.30 * total
    # the base on the table: one pair, constant: a handful of queries at most
    (base,) = [p for p in c.pairs if (p.a, p.b) == ("panda_link0", "table")]
    rows = [r for r, g in enumerate(sc._group_of) if sc.groups[g][:2] == ("panda_link0", "table")]
    assert np.count_nonzero(~np.isnan(sc._D[rows])) <= 20
    assert base.exact


def test_a_prior_motion_bounds_a_close_one_and_stays_conservative():
    """A tracked-like motion (the reference plus a small deviation, other sample times)
    measured with the reference's Clearance as its prior: fewer queries, and still never
    more clearance than coal finds on every sample."""
    m, cm, obstacles = _arm()
    t, Q = _motion(m.nq, 400, 11, lo=-1.0, hi=1.0)
    sc = ExactScene(cm, obstacles, m)
    ref = sc.clearance(t, Q, 0.01)
    t2 = np.linspace(0.0, 2.0, 450)
    rng = np.random.default_rng(3)
    Q2 = np.vstack([np.interp(t2, t, Q[i]) for i in range(m.nq)]) \
        + 1e-4 * rng.standard_normal((m.nq, t2.size))
    with_prior = sc.clearance(t2, Q2, 0.01, prior=ref)
    alone = ExactScene(cm, obstacles, m).clearance(t2, Q2, 0.01)
    assert with_prior.queries + with_prior.hull_queries < alone.queries + alone.hull_queries
    brute = _brute(m, cm, obstacles, t2, Q2)
    for p in with_prior.pairs:
        r = float(brute[(p.a, p.b)].min())
        assert p.d_min <= r + 1e-9, (p.a, p.b)
        assert (p.d_min >= 0.01 - 1e-9) == (r >= 0.01 - 1e-9)
