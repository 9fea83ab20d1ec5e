"""The peer comparison: the same optimal control problem solved by the workbench, by a plain
CasADi Opti script and by the tools a user would pick instead (rockit, Drake).

A suite with ``stage: peers`` names the peer of each case with the grid key ``bench.peer``
(keys under ``bench.`` are the case's own settings, not problem overrides)::

    stage: peers
    grid: {bench.peer: [workbench, plain_casadi, rockit_ms, rockit_dc, drake_dircol]}

Peers (each from the same "rest" guess: q linear from start to goal, q̇ = 0, τ = 0; Ipopt
with MUMPS at the problem's ``plan.options.tol``, default 1e-8; exact Hessian):

- ``workbench``: ``plan(problem)`` with ``plan.starts: [rest]``; its time is the whole
  call less its build (``build_s``), the verification after the solve included;
  ``workbench_explicit`` the same with ``plan.dynamics: explicit``.
- ``plain_casadi``: CasADi Opti, Hermite-Simpson separated with explicit dynamics
  q̈ = M⁻¹(Bτ − Cq̇ − g − ∂F/∂q̇), the formulation of ``benchmarks/plain_casadi_hs.py``
  (there for the two-link arm by hand; here with the problem's model).
- ``rockit_ms`` / ``rockit_dc``: rockit (``pip install rockit-meco``), multiple shooting
  (one RK4 step an interval) / direct collocation (Legendre, degree 3), controls
  piecewise constant, on the same model's explicit dynamics.
- ``drake_dircol``: Drake's ``DirectCollocation`` (cubic Hermite states, linear inputs,
  trapezoidal running cost) on a ``MultibodyPlant`` of the same arm (``pip install
  drake``; the builtin two-link arm, or a URDF model without locked joints), solved with
  Drake's Ipopt.

Every case's time is the median of its timed repeats of the *solve* (the problem built once,
before them); ``build_s`` is the build, ``cold_s`` the build and the first solve (what a
one-off script pays: rockit transcribes in its first solve). The objectives are compared with the workbench's in
the summary (:func:`peer_section`): the transcriptions differ (piecewise constant controls,
a trapezoidal cost), so the same optimum is judged at a relative difference of at most
``OBJECTIVE_RTOL``. A peer whose package is not installed is not run: the runner prints one
``skipped`` line naming the package and the extra to install (:func:`missing`).
"""
from __future__ import annotations

import importlib.util
import statistics
import time

import numpy as np

from ..errors import ConfigError

#: relative objective difference below which two peers are at the same optimum (the
#: transcriptions differ at O(h^2..h^4); on the two-link swing-up at N = 100 they agree to
#: about 0.5 %, while its distinct local optima are 34, 56, 59 and 70)
OBJECTIVE_RTOL = 0.01
PEER_KEY = "bench.peer"
REQUIRES = {"rockit_ms": "rockit", "rockit_dc": "rockit", "drake_dircol": "pydrake"}
PACKAGE = {"rockit": "rockit-meco", "pydrake": "drake"}
PEERS = ("workbench", "workbench_explicit", "plain_casadi", "rockit_ms", "rockit_dc",
         "drake_dircol")


def missing(peer: str) -> str | None:
    """Why ``peer`` cannot run here (its package is not importable), or None."""
    mod = REQUIRES.get(peer)
    if mod is None or importlib.util.find_spec(mod) is not None:
        return None
    return (f"{mod} is not installed (pip install {PACKAGE[mod]}, or pip install -e "
            "\".[peers]\")")


