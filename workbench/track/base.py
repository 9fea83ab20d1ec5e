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


def rk4(rhs, x, h: float, steps: int):
    """``steps`` classical RK4 steps of size h of ẋ = rhs(x) from x (symbolic or numeric)."""
    for _ in range(steps):
        k1 = rhs(x)
        k2 = rhs(x + 0.5 * h * k1)
        k3 = rhs(x + 0.5 * h * k2)
        k4 = rhs(x + h * k3)
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x
