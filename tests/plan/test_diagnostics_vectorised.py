"""The verification after a solve, vectorised (issue 14): the interval errors, the bound
checks on the 10× grid and the limits between the knots give the numbers of the former
interval-by-interval code (kept here as the reference) to 1e-12, for every scheme."""
import numpy as np
import pytest

from workbench.plan import plan
from workbench.plan import dense_bounds as DB
from workbench.plan.diagnostics import _GL_S, _GL_W, bound_violations, interval_errors
from workbench.plan.interpolant import DenseInterpolant
from workbench.plan.ocp import OCP
from workbench.problem import problem_from_dict


def two_link(N, method, dq=None, tau=20.0):
    lim = {"tau": {"max": tau}}
    if dq is not None:
        lim["dq"] = {"max": dq}
    return problem_from_dict({
        "model": {"builtin": "two_link_planar"}, "limits": lim,
        "task": {"start": {"q": [-np.pi / 2, 0.0], "dq": [0.0, 0.0]},
                 "goal": {"q": [np.pi / 2, 0.0], "dq": [0.0, 0.0]}, "duration": 2.0,
                 "objective": {"effort": 1.0}},
        "plan": {"method": method, "intervals": N}})


# -- the former code, interval by interval ----------------------------------------------
def ref_interval_errors(dense, tk, ocp):
    N, nq = tk.size - 1, ocp.nq
    ss = np.concatenate([_GL_S, [0.5]])
    parts = [dense.interval(k, ss) for k in range(N)]
    X, XD, U = (np.hstack([getattr(p, a) for p in parts]) for a in ("x", "xdot", "u"))
    m, E = dense.m, dense.E
    out = []
    for k in range(N):
        e0, e1 = E[:, k * m], E[:, k * m + m]
        if m > 1 and np.allclose(E[:, k * m:k * m + m], e0[:, None]) and not np.allclose(e0, e1):
            e1 = e0
        out.append(e0[:, None] + (e1 - e0)[:, None] * ss[None, :])
    Ef = np.hstack(out) if ocp.ne else np.zeros((0, X.shape[1]))
    a = ocp.dyn.acceleration_num(X[:nq], X[nq:], U, Ef)
    r = np.abs(XD - np.vstack([X[nq:], a])).reshape(2 * nq, N, ss.size)
    eta = np.max(np.einsum("ikj,j->ik", r[:, :, :-1], _GL_W) * np.diff(tk)[None, :], axis=0)
    return eta, float(np.max(r))


def ref_samples(dense, t):
    """dense(t) sample by sample through the scheme's own per-interval formula."""
    k = np.clip(np.searchsorted(dense.tk, t, side="right") - 1, 0, dense.tk.size - 2)
    cols = []
    for kk, tt in zip(k, t):
        h = dense.tk[kk + 1] - dense.tk[kk]
        it = dense.interval(int(kk), np.array([(tt - dense.tk[kk]) / h]))
        cols.append((it.x[:, 0], it.xdot[:, 0], it.u[:, 0]))
    return [np.array(c).T for c in zip(*cols)]


def ref_max_bound_violation(dense, tk, ocp):
    t = np.concatenate([np.linspace(tk[k], tk[k + 1], 10, endpoint=False)
                        for k in range(tk.size - 1)] + [tk[-1:]])
    x, xd, u = ref_samples(dense, t)
    nq, lim = ocp.nq, ocp.limits
    worst = 0.0
    for v, lo, hi in ((x[:nq], lim.q_lower, lim.q_upper), (x[nq:], -lim.dq_max, lim.dq_max),
                      (xd[nq:], -lim.ddq_max, lim.ddq_max), (u, -lim.tau_max, lim.tau_max)):
        for viol in (lo[:, None] - v, v - hi[:, None]):
            viol = np.where(np.isfinite(viol), viol, -np.inf)
            worst = max(worst, float(np.max(viol)))
    return worst


CASES = [("hermite_simpson", None, 0), ("trapezoidal", None, 0), ("radau", None, 0),
         ("multiple_shooting", None, 0), ("hermite_simpson", 2.5, 0), ("radau", 2.5, 0),
         ("multiple_shooting", 2.5, 0), ("trapezoidal", 2.5, 5)]


