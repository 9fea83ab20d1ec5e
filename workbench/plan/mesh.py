"""Mesh refinement: split the intervals whose local error estimate is too large."""
from __future__ import annotations

import math

import numpy as np


def refine_mesh(tk: np.ndarray, eta: np.ndarray, tol: float, order: float) -> np.ndarray | None:
    """Split each interval whose error η_k > tol into ceil((η_k/tol)^(1/(order+1))) pieces
    (at most 4); None when no interval needs it."""
    bad = np.flatnonzero(~(eta <= tol))
    if not bad.size:
        return None
    split = set(bad.tolist())
    out = [tk[0]]
    for k in range(tk.size - 1):
        n = 1
        if k in split:
            ratio = eta[k] / tol if np.isfinite(eta[k]) else 16.0
            n = int(min(4, max(2, math.ceil(ratio ** (1.0 / (order + 1.0))))))
        out += list(np.linspace(tk[k], tk[k + 1], n + 1)[1:])
    return np.asarray(out)
