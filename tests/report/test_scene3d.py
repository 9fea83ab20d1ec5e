"""The report's interactive 3-D scene (workbench/report/scene3d.py, static/scene3d.js): the
data computed in Python (piece poses by forward kinematics, the chain of a planar model,
every obstacle kind, the closest pairs' witness points, the warning frames, the worst
instants), the vendored assets shipped in the package, and the page run in headless
Chromium (WebGL through SwiftShader): the canvas drawn, the slider moving the robot, the
closest-pair segment with the verdict's distance, no network request."""
from __future__ import annotations

import base64
import html as _html
import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from workbench.collision.shapes import Shape
from workbench.collision.verify import exact_scene
from workbench.problem import load_problem, problem_from_dict
from workbench.report import make_report
from workbench.report import scene3d
from workbench.report.scene import points_at
from workbench.trajectory import Trajectory

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = shutil.which("chromium")

PLANAR = {
    "model": {"builtin": "n_link_planar", "params": {"n": 3, "masses": [1.0] * 3,
                                                      "lengths": [0.4] * 3}},
    "limits": {"q": {"lower": -3.0, "upper": 3.0}, "tau": {"max": 60.0}},
    "task": {"start": {"q": [0.0] * 3}, "goal": {"q": [0.8, -0.4, 0.3]}, "duration": 1.0,
             "obstacles": [{"circle": {"center": [0.9, 0.6], "radius": 0.1}, "name": "post"},
                           {"box": {"center": [-0.6, 0.6], "size": [0.2, 0.3], "angle": 0.3},
                            "name": "crate"},
                           {"capsule": {"a": [-0.8, -0.5], "b": [-0.5, -0.7], "radius": 0.05},
                            "name": "rail"},
                           {"half_space": {"point": [0.0, -1.0], "normal": [0.0, 1.0]},
                            "name": "floor"}]},
}


def _move(model, q0, q1, T, K):
    t = np.linspace(0, T, K)
    s = 0.5 - 0.5 * np.cos(np.pi * t / T)
    q = np.asarray(q0, float)[:, None] + (np.asarray(q1, float) - q0)[:, None] * s
    dq = np.gradient(q, t, axis=1)
    ddq = np.gradient(dq, t, axis=1)
    tau = np.array(model.inverse_dynamics.map(K)(q, dq, ddq))
    return Trajectory(t, q, dq, ddq, tau)


def _f32(b64, shape):
    return np.frombuffer(base64.b64decode(b64), np.float32).reshape(shape)


@pytest.fixture(scope="module")
def planar():
    prob = problem_from_dict(PLANAR, name="three links")
    model = prob.build_model()
    trajs = {"plan": _move(model, [0, 0, 0], [0.8, -0.4, 0.3], 1.0, 31),
             "retimed": _move(model, [0, 0, 0], [0.8, -0.4, 0.3], 0.8, 1001)}
    return prob, model, trajs


@pytest.fixture(scope="module")
def panda():
    """The Panda in its shelf (shipped collision meshes), a straight joint-space move from
    its start to its goal (no plan), and the clearance verdict of that move."""
    from workbench.collision.verify import clearance_verdict
    prob = load_problem(ROOT / "problems/collision/panda_shelf.yaml")
    model = prob.build_model()
    q0, q1 = prob.task.start.q, prob.task.goal.q
    trajs = {"plan": _move(model, q0, q1, 2.0, 41), "retimed": _move(model, q0, q1, 1.5, 301)}
    v = clearance_verdict(trajs, prob, model)
    checks = {"min_clearance": {"value": v["value"], "limit": 0.01, "passed": v["value"] >= 0.01,
                                "where": v["where"], "when": v["t"], "detail": "",
                                "pairs": v["pairs"]}}
    return prob, model, trajs, checks


