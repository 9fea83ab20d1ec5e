"""The report: every plot function, the animation, and a self-contained report.html that
renders in a browser (headless Chromium, skipped only where it is not installed)."""
from __future__ import annotations

import re
import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest
from matplotlib.figure import Figure
from PIL import Image

import workbench as wb
from workbench.models.model import Model
from workbench.problem import problem_from_dict
from workbench.report import PLOT_FUNCTIONS, make_report, plots
from workbench.report.animation import frame_times, write_gif
from workbench.trajectory import Trajectory

from report.motion import rest_to_rest   # tests/report/motion.py


# -- fixtures: a planar press problem, a spatial arm, synthetic trajectories ---------------
PRESS = {
    "model": {"builtin": "two_link_planar"},
    "limits": {"q": {"lower": [-3.2, -3.0], "upper": [3.2, 0.0]}, "tau": {"max": 80.0},
               "dq": {"max": 6.0}, "ee_force": {"max": 60.0}},
    "task": {"start": {"q": [1.5708, -2.2143], "dq": [0, 0]}, "goal": {"dq": [0, 0]},
             "duration": 2.0,
             "waypoints": [{"t": 1.0, "ee": [1.0, 0.6], "tol": 0.05}, {"t": 0.5, "q": [1.0, -1.5]}],
             "obstacles": [{"circle": {"center": [0.3, 1.2], "radius": 0.2}}],
             "contact": {"surface": {"point": [0.0, 0.0], "normal": [0.0, 1.0]},
                         "press": {"start": 1.2, "end": 2.0, "force": 40.0, "at": [1.2, 0.0]}}},
    "plan": {"method": "hermite_simpson", "intervals": 80},
    "retime": {"gridpoints": 100},
    "track": {"trajectory": "retimed", "controller": "qp", "rate": 1000},
    "checks": {"max_tracking_error": 0.02, "max_tau_ratio": 1.0, "max_ee_force": 60.0},
    "report": {"animation": True, "formats": ["png", "svg"]},
}

CHECKS = {
    "max_tracking_error": {"value": 0.0123, "limit": 0.02, "passed": True, "where": "theta2",
                           "when": 0.84, "detail": "max |q - q_ref| over the tracked run"},
    "max_tau_ratio": {"value": 1.05, "limit": 1.0, "passed": False, "where": "theta1",
                      "when": 0.1, "detail": "saturated at the start <b>"},
    "max_ee_force": {"value": 41.2, "limit": 60.0, "passed": True, "where": "tool", "when": 1.3,
                     "detail": None},
}
PLAN_INFO = {"method": "hermite_simpson", "solver": "ipopt", "status": "Solve_Succeeded",
             "success": True, "iterations": 37, "objective": 123.456, "build_s": 0.21,
             "solve_s": 0.53, "max_defect": 3.2e-9, "stats": {"iter_count": 37}}
METRICS = {"plan_duration": 2.0, "retimed_duration": 1.4,
           "retime": {"method": "toppra", "gridpoints": 100, "duration": 1.4}}


def planar_link_points(model):
    """Attach link_points (base, elbow, tool) to a two-link model with unit links."""
    q = ca.SX.sym("q", 2)
    p1 = ca.vertcat(ca.cos(q[0]), ca.sin(q[0]))
    p2 = p1 + ca.vertcat(ca.cos(q[0] + q[1]), ca.sin(q[0] + q[1]))
    model.link_points = ca.Function("link_points", [q], [ca.horzcat(ca.DM.zeros(2, 1), p1, p2)],
                                    ["q"], ["points"])
    return model


