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

from .transcriptions import Transcription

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
        out = {"q": np.zeros((nq, t.size)), "dq": np.zeros((nq, t.size)),
               "ddq": np.zeros((nq, t.size)), "tau": np.zeros((nu, t.size))}
        for kk in np.unique(k):
            sel = np.flatnonzero(k == kk)
            h = self.tk[kk + 1] - self.tk[kk]
            it = self.interval(int(kk), (t[sel] - self.tk[kk]) / h)
            out["q"][:, sel] = it.x[:nq]
            out["dq"][:, sel] = it.x[nq:]
            out["ddq"][:, sel] = it.xdot[nq:]
            out["tau"][:, sel] = it.u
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
