"""Transcriptions: how a continuous trajectory becomes finitely many numbers.

Every scheme lays out the same thing: N intervals on a mesh of knots, and in each interval
``m`` points at local positions ``nodes`` (fractions of the interval, the first is 0; the
next interval's first point, the knot at 1, closes it). All points carry q, q̇, τ (and q̈ in
the implicit form), so a trajectory of P = N m + 1 points is a set of (n, P) matrices.

A scheme provides, for one interval of length h (s ∈ [0, 1] the local time):

* ``defect_function``  the equality constraints that tie the points to ẋ = F, x = [q; q̇],
  F = [q̇; q̈], as a CasADi Function (SX inside) that the OCP maps over the horizon;
* ``weights``          quadrature ∫ L dt ≈ h Σ_i w_i L_i over the m + 1 points;
* ``du``               dτ/ds at the points from the scheme's τ interpolant (for ∫|τ̇|²);
* ``interpolate``      the scheme's own interpolant between the points (numpy), which the
                       Plan's dense trajectory and the error estimates use.

Register a new scheme in :data:`TRANSCRIPTIONS`; the OCP only talks to this interface.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import ClassVar

import casadi as ca
import numpy as np

from ..choices import PLAN_METHODS, check_registry


# ---------------------------------------------------------------------------------------
# Lagrange polynomials on [0, 1]
@lru_cache(maxsize=128)
def _lagrange_coefficients(nodes: tuple, derivative: int) -> np.ndarray:
    """(len(nodes), deg+1) power-basis coefficients (highest first) of each Lagrange basis
    polynomial through ``nodes`` (or of its derivative), built once per node set."""
    nodes_a = np.asarray(nodes, float)
    rows = []
    for r in range(nodes_a.size):
        others = np.delete(nodes_a, r)
        p = np.poly1d(others, r=True) / np.prod(nodes_a[r] - others)
        if derivative:
            p = np.polyder(p, derivative)
        c = np.atleast_1d(p.coeffs)
        rows.append(np.concatenate([np.zeros(nodes_a.size - c.size), c]))
    return np.array(rows)


def lagrange_matrix(nodes: np.ndarray, s: np.ndarray, derivative: int = 0) -> np.ndarray:
    """(len(s), len(nodes)) values (or derivatives) of the Lagrange basis through ``nodes``."""
    C = _lagrange_coefficients(tuple(float(v) for v in np.asarray(nodes, float).ravel()),
                               int(derivative))
    s = np.atleast_1d(np.asarray(s, float))
    V = s[:, None] ** np.arange(C.shape[1] - 1, -1, -1)[None, :]     # (S, deg+1)
    return V @ C.T


def rk4_nodes(f, x, dt, S: int) -> tuple[list, list]:
    """The S + 1 nodes of S classical RK4 steps of size dt from x and f at each, f(x, s)
    with s the fraction of the interval (x (nx,) or (nx, N) with dt (N,): all at once)."""
    xs, fs = [x], [f(x, 0.0)]
    for i in range(S):
        s0 = i / S
        k1 = fs[-1]
        k2 = f(x + dt / 2 * k1, s0 + 0.5 / S)
        k3 = f(x + dt / 2 * k2, s0 + 0.5 / S)
        k4 = f(x + dt * k3, s0 + 1.0 / S)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        xs.append(x)
        fs.append(f(x, (i + 1) / S))
    return xs, fs


@dataclass
class Interp:
    """The scheme's interpolant on one interval at local times s (all (n, len(s)))."""

    x: np.ndarray        # (nx, S) state [q; q̇]
    xdot: np.ndarray     # (nx, S) its time derivative (from the interpolant, not the model)
    u: np.ndarray        # (nu, S) τ


