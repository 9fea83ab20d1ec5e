"""CLI messages a new user reads (issue 15): a suite handed to validate says it is a suite;
an unknown tip frame names the closest frames first and lists them all."""
from __future__ import annotations

from pathlib import Path

from workbench.cli import main

ROOT = Path(__file__).resolve().parents[2]


def test_validate_on_a_suite_says_it_is_a_suite(capsys):
    suite = ROOT / "problems" / "bench" / "solvers.yaml"
    assert main(["validate", str(suite)]) == 2
    err = capsys.readouterr().err
    assert "is a bench suite" in err and "workbench bench" in err
    assert "unknown key" not in err


def test_unknown_tip_frame_suggests_the_closest(tmp_path, capsys):
    f = tmp_path / "p.yaml"
    f.write_text(f"model: {{urdf: {ROOT / 'robots' / 'panda.urdf'}, tip: panda_hand_tc, "
                 "lock: {panda_finger_joint1: 0.0, panda_finger_joint2: 0.0}}\n"
                 "task: {duration: 1.0}\n")
    assert main(["validate", str(f)]) == 2
    err = capsys.readouterr().err
    assert "did you mean 'panda_hand_tcp'" in err and "model.tip" in err


def test_model_prints_units_and_does_not_guess_a_type(capsys):
    assert main(["model", str(ROOT / "problems" / "two_link_swingup.yaml")]) == 0
    out = capsys.readouterr().out
    assert "unit q" in out and "revolute  rad" in out and "N·m" in out
    assert main(["model", str(ROOT / "problems" / "mass_spring_damper.yaml")]) == 0
    out = capsys.readouterr().out
    assert "generalized" in out and "revolute" not in out


def test_compare_plot_has_a_title_joint_names_units_and_limits(tmp_path, saved_figures):
    import numpy as np

    import workbench as wb
    from workbench.report import compare_plot
    from workbench.trajectory import Trajectory
    prob = wb.load_problem(ROOT / "problems" / "two_link_swingup.yaml")
    model = prob.build_model()
    t = np.linspace(0, 1, 11)
    tr = Trajectory(t, np.zeros((2, 11)), np.zeros((2, 11)), tau=np.ones((2, 11)))
    compare_plot({"a": tr, "b": tr}, tmp_path / "c.png", model=model, limits=prob.bounds,
                 title="two_link: a vs b")
    fig = saved_figures[-1]
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert "theta1\nq [rad]" in labels and "τ [N·m]" in labels
    assert fig._suptitle.get_text() == "two_link: a vs b"
    assert any(len(ax.lines) > 2 for ax in fig.axes)        # the limit lines
