"""Time laws s(t) on a grid, and the trajectory q(t) = p(s(t)) they give.

Two kinds, both exact for the discrete problems the methods solve:

``const_accel``  x = ṡ² linear in s on each interval, s̈ = u_i constant there (toppra's
    ``ParametrizeConstAccel``, vectorised here; with toppra's "interpolation" discretisation
    the limits are enforced at both ends of every interval with this very u_i).
    t_{i+1} − t_i = 2 Δ_i / (ṡ_i + ṡ_{i+1}).
``c1_quadratic`` x quadratic in s with x' = 2 s̈ continuous: s̈ linear in s between its knot
    values u_i, so the jerk s⃛ = k_i ṡ (k_i = (u_{i+1} − u_i)/Δ_i) is bounded (the OCP with
    jerk limits).  Time is integrated on a sub-grid (``sub`` points per interval) with the
    same average-velocity rule; its error is O((Δ/sub)²) in t.  At a rest end (``rest``:
    ṡ = 0 and s̈ = 0 there) the end interval is a phase of constant jerk instead (s̈ linear
    in s cannot leave rest: ṡ ∝ σ takes infinite time): from the start, with τ0 = 3 Δ0 / ṡ_1
    and f = t / τ0,  s = s_0 + Δ0 f³,  ṡ = ṡ_1 f²,  s̈ = 2 ṡ_1 f / τ0 (= s̈_1),
    s⃛ = 2 ṡ_1 / τ0²; the last interval the same in the time to go.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


#: an interval shorter than this fraction of the median one keeps the method's s̈ (see
#: ``TimeLaw``): x_{i+1} − x_i there is below the solver's tolerance
SHORT_INTERVAL = 1e-3


@dataclass
class TimeLaw:
    s: np.ndarray                  # (N+1,) grid
    x: np.ndarray                  # (N+1,) ṡ² at the grid
    u: np.ndarray                  # (N,) const_accel | (N+1,) c1_quadratic: s̈
    kind: str = "const_accel"
    sub: int = 16
    rest: tuple = (False, False)   # c1_quadratic: the first / last interval of constant jerk
    t_grid: np.ndarray = field(init=False)    # (N+1,) time at the grid points

    def __post_init__(self):
        self.s = np.asarray(self.s, float)
        self.x = np.maximum(np.asarray(self.x, float), 0.0)
        self.u = np.asarray(self.u, float)
        N = self.s.size - 1
        delta = np.diff(self.s)
        if self.kind == "const_accel":
            # s̈ from the x profile itself (as toppra's ParametrizeConstAccel does), so that
            # s, ṡ, s̈ stay consistent; toppra's forward pass nudges x_{i+1} below x_i + 2Δu_i.
            # On an interval much shorter than the others (the point b − ε the grid puts
            # before a break b) that nudge divided by 2Δ_i is no s̈ at all: there the method's
            # u_i is kept and x_{i+1} = x_i + 2Δ_i u_i (a change of the nudge's size).
            if self.u.size == N and N > 0:
                short = np.flatnonzero(delta < SHORT_INTERVAL * np.median(delta))
                if short.size:
                    self.x = self.x.copy()
                    for i in short:
                        self.x[i + 1] = max(self.x[i] + 2 * delta[i] * self.u[i], 0.0)
            self.u = 0.5 * np.diff(self.x) / delta
            self._S, self._X, self._U = self.s, self.x, self.u
        elif self.kind == "c1_quadratic":
            if self.u.size != N + 1:
                raise ValueError("c1_quadratic needs u at the N+1 grid points")
            k = np.diff(self.u) / delta                                  # (N,)
            frac = np.linspace(0.0, 1.0, self.sub + 1)[:-1]
            sig = delta[:, None] * frac[None, :]                          # (N, sub)
            S = (self.s[:-1, None] + sig).reshape(-1)
            X = (self.x[:-1, None] + 2 * self.u[:-1, None] * sig + k[:, None] * sig**2).reshape(-1)
            S = S.reshape(N, self.sub)
            X = X.reshape(N, self.sub)
            f = frac                                       # fraction of the end phase's time
            if self.rest[0]:
                S[0], X[0] = self.s[0] + delta[0] * f**3, self.x[1] * f**4
            if self.rest[1]:
                g = 1.0 - f
                S[-1], X[-1] = self.s[-1] - delta[-1] * g**3, self.x[-2] * g**4
            self._S = np.append(S.reshape(-1), self.s[-1])
            self._X = np.maximum(np.append(X.reshape(-1), self.x[-1]), 0.0)
            self._U = 0.5 * np.diff(self._X) / np.diff(self._S)
            self._k = k
            # the end phases' durations (rest ends): τ = 3 Δ / ṡ at the inner end
            self._tau0 = 3 * delta[0] / np.sqrt(self.x[1]) if self.rest[0] else 0.0
            self._tau1 = 3 * delta[-1] / np.sqrt(self.x[-2]) if self.rest[1] else 0.0
        else:
            raise ValueError(f"unknown time law kind {self.kind!r}")
        sd = np.sqrt(self._X)
        den = sd[:-1] + sd[1:]
        if np.any(den <= 0):
            i = int(np.flatnonzero(den <= 0)[0])
            raise ValueError(f"time law stops inside the path (ṡ = 0 on both ends of step {i})")
        dT = 2 * np.diff(self._S) / den
        if self.kind == "c1_quadratic":        # the end phases' sub-steps exactly
            if self.rest[0]:
                dT[:self.sub] = self._tau0 / self.sub
            if self.rest[1]:
                dT[-self.sub:] = self._tau1 / self.sub
        self._T = np.concatenate([[0.0], np.cumsum(dT)])
        if self.kind == "const_accel":
            self.t_grid = self._T
        else:
            self.t_grid = self._T[:: self.sub]

    @property
    def duration(self) -> float:
        return float(self._T[-1])

    @property
    def sd(self) -> np.ndarray:
        """(N+1,) ṡ at the grid."""
        return np.sqrt(self.x)

    def eval(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(s, ṡ, s̈, s⃛) at the times t (n,), clipped to [0, duration].

        s⃛ is 0 for const_accel (it is an impulse at the grid points there)."""
        t = np.clip(np.asarray(t, float), 0.0, self._T[-1])
        S, X, U, T = self._S, self._X, self._U, self._T
        j = np.clip(np.searchsorted(T, t, side="right") - 1, 0, S.size - 2)
        dt = t - T[j]
        sd0 = np.sqrt(X[j])
        s = np.clip(S[j] + sd0 * dt + 0.5 * U[j] * dt**2, S[j], S[j + 1])
        if self.kind == "const_accel":
            sd = np.maximum(sd0 + U[j] * dt, 0.0)
            return s, sd, U[j].copy(), np.zeros_like(s)
        i = np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, self.s.size - 2)
        sig = s - self.s[i]
        k = self._k[i]
        x = np.maximum(self.x[i] + 2 * self.u[i] * sig + k * sig**2, 0.0)
        sd = np.sqrt(x)
        sdd = self.u[i] + k * sig
        sddd = k * sd
        if self.rest[0]:
            a = t < self._T[self.sub]          # (the end phases by the time grid)
            if np.any(a):
                f, sd1, tau = np.minimum(t[a] / self._tau0, 1.0), np.sqrt(self.x[1]), self._tau0
                s[a] = self.s[0] + (self.s[1] - self.s[0]) * f**3
                sd[a], sdd[a], sddd[a] = sd1 * f**2, 2 * sd1 * f / tau, 2 * sd1 / tau**2
        if self.rest[1]:
            b = t >= self._T[-self.sub - 1]
            if np.any(b):
                g, sdn, tau = (np.minimum((self._T[-1] - t[b]) / self._tau1, 1.0),
                               np.sqrt(self.x[-2]), self._tau1)
                s[b] = self.s[-1] - (self.s[-1] - self.s[-2]) * g**3
                sd[b], sdd[b], sddd[b] = sdn * g**2, -2 * sdn * g / tau, 2 * sdn / tau**2
        return s, sd, sdd, sddd


