"""The one data type that flows between the stages.

A :class:`Trajectory` holds a leading time vector ``t`` (K,) and arrays with time as the
last axis: ``q, dq, ddq`` (nq, K), ``tau`` (nu, K), optionally ``f_ee`` / ``f_ee_hat``
(dim, K) and any other named series in ``extra`` (each (n, K)).

``sample(t)`` evaluates it at other times. A stage may attach an exact interpolant
(``dense``: a callable t -> dict of arrays) — the transcriptions do, with the polynomials
their scheme defines; without one, q uses the cubic Hermite interpolant through (q, q̇),
q̇ the one through (q̇, q̈), and everything else is linear.
"""
from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

SERIES = ("q", "dq", "ddq", "tau", "f_ee", "f_ee_hat")


def _hermite(t, tk, y, dy):
    """Cubic Hermite interpolation of y (n, K) with slopes dy (n, K) at the times t."""
    t = np.clip(np.asarray(t, float), tk[0], tk[-1])
    i = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, len(tk) - 2)
    h = tk[i + 1] - tk[i]
    s = np.where(h > 0, (t - tk[i]) / np.where(h > 0, h, 1.0), 0.0)
    h00 = 2 * s**3 - 3 * s**2 + 1
    h10 = s**3 - 2 * s**2 + s
    h01 = -2 * s**3 + 3 * s**2
    h11 = s**3 - s**2
    return (h00 * y[:, i] + h10 * h * dy[:, i] + h01 * y[:, i + 1] + h11 * h * dy[:, i + 1])


def _linear(t, tk, y):
    t = np.clip(np.asarray(t, float), tk[0], tk[-1])
    return np.vstack([np.interp(t, tk, row) for row in y]) if y.shape[0] else np.zeros((0, len(t)))


@dataclass
class Trajectory:
    t: np.ndarray                 # (K,) s
    q: np.ndarray                 # (nq, K) rad or m
    dq: np.ndarray                # (nq, K)
    ddq: np.ndarray | None = None  # (nq, K)
    tau: np.ndarray | None = None  # (nu, K) actuator inputs
    f_ee: np.ndarray | None = None       # (dim, K) force the world applies to the tool, N
    f_ee_hat: np.ndarray | None = None   # (dim, K) the same read back through Jᵀ
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    dense: Callable[[np.ndarray], dict] | None = field(default=None, repr=False, compare=False)

    def __post_init__(self):
        self.t = np.asarray(self.t, float).reshape(-1)
        K = self.t.size
        if K > 1 and np.any(np.diff(self.t) < 0):
            # sample() bisects t: an unsorted t would interpolate silently wrong
            raise ValueError("Trajectory.t must be non-decreasing")
        for name in SERIES:
            v = getattr(self, name)
            if v is not None:
                v = np.asarray(v, float)
                if v.ndim == 1:
                    v = v.reshape(1, -1)
                if v.shape[-1] != K:
                    raise ValueError(f"Trajectory.{name} has {v.shape[-1]} samples, t has {K}")
                setattr(self, name, v)
        self.extra = {k: np.asarray(v, float).reshape(-1, K) for k, v in self.extra.items()}

    # -- shape --------------------------------------------------------------------------
    @property
    def nq(self) -> int:
        return self.q.shape[0]

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    def __len__(self) -> int:
        return self.t.size

    # -- evaluation ---------------------------------------------------------------------
    def sample(self, t) -> "Trajectory":
        """This trajectory at the times ``t`` (clipped to its span)."""
        t = np.atleast_1d(np.asarray(t, float))
        if self.dense is not None:
            d = self.dense(t)
            out = {k: d.get(k) for k in SERIES}
            extra = {k: v for k, v in d.items() if k not in SERIES and k != "t"}
            for k, v in self.extra.items():
                if k not in extra:
                    extra[k] = _linear(t, self.t, v)
            for k in SERIES:
                if out[k] is None and getattr(self, k) is not None:
                    out[k] = _linear(t, self.t, getattr(self, k))
            return Trajectory(t, extra=extra, meta=dict(self.meta), dense=self.dense, **out)
        ddq = self.ddq
        q = _hermite(t, self.t, self.q, self.dq)
        dq = _hermite(t, self.t, self.dq, ddq) if ddq is not None else _linear(t, self.t, self.dq)
        other = {k: (_linear(t, self.t, getattr(self, k)) if getattr(self, k) is not None else None)
                 for k in ("ddq", "tau", "f_ee", "f_ee_hat")}
        extra = {k: _linear(t, self.t, v) for k, v in self.extra.items()}
        return Trajectory(t, q, dq, extra=extra, meta=dict(self.meta), **other)

    def at(self, t: float) -> dict:
        s = self.sample([t])
        return {k: getattr(s, k)[:, 0] for k in SERIES if getattr(s, k) is not None}

    # -- persistence --------------------------------------------------------------------
    def to_dict(self) -> dict:
        d = {"t": self.t}
        for k in SERIES:
            if getattr(self, k) is not None:
                d[k] = getattr(self, k)
        for k, v in self.extra.items():
            d["extra__" + k] = v
        return d

    def save(self, path: str | Path) -> Path:
        """Write ``.npz`` (arrays + meta as JSON); returns the file written (numpy adds
        ``.npz`` to a name without it)."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_name(path.name + ".npz")
        d = self.to_dict()
        d["meta_json"] = np.array(json.dumps(self.meta, default=str))
        np.savez_compressed(path, **d)
        return path

    @staticmethod
    def load(path: str | Path) -> "Trajectory":
        with np.load(Path(path), allow_pickle=False) as z:
            kw = {k: z[k] for k in z.files if k in SERIES or k == "t"}
            extra = {k[len("extra__"):]: z[k] for k in z.files if k.startswith("extra__")}
            meta = json.loads(str(z["meta_json"])) if "meta_json" in z.files else {}
        if "dq" not in kw:
            raise ValueError(f"{path}: not a saved Trajectory (no 'dq')")
        return Trajectory(extra=extra, meta=meta, **kw)

    def to_csv(self, path: str | Path, joint_names=None) -> Path:
        """One row per sample: t, q_*, dq_*, ddq_*, tau_*, f_ee_*, f_ee_hat_*, extras."""
        path = Path(path)
        names = joint_names or [str(i) for i in range(self.nq)]
        cols, data = ["t"], [self.t[None, :]]
        for k in SERIES:
            v = getattr(self, k)
            if v is None:
                continue
            labels = names if k in ("q", "dq", "ddq") and len(names) == v.shape[0] else range(v.shape[0])
            cols += [f"{k}_{n}" for n in labels]
            data.append(v)
        for k, v in self.extra.items():
            cols += [f"{k}_{i}" for i in range(v.shape[0])]
            data.append(v)
        arr = np.vstack(data).T
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(cols)
            w.writerows(arr.tolist())
        return path