def spatial_arm():
    """A 3-joint spatial arm (yaw, shoulder, elbow; 0.5 m links) with link_points."""
    q, dq = ca.SX.sym("q", 3), ca.SX.sym("dq", 3)
    base = ca.DM([0, 0, 0.3])

    def dirn(a, b):
        return ca.vertcat(ca.cos(q[0]) * ca.cos(a), ca.sin(q[0]) * ca.cos(a), ca.sin(a))
    p1 = base + 0.5 * dirn(q[1], None)
    p2 = p1 + 0.5 * dirn(q[1] + q[2], None)
    M = ca.diag(ca.vertcat(1.0, 2.0, 1.0)) + 0.1 * ca.cos(q[2]) * ca.DM.ones(3, 3)
    g = ca.vertcat(0, 9.81 * ca.cos(q[1]), 2.0 * ca.cos(q[1] + q[2]))
    lim = wb.Limits(np.full(3, -3.0), np.full(3, 3.0), np.full(3, 4.0), np.full(3, np.inf),
                    np.full(3, np.inf), np.full(3, 30.0))
    m = Model("arm3_test", q, dq, M, g, tip_expr=p2, joint_names=["yaw", "shoulder", "elbow"],
              limits=lim)
    m.link_points = ca.Function("link_points", [q], [ca.horzcat(ca.DM.zeros(3, 1), base, p1, p2)])
    return m


def make_trajs(model, T=2.0, q0=None, q1=None, rate=1000.0, with_force=True):
    nq, nu = model.nq, model.nu
    q0 = np.linspace(1.2, -0.8, nq) if q0 is None else np.asarray(q0, float)
    q1 = np.linspace(0.2, -1.6, nq) if q1 is None else np.asarray(q1, float)

    def make(T, K):
        t, q, dq, ddq = rest_to_rest(q0, q1, T, K)
        h = np.array(model.inverse_dynamics.map(K)(q, dq, ddq))
        tau = np.linalg.pinv(model.B) @ h
        return t, q, dq, ddq, tau
    plan = Trajectory(*make(T, 81))
    retimed = Trajectory(*make(0.7 * T, 120))
    Kt = int(0.7 * T * rate) + 1
    t, q, dq, ddq, tau = make(0.7 * T, Kt)
    err = 0.01 * np.sin(7 * t)[None, :] * np.arange(1, nq + 1)[:, None]
    kw = {}
    if with_force and model.tip_dim:
        f = np.zeros((model.tip_dim, Kt))
        f[-1] = np.where(t > 0.8, 40.0 * (1 - np.exp(-(t - 0.8) * 20)), 0.0)
        kw = dict(f_ee=f, f_ee_hat=f + np.random.default_rng(0).normal(0, 0.5, f.shape))
    extra = {"q_ref": q, "dq_ref": dq, "tau_cmd": 1.05 * tau, "tau_applied": np.clip(1.05 * tau, -80, 80)}
    if model.tip_dim:
        extra["sv"] = np.vstack([np.full(Kt, 1.2), 0.3 + 0.2 * np.sin(t)])[: min(model.tip_dim, nq)]
    tracked = Trajectory(t, q + err, dq + 0.05 * np.cos(7 * t), ddq, tau, extra=extra, **kw)
    return {"plan": plan, "retimed": retimed, "tracked": tracked}


def make_phase(N=100):
    s = np.linspace(0, 1, N + 1)
    mvc = 3.5 + np.sin(6 * s)
    mvc[40:45] = np.inf                      # unconstrained stretch: must not break the plot
    K = np.column_stack([np.zeros(N + 1), np.minimum(mvc, 3.2) ** 2])
    K[3] = np.nan                            # an empty set somewhere
    sd = np.minimum(np.sqrt(8 * np.minimum(s, 1 - s)), 3.0)
    active = np.array(["tau[0]"] * 30 + ["dq[1]"] * 40 + ["tau[1]"] * 30 + [""])
    return {"s": s, "K": K, "mvc": mvc, "sd": sd, "active": active}


@pytest.fixture(scope="module")
def press():
    prob = problem_from_dict(PRESS, name="press_test")
    model = planar_link_points(prob.build_model())
    return prob, model, make_trajs(model, q0=[1.5708, -2.2143], q1=[0.3, -0.9])


def _has_data(fig: Figure) -> bool:
    for ax in fig.axes:
        if any(len(np.atleast_1d(line.get_xdata())) > 1 for line in ax.get_lines()):
            return True
        if ax.collections:
            return True
    return False


# -- plot functions -------------------------------------------------------------------------
@pytest.mark.parametrize("name", [n for n in PLOT_FUNCTIONS if n != "clearance"])
def test_every_plot_returns_a_figure_with_data(press, name):
    # "clearance" needs link geometry: tests/report/test_collision_drawings.py and
    # tests/collision/test_plan_clearance.py draw it
    prob, model, trajs = press
    fig = PLOT_FUNCTIONS[name](trajs, model, problem=prob, phase=make_phase(),
                               limits=prob.bounds, unused_context="ignored")
    assert isinstance(fig, Figure)
    assert _has_data(fig)
    fig.savefig(__import__("io").BytesIO(), format="png", dpi=40)   # it renders


