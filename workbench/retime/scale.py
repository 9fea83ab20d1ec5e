"""The retime problem in normalised units, so that its answer does not depend on how the path
parameter happens to be scaled.

A path's parameter is time-like (the plan's time, or the task's nominal time for a waypoint
path), so a path that the limits let run 10⁴ times faster than its nominal time has ṡ ~ 10⁴,
ṡ² ~ 10⁸, and a tiny path (a 10⁻⁷ rad move) even more: toppra's LP tolerances are absolute,
and there it returns a slow profile with no limit active, or finds no controllable set at all.
The methods therefore solve in

    σ = (s − s0) / S ∈ [0, 1]   (S = s1 − s0),    τ = t / T0,

with T0 an estimate of the motion's duration from the limits themselves
(:meth:`Scale.estimate`), so that the squared speed X = (dσ/dτ)² and the acceleration
U = d²σ/dτ² are O(1) whatever the nominal duration or the size of the path.  With
c = (S / T0)²:  x = ṡ² = c X,  u = s̈ = (S / T0²) U, and a row |A u + B x + C| ≤ lim reads
|(A S/T0²) U + (B c) X + C| ≤ lim (C and the limits keep their units), the speed bound
X ≤ x_max / c, a damping term d ṡ = (d √c) √X.  The result is mapped back exactly
(:meth:`Scale.to_x`); only the numbers the solvers see change.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .constraints import PathConstraints
from .feasible import FeasibleSets


@dataclass(frozen=True)
class Scale:
    s0: float
    S: float          # the path's parameter span
    T0: float         # the time unit of the normalised problem [s]

    @property
    def c(self) -> float:
        """x = c X."""
        return (self.S / self.T0) ** 2

    @property
    def u_factor(self) -> float:
        """u = u_factor · U."""
        return self.S / self.T0 ** 2

    @staticmethod
    def estimate(pc: PathConstraints) -> "Scale":
        """T0 from the limits along the path (original units): at every grid point the
        squared speed each limit allows alone, ignoring the others and the path's
        reachability (the speed bound x_max, lim / |B| for a row, and 2 S lim / |A| for
        accelerating over the whole path); c = (S / T0)² is their median."""
        s0, s1 = float(pc.s[0]), float(pc.s[-1])
        S = s1 - s0
        est = pc.x_max.astype(float).copy()
        if pc.m:
            L = pc.lim[None, :]
            with np.errstate(divide="ignore", invalid="ignore"):
                xb = np.where(np.abs(pc.B) > 0, L / np.abs(pc.B), np.inf).min(axis=1)
                xa = np.where(np.abs(pc.A) > 0, 2 * S * L / np.abs(pc.A), np.inf).min(axis=1)
            est = np.minimum(est, np.minimum(xa, xb))
        good = est[np.isfinite(est) & (est > 0)]
        c = float(np.median(good)) if good.size else 1.0
        if not (np.isfinite(c) and c > 0):
            c = 1.0
        return Scale(s0, S, S / np.sqrt(c))

    # -- original -> normalised ------------------------------------------------------------
    def sigma(self, s) -> np.ndarray:
        return (np.asarray(s, float) - self.s0) / self.S

    def speed(self, sd: float) -> float:
        """dσ/dτ of the path speed ṡ."""
        return float(sd) / np.sqrt(self.c)

    def constraints(self, pc: PathConstraints) -> PathConstraints:
        c, S, k = self.c, self.S, np.sqrt(self.c)
        return replace(pc, s=self.sigma(pc.s), A=pc.A * self.u_factor, B=pc.B * c,
                       x_max=pc.x_max / c, vel=pc.vel * k, dp=pc.dp * S, ddp=pc.ddp * S * S,
                       d=None if pc.d is None else pc.d * k,
                       x_inner=None if pc.x_inner is None else pc.x_inner / c)

    def jerk_rows(self, rows: dict) -> dict:
        """:func:`.jerk.jerk_rows` (original units) for the normalised problem: path
        derivatives in σ (× S, S², S³), limits in τ (× T0³), offsets in σ (/ S)."""
        S = self.S
        out = {"lim": np.asarray(rows["lim"], float) * self.T0 ** 3}
        for end in ("l", "r"):
            out[f"dp_{end}"] = rows[f"dp_{end}"] * S
            out[f"ddp_{end}"] = rows[f"ddp_{end}"] * S ** 2
            out[f"dddp_{end}"] = rows[f"dddp_{end}"] * S ** 3
        out["inner"] = [(idx, sig / S, dp * S, ddp * S ** 2, dddp * S ** 3)
                        for idx, sig, dp, ddp, dddp in rows.get("inner", [])]
        return out

    # -- normalised -> original ------------------------------------------------------------
    def to_x(self, X) -> np.ndarray:
        return np.asarray(X, float) * self.c

    def to_u(self, U) -> np.ndarray:
        return np.asarray(U, float) * self.u_factor

    def sets(self, fs: FeasibleSets) -> FeasibleSets:
        """The feasible sets of the normalised problem in the original units."""
        return replace(fs, lo=fs.lo * self.c, hi=fs.hi * self.c)