class Transcription:
    """Interface of a scheme (see the module docstring)."""

    name: ClassVar[str] = ""
    order: ClassVar[float] = 0.0      # expected order of the local error (for mesh refinement)

    def __init__(self, degree: int = 3, substeps: int = 4):
        self.degree = int(degree)
        self.substeps = int(substeps)

    # -- layout ----------------------------------------------------------------------------
    nodes: np.ndarray                 # (m,) local positions of the points, nodes[0] = 0
    weights: np.ndarray               # (m+1,) quadrature weights (sum 1) over points + next knot
    du: np.ndarray                    # (m+1, m+1) dτ/ds at the points from τ at the points
    midpoint_quadrature: bool = False  # integrate with Simpson on the interval's average

    @property
    def m(self) -> int:
        return len(self.nodes)

    @property
    def u_free_at_start(self) -> bool:
        """True when τ at the first point is not a collocation point of the scheme."""
        return False

    # -- symbolic --------------------------------------------------------------------------
    def nz(self, nq: int) -> int:
        """Extra per-interval variables (implicit-form stage accelerations); 0 for most."""
        return 0

    def defect_function(self, nx: int, nu: int, ne: int, dyn) -> ca.Function:
        """``defect(h, X (nx, m+1), F (nx, m+1), U (nu, m+1), Z (nz, 1), E (ne, m+1))``
        -> ``(d (nx m, 1), c (nc, 1))``: collocation defects and internal equalities."""
        raise NotImplementedError

    #: False where the defects do not read F (multiple shooting integrates the model itself)
    defect_reads_F: ClassVar[bool] = True

    def end_state_function(self, nx: int, nu: int, ne: int, dyn, implicit: bool = True) -> ca.Function:
        """The interval's end state that its last point's defect rows fix, from the rest of
        the interval (the stage-wise layout's dynamics x_{k+1} = Φ_k, :mod:`.stagewise`):
        ``end(h, X (nx, m), F (nx, m), U (nu, m+1), Z (nz, 1), E (ne, m+1), y) -> x_end``,
        X, F the interval's first m points. ``y`` is what else of the end point the rows
        read: collocation, implicit: the end's q̈ (F_end = [q̇_end; y]), both q_end and q̇_end
        solved; collocation, explicit: the end's q̇ (x_end = [q_end; y]), only q_end solved
        (the q̇ rows read the end's q̈ = FD(q_end, q̇_end, τ_end) and stay path rows);
        multiple shooting: nothing (0 rows), x_end the integrator's."""
        raise NotImplementedError

    # -- numeric ---------------------------------------------------------------------------
    def interpolate(self, s: np.ndarray, h: float, X: np.ndarray, F: np.ndarray,
                    U: np.ndarray, E: np.ndarray, dyn_num=None) -> Interp:
        raise NotImplementedError

    #: True where :meth:`interpolate_many` evaluates samples of many intervals at once
    vectorized_interpolant: ClassVar[bool] = False

    def poly_coefficients(self, h: np.ndarray, X: np.ndarray, F: np.ndarray):
        """The interpolant of every interval as polynomials in d = t − t_k: states
        (4, nx, N) and their derivative (3, nx, N), highest power first; None where the
        interpolant is not a cubic (Radau of degree > 3, multiple shooting).  h (N,), X, F
        (nx, m+1, N) the intervals' point values."""
        return None

    def interpolate_many(self, s: np.ndarray, h: np.ndarray, X: np.ndarray, F: np.ndarray,
                         U: np.ndarray) -> Interp:
        """:meth:`interpolate` at S samples, each in its own interval: ``s`` (S,) local
        times, ``h`` (S,) interval lengths, X, F (nx, m+1, S), U (nu, m+1, S) the interval's
        point values gathered per sample."""
        raise NotImplementedError

    def describe(self) -> str:
        return self.name


def _inverse_of_constant(blk, what: str) -> ca.DM:
    """The inverse of a constant SX block (``what`` names it in the error), with the
    rounding-level entries of a block-structured inverse set to exact zeros (the joints
    stay apart in the SX it multiplies)."""
    if not blk.is_constant():
        raise ValueError(f"{what} is not constant")
    Ai = np.linalg.inv(np.array(ca.DM(blk)))
    Ai[np.abs(Ai) < 1e-14 * np.abs(Ai).max()] = 0.0
    return ca.DM(Ai)


