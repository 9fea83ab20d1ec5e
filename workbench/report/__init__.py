"""The report: plots, the animation and the self-contained ``report.html``.

Together with :mod:`workbench.bench.plots` (the suite and sweep figures) this package is
where matplotlib is imported. Both draw on ``matplotlib.figure.Figure`` objects (never
pyplot), rendered with Agg, so nothing ever opens a window.

    from workbench.report import plots, make_report, PLOT_FUNCTIONS
    fig = plots.joints({"plan": plan, "tracked": tracked}, model, problem=problem)
    paths = make_report(run_dir, problem=problem, model=model, trajs=trajs, plan_info=info,
                        checks=checks, phase=phase, metrics=metrics,
                        plots=["joints", "torques"], formats=["png", "svg"], animation=True)
"""
import sys

import matplotlib

if "matplotlib.pyplot" not in sys.modules:      # leave a caller's own pyplot session alone
    matplotlib.use("Agg")

from . import animation, plots  # noqa: E402
from .animation import write_gif  # noqa: E402
from .html import make_report, render_html  # noqa: E402
from .plots import PLOT_FUNCTIONS, compare_plot  # noqa: E402

__all__ = ["plots", "animation", "make_report", "render_html", "write_gif", "PLOT_FUNCTIONS", "compare_plot"]
