/* workbench report: interactive time plots (uPlot, vendored). The data is the JSON in
   #ip-data (workbench/report/interactive.py: plot_data). window.WBPLOTS exposes the charts
   for tests: ok, charts ([{title, series: [labels]}]), show(name). */
(function () {
  "use strict";
  var api = window.WBPLOTS = {ok: false, error: null, charts: []};
  try {
    var D = JSON.parse(document.getElementById("ip-data").textContent);
    var box = document.getElementById("ip-charts"), sel = document.getElementById("ip-traj");
    var COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
                  "#7f7f7f", "#bcbd22", "#17becf"];
    var live = [];
    function width() { return Math.max(320, Math.min(1100, (box.clientWidth || 900) - 10)); }
    // wheel: zoom x about the cursor; shift-drag or the middle button: pan x
    function wheelPan() {
      return {hooks: {ready: function (u) {
        var over = u.over;
        over.addEventListener("wheel", function (e) {
          e.preventDefault();
          var x = u.posToVal(e.offsetX, "x"), lo = u.scales.x.min, hi = u.scales.x.max;
          var f = e.deltaY < 0 ? 0.8 : 1.25;
          u.setScale("x", {min: x - (x - lo) * f, max: x + (hi - x) * f});
        }, {passive: false});
        over.addEventListener("mousedown", function (e) {
          if (!(e.shiftKey || e.button === 1)) return;
          e.preventDefault(); e.stopPropagation();
          var x0 = e.clientX, lo = u.scales.x.min, hi = u.scales.x.max;
          var per = (hi - lo) / u.bbox.width * (window.devicePixelRatio || 1);
          function move(ev) { var dx = (ev.clientX - x0) * per; u.setScale("x", {min: lo - dx, max: hi - dx}); }
          function up() { document.removeEventListener("mousemove", move); document.removeEventListener("mouseup", up); }
          document.addEventListener("mousemove", move); document.addEventListener("mouseup", up);
        }, true);
      }}};
    }
    function chart(title, unit, t, rows, names, limits) {
      var data = [t], series = [{label: "t [s]", value: function (u, v) { return v == null ? "–" : v.toFixed(4); }}];
      rows.forEach(function (r, i) {
        data.push(r);
        series.push({label: names[i] || ("joint " + (i + 1)), stroke: COLORS[i % COLORS.length], width: 1.5,
                     value: function (u, v) { return v == null ? "–" : v.toPrecision(4) + " " + unit; }});
      });
      (limits || []).forEach(function (L) {
        data.push(t.map(function () { return L.v; }));
        series.push({label: L.label, stroke: L.color || COLORS[L.i % COLORS.length], width: 1,
                     dash: [6, 4], value: function (u, v) { return v == null ? "–" : v.toPrecision(4) + " " + unit; }});
      });
      var el = document.createElement("div");
      el.className = "ip-chart";
      box.appendChild(el);
      var u = new uPlot({title: title, width: width(), height: 260, series: series,
                         scales: {x: {time: false}}, cursor: {drag: {x: true, y: false}},
                         axes: [{label: "t [s]"}, {label: unit}], plugins: [wheelPan()]}, data, el);
      live.push(u);
      api.charts.push({title: title, series: series.map(function (s) { return s.label; }), el: el, u: u});
      return u;
    }
    function show(name) {
      live.forEach(function (u) { u.destroy(); });
      live = []; api.charts = []; box.innerHTML = "";
      var T = D.trajectories[name], L = D.limits || {};
      if (!T) return;
      if (T.q) {
        var lq = [];
        (L.q || []).forEach(function (ab, i) {
          if (ab[0] != null) lq.push({v: ab[0], i: i, label: D.joints[i] + " lower"});
          if (ab[1] != null) lq.push({v: ab[1], i: i, label: D.joints[i] + " upper"});
        });
        chart("joint positions q (" + name + ")", "rad", T.t, T.q, D.joints, lq);
      }
      function pm(vals, names) {
        var out = [];
        (vals || []).forEach(function (v, i) {
          if (v == null) return;
          out.push({v: v, i: i, label: names[i] + " +max"}, {v: -v, i: i, label: names[i] + " −max"});
        });
        return out;
      }
      if (T.dq) chart("joint velocities q̇ (" + name + ")", "rad/s", T.t, T.dq, D.joints, pm(L.dq, D.joints));
      if (T.tau) chart("actuator inputs τ (" + name + ")", "N·m", T.t, T.tau, D.actuators, pm(L.tau, D.actuators));
      if (D.clearance) {
        var C = D.clearance, keys = Object.keys(C.pairs);
        chart("clearance of the closest pairs (the verdict's)", "m", C.t,
              keys.map(function (k) { return C.pairs[k]; }), keys,
              [{v: C.margin, i: 0, label: "margin", color: "#c62828"}]);
      }
    }
    sel.addEventListener("change", function () { show(sel.value); });
    show(sel.value);
    api.show = show;
    api.ok = true;
  } catch (err) {
    api.error = String(err && err.stack || err);
  }
})();
