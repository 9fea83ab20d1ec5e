"""workbench.collision.distance against coal on random poses (fixed seeds): exact kinds
(sphere, capsule, halfspace, box, capsule pairs) to 1e-9 when separated, the cylinder cover
conservative and within its stated bound, the SX rows equal to the numbers, and gradients
that push a capsule out of an obstacle."""
from __future__ import annotations

import casadi as ca
import coal
import numpy as np
import pytest

from workbench.collision import distance as D
from workbench.collision.shapes import Shape, rotation_2d

RNG_SEED = 1701


# -- coal oracle ----------------------------------------------------------------------------
def _tf(R=np.eye(3), p=np.zeros(3)):
    return coal.Transform3s(np.asarray(R, float), np.asarray(p, float))


def _frame(z):
    """A rotation whose third column is the unit vector z (np.cross is slow on 3-vectors)."""
    x = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = x - (x @ z) * z
    x /= np.sqrt(x @ x)
    y = np.array([z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2],
                  z[0] * x[1] - z[1] * x[0]])
    return np.column_stack([x, y, z])


def _coal_link(a, b, r):
    a, b = np.asarray(a, float), np.asarray(b, float)
    L = np.sqrt((b - a) @ (b - a))
    if L < 1e-12:
        return coal.Sphere(r), _tf(p=a)
    return coal.Capsule(r, L), _tf(_frame((b - a) / L), 0.5 * (a + b))


def _coal_shape(s: Shape):
    if s.kind == "sphere":
        return coal.Sphere(s.radius), _tf(p=s.center)
    if s.kind == "box":
        return coal.Box(*(2 * s.half)), _tf(s.R, s.center)
    if s.kind == "cylinder":
        return coal.Cylinder(s.radius, s.length), _tf(s.R, s.center)
    if s.kind == "capsule":
        return _coal_link(s.a, s.b, s.radius)
    return coal.Halfspace(s.normal, s.offset), _tf()


def coal_distance(a, b, r, s: Shape) -> float:
    o1, t1 = _coal_link(a, b, r)
    o2, t2 = _coal_shape(s)
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    req.gjk_tolerance = req.epa_tolerance = 1e-12      # GJK pairs (box, cylinder) to 1e-12
    req.gjk_max_iterations = req.epa_max_iterations = 1000
    coal.distance(o1, t1, o2, t2, req, res)
    if res.min_distance > -1e3:
        return res.min_distance
    res = coal.DistanceResult()                        # EPA gave up at that tolerance
    coal.distance(o1, t1, o2, t2, coal.DistanceRequest(), res)
    assert res.min_distance > -1e3
    return res.min_distance