class _Collocation(Transcription):
    """Schemes whose defects only need h, X and F."""

    def _defects(self, h, X, F):
        raise NotImplementedError

    def defect_function(self, nx, nu, ne, dyn):
        m = self.m
        h = ca.SX.sym("h")
        X = ca.SX.sym("X", nx, m + 1)
        F = ca.SX.sym("F", nx, m + 1)
        U = ca.SX.sym("U", nu, m + 1)
        Z = ca.SX.sym("Z", 0, 1)
        E = ca.SX.sym("E", ne, m + 1)
        d = ca.vec(self._defects(h, X, F))
        return ca.Function(f"defect_{self.name}", [h, X, F, U, Z, E], [d, ca.SX(0, 1)],
                           ["h", "X", "F", "U", "Z", "E"], ["d", "c"])

    def end_state_function(self, nx, nu, ne, dyn, implicit=True):
        """The last point's nx defect rows d_g are linear in the end state once the end's
        q̈ (implicit) or q̇ (explicit) is given: d_g = A x_s + b, x_s the solved part, A
        block upper triangular ([[A_qq, A_qv], [0, A_vv]], A_qq and A_vv constant, A_qv
        may hold h), so x_s = −A⁻¹ b by back substitution, in SX (see
        :meth:`Transcription.end_state_function`)."""
        m, nq = self.m, nx // 2
        h = ca.SX.sym("h")
        X = ca.SX.sym("X", nx, m)
        F = ca.SX.sym("F", nx, m)
        U = ca.SX.sym("U", nu, m + 1)
        Z = ca.SX.sym("Z", 0, 1)
        E = ca.SX.sym("E", ne, m + 1)
        y = ca.SX.sym("y", nq)
        q1 = ca.SX.sym("q1", nq)
        if implicit:
            v1 = ca.SX.sym("v1", nq)
            x1, f1, s = ca.vertcat(q1, v1), ca.vertcat(v1, y), ca.vertcat(q1, v1)
            rows = nx
        else:
            a1 = ca.SX.sym("a1", nq)                # the q rows do not read it (checked)
            x1, f1, s = ca.vertcat(q1, y), ca.vertcat(y, a1), q1
            rows = nq
        dg = ca.vec(self._defects(h, ca.horzcat(X, x1), ca.horzcat(F, f1)))[-nx:][:rows]
        A = ca.jacobian(dg, s)
        if ca.depends_on(A, s) or (not implicit and ca.depends_on(dg, a1)):
            raise ValueError(f"{self.name}: the last point's defect rows are not linear in "
                             "the end state")
        b = ca.substitute(dg, s, ca.SX.zeros(s.shape))

        def inv_const(blk, what):
            return _inverse_of_constant(blk, f"{self.name}: the end state's {what} block of "
                                             "the last point's defect rows")

        Aqq = A[:nq, :nq]
        if implicit:
            Avq, Avv, Aqv = A[nq:, :nq], A[nq:, nq:], A[:nq, nq:]
            if Avq.nnz() and not (Avq.is_constant() and ca.DM(Avq).is_zero()):
                raise ValueError(f"{self.name}: the q̇ rows of the last point read its q")
            v_end = -ca.mtimes(inv_const(Avv, "q̇"), b[nq:])
            q_end = -ca.mtimes(inv_const(Aqq, "q"), b[:nq] + ca.mtimes(Aqv, v_end))
        else:
            v_end = y
            q_end = -ca.mtimes(inv_const(Aqq, "q"), b)
        return ca.Function(f"end_state_{self.name}", [h, X, F, U, Z, E, y],
                           [ca.vertcat(q_end, v_end)],
                           ["h", "X", "F", "U", "Z", "E", "y"], ["x_end"])

    def interval_state_function(self, nx: int) -> ca.Function:
        """Implicit form: F = [q̇; q̈] with q̇ a state, so every defect row of the interval is
        linear in its states once its q̈ are given. The states at points 1..m (the interior
        points and the end) follow from the first point's:
        ``states(h, x0 (nx, 1), A (nq, m+1)) -> X (nx, m)``, A the q̈ at the m + 1 points.
        The rows are block upper triangular in s = [q; q̇] at points 1..m, as the last
        point's are (:meth:`end_state_function`): the q̇ rows read no q, and the q rows' and
        the q̇ rows' own blocks are constant, so s follows by back substitution, in SX
        (the stage-wise layout solves the interior points' states out of Fatrop's stages,
        :mod:`.stagewise`)."""
        m, nq = self.m, nx // 2
        h = ca.SX.sym("h")
        x0 = ca.SX.sym("x0", nx)
        A = ca.SX.sym("A", nq, m + 1)
        Qu, Vu = ca.SX.sym("Qu", nq, m), ca.SX.sym("Vu", nq, m)
        X = ca.horzcat(x0, ca.vertcat(Qu, Vu))
        d = ca.vec(self._defects(h, X, ca.vertcat(X[nq:, :], A)))
        rq = [j * nx + i for j in range(m) for i in range(nq)]
        rv = [j * nx + nq + i for j in range(m) for i in range(nq)]
        sq, sv = ca.vec(Qu), ca.vec(Vu)
        s = ca.vertcat(sq, sv)
        J = ca.jacobian(d, s)
        if ca.depends_on(J, s):
            raise ValueError(f"{self.name}: the defect rows are not linear in the states")
        b = ca.substitute(d, s, ca.SX.zeros(s.shape))
        Jqq, Jqv = J[rq, :nq * m], J[rq, nq * m:]
        Jvq, Jvv = J[rv, :nq * m], J[rv, nq * m:]
        if Jvq.nnz() and not (Jvq.is_constant() and ca.DM(Jvq).is_zero()):
            raise ValueError(f"{self.name}: the q̇ rows read q")

        what = f"{self.name}: the %s block of the defect rows"
        v = -ca.mtimes(_inverse_of_constant(Jvv, what % "q̇"), b[rv])
        q = -ca.mtimes(_inverse_of_constant(Jqq, what % "q"), b[rq] + ca.mtimes(Jqv, v))
        Xu = ca.vertcat(ca.reshape(q, nq, m), ca.reshape(v, nq, m))
        return ca.Function(f"interval_states_{self.name}", [h, x0, A], [Xu],
                           ["h", "x0", "A"], ["X"])