# -- 1. the data ------------------------------------------------------------------------------
def test_planar_model_is_drawn_as_its_joint_chain_in_its_plane(planar):
    prob, model, trajs = planar
    data = scene3d.scene_data(prob, model, trajs)
    assert data["planar"] and data["geometry"] == "none"
    r = data["motions"]["retimed"]
    F = len(r["t"])
    assert 100 < F <= scene3d.MAX_FRAMES                       # 1001 samples subsampled
    ch = _f32(r["chain"], (F, r["chain_n"], 3))
    pts = points_at(model, np.asarray(trajs["retimed"].q)[:, [0, -1]])
    np.testing.assert_allclose(ch[0, :, :2].T, pts[0], atol=1e-5)
    np.testing.assert_allclose(ch[-1, :, :2].T, pts[1], atol=1e-5)
    assert np.all(ch[..., 2] == 0)                              # in the plane z = 0
    tool = _f32(r["tool"], (F, 3))
    np.testing.assert_allclose(tool[-1], ch[-1, -1], atol=1e-5)
    assert [o["kind"] for o in data["obstacles"]] == ["sphere", "box", "capsule", "halfspace"]


def test_every_obstacle_kind_is_described():
    shapes = [Shape.sphere([1, 0, 0], 0.1, "s"), Shape.box([0, 1, 0], [0.2, 0.3, 0.4], name="b"),
              Shape.capsule([0, 0, 0], [0, 0, 1], 0.05, "c"),
              Shape.cylinder([0, 0, 1], [1, 0, 0], 0.1, 0.5, "y"),
              Shape.halfspace([0, 0, 0], [0, 0, 1], "floor")]
    got = [scene3d.shape_dict(s) for s in shapes]
    assert [g["kind"] for g in got] == ["sphere", "box", "capsule", "cylinder", "halfspace"]
    assert got[1]["half"] == [0.1, 0.15, 0.2] and len(got[1]["q"]) == 4
    # the cylinder's axis x: its quaternion turns z onto x
    R = _rot(*got[3]["q"])
    np.testing.assert_allclose(abs(R[:, 2]), [1, 0, 0], atol=1e-6)
    assert got[4]["n"] == [0, 0, 1] and got[4]["offset"] == 0
    # a planar box's depth is cut for the drawing
    assert scene3d.shape_dict(Shape.box([0, 0], [0.2, 0.2]), planar=True)["half"][2] <= 0.05


def test_decimate_merges_duplicates_and_caps_the_triangles():
    g = np.linspace(0, 1, 41)
    X, Y = np.meshgrid(g, g)
    V = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    F = []
    for i in range(40):
        for j in range(40):
            a = i * 41 + j
            F += [[a, a + 1, a + 42], [a, a + 42, a + 41]]
    F = np.array(F)
    V2 = np.vstack([V, V])                                  # every vertex twice
    F2 = np.vstack([F, F + len(V)])                         # every triangle twice
    v, f = scene3d.decimate(V2, F2)
    assert len(v) == len(V) and len(f) == len(F)
    v, f = scene3d.decimate(V2, F2, max_triangles=500)
    assert 0 < len(f) <= 500 and f.max() < len(v)


def _rot(x, y, z, w):
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _placed(Pk, g):
    """(R, p) of geom g in the base frame: its body's pose in ``Pk`` (bodies, 7) composed
    with its local pose."""
    body = Pk[g["body"]]
    Rb, pb = _rot(*body[3:]), body[:3].astype(float)
    loc = np.asarray(g["local"], float)
    return Rb @ _rot(*loc[3:]), pb + Rb @ loc[:3]


