"""Geometric paths p(s) for the retime stage, and the task's path velocities at the ends.

A path gives, at path parameters ``s`` (n,), the position and its derivatives
``p, p', p''`` (each (nq, n)), optionally ``p'''`` (for jerk limits) and the force the
world applies to the tool, ``f_env(s)`` (tip_dim, n).

Both kinds use a *time-like* parameter: ``s`` is the plan's time (``path: plan``) or the
task's nominal time (``path: waypoints``, knots at 0, each waypoint's ``t``, the duration).
So ṡ = 1 reproduces the plan, and a time profile given in the task (an ``ee_load`` profile, a
press window) is read at ``s``: the load belongs to the point of the path the plan (or the
task) reaches at that time, whatever time the retimed motion reaches it.
"""
from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ..trajectory import Trajectory


class GeometricPath:
    """p(s) on ``[s0, s1]``; subclasses implement :meth:`derivs` (and maybe :meth:`jerk`)."""

    s0: float
    s1: float
    nq: int
    tip_dim: int = 0

    def derivs(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(p, p', p'') at ``s`` (n,), each (nq, n)."""
        raise NotImplementedError

    def velocity(self, s: np.ndarray) -> np.ndarray:
        """p' (nq, n) alone (subclasses with a cheaper one override)."""
        return self.derivs(s)[1]

    def third(self, s: np.ndarray) -> np.ndarray:
        """p''' (nq, n) by central differences of p'' (subclasses with an exact one override).

        A path whose p'' jumps (a plan with piecewise-constant accelerations) has no finite
        p''' there; the jerk of *any* time law with ṡ > 0 is then unbounded at the jump.
        """
        h = 1e-5 * (self.s1 - self.s0)
        lo = np.clip(s - h, self.s0, self.s1)
        hi = np.clip(s + h, self.s0, self.s1)
        return (self.derivs(hi)[2] - self.derivs(lo)[2]) / np.maximum(hi - lo, 1e-300)

    def f_env(self, s: np.ndarray) -> np.ndarray | None:
        """(tip_dim, n) force the world applies to the tool, or None when there is none."""
        return None

    def breaks(self) -> np.ndarray:
        """Interior s where p'' (so the acceleration and torque rows) may jump: the grid
        takes them as points of its own (:func:`grid`).  None here."""
        return np.zeros(0)


class TrajectoryPath(GeometricPath):
    """The path of a planned trajectory, ``s`` = plan time: p = the plan's q(t), and p', p''
    its derivatives (one geometric curve).

    For a plan of polynomial pieces (trapezoidal, Hermite-Simpson) p is the transcription's
    own position polynomial, and p', p'' are *its* derivatives, not the plan's separate q̇
    and q̈ interpolants: those are other polynomials (the velocity state's), which differ
    from dq/dt of the position one between the knots (by rad/s on a coarse arm plan), and a
    retimed reference built from them would move at a velocity its own positions do not
    have.  Without pieces (Radau of degree > 3, multiple shooting) p, p', p'' come from
    ``Trajectory.sample``.
    """

    def __init__(self, traj: Trajectory, f_env_fn=None):
        if traj.ddq is None and traj.dense is None:
            raise ConfigError("retime path: the trajectory has no ddq (needed for p'')")
        self.traj = traj
        self.s0, self.s1 = float(traj.t[0]), float(traj.t[-1])
        self.nq = traj.nq
        self._f_env_fn = f_env_fn
        # a plan records f_env (zeros without ee_load or press windows); with no force at
        # any knot there is none in between either (press windows have knots on their edges)
        self._has_f = "f_env" in traj.extra and bool(np.any(traj.extra["f_env"] != 0))
        if "f_env" in traj.extra:
            self.tip_dim = traj.extra["f_env"].shape[0]
        if self.s1 <= self.s0:
            raise ConfigError(f"retime path: the trajectory spans no time ({self.s0}..{self.s1})")

    def _sample(self, s):
        """The trajectory at s (any order: Trajectory.sample wants sorted times); the last
        call is kept, since the stage asks for the path and its force at the same s."""
        s = np.asarray(s, float)
        last = getattr(self, "_last", None)
        if last is not None and last[0].shape == s.shape and np.array_equal(last[0], s):
            return last[1], last[2]
        order = np.argsort(s, kind="stable")
        smp = self.traj.sample(s[order])
        inv = np.empty_like(order)
        inv[order] = np.arange(order.size)
        self._last = (s.copy(), smp, inv)
        return smp, inv

    def derivs(self, s):
        pc = self.pieces(s)
        if pc is not None:                     # the plan's polynomials, evaluated directly
            return _horner(pc, self.nq, 0), _horner(pc, self.nq, 1), _horner(pc, self.nq, 2)
        smp, inv = self._sample(s)
        if smp.ddq is None:  # pragma: no cover - a dense sampler that gives no ddq
            raise ConfigError("retime path: the trajectory's sampler gives no ddq")
        return smp.q[:, inv], smp.dq[:, inv], smp.ddq[:, inv]

    def velocity(self, s):
        pc = self.pieces(s)
        return _horner(pc, self.nq, 1) if pc is not None else super().velocity(s)

    def pieces(self, s):
        """(table (11 nq, pieces), piece (n,), d (n,)) under each s, in the layout of
        ``DenseInterpolant.pieces`` (rows [p: c3 c2 c1 c0 | p': c3 c2 c1 c0 | p'': c2 c1 c0]),
        p being the plan's position polynomials and p', p'' their derivatives
        (:func:`geometric_table`); None when the trajectory has no polynomial pieces."""
        fn = getattr(self.traj.dense, "pieces", None)
        if fn is None:
            return None
        got = fn(np.asarray(s, float))
        if got is None:
            return None
        tab, j, d = got
        cached = getattr(self, "_geo", None)
        if cached is None or cached[0] is not tab:
            cached = self._geo = (tab, geometric_table(tab, self.nq))
        return cached[1], j, d

    def breaks(self):
        """The plan's interior knots: its position polynomials' p'' jumps there."""
        t = np.asarray(self.traj.t, float)
        return t[(t > self.s0) & (t < self.s1)]

    def f_env(self, s):
        if self._has_f:
            smp, inv = self._sample(s)
            return smp.extra["f_env"][:, inv]
        if self._f_env_fn is not None:
            return self._f_env_fn(np.asarray(s, float))
        return None


class QuinticPath(TrajectoryPath):
    """The path of a planned trajectory for jerk-limited retiming: the C² quintic Hermite
    curve through the plan's knots with the plan's q, q̇ and q̈ there, p', p'', p''' its own
    derivatives (one geometric curve, like :class:`TrajectoryPath`).

    The transcription's position polynomial is only C¹ (a Hermite-Simpson cubic's p'' jumps
    at every knot) and no time law with ṡ > 0 there keeps the jerk bounded; its q̇ polynomial
    is smooth but is not the derivative of its positions.  The quintic is both: at the knots
    it *is* the plan (position, velocity and the acceleration the dynamics and torques were
    solved with), p'' is continuous and p''' is bounded, jumping only at the knots (where the
    jerk rows hold on both sides, :func:`.jerk.jerk_rows`).
    """

    def __init__(self, traj: Trajectory, f_env_fn=None):
        super().__init__(traj, f_env_fn=f_env_fn)
        if traj.ddq is None or traj.dq is None:
            raise ConfigError("retime path: jerk limits need the plan's q̇ and q̈ at its knots")
        t = np.asarray(traj.t, float)
        q, v, a = (np.asarray(x, float) for x in (traj.q, traj.dq, traj.ddq))
        h = np.diff(t)
        dp = q[:, 1:] - q[:, :-1]
        v0, v1, a0, a1 = h * v[:, :-1], h * v[:, 1:], h * h * a[:, :-1], h * h * a[:, 1:]
        # p(τ) = Σ c_k τ^k, τ = (s − t_i) / h_i, matching p, h p', h² p'' at τ = 0 and 1
        self._c = np.stack([q[:, :-1], v0, 0.5 * a0,
                            10 * dp - 6 * v0 - 4 * v1 - 1.5 * a0 + 0.5 * a1,
                            -15 * dp + 8 * v0 + 7 * v1 + 1.5 * a0 - a1,
                            6 * dp - 3 * v0 - 3 * v1 - 0.5 * a0 + 0.5 * a1])   # (6, nq, pieces)
        self._t, self._h = t, h

    def _eval(self, s, order: int) -> np.ndarray:
        """The order-th derivative (nq, n) at s (a knot belongs to the piece on its right)."""
        s = np.asarray(s, float)
        j = np.clip(np.searchsorted(self._t, s, side="right") - 1, 0, self._h.size - 1)
        h = self._h[j]
        tau = (s - self._t[j]) / h
        c = self._c[:, :, j]                                  # (6, nq, n)
        out = np.zeros(c.shape[1:])
        for k in range(5, order - 1, -1):                     # Horner on d^order/dτ^order
            fac = float(np.prod(np.arange(k - order + 1, k + 1)))
            out = out * tau + fac * c[k]
        return out / h ** order

    def derivs(self, s):
        return self._eval(s, 0), self._eval(s, 1), self._eval(s, 2)

    def velocity(self, s):
        return self._eval(s, 1)

    def third(self, s):
        return self._eval(s, 3)

    def pieces(self, s):
        return None

    def breaks(self):
        """None: p'' is continuous (p''' jumps at the knots, where the jerk rows sit)."""
        return np.zeros(0)


class SplinePath(GeometricPath):
    """A C² cubic spline through knots (s_k, q_k) (scipy ``CubicSpline``).

    End conditions (``ends``): ``natural``: clamped to the task's end velocity where it is
    given and non-zero (then ṡ = 1 there, the parameter being time-like), natural (p'' = 0)
    otherwise, which keeps a non-zero tangent at an end where the motion starts or stops
    (ṡ = 0 there); two knots give the straight line.  ``clamped``: p' = 0 at both ends
    (toppra's ``SplineInterpolator(..., bc_type="clamped")``), a path that leaves and reaches
    its ends at rest whatever ṡ does there.
    """

    def __init__(self, s_knots, q_knots, dq_start=None, dq_end=None, f_env_fn=None,
                 ends: str = "natural"):
        s_knots = np.asarray(s_knots, float)
        q_knots = np.asarray(q_knots, float)            # (nq, n_knots)
        zero = np.zeros(q_knots.shape[0])
        if ends == "clamped":
            bc0 = bc1 = (1, zero)
        elif ends == "natural":
            bc0 = (1, np.asarray(dq_start, float)) if _nonzero(dq_start) else (2, zero)
            bc1 = (1, np.asarray(dq_end, float)) if _nonzero(dq_end) else (2, zero)
        else:
            raise ConfigError(f"path_ends must be natural or clamped, got {ends!r}",
                              "retime.path_ends")
        from scipy.interpolate import CubicSpline   # here: scipy.interpolate takes 0.6 s to import
        self.spline = CubicSpline(s_knots, q_knots, axis=1, bc_type=(bc0, bc1))
        self.s0, self.s1 = float(s_knots[0]), float(s_knots[-1])
        self.nq = q_knots.shape[0]
        self._f_env_fn = f_env_fn
        c3, c2, c1, c0 = self.spline.c                       # each (pieces, nq)
        z = np.zeros_like(c3)
        # rows [p: c3 c2 c1 c0 | p': its cubic | p'': its quadratic] as DenseInterpolant.pieces
        self._table = np.ascontiguousarray(np.hstack(
            [c3, c2, c1, c0, z, 3 * c3, 2 * c2, c1, z, 6 * c3, 2 * c2]))

    def derivs(self, s):
        s = np.asarray(s, float)
        return self.spline(s), self.spline(s, 1), self.spline(s, 2)

    def velocity(self, s):
        return self.spline(np.asarray(s, float), 1)

    def pieces(self, s):
        """The cubic piece under each s: (coefficient table (11·nq, pieces): p's c3 c2 c1 c0,
        p' as a cubic, p'' as a quadratic, nq rows each, in d = s − knot; the piece of each s
        (n,); d (n,)).  Past the ends the end pieces are extrapolated, as scipy does."""
        s = np.asarray(s, float)
        x = self.spline.x
        j = np.clip(np.searchsorted(x, s, side="right") - 1, 0, x.size - 2)
        return self._table.T, j, s - x[j]

    def third(self, s):
        # p''' is piecewise constant and jumps at the knots; take the one-sided value inside
        # the interval a point belongs to (a knot belongs to the interval on its right).
        return self.spline(np.asarray(s, float), 3)

    def f_env(self, s):
        return None if self._f_env_fn is None else self._f_env_fn(np.asarray(s, float))


def geometric_table(tab: np.ndarray, nq: int) -> np.ndarray:
    """The piece table (11 nq, pieces) of the curve given by ``tab``'s position rows: p' and
    p'' rows replaced by the derivatives of p = c3 d³ + c2 d² + c1 d + c0, i.e.
    p' = 3 c3 d² + 2 c2 d + c1, p'' = 6 c3 d + 2 c2 (same layout, so the batched evaluators
    read it unchanged; a (pieces, 11 nq) C-ordered array viewed transposed, as the plan's)."""
    c3, c2, c1, c0 = (np.asarray(tab[k * nq:(k + 1) * nq]) for k in range(4))
    z = np.zeros_like(c3)
    out = np.vstack([c3, c2, c1, c0, z, 3 * c3, 2 * c2, c1, z, 6 * c3, 2 * c2])
    return np.ascontiguousarray(out.T).T


def _horner(pieces, nq: int, which: int) -> np.ndarray:
    """p (which 0), p' (1) or p'' (2) (nq, n) from ``pieces`` = (table (11 nq, pieces),
    piece of each sample (n,), d (n,)) as laid out by ``pieces()``."""
    tab, j, d = pieces
    start = (0, 4 * nq, 8 * nq)[which]
    c = tab[start:start + 4 * nq, j] if which < 2 else tab[start:start + 3 * nq, j]
    start = 0
    deg = (3, 3, 2)[which]
    out = c[start:start + nq]
    for k in range(1, deg + 1):
        out = out * d + c[start + k * nq:start + (k + 1) * nq]
    return out


def grid(path: GeometricPath, gridpoints: int) -> np.ndarray:
    """The retime grid: ``gridpoints`` equally spaced points on [s0, s1], and every break of
    the path (:meth:`GeometricPath.breaks`) with a point just before it.

    Where p'' jumps, a row evaluated at a grid point sees only one side of the jump; with a
    break b on the grid and a point at b − ε (ε = 10⁻⁶ of the grid spacing) the rows hold
    on both sides (the interval [b − ε, b] is in the left piece but for its end).  An equally
    spaced point closer than a quarter spacing to a break gives way to it.
    """
    s0, s1 = path.s0, path.s1
    s = np.linspace(s0, s1, gridpoints)
    br = np.unique(np.asarray(path.breaks(), float))
    if br.size == 0:
        return s
    h = (s1 - s0) / (gridpoints - 1)
    eps = 1e-6 * h
    br = br[(br > s0 + 10 * eps) & (br < s1 - 10 * eps)]
    if br.size == 0:
        return s
    near = np.abs(s[1:-1, None] - br[None, :]).min(axis=1) < 0.25 * h
    keep = np.concatenate([[True], ~near, [True]])
    return np.unique(np.concatenate([s[keep], br, br - eps]))


def _nonzero(v) -> bool:
    return v is not None and bool(np.any(np.asarray(v, float) != 0.0))


# ---------------------------------------------------------------------------------------
def task_force_fn(problem, model):
    """s -> (tip_dim, n) world force on the tool from the task: −ee_load (constant, or its
    profile read at s) plus, inside a press window, force · normal.  None if neither."""
    task = problem.task
    load = task.ee_load
    press = task.contact.press if task.contact is not None else None
    if load is None and press is None:
        return None
    model.require_tip("task.ee_load / task.contact.press in retime")
    dim = model.tip_dim

    def f(s):
        s = np.atleast_1d(np.asarray(s, float))
        out = np.zeros((dim, s.size))
        if load is not None:
            out -= np.asarray(load.force_at(s), float).reshape(dim, s.size)
        if press is not None:
            n = np.asarray(task.contact.surface.normal, float).reshape(dim, 1)
            inside = (s >= press.start) & (s <= press.end)
            out += press.force * n * inside[None, :]
        return out

    return f


def waypoint_path(problem, model) -> SplinePath:
    """Spline through start.q, the task's joint waypoints and goal.q, knots at their times."""
    task = problem.task
    if task.start.q is None or task.goal.q is None:
        raise ConfigError("path: waypoints needs task.start.q and task.goal.q", "retime.path")
    T = task.T_guess
    s, qs = [0.0], [np.asarray(task.start.q, float)]
    for k, wp in enumerate(task.waypoints):
        if wp.q is None:
            raise ConfigError(f"path: waypoints needs joint-space waypoints; task.waypoints[{k}] "
                              "is given in task space (ee)", "retime.path")
        s.append(float(wp.t))
        qs.append(np.asarray(wp.q, float))
    s.append(T)
    qs.append(np.asarray(task.goal.q, float))
    if np.any(np.diff(s) <= 0):
        raise ConfigError(f"path: waypoints needs increasing knot times 0 < t_k < duration, got {s}",
                          "retime.path")
    ends = getattr(problem.retime, "path_ends", None) or "natural"
    return SplinePath(s, np.column_stack(qs), task.start.dq, task.goal.dq,
                      f_env_fn=task_force_fn(problem, model), ends=ends)


def end_speeds(problem, path: GeometricPath, rtol: float = 1e-3) -> tuple[float, float]:
    """ṡ at the ends: |q̇| / |p'| when the task gives a non-zero end velocity along the path.

    An omitted end velocity is taken as rest (ṡ = 0): the retimed motion stops there.
    """
    out = []
    for name, state, s in (("start", problem.task.start, path.s0), ("goal", problem.task.goal, path.s1)):
        dq = state.dq
        if not _nonzero(dq):
            out.append(0.0)
            continue
        dq = np.asarray(dq, float)
        tangent = path.derivs(np.array([s]))[1][:, 0]
        nt = float(np.linalg.norm(tangent))
        if nt < 1e-12:
            raise ConfigError(f"task.{name}.dq is non-zero but the path does not move at its "
                              f"{name} (p' = 0)", f"task.{name}.dq")
        sd = float(dq @ tangent) / nt**2
        if sd <= 0 or np.linalg.norm(dq - sd * tangent) > rtol * np.linalg.norm(dq) + 1e-9:
            raise ConfigError(f"task.{name}.dq = {dq.tolist()} is not along the path tangent "
                              f"{tangent.tolist()} at its {name}; a retimed path can only move "
                              "along itself", f"task.{name}.dq")
        out.append(sd)
    return out[0], out[1]