class Trapezoidal(_Collocation):
    """x_{k+1} − x_k − h/2 (F_k + F_{k+1}) = 0; τ linear, states quadratic."""

    name = "trapezoidal"
    order = 2.0
    nodes = np.array([0.0])
    weights = np.array([0.5, 0.5])
    du = np.array([[-1.0, 1.0], [-1.0, 1.0]])

    def _defects(self, h, X, F):
        return X[:, 1] - X[:, 0] - h / 2 * (F[:, 0] + F[:, 1])

    def interpolate(self, s, h, X, F, U, E, dyn_num=None):
        s = np.asarray(s, float)[None, :]
        x = X[:, :1] + h * (F[:, :1] * s + 0.5 * (F[:, 1:2] - F[:, :1]) * s**2)
        xdot = F[:, :1] + (F[:, 1:2] - F[:, :1]) * s
        u = U[:, :1] + (U[:, 1:2] - U[:, :1]) * s
        return Interp(x, xdot, u)

    vectorized_interpolant = True

    def poly_coefficients(self, h, X, F):
        f0, f1 = F[:, 0], F[:, 1]
        z = np.zeros_like(f0)
        return (np.stack([z, (f1 - f0) / (2 * h), f0, X[:, 0]]),
                np.stack([z, (f1 - f0) / h, f0]))

    def interpolate_many(self, s, h, X, F, U):
        f0, f1 = F[:, 0], F[:, 1]
        x = X[:, 0] + h * (f0 * s + 0.5 * (f1 - f0) * s**2)
        return Interp(x, f0 + (f1 - f0) * s, U[:, 0] + (U[:, 1] - U[:, 0]) * s)