def test_panda_pieces_are_placed_where_the_clearance_check_measures_them(panda):
    """Each piece's pose on the page (position, quaternion per frame) is the placement the
    exact check (pinocchio + coal) gives that piece at the same q; the mesh drawn is the
    one measured (vertices, at most 0.1 mm apart)."""
    from workbench.collision.geometry import pin_configuration
    from workbench.collision.verify import exact_scene
    prob, model, trajs, checks = panda
    col = prob.collision()
    sc = exact_scene(col, model)
    data = scene3d.scene_data(prob, model, trajs, checks)
    assert data["geometry"] == "collision meshes"
    exact = [g for g in data["geoms"] if not g.get("plan")]
    assert len(exact) == len(sc.pieces) == 17                # 9 meshes, 8 finger boxes
    plan = [g for g in data["geoms"] if g.get("plan")]
    assert len(plan) == sum(len(lk.plan) for lk in col.links.links)
    m = data["motions"]["retimed"]
    F = len(m["t"])
    P = _f32(m["pose"], (F, data["bodies"], 7))
    t_all = np.asarray(trajs["retimed"].t)
    for k in (0, F // 2, F - 1):
        q = np.asarray(trajs["retimed"].q)[:, int(np.argmin(abs(t_all - m["t"][k])))]
        sc._placements_pin(pin_configuration(sc.pm, q))
        A, B = col.links.ends(q)
        for gi, g in enumerate(exact):
            M = sc._bMo * sc.gdata.oMg[gi]
            R, p = _placed(P[k], g)
            np.testing.assert_allclose(p, M.translation, atol=1e-5)
            np.testing.assert_allclose(R, M.rotation, atol=1e-5)
        for c, g in enumerate(plan):                 # the planner's capsules, its A, B
            R, p = _placed(P[k], g)
            np.testing.assert_allclose(p - 0.5 * g["len"] * R[:, 2], A[:, c], atol=1e-5)
            np.testing.assert_allclose(p + 0.5 * g["len"] * R[:, 2], B[:, c], atol=1e-5)
            if g["kind"] == "mesh":
                V = np.asarray(data["meshes"][g["mesh"]]["v"]).reshape(-1, 3)
                ref = np.asarray(sc.pieces[gi][1].mesh.vertices()).reshape(-1, 3)
                assert len(V) <= len(ref)
                gap = np.min(np.linalg.norm(ref[:, None, :] - V[None, :, :], axis=2), axis=1)
                assert gap.max() < 2e-4
    kinds = {o["kind"] for o in data["obstacles"]}
    assert kinds == {"box", "halfspace"}


def test_closest_pairs_carry_their_witness_points_and_warning_frames(panda):
    prob, model, trajs, checks = panda
    data = scene3d.scene_data(prob, model, trajs, checks)
    moving = [r for r in checks["min_clearance"]["pairs"] if r["status"] == "moving"]
    assert data["pairs"] and data["pairs"][0]["d"] == min(r["min"] for r in moving)
    for p in data["pairs"]:
        if "p1" in p:
            gap = float(np.linalg.norm(np.subtract(p["p2"], p["p1"])))
            assert gap == pytest.approx(abs(p["d"]), abs=2e-3), p
    assert any("p1" in p for p in data["pairs"])
    # the move crosses the divider: the pair under its margin lights its link at some frames
    worst = data["pairs"][0]
    assert worst["d"] < worst["margin"]
    names = [lk["name"] for lk in data["links"]]
    m = data["motions"][worst["trajectory"]]
    warn = np.frombuffer(base64.b64decode(m["warn"]), np.uint8).reshape(len(m["t"]), -1)
    hot = warn[:, names.index(worst["a"])]
    assert hot.any() and not hot.all()
    k = int(np.argmin(abs(np.asarray(m["t"]) - worst["t"])))
    assert hot[k]


def test_the_worst_instants_are_buttons_of_the_scene(planar):
    from workbench.checks import margins as margins_of
    from workbench.report.summary import worst_margins
    prob, model, trajs = planar
    cards = worst_margins({"retimed": margins_of(trajs, model, prob.bounds)["retimed"]}, {})
    data = scene3d.scene_data(prob, model, trajs, margins_cards=cards)
    labels = [e["label"] for e in data["events"]]
    assert any(lab.startswith("worst torque") for lab in labels)
    assert any(lab.startswith("worst position margin") for lab in labels)
    assert all(e["trajectory"] in data["motions"] for e in data["events"])


# -- 2. the assets and the page -------------------------------------------------------------------
def test_the_vendored_assets_ship_in_the_package_with_their_licences():
    for name in ("three.wb.min.js", "scene3d.js", "three.LICENSE", "uPlot.iife.min.js",
                 "uPlot.min.css", "uPlot.LICENSE", "plots.js"):
        text = scene3d.static_text(name)
        assert len(text) > 500, name
    assert "MIT" in scene3d.static_text("three.LICENSE")
    pyproject = (ROOT / "pyproject.toml").read_text()
    assert re.search(r'"workbench\.report"\s*=\s*\[[^\]]*"static/\*"', pyproject)


def test_the_page_embeds_the_scene_and_links_nothing_outside(planar, tmp_path):
    prob, model, trajs = planar
    paths = make_report(tmp_path, problem=prob, model=model, trajs=trajs, plots=[], strict=True)
    text = paths["report.html"].read_text()
    assert '<section id="scene3d">' in text and 'href="#scene3d"' in text
    assert scene3d.static_text("three.wb.min.js")[:200] in text
    urls = re.findall(r'(?:src|href)\s*=\s*["\']?\s*([^"\'\s>]+)', text)
    assert urls and not [u for u in urls if re.match(r"(?i)(https?:)?//", u)]


def test_a_missing_asset_is_said_on_the_page_not_a_lost_report(planar, tmp_path, monkeypatch):
    prob, model, trajs = planar

    def missing(name):
        raise FileNotFoundError(f"workbench/report/static/{name}")
    monkeypatch.setattr(scene3d, "static_text", missing)
    paths = make_report(tmp_path, problem=prob, model=model, trajs=trajs, plots=[])
    text = paths["report.html"].read_text()
    assert "3-D scene" in text and "not drawn: FileNotFoundError" in text


# -- 3. the page in headless Chromium ---------------------------------------------------------------
PROBE = """<script>
window.addEventListener("load", function () {
  var out = {ok: false}, tc = null;
  try {
    var W = window.WB3D;
    out.ok = W.ok; out.error = W.error; out.gl = W.gl; out.motion = W.motion; out.objects = W.objects;
    W.setFrame(0);
    var c = document.getElementById("s3d-canvas");
    function ink() {
      var k = document.createElement("canvas"); k.width = c.width; k.height = c.height;
      var g = k.getContext("2d"); g.drawImage(c, 0, 0);
      var d = g.getImageData(0, 0, c.width, c.height).data, n = 0;
      for (var i = 0; i < d.length; i += 4)
        if (Math.abs(d[i] - 244) + Math.abs(d[i + 1] - 246) + Math.abs(d[i + 2] - 249) > 30) n++;
      return n;
    }
    out.ink = ink();
    out.pose0 = W.pose ? [0, 1, 2, 3, 4, 5, 6, 7].map(function (g) {
      try { return W.pose(g); } catch (e) { return null; } }) : null;
    var s = document.getElementById("s3d-slider");
    out.frames = +s.max + 1;
    s.value = s.max; s.dispatchEvent(new Event("input"));
    out.frame = W.frame;
    out.pose1 = [0, 1, 2, 3, 4, 5, 6, 7].map(function (g) {
      try { return W.pose(g); } catch (e) { return null; } });
    out.pairs = Array.prototype.map.call(document.querySelectorAll("li.s3d-pair"),
      function (li) { return +li.dataset.d; });
    out.dist = Array.prototype.map.call(document.querySelectorAll(".s3d-dist"),
      function (x) { return x.textContent; });
    var li = document.querySelector("li.s3d-pair");
    if (li) { li.click(); out.pairJump = {motion: W.motion, t: W.time()}; }
    var b = document.querySelector("button.s3d-jump");
    if (b) { b.click(); out.jump = {t: +b.dataset.t, frame: W.frame, motion: W.motion}; }
    W.setFrame(0);
    document.getElementById("s3d-play").click();            // play from frame 0
    out.playing = document.getElementById("s3d-play").textContent;
    out.resources = performance.getEntriesByType("resource").map(function (r) { return r.name; });
    var P = window.WBPLOTS;
    if (P) {
      out.plots = {ok: P.ok, error: P.error, charts: P.charts.map(function (c) {
        return {title: c.title, series: c.series}; })};
      tc = P.charts.filter(function (c) { return c.title.indexOf("τ") >= 0; })[0];
      if (tc) {
        tc.u.setCursor({left: Math.round(tc.u.bbox.width / 4), top: 20});
        out.plots.hover = tc.el.querySelector(".u-legend").textContent;
        out.plots.zoom = [[tc.u.scales.x.min, tc.u.scales.x.max]];
        tc.u.setScale("x", {min: 0.1, max: 0.3});       // applied on uPlot's next commit
      }
    }
  } catch (e) { out.probeError = String(e); }
  setTimeout(function () {
    if (tc) out.plots.zoom.push([tc.u.scales.x.min, tc.u.scales.x.max]);
    out.played = window.WB3D.frame;                          // frames advanced while playing
    var pre = document.createElement("pre"); pre.id = "probe";
    pre.textContent = JSON.stringify(out); document.body.appendChild(pre);
  }, 300);
});
</script>"""


def _rendered(html_path, tmp_path, script=PROBE) -> dict:
    probe = tmp_path / "probed.html"
    probe.write_text(html_path.read_text(encoding="utf-8").replace("</body>", script + "</body>"),
                     encoding="utf-8")
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--use-gl=swiftshader",
           "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist",
           "--disable-background-networking", "--disable-component-update", "--no-first-run",
           "--disable-sync", "--host-resolver-rules=MAP * ~NOTFOUND",
           f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1200,1600",
           "--virtual-time-budget=1000", "--dump-dom", probe.resolve().as_uri()]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    m = re.search(r'<pre id="probe">(.*?)</pre>', res.stdout, re.S)
    assert m, f"chromium printed no probe (rc {res.returncode}): {res.stderr[-500:]}"
    return json.loads(_html.unescape(m.group(1)))