def test_plot_functions_are_the_module_functions():
    assert set(PLOT_FUNCTIONS) == {"joints", "torques", "phase", "ee_path", "velocity_profile",
                                   "tracking", "ee_force", "clearance"}
    for name, fn in PLOT_FUNCTIONS.items():
        mod = plots._clearance_plot if name == "clearance" else plots
        assert getattr(mod, name) is fn


def test_plots_without_their_data_return_none():
    model = wb.build_model({"builtin": "two_link_planar"})
    trajs = make_trajs(model, with_force=False)
    plan_only = {"plan": trajs["plan"]}
    assert plots.ee_force(plan_only, model) is None
    assert plots.ee_force(trajs, model) is None          # tracked, but no f_ee
    assert plots.tracking(plan_only, model) is None
    assert plots.velocity_profile(trajs, model, phase=None) is None
    assert plots.joints({}, model) is None
    # a model without a tool has no workspace path
    nontip = wb.build_model({"lagrangian": {"coordinates": ["x"], "kinetic": "0.5*dx^2", "potential": "0"}})
    t = np.linspace(0, 1, 11)
    assert plots.ee_path({"plan": Trajectory(t, t[None], np.ones((1, 11)))}, nontip) is None


def test_a_zero_force_is_shown_only_where_force_is_part_of_the_task(press):
    prob, model, trajs = press
    free = wb.build_model({"builtin": "two_link_planar"})
    t = trajs["plan"].t
    plan = Trajectory(t, trajs["plan"].q, trajs["plan"].dq, tau=trajs["plan"].tau,
                      f_ee=np.zeros((2, t.size)))
    assert plots.ee_force({"plan": plan}, free) is None             # free motion, no limit
    assert isinstance(plots.ee_force({"plan": plan}, model, problem=prob), Figure)  # contact


def test_plots_from_python_with_defaults_only():
    """Called by hand: no problem, no limits, only the model's own (infinite) limits."""
    model = wb.build_model({"builtin": "two_link_planar"})
    trajs = make_trajs(model)
    for name in ("joints", "torques", "phase", "ee_path", "tracking", "ee_force"):
        fig = PLOT_FUNCTIONS[name](trajs, model)
        assert isinstance(fig, Figure) and _has_data(fig), name


def test_tracking_without_q_ref_uses_the_reference_trajectory(press):
    prob, model, trajs = press
    tr = trajs["tracked"]
    bare = Trajectory(tr.t, tr.q, tr.dq, tr.ddq, tr.tau)
    fig = plots.tracking({"retimed": trajs["retimed"], "tracked": bare}, model, problem=prob)
    assert isinstance(fig, Figure)
    err = fig.axes[0].get_lines()[0].get_ydata()
    assert np.max(np.abs(err)) < 0.05        # q − q_ref, not q


def test_spatial_plots_and_underactuated_model():
    arm = spatial_arm()
    trajs = make_trajs(arm)
    fig = plots.ee_path(trajs, arm)
    assert any(getattr(ax, "name", "") == "3d" for ax in fig.axes)
    for name in ("joints", "torques", "phase", "tracking", "ee_force"):
        assert isinstance(PLOT_FUNCTIONS[name](trajs, arm), Figure), name
    cp = wb.build_model({"builtin": "cart_pole"})
    trajs = make_trajs(cp, q0=[0, 0], q1=[0.8, 3.14])
    fig = plots.torques(trajs, cp)
    assert len([ax for ax in fig.axes if ax.get_visible()]) == cp.nu == 1


# -- animation ------------------------------------------------------------------------------
def test_frame_times_real_time_and_bounded():
    for T in (0.05, 1.4, 2.0, 17.3):
        ft = frame_times(0.0, T)
        assert 2 <= len(ft) <= 60 and ft[0] == 0.0 and ft[-1] == pytest.approx(T)
        dt = ft[1] - ft[0]
        assert dt >= 0.02 - 1e-12 and abs(dt * 100 - round(dt * 100)) < 1e-9


