"""When toppra's controllable sets run empty inside a path whose every grid point is
feasible (a discretisation artefact), the path-following OCP solves it instead; a path the
OCP cannot retime either is refused with toppra's message."""
from __future__ import annotations

from dataclasses import replace

import pytest

import workbench.retime.toppra_method as tm
from workbench.errors import InfeasiblePathError
from workbench.retime import retime

from support import two_link


def test_interior_toppra_failure_falls_back_to_the_ocp(monkeypatch):
    pr = two_link()
    ref = retime(two_link(method="ocp"))
    real = tm.solve_toppra

    def empty_inside(pc, sd0, sd1, *a, **k):
        res = real(pc, sd0, sd1, *a, **k)
        return replace(res, ok=False, fail_index=pc.n // 2)
    monkeypatch.setattr(tm, "solve_toppra", empty_inside)
    r = retime(pr)
    assert "path-following OCP" in r.stats["fallback"]
    assert r.duration == pytest.approx(ref.duration, rel=1e-6)


def test_a_path_the_ocp_cannot_retime_either_keeps_toppras_message(monkeypatch):
    pr = two_link()
    real = tm.solve_toppra

    def empty_inside(pc, sd0, sd1, *a, **k):
        return replace(real(pc, sd0, sd1, *a, **k), ok=False, fail_index=pc.n // 2)
    import workbench.retime.ocp_method as om

    def no_ocp(*a, **k):
        raise InfeasiblePathError("retime ocp: Ipopt finds no time law")
    monkeypatch.setattr(tm, "solve_toppra", empty_inside)
    monkeypatch.setattr(om, "solve_ocp", no_ocp)
    with pytest.raises(InfeasiblePathError, match="controllable set empty"):
        retime(pr)