@pytest.mark.slow            # Chromium with SwiftShader: 10-25 s on a loaded 2-core machine
@pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium (Debian package 'chromium', "
                                              "/usr/bin/chromium) is not installed")
def test_the_panda_scene_draws_moves_and_shows_its_closest_pair(panda, tmp_path):
    prob, model, trajs, checks = panda
    paths = make_report(tmp_path / "run", problem=prob, model=model, trajs=trajs,
                        checks=checks, plots=[], strict=True)
    dom = _rendered(paths["report.html"], tmp_path)
    assert dom["ok"] and dom["gl"], dom.get("error") or dom.get("probeError")
    assert dom["ink"] > 5000                         # the robot and the shelf drawn
    assert dom["frames"] > 100 and dom["frame"] == dom["frames"] - 1
    moved = [g for g in range(8) if dom["pose0"][g] and dom["pose1"][g]
             and np.linalg.norm(np.subtract(dom["pose1"][g], dom["pose0"][g])) > 0.05]
    assert len(moved) >= 4                           # the slider moved the arm
    moving = sorted(r["min"] for r in checks["min_clearance"]["pairs"] if r["status"] == "moving")
    assert dom["pairs"][0] == pytest.approx(moving[0])
    assert dom["dist"][0] == f"{1e3 * moving[0]:.1f} mm"
    assert dom["jump"] and dom["jump"]["motion"] in ("plan", "retimed")
    worst = min((r for r in checks["min_clearance"]["pairs"] if r["status"] == "moving"),
                key=lambda r: r["min"])
    assert dom["pairJump"]["motion"] == worst["trajectory"]        # its row: its instant
    assert dom["pairJump"]["t"] == pytest.approx(worst["t"], abs=0.02)
    assert not [r for r in dom["resources"] if not r.startswith("data:")]


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium is not installed")
def test_the_planar_scene_moves_its_chain(planar, tmp_path):
    prob, model, trajs = planar
    paths = make_report(tmp_path / "run", problem=prob, model=model, trajs=trajs, plots=[],
                        strict=True)
    dom = _rendered(paths["report.html"], tmp_path, PROBE.replace("W.pose(g)", "W.chainPoint(g)"))
    assert dom["ok"], dom.get("error")
    assert dom["ink"] > 500
    assert {"post", "crate", "rail", "floor"} <= set(dom["objects"])   # every obstacle drawn
    assert dom["playing"] == "pause" and dom["played"] > 0        # play moves the slider
    P = dom["plots"]
    assert P["ok"], P["error"]
    titles = [c["title"] for c in P["charts"]]
    assert titles == ["joint positions q (retimed)", "joint velocities q̇ (retimed)",
                      "actuator inputs τ (retimed)"]
    tau = P["charts"][2]["series"]
    assert sum("max" in s for s in tau) == 6        # ±τ max of each of 3 joints
    assert re.search(r"t \[s\]\s*0\.\d{4}", P["hover"]), P["hover"]      # the cursor's time
    assert re.search(r"-?\d+\.?\d* N·m", P["hover"]), P["hover"]           # a joint's value
    assert P["zoom"][1] == [0.1, 0.3] and P["zoom"][0] != P["zoom"][1]
    tip0, tip1 = dom["pose0"][3], dom["pose1"][3]
    pts = points_at(model, np.asarray(trajs["retimed"].q)[:, [0, -1]])
    np.testing.assert_allclose(tip0[:2], pts[0][:, 3], atol=1e-4)
    np.testing.assert_allclose(tip1[:2], pts[1][:, 3], atol=1e-4)


