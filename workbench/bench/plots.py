"""Figures of suites and sweeps (the only matplotlib importer of ``workbench.bench``).

Figures are drawn on ``matplotlib.figure.Figure`` with the Agg canvas, never through pyplot,
so that no global backend state is touched and worker threads may draw.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, NullFormatter

from ..text import short_key

MARKERS = "osD^vP*Xh<>"


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    return path


def plot_scaling(series, path: Path, *, xlabel: str, ylabel: str) -> Path:
    """Log-log time against size: a panel per problem, a line per series, the fitted slope
    (least squares in log-log) dotted and in the legend.

    series: [(problem, label, N (k,), t (k,), slope or None)]."""
    probs = list(dict.fromkeys(s[0] for s in series))
    ncol = min(3, len(probs))
    nrow = math.ceil(len(probs) / ncol)
    fig = Figure(figsize=(6.5 * ncol, 5.5 * nrow))
    for pi, prob in enumerate(probs):
        ax = fig.add_subplot(nrow, ncol, pi + 1)
        mine = [s for s in series if s[0] == prob]
        for i, (_, label, N, t, slope) in enumerate(mine):
            lab = f"{label} (slope {slope:.2f})" if slope is not None else label
            (line,) = ax.loglog(N, t, marker=MARKERS[i % len(MARKERS)], ms=4, label=lab)
            if slope is not None and len(N) >= 2:
                a = np.polyfit(np.log(N), np.log(t), 1)[1]
                Nf = np.geomspace(N.min(), N.max(), 20)
                ax.loglog(Nf, np.exp(a) * Nf ** slope, ls=":", color=line.get_color(), lw=1)
        ticks = sorted({float(n) for s in mine for n in s[2]})
        ax.set_xticks(ticks)
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(xlabel + " (log)")
        ax.set_ylabel(ylabel + " (log)")
        ax.grid(True, which="both", alpha=0.3)
        ax.set_title(prob, fontsize=10)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13),
                  ncol=2 if len(mine) > 3 else 1, frameon=False)
    fig.suptitle(f"{ylabel.split(' ')[0]} against {xlabel.rsplit('.', 1)[-1]} (log-log)",
                 fontsize=11)
    fig.tight_layout()
    return _save(fig, path)


def plot_profiles(taus, rho, values, path: Path, *, title: str, label: str = "") -> Path:
    """Dolan-Moré performance profile: rho_s(tau) against tau (log2 axis), a step per solver."""
    fig = Figure(figsize=(6.5, 4.5))
    ax = fig.add_subplot(1, 1, 1)
    for j, v in enumerate(values):
        ax.step(taus, rho[:, j], where="post", label=f"{label} {v}".strip(), lw=1.8)
    ax.set_xscale("log", base=2)
    ax.set_xlim(1.0, float(taus[-1]))
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("τ (time within τ × the fastest)")
    ax.set_ylabel("fraction of instances ρ(τ)")
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right")
    return _save(fig, path)


def plot_success(rates: dict, path: Path, *, label: str = "") -> Path:
    """Grouped bars: success rate per problem (groups) and compared value (bars)."""
    probs = list(rates)
    values: list[str] = []
    for d in rates.values():
        values += [v for v in d if v not in values]
    fig = Figure(figsize=(max(5.0, 1.4 * len(probs) + 2), 4.0))
    ax = fig.add_subplot(1, 1, 1)
    width = 0.8 / max(1, len(values))
    x = np.arange(len(probs))
    for j, v in enumerate(values):
        h = [rates[p].get(v, np.nan) for p in probs]
        ax.bar(x + (j - (len(values) - 1) / 2) * width, h, width, label=f"{label} {v}".strip())
    ax.set_xticks(x)
    ax.set_xticklabels(probs, rotation=20, ha="right", fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate")
    ax.grid(True, axis="y", alpha=0.3)
    if len(values) > 1:
        ax.legend(fontsize=8)
    return _save(fig, path)


# ---------------------------------------------------------------------------------------
def plot_metrics_vs_key(rows: list[dict], key: str, metrics: list[str], others: list[str],
                        path: Path) -> Path:
    """One panel per metric against the swept ``key``; a line per setting of the other
    swept keys; points of runs that did not pass drawn hollow."""
    n = max(1, len(metrics))
    ncol = min(3, n)
    nrow = math.ceil(n / ncol)
    fig = Figure(figsize=(4.2 * ncol, 3.2 * nrow))
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(tuple(str(r.get(k)) for k in others), []).append(r)
    for i, m in enumerate(metrics):
        ax = fig.add_subplot(nrow, ncol, i + 1)
        for j, (g, rs) in enumerate(sorted(groups.items())):
            pts = sorted(((r[key], r.get(m), r.get("passed")) for r in rs
                          if isinstance(r.get(key), (int, float))
                          and isinstance(r.get(m), (int, float))), key=lambda p: p[0])
            if not pts:
                continue
            x = [p[0] for p in pts]
            y = [p[1] for p in pts]
            lab = ", ".join(f"{short_key(k)}={v}" for k, v in zip(others, g)) or None
            (line,) = ax.plot(x, y, marker=MARKERS[j % len(MARKERS)], ms=4, lw=1, label=lab)
            bad = [(p[0], p[1]) for p in pts if not p[2]]
            if bad:
                ax.plot(*zip(*bad), ls="none", marker="o", ms=8, mfc="none",
                        mec="red", mew=1.2)
        ax.set_xlabel(key)
        ax.set_title(m, fontsize=9)
        ax.grid(True, alpha=0.3)
        if i == 0 and others and len(groups) <= 8:
            ax.legend(fontsize=7)
    fig.suptitle(f"metrics against {key} (red rings: checks not passed)", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def plot_pareto(rows: list[dict], front: list[dict], x: str, y: str, path: Path) -> Path:
    """Every point of the sweep in the (x, y) plane, the Pareto front (both minimized)
    joined; points that did not pass drawn as crosses."""
    fig = Figure(figsize=(6.0, 4.5))
    ax = fig.add_subplot(1, 1, 1)
    good = [r for r in rows if r.get("passed")]
    bad = [r for r in rows if not r.get("passed")]
    for rs, kw in ((good, dict(marker="o", color="tab:blue", label="passed")),
                   (bad, dict(marker="x", color="tab:gray", label="not passed"))):
        pts = [(r[x], r[y]) for r in rs if isinstance(r.get(x), (int, float))
               and isinstance(r.get(y), (int, float))]
        if pts:
            ax.plot(*zip(*pts), ls="none", **kw)
    if front:
        fx = [r[x] for r in front]
        fy = [r[y] for r in front]
        ax.step(fx, fy, where="post", color="tab:red", lw=1.5)
        ax.plot(fx, fy, ls="none", marker="o", ms=9, mfc="none", mec="tab:red",
                label="Pareto front")
    ax.set_xlabel(f"{x} (minimized)")
    ax.set_ylabel(f"{y} (minimized)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"Pareto front: {y.rsplit('.', 1)[-1]} against {x.rsplit('.', 1)[-1]}",
                 fontsize=10)
    return _save(fig, path)
