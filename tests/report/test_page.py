"""The design-review page a reviewer signs: tables styled, figures laid out for 6-7 joint
arms, the worst margins and what the verdict assumes at the top, checks not checked shown
as such, the clearance of each pair, no raw control characters; and the rendered page read
back from headless Chromium's DOM (computed styles, sections), not from the HTML string."""
from __future__ import annotations

import json
import re
import shutil
import subprocess
import warnings

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from workbench.checks import margins as margins_of
from workbench.problem import problem_from_dict
from workbench.report import PLOT_FUNCTIONS, make_report, plots
from workbench.report.html import CAPTIONS, WIDE_INCHES, clearance_caption, render_html
from workbench.report.summary import worst_margins
from workbench.trajectory import Trajectory

from report.motion import rest_to_rest   # tests/report/motion.py

SEVEN = {
    "model": {"builtin": "n_link_planar",
              "params": {"n": 7, "masses": [1.0] * 7, "lengths": [0.3] * 7}},
    "limits": {"q": {"lower": -2.9, "upper": 2.9}, "dq": {"max": 2.0}, "tau": {"max": 40.0}},
    "task": {"start": {"q": [0.0] * 7}, "goal": {"q": [0.5] * 7}, "duration": 2.0,
             "obstacles": [{"circle": {"center": [1.0, 1.0], "radius": 0.1}, "name": "post A"},
                           {"circle": {"center": [1.02, 1.0], "radius": 0.1}, "name": "post B"}]},
    "retime": {"margin": 0.85, "constraints": ["dq", "tau"]},
    "track": {"trajectory": "retimed", "controller": "computed_torque", "rate": 500},
    "checks": {"max_tracking_error": 0.02, "max_tau_ratio": 1.0},
}

CHECKS = {
    "max_tracking_error": {"value": 0.004, "limit": 0.02, "passed": True,
                           "where": "panda_joint7", "when": 0.61, "detail": ""},
    "max_tau_ratio": {"value": 1.05, "limit": 1.0, "passed": False, "where": "panda_joint2",
                      "when": 0.25, "detail": "beyond"},
    "max_dq_ratio": {"value": float("nan"), "limit": 1.0, "passed": True, "where": "",
                     "when": float("nan"), "checked": False,
                     "detail": "not checked: the model has no speed limits"},
    "retime_dense_check": {"value": 0.824, "limit": 0.01, "passed": False,
                           "where": "panda_joint1", "when": 0.02,
                           "detail": "tau of panda_joint1 exceeds its limit by 82.4 % at t = 0.02 s"},
    "min_clearance": {"value": 0.0104, "limit": 0.01, "passed": True,
                      "where": "panda_hand – divider (tracked)", "when": 1.1, "detail": "",
                      "pairs": [
                          {"a": "panda_hand", "b": "divider", "kind": "obstacle",
                           "status": "moving", "min": 0.0104, "t": 1.1, "trajectory": "tracked",
                           "margin": 0.01, "why": ""},
                          {"a": "panda_link5", "b": "panda_link2", "kind": "self",
                           "status": "moving", "min": 0.2, "t": 0.4, "trajectory": "tracked",
                           "margin": 0.01, "why": ""},
                          {"a": "panda_link0", "b": "table", "kind": "obstacle",
                           "status": "fixed", "min": 0.01, "t": 0.0, "trajectory": "plan",
                           "margin": 0.01, "why": "panda_link0 is rigid to the base"},
                          {"a": "shoulder_link", "b": "upper_arm_link", "kind": "self",
                           "status": "excluded", "min": -0.02, "t": 0.0, "trajectory": "plan",
                           "margin": 0.01, "why": "capsules overlap at the start"}]},
}

ASSUMPTIONS = [
    {"kind": "geometry", "text": "fallback capsules stand in for panda_link3, panda_link4"},
    {"kind": "model_error", "text": "the tracking plant is the controller's model"},
]

JOINTS = [f"panda_joint{i + 1}" for i in range(7)]