# ---------------------------------------------------------------------------------------
class Task:
    """The parts of a problem every peer can state: fixed duration, minimum effort, start
    and goal fixed, bounds on q, q̇ and τ."""

    def __init__(self, problem, model):
        t = problem.task
        bad = [k for k, v in (("task.duration", t.free_time), ("task.waypoints", t.waypoints),
                              ("task.obstacles", t.obstacles), ("task.contact", t.contact),
                              ("task.ee_load", t.ee_load)) if v]
        o = t.objective
        if o.time or o.energy or o.smoothness or not o.effort:
            bad.append("task.objective")
        if problem.plan.method != "hermite_simpson":
            bad.append("plan.method")
        for side in ("start", "goal"):
            s = getattr(t, side)
            if s.q is None or s.dq is None:
                bad.append(f"task.{side}")
        if bad:
            raise ConfigError("the peer comparison states only a fixed-duration, "
                              "minimum-effort, rest-to-rest style task (start and goal q, dq "
                              "given; bounds on q, dq, tau; Hermite-Simpson); not "
                              + ", ".join(bad), bad[0])
        nq = model.nq
        self.model, self.nq, self.nu = model, nq, model.nu
        self.T = float(t.duration)
        self.N = int(problem.plan.intervals)
        self.w = float(o.effort)
        self.q0 = np.broadcast_to(np.asarray(t.start.q, float), (nq,)).copy()
        self.q1 = np.broadcast_to(np.asarray(t.goal.q, float), (nq,)).copy()
        self.dq0 = np.broadcast_to(np.asarray(t.start.dq, float), (nq,)).copy()
        self.dq1 = np.broadcast_to(np.asarray(t.goal.dq, float), (nq,)).copy()
        L = model.limits
        self.qlo, self.qhi = np.asarray(L.q_lower, float), np.asarray(L.q_upper, float)
        self.dqmax, self.taumax = np.asarray(L.dq_max, float), np.asarray(L.tau_max, float)
        self.tol = float((problem.plan.options or {}).get("tol", 1e-8))
        self.max_iter = int((problem.plan.options or {}).get("max_iter", 3000))
        s = np.linspace(0.0, 1.0, self.N + 1)
        self.q_guess = self.q0[:, None] + (self.q1 - self.q0)[:, None] * s[None, :]

    def f(self):
        """x = (q, q̇), u = τ -> ẋ, an SX Function of the model's forward dynamics."""
        import casadi as ca
        x, u = ca.SX.sym("x", 2 * self.nq), ca.SX.sym("u", self.nu)
        q, dq = x[:self.nq], x[self.nq:]
        return ca.Function("f", [x, u], [ca.vertcat(dq, self.model.forward_dynamics(q, dq, u))])

    def ipopt(self):
        return {"print_level": 0, "sb": "yes", "tol": self.tol, "linear_solver": "mumps",
                "max_iter": self.max_iter}


def _finite_bounds(lo, hi):
    return [(i, lo[i], hi[i]) for i in range(len(lo)) if np.isfinite(lo[i]) or np.isfinite(hi[i])]


def _bounded(opti_bounded, lo, hi, expr_rows):
    """Constraints lo <= e <= hi on the rows with a finite bound."""
    import casadi as ca
    out = []
    for i in range(len(lo)):
        if np.isfinite(lo[i]) or np.isfinite(hi[i]):
            a = lo[i] if np.isfinite(lo[i]) else -ca.inf
            b = hi[i] if np.isfinite(hi[i]) else ca.inf
            out.append(opti_bounded(a, expr_rows[i], b))
    return out


# ---------------------------------------------------------------------------------------
class Solver:
    """One peer's problem, built once: ``solve()`` -> (success, objective, iterations)."""
    build_s: float = 0.0


class Workbench(Solver):
    def __init__(self, problem, model, task, dynamics=None):
        self.problem = problem.model_copy(deep=True)
        self.problem.plan.starts = ["rest"]
        if dynamics is not None:
            self.problem.plan.dynamics = dynamics
        self.model = model

    def solve(self):
        from workbench.plan import plan
        t0 = time.perf_counter()
        p = plan(self.problem, model=self.model)
        wall = time.perf_counter() - t0
        self.build_s = float(p.build_s)
        self.last = p
        return bool(p.success), float(p.objective), int(p.iterations), wall - float(p.build_s)