@pytest.mark.parametrize("which", ["planar_chain", "planar_tool_only", "spatial_chain"])
def test_animation_gif(tmp_path, press, which):
    prob, model, trajs = press
    if which == "planar_tool_only":
        model = wb.build_model({"builtin": "two_link_planar"})       # fk only: dot and trace
    elif which == "spatial_chain":
        model, prob = spatial_arm(), None
        trajs = make_trajs(model)
    path = write_gif(tmp_path / "a.gif", trajs, model, problem=prob)
    assert path is not None and path.stat().st_size < 2_000_000
    with Image.open(path) as im:
        assert 2 <= im.n_frames <= 60
        im.seek(im.n_frames // 2)
        assert len(im.convert("RGB").getcolors(1 << 16) or range(300)) > 1


def test_no_animation_without_geometry(tmp_path):
    nontip = wb.build_model({"lagrangian": {"coordinates": ["x"], "kinetic": "0.5*dx^2", "potential": "0"}})
    t = np.linspace(0, 1, 11)
    assert write_gif(tmp_path / "a.gif", {"plan": Trajectory(t, t[None], np.ones((1, 11)))},
                     nontip) is None


# -- make_report and report.html -----------------------------------------------------------
EXTERNAL = re.compile(r"""(?:src|href)\s*=\s*["']?\s*(?:https?:)?//""", re.I)


def _assert_self_contained(text: str):
    assert not EXTERNAL.search(text), EXTERNAL.search(text).group(0)
    # the 3-D scene's inline scripts (vendored three.js names the XHTML namespace, an
    # identifier, never fetched): no script loaded from a file or the network
    plain = text.replace("http://www.w3.org/1999/xhtml", "")
    assert "http://" not in plain and "https://" not in plain
    assert not re.search(r"<script[^>]*\ssrc\s*=", text, re.I)
    for src in re.findall(r"""<img[^>]*\ssrc="([^"]*)""", text):
        assert src.startswith("data:image/"), src[:60]


# the tests that read the one whole report (all plots, png and svg, the animation: ~9 s)
# run on one xdist worker, so that it is made once
_ONE_REPORT = pytest.mark.xdist_group("report_dir")


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory, press):
    prob, model, trajs = press
    out = tmp_path_factory.mktemp("run")
    paths = make_report(out, problem=prob, model=model, trajs=trajs, plan_info=PLAN_INFO,
                        checks=CHECKS, phase=make_phase(), metrics=METRICS,
                        plots=list(PLOT_FUNCTIONS), formats=["png", "svg"], animation=True,
                        strict=True)
    return out, paths


@_ONE_REPORT
def test_make_report_writes_every_file(report_dir):
    out, paths = report_dir
    for name in PLOT_FUNCTIONS:
        if name == "clearance":         # no link geometry in this problem: none drawn
            assert "plots/clearance.png" not in paths
            continue
        for fmt in ("png", "svg"):
            assert paths[f"plots/{name}.{fmt}"] == out / "plots" / f"{name}.{fmt}"
            assert (out / "plots" / f"{name}.{fmt}").stat().st_size > 1000
    assert paths["animation.gif"] == out / "animation.gif"
    assert paths["report.html"] == out / "report.html"
    assert all(p.is_file() for p in paths.values())
    with Image.open(out / "plots" / "joints.png") as im:
        assert im.size[0] >= 600


@_ONE_REPORT
def test_report_html_is_self_contained_and_complete(report_dir):
    out, _ = report_dir
    text = (out / "report.html").read_text(encoding="utf-8")
    _assert_self_contained(text)
    assert text.count('src="data:image/png;base64,') >= len(PLOT_FUNCTIONS)
    assert 'src="data:image/gif;base64,' in text
    for section in ("summary", "checks", "plots", "animation", "problem", "model", "plan",
                    "retime", "metrics"):
        assert f'id="{section}"' in text
    # the checks table: one row per check, coloured by the verdict, text escaped
    assert text.count('<tr class="pass">') == 2 and text.count('<tr class="fail">') == 1
    assert "&lt;b&gt;" in text and "saturated at the start <b>" not in text
    assert "Solve_Succeeded" in text and "hermite_simpson" in text
    assert "theta1" in text and "two_link_planar" in text
    assert "1 of 3 checks FAILED" in text