# -- 4. the interactive plots' data ------------------------------------------------------------------
def test_plot_data_subsamples_and_carries_limits_and_the_clearance_margin(planar):
    from workbench.report import interactive
    prob, model, trajs = planar
    clearance = {"series": {"link3 – post": (np.linspace(0, 0.8, 1500),
                                             np.linspace(0.3, 0.05, 1500))}, "margin": 0.02}
    d = interactive.plot_data(trajs, model, prob.bounds, clearance)
    r = d["trajectories"]["retimed"]
    assert len(r["t"]) == interactive.MAX_POINTS and len(r["q"]) == 3
    assert len(r["tau"][0]) == len(r["t"]) and r["t"][-1] == pytest.approx(0.8)
    assert d["limits"]["q"][0] == [-3.0, 3.0] and d["limits"]["tau"] == [60.0] * 3
    assert d["limits"]["dq"] == [None] * 3                   # no speed limits: none drawn
    c = d["clearance"]
    assert c["margin"] == 0.02 and len(c["pairs"]["link3 – post"]) == len(c["t"]) <= 600
    assert c["pairs"]["link3 – post"][-1] == pytest.approx(0.05)
    json.dumps(d, allow_nan=False)


def test_planar_capsules_with_a_measured_witness_and_warning_frames():
    """A planar model with link capsules (model.collision): the capsules placed from the
    model's capsules Function, in z = 0; a pair record without the verdict's Clearance (a
    rebuilt report) gets its witness measured once at the pair's time, and the link under
    the margin lights at the frames it is."""
    raw = {"model": {"builtin": "two_link_planar", "collision": {"radius": 0.05}},
           "limits": {"tau": {"max": 60.0}},
           "task": {"start": {"q": [0.0, 0.0]}, "goal": {"q": [1.6, 0.0]}, "duration": 1.0,
                    "obstacles": [{"name": "block",
                                   "box": {"center": [1.0, 0.9], "size": [0.3, 0.3]}}]}}
    prob = problem_from_dict(raw)
    model = prob.build_model()
    tr = _move(model, [0.0, 0.0], [1.6, 0.0], 1.0, 101)
    cm = prob.collision().links
    sc = exact_scene(prob.collision(), model)
    # link2 – block at every sample, by the verdict's own measure (coal's minimum, rel_tol 0)
    d = list(sc.clearance(tr.t, tr.q, rel_tol=0.0)
             .series(points=0, pairs=[("link2", "block")])[("link2", "block")][1])
    k = int(np.argmin(d))
    pair = {"a": "link2", "b": "block", "kind": "obstacle", "status": "moving", "min": d[k],
            "t": float(tr.t[k]), "trajectory": "plan", "margin": 0.05, "why": ""}
    checks = {"min_clearance": {"value": d[k], "pairs": [pair]}}
    data = scene3d.scene_data(prob, model, {"plan": tr}, checks)
    assert data["planar"] and data["geometry"] == "capsules"
    assert [g["kind"] for g in data["geoms"]] == ["capsule"] * len(cm.radii)
    F, G = len(data["motions"]["plan"]["t"]), data["bodies"]
    assert G == len(data["geoms"])
    P = _f32(data["motions"]["plan"]["pose"], (F, G, 7))
    A, B = cm.ends(tr.q[:, -1])
    np.testing.assert_allclose(P[-1, :, :2].T, (0.5 * (A + B))[:2], atol=1e-5)
    assert np.allclose(P[..., 2], 0)
    p = data["pairs"][0]
    assert p["witness"] == "measured"
    assert np.linalg.norm(np.subtract(p["p2"], p["p1"])) == pytest.approx(abs(d[k]), abs=1e-4)
    names = [lk["name"] for lk in data["links"]]
    warn = np.frombuffer(base64.b64decode(data["motions"]["plan"]["warn"]), np.uint8)
    hot = warn.reshape(F, -1)[:, names.index("link2")].astype(bool)
    assert hot.any() and not hot.all()
    np.testing.assert_array_equal(hot, np.asarray(d) < 0.05)


