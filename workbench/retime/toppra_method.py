"""TOPP-RA on precomputed constraint arrays (the only module of the workbench importing toppra).

toppra's own constraint classes call the inverse dynamics once per grid point from Python;
here the coefficients come from one mapped CasADi call (:mod:`.constraints`) and toppra gets
them through a :class:`LinearConstraint` that just returns them.

Discretisation: **interpolation** (toppra's ``DiscretizationType.Interpolation``): stage i
enforces the rows at s_i with (u_i, x_i) *and* at s_{i+1} with (u_i, x_i + 2Δ_i u_i).  That
is exactly what the constant-acceleration time law does on [s_i, s_{i+1}], so the limits
hold at both ends of every interval of the sampled trajectory (collocation checks only the
left end: the right end, reached with u_i, can be over the limit by O(Δ)).  Between the ends
the residual is O(Δ²); the stage measures it on dense samples.

Solver wrapper: toppra's default (the first available, ``seidel``: an exact 2-D LP).
"""
from __future__ import annotations

import importlib
import sys
import time
import types
from dataclasses import dataclass

import numpy as np


class _Deferred(types.ModuleType):
    """Stands in for a module while toppra is imported; the real one is imported (and used)
    on the first attribute asked of it."""

    def __getattr__(self, attr):
        return getattr(importlib.import_module(self.__name__), attr)


def _import_without_pyplot():
    """Import toppra with ``matplotlib`` and ``matplotlib.pyplot`` deferred.

    toppra.algorithm imports matplotlib.pyplot at its top, for its plotting methods, which
    the workbench never calls; that import was about half of the retime stage's first call
    (only the report draws, with matplotlib's Figure).  While toppra is imported, the names
    are placeholders (:class:`_Deferred`), taken out of ``sys.modules`` right after, so any
    later import gets the real modules and toppra's ``plt`` forwards to the real pyplot.
    """
    if "toppra.algorithm" in sys.modules or "matplotlib.pyplot" in sys.modules:
        importlib.import_module("toppra.algorithm")
        return
    stubs = {"matplotlib.pyplot": _Deferred("matplotlib.pyplot")}
    if "matplotlib" not in sys.modules:
        stubs["matplotlib"] = _Deferred("matplotlib")
        stubs["matplotlib"].pyplot = stubs["matplotlib.pyplot"]
    sys.modules.update(stubs)
    try:
        importlib.import_module("toppra.algorithm")
    finally:
        for name, stub in stubs.items():
            if sys.modules.get(name) is stub:
                del sys.modules[name]


_import_without_pyplot()
import toppra.algorithm as talgo  # noqa: E402
from toppra.algorithm.algorithm import ParameterizationReturnCode  # noqa: E402
from toppra.constraint import (DiscretizationType, LinearConstraint,  # noqa: E402
                               canlinear_colloc_to_interpolate)
from toppra.interpolator import AbstractGeometricPath  # noqa: E402

from .constraints import PathConstraints  # noqa: E402

# toppra logs a warning for every failed forward step; the stage reports failures itself.
import logging
logging.getLogger("toppra").setLevel(logging.ERROR)


_XBIG = 1e16     # toppra's INFTY: "no velocity bound"


class _Precomputed(LinearConstraint):
    """A canonical linear constraint whose parameters are already evaluated on the grid."""

    def __init__(self, params, dof, identical=False, interpolated=False):
        super().__init__()
        self._params = params
        self.dof = dof
        self.identical = identical
        self.discretization_type = (DiscretizationType.Interpolation if interpolated
                                    else DiscretizationType.Collocation)
        self._format_string = "    precomputed by workbench.retime\n"

    def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
        return self._params


class _Interval(AbstractGeometricPath):
    """toppra only needs the path's span and dof here; every evaluation was done already."""

    def __init__(self, s0, s1, dof):
        self._iv = np.array([s0, s1], float)
        self._dof = dof

    @property
    def path_interval(self):
        return self._iv

    @property
    def dof(self):
        return self._dof

    def __call__(self, s, order=0):  # pragma: no cover - never called by TOPPRA's solve
        raise NotImplementedError("workbench precomputes every path evaluation")


