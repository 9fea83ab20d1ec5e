"""The QP tracker keeps the joints' speed limits: arm3's minimum-time reference rides the
waist's speed limit (retime margin 1, as the shipped file has it), and computed-torque
feedback on top of it went 0.024 % over; the QP's speed rows hold it."""
from __future__ import annotations

from pathlib import Path

import numpy as np

import workbench as wb

ROOT = Path(__file__).resolve().parents[2]


def test_qp_tracker_holds_the_speed_limit_of_a_reference_that_rides_it():
    res = wb.run(wb.load_problem(ROOT / "problems" / "arm3_min_time.yaml",
                                 overrides={"report": None}))
    tr = res.tracked
    vmax = np.asarray(res.model.limits.dq_max if getattr(res.model, "limits", None) is not None
                      else res.problem.bounds.dq_max, float)
    ratio = np.max(np.abs(tr.dq) / vmax[:, None])
    assert res.problem.track.controller == "qp"
    assert ratio <= 1.0, ratio
    assert 0.99 < ratio                       # the reference does ride the limit
    assert res.track_result.stats["speed_rows"] == 3
    assert res.track_result.stats["fallback_ticks"] == 0
    assert res.checks["max_dq_ratio"]["passed"]