def test_report_for_an_energy_model_prints_its_equations(tmp_path):
    raw = {"model": {"lagrangian": {"coordinates": ["x"], "params": {"m": 1.0, "k": 40.0, "c": 0.8},
                                    "kinetic": "0.5*m*dx^2", "potential": "0.5*k*x^2",
                                    "dissipation": "0.5*c*dx^2", "tip": ["x", "0"]}},
           "limits": {"tau": {"max": 5.0}},
           "task": {"start": {"q": 0.0}, "goal": {"q": 0.5}, "duration": 2.0}}
    prob = problem_from_dict(raw, name="msd")
    model = prob.build_model()
    assert model.latex
    trajs = make_trajs(model, q0=[0.0], q1=[0.5], with_force=False)
    trajs.pop("retimed")
    paths = make_report(tmp_path, problem=prob, model=model, trajs=trajs, plan_info={},
                        checks={}, phase=None, metrics={}, plots=["joints", "velocity_profile",
                                                                  "ee_force", "ee_path"],
                        formats=["svg"], animation=True, strict=True)
    assert "plots/joints.svg" in paths and "plots/velocity_profile.svg" not in paths
    assert "animation.gif" in paths          # a tool dot on its trace
    text = paths["report.html"].read_text(encoding="utf-8")
    _assert_self_contained(text)
    assert 'class="eq"' in text              # mathtext rendering of the LaTeX
    assert "\\tau_{x}" in text               # and its source
    assert "velocity_profile" in text and "no checks" in text


def test_a_failed_run_reports_its_error(tmp_path, press):
    prob, model, trajs = press
    metrics = {"status": "error", "error": "track stage: RuntimeError: diverged",
               "traceback": "Traceback (most recent call last):\n  ...\nRuntimeError: diverged"}
    paths = make_report(tmp_path, problem=prob, model=model, trajs={"plan": trajs["plan"]},
                        plan_info=PLAN_INFO, checks={}, phase=None, metrics=metrics,
                        plots=["joints", "tracking"], formats=["png"], animation=False,
                        strict=True)
    text = paths["report.html"].read_text(encoding="utf-8")
    assert 'class="error"' in text and "diverged" in text and "tracking" in text


def test_a_failing_plot_does_not_cost_the_report(tmp_path, press, monkeypatch):
    prob, model, trajs = press

    def broken(*a, **k):
        raise RuntimeError("boom")
    monkeypatch.setitem(PLOT_FUNCTIONS, "phase", broken)
    paths = make_report(tmp_path, problem=prob, model=model, trajs=trajs, plan_info=None,
                        checks=None, phase=None, metrics=None, plots=["joints", "phase"],
                        formats=["png"], animation=False)
    assert "plots/joints.png" in paths and "plots/phase.png" not in paths
    assert "boom" in paths["report.html"].read_text(encoding="utf-8")
    with pytest.raises(RuntimeError):
        make_report(tmp_path, problem=prob, model=model, trajs=trajs, plots=["phase"],
                    strict=True)


CHROMIUM = shutil.which("chromium")


@pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium (Debian package 'chromium') "
                                              "is not installed")
@_ONE_REPORT
def test_report_renders_in_headless_chromium(report_dir, tmp_path):
    out, _ = report_dir
    shot = tmp_path / "report.png"
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
           "--no-first-run", "--disable-background-networking", "--disable-component-update",
           "--disable-sync", f"--user-data-dir={tmp_path / 'profile'}",
           f"--screenshot={shot}", "--window-size=1200,2000",
           (out / "report.html").resolve().as_uri()]
    subprocess.run(cmd, check=False, capture_output=True, timeout=120)
    assert shot.is_file(), "chromium wrote no screenshot"
    with Image.open(shot) as im:
        assert im.size == (1200, 2000)
        rgb = im.convert("RGB")
        colours = rgb.getcolors(1 << 20)
        assert colours is None or len(colours) > 1, "the page rendered blank"
        # the header band is dark, the page body light: the CSS was applied
        assert sum(rgb.getpixel((20, 20))) < 200 and sum(rgb.getpixel((5, 1900))) > 600