def check_times(law: "TimeLaw", t_have: np.ndarray, per_interval: int = 10) -> np.ndarray:
    """Times to add to ``t_have`` so that every grid interval holds ``per_interval`` samples
    (an interval with k < per_interval of them gets per_interval − k more, equally spaced
    from its left end), and the end time.  The check then covers ``t_have`` too."""
    tg = law.t_grid
    N = tg.size - 1
    have = np.bincount(np.clip(np.searchsorted(tg, t_have, side="right") - 1, 0, N - 1),
                       minlength=N)
    k = np.maximum(per_interval - have, 0)
    idx = np.repeat(np.arange(N), k)
    start = np.cumsum(k) - k
    j = np.arange(idx.size) - np.repeat(start, k)              # 0..k_i-1 within interval i
    frac = j / np.repeat(np.maximum(k, 1), k)
    return np.append(tg[idx] + np.diff(tg)[idx] * frac, tg[-1])


def joint_motion(path, s, sd, sdd, sddd=None, want_jerk=False):
    """q, q̇, q̈ (and q⃛) along p(s): q̇ = p' ṡ, q̈ = p' s̈ + p'' ṡ², q⃛ = p' s⃛ + 3 p'' ṡ s̈ + p''' ṡ³."""
    p, dp, ddp = path.derivs(s)
    dq = dp * sd
    ddq = dp * sdd + ddp * sd**2
    if not want_jerk:
        return p, dq, ddq, None
    dddp = path.third(s)
    return p, dq, ddq, dp * sddd + 3 * ddp * sd * sdd + dddp * sd**3