class HermiteSimpson(_Collocation):
    """Separated Hermite–Simpson:
    x_m − (x_k + x_{k+1})/2 − h/8 (F_k − F_{k+1}) = 0,
    x_{k+1} − x_k − h/6 (F_k + 4 F_m + F_{k+1}) = 0;  τ quadratic, states cubic."""

    name = "hermite_simpson"
    order = 4.0
    nodes = np.array([0.0, 0.5])
    weights = np.array([1.0, 4.0, 1.0]) / 6.0
    du = lagrange_matrix([0.0, 0.5, 1.0], [0.0, 0.5, 1.0], derivative=1)

    def _defects(self, h, X, F):
        x0, xm, x1 = X[:, 0], X[:, 1], X[:, 2]
        f0, fm, f1 = F[:, 0], F[:, 1], F[:, 2]
        return ca.horzcat(xm - (x0 + x1) / 2 - h / 8 * (f0 - f1),
                          x1 - x0 - h / 6 * (f0 + 4 * fm + f1))

    def interpolate(self, s, h, X, F, U, E, dyn_num=None):
        s = np.asarray(s, float)[None, :]
        f0, fm, f1 = F[:, :1], F[:, 1:2], F[:, 2:3]
        x = X[:, :1] + h * (f0 * s + 0.5 * (-3 * f0 + 4 * fm - f1) * s**2
                            + (2 * f0 - 4 * fm + 2 * f1) * s**3 / 3)
        xdot = f0 + (-3 * f0 + 4 * fm - f1) * s + (2 * f0 - 4 * fm + 2 * f1) * s**2
        u = U @ lagrange_matrix([0.0, 0.5, 1.0], s[0]).T
        return Interp(x, xdot, u)

    vectorized_interpolant = True

    def poly_coefficients(self, h, X, F):
        f0, fm, f1 = F[:, 0], F[:, 1], F[:, 2]
        a, b = -3 * f0 + 4 * fm - f1, 2 * f0 - 4 * fm + 2 * f1
        return (np.stack([b / (3 * h**2), a / (2 * h), f0, X[:, 0]]),
                np.stack([b / h**2, a / h, f0]))

    def interpolate_many(self, s, h, X, F, U):
        f0, fm, f1 = F[:, 0], F[:, 1], F[:, 2]
        a, b = -3 * f0 + 4 * fm - f1, 2 * f0 - 4 * fm + 2 * f1
        x = X[:, 0] + h * (f0 * s + 0.5 * a * s**2 + b * s**3 / 3)
        L = lagrange_matrix([0.0, 0.5, 1.0], s)                     # (S, 3)
        return Interp(x, f0 + a * s + b * s**2, np.einsum("nrs,sr->ns", U, L))


class Radau(_Collocation):
    """Legendre–Gauss–Radau collocation of degree d: states are the Lagrange polynomial
    through τ_0 = 0 and the d Radau points τ_1..τ_d = 1, and
    Σ_r ℓ̇_r(τ_j) x_r − h F_j = 0, j = 1..d.  τ is the degree d−1 polynomial through the
    collocation points; the quadrature is Radau's (weight 0 at τ_0)."""

    name = "radau"

    def __init__(self, degree: int = 3, substeps: int = 4):
        super().__init__(degree, substeps)
        d = self.degree
        if not 1 <= d <= 9:
            raise ValueError(f"radau degree must be 1..9, got {d}")
        tau = np.array(ca.collocation_points(d, "radau"))
        self.points = np.concatenate([[0.0], tau])           # (d+1,)
        self.nodes = self.points[:-1]
        self.C = lagrange_matrix(self.points, self.points, derivative=1)   # (d+1, d+1)
        # quadrature: ∫_0^1 ℓ_j over the collocation-point basis
        w = np.zeros(d + 1)
        for j in range(d):
            others = np.delete(tau, j)
            p = np.poly1d(others, r=True) / np.prod(tau[j] - others)
            P = np.polyint(p)
            w[j + 1] = P(1.0) - P(0.0)
        self.weights = w
        du = np.zeros((d + 1, d + 1))
        du[:, 1:] = lagrange_matrix(tau, self.points, derivative=1)
        self.du = du
        # τ at the first point (not collocated) from the polynomial through the others
        self.u0_row = lagrange_matrix(tau, [0.0])[0]          # (d,)

    order = property(lambda self: 2.0 * self.degree - 1.0)

    @property
    def u_free_at_start(self) -> bool:
        return True

    def _defects(self, h, X, F):
        D = ca.DM(self.C[1:, :])                 # (d, d+1)
        return ca.mtimes(X, D.T) - h * F[:, 1:]

    def interpolate(self, s, h, X, F, U, E, dyn_num=None):
        s = np.asarray(s, float)
        L = lagrange_matrix(self.points, s)
        dL = lagrange_matrix(self.points, s, derivative=1)
        Lu = lagrange_matrix(self.points[1:], s)
        return Interp(X @ L.T, X @ dL.T / h, U[:, 1:] @ Lu.T)

    vectorized_interpolant = True

    def interpolate_many(self, s, h, X, F, U):
        L = lagrange_matrix(self.points, s)
        dL = lagrange_matrix(self.points, s, derivative=1)
        Lu = lagrange_matrix(self.points[1:], s)
        return Interp(np.einsum("nrs,sr->ns", X, L), np.einsum("nrs,sr->ns", X, dL) / h,
                      np.einsum("nrs,sr->ns", U[:, 1:], Lu))

    def describe(self):
        return f"radau(degree={self.degree})"