class PlainCasadi(Solver):
    def __init__(self, problem, model, task):
        import casadi as ca
        t0 = time.perf_counter()
        n, N, T = task.nq, task.N, task.T
        f = task.f()
        opti = ca.Opti()
        X = opti.variable(2 * n, N + 1); U = opti.variable(task.nu, N + 1)
        Xm = opti.variable(2 * n, N); Um = opti.variable(task.nu, N)
        dt = T / N
        Fk = f.map(N + 1)(X, U); Fm = f.map(N)(Xm, Um)
        opti.subject_to(ca.vec(Xm - (X[:, :-1] + X[:, 1:]) / 2 - dt / 8 * (Fk[:, :-1] - Fk[:, 1:])) == 0)
        opti.subject_to(ca.vec(X[:, 1:] - X[:, :-1] - dt / 6 * (Fk[:, :-1] + 4 * Fm + Fk[:, 1:])) == 0)
        tm = task.taumax
        for Y in (U, Um):
            _bounded(opti.bounded, -tm, tm, [Y[i, :] for i in range(task.nu)])
        for Y in (X, Xm):
            _bounded(opti.bounded, task.qlo, task.qhi, [Y[i, :] for i in range(n)])
            _bounded(opti.bounded, -task.dqmax, task.dqmax, [Y[n + i, :] for i in range(n)])
        opti.subject_to(X[:, 0] == np.concatenate([task.q0, task.dq0]))
        opti.subject_to(X[:, -1] == np.concatenate([task.q1, task.dq1]))
        J = task.w * dt / 6 * (ca.sumsqr(U[:, :-1]) + 4 * ca.sumsqr(Um) + ca.sumsqr(U[:, 1:]))
        opti.minimize(J)
        g = np.zeros((2 * n, N + 1)); g[:n] = task.q_guess
        opti.set_initial(X, g)
        opti.set_initial(Xm, (g[:, :-1] + g[:, 1:]) / 2)
        opti.solver("ipopt", {"expand": True, "print_time": False}, task.ipopt())
        self.opti, self.J = opti, J
        self.build_s = time.perf_counter() - t0

    def solve(self):
        t0 = time.perf_counter()
        try:
            sol = self.opti.solve()
            ok, stats, obj = True, sol.stats(), float(sol.value(self.J))
        except RuntimeError:
            stats = self.opti.stats()
            ok, obj = False, float(self.opti.debug.value(self.J))
        wall = time.perf_counter() - t0
        return ok and bool(stats.get("success")), obj, int(stats.get("iter_count", -1)), wall


class Rockit(Solver):
    def __init__(self, problem, model, task, method):
        import casadi as ca
        import rockit
        t0 = time.perf_counter()
        n = task.nq
        f = task.f()
        ocp = rockit.Ocp(T=task.T)
        q, dq, u = ocp.state(n), ocp.state(n), ocp.control(task.nu)
        xd = f(ca.vertcat(q, dq), u)
        ocp.set_der(q, xd[:n]); ocp.set_der(dq, xd[n:])
        ocp.subject_to(ocp.at_t0(q) == task.q0); ocp.subject_to(ocp.at_t0(dq) == task.dq0)
        ocp.subject_to(ocp.at_tf(q) == task.q1); ocp.subject_to(ocp.at_tf(dq) == task.dq1)
        for i, lo, hi in _finite_bounds(-task.taumax, task.taumax):
            ocp.subject_to(lo <= (u[i] <= hi))
        for i, lo, hi in _finite_bounds(task.qlo, task.qhi):
            if np.isfinite(lo):
                ocp.subject_to(lo <= q[i])
            if np.isfinite(hi):
                ocp.subject_to(q[i] <= hi)
        for i, lo, hi in _finite_bounds(-task.dqmax, task.dqmax):
            ocp.subject_to(lo <= (dq[i] <= hi))
        ocp.add_objective(task.w * ocp.integral(ca.sumsqr(u)))
        ocp.solver("ipopt", {"expand": True, "print_time": False, "ipopt": task.ipopt()})
        if method == "ms":
            ocp.method(rockit.MultipleShooting(N=task.N, M=1, intg="rk"))
        else:
            ocp.method(rockit.DirectCollocation(N=task.N, M=1, degree=3, scheme="legendre"))
        # q linear in t (rockit's DirectCollocation fails on a matrix of values); q̇, τ: 0
        ocp.set_initial(q, ca.DM(task.q0) + ca.DM(task.q1 - task.q0) * ocp.t / task.T)
        self.ocp = ocp
        self.build_s = time.perf_counter() - t0    # rockit transcribes in its first solve

    def solve(self):
        t0 = time.perf_counter()
        try:
            sol = self.ocp.solve()
            stats, ok = sol.stats, True
            obj = float(sol.value(self.ocp.objective))
        except RuntimeError:
            stats, ok = self.ocp._method.opti.stats(), False
            obj = float(self.ocp.debug.value(self.ocp.objective)) if hasattr(self.ocp, "debug") \
                else float("nan")
        wall = time.perf_counter() - t0
        return ok and bool(stats.get("success")), obj, int(stats.get("iter_count", -1)), wall


