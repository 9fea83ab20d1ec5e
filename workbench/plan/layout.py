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
    local: "LocalRows | None" = None     # rows of samples that each read a few entries of w

    @property
    def size(self) -> int:
        return int(self.expr.numel())


@dataclass
class LocalRows:
    """A block whose column s is ``F(x_s)``, ``x_s = xmap(z_s, p_s)``, ``z_s = w[cols[:, s]]``
    (a few entries of w, distinct) and ``p_s = params[:, s]`` (numbers); ``xmap`` None:
    ``x_s = z_s``. Its Jacobian and Lagrangian Hessian are built for one sample and placed
    (:func:`.derivatives.local_derivatives`), not taken through the NLP's graph."""

    F: ca.Function            # x -> g (nr,)
    cols: np.ndarray          # (nz, S) indices into w
    params: np.ndarray        # (np, S)
    xmap: ca.Function | None = None     # (z, p) -> x

    def expr(self, w: ca.MX) -> ca.MX:
        """The block's (nr, S) values from the decision vector ``w``."""
        nz, S = self.cols.shape
        Z = ca.reshape(w[self.cols.reshape(-1, order="F").tolist()], nz, S)
        X = self.xmap.map(S)(Z, ca.DM(self.params)) if self.xmap is not None else Z
        return self.F.map(S)(X)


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