def _trajs(model, T=1.0, rate=500.0):
    """Plan (1 s), retimed (0.7 s) and tracked trajectories of a smooth rest-to-rest move,
    with inverse-dynamics torques; the tracked one carries q_ref, τ_cmd and τ_applied."""
    nq = model.nq
    q0, q1 = np.zeros(nq), np.linspace(0.6, -0.6, nq)

    def make(T, K):
        t, q, dq, ddq = rest_to_rest(q0, q1, T, K)
        return t, q, dq, ddq, np.array(model.inverse_dynamics.map(K)(q, dq, ddq))
    plan = Trajectory(*make(T, 61))
    retimed = Trajectory(*make(0.7 * T, 71))
    t, q, dq, ddq, tau = make(0.7 * T, int(0.7 * T * rate) + 1)
    err = 1e-3 * np.sin(9 * t)[None, :] * np.arange(1, nq + 1)[:, None]
    tracked = Trajectory(t, q + err, dq, ddq, tau,
                         extra={"q_ref": q, "dq_ref": dq, "tau_cmd": 1.02 * tau,
                                "tau_applied": tau})
    return {"plan": plan, "retimed": retimed, "tracked": tracked}


@pytest.fixture(scope="module")
def seven():
    prob = problem_from_dict(SEVEN, name="seven \x1b[31mred\x1b[0m \x9b2J")
    model = prob.build_model()
    model.joint_names = list(JOINTS)          # long names, as a Panda's
    return prob, model, _trajs(model)


def _metrics(prob, model, trajs, assumptions=ASSUMPTIONS):
    out = {"status": "failed", "margins": margins_of(trajs, model, prob.bounds),
           "checks": CHECKS}
    if assumptions is not None:
        out["assumptions"] = assumptions
    return out


def _page(prob, model, trajs, **kw):
    args = dict(problem=prob, model=model, trajs=trajs, plan_info={"method": "hermite_simpson"},
                checks=CHECKS, phase=None, metrics=_metrics(prob, model, trajs), figures=[],
                skipped={}, animation_gif=None)
    args.update(kw)
    return render_html(**args)


# -- 1. every table's class is a class name ----------------------------------------------
def test_no_rendered_class_attribute_is_a_function(seven):
    prob, model, trajs = seven
    metrics = dict(_metrics(prob, model, trajs), run_id="r1", problem="seven", stages=["plan"],
                   retime={"method": "toppra", "stats": {"margin": 0.85}},
                   track={"controller": "computed_torque", "stats": {"rate_hz": 500.0}})
    text = _page(prob, model, trajs, metrics=metrics,
                 plan_info={"method": "hermite_simpson", "iterations": 12, "solve_s": 0.4})
    classes = re.findall(r'class="([^"]*)"', text)
    assert classes and not [c for c in classes if "<function" in c or "&lt;function" in c]
    # the five quantity tables (problem, plan, retime, run, tracking) are styled ones
    assert text.count('<table class="grid narrow qty">') >= 5


# -- 2. figures for a 7-joint arm ----------------------------------------------------------
def _draw(fig):
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return canvas.get_renderer()


@pytest.mark.parametrize("name", ["joints", "torques", "tracking", "phase", "ee_path"])
def test_every_legend_lies_inside_its_figure_for_seven_joints(seven, name):
    prob, model, trajs = seven
    fig = PLOT_FUNCTIONS[name](trajs, model, problem=prob, checks=CHECKS,
                               limits=prob.bounds)
    r = _draw(fig)
    box = fig.bbox
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend()]
    assert legends, name
    for leg in legends:
        e = leg.get_window_extent(r)
        assert e.x0 >= box.x0 - 1 and e.x1 <= box.x1 + 1, (name, e, box)
        assert e.y0 >= box.y0 - 1 and e.y1 <= box.y1 + 1, (name, e, box)