def test_visual_meshes_found_by_the_collision_search_replace_the_collision_geometry(tmp_path):
    """A Panda whose URDF's <visual> of panda_link1 and panda_link2 names a mesh the search
    finds (here the shipped collision STL): those links are drawn from it, placed as the
    link (the same pose as its collision mesh), the others from their collision geometry."""
    urdf = (ROOT / "robots/panda.urdf").read_text()
    for k in (1, 2):
        urdf = urdf.replace(f"meshes/visual/link{k}.dae", f"meshes/collision/link{k}.stl")
    (tmp_path / "panda.urdf").write_text(urdf)
    yml = (ROOT / "problems/collision/panda_shelf.yaml").read_text()
    assert "urdf: ../../robots/panda.urdf" in yml
    (tmp_path / "p.yaml").write_text(yml.replace("urdf: ../../robots/panda.urdf",
                                                 "urdf: panda.urdf"))
    prob = load_problem(tmp_path / "p.yaml")
    model = prob.build_model()
    q0, q1 = prob.task.start.q, prob.task.goal.q
    trajs = {"plan": _move(model, q0, q1, 1.0, 11)}
    data = scene3d.scene_data(prob, model, trajs)
    assert data["geometry"] == "visual and collision meshes"
    names = [lk["name"] for lk in data["links"]]
    vis = [g for g in data["geoms"] if g.get("visual")]
    assert sorted(names[g["link"]] for g in vis) == ["panda_link1", "panda_link2"]
    assert len([g for g in data["geoms"] if not g.get("plan")]) == 17   # one piece each
    G, F = data["bodies"], len(data["motions"]["plan"]["t"])
    P = _f32(data["motions"]["plan"]["pose"], (F, G, 7))
    sc = exact_scene(prob.collision(), model)
    from workbench.collision.geometry import pin_configuration
    sc._placements_pin(pin_configuration(sc.pm, np.asarray(trajs["plan"].q)[:, 5]))
    for gi, g in enumerate(data["geoms"]):
        if g.get("visual"):
            ci = next(i for i, (li, _) in enumerate(sc.pieces) if li == g["link"])
            M = sc._bMo * sc.gdata.oMg[ci]
            R, p = _placed(P[5], g)
            np.testing.assert_allclose(p, M.translation, atol=1e-5)
            np.testing.assert_allclose(R, M.rotation, atol=1e-5)


