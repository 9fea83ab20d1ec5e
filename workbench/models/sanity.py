"""Model sanity at load: a model that cannot be simulated is refused before any stage runs.

At a few states sampled inside the joint limits (a fixed seed, so a refusal is reproducible):

* M(q) is finite and positive definite (negative kinetic energy, indefinite link inertias and
  zero-mass links make it singular or indefinite: forward dynamics would divide by it);
* the energies T(q, q̇), V(q), the gravity and Coriolis terms and the damping are finite and
  real (``x/(x-x)`` is a constant +inf, ``log`` of a negative number is NaN).

:func:`link_inertia_problems` names the URDF links whose inertia cannot be a body's (the URDF
reader refuses those, and adds the zero-mass links to a refusal of M).
"""
from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from ..errors import ConfigError

N_STATES = 4
SEED = 20240516


def _fmt(v) -> str:
    return "[" + ", ".join(f"{x:.4g}" for x in np.asarray(v, float).ravel()) + "]"


def sample_states(model, n: int = N_STATES, seed: int = SEED) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` states (q, q̇) with q inside the joint limits (an unlimited side: ±π around the
    other) and |q̇| <= min(1, dq_max); the first q is the neutral one (0 clipped to the limits)."""
    nq = model.nq
    rng = np.random.default_rng(seed)
    lim = model.limits
    lo = np.full(nq, -np.inf) if lim is None else np.asarray(lim.q_lower, float)
    hi = np.full(nq, np.inf) if lim is None else np.asarray(lim.q_upper, float)
    vmax = np.ones(nq) if lim is None else np.minimum(1.0, np.asarray(lim.dq_max, float))
    a = np.where(np.isfinite(lo), lo, np.where(np.isfinite(hi), np.minimum(hi - 2 * np.pi, -np.pi),
                                               -np.pi))
    b = np.where(np.isfinite(hi), hi, np.maximum(a + 2 * np.pi, np.pi))
    out = [(np.clip(np.zeros(nq), a, b), np.zeros(nq))]
    for _ in range(n - 1):
        q = a + (b - a) * rng.uniform(0.05, 0.95, nq)
        dq = vmax * rng.uniform(-1.0, 1.0, nq)
        out.append((q, dq))
    return out


def _finite(value, what: str, at: str, path: str) -> None:
    v = np.asarray(value, dtype=complex if np.iscomplexobj(value) else float)
    if np.iscomplexobj(v) or not np.all(np.isfinite(v)):
        bad = "NaN" if np.any(np.isnan(v)) else "infinite"
        raise ConfigError(f"{what} is {bad} at {at}: the model cannot be simulated there "
                          "(a division by zero, or a log/sqrt of a negative number?)", path)


def check_model(model, *, paths: dict | None = None,
                blame: Callable[[], Sequence[str]] | None = None,
                n: int = N_STATES, seed: int = SEED) -> None:
    """Raise :class:`ConfigError` when M(q) is not positive definite or a term is not finite
    at a sampled state. ``paths`` names the key of each term (``M``, ``T``, ``V``, ``D``,
    default ``model``); ``blame()`` lists causes to add to a refusal of M (e.g. links)."""
    paths = dict(paths or {})

    def where(k):
        return paths.get(k, paths.get("model", "model"))

    for q, dq in sample_states(model, n, seed):
        at_q = f"q = {_fmt(q)}"
        at = f"{at_q}, dq = {_fmt(dq)}"
        if model.energy is not None:
            T, V = model.energy(q, dq)
            _finite(np.array(T), "the kinetic energy T(q, dq)", at, where("T"))
            _finite(np.array(V), "the potential energy V(q)", at_q, where("V"))
        M = np.array(model.M(q), float)
        _finite(M, "M(q)", at_q, where("M"))
        w = np.linalg.eigvalsh(0.5 * (M + M.T))
        scale = max(1.0, float(np.max(np.abs(w))))
        if not w.min() > 1e-10 * scale:
            causes = list(blame() if blame is not None else [])
            neg = "negative kinetic energy: " if w.min() < 0 and model.energy is not None else ""
            raise ConfigError(f"{neg}M(q) is not positive definite at {at_q} (eigenvalue "
                              f"{w.min():.3g})" + ("; " + "; ".join(causes) if causes else ""),
                              where("M"))
        _finite(np.array(model.g(q)), "the gravity term g(q)", at_q, where("V"))
        _finite(np.array(model.C(q, dq)), "the Coriolis matrix C(q, dq)", at, where("T"))
        _finite(np.array(model.damping(dq)), "the damping dF/ddq", at, where("D"))


def link_inertia_problems(chain, link_names: dict[int, str] | None = None,
                          include_massless: bool = False) -> list[str]:
    """'link 'x' has an indefinite inertia (eigenvalues ...)', 'link 'x' has a negative
    mass', and with ``include_massless`` 'link 'x' has zero mass', for each body of a chain."""
    out = []
    for i, j in enumerate(chain.joints):
        name = (link_names or {}).get(i) or j.child or j.name
        I = j.inertia
        w = np.linalg.eigvalsh(0.5 * (I.inertia + I.inertia.T))
        if not np.isfinite(I.mass) or not np.all(np.isfinite(I.inertia)):
            out.append(f"link '{name}' has a non-finite mass or inertia")
        elif I.mass < 0:
            out.append(f"link '{name}' has a negative mass ({I.mass:g} kg)")
        elif w.min() < -1e-12 * max(1.0, float(np.abs(w).max())):
            out.append(f"link '{name}' has an indefinite inertia (eigenvalues {_fmt(w)})")
        elif include_massless and I.mass == 0:
            out.append(f"link '{name}' has zero mass")
    return out