@pytest.mark.parametrize("method,dq,passes", CASES)
def test_diagnostics_equal_the_interval_by_interval_code(method, dq, passes):
    pr = two_link(12, method, dq=dq)
    p = plan(pr, bound_passes=passes)
    assert p.success
    ocp = OCP(pr, pr.build_model())
    d = p.trajectory.dense
    d = getattr(d, "dense", d)
    fresh = DenseInterpolant(d.scheme, d.tk, d.pts, d.dyn_num, d.E)      # nothing kept yet
    eta, res = ref_interval_errors(fresh, p.mesh, ocp)
    np.testing.assert_allclose(p.interval_errors, eta, rtol=0, atol=1e-12)
    assert abs(p.stats["max_point_residual"] - res) <= 1e-12
    e2, r2 = interval_errors(fresh, p.mesh, ocp, fresh.scheme)
    np.testing.assert_allclose(e2, eta, rtol=0, atol=1e-12)
    assert abs(p.max_bound_violation - ref_max_bound_violation(fresh, p.mesh, ocp)) <= 1e-12
    assert abs(bound_violations(fresh, p.mesh, ocp)[0] - p.max_bound_violation) <= 1e-12
    # the interpolant's vectorised samples (every scheme, multiple shooting included)
    t = np.linspace(0.0, p.mesh[-1], 97)
    x, xd, u = ref_samples(fresh, t)
    got = fresh(t)
    nq = ocp.nq
    for a, b in ((got["q"], x[:nq]), (got["dq"], x[nq:]), (got["ddq"], xd[nq:]),
                 (got["tau"], u)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    # the dense check: the same violations (kept on the interpolant: called again, the same)
    for tol in (0.0, DB.CUT_TOL, DB.BOUND_TOL):
        got = DB.dense_check(fresh, ocp, tol)
        want = ref_dense_check(fresh, ocp, tol)
        assert [(v.kind, v.index, v.interval, v.side) for v in got] == \
            [(v[0], v[1], v[2], v[3]) for v in want]
        for v, w in zip(got, want):
            assert abs(v.s - w[4]) <= 1e-12 and abs(v.excess - w[5]) <= 1e-12
    if dq is not None and passes == 0:
        assert p.dense_violation > DB.BOUND_TOL                  # the check had work to do
    if passes:
        assert p.bound_passes >= 1


def ref_dense_check(dense, ocp, tol, samples=DB.SAMPLES):
    """The former dense_check: sample by sample, each maximum located on its own."""
    tk, nq = dense.tk, dense.nq
    N = tk.size - 1
    s = np.linspace(0.0, 1.0, samples + 1)
    if dense.scheme.vectorized_interpolant:       # as it sampled: the scheme's formula
        k = np.repeat(np.arange(N), s.size)
        cols = k[None, :] * dense.m + np.arange(dense.m + 1)[:, None]
        it = dense.scheme.interpolate_many(np.tile(s, N), np.diff(tk)[k], dense.X[:, cols],
                                           dense.F[:, cols], dense.U[:, cols])
        x, xd, u = it.x, it.xdot, it.u
    else:
        parts = [dense.interval(k, s) for k in range(N)]
        x, xd, u = (np.hstack([getattr(p, a) for p in parts]) for a in ("x", "xdot", "u"))
    vals = {"q": x[:nq], "dq": x[nq:], "dq_of_q": xd[:nq], "ddq": xd[nq:], "tau": u}
    lims = DB._limits(ocp)
    found = []
    for kind in DB.KINDS:
        lo, hi, scale = lims[kind]
        v = vals[kind].reshape(-1, N, s.size)
        for side, sign, bound in (("upper", 1.0, hi), ("lower", -1.0, lo)):
            fin = np.isfinite(bound)
            if not np.any(fin):
                continue
            ex = sign * (v - bound[:, None, None])
            ex[~fin] = -np.inf
            j = np.argmax(ex, axis=2)
            worst = np.take_along_axis(ex, j[..., None], axis=2)[..., 0]
            for i, k in zip(*np.nonzero(worst > tol * scale[:, None] * 0.5)):
                jj = int(j[i, k])
                s_best, e_best = s[jj], float(worst[i, k])
                if 0 < jj < samples:
                    y0, y1, y2 = ex[i, k, jj - 1], ex[i, k, jj], ex[i, k, jj + 1]
                    den = y0 - 2 * y1 + y2
                    if den < 0:
                        ds = 0.5 * (y0 - y2) / den
                        s_new = float(np.clip(s[jj] + ds * (s[1] - s[0]), s[jj - 1], s[jj + 1]))
                        e_new = float(sign * (DB._at(dense, kind, i, k, s_new) - bound[i]))
                        if e_new > e_best:
                            s_best, e_best = s_new, e_new
                if e_best / scale[i] > tol:
                    found.append((kind, int(i), int(k), side, s_best, e_best, e_best / scale[i]))
    found.sort(key=lambda v: -v[6])
    return found