class DrakeDircol(Solver):
    def __init__(self, problem, model, task):
        from pydrake.all import (DirectCollocation, IpoptSolver, PiecewisePolynomial,
                                 SolverOptions)
        t0 = time.perf_counter()
        plant, context = _drake_plant(problem, model, task)
        N, T = task.N, task.T
        nu = task.nu
        dc = DirectCollocation(plant, context, num_time_samples=N + 1, minimum_time_step=T / N,
                               maximum_time_step=T / N,
                               input_port_index=plant.get_actuation_input_port().get_index())
        dc.AddEqualTimeIntervalsConstraints()
        prog = dc.prog()
        u = dc.input()
        x = dc.state()
        dc.AddRunningCost(task.w * sum(u[i] * u[i] for i in range(nu)))
        for i in range(nu):
            if np.isfinite(task.taumax[i]):
                dc.AddConstraintToAllKnotPoints(u[i] <= task.taumax[i])
                dc.AddConstraintToAllKnotPoints(-task.taumax[i] <= u[i])
        n = task.nq
        for i in range(n):
            if np.isfinite(task.qlo[i]):
                dc.AddConstraintToAllKnotPoints(task.qlo[i] <= x[i])
            if np.isfinite(task.qhi[i]):
                dc.AddConstraintToAllKnotPoints(x[i] <= task.qhi[i])
            if np.isfinite(task.dqmax[i]):
                dc.AddConstraintToAllKnotPoints(x[n + i] <= task.dqmax[i])
                dc.AddConstraintToAllKnotPoints(-task.dqmax[i] <= x[n + i])
        prog.AddBoundingBoxConstraint(np.concatenate([task.q0, task.dq0]),
                                      np.concatenate([task.q0, task.dq0]), dc.initial_state())
        prog.AddBoundingBoxConstraint(np.concatenate([task.q1, task.dq1]),
                                      np.concatenate([task.q1, task.dq1]), dc.final_state())
        ts = np.linspace(0.0, T, N + 1)
        xg = np.zeros((2 * n, N + 1)); xg[:n] = task.q_guess
        dc.SetInitialTrajectory(PiecewisePolynomial.ZeroOrderHold(ts, np.zeros((nu, N + 1))),
                                PiecewisePolynomial.FirstOrderHold(ts, xg))
        self.prog, self.solver = prog, IpoptSolver()
        opts = SolverOptions()
        for k, v in task.ipopt().items():
            if k not in ("sb", "linear_solver"):   # Drake's Ipopt has SPRAL, not MUMPS
                opts.SetOption(IpoptSolver.id(), k, v)
        self.opts = opts
        self.build_s = time.perf_counter() - t0

    def solve(self):
        t0 = time.perf_counter()
        res = self.solver.Solve(self.prog, None, self.opts)
        wall = time.perf_counter() - t0
        # Drake's IpoptSolverDetails carries no iteration count
        return bool(res.is_success()), float(res.get_optimal_cost()), None, wall


