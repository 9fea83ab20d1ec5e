"""The retime stage's one-time set-up: toppra is imported without matplotlib.pyplot (its
algorithm module imports it at the top, for plots the workbench never asks for)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_toppra_is_imported_without_matplotlib_and_its_plt_still_works():
    code = ("import sys; import workbench.retime.toppra_method as tm; "
            "print('matplotlib' in sys.modules, 'matplotlib.pyplot' in sys.modules); "
            "import toppra.algorithm.algorithm as a; print(callable(a.plt.plot)); "
            "import matplotlib.pyplot as plt; print(type(plt).__name__, plt.plot is a.plt.plot)")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "False", "True", "module", "True"]