def test_torques_of_seven_actuators_span_the_plot_grid_with_readable_panels(seven):
    prob, model, trajs = seven
    fig = plots.torques(trajs, model, problem=prob)
    w, h = fig.get_size_inches()
    assert w > WIDE_INCHES                     # drawn across both columns of the page
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert len(panels) == 7
    # each panel at least 2.5 in wide and 1.4 in tall on the page (not squeezed thin)
    r = _draw(fig)
    for ax in panels:
        bb = ax.get_window_extent(r)
        assert bb.width / fig.dpi > 2.5 and bb.height / fig.dpi > 1.4
    assert {ax.get_xlabel() for ax in panels} >= {"t [s]"}


def test_tool_path_obstacle_labels_do_not_overlap(seven):
    """Two obstacles 2 cm apart ("post A", "post B"): one label is kept, not both drawn
    over each other."""
    prob, model, trajs = seven
    fig = plots.ee_path(trajs, model, problem=prob)
    r = _draw(fig)
    labels = [t.get_text() for ax in fig.axes for t in ax.texts if t.get_visible()]
    assert "post A" in labels and "post B" not in labels
    for ax in fig.axes:
        shown = [t.get_window_extent(r) for t in ax.texts if t.get_visible() and t.get_text()]
        for i, a in enumerate(shown):
            assert not any(a.overlaps(b) for b in shown[i + 1:]), "obstacle labels overlap"


# -- 3 (with test_report.py): the retime margin and the check markers -------------------------
def test_check_markers_and_dq_margin_on_a_seven_joint_plot(seven):
    prob, model, trajs = seven
    fig = plots.joints(trajs, model, problem=prob, checks=CHECKS)
    labels = {ln.get_label() for ax in fig.axes for ln in ax.get_lines()}
    assert "retime margin 0.85 × q̇ max" in labels
    names = " ".join(t.get_text() for t in fig.axes[0].texts)
    assert "max_tau_ratio" in names and "retime_dense_check" in names
    assert "max_dq_ratio" not in names        # not checked: no time to mark


# -- 4. worst margins at the top ----------------------------------------------------------
def test_worst_margin_cards_on_a_headroom_scale(seven):
    prob, model, trajs = seven
    m = {"tracked": {"joints": [{"joint": "j1", "unit": "rad", "q_lower": -1.0, "q_upper": 1.0,
                                 "to_lower_pct": 2.5, "to_upper_pct": 90.0}],
                     "max_tau_ratio": {"value": 1.02, "joint": "j2", "t": 0.3},
                     "max_dq_ratio": {"value": 0.93, "joint": "j3", "t": 0.4},
                     "min_position_margin": {"value": 0.05, "joint": "j1", "side": "lower",
                                             "t": 0.5}}}
    checks = {"max_ee_force": {"value": 30.0, "limit": 60.0, "passed": True, "where": "tool",
                               "when": 0.6},
              "min_clearance": {"value": 0.015, "limit": 0.01, "passed": True,
                                "where": "hand – box", "when": 0.7}}
    cards = {c["key"]: c for c in worst_margins(m, checks)}
    assert [cards[k]["level"] for k in ("tau_ratio", "dq_ratio", "position", "force",
                                        "clearance")] == ["red", "amber", "amber", "green",
                                                          "amber"]
    assert cards["tau_ratio"]["joint"] == "j2" and cards["tau_ratio"]["t"] == 0.3
    assert cards["clearance"]["value"] == "15.0 mm"
    assert worst_margins({}, {})[0]["level"] == "grey"


def test_summary_shows_worst_margins_with_the_robot_at_each_instant(seven):
    prob, model, trajs = seven
    text = _page(prob, model, trajs)
    summary = text[text.index('id="summary"'):text.index('id="assumptions"')]
    assert "Worst margins" in summary
    for key in ("tau_ratio", "dq_ratio", "position", "force", "clearance"):
        assert f'data-key="{key}"' in summary
    assert summary.count('class="pose"') >= 3       # torque, speed, position instants
    assert 'class="card worst' in summary