def test_the_press_contact_surface_and_point_are_in_the_scene():
    prob = load_problem(ROOT / "problems/two_link_press.yaml")
    model = prob.build_model()
    q0 = np.asarray(prob.task.start.q, float)
    data = scene3d.scene_data(prob, model, {"plan": _move(model, q0, q0 + 0.2, 1.0, 11)})
    c = data["contact"]
    assert c["point"][1] == 0.0 and c["normal"] == [0.0, 1.0, 0.0]
    assert c["press"] == [1.2, 0.0, 0.0] and c["force"] == 40.0


# -- 5. the README's screenshot (only when asked: WORKBENCH_SCREENSHOT=path.png) -----------------
SCREENSHOT = os.environ.get("WORKBENCH_SCREENSHOT")
SHOT = """<style>main > section:not(#scene3d) { display: none !important; }</style>
<script>
window.addEventListener("load", function () {
  var li = document.querySelector("li.s3d-pair");     // the closest pair's instant
  if (li) li.click();
  var caps = document.getElementById("s3d-caps");     // the planner's capsules shown
  if (caps && !caps.checked) caps.click();
});
</script>"""


def _screenshot(html_path, tmp_path, png, size=(1100, 1000)):
    """A PNG of the page's header (the verdict) and its 3-D scene (the other sections
    hidden), at the closest pair's instant with the planner's capsules shown, written by
    headless Chromium to ``png``."""
    page = tmp_path / "shot.html"
    page.write_text(html_path.read_text(encoding="utf-8").replace("</body>", SHOT + "</body>"),
                    encoding="utf-8")
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--use-gl=swiftshader",
           "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist", "--hide-scrollbars",
           "--disable-background-networking", "--disable-component-update", "--no-first-run",
           "--disable-sync", "--host-resolver-rules=MAP * ~NOTFOUND",
           f"--user-data-dir={tmp_path / 'shot-profile'}", f"--window-size={size[0]},{size[1]}",
           "--virtual-time-budget=2000", f"--screenshot={Path(png).resolve()}",
           page.resolve().as_uri()]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=180, check=False)
    assert Path(png).is_file(), f"chromium wrote no screenshot (rc {res.returncode}): " \
                                f"{res.stderr[-500:]}"


@pytest.mark.slow            # plans the Panda example (about a minute) and runs Chromium
@pytest.mark.skipif(not SCREENSHOT, reason="set WORKBENCH_SCREENSHOT=path.png to write the "
                                           "README's screenshot of the scene")
@pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium is not installed")
def test_screenshot_of_the_panda_shelf_scene(tmp_path):
    """The collision example run as shipped (plan, retime, track, checks, report), its
    scene photographed at the closest pair's instant into $WORKBENCH_SCREENSHOT."""
    from PIL import Image
    from workbench.cli import main
    out = tmp_path / "results"
    assert main(["run", str(ROOT / "problems/collision/panda_shelf.yaml"), "--out", str(out),
                 "--quiet"]) == 0
    (report,) = out.glob("panda_shelf/*/report.html")
    png = tmp_path / "scene.png"
    _screenshot(report, tmp_path, png)
    with Image.open(png) as im:
        rgb = np.asarray(im.convert("RGB"), float)
    assert rgb.shape[:2] == (1000, 1100)
    background = np.array([244, 246, 249], float)           # the canvas's clear colour
    assert np.count_nonzero(np.abs(rgb - background).sum(axis=2) > 30) > 50_000
    Path(SCREENSHOT).parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(png, SCREENSHOT)
