/* workbench report: the 3-D scene (three.js, vendored as THREE). The data is the JSON in
   #s3d-data (workbench/report/scene3d.py: scene_data). window.WB3D exposes the state for
   tests: ok, frame, motion, setFrame(k), setMotion(name), pose(g) (a piece's position). */
(function () {
  "use strict";
  var D = JSON.parse(document.getElementById("s3d-data").textContent);
  var api = window.WB3D = {ok: false, error: null, frame: 0, motion: null};
  function f32(b64) {
    var s = atob(b64), u = new Uint8Array(s.length);
    for (var i = 0; i < s.length; i++) u[i] = s.charCodeAt(i);
    return new Float32Array(u.buffer);
  }
  function u8(b64) {
    var s = atob(b64), u = new Uint8Array(s.length);
    for (var i = 0; i < s.length; i++) u[i] = s.charCodeAt(i);
    return u;
  }
  try {
    var T = THREE, canvas = document.getElementById("s3d-canvas");
    var renderer = new T.WebGLRenderer({canvas: canvas, antialias: true,
                                        preserveDrawingBuffer: true});
    renderer.setPixelRatio(1);
    renderer.setSize(canvas.width, canvas.height, false);
    renderer.setClearColor(0xf4f6f9, 1);
    var scene = new T.Scene();
    scene.add(new T.HemisphereLight(0xffffff, 0x8090a0, 1.6));
    var sun = new T.DirectionalLight(0xffffff, 1.6);
    sun.position.set(2, -3, 4);
    scene.add(sun);
    var camera = new T.PerspectiveCamera(40, canvas.width / canvas.height, 0.01, 100);
    camera.up.set(0, 0, 1);
    var motions = {}, names = Object.keys(D.motions), G = D.geoms.length, NB = D.bodies || 0;
    names.forEach(function (n) {
      var m = D.motions[n], o = {t: m.t, F: m.t.length};
      if (m.pose) o.pose = f32(m.pose);
      if (m.tool) o.tool = f32(m.tool);
      if (m.chain) { o.chain = f32(m.chain); o.chainN = m.chain_n; }
      if (m.warn) o.warn = u8(m.warn);
      motions[n] = o;
    });
    var LINK = 0x8c96a4, FALLBACK = 0xe69138, WARN = 0xd62728;
    function geometryOf(g) {
      var geo;
      if (g.kind === "mesh") {
        var M = D.meshes[g.mesh];
        geo = new T.BufferGeometry();
        geo.setAttribute("position", new T.Float32BufferAttribute(M.v, 3));
        geo.setIndex(M.f);
        geo.computeVertexNormals();
        return geo;
      }
      if (g.kind === "capsule") geo = new T.CapsuleGeometry(Math.max(g.r, 1e-4), g.len, 6, 16);
      else if (g.kind === "cylinder") geo = new T.CylinderGeometry(g.r, g.r, g.len, 24);
      else if (g.kind === "sphere") return new T.SphereGeometry(g.r, 24, 16);
      else if (g.kind === "box") return new T.BoxGeometry(2 * g.half[0], 2 * g.half[1], 2 * g.half[2]);
      geo.rotateX(Math.PI / 2);          // three's axis y -> the piece's axis z
      return geo;
    }
    var geos = D.geoms.map(geometryOf);
    // each piece: a group at its body's pose holding the mesh at its local pose
    function robot(opacity, color, plan) {
      var list = [];
      D.geoms.forEach(function (g, i) {
        if (!!g.plan !== !!plan) return;
        var mat = new T.MeshStandardMaterial({color: color || (g.fallback ? FALLBACK : LINK),
          roughness: 0.6, metalness: 0.1, transparent: opacity < 1, opacity: opacity,
          depthWrite: opacity >= 1});
        var mesh = new T.Mesh(geos[i], mat), grp = new T.Group();
        mesh.position.fromArray(g.local, 0);
        mesh.quaternion.fromArray(g.local, 3);
        grp.add(mesh);
        grp.userData = {link: g.link, body: g.body, base: mat.color.getHex(), mat: mat};
        scene.add(grp);
        list.push(grp);
      });
      return list;
    }
    function place(list, mo, k) {
      if (!mo.pose) return;
      for (var i = 0; i < list.length; i++) {
        var o = (k * NB + list[i].userData.body) * 7, P = mo.pose;
        list[i].position.set(P[o], P[o + 1], P[o + 2]);
        list[i].quaternion.set(P[o + 3], P[o + 4], P[o + 5], P[o + 6]);
      }
    }
    var links = robot(1);
    var planCaps = robot(0.3, 0x3b7dd8, true);
    planCaps.forEach(function (m) { m.visible = false; });
    var capsBox = document.getElementById("s3d-caps");
    if (capsBox) {
      if (!planCaps.length) capsBox.parentNode.style.display = "none";
      capsBox.addEventListener("change", function () {
        planCaps.forEach(function (m) { m.visible = capsBox.checked; }); render(); });
    }
    // the chain of a model without link geometry: a rod per link, a ball per joint
    var chain = null, chainMo = names.find(function (n) { return motions[n].chain; });
    function chainRobot(opacity, color) {
      var N = motions[chainMo].chainN, rods = [], balls = [], r = 0.012 * span0();
      var mat = new T.MeshStandardMaterial({color: color, transparent: opacity < 1,
        opacity: opacity, depthWrite: opacity >= 1, roughness: 0.6});
      var rod = new T.CylinderGeometry(r, r, 1, 16), ball = new T.SphereGeometry(1.5 * r, 16, 12);
      for (var i = 0; i < N; i++) {
        var b = new T.Mesh(ball, mat); scene.add(b); balls.push(b);
        if (i < N - 1) { var c = new T.Mesh(rod, mat); scene.add(c); rods.push(c); }
      }
      return {rods: rods, balls: balls, N: N};
    }
    var Y = new T.Vector3(0, 1, 0);
    function placeChain(c, mo, k) {
      var P = mo.chain, o = k * 3 * c.N, a = new T.Vector3(), b = new T.Vector3();
      for (var i = 0; i < c.N; i++) {
        b.set(P[o + 3 * i], P[o + 3 * i + 1], P[o + 3 * i + 2]);
        c.balls[i].position.copy(b);
        if (i > 0) {
          var rod = c.rods[i - 1], d = b.clone().sub(a), L = d.length();
          rod.position.copy(a).add(b).multiplyScalar(0.5);
          rod.scale.set(1, Math.max(L, 1e-6), 1);
          if (L > 1e-9) rod.quaternion.setFromUnitVectors(Y, d.divideScalar(L));
        }
        a.copy(b);
      }
    }
    function span0() {
      var bx = new T.Box3();
      names.forEach(function (n) { var P = motions[n].chain || motions[n].tool || [];
        for (var o = 0; o + 2 < P.length; o += 3) bx.expandByPoint(new T.Vector3(P[o], P[o + 1], P[o + 2])); });
      var sz = bx.isEmpty() ? new T.Vector3(1, 1, 1) : bx.getSize(new T.Vector3());
      return Math.max(sz.x, sz.y, sz.z, 0.2);
    }
    if (chainMo) {
      chain = chainRobot(1, 0x555f6d);
      var ghostMo = motions[chainMo];
      placeChain(chainRobot(0.2, 0x2e7d32), ghostMo, 0);
      placeChain(chainRobot(0.2, 0x1f5fa8), ghostMo, ghostMo.F - 1);
    }
    // ghosts: start and goal of the first motion (the plan)
    var first = motions[names[0]];
    if (first.pose && G) {
      place(robot(0.18, 0x2e7d32), first, 0);
      place(robot(0.18, 0x1f5fa8), first, first.F - 1);
    }
    // obstacles
    var extent = new T.Box3();
    var obstMat = new T.MeshStandardMaterial({color: 0x8a8a8a, transparent: true, opacity: 0.45,
                                              roughness: 0.8, depthWrite: false,
                                              side: T.DoubleSide});
    var halfspaces = [];
    D.obstacles.forEach(function (s) {
      var m = null;
      if (s.kind === "sphere") { m = new T.Mesh(new T.SphereGeometry(s.r, 24, 16), obstMat);
        m.position.fromArray(s.c); }
      else if (s.kind === "box") {
        m = new T.Mesh(new T.BoxGeometry(2 * s.half[0], 2 * s.half[1], 2 * s.half[2]), obstMat);
        m.position.fromArray(s.c); m.quaternion.fromArray(s.q); }
      else if (s.kind === "cylinder") {
        var cg2 = new T.CylinderGeometry(s.r, s.r, s.len, 32); cg2.rotateX(Math.PI / 2);
        m = new T.Mesh(cg2, obstMat); m.position.fromArray(s.c); m.quaternion.fromArray(s.q); }
      else if (s.kind === "capsule") {
        var a = new T.Vector3().fromArray(s.a), b = new T.Vector3().fromArray(s.b);
        var cap = new T.CapsuleGeometry(s.r, a.distanceTo(b), 6, 24);
        m = new T.Mesh(cap, obstMat);
        m.position.copy(a).add(b).multiplyScalar(0.5);
        if (a.distanceTo(b) > 1e-9)
          m.quaternion.setFromUnitVectors(new T.Vector3(0, 1, 0), b.clone().sub(a).normalize()); }
      else if (s.kind === "halfspace") { halfspaces.push(s); return; }
      if (m) { m.name = s.name; scene.add(m); m.updateMatrixWorld(); extent.expandByObject(m); }
    });
    // the robot's reach over every motion
    names.forEach(function (n) {
      var mo = motions[n];
      [[mo.pose, 7], [mo.chain, 3], [mo.tool, 3]].forEach(function (ps) {
        var P = ps[0], step = ps[1];
        if (!P) return;
        for (var o = 0; o + 2 < P.length; o += step) extent.expandByPoint(new T.Vector3(P[o], P[o + 1], P[o + 2]));
      });
    });
    if (extent.isEmpty()) extent.set(new T.Vector3(-1, -1, -1), new T.Vector3(1, 1, 1));
    var center = extent.getCenter(new T.Vector3()), size = extent.getSize(new T.Vector3());
    var span = Math.max(size.x, size.y, size.z, 0.2);
    function plane(point, normal, color, opacity) {
      var n = new T.Vector3().fromArray(normal).normalize();
      var g = new T.PlaneGeometry(1.6 * span, D.planar ? 0.04 * span : 1.6 * span);
      var m = new T.Mesh(g, new T.MeshStandardMaterial({color: color, transparent: true,
        opacity: opacity, side: T.DoubleSide, depthWrite: false}));
      var c = center.clone().sub(n.clone().multiplyScalar(center.clone().sub(point).dot(n)));
      m.position.copy(c);
      m.quaternion.setFromUnitVectors(new T.Vector3(0, 0, 1), n);
      scene.add(m);
      return m;
    }
    halfspaces.forEach(function (s) {
      var n = new T.Vector3().fromArray(s.n);
      plane(n.clone().multiplyScalar(s.offset), s.n, 0x9a8f80, 0.35).name = s.name;
    });
    if (D.contact) {
      plane(new T.Vector3().fromArray(D.contact.point), D.contact.normal, 0xc7a27c, 0.4).name = "contact surface";
      if (D.contact.press) {
        var pm = new T.Mesh(new T.SphereGeometry(0.012 * span, 16, 12),
                            new T.MeshBasicMaterial({color: 0xd62728}));
        pm.position.fromArray(D.contact.press); scene.add(pm);
      }
    }
    var grid = new T.GridHelper(2 * span, 20, 0xb8c0cc, 0xdde2e8);
    grid.rotateX(Math.PI / 2);
    grid.position.set(center.x, center.y, D.planar ? -0.001 : Math.min(0, extent.min.z));
    scene.add(grid);
    // the tool's trail (the whole path thin, the part travelled thick)
    var trailAll = new T.Line(new T.BufferGeometry(), new T.LineBasicMaterial({color: 0x9467bd,
                              transparent: true, opacity: 0.6}));
    var trailNow = new T.Line(new T.BufferGeometry(), new T.LineBasicMaterial({color: 0x6a3d9a}));
    scene.add(trailAll); scene.add(trailNow);
    // closest pairs: the segment between their witness points, a label with the distance
    var labels = document.getElementById("s3d-labels"), tags = [];
    var list = document.getElementById("s3d-pairs");
    D.pairs.forEach(function (p, i) {
      var li = document.createElement("li");
      li.className = "s3d-pair";
      li.dataset.d = String(p.d);
      li.textContent = p.a + " – " + p.b + ": " + (1e3 * p.d).toFixed(1) + " mm at t = " +
        p.t.toFixed(3) + " s (" + p.trajectory + ")" + (p.p1 ? "" : " — closest points not known");
      list.appendChild(li);
      if (motions[p.trajectory] && isFinite(p.t)) {     // a click: the pose at that instant
        li.title = "show the pose at t = " + p.t.toFixed(3) + " s";
        li.style.cursor = "pointer";
        li.addEventListener("click", function () { playing = false; playBtn.textContent = "play"; jump(p.trajectory, p.t); });
      }
      if (!p.p1) return;
      var g = new T.BufferGeometry().setFromPoints([new T.Vector3().fromArray(p.p1),
                                                     new T.Vector3().fromArray(p.p2)]);
      var col = p.d < p.margin ? 0xd62728 : (i === 0 ? 0xe6550d : 0xf0a050);
      var seg = new T.Line(g, new T.LineBasicMaterial({color: col}));
      seg.userData = p; scene.add(seg);
      [p.p1, p.p2].forEach(function (x) {
        var s = new T.Mesh(new T.SphereGeometry(0.004 * span, 10, 8), new T.MeshBasicMaterial({color: col}));
        s.position.fromArray(x); scene.add(s);
      });
      if (i < 3) {
        var tag = document.createElement("span");
        tag.className = "s3d-dist";
        tag.textContent = (1e3 * p.d).toFixed(1) + " mm";
        labels.appendChild(tag);
        tags.push({el: tag, at: new T.Vector3().fromArray(p.p1).add(new T.Vector3().fromArray(p.p2)).multiplyScalar(0.5), p: p});
      }
    });
    // camera framed on the robot and the obstacles
    var controls = new T.OrbitControls(camera, canvas);
    controls.target.copy(center);
    var dist = 0.75 * span / Math.tan(camera.fov * Math.PI / 360);
    if (D.planar) camera.position.set(center.x, center.y - 1e-3 * dist, center.z + dist);
    else camera.position.copy(center).add(new T.Vector3(0.9, -1.3, 0.7).normalize().multiplyScalar(dist));
    camera.near = dist / 200; camera.far = dist * 20; camera.updateProjectionMatrix();
    controls.update();
    // controls
    var sel = document.getElementById("s3d-motion"), slider = document.getElementById("s3d-slider");
    var timeEl = document.getElementById("s3d-time"), playBtn = document.getElementById("s3d-play");
    var speedEl = document.getElementById("s3d-speed");
    names.forEach(function (n) { var o = document.createElement("option"); o.value = n; o.textContent = n; sel.appendChild(o); });
    var cur = null, playing = false, tNow = 0, last = null;
    function render() {
      renderer.render(scene, camera);
      var w = canvas.clientWidth || canvas.width, h = canvas.clientHeight || canvas.height;
      tags.forEach(function (g) {
        var v = g.at.clone().project(camera);
        g.el.style.left = ((v.x + 1) / 2 * w + 4) + "px";
        g.el.style.top = ((1 - v.y) / 2 * h - 8) + "px";
      });
    }
    function setFrame(k) {
      var mo = motions[cur];
      k = Math.max(0, Math.min(mo.F - 1, k | 0));
      api.frame = k; slider.value = String(k); tNow = mo.t[k];
      timeEl.textContent = "t = " + mo.t[k].toFixed(3) + " s / " + mo.t[mo.F - 1].toFixed(3) + " s";
      place(links, mo, k);
      place(planCaps, mo, k);
      links.forEach(function (m) {
        var hot = mo.warn && mo.warn[k * D.links.length + m.userData.link];
        m.userData.mat.color.setHex(hot ? WARN : m.userData.base);
      });
      if (chain && mo.chain) placeChain(chain, mo, k);
      if (mo.tool) {
        trailNow.geometry.setAttribute("position", new T.BufferAttribute(mo.tool.slice(0, 3 * (k + 1)), 3));
      }
      render();
    }
    function setMotion(n) {
      cur = n; sel.value = n; api.motion = n;
      var mo = motions[n];
      slider.max = String(mo.F - 1);
      if (mo.tool) trailAll.geometry.setAttribute("position", new T.BufferAttribute(mo.tool, 3));
      var k = 0;
      while (k < mo.F - 1 && mo.t[k] < tNow) k++;
      setFrame(k);
    }
    function jump(n, t) {
      setMotion(n);
      var mo = motions[n], k = 0, best = Infinity;
      for (var i = 0; i < mo.F; i++) { var e = Math.abs(mo.t[i] - t); if (e < best) { best = e; k = i; } }
      setFrame(k);
    }
    sel.addEventListener("change", function () { setMotion(sel.value); });
    slider.addEventListener("input", function () { playing = false; playBtn.textContent = "play"; setFrame(+slider.value); });
    playBtn.addEventListener("click", function () {
      playing = !playing; playBtn.textContent = playing ? "pause" : "play"; last = null;
      if (playing && api.frame >= motions[cur].F - 1) setFrame(0);
      if (playing) requestAnimationFrame(tick);
    });
    controls.addEventListener("change", render);
    var ev = document.getElementById("s3d-events");
    D.events.forEach(function (e) {
      var b = document.createElement("button");
      b.type = "button"; b.className = "s3d-jump";
      b.dataset.t = String(e.t); b.dataset.motion = e.trajectory;
      b.textContent = e.label + " @ " + e.t.toFixed(3) + " s (" + e.trajectory + ")";
      b.addEventListener("click", function () { playing = false; playBtn.textContent = "play"; jump(e.trajectory, e.t); });
      ev.appendChild(b);
    });
    function tick(now) {
      if (playing) {
        var mo = motions[cur];
        if (last !== null) {
          tNow += (now - last) / 1000 * parseFloat(speedEl.value);
          var k = api.frame;
          while (k < mo.F - 1 && mo.t[k + 1] <= tNow) k++;
          if (k >= mo.F - 1) { playing = false; playBtn.textContent = "play"; }
          if (k !== api.frame) setFrame(k);
        }
        last = now;
        requestAnimationFrame(tick);          // the loop runs only while playing
      } else last = null;
    }
    api.setFrame = setFrame; api.setMotion = setMotion; api.jump = jump;
    api.pose = function (g) { var p = links[g].position; return [p.x, p.y, p.z]; };
    api.chainPoint = function (i) { var p = chain.balls[i].position; return [p.x, p.y, p.z]; };
    api.render = render;
    api.time = function () { return motions[cur].t[api.frame]; };
    api.objects = scene.children.filter(function (o) { return o.name; }).map(function (o) { return o.name; });
    api.gl = renderer.getContext() !== null;
    setMotion(names[names.length - 1]);
    api.ok = true;
  } catch (err) {
    api.error = String(err && err.stack || err);
    var v = document.getElementById("s3d-view");
    if (v) v.insertAdjacentHTML("beforeend", '<p class="error">The 3-D scene could not start: ' +
      String(err).replace(/[<&]/g, "") + "</p>");
  }
})();
