"""A plan's dense trajectory: the scheme's own interpolant between the points.

``Trajectory.dense`` is a callable t -> {q, dq, ddq, tau (, f_env)}; when it also has
``pieces(t)`` (the intervals' polynomials as one table), the retime stage evaluates a
path from those coefficients instead of sampling it. :class:`Interpolant` writes that
interface down; :class:`DenseInterpolant` is the planner's implementation of it.
"""
from __future__ import annotations

from functools import cached_property
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from .transcriptions import Interp, Transcription

if TYPE_CHECKING:
    from .ocp import OCP


@runtime_checkable
class Interpolant(Protocol):
    """What a trajectory's ``dense`` offers beyond being called (duck-typed by its users,
    which look ``pieces`` up with ``getattr``)."""

    def __call__(self, t) -> dict[str, np.ndarray]:
        """Samples at times t: ``q``, ``dq``, ``ddq``, ``tau`` (and ``f_env``), (n, len(t))."""
        ...

    def pieces(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(table (11 nq, N), interval of each sample (n,), d = t − t_k (n,)), or None when
        the interpolant is not piecewise cubic."""
        ...


class DenseInterpolant:
    """t -> {q, dq, ddq, tau, f_env}: the scheme's own interpolant between the points."""

    def __init__(self, scheme: Transcription, mesh_t: np.ndarray, pts: dict, dyn_num,
                 E: np.ndarray | None):
        self.scheme, self.tk, self.pts, self.dyn_num = scheme, np.asarray(mesh_t, float), pts, dyn_num
        self.m = scheme.m
        nq = pts["q"].shape[0]
        self.X = np.vstack([pts["q"], pts["dq"]])
        self.F = np.vstack([pts["dq"], pts["ddq"]])
        self.U = pts["tau"]
        self.E = E if E is not None else np.zeros((0, self.X.shape[1]))
        self.nq = nq

    @cached_property
    def _table(self) -> np.ndarray | None:
        """(N, 11 nq) the intervals' polynomial coefficients (see :meth:`pieces`), or None
        when the scheme's interpolant is not a cubic."""
        N, m, nq = self.tk.size - 1, self.m, self.nq
        cols = np.arange(N)[None, :] * m + np.arange(m + 1)[:, None]       # (m+1, N)
        co = self.scheme.poly_coefficients(np.diff(self.tk), self.X[:, cols], self.F[:, cols])
        if co is None:
            return None
        cx, cxd = co                                   # (4, nx, N), (3, nx, N)
        return np.ascontiguousarray(np.concatenate(
            [cx[:, :nq].reshape(4 * nq, N), cx[:, nq:].reshape(4 * nq, N),
             cxd[:, nq:].reshape(3 * nq, N)]).T)            # (N, 11 nq)

    def pieces(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The intervals' polynomials in d = t − t_k as a table (11 nq, N) (rows [q: c3 c2
        c1 c0 | q̇: c3 c2 c1 c0 | q̈: c2 c1 c0], nq each), the interval of each sample (n,) and
        d (n,); None when the scheme's interpolant is not a cubic."""
        tab = self._table
        if tab is None:
            return None
        t = np.clip(np.atleast_1d(np.asarray(t, float)), self.tk[0], self.tk[-1])
        k = np.clip(np.searchsorted(self.tk, t, side="right") - 1, 0, self.tk.size - 2)
        return tab.T, k, t - self.tk[k]

    def interval(self, k: int, s: np.ndarray):
        m = self.m
        sl = slice(k * m, k * m + m + 1)
        h = self.tk[k + 1] - self.tk[k]
        return self.scheme.interpolate(s, h, self.X[:, sl], self.F[:, sl], self.U[:, sl],
                                       self.E[:, sl], self.dyn_num)

    def sample(self, k, s):
        """The interpolant at many (interval, local time) pairs at once: ``k`` (S,) interval
        indices, ``s`` (S,) local times in [0, 1]; an :class:`~.transcriptions.Interp` with
        (n, S) arrays, sample j from interval k[j] (the numbers :meth:`interval` gives)."""
        k = np.asarray(k, dtype=np.intp).reshape(-1)
        s = np.asarray(s, float).reshape(-1)
        m, sch = self.m, self.scheme
        h = np.diff(self.tk)[k]
        if sch.vectorized_interpolant:
            cols = k[None, :] * m + np.arange(m + 1)[:, None]            # (m+1, S)
            return sch.interpolate_many(s, h, self.X[:, cols], self.F[:, cols],
                                        self.U[:, cols])
        nodes = self._substep_nodes
        if nodes is not None:
            return self._from_nodes(nodes, k, s, h)
        nx, nu = self.X.shape[0], self.U.shape[0]
        x, xd, u = np.zeros((nx, s.size)), np.zeros((nx, s.size)), np.zeros((nu, s.size))
        for kk in np.unique(k):
            sel = np.flatnonzero(k == kk)
            it = self.interval(int(kk), s[sel])
            x[:, sel], xd[:, sel], u[:, sel] = it.x, it.xdot, it.u
        return Interp(x, xd, u)

    @cached_property
    def _substep_nodes(self):
        """Multiple shooting: the RK4 substep states and derivatives of every interval,
        integrated for all intervals at once ((nx, S+1, N) each), the arithmetic of
        :meth:`.transcriptions.MultipleShooting.interpolate` column by column; None for
        other schemes (or without the model's dynamics)."""
        sch = self.scheme
        if (getattr(sch, "name", "") != "multiple_shooting" or self.dyn_num is None
                or self.m != 1 or self.tk.size < 2):
            return None
        S, nq = int(sch.substeps), self.nq
        N = self.tk.size - 1
        U0, U1 = self.U[:, :N], self.U[:, 1:N + 1]
        ne = self.E.shape[0]
        E0, E1 = (self.E[:, :N], self.E[:, 1:N + 1]) if ne else (np.zeros((0, N)),) * 2
        dyn = self.dyn_num

        def f(x, sl):
            u = U0 + (U1 - U0) * sl
            e = E0 + (E1 - E0) * sl
            return np.concatenate([x[nq:], np.asarray(dyn(x[:nq], x[nq:], u, e)).reshape(nq, N)])

        from .transcriptions import rk4_nodes
        dt = np.diff(self.tk) / S
        xs, fs = rk4_nodes(f, self.X[:, :N].copy(), dt, S)
        return np.stack(xs, axis=1), np.stack(fs, axis=1), dt

    def _from_nodes(self, nodes, k, s, h):
        xs, fs, dts = nodes
        S = xs.shape[1] - 1
        dt = dts[k]
        i = np.clip((s * S).astype(int), 0, S - 1)
        r = s * S - i
        h00, h10, h01, h11 = 2 * r**3 - 3 * r**2 + 1, r**3 - 2 * r**2 + r, -2 * r**3 + 3 * r**2, r**3 - r**2
        d00, d10, d01, d11 = 6 * r**2 - 6 * r, 3 * r**2 - 4 * r + 1, -6 * r**2 + 6 * r, 3 * r**2 - 2 * r
        x0, x1, f0, f1 = xs[:, i, k], xs[:, i + 1, k], fs[:, i, k], fs[:, i + 1, k]
        xv = h00 * x0 + h10 * dt * f0 + h01 * x1 + h11 * dt * f1
        xd = (d00 * x0 + d10 * dt * f0 + d01 * x1 + d11 * dt * f1) / dt
        U0, U1 = self.U[:, k], self.U[:, k + 1]
        return Interp(xv, xd, U0 + (U1 - U0) * s)

    def on_grid(self, s, exact: bool = False):
        """The interpolant at the same local times ``s`` (S,) of every interval, kept for
        the next caller (the error estimates, the bound checks and the dense-bounds check
        sample the same plan): Interp with (n, N*S) arrays, interval-major.  ``exact``:
        the very numbers of :meth:`sample` (the scheme's own formula); otherwise, for the
        collocation schemes, the same interpolant as fixed weights of the point values
        (equal to rounding, a few times faster)."""
        s = np.asarray(s, float).reshape(-1)
        cache = self.__dict__.setdefault("_grid_cache", {})
        key = (bool(exact), s.tobytes())
        if key not in cache:
            N = self.tk.size - 1
            co = grid_coefficients(self.scheme, s) if N and not exact else None
            if co is None and self.scheme.vectorized_interpolant and N:
                # the intervals' point values repeated per sample (cheaper than a gather)
                m, S = self.m, s.size
                cols = np.arange(N)[None, :] * m + np.arange(m + 1)[:, None]      # (m+1, N)
                X, F, U = (np.repeat(A[:, cols], S, axis=2) for A in (self.X, self.F, self.U))
                cache[key] = self.scheme.interpolate_many(np.tile(s, N),
                                                          np.repeat(np.diff(self.tk), S),
                                                          X, F, U)
            elif co is None:
                cache[key] = self.sample(np.repeat(np.arange(N), s.size), np.tile(s, N))
            else:
                cache[key] = self._from_coefficients(co, s.size)
        return cache[key]

    def prefetch(self, grids) -> None:
        """:meth:`on_grid` (not exact) for several grids at once: one evaluation of the
        fixed weights on all their points, split into the grids' entries."""
        grids = [np.asarray(g, float).reshape(-1) for g in grids]
        cache = self.__dict__.setdefault("_grid_cache", {})
        todo = [g for g in grids if (False, g.tobytes()) not in cache]
        N = self.tk.size - 1
        if not todo or not N:
            return
        allg = np.concatenate(todo)
        co = grid_coefficients(self.scheme, allg)
        if co is None:
            return
        it = self._from_coefficients(co, allg.size)
        parts = [(a.reshape(a.shape[0], N, allg.size)) for a in (it.x, it.xdot, it.u)]
        off = 0
        for g in todo:
            sl = slice(off, off + g.size)
            off += g.size
            cache[(False, g.tobytes())] = Interp(
                *(np.ascontiguousarray(a[:, :, sl]).reshape(a.shape[0], N * g.size)
                  for a in parts))

    def _from_coefficients(self, co, S: int):
        """On a common grid the collocation interpolants are linear in the point values:
        x = X a + h F b, ẋ = X c / h + F d, u = U e, (S, m+1) each, for all intervals."""
        a, b, c, d, e = co
        N, m = self.tk.size - 1, self.m
        cols = np.arange(N)[None, :] * m + np.arange(m + 1)[:, None]          # (m+1, N)
        Xk, Fk, Uk = self.X[:, cols], self.F[:, cols], self.U[:, cols]      # (n, m+1, N)
        h = np.diff(self.tk)[None, :, None]

        def lin(A, W):
            return np.einsum("nrk,sr->nks", A, W)

        x = lin(Xk, a)
        if np.any(b):
            x = x + h * lin(Fk, b)
        xd = lin(Fk, d)
        if np.any(c):
            xd = xd + lin(Xk, c) / h
        u = lin(Uk, e)
        return Interp(x.reshape(x.shape[0], N * S), xd.reshape(xd.shape[0], N * S),
                      u.reshape(u.shape[0], N * S))

    def __call__(self, t) -> dict:
        t = np.clip(np.atleast_1d(np.asarray(t, float)), self.tk[0], self.tk[-1])
        N = self.tk.size - 1
        k = np.clip(np.searchsorted(self.tk, t, side="right") - 1, 0, N - 1)
        nq, nu = self.nq, self.U.shape[0]
        if self.scheme.vectorized_interpolant:
            # every sample at once: its interval's point values gathered, one formula
            h = self.tk[k + 1] - self.tk[k]
            cols = k[None, :] * self.m + np.arange(self.m + 1)[:, None]      # (m+1, S)
            it = self.scheme.interpolate_many((t - self.tk[k]) / h, h, self.X[:, cols],
                                              self.F[:, cols], self.U[:, cols])
            return {"q": it.x[:nq], "dq": it.x[nq:], "ddq": it.xdot[nq:], "tau": it.u}
        it = self.sample(k, (t - self.tk[k]) / (self.tk[k + 1] - self.tk[k]))
        return {"q": it.x[:nq], "dq": it.x[nq:], "ddq": it.xdot[nq:], "tau": it.u}


