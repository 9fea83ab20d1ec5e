"""The feasible sets of ṡ² at every grid point (workbench.retime.feasible) against the
every-pair reference and scipy's LP."""
from __future__ import annotations

import numpy as np
import pytest


def _random_rows(rng, n=300, m=9):
    from workbench.retime.constraints import PathConstraints
    A = rng.normal(size=(n, m))
    B = rng.normal(size=(n, m))
    C = 0.5 * rng.normal(size=(n, m))
    A[:, 0] = 0.0                                   # a row that bounds x directly (A = 0)
    A[::7, 1] = 0.0
    B[::7, 1] = 0.0                                 # A = B = 0: |C| ≤ lim or nothing fits
    A[:, 3], B[:, 3], C[:, 3] = A[:, 2], B[:, 2], C[:, 2] + 0.1   # parallel to row 2
    C[::11, 4] = 5.0                                # beyond its limit at rest somewhere
    lim = rng.uniform(0.5, 2.0, size=m)
    x_max = np.where(np.arange(n) % 3 == 0, np.inf, rng.uniform(0.5, 20.0, size=n))
    z = np.zeros((2, n))
    return PathConstraints(s=np.linspace(0, 1, n), names=[f"r[{k}]" for k in range(m)], A=A,
                           B=B, C=C, lim=lim, x_max=x_max, vel=np.zeros((n, 2)),
                           vel_names=["dq[0]", "dq[1]"], p=z, dp=z, ddp=z)


def test_feasible_sets_match_the_pairwise_reference_and_an_lp():
    """The active-pair steps give the exact ends of the feasible x range: the same as every
    pair of rows, and as scipy's LP (max / min x over (u, x)) at sampled points."""
    from scipy.optimize import linprog
    from workbench.retime.feasible import feasible_sets, feasible_sets_pairwise
    rng = np.random.default_rng(7)
    pc = _random_rows(rng)
    a, b = feasible_sets(pc), feasible_sets_pairwise(pc)
    assert np.array_equal(a.empty, b.empty)
    assert 0 < a.empty.sum() < pc.n
    ok = ~a.empty
    assert np.allclose(a.hi[ok], b.hi[ok], rtol=1e-9, atol=1e-12)
    assert np.allclose(a.lo[ok], b.lo[ok], rtol=1e-9, atol=1e-12)
    assert np.mean(a.hi_by[ok] == b.hi_by[ok]) > 0.99
    for i in np.flatnonzero(ok)[::15]:
        G = np.vstack([np.column_stack([pc.A[i], pc.B[i]]), -np.column_stack([pc.A[i], pc.B[i]])])
        h = np.concatenate([pc.lim - pc.C[i], pc.lim + pc.C[i]])
        xb = (0, None if not np.isfinite(pc.x_max[i]) else pc.x_max[i])
        for sgn, ref in ((-1, a.hi[i]), (1, a.lo[i])):
            res = linprog([0, sgn], A_ub=G, b_ub=h, bounds=[(None, None), xb], method="highs")
            if res.status == 3:                     # unbounded above: hi = inf
                assert sgn == -1 and not np.isfinite(ref)
                continue
            assert res.status == 0
            assert res.x[1] == pytest.approx(ref, rel=1e-7, abs=1e-9)
    for i in np.flatnonzero(a.empty)[:10]:
        G = np.vstack([np.column_stack([pc.A[i], pc.B[i]]), -np.column_stack([pc.A[i], pc.B[i]])])
        h = np.concatenate([pc.lim - pc.C[i], pc.lim + pc.C[i]])
        xb = (0, None if not np.isfinite(pc.x_max[i]) else pc.x_max[i])
        assert linprog([0, 0], A_ub=G, b_ub=h, bounds=[(None, None), xb], method="highs").status == 2


def test_feasible_sets_fall_back_to_every_pair_where_the_steps_do_not_settle(monkeypatch):
    from workbench.retime import feasible
    pc = _random_rows(np.random.default_rng(8))
    ref = feasible.feasible_sets_pairwise(pc)
    orig = feasible._active_pair
    seen = {}

    def one_step(*args, iters):
        out = orig(*args, iters=1)
        seen["stalled"] = int(np.sum(~out[-1]))
        return out

    monkeypatch.setattr(feasible, "_active_pair", one_step)
    got = feasible.feasible_sets(pc)
    assert seen["stalled"] > 10
    assert np.array_equal(got.empty, ref.empty)
    ok = ~ref.empty
    assert np.allclose(got.hi[ok], ref.hi[ok], rtol=1e-9) and np.allclose(got.lo[ok], ref.lo[ok])