def _drake_plant(problem, model, task):
    """A MultibodyPlant of the problem's arm: the builtin two-link arm (bodies and joints
    from the model's parameters, angles from +x, gravity −y, joint damping b1, b2), or the
    URDF as written (no locked joints)."""
    from pydrake.all import (FixedOffsetFrame, MultibodyPlant, Parser, RevoluteJoint,
                             RigidTransform, RotationalInertia, SpatialInertia)
    spec = problem.model
    plant = MultibodyPlant(0.0)
    if getattr(spec, "builtin", None) == "two_link_planar":
        p = dict(model.params)
        b1 = plant.AddRigidBody("link1", SpatialInertia.MakeFromCentralInertia(
            p["m1"], [p["lc1"], 0, 0], RotationalInertia(1e-9, p["I1"], p["I1"])))
        b2 = plant.AddRigidBody("link2", SpatialInertia.MakeFromCentralInertia(
            p["m2"], [p["lc2"], 0, 0], RotationalInertia(1e-9, p["I2"], p["I2"])))
        elbow = plant.AddFrame(FixedOffsetFrame("elbow", b1.body_frame(),
                                                RigidTransform([p["l1"], 0.0, 0.0])))
        j1 = plant.AddJoint(RevoluteJoint("j1", plant.world_frame(), b1.body_frame(),
                                          [0, 0, 1], p.get("b1", 0.0)))
        j2 = plant.AddJoint(RevoluteJoint("j2", elbow, b2.body_frame(), [0, 0, 1],
                                          p.get("b2", 0.0)))
        for j in (j1, j2):
            plant.AddJointActuator(j.name(), j)
        plant.mutable_gravity_field().set_gravity_vector([0.0, -p["g"], 0.0])
    elif getattr(spec, "urdf", None):
        if getattr(spec, "lock", None):
            raise ConfigError("the Drake peer loads the URDF as written: no locked joints",
                              "model.lock")
        Parser(plant).AddModels(str(problem.base_dir / spec.urdf))
    else:
        raise ConfigError("the Drake peer knows the builtin two_link_planar arm and URDF "
                          "models", "model")
    plant.Finalize()
    if plant.num_positions() != task.nq or plant.num_actuators() != task.nu:
        raise ConfigError(f"the Drake plant has {plant.num_positions()} positions and "
                          f"{plant.num_actuators()} actuators, the model {task.nq} and "
                          f"{task.nu}", "model")
    return plant, plant.CreateDefaultContext()


def _version(peer: str) -> str:
    from importlib.metadata import PackageNotFoundError, version
    dist = PACKAGE.get(REQUIRES.get(peer, ""), "casadi")
    try:
        return f"{dist} {version(dist)}"
    except PackageNotFoundError:
        return dist


def build(peer: str, problem, model, task):
    if peer == "workbench":
        return Workbench(problem, model, task)
    if peer == "workbench_explicit":
        return Workbench(problem, model, task, dynamics="explicit")
    if peer == "plain_casadi":
        return PlainCasadi(problem, model, task)
    if peer == "rockit_ms":
        return Rockit(problem, model, task, "ms")
    if peer == "rockit_dc":
        return Rockit(problem, model, task, "dc")
    if peer == "drake_dircol":
        return DrakeDircol(problem, model, task)
    raise ConfigError(f"unknown peer {peer!r} (expected one of {', '.join(PEERS)})", PEER_KEY)