# -- the design review: margins, checks not evaluated, time axes, limit lines ---------------
@_ONE_REPORT
def test_margins_section_sits_high_and_marks_active_limits(report_dir):
    out, _ = report_dir
    text = (out / "report.html").read_text(encoding="utf-8")
    assert 'id="margins"' in text
    assert text.index('id="checks"') < text.index('id="margins"') < text.index('id="plots"')
    sec = text[text.index('id="margins"'):text.index('id="plots"')]
    for name in ("plan", "retimed", "tracked"):
        assert f"<h3>{name} " in sec
    assert "theta1" in sec and "% of range" in sec and "RMS τ" in sec
    # the test trajectories command 1.05 × their torque: not at the limit (80 N·m) unless
    # they are; every peak ratio is printed with its time
    assert re.search(r"\d\.\d{3} @ [\d.]+ s", sec)


def test_margins_flag_a_joint_held_at_its_limit(tmp_path, press):
    prob, model, trajs = press
    plan = trajs["plan"]
    q = plan.q.copy()
    q[1, 20:50] = prob.bounds.q_upper[1] - 1e-3         # theta2 held at its upper limit
    held = Trajectory(plan.t, q, plan.dq, plan.ddq, plan.tau)
    paths = make_report(tmp_path, problem=prob, model=model, trajs={"plan": held},
                        plan_info=PLAN_INFO, checks={}, metrics={}, plots=[], strict=True)
    text = paths["report.html"].read_text(encoding="utf-8")
    sec = text[text.index('id="margins"'):text.index('id="plots"')]
    assert "Limits active" in sec and "theta2 at its upper limit" in sec
    assert 'class="num hot"' in sec


def test_a_failed_plan_says_its_checks_were_not_evaluated(tmp_path, press):
    prob, model, trajs = press
    info = dict(PLAN_INFO, success=False, status="Infeasible_Problem_Detected")
    metrics = {"status": "error", "error": "plan failed: Infeasible_Problem_Detected"}
    paths = make_report(tmp_path, problem=prob, model=model, trajs={"plan": trajs["plan"]},
                        plan_info=info, checks={}, metrics=metrics, plots=["joints"],
                        strict=True)
    text = paths["report.html"].read_text(encoding="utf-8")
    assert "no checks were asked for" not in text and ">no checks<" not in text
    assert "3 checks not evaluated" in text
    assert "not evaluated because the plan failed" in text
    for name in PRESS["checks"]:
        assert name in text


def test_every_time_plot_is_in_seconds_with_a_marker_at_each_check(press):
    """Plan and retimed last differently (2 s and 1.4 s): both are drawn against t [s],
    each ending at its own duration, and each check's `when` is marked on every panel."""
    prob, model, trajs = press
    for name in ("joints", "torques", "tracking", "ee_force"):
        fig = PLOT_FUNCTIONS[name](trajs, model, problem=prob, checks=CHECKS)
        visible = [ax for ax in fig.axes if ax.get_visible()]
        assert any(ax.get_xlabel() == "t [s]" for ax in visible), name
        assert not any("T" in ax.get_xlabel() for ax in visible), name
        for ax in visible:
            xs = {round(float(line.get_xdata()[0]), 6) for line in ax.get_lines()
                  if len(line.get_xdata()) == 2 and line.get_xdata()[0] == line.get_xdata()[1]}
            assert {0.84, 0.1, 1.3} <= xs, (name, xs)
        texts = " ".join(t.get_text() for ax in visible for t in ax.texts)
        assert "max_tau_ratio" in texts and "max_tracking_error" in texts, name
    fig = plots.joints(trajs, model, problem=prob)
    ends = {line.get_label(): line.get_xdata()[-1] for line in fig.axes[0].get_lines()}
    assert ends["plan"] == pytest.approx(2.0) and ends["retimed"] == pytest.approx(1.4)


def test_torque_plot_draws_the_retime_margin(press):
    prob, model, trajs = press
    raw = dict(PRESS, retime={"gridpoints": 100, "margin": 0.85, "constraints": ["dq", "tau"]})
    prob2 = problem_from_dict(raw, name="press_margin")
    fig = plots.torques(trajs, model, problem=prob2)
    labels = [l.get_label() for l in fig.axes[0].get_lines()]
    assert "retime margin 0.85 × τ max" in labels
    ys = {round(abs(l.get_ydata()[0]), 6) for l in fig.axes[0].get_lines()
          if l.get_label() in ("retime margin 0.85 × τ max", "_child")}
    assert round(0.85 * 80.0, 6) in ys
    fig = plots.torques(trajs, model, problem=prob)         # margin 1: no margin line
    assert not any("margin" in l.get_label() for l in fig.axes[0].get_lines())