def make_constraints(pc: PathConstraints, discretization: str = "interpolation"):
    """toppra constraint objects for the rows and the velocity bound of ``pc``."""
    out = []
    n = pc.n
    if pc.m:
        F = np.vstack([np.eye(pc.m), -np.eye(pc.m)])
        g = np.concatenate([pc.lim, pc.lim])
        if discretization == "interpolation":
            a, b, c, F_, g_, _, _ = canlinear_colloc_to_interpolate(
                pc.A, pc.B, pc.C, F, g, None, None, pc.s, identical=True)
        else:
            a, b, c, F_, g_ = pc.A, pc.B, pc.C, F, g
        out.append(_Precomputed((a, b, c, F_, g_, None, None), pc.p.shape[0], identical=True,
                                interpolated=discretization == "interpolation"))
    if pc.x_inner is not None and np.any(np.isfinite(pc.x_inner)):
        # x(s_i + σ) = x_i + 2σ u_i ≤ x_inner (the const-accel law inside interval i), scaled
        # to ≤ 1; a stage-i row in (u_i, x_i), i.e. toppra's collocation form
        frac = np.asarray(pc.inner_fractions, float)
        K = frac.size
        inv = np.zeros((n, K))
        fin = np.isfinite(pc.x_inner)
        inv[:-1][fin] = 1.0 / np.maximum(pc.x_inner[fin], 1e-300)
        sig = np.zeros((n, K))
        sig[:-1] = np.diff(pc.s)[:, None] * frac[None, :]
        out.append(_Precomputed((2 * sig * inv, inv, np.zeros((n, K)), np.eye(K), np.ones(K),
                                 None, None), pc.p.shape[0], identical=True))
    if np.any(np.isfinite(pc.x_max)):
        xb = np.zeros((n, 2))
        xb[:, 1] = np.minimum(pc.x_max, _XBIG)
        out.append(_Precomputed((None, None, None, None, None, None, xb), pc.p.shape[0]))
    return out


@dataclass
class ToppraResult:
    ok: bool
    code: str
    x: np.ndarray | None          # (N+1,) ṡ² chosen
    u: np.ndarray | None          # (N,) s̈ per interval (toppra's)
    K: np.ndarray                 # (N+1, 2) controllable sets of ṡ²
    solve_s: float
    fail_index: int | None = None  # first (from the end) grid point with no controllable set


def solve_toppra(pc: PathConstraints, sd_start: float, sd_end: float,
                 discretization: str = "interpolation") -> ToppraResult:
    """TOPPRA (controllable sets backwards, greedy forward pass), default solver wrapper."""
    cons = make_constraints(pc, discretization)
    path = _Interval(pc.s[0], pc.s[-1], pc.p.shape[0])
    t0 = time.perf_counter()
    inst = talgo.TOPPRA(cons, path, gridpoints=pc.s)
    sdd, sd, _, K = inst.compute_parameterization(sd_start, sd_end, return_data=True)
    solve_s = time.perf_counter() - t0
    code = inst.problem_data.return_code
    K = np.asarray(K, float) if K is not None else np.full((pc.n, 2), np.nan)
    if code != ParameterizationReturnCode.Ok or sd is None or np.any(np.isnan(sd)):
        bad = np.flatnonzero(np.isnan(K).any(axis=1))
        fail = int(bad[-1]) if bad.size else None
        return ToppraResult(False, str(code), None, None, K, solve_s, fail)
    return ToppraResult(True, str(code), np.asarray(sd) ** 2, np.asarray(sdd), K, solve_s)


def controllable_sets(pc: PathConstraints, sd_end: float,
                      discretization: str = "interpolation") -> np.ndarray:
    """(N+1, 2) toppra's controllable sets of ṡ² ending at ṡ = sd_end (for phase plots)."""
    inst = talgo.TOPPRA(make_constraints(pc, discretization),
                        _Interval(pc.s[0], pc.s[-1], pc.p.shape[0]), gridpoints=pc.s)
    return np.asarray(inst.compute_controllable_sets(sd_end, sd_end), float)
