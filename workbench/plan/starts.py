"""A deterministic family of starting guesses for the planner (``plan.starts``).

Ipopt returns *a* local optimum, and which one depends on the guess. ``plan.starts``
names a family of starts; every start is solved, each result is kept, and the best
feasible one is the plan:

==============  ===========================================================================
``linear``      q linear from start to goal, q̇ its slope, τ gravity compensation
``rest``        q linear, q̇ = 0, q̈ = 0, τ = 0 (the guess of a plain CasADi Opti script)
``mirror``      ``mirror:J+`` / ``mirror:J-``: the linear path with a half-sine detour of
                joint J (a quarter of its range, or 1 rad unbounded) up or down: the elbow
                and wrist branches of an arm
``turn``        ``turn:J+`` / ``turn:J-``: a half-sine excursion of one full turn (2π) of
                joint J, for a joint whose range allows it: a link that whirls round and
                unwinds (the two-link swing-up's best optimum, 33.97, is one)
``detour``      ``detour:K``: the linear path plus a random smooth detour (three sine
                modes a joint, seeded by ``plan.seed`` and K), inside the position limits
``coarse``      continuation: the problem solved on a quarter of the intervals from the
                linear guess, its solution followed on the full mesh
``toppra``      the time-optimal motion along the spline through start and goal
``user``        the file in ``plan.guess``
``seed``        a collision-free path among the links' capsules (RRT-Connect, shortened,
                timed to the duration: :mod:`.seed`); refused, and said so in its record,
                when none is found within its time and node budget
==============  ===========================================================================

A guess given (``plan.guess`` file, or ``plan(problem, guess=...)``) is always the start
``user``, first in the list. ``starts: N`` (a count) takes ``linear``, ``rest``, ``coarse``, then the mirrored branches
of the joints in order, the full turns of the joints whose range is over 2π, then
``detour:1``, ``detour:2``, ... until N; ``auto`` (the
default) is ``[user]`` when ``plan.guess`` names a file (a warm start is one start) and
``[linear, rest]`` otherwise: on the shipped and benchmark problems neither of those two
alone reaches the best optimum on every one (see the README's multi-start table), and
the pair costs one more solve on an NLP built once. With the links' clearance, when the
straight motion start -> goal comes within a pair's planned distance, ``auto`` is
``[linear, rest, seed]`` (:func:`~.multistart.first_solve`): the NLP also starts outside
the obstacles once, last, so that the others' iterations bound it (the budget). Measured
(first solves, N = 20, fallback capsules, benchmarks/collision_scenes.py's scenes): the seed
did not take fewer iterations than the straight starts (UR5 pole 49 vs linear 28 / rest 29,
one optimum; Panda bin 122 vs 118 / 181, optima 640.7 vs 632.1 / 621.0; Panda gate 63 vs
53 / 55, 441.6 vs 403.7), and found the best optimum where they do not leave the obstacle's
wrong side (the planar two-link through a box: 51.04 in 43 iterations vs 143.26 in 83).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from ..problem.plan_options import MAX_STARTS, START_STRATEGIES as STRATEGIES
from ..trajectory import Trajectory


def parse_starts(spec, nq: int, has_user_guess: bool, guess_kind: str = "linear",
                 ranges=None) -> list[str]:
    """The list of named starts for ``plan.starts`` (``auto``, a count or a list);
    ``ranges`` (nq,): the joints' position ranges (inf unbounded) — a count offers the full
    turns of the joints whose range exceeds 2π (none when not given)."""
    if spec is None or spec == "auto":
        if has_user_guess:
            return ["user"]
        if guess_kind == "toppra":
            return ["toppra"]
        return ["linear", "rest"]
    if isinstance(spec, bool):
        raise ConfigError(f"expected 'auto', a count or a list of strategies, got {spec!r}",
                          "plan.starts")
    if isinstance(spec, int):
        if not 1 <= spec <= MAX_STARTS:
            raise ConfigError(f"expected a count in 1..{MAX_STARTS}, got {spec}", "plan.starts")
        first = ["user"] if has_user_guess else []
        first += ["linear", "rest", "coarse"]
        mirrors = [f"mirror:{j}{s}" for j in range(nq) for s in "+-"]
        rng = np.full(nq, -1.0) if ranges is None else np.asarray(ranges, float)
        turns = [f"turn:{j}{s}" for j in range(nq) if rng[j] > 2 * np.pi for s in "+-"]
        out = (first + mirrors + turns)[:spec]
        k = 1
        while len(out) < spec:
            out.append(f"detour:{k}")
            k += 1
        return out
    if isinstance(spec, (list, tuple)):
        if not 1 <= len(spec) <= MAX_STARTS:
            raise ConfigError(f"expected 1..{MAX_STARTS} strategies, got {len(spec)}",
                              "plan.starts")
        out = []
        for s in spec:
            check_strategy(s, nq, has_user_guess)
            out.append(str(s))
        if has_user_guess and "user" not in out:
            out.insert(0, "user")         # a guess given is never ignored
        return out
    raise ConfigError(f"expected 'auto', a count or a list of strategies, got {spec!r}",
                      "plan.starts")


def check_strategy(s, nq: int, has_user_guess: bool = True) -> None:
    """Raise a ConfigError naming ``plan.starts`` unless ``s`` is a known strategy."""
    if not isinstance(s, str):
        raise ConfigError(f"a start is a strategy name, got {s!r}", "plan.starts")
    head, _, arg = s.partition(":")
    if head not in STRATEGIES:
        raise ConfigError(f"unknown start strategy {s!r}; known: {', '.join(STRATEGIES)} "
                          "(mirror:J+ / mirror:J- / detour:K take an argument)", "plan.starts")
    if head in ("mirror", "turn"):
        ok = len(arg) >= 2 and arg[-1] in "+-" and arg[:-1].isdigit() and int(arg[:-1]) < nq
        if not ok:
            raise ConfigError(f"{s!r}: expected {head}:J+ or {head}:J- with J a joint index "
                              f"0..{nq - 1}", "plan.starts")
    elif head == "detour":
        if not (arg.isdigit() and int(arg) >= 0):
            raise ConfigError(f"{s!r}: expected detour:K with K a whole number", "plan.starts")
    elif arg:
        raise ConfigError(f"{s!r}: the strategy {head!r} takes no argument", "plan.starts")
    if head == "user" and not has_user_guess:
        raise ConfigError("the start 'user' needs plan.guess to name a saved plan or "
                          "trajectory", "plan.starts")


@dataclass
class Ends:
    """What a start needs to know of the task: the end positions, the limits, the time."""

    qs: np.ndarray
    qg: np.ndarray
    q_lower: np.ndarray
    q_upper: np.ndarray
    T: float
    nu: int
    waypoints: list = field(default_factory=list)   # [(t, q)] in q


DETOUR_SIZES = (1.0, 2.5, 4.0)


def _span(e: Ends) -> np.ndarray:
    """A typical excursion per joint: a quarter of its range, 1 rad where unbounded."""
    rng = e.q_upper - e.q_lower
    return np.where(np.isfinite(rng) & (rng > 0) & (rng < 1e3), 0.25 * rng, 1.0)


def _base(e: Ends, t: np.ndarray) -> np.ndarray:
    s = t / e.T if e.T > 0 else np.zeros_like(t)
    q = e.qs[:, None] + (e.qg - e.qs)[:, None] * s[None, :]
    if e.waypoints:
        tt = np.array([0.0] + [w[0] for w in e.waypoints] + [e.T])
        qq = np.column_stack([e.qs] + [w[1] for w in e.waypoints] + [e.qg])
        q = np.vstack([np.interp(t, tt, qq[i]) for i in range(len(e.qs))])
    return q


def _inside(e: Ends, q: np.ndarray) -> np.ndarray:
    """Clip into the position limits, a hair inside (Ipopt starts interior)."""
    lo = np.where(np.isfinite(e.q_lower), e.q_lower, -np.inf)
    hi = np.where(np.isfinite(e.q_upper), e.q_upper, np.inf)
    pad = np.where(np.isfinite(hi - lo), 1e-3 * (hi - lo), 0.0)
    return np.clip(q, (lo + pad)[:, None], (hi - pad)[:, None])


def start_trajectory(name: str, e: Ends, seed: int = 0, K: int = 201) -> Trajectory | None:
    """The guess of one named start as a Trajectory (None: the solver's own linear guess).
    ``coarse``, ``toppra`` and ``user`` are made by the caller (they need a solve or a file)."""
    head, _, arg = name.partition(":")
    if head == "linear":
        return None
    t = np.linspace(0.0, e.T, K)
    s = t / e.T if e.T > 0 else np.zeros_like(t)
    q = _base(e, t)
    nq = q.shape[0]
    if head == "rest":
        z = np.zeros_like(q)
        return Trajectory(t, q, z, ddq=z.copy(), tau=np.zeros((e.nu, K)),
                          meta={"start": name})
    bump = np.zeros_like(q)
    if head in ("mirror", "turn"):
        j, sign = int(arg[:-1]), (1.0 if arg[-1] == "+" else -1.0)
        size = _span(e)[j] if head == "mirror" else 2 * np.pi
        bump[j] = sign * size * np.sin(np.pi * s)
    elif head == "detour":
        rng = np.random.default_rng([int(seed), int(arg)])
        # three sizes in turn (×1, ×2.5, ×4 the joint's span): some optima lie behind large
        # excursions (the two-link swing-up's 34.45 needs a swing of ~4 rad)
        size = DETOUR_SIZES[int(arg) % len(DETOUR_SIZES)]
        amp = (size * _span(e))[:, None] * rng.normal(0.0, 0.6, size=(nq, 3)) \
            / np.arange(1, 4)[None, :]
        for m in range(3):
            bump += amp[:, m:m + 1] * np.sin((m + 1) * np.pi * s)[None, :]
    else:
        raise ValueError(f"start_trajectory: {name!r} is made by the caller")
    q = _inside(e, q + bump)
    dq = np.gradient(q, t, axis=1) if K > 1 else np.zeros_like(q)
    ddq = np.gradient(dq, t, axis=1) if K > 1 else np.zeros_like(q)
    return Trajectory(t, q, dq, ddq=ddq, meta={"start": name})


# ---------------------------------------------------------------------------------------
# distinct local optima
def same_optimum(a: dict, b: dict, rtol: float = 1e-5, qtol: float = 1e-2) -> bool:
    """Two solved starts ended in the same local optimum: equal objectives (relative
    ``rtol``, Ipopt's tol 1e-8 puts them within ~1e-7) and knot paths within ``qtol``
    (rad or m) everywhere."""
    fa, fb = a["objective"], b["objective"]
    if not (math.isfinite(fa) and math.isfinite(fb)):
        return False
    if abs(fa - fb) > rtol * max(1.0, abs(fa), abs(fb)):
        return False
    qa, qb = a.get("q"), b.get("q")
    if qa is None or qb is None or np.shape(qa) != np.shape(qb):
        return True
    return float(np.max(np.abs(np.asarray(qa) - np.asarray(qb)))) <= qtol


def distinct_optima(results: list[dict]) -> list[dict]:
    """Group the feasible results (in the family's order) into distinct local optima, best
    first: each with its objective, how many starts reached it, the first start of the
    family that reached it (the one that wins when it is the best) and its iterations."""
    groups: list[dict] = []
    for r in results:
        if not r.get("success"):
            continue
        for g in groups:
            if same_optimum(g["rep"], r):
                g["starts"].append(r["start"])
                break
        else:
            groups.append({"rep": r, "objective": r["objective"], "starts": [r["start"]],
                           "best_start": r["start"], "iterations": r["iterations"]})
    groups.sort(key=lambda g: g["objective"])
    return [{"objective": g["objective"], "count": len(g["starts"]), "starts": g["starts"],
             "best_start": g["best_start"], "iterations": g["iterations"],
             "q": g["rep"].get("q"), "t": g["rep"].get("t")} for g in groups]