def test_retime_margin_drawn_on_the_limits_the_retimer_constrains(press):
    """retime.margin scales every limit in retime.constraints: drawn on q̇ where "dq" is
    one of them, on τ only where "tau" is."""
    prob, model, trajs = press

    def labels(fig):
        return {l.get_label() for ax in fig.axes for l in ax.get_lines()}
    dq_only = problem_from_dict(dict(PRESS, retime={"margin": 0.85, "constraints": ["dq"]}),
                                name="dq_only")
    assert "retime margin 0.85 × q̇ max" in labels(plots.joints(trajs, model, problem=dq_only))
    assert not any("margin" in lb for lb in labels(plots.torques(trajs, model, problem=dq_only)))
    fig = plots.joints(trajs, model, problem=dq_only)
    ys = {round(abs(float(l.get_ydata()[0])), 6) for l in fig.axes[1].get_lines()
          if len(l.get_ydata()) == 2 and l.get_ydata()[0] == l.get_ydata()[1]}
    assert round(0.85 * 6.0, 6) in ys                      # 0.85 × dq max (6 rad/s)
    tau_only = problem_from_dict(dict(PRESS, retime={"margin": 0.85, "constraints": ["tau"]}),
                                 name="tau_only")
    assert not any("margin" in lb for lb in labels(plots.joints(trajs, model, problem=tau_only)))
    assert "retime margin 0.85 × τ max" in labels(plots.torques(trajs, model, problem=tau_only))


def test_force_plot_shades_the_press_window(press):
    prob, model, trajs = press
    fig = plots.ee_force(trajs, model, problem=prob)
    labels = [p.get_label() for p in fig.axes[0].patches]
    assert "press window" in labels
    xs = [p for p in fig.axes[0].patches if p.get_label() == "press window"][0].get_x()
    assert xs == pytest.approx(1.2)


def test_lower_half_is_tables_with_units_and_one_raw_block(tmp_path, press):
    prob, model, trajs = press
    metrics = dict(METRICS, times={"model": 0.01, "plan": 1.5, "retime": 0.2},
                   stages=["model", "plan", "retime"], status="passed",
                   versions={"casadi": "3.8", "numpy": "2.4"},
                   track={"controller": "qp", "reference": "retimed",
                          "stats": {"rate_hz": 1000.0, "ticks": 1401, "tick_us_median": 30.0}})
    paths = make_report(tmp_path, problem=prob, model=model, trajs=trajs, plan_info=PLAN_INFO,
                        checks=CHECKS, phase=make_phase(), metrics=metrics, plots=[],
                        strict=True)
    text = paths["report.html"].read_text(encoding="utf-8")
    assert text.count('<details class="raw">') == 1        # (besides: the LaTeX source)
    raw = text[text.index('<details class="raw">'):]
    before = text[:text.index('<details class="raw">')]
    assert 'class="yaml"' not in before and 'class="json"' not in before
    assert "metrics.json" in raw and "hermite_simpson" in raw and "ee_force" in raw
    assert 'class="kv inner"' not in text                  # no nested key dumps
    lower = text[text.index('id="plan"'):text.index('<details class="raw">')]
    assert "<pre" not in lower
    # solver statistics, retime summary, stage times and tracking as quantity/value/unit
    plan = text[text.index('id="plan"'):text.index('id="retime"')]
    assert "solve time" in plan and '<td class="unit">s</td>' in plan
    ret = text[text.index('id="retime"'):text.index('id="trajectories"')]
    assert "retimed duration" in ret and "plan / retimed duration" in ret
    run = text[text.index('id="metrics"'):]
    assert "Stage times" in run and "<th>plan</th>" in run and "total" in run
    assert "controller tick, median" in run and "µs" in run
    # the limits and the checks carry units
    assert "q lower [u]" in text and "N·m" in text
    assert '<td class="unit">rad or m</td>' in text and "≤ 0.02" in text