# -- 5. what the verdict assumes; not checked ------------------------------------------------
def test_assumptions_box_at_the_top(seven):
    prob, model, trajs = seven
    text = _page(prob, model, trajs)
    assert text.index('id="assumptions"') < text.index('id="checks"')
    box = text[text.index('id="assumptions"'):text.index('id="checks"')]
    assert "What this verdict assumes" in box
    assert "fallback capsules stand in for panda_link3" in box and 'data-kind="geometry"' in box
    empty = _page(prob, model, trajs, metrics=_metrics(prob, model, trajs, assumptions=[]))
    box = empty[empty.index('id="assumptions"'):empty.index('id="checks"')]
    assert "nothing beyond the model as given" in box


def test_a_check_not_checked_is_grey_never_pass(seven):
    prob, model, trajs = seven
    text = _page(prob, model, trajs)
    row = re.search(r'<tr class="(\w+)"><td><b>max_dq_ratio</b>.*?</tr>', text).group(0)
    assert row.startswith('<tr class="nc">') and "NOT CHECKED" in row
    assert "pass" not in row.replace("passed", "")
    row = re.search(r'<tr class="(\w+)"><td><b>retime_dense_check</b>', text)
    assert row.group(1) == "fail"                 # an ordinary (failed) check
    assert "1 not checked" in text


# -- 6. clearance per pair ---------------------------------------------------------------
def test_clearance_per_pair_moving_fixed_and_excluded_apart(seven):
    prob, model, trajs = seven
    text = _page(prob, model, trajs)
    sec = text[text.index('id="clearance-pairs"'):text.index('id="margins"')]
    moving = sec[sec.index('class="grid narrow pairs moving"'):]
    moving = moving[:moving.index("</table>")]
    assert "panda_hand – divider" in moving and "panda_link5 – panda_link2" in moving
    assert "10.4" in moving and "1.1" in moving and "tracked" in moving
    assert "panda_link0" not in moving and "shoulder_link" not in moving
    fixed = sec[sec.index('class="grid narrow pairs fixed"'):]
    assert "panda_link0 – table" in fixed[:fixed.index("</table>")]
    assert "fixed: cannot move relative to each other" in sec
    assert "shoulder_link – upper_arm_link" in sec and "capsules overlap at the start" in sec


class _Fallback:
    fallback_links = ["panda_link3", "panda_link4"]


def test_clearance_caption_never_says_true_geometry_on_a_fallback():
    assert "true" not in CAPTIONS["clearance"]
    assert "fallback capsules for 2 links" in clearance_caption({}, _Fallback())
    assert "true (coal)" not in clearance_caption({}, _Fallback())
    cap = clearance_caption({"assumptions": ASSUMPTIONS}, object())
    assert "true (coal)" not in cap and "not the true geometry" in cap
    assert "exact (coal)" in clearance_caption({"assumptions": []}, object())


# -- 7. control characters -----------------------------------------------------------------
CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f]")


def test_control_characters_never_reach_a_title_or_the_page(seven, tmp_path):
    prob, model, trajs = seven
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for name in ("joints", "torques", "tracking"):
            fig = PLOT_FUNCTIONS[name](trajs, model, problem=prob, checks=CHECKS)
            assert not CONTROL.search(fig._suptitle.get_text()), name
            assert "\\x1b" in fig._suptitle.get_text()        # written out, visibly
            _draw(fig)
    assert not [w for w in caught if CONTROL.search(str(w.message))]
    text = _page(prob, model, trajs)
    assert not CONTROL.search(text.replace("\n", "").replace("\t", ""))
    assert "seven \\x1b[31mred" in text


# -- 8. the rendered page, read back from headless Chromium ---------------------------------
CHROMIUM = shutil.which("chromium")

