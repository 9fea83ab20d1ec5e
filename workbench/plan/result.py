"""The outcome of planning, :class:`Plan` (a value, success or not), and its ``.npz`` file."""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..plain import to_plain
from ..trajectory import Trajectory
from .interpolant import DenseInterpolant
from .transcriptions import TRANSCRIPTIONS


@dataclass
class Plan:
    """The outcome of planning (success or not)."""

    status: str
    success: bool
    objective: float
    iterations: int
    build_s: float
    solve_s: float
    trajectory: Trajectory
    T: float
    max_defect: float = math.nan
    max_residual: float = math.nan
    max_bound_violation: float = math.nan
    violations: list[str] = field(default_factory=list)
    stats: dict = field(default_factory=dict)
    mesh: np.ndarray | None = None            # (N+1,) knot times, s
    method: str = "hermite_simpson"
    refine_passes: int = 0
    interval_errors: np.ndarray | None = None  # (N,) η_k
    points: dict = field(default_factory=dict, repr=False)   # values at every point
    point_times: np.ndarray | None = field(default=None, repr=False)
    scheme: dict = field(default_factory=dict)
    bound_passes: int = 0                     # re-solves that held the limits between knots
    dense_violation: float = math.nan         # after them: largest excess / limit (0: none)
    starts: list = field(default_factory=list)     # one record a start (plan.starts)
    optima: list = field(default_factory=list)     # the distinct local optima, best first
    best_start: str = "linear"

    def summary(self) -> str:
        return (f"{self.method}: {self.status} objective={self.objective:.6g} "
                f"iterations={self.iterations} T={self.T:.4g} s build={self.build_s:.3f} s "
                f"solve={self.solve_s:.3f} s defect={self.max_defect:.2e} "
                f"residual={self.max_residual:.2e} bound_violation={self.max_bound_violation:.2e}")

    # -- persistence ------------------------------------------------------------------------
    def save(self, path) -> Path:
        """``.npz``: the knot trajectory, every point's values, the mesh, and JSON meta."""
        path = Path(path)
        traj = self.trajectory
        d = {"t": traj.t, "q": traj.q, "dq": traj.dq, "ddq": traj.ddq, "tau": traj.tau,
             "mesh": self.mesh, "point_times": self.point_times}
        for k, v in traj.extra.items():
            d["extra__" + k] = v
        for k, v in self.points.items():
            d["points__" + k] = v
        if self.interval_errors is not None:
            d["interval_errors"] = self.interval_errors
        meta = {k: getattr(self, k) for k in ("status", "success", "objective", "iterations",
                                             "build_s", "solve_s", "T", "max_defect",
                                             "max_residual", "max_bound_violation",
                                             "violations", "method", "refine_passes", "scheme",
                                             "bound_passes", "dense_violation")}
        meta["stats"] = self.stats
        meta["kind"] = "workbench.plan"
        d["meta_json"] = np.array(json.dumps(to_plain(meta)))
        np.savez_compressed(path, **{k: v for k, v in d.items() if v is not None})
        return path

    @staticmethod
    def load(path) -> "Plan":
        with np.load(Path(path), allow_pickle=False) as z:
            meta = json.loads(str(z["meta_json"]))
            if meta.get("kind") != "workbench.plan":
                raise ConfigError(f"{path}: not a saved Plan")
            arr = {k: z[k] for k in z.files if k != "meta_json"}
        pts = {k[len("points__"):]: v for k, v in arr.items() if k.startswith("points__")}
        extra = {k[len("extra__"):]: v for k, v in arr.items() if k.startswith("extra__")}
        traj = Trajectory(arr["t"], arr["q"], arr["dq"], ddq=arr.get("ddq"), tau=arr.get("tau"),
                          extra=extra, meta={"source": "plan", "method": meta["method"]})
        sch = meta.get("scheme", {})
        if pts and meta["method"] != "multiple_shooting":
            scheme = TRANSCRIPTIONS[meta["method"]](degree=sch.get("degree", 3),
                                                    substeps=sch.get("substeps", 4))
            traj.dense = DenseInterpolant(scheme, arr["mesh"], pts, None,
                                          pts.get("f_env"))
        return Plan(status=meta["status"], success=meta["success"], objective=meta["objective"],
                    iterations=meta["iterations"], build_s=meta["build_s"],
                    solve_s=meta["solve_s"], trajectory=traj, T=meta["T"],
                    max_defect=meta["max_defect"], max_residual=meta["max_residual"],
                    max_bound_violation=meta["max_bound_violation"],
                    violations=meta["violations"], stats=meta.get("stats", {}),
                    mesh=arr.get("mesh"), method=meta["method"],
                    refine_passes=meta["refine_passes"],
                    interval_errors=arr.get("interval_errors"), points=pts,
                    point_times=arr.get("point_times"), scheme=sch,
                    bound_passes=meta.get("bound_passes", 0),
                    dense_violation=meta.get("dense_violation", math.nan))