# -- random poses ---------------------------------------------------------------------------
def _rot(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def _links(rng, n, spread=1.5, max_len=0.8, points=0.15):
    """n random link capsules near the origin; a fraction of them spheres (a = b)."""
    a = rng.uniform(-spread, spread, (n, 3))
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    L = rng.uniform(0.0, max_len, n)
    L[rng.uniform(size=n) < points] = 0.0
    r = rng.uniform(0.01, 0.15, n)
    return a, a + L[:, None] * u, r


def _shape(kind, rng):
    if kind == "sphere":
        return Shape.sphere(rng.uniform(-0.3, 0.3, 3), rng.uniform(0.05, 0.5))
    if kind == "box":
        return Shape.box(rng.uniform(-0.3, 0.3, 3), rng.uniform(0.1, 1.0, 3), R=_rot(rng))
    if kind == "cylinder":
        return Shape.cylinder(rng.uniform(-0.3, 0.3, 3), rng.normal(size=3),
                              rng.uniform(0.05, 0.5), rng.uniform(0.1, 1.0))
    if kind == "capsule":
        a = rng.uniform(-0.5, 0.5, 3)
        return Shape.capsule(a, a + rng.uniform(-0.6, 0.6, 3), rng.uniform(0.02, 0.3))
    return Shape.halfspace(rng.uniform(-0.5, 0.5, 3), rng.normal(size=3))


def _cases(kind, n, seed, spread=1.5):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        s = _shape(kind, rng)
        a, b, r = _links(rng, 1, spread=spread)
        out.append((a[0], b[0], float(r[0]), s))
    return out


# -- exact kinds ----------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["sphere", "capsule", "halfspace", "box"])
def test_exact_kinds_match_coal_when_separated(kind):
    cases = _cases(kind, 300, RNG_SEED)
    ours = np.array([D.distance(a, b, r, s) for a, b, r, s in cases])
    true = np.array([coal_distance(a, b, r, s) for a, b, r, s in cases])
    sep = true > 1e-6
    assert sep.sum() > 100
    assert np.max(np.abs(ours[sep] - true[sep])) <= 1e-9
    # overlap: the sign always
    assert np.all(ours[~sep & (true < -1e-6)] < 0)
    if kind == "box":   # an axis that meets the box: below -r (the chord midpoint's depth)
        near = _cases(kind, 100, RNG_SEED + 9, spread=0.5)
        axis = np.array([coal_distance(a, b, 0.0, s) for a, b, r, s in near])
        ours = np.array([D.distance(a, b, r, s) + r for a, b, r, s in near])
        assert (axis < -1e-6).sum() > 20
        assert np.all(ours[axis < -1e-6] < 0)


def test_overlap_values_where_coal_depth_is_exact():
    rng = np.random.default_rng(RNG_SEED + 1)
    n_checked = {"sphere": 0, "halfspace": 0, "capsule": 0, "box": 0}
    for _ in range(150):
        # sphere link vs sphere, any link vs halfspace: penetration depth exact
        c = Shape.sphere(rng.uniform(-0.2, 0.2, 3), rng.uniform(0.1, 0.4))
        p = c.center + rng.uniform(-0.3, 0.3, 3)
        r = rng.uniform(0.02, 0.2)
        t = coal_distance(p, p, r, c)
        if t < -1e-6:
            assert D.distance(p, p, r, c) == pytest.approx(t, abs=1e-9)
            n_checked["sphere"] += 1
        h = _shape("halfspace", rng)
        a, b, r = _links(rng, 1, spread=0.6)
        t = coal_distance(a[0], b[0], r[0], h)
        if t < -1e-6:
            assert D.distance(a[0], b[0], r[0], h) == pytest.approx(t, abs=1e-9)
            n_checked["halfspace"] += 1
        # two capsules whose axes stay apart but whose hulls overlap
        s = _shape("capsule", rng)
        a, b, r = _links(rng, 1, spread=0.6)
        a, b, r = a[0], b[0], float(r[0])
        axes = D.capsule_distance(a, b, 0.0, s.a, s.b, 0.0)
        t = coal_distance(a, b, r, s)
        if t < -1e-6 and axes > 1e-3:
            assert D.distance(a, b, r, s) == pytest.approx(t, abs=1e-7)
            n_checked["capsule"] += 1
        # a capsule into a box whose axis stays outside: minus the depth (coal's EPA)
        s = _shape("box", rng)
        a, b, r = _links(rng, 1, spread=1.0)
        a, b, r = a[0], b[0], 3 * float(r[0])
        axis = D.distance(a, b, 0.0, s)
        t = coal_distance(a, b, r, s)
        if t < -1e-6 and axis > 1e-3:
            assert D.distance(a, b, r, s) == pytest.approx(t, abs=1e-6)
            n_checked["box"] += 1
    assert min(n_checked.values()) >= 10, n_checked


def test_capsule_pair_matches_coal_and_rows():
    rng = np.random.default_rng(RNG_SEED + 2)
    a1, b1, r1 = _links(rng, 120, spread=0.6)
    a2, b2, r2 = _links(rng, 120, spread=0.6)
    for i in range(120):
        d = D.capsule_distance(a1[i], b1[i], r1[i], a2[i], b2[i], r2[i])
        t = coal_distance(a1[i], b1[i], r1[i], Shape.capsule(a2[i], b2[i], r2[i]))
        if t > 1e-6:
            assert abs(d - t) <= 1e-9
        elif t < -1e-6:
            assert d < 0
        for margin in (0.0, 0.05):
            g, lb = D.capsule_rows(a1[i], b1[i], r1[i], a2[i], b2[i], r2[i], margin)
            if abs(d - margin) > 1e-9:
                assert bool(np.all(np.asarray(g).ravel() >= lb)) == (d >= margin)


def test_parallel_and_degenerate_segments():
    # parallel axes, overlapping in projection and not; a point; two points; crossing axes
    x, y = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    cases = [((0, 0, 0), (1, 0, 0), 0.3 * y, 0.3 * y + 2 * x, 0.3),
             ((0, 0, 0), (1, 0, 0), 2 * x + 0.3 * y, 3 * x + 0.3 * y, np.hypot(1, 0.3)),
             ((0, 0, 0), (1, 0, 0), (0.5, 0.4, 0), (0.5, 0.4, 0), 0.4),
             ((0, 0, 0), (0, 0, 0), (0, 0.5, 0), (0, 0.5, 0), 0.5),
             ((0, 0, 0), (0, 0, 0), (-1, 0.5, 0), (1, 0.5, 0), 0.5),
             ((-1, 0, 0), (1, 0, 0), (0, -1, 0), (0, 1, 0), 0.0)]
    for a1, b1, a2, b2, want in cases:
        d = D.capsule_distance(np.array(a1, float), np.array(b1, float), 0.0,
                               np.array(a2, float), np.array(b2, float), 0.0)
        assert d == pytest.approx(want, abs=1e-12)


def _segment_distance_ld(a1, b1, a2, b2):
    """Oracle: min over s of the point-segment distance (convex in s), ternary search in
    long double."""
    a1, b1, a2, b2 = (np.asarray(x, dtype=np.longdouble) for x in (a1, b1, a2, b2))
    d = b2 - a2

    def f(s):
        p = a1 + s * (b1 - a1)
        t = np.clip(np.dot(p - a2, d) / np.dot(d, d), 0, 1)
        e = p - a2 - t * d
        return np.sqrt(np.dot(e, e))

    lo, hi = np.longdouble(0), np.longdouble(1)
    for _ in range(110):
        m1, m2 = lo + (hi - lo) / 3, hi - (hi - lo) / 3
        lo, hi = (lo, m2) if f(m1) < f(m2) else (m1, hi)
    return float(min(f(lo), f(np.longdouble(0)), f(np.longdouble(1))))


def test_nearly_parallel_capsules():
    """The parallel branch (angle < 1e-7): exact where the axes stay apart, and off by at
    most angle x length where they also cross."""
    rng = np.random.default_rng(RNG_SEED + 11)
    for th in (1e-6, 3e-8, 1e-9):
        for off in (1e-3, 0.0):
            for _ in range(5):
                u = rng.normal(size=3)
                u /= np.linalg.norm(u)
                v = rng.normal(size=3)
                v -= (v @ u) * u
                v /= np.linalg.norm(v)
                u2, n = np.cos(th) * u + np.sin(th) * v, np.cross(u, v)
                c = rng.uniform(-1, 1, 3)
                s1, s2, t1, t2 = rng.uniform(0.05, 1, 4)
                a1, b1 = c - s1 * u, c + s2 * u
                a2, b2 = c + off * n - t1 * u2, c + off * n + t2 * u2
                d = D.capsule_distance(a1, b1, 0.0, a2, b2, 0.0)
                true = _segment_distance_ld(a1, b1, a2, b2)
                assert d >= true - 1e-15
                assert d - true <= (1e-12 if off else th * (s1 + s2) + 1e-15)


# -- conservative kinds ---------------------------------------------------------------------
def test_cylinder_cover_is_conservative_and_within_its_bound():
    kind = "cylinder"
    cases = _cases(kind, 300, RNG_SEED + 3, spread=0.7)
    ours = np.array([D.distance(a, b, r, s) for a, b, r, s in cases])
    true = np.array([coal_distance(a, b, r, s) for a, b, r, s in cases])
    bound = np.array([D.cover_bound(np.linalg.norm(b - a), r, kind=kind)
                      for a, b, r, s in cases])
    sep = true > 1e-6
    assert sep.sum() > 100 and (true < -1e-6).sum() > 40
    assert np.all(ours[sep] <= true[sep] + 1e-9)
    assert np.all(true[sep] - ours[sep] <= bound[sep] + 1e-9)
    assert np.all(ours[true < 1e-9] < 0)           # never clearance that is not there
    # a sphere link is exact up to the smoothing outside, and inside (coal's sphere-cylinder
    # depth is not exact: there, an analytic depth)
    pts = [(a, r, s) for a, b, r, s in cases]
    ours_p = np.array([D.distance(a, a, r, s) for a, r, s in pts])
    true_p = np.array([coal_distance(a, a, r, s) for a, r, s in pts])
    for i, (a, r, s) in enumerate(pts):
        q = s.R.T @ (a - s.center)
        e = np.array([np.hypot(q[0], q[1]) - s.radius, abs(q[2]) - 0.5 * s.length])
        if e.max() < 0:
            true_p[i] = e.max() - r
    assert (true_p < 0).sum() > 10
    assert np.all(ours_p <= true_p + 1e-9) and np.all(true_p - ours_p <= 2 * D.EPS + 1e-9)


def test_more_pieces_tighten_the_cylinder_cover():
    s = Shape.cylinder([0, 0, 0], [1, 0.2, 0], 0.4, 4.0)
    a, b, r = np.array([-1.5, 0.9, 0.2]), np.array([1.5, 0.9, 0.1]), 0.05
    t = coal_distance(a, b, r, s)
    gaps = [t - D.distance(a, b, r, s, pieces=n) for n in (1, 4, 16)]
    assert t > 0 and gaps[0] >= gaps[1] >= gaps[2] >= 0
    for n, gap in zip((1, 4, 16), gaps):
        assert gap <= D.cover_bound(np.linalg.norm(b - a), r, n) + 1e-9
    n = D.pieces_for(3.0, 0.05, 0.002)
    assert D.cover_bound(3.0, 0.05, n) - 2 * D.EPS <= 0.002 < D.cover_bound(3.0, 0.05, n - 1)
    assert D.cover_bound(3.0, 0.05, 4, kind="box") == 0.0


def test_planar_box_gives_the_planar_distance():
    """A rectangle lifted to a thick box: for segments in z = 0 the distance is the 2-D one
    (oracle, in 2-D: the point-rectangle distance along the segment, a convex function of t,
    sampled on 1001 points, then again around the smallest sample, five times: t to 1e-12)."""
    rng = np.random.default_rng(RNG_SEED + 5)
    n_apart = n_cross = 0
    for _ in range(60):
        ang, c, size = rng.uniform(-3, 3), rng.uniform(-0.3, 0.3, 2), rng.uniform(0.2, 1.0, 2)
        s = Shape.box(c, size, R=rotation_2d(ang))
        a2, b2 = rng.uniform(-1.2, 1.2, 2), rng.uniform(-1.2, 1.2, 2)
        r = rng.uniform(0.02, 0.1)
        c2, s2 = np.cos(ang), np.sin(ang)

        def sd(t):
            p = a2[:, None] + np.atleast_1d(t) * (b2 - a2)[:, None]
            q = np.array([[c2, s2], [-s2, c2]]) @ (p - c[:, None])
            e = np.abs(q) - 0.5 * size[:, None]
            return np.linalg.norm(np.maximum(e, 0), axis=0) + np.minimum(e.max(axis=0), 0)

        lo, hi = 0.0, 1.0
        for _ in range(5):
            ts = np.linspace(lo, hi, 1001)
            k = int(np.argmin(sd(ts)))
            lo, hi = ts[max(k - 1, 0)], ts[min(k + 1, 1000)]
        planar = float(sd(ts[k])[0])
        d = D.distance(np.r_[a2, 0], np.r_[b2, 0], r, s)
        if planar > 1e-6:
            assert d == pytest.approx(planar - r, abs=1e-9)
            n_apart += 1
        elif planar < -1e-6:
            assert d < -r
            n_cross += 1
        dp = D.distance(np.r_[a2, 0], np.r_[a2, 0], r, s)  # a disc: exact, inside too
        assert dp == pytest.approx(sd(0.0)[0] - r, abs=1e-12)
    assert n_apart > 20 and n_cross > 5


# -- rows: SX = numbers, equivalence with distance, gradients -------------------------------
KINDS = ["sphere", "capsule", "halfspace", "box", "cylinder"]


@pytest.mark.parametrize("kind", KINDS)
def test_rows_sx_numbers_and_distance_agree(kind):
    rng = np.random.default_rng(RNG_SEED + 6)
    a_s, b_s = ca.SX.sym("a", 3), ca.SX.sym("b", 3)
    A, B, Rr = _links(rng, 25)
    for i in range(25):
        s = _shape(kind, rng)
        margin = [0.0, 0.03][i % 2]
        # free symbols have no length: give the SX rows the count the numbers get
        n = D._pieces(None, kind, A[i], B[i], Rr[i]) if kind == "cylinder" else None
        g_sx, lb = D.clearance_rows(a_s, b_s, Rr[i], s, margin, pieces=n)
        assert isinstance(g_sx, ca.SX) and g_sx.size2() == 1 and g_sx.numel() == lb.size
        g_num, lb2 = D.clearance_rows(A[i], B[i], Rr[i], s, margin)
        g_f = ca.Function("g", [a_s, b_s], [g_sx])(A[i], B[i])
        assert np.allclose(np.asarray(g_f), np.asarray(g_num), rtol=0, atol=1e-14)
        assert np.array_equal(lb, lb2)
        d = D.distance(A[i], B[i], Rr[i], s)
        if abs(d - margin) > 1e-9:
            assert bool(np.all(np.asarray(g_num).ravel() >= lb)) == (d >= margin)


@pytest.mark.parametrize("kind", KINDS)
def test_vectorised_distance_equals_per_sample(kind):
    rng = np.random.default_rng(RNG_SEED + 7)
    s = _shape(kind, rng)
    A, B, _ = _links(rng, 3000)
    r = 0.07
    many = D.distance(A.T, B.T, r, s, pieces=5)      # random ends: the same count for all
    assert many.shape == (3000,)
    f = D._distance_function(kind, 5 if kind in D._K_EPS else 0)
    P = D._params(s)
    for i in range(0, 3000, 97):
        assert many[i] == pytest.approx(float(f(A[i], B[i], r, P)), abs=1e-12)
        assert many[i] == D.distance(A[i], B[i], r, s, pieces=5)
    a2, b2, r2 = _links(rng, 3000)
    pair = D.capsule_distance(A.T, B.T, r, a2.T, b2.T, 0.04)
    for i in range(0, 3000, 97):
        assert pair[i] == pytest.approx(
            D.capsule_distance(A[i], B[i], r, a2[i], b2[i], 0.04), abs=1e-12)


@pytest.mark.parametrize("kind", ["sphere", "box", "cylinder", "capsule"])
def test_rows_push_a_capsule_out_from_inside(kind):
    """A link inside the obstacle, or through it with both ends outside (a straight guess):
    the violated rows have finite, nonzero gradients, and a step along one helps."""
    rng = np.random.default_rng(RNG_SEED + 8)
    a_s, b_s = ca.SX.sym("a", 3), ca.SX.sym("b", 3)
    x = ca.vertcat(a_s, b_s)
    for i in range(30):
        s = _shape(kind, rng)
        inside = {"sphere": s.center, "box": s.center, "cylinder": s.center,
                  "capsule": 0.5 * (s.a + s.b)}[kind] + 0.02 * rng.normal(size=3)
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        if i % 2:
            a, b = inside, inside + 0.1 * u
        else:   # through: both ends beyond the obstacle's extent
            reach = np.max(np.linalg.norm(s.extent_points() - inside[:, None], axis=0)) + 0.1
            a, b = inside - reach * u, inside + reach * u
            assert min(D.distance(a, a, 0.05, s), D.distance(b, b, 0.05, s)) > 0
        assert D.distance(a, b, 0.05, s) < 0
        g, lb = D.clearance_rows(a_s, b_s, 0.05, s, 0.01)
        f = ca.Function("f", [x], [g, ca.jacobian(g, x)])
        G, J = (np.asarray(v) for v in f(np.r_[a, b]))
        G = G.ravel()
        assert np.all(np.isfinite(J))
        viol = G < lb
        assert viol.any()
        assert np.all(np.linalg.norm(J[viol], axis=1) > 1e-3)
        # a small step along the most violated row's gradient reduces its violation
        k = int(np.argmin(G - lb))
        G2 = np.asarray(f(np.r_[a, b] + 1e-4 * J[k] / np.linalg.norm(J[k]))[0]).ravel()
        assert G2[k] > G[k]


def test_crossed_planar_capsules_have_a_gradient():
    """Two links crossed in the plane z = 0 (distance 0 on an open set of poses): the self
    row and the capsule-obstacle row still have a gradient, and a step along it uncrosses
    them at the nearer end."""
    rng = np.random.default_rng(RNG_SEED + 10)
    a_s, b_s = ca.SX.sym("a", 3), ca.SX.sym("b", 3)
    x = ca.vertcat(a_s, b_s)
    n_crossed = 0
    for _ in range(10):
        c = rng.uniform(-0.5, 0.5, 2)
        u1, u2 = (np.r_[np.cos(th), np.sin(th)] for th in rng.uniform(0, np.pi, 2))
        a2 = np.r_[c - rng.uniform(0.1, 0.5) * u2, 0]
        b2 = np.r_[c + rng.uniform(0.1, 0.5) * u2, 0]
        a = np.r_[c - rng.uniform(0.1, 0.5) * u1, 0]
        b = np.r_[c + rng.uniform(0.1, 0.5) * u1, 0]
        if abs(u1[0] * u2[1] - u1[1] * u2[0]) < 0.2:
            continue                                      # nearly parallel: not crossed
        assert D.capsule_distance(a, b, 0.0, a2, b2, 0.0) == pytest.approx(0, abs=1e-12)
        for g, lb in (D.capsule_rows(a_s, b_s, 0.05, a2, b2, 0.04, 0.01),
                      D.clearance_rows(a_s, b_s, 0.05, Shape.capsule(a2, b2, 0.04), 0.01)):
            f = ca.Function("f", [x], [g, ca.jacobian(g, x)])
            G, J = (np.asarray(v).ravel() for v in f(np.r_[a, b]))
            assert G[0] < lb[0] and np.linalg.norm(J) > 1e-3
            x1 = np.r_[a, b]
            for _ in range(100):                          # gradient steps of 1 cm
                G1, J1 = (np.asarray(v).ravel() for v in f(x1))
                if G1[0] >= lb[0]:
                    break
                x1 = x1 + 0.01 * J1 / max(np.linalg.norm(J1), 1e-12)
            assert G1[0] >= lb[0]
            assert D.capsule_distance(x1[:3], x1[3:], 0.05, a2, b2, 0.04) >= 0.01 - 1e-9
        n_crossed += 1
    assert n_crossed >= 6


def test_halfspace_rows_are_linear_and_exact():
    h = Shape.halfspace([0, 0, 0.2], [0, 0, 1])
    a_s, b_s = ca.SX.sym("a", 3), ca.SX.sym("b", 3)
    g, lb = D.clearance_rows(a_s, b_s, 0.05, h, 0.01)
    x = ca.vertcat(a_s, b_s)
    assert ca.depends_on(ca.jacobian(g, x), x) is False
    assert np.allclose(lb, 0.06)
    assert D.distance([0, 0, 0.5], [0, 0, 0.1], 0.05, h) == pytest.approx(-0.15)


def test_sizes_stay_small():
    counts = D.instruction_counts()
    assert counts["halfspace"][0] == 2 and counts["halfspace"][1] <= 30
    assert counts["sphere"] == (1, counts["sphere"][1]) and counts["sphere"][1] <= 60
    assert counts["capsule"][1] <= 120 and counts["self"][1] <= 150
    assert counts["box"][0] == 1 and counts["box"][1] <= 450
    rows, n = counts["cylinder"]
    assert rows == 4 + 2 and n <= 50 * rows


def test_cylinder_pieces_follow_the_link_length():
    """SX ends of a rigid link (here rotating with q): the automatic count comes from its
    length, equals the one for numbers, and meets COVER_TOL."""
    q = ca.SX.sym("q")
    u = ca.vertcat(ca.cos(q), ca.sin(q), 0)
    s = Shape.cylinder([1, 2, 3], [1, 2, 3], 0.3, 1.0)
    for L, r in ((0.3, 0.05), (0.05, 0.05), (0.0, 0.05), (2.0, 0.01)):
        g, lb = D.clearance_rows(0.1 * u, (0.1 + L) * u, r, s, 0.01)
        g2, _ = D.clearance_rows([0.1, 0, 0], [0.1 + L, 0, 0], r, s, 0.01)
        n = min(D.pieces_for(L, r, D.COVER_TOL), D.MAX_PIECES)
        assert g.numel() == g2.numel() == lb.size == n + 2
        bound = D.cover_bound(L, r)
        assert bound == D.cover_bound(L, r, n)
        if n < D.MAX_PIECES:
            assert bound <= D.COVER_TOL + 2 * D.EPS + 1e-9
    assert D.cover_bound(0.3, 0.05) < D.cover_bound(0.3, 0.05, 4)


def test_bad_input_is_refused():
    s = Shape.sphere([0, 0, 0], 1.0)
    with pytest.raises(ValueError, match="pieces"):
        D.clearance_rows([0, 0, 0], [1, 0, 0], 0.1, Shape.box([0, 0, 0], [1, 1, 1]), 0.0,
                         pieces=0)
    with pytest.raises(ValueError, match="shape"):
        D.distance(np.zeros((2, 5)), np.zeros((2, 5)), 0.1, s)
    with pytest.raises(ValueError, match="tol"):
        D.pieces_for(1.0, 0.05, 0.0)