#: appended to a copy of the page: the computed styles and boxes of what a reviewer reads,
#: written into the DOM that --dump-dom prints
PROBE = """<script>
window.addEventListener("load", function () {
  function px(v) { return parseFloat(v) || 0; }
  var out = {sections: {}, tables: [], nc: null, cards: [], assumptions: 0, imgs: []};
  ["summary", "assumptions", "checks", "margins", "plots"].forEach(function (id) {
    var el = document.getElementById(id);
    out.sections[id] = el ? el.getBoundingClientRect().height : -1;
  });
  document.querySelectorAll("main table:not(.u-legend)").forEach(function (t) {  // not uPlot's legends
    var cell = t.querySelector("tbody td") || t.querySelector("td");
    if (!cell) return;
    var cs = getComputedStyle(cell);
    out.tables.push({cls: t.className, pad: px(cs.paddingLeft), border: px(cs.borderTopWidth),
                     kv: t.classList.contains("kv") || t.classList.contains("matrix")});
  });
  var nc = document.querySelector("tr.nc td.verdict");
  if (nc) out.nc = {text: nc.textContent, bg: getComputedStyle(nc).backgroundColor};
  document.querySelectorAll(".card.worst").forEach(function (c) {
    out.cards.push({cls: c.className, bg: getComputedStyle(c).backgroundColor});
  });
  out.assumptions = document.querySelectorAll("#assumptions li").length;
  document.querySelectorAll("figure img").forEach(function (i) {
    var f = i.closest("figure").getBoundingClientRect(), b = i.getBoundingClientRect();
    // ink in the image's outermost columns: something (a legend) cut at the figure's edge
    var w = i.naturalWidth, h = i.naturalHeight, ink = -1;
    if (w > 4 && h > 4) {
      var c = document.createElement("canvas");
      c.width = w; c.height = h;
      var g = c.getContext("2d");
      g.drawImage(i, 0, 0);
      ink = 0;
      [0, 1, w - 2, w - 1].forEach(function (x) {
        var d = g.getImageData(x, 0, 1, h).data;
        for (var k = 0; k < d.length; k += 4) if (d[k] + d[k + 1] + d[k + 2] < 450) ink++;
      });
    }
    out.imgs.push({alt: i.alt, w: w, ink: ink,
                   inside: b.left >= f.left - 1 && b.right <= f.right + 1});
  });
  var pre = document.createElement("pre");
  pre.id = "probe";
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>"""


def _rendered(html_path, tmp_path) -> dict:
    probe = tmp_path / "probed.html"
    probe.write_text(html_path.read_text(encoding="utf-8").replace("</body>", PROBE + "</body>"),
                     encoding="utf-8")
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
           "--disable-background-networking", "--disable-component-update", "--no-first-run",
           "--disable-sync", f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1300,2000",
           "--virtual-time-budget=10000", "--dump-dom", probe.resolve().as_uri()]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    m = re.search(r'<pre id="probe">(.*?)</pre>', res.stdout, re.S)
    assert m, f"chromium printed no probe (rc {res.returncode}): {res.stderr[-500:]}"
    import html as _html
    return json.loads(_html.unescape(m.group(1)))


@pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium (Debian package 'chromium', "
                                              "/usr/bin/chromium) is not installed")
def test_rendered_page_is_styled_and_has_every_section(seven, tmp_path):
    prob, model, trajs = seven
    metrics = dict(_metrics(prob, model, trajs), run_id="r1", problem="seven",
                   stages=["plan"], track={"controller": "computed_torque",
                                           "stats": {"rate_hz": 500.0}})
    paths = make_report(tmp_path / "run", problem=prob, model=model, trajs=trajs,
                        plan_info={"method": "hermite_simpson", "iterations": 9},
                        checks=CHECKS, metrics=metrics, plots=["torques", "tracking"],
                        strict=True)
    dom = _rendered(paths["report.html"], tmp_path)
    for sec, height in dom["sections"].items():
        assert height > 30, f"section {sec} missing or empty in the rendered page"
    grids = [t for t in dom["tables"] if not t["kv"]]
    assert len(grids) >= 8
    unstyled = [t["cls"] for t in grids if t["pad"] < 2 or t["border"] < 0.5]
    assert not unstyled, f"tables rendered without their style: {unstyled}"
    assert dom["nc"] and dom["nc"]["text"] == "NOT CHECKED"
    assert dom["nc"]["bg"] not in ("rgba(0, 0, 0, 0)", "rgb(230, 244, 234)")   # grey, not green
    assert len(dom["cards"]) == 5
    assert len({c["bg"] for c in dom["cards"]}) >= 2      # coloured by their levels
    assert dom["assumptions"] == len(ASSUMPTIONS)
    assert dom["imgs"] and all(i["w"] > 0 and i["inside"] for i in dom["imgs"])
    clipped = [i["alt"] for i in dom["imgs"] if i["ink"] != 0]
    assert not clipped, f"figures drawn up to their edges (a clipped legend?): {clipped}"


