"""The controller interface (base class) shared by every tracker."""
from __future__ import annotations

from typing import ClassVar

import numpy as np


class Controller:
    """Base class: ``step(k, x)`` returns the commanded actuator input at tick k."""

    name: ClassVar[str] = ""

    def __init__(self, ctx):
        self.ctx = ctx
        self.model = ctx.model

    def step(self, k: int, x: np.ndarray) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def stats(self) -> dict:
        return {}


def predict_mid(q, dq, ddq_ref, dt: float):
    """The state at the middle of the hold, t_k + Δ/2, assuming the reference acceleration:
    q_m = q + Δ/2 q̇ + Δ²/8 q̈_ref,  q̇_m = q̇ + Δ/2 q̈_ref."""
    return q + 0.5 * dt * dq + dt ** 2 / 8 * ddq_ref, dq + 0.5 * dt * ddq_ref