_GRID_COEFFICIENTS: dict = {}


def grid_coefficients(scheme: Transcription, s: np.ndarray):
    """(a, b, c, d, e), each (S, m+1), such that on an interval of length h with point
    values X, F, U the scheme's interpolant at the local times s is x = X aᵀ + h F bᵀ,
    ẋ = X cᵀ / h + F dᵀ, u = U eᵀ; None where it is not of that form (multiple shooting
    integrates the model). Kept per (scheme kind, degree, s)."""
    if not getattr(scheme, "vectorized_interpolant", False):
        return None
    s = np.asarray(s, float).reshape(-1)
    key = (type(scheme), int(getattr(scheme, "degree", 0)), scheme.m, s.tobytes())
    if key in _GRID_COEFFICIENTS:
        return _GRID_COEFFICIENTS[key]
    m = scheme.m
    I, Z, E = np.eye(m + 1), np.zeros((1, m + 1)), np.zeros((0, m + 1))
    S = s.size
    try:
        a, b, c, d, e = (np.zeros((S, m + 1)) for _ in range(5))
        for r in range(m + 1):
            it = scheme.interpolate(s, 1.0, I[r:r + 1], Z, Z, E, None)
            a[:, r], c[:, r] = it.x[0], it.xdot[0]
            it = scheme.interpolate(s, 1.0, Z, I[r:r + 1], Z, E, None)
            b[:, r], d[:, r] = it.x[0], it.xdot[0]
            e[:, r] = scheme.interpolate(s, 1.0, Z, Z, I[r:r + 1], E, None).u[0]
        rng = np.random.default_rng(0)
        X, F, U = (rng.standard_normal((1, m + 1)) for _ in range(3))
        ok = True
        for h in (0.37, 2.5):
            it = scheme.interpolate(s, h, X, F, U, E, None)
            want = (X @ a.T + h * F @ b.T, X @ c.T / h + F @ d.T, U @ e.T)
            ok = ok and all(np.allclose(g, w, rtol=1e-9, atol=1e-9)
                            for g, w in zip((it.x, it.xdot, it.u), want))
        out = (a, b, c, d, e) if ok else None
    except (TypeError, ValueError, AttributeError, IndexError):
        out = None
    if len(_GRID_COEFFICIENTS) > 256:
        _GRID_COEFFICIENTS.clear()
    _GRID_COEFFICIENTS[key] = out
    return out


class _WithForce:
    """A plan's interpolant with the force the world applies (``f_env``, piecewise as
    planned) added to every sample."""

    def __init__(self, dense: Interpolant, ocp: "OCP"):
        self.dense, self.ocp = dense, ocp

    def pieces(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        return self.dense.pieces(t)

    def __call__(self, t):
        d = self.dense(t)
        d["f_env"] = self.ocp.f_env(np.atleast_1d(t))
        return d
