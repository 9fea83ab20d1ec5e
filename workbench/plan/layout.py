"""Where the NLP's numbers live: :class:`Layout` (the decision vector w) and :class:`Block`
(a named group of constraint rows, the unit in which g is built and a failed solve names
the constraint it could not meet)."""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np


@dataclass
class Block:
    """A named group of constraints: ``expr`` (nrow, ncol), rows named, columns timed."""

    name: str
    expr: ca.MX
    lb: np.ndarray
    ub: np.ndarray
    rows: list[str]
    cols: np.ndarray          # (ncol,) point index (or interval index) of each column
    kind: str                 # defect | dynamics | path
    per_interval: bool = False
    offset: int = 0

    @property
    def size(self) -> int:
        return int(self.expr.numel())


@dataclass
class Layout:
    """Where each variable lives in the decision vector w."""

    nv: int                   # variables per point
    P: int                    # points
    rows: dict = field(default_factory=dict)   # name -> slice of the per-point rows
    nz: int = 0
    N: int = 0
    free_T: bool = False

    @property
    def n_point_vars(self) -> int:
        return self.nv * self.P

    @property
    def size(self) -> int:
        return self.n_point_vars + self.nz * self.N + int(self.free_T)