class MultipleShooting(Transcription):
    """RK4 with ``substeps`` steps per interval, τ (and f_env) linear between the knots:
    x_{k+1} − Φ_h(x_k; τ_k, τ_{k+1}) = 0. In the implicit form each stage's q̈ is a variable
    with M q̈ + h(q, q̇) − Jᵀ f_env = B τ at that stage (no M⁻¹ anywhere)."""

    name = "multiple_shooting"
    order = 4.0
    nodes = np.array([0.0])
    weights = np.array([0.5, 0.5])
    # τ is linear in the interval: Simpson's rule on it (with the midpoint average) is
    # exact for ∫|τ|² dt, where the trapezoid's rule would add an O(h²) error
    midpoint_quadrature = True
    du = np.array([[-1.0, 1.0], [-1.0, 1.0]])

    def __init__(self, degree: int = 3, substeps: int = 4, implicit: bool = True):
        super().__init__(degree, substeps)
        self.implicit = implicit

    def z_layout(self) -> list[tuple[str, float]]:
        """What each block of Z is ('x': a state, 'a': a q̈) and at which local time s.

        Implicit RK4 is *lifted*: every stage state and stage q̈ is a variable, tied by
        linear equalities, so each nonlinear row (the dynamics at one stage) involves one
        stage only and the Hessian stays block-sparse."""
        if not self.implicit:
            return []
        S, out = self.substeps, []
        for i in range(S):
            s0, s1, sm = i / S, (i + 1) / S, (i + 0.5) / S
            out += [("x", sm), ("x", sm), ("x", s1), ("a", s0), ("a", sm), ("a", sm), ("a", s1)]
            if i < S - 1:
                out.append(("x", s1))
        return out

    def nz(self, nq):
        return sum(2 * nq if k == "x" else nq for k, _ in self.z_layout())

    def _substep_offsets(self, nx: int) -> list[tuple[int, int, int | None]]:
        """Implicit RK4's layout, substep by substep (see :meth:`defect_function`):
        ``(z, c, end)``, z the row of Z where its stage states X2, X3, X4 start (then its
        four stage q̈), c the row of the stage equations where its four residuals start
        (then the ties of X2, X3, X4), ``end`` the row of Z of its end state (a variable,
        tied by a row after them; None for the last substep, whose end is the knot)."""
        nq, S = nx // 2, self.substeps
        out, z, c = [], 0, 0
        for i in range(S):
            end = z + 3 * nx + 4 * nq if i < S - 1 else None
            out.append((z, c, end))
            z += 3 * nx + 4 * nq + (nx if end is not None else 0)
            c += 4 * nq + 3 * nx + (nx if end is not None else 0)
        return out

    def substep_ends(self, nx: int) -> np.ndarray:
        """The rows of Z that hold the substeps' end states (q, then q̇, substep by
        substep): states on the trajectory, at s = i/S (the nlp bounds them)."""
        return np.array([r for _, _, e in self._substep_offsets(nx) if e is not None
                         for r in range(e, e + nx)], int)

    def lifted_states(self, nx: int):
        """Implicit RK4: inside a substep the lifted stage states X2, X3, X4 are linear in
        the substep's start state and its stage q̈ (RK4 with the accelerations given), so
        they follow from them: ``(states(h, X0 (nx, S), A (nq, 4 S)) -> Zx, zx, za, zb,
        ties)``. X0 the substeps' start states (the knot's, then Z's substep ends), A the
        stage q̈ in Z's order, Zx the stage states in Z's order; ``zx`` / ``za`` / ``zb``
        the rows of Z that are stage states / stage q̈ / substep ends, ``ties`` the rows of
        the stage equations c that tie the stage states (the residual at each stage and
        the substep ends' ties stay rows). The substep ends stay variables, so that a stage
        state reads only its own substep's variables and the Hessian stays block-sparse.
        The stage-wise layout solves the stage states out of Fatrop's stages with it
        (:mod:`.stagewise`)."""
        nq, S = nx // 2, self.substeps
        zx, za, ties = [], [], []
        for z, c, _ in self._substep_offsets(nx):
            zx += range(z, z + 3 * nx)                       # X2, X3, X4
            za += range(z + 3 * nx, z + 3 * nx + 4 * nq)     # the stage q̈
            ties += range(c + 4 * nq, c + 4 * nq + 3 * nx)   # X2, X3, X4 - (...)
        zb = self.substep_ends(nx)
        h = ca.SX.sym("h")
        X0 = ca.SX.sym("X0", nx, S)
        A = ca.SX.sym("A", nq, 4 * S)
        dt = h / S
        out = []
        for i in range(S):
            x = X0[:, i]
            a = [A[:, 4 * i + j] for j in range(4)]
            X2 = x + dt / 2 * ca.vertcat(x[nq:], a[0])
            X3 = x + dt / 2 * ca.vertcat(X2[nq:], a[1])
            X4 = x + dt * ca.vertcat(X3[nq:], a[2])
            out += [X2, X3, X4]
        fn = ca.Function("lifted_states_rk4", [h, X0, A], [ca.vertcat(*out)],
                         ["h", "X0", "A"], ["Zx"])
        return fn, np.array(zx, int), np.array(za, int), zb, np.array(ties, int)

    def residual_stages(self, nx: int) -> dict:
        """Implicit RK4: where each stage's dynamics residual sits (see
        :meth:`defect_function`), for derivatives assembled per stage: ``row`` its first row
        in the interval's stage equations c, ``xz`` the row of Z holding its state (q, then
        q̇), −1 for the interval's first knot, ``az`` the row of Z holding its q̈, ``s`` its
        local time in the interval (τ and f_env are linear between the knots there)."""
        nq, S = nx // 2, self.substeps
        row, xz, az, sl = [], [], [], []
        x_at = -1                                   # the substep's start state
        for i, (z, c, end) in enumerate(self._substep_offsets(nx)):
            s0, sm, s1 = i / S, (i + 0.5) / S, (i + 1) / S
            states = [x_at, z, z + nx, z + 2 * nx]  # x, X2, X3, X4
            for j, t in enumerate((s0, sm, sm, s1)):
                row.append(c + j * nq)
                xz.append(states[j])
                az.append(z + 3 * nx + j * nq)
                sl.append(t)
            x_at = end                              # the substep's end: the next start
        return {"row": np.array(row, int), "xz": np.array(xz, int), "az": np.array(az, int),
                "s": np.array(sl, float)}

    def defect_function(self, nx, nu, ne, dyn, sym=ca.SX):
        """``dyn`` is a :class:`~workbench.plan.ocp.Dynamics` (explicit ``acceleration`` or
        implicit ``residual``); ``sym`` ``ca.MX`` builds it as an MX graph, for a ``dyn``
        whose Functions are compiled (they cannot be called on SX)."""
        nq = nx // 2
        S = self.substeps
        h = sym.sym("h")
        X = sym.sym("X", nx, 2)
        F = sym.sym("F", nx, 2)
        U = sym.sym("U", nu, 2)
        Z = sym.sym("Z", self.nz(nq), 1)
        E = sym.sym("E", ne, 2)
        dt = h / S
        cons = []

        def ue(sl):
            return U[:, 0] + (U[:, 1] - U[:, 0]) * sl, E[:, 0] + (E[:, 1] - E[:, 0]) * sl

        x = X[:, 0]
        if self.implicit:
            off = [0]

            def take(n):
                v = Z[off[0]:off[0] + n]
                off[0] += n
                return v

            for i in range(S):
                s0, sm, s1 = i / S, (i + 0.5) / S, (i + 1) / S
                X2, X3, X4 = take(nx), take(nx), take(nx)
                a = [take(nq) for _ in range(4)]
                xs = [x, X2, X3, X4]
                for j, sl in enumerate((s0, sm, sm, s1)):
                    u, e = ue(sl)
                    cons.append(dyn.residual(xs[j][:nq], xs[j][nq:], a[j], u, e))
                K = [ca.vertcat(xs[j][nq:], a[j]) for j in range(4)]
                cons += [X2 - (x + dt / 2 * K[0]), X3 - (x + dt / 2 * K[1]),
                         X4 - (x + dt * K[2])]
                xn = x + dt / 6 * (K[0] + 2 * K[1] + 2 * K[2] + K[3])
                if i < S - 1:
                    x = take(nx)
                    cons.append(x - xn)
                else:
                    x = xn
        else:
            def f(xs, sl):
                u, e = ue(sl)
                return ca.vertcat(xs[nq:], dyn.acceleration(xs[:nq], xs[nq:], u, e))

            for i in range(S):
                s0 = i / S
                k1 = f(x, s0)
                k2 = f(x + dt / 2 * k1, s0 + 0.5 / S)
                k3 = f(x + dt / 2 * k2, s0 + 0.5 / S)
                k4 = f(x + dt * k3, s0 + 1.0 / S)
                x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        d = X[:, 1] - x
        c = ca.vertcat(*cons) if cons else sym(0, 1)
        return ca.Function("defect_multiple_shooting", [h, X, F, U, Z, E], [d, c],
                           ["h", "X", "F", "U", "Z", "E"], ["d", "c"])

    defect_reads_F = False

    def end_state_function(self, nx, nu, ne, dyn, implicit=True):
        """The integrator's end state: d = X[:, 1] − Φ(X[:, 0], U, Z, E) (F is not read),
        so Φ = −d at X[:, 1] = 0 (see :meth:`Transcription.end_state_function`), on the
        defect function's own inputs."""
        fd = self.defect_function(nx, nu, ne, dyn)
        h, X2, F2, U, Z, E = fd.sx_in()
        X, F = X2[:, 0], F2[:, 0]
        zero = ca.SX.zeros(nx, 1)
        y = ca.SX.sym("y", 0, 1)
        d, _ = fd(h, ca.horzcat(X, zero), ca.horzcat(F, zero), U, Z, E)
        return ca.Function("end_state_multiple_shooting", [h, X, F, U, Z, E, y], [-d],
                           ["h", "X", "F", "U", "Z", "E", "y"], ["x_end"])

    def interpolate(self, s, h, X, F, U, E, dyn_num=None):
        """RK4 from the knot (numerically, with the model's forward dynamics), then the
        cubic Hermite interpolant between the substep nodes."""
        s = np.asarray(s, float)
        S = self.substeps
        nx = X.shape[0]
        nq = nx // 2

        def f(x, sl):
            u = U[:, 0] + (U[:, 1] - U[:, 0]) * sl
            e = E[:, 0] + (E[:, 1] - E[:, 0]) * sl
            return np.concatenate([x[nq:], dyn_num(x[:nq], x[nq:], u, e)])

        dt = h / S
        xs, fs = rk4_nodes(f, X[:, 0].copy(), dt, S)
        xs, fs = np.array(xs).T, np.array(fs).T            # (nx, S+1)
        i = np.clip((s * S).astype(int), 0, S - 1)
        r = s * S - i
        h00, h10, h01, h11 = 2 * r**3 - 3 * r**2 + 1, r**3 - 2 * r**2 + r, -2 * r**3 + 3 * r**2, r**3 - r**2
        d00, d10, d01, d11 = 6 * r**2 - 6 * r, 3 * r**2 - 4 * r + 1, -6 * r**2 + 6 * r, 3 * r**2 - 2 * r
        xv = h00 * xs[:, i] + h10 * dt * fs[:, i] + h01 * xs[:, i + 1] + h11 * dt * fs[:, i + 1]
        xd = (d00 * xs[:, i] + d10 * dt * fs[:, i] + d01 * xs[:, i + 1]
              + d11 * dt * fs[:, i + 1]) / dt
        u = U[:, :1] + (U[:, 1:2] - U[:, :1]) * s[None, :]
        return Interp(xv, xd, u)

    def describe(self):
        return f"multiple_shooting(rk4, substeps={self.substeps})"


TRANSCRIPTIONS: dict[str, type[Transcription]] = {
    "trapezoidal": Trapezoidal,
    "hermite_simpson": HermiteSimpson,
    "radau": Radau,
    "multiple_shooting": MultipleShooting,
}
check_registry("plan.method", TRANSCRIPTIONS, PLAN_METHODS)


def make_transcription(spec) -> Transcription:
    """The scheme a :class:`~workbench.problem.PlanSpec` names (registry dispatch)."""
    cls = TRANSCRIPTIONS[spec.method]
    if cls is MultipleShooting:
        return cls(degree=spec.degree, substeps=spec.substeps,
                   implicit=spec.dynamics == "implicit")
    return cls(degree=spec.degree, substeps=spec.substeps)