def test_the_clearance_plot_gets_a_marker_at_each_check_time(seven, tmp_path, monkeypatch):
    """The clearance plot (drawn by the collision side, x in seconds) is marked by
    make_report: a vertical line at each check's time, before the figure is written."""
    from matplotlib.figure import Figure
    prob, model, trajs = seven
    seen = {}

    class Recorded(Figure):
        def clear(self, *a, **k):
            seen["xs"] = {round(float(ln.get_xdata()[0]), 6) for ax in self.axes
                          for ln in ax.get_lines() if len(ln.get_xdata()) == 2
                          and ln.get_xdata()[0] == ln.get_xdata()[1]}
            return super().clear(*a, **k)

    def clearance(trajs, model, **_):
        fig = Recorded(figsize=(7.5, 3.8), layout="constrained")
        ax = fig.subplots()
        ax.plot([0.0, 0.7], [0.1, 0.05], label="hand – box")
        ax.set_xlabel("t [s]")
        return fig
    monkeypatch.setitem(PLOT_FUNCTIONS, "clearance", clearance)
    make_report(tmp_path, problem=prob, model=model, trajs=trajs, checks=CHECKS,
                metrics=_metrics(prob, model, trajs), plots=["clearance"], strict=True)
    assert {0.61, 0.25, 0.02, 1.1} <= seen["xs"]


def test_many_pairs_and_a_long_detail_are_folded(seven):
    """60 moving pairs (a Panda in a shelf): the 10 closest in the table, the rest in a
    <details> block; a 900-character check detail cut at a word, the rest folded."""
    prob, model, trajs = seven
    pairs = [{"a": f"link{k}", "b": "wall", "kind": "obstacle", "status": "moving",
              "min": 0.02 + 0.001 * k, "t": 0.1, "trajectory": "tracked", "margin": 0.01,
              "why": ""} for k in range(60)]
    checks = dict(CHECKS, min_clearance=dict(CHECKS["min_clearance"], pairs=pairs,
                                             detail="plan, tool – wall: 0.07 m at t = 2 s; " * 25))
    text = _page(prob, model, trajs, checks=checks)
    table = text[text.index('class="grid narrow pairs moving"'):]
    table = table[:table.index("</table>")]
    assert table.count("<tr class=") == 10 and "link0 – wall" in table and "link10 –" not in table
    assert "50 more moving pairs, farther apart" in text and "link59 – wall" in text
    row = re.search(r"<td><b>min_clearance</b>.*?</tr>", text, re.S).group(0)
    assert '<details class="more">' in row and row.count("wall: 0.07 m") == 25


def test_worst_margin_cards_at_one_instant_draw_the_robot_once(monkeypatch):
    from workbench.report import summary
    calls = []
    monkeypatch.setattr(summary, "pose_png",
                        lambda model, traj, t, **kw: calls.append(t) or b"\x89PNG")
    card = dict(key="tau_ratio", title="worst torque", value="50 %", level="green",
                joint="j1", t=0.25, trajectory="plan", note="")
    page = summary.cards_html([card, dict(card, key="dq_ratio"), dict(card, t=0.5)],
                              model=object(), trajs={"plan": object()})
    assert calls == [0.25, 0.5]
    assert page.count('<img class="pose"') == 3