def stage_peers(problem, spec: dict) -> dict:
    """The ``peers`` stage of a bench case: build the case's peer once, solve it ``warmup``
    times untimed and ``repeats`` times timed (see the module docstring)."""
    peer = str((spec.get("settings") or {}).get(PEER_KEY, "workbench"))
    why = missing(peer)
    if why is not None:
        return {"status": "skipped", "success": False, "peer": peer, "error": why}
    model = problem.build_model()
    task = Task(problem, model)
    t0 = time.perf_counter()
    s = build(peer, problem, model, task)
    for i in range(int(spec.get("warmup", 1))):
        s.solve()
        if i == 0:      # the build and the first solve: what a one-off script pays
            cold = time.perf_counter() - t0
    budget = spec.get("repeat_budget_s")
    outs, spent = [], 0.0
    for _ in range(max(1, int(spec.get("repeats", 1)))):
        outs.append(s.solve())
        spent += outs[-1][3]
        if budget is not None and spent >= budget:
            break
    ok, obj, it, _ = outs[-1]
    times = [o[3] for o in outs]
    return {"status": "ok" if ok else "failed", "success": ok, "peer": peer,
            "objective": obj, "iterations": it, "build_s": float(s.build_s),
            "cold_s": cold if int(spec.get("warmup", 1)) else None,
            "peer_version": _version(peer),
            "solve_s": statistics.median(times), "solve_s_min": min(times),
            "solve_s_max": max(times), "n_timed": len(outs), "objective_rtol": OBJECTIVE_RTOL}


# ---------------------------------------------------------------------------------------
def peer_section(records: list[dict], skipped: list[dict] = ()) -> list[str]:
    """Markdown lines: per problem, each peer's objective against the workbench's (the
    same optimum within ``OBJECTIVE_RTOL``) and its time ÷ the workbench's and ÷ the plain
    script's (same run); the peers that were skipped, and why."""
    from ..text import number
    md = ["## Peers: the same optimum, time ratios", "",
          f"Same optimum: the objective within {100 * OBJECTIVE_RTOL:g} % of the workbench's "
          "(the transcriptions differ). Ratios are of `solve_s` (median of the timed "
          "solves; the workbench's is the whole `plan()` call less its build) inside this "
          "run.", ""]
    probs = list(dict.fromkeys(str(r.get("problem")) for r in records))
    probs += [p for p in dict.fromkeys(str(r.get("problem")) for r in skipped) if p not in probs]
    for prob in probs:
        rs = [r for r in records if str(r.get("problem")) == prob]
        by = {str(r.get("peer") or (r.get("params") or {}).get(PEER_KEY)): r for r in rs}
        ref = by.get("workbench")
        plain = by.get("plain_casadi")
        rows = []
        for peer, r in by.items():
            ok = r.get("status") == "ok"
            obj = r.get("objective")
            same = ""
            if ok and ref is not None and ref.get("status") == "ok" and obj is not None:
                d = abs(obj - ref["objective"]) / max(abs(ref["objective"]), 1e-12)
                same = f"{'yes' if d <= OBJECTIVE_RTOL else 'NO'} ({100 * d:.2f} %)"
            t = r.get("solve_s") if ok else None

            def ratio(other):
                if t is None or other is None or other.get("status") != "ok" \
                        or not other.get("solve_s"):
                    return ""
                return f"{t / other['solve_s']:.2f}x"
            rows.append([peer, str(r.get("status")), number(r.get("iterations"), "int"),
                         number(obj, ".6g"), same, number(r.get("build_s"), ".3g"),
                         number(r.get("cold_s"), ".3g"), number(t, ".3g"), ratio(ref),
                         ratio(plain)])
        md += [f"### `{prob}`", "",
               "| peer | status | iter | objective | same optimum | build s | build + first "
               "solve s | solve s | ÷ workbench | ÷ plain script |",
               "|---|---|---|---|---|---|---|---|---|---|"]
        md += ["| " + " | ".join(row) + " |" for row in rows]
        for r in skipped:
            if str(r.get("problem")) == prob:
                md.append(f"| {r.get('peer')} | skipped | | | | | | | | |")
        md.append("")
    if skipped:
        md += [f"- skipped `{r.get('problem')}` {r.get('peer')}: {r.get('error')}"
               for r in skipped] + [""]
    return md
