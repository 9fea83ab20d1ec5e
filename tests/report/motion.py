"""The rest-to-rest motion the report tests draw: a cosine blend from q0 to q1."""
from __future__ import annotations

import numpy as np


def rest_to_rest(q0, q1, T: float, K: int):
    """(t (K,), q, dq, ddq (nq, K)) of q(t) = q0 + (q1 - q0) s(t), s = (1 - cos(π t / T)) / 2,
    with its exact first and second derivatives, on K evenly spaced times over [0, T]."""
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    t = np.linspace(0, T, K)
    s = 0.5 - 0.5 * np.cos(np.pi * t / T)
    ds = 0.5 * np.pi / T * np.sin(np.pi * t / T)
    dds = 0.5 * (np.pi / T) ** 2 * np.cos(np.pi * t / T)
    dq_total = (q1 - q0)[:, None]
    return t, q0[:, None] + dq_total * s, dq_total * ds, dq_total * dds
