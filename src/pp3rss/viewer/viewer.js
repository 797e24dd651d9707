/* pp3rss viewer: the PP-(3RSS-PS) robot along a motion, with its actuator positions and forces.
 *
 * Data: the JSON element #pp3rss-data written by pp3rss.viewer (pp3rss/viewer/data.py); arrays
 * are float64 (little-endian, base64).  The scene's points are computed here in double
 * precision with the formulas of pp3rss.kinematics (robot-model.md, eq. 3):
 *   B = (x, y, 0),  A_i = B + a u_i,  u_i = [cos theta_i, sin theta_i, 0],
 *   M = (x, y, z),  B_i = M + R b v'_i,  R = Rz(yaw) Ry(pitch) Rx(roll)  (eq. 2).
 * WebGL draws them in float32; window.pp3rss.points() returns the float64 numbers.
 *
 * Hook for scripts and tests (window.pp3rss):
 *   duration            seconds from the first to the last sample
 *   setTime(t)          show the sample nearest to t [s from the first sample] (the earlier on a
 *                       tie; t clamped to [0, duration]); renders at once
 *   time()              the current time [s from the first sample]
 *   sample()            index of the displayed sample (0-based row of the motion file)
 *   points()            {"B": [x, y, z], "M", "A1", "A2", "A3", "B1", "B2", "B3"} [m], world frame
 *   play(), pause(), playing (bool), setSpeed(s), speed
 *   bodyColors()        {body: [r, g, b]} in [0, 1], the colours shown (margins or defaults)
 *   margins(k)          {item: margin at sample k (default: displayed)}
 *   violations          [{limit, item, samples, label}]
 *   canvas()            the WebGL canvas (null without WebGL); ready: true once set up
 *   setPose(pose, theta) show this pose [x, y, z m, roll, pitch, yaw rad] and these rotary
 *                       angles theta_1..3 [rad] in place of the displayed sample (the live page
 *                       of pp3rss serve --view streams them); renders at once
 */
(function () {
  "use strict";
  var DATA = JSON.parse(document.getElementById("pp3rss-data").textContent);
  if (DATA.format !== 1) throw new Error("pp3rss viewer: unknown data format " + DATA.format);

  // --- data ------------------------------------------------------------------------------------
  var LITTLE = new Uint8Array(new Float64Array([1.0]).buffer)[7] === 0x3f;
  function f64(enc) {
    var bin = atob(enc.b64), n = bin.length, u8 = new Uint8Array(n), i, k;
    for (i = 0; i < n; i++) u8[i] = bin.charCodeAt(i);
    if (!LITTLE) {
      for (k = 0; k < n; k += 8) {
        for (i = 0; i < 4; i++) { var c = u8[k + i]; u8[k + i] = u8[k + 7 - i]; u8[k + 7 - i] = c; }
      }
    }
    return new Float64Array(u8.buffer);
  }
  var T = f64(DATA.t), POSE = f64(DATA.pose), THETA = f64(DATA.theta), Q = f64(DATA.Q);
  var BV = f64(DATA.bv), A = DATA.a, N = T.length, L = DATA.layout;
  var REL = new Float64Array(N);
  for (var i0 = 0; i0 < N; i0++) REL[i0] = T[i0] - T[0];
  var DURATION = REL[N - 1];
  var MARGINS = {};
  Object.keys(DATA.margins || {}).forEach(function (k) { MARGINS[k] = f64(DATA.margins[k]); });
  var HAS_MARGINS = Object.keys(MARGINS).length > 0;
  var VIOLATIONS = DATA.violations || [];

  // colours and the items of each body: pp3rss.viewer.scene (one definition for all renderers)
  var BODY_ITEMS = DATA.style.body_items, STOPS = DATA.style.margin_stops;
  var VIOLATION_RGB = DATA.style.violation_rgb, RGB = DATA.style.body_rgb;
  function marginRGB(m) {
    if (m < 0) return VIOLATION_RGB.slice();
    if (m >= STOPS[STOPS.length - 1][0]) return STOPS[STOPS.length - 1][1].slice();
    for (var s = 1; s < STOPS.length; s++) {
      if (m <= STOPS[s][0]) {
        var w = (m - STOPS[s - 1][0]) / (STOPS[s][0] - STOPS[s - 1][0]), a = STOPS[s - 1][1],
          b = STOPS[s][1];
        return [a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1]), a[2] + w * (b[2] - a[2])];
      }
    }
  }
  function css(rgb) {
    return "rgb(" + rgb.map(function (c) { return Math.round(255 * c); }).join(",") + ")";
  }
  function bodyMargin(body, k) {
    var items = BODY_ITEMS[body], m = Infinity, found = false;
    for (var j = 0; j < items.length; j++) {
      var a = MARGINS[items[j]];
      if (a) { found = true; if (a[k] < m) m = a[k]; }
    }
    return found ? m : null;
  }

  // --- kinematics (double precision) -----------------------------------------------------------
  function rotation(roll, pitch, yaw) {   // R = Rz(yaw) Ry(pitch) Rx(roll), row-major
    var cf = Math.cos(roll), sf = Math.sin(roll), ct = Math.cos(pitch), st = Math.sin(pitch),
      cp = Math.cos(yaw), sp = Math.sin(yaw);
    return [cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf,
            sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf,
            -st, ct * sf, ct * cf];
  }
  function pointsAt(k) {
    var o = 6 * k, x = POSE[o], y = POSE[o + 1], z = POSE[o + 2];
    var R = rotation(POSE[o + 3], POSE[o + 4], POSE[o + 5]);
    var P = { B: [x, y, 0.0], M: [x, y, z], R: R };
    for (var i = 0; i < 3; i++) {
      var th = THETA[3 * k + i];
      P["A" + (i + 1)] = [x + A * Math.cos(th), y + A * Math.sin(th), 0.0];
      var v0 = BV[3 * i], v1 = BV[3 * i + 1], v2 = BV[3 * i + 2];
      P["B" + (i + 1)] = [x + (R[0] * v0 + R[1] * v1 + R[2] * v2),
                          y + (R[3] * v0 + R[4] * v1 + R[5] * v2),
                          z + (R[6] * v0 + R[7] * v1 + R[8] * v2)];
    }
    return P;
  }
  function sampleAt(t) {                  // nearest sample, the earlier on a tie
    if (!(t > 0)) return 0;
    if (t >= DURATION) return N - 1;
    var lo = 0, hi = N - 1;               // REL[lo] < t <= REL[hi]
    while (hi - lo > 1) { var mid = (lo + hi) >> 1; if (REL[mid] < t) lo = mid; else hi = mid; }
    return (t - REL[lo] <= REL[hi] - t) ? lo : hi;
  }

  // --- state -----------------------------------------------------------------------------------
  var state = { time: 0, k: 0, playing: false, speed: 1, loop: true, last: null };
  var view = null;                         // the 3D view, null without WebGL
  var plots = [];

  // --- 3D scene (three.js) ---------------------------------------------------------------------
  function make3D() {
    var canvas = document.getElementById("gl");
    var renderer;
    try {
      renderer = new THREE.WebGLRenderer({ canvas: canvas, antialias: true,
                                           preserveDrawingBuffer: true });
    } catch (e) {
      document.getElementById("nogl").style.display = "flex";
      canvas.style.display = "none";
      return null;
    }
    renderer.setPixelRatio(window.devicePixelRatio || 1);
    renderer.setClearColor(0xe9ecf1, 1);
    var scene = new THREE.Scene();
    var camera = new THREE.PerspectiveCamera(35, 1, 0.01, 200);
    camera.up.set(0, 0, 1);
    scene.add(new THREE.HemisphereLight(0xffffff, 0x8a8f99, 0.75));
    var sun = new THREE.DirectionalLight(0xffffff, 0.55);
    sun.position.set(2, -3, 5);
    scene.add(sun);

    var s = L.scale, mats = {};
    function mat(rgb, opts) {
      var m = new THREE.MeshPhongMaterial(Object.assign({ color: new THREE.Color(rgb[0], rgb[1],
        rgb[2]), shininess: 30 }, opts || {}));
      return m;
    }
    function box(dx, dy, dz, material) {
      return new THREE.Mesh(new THREE.BoxGeometry(dx, dy, dz), material);
    }
    var CYL = new THREE.CylinderGeometry(1, 1, 1, 20), SPH = new THREE.SphereGeometry(1, 16, 12);
    var YAXIS = new THREE.Vector3(0, 1, 0);
    function rod(r, material) {
      var m = new THREE.Mesh(CYL, material);
      m.userData.r = r;
      return m;
    }
    function placeRod(m, p, q) {           // a cylinder from p to q
      var d = new THREE.Vector3(q[0] - p[0], q[1] - p[1], q[2] - p[2]), len = d.length();
      m.position.set((p[0] + q[0]) / 2, (p[1] + q[1]) / 2, (p[2] + q[2]) / 2);
      if (len > 0) m.quaternion.setFromUnitVectors(YAXIS, d.clone().divideScalar(len));
      m.scale.set(m.userData.r, Math.max(len, 1e-9), m.userData.r);
    }
    function arrow(dir, length, radius, color, onTop) {
      var g = new THREE.Group(), m = new THREE.MeshBasicMaterial({ color: color });
      if (onTop) { m.depthTest = false; m.transparent = true; }
      var shaft = new THREE.Mesh(CYL, m), head = new THREE.Mesh(new THREE.ConeGeometry(1, 1, 16), m);
      shaft.scale.set(radius, 0.8 * length, radius); shaft.position.y = 0.4 * length;
      head.scale.set(2.4 * radius, 0.2 * length, 2.4 * radius); head.position.y = 0.9 * length;
      if (onTop) { shaft.renderOrder = head.renderOrder = 10; }
      g.add(shaft); g.add(head);
      g.quaternion.setFromUnitVectors(YAXIS, dir);
      return g;
    }
    function axes(length, radius, onTop) {
      var g = new THREE.Group();
      g.add(arrow(new THREE.Vector3(1, 0, 0), length, radius, 0xd62728, onTop));
      g.add(arrow(new THREE.Vector3(0, 1, 0), length, radius, 0x2ca02c, onTop));
      g.add(arrow(new THREE.Vector3(0, 0, 1), length, radius, 0x1f4fd6, onTop));
      return g;
    }

    // ground, world axes
    var bb = L.bbox, cx = (bb[0][0] + bb[1][0]) / 2, cy = (bb[0][1] + bb[1][1]) / 2;
    var span = Math.max(bb[1][0] - bb[0][0], bb[1][1] - bb[0][1]) * 1.6;
    var grid = new THREE.GridHelper(span, 16, 0xa8aeb8, 0xc8ccd3);
    grid.rotation.x = Math.PI / 2;
    grid.position.set(cx, cy, L.z_ground);
    scene.add(grid);
    scene.add(axes(L.axes_length.world, 0.012 * s, true));   // seen through the table

    // XY table: X rails (fixed), X carriage with the Y rails, Y carriage (base) with the hub
    var rs = L.rail_size, xr = L.x_rail_range, yr = L.y_rail_range;
    mats.rail = mat(RGB.rail);
    L.x_rails_y.forEach(function (yy) {
      var r = box(xr[1] - xr[0], rs, rs, mats.rail);
      r.position.set((xr[0] + xr[1]) / 2, yy, L.z_x_rail);
      scene.add(r);
    });
    var xc = new THREE.Group();
    mats.x_carriage = mat(RGB.x_carriage);
    var xcz = L.x_carriage.z;
    var bridge = box(L.x_carriage.dx, yr[1] - yr[0], xcz[1] - xcz[0], mats.x_carriage);
    bridge.position.set(0, (yr[0] + yr[1]) / 2, (xcz[0] + xcz[1]) / 2);
    xc.add(bridge);
    [-1, 1].forEach(function (sg) {
      var r = box(rs, yr[1] - yr[0], rs, mats.rail);
      r.position.set(sg * L.y_rail_dx, (yr[0] + yr[1]) / 2, L.z_y_rail);
      xc.add(r);
    });
    scene.add(xc);
    var yc = new THREE.Group();
    mats.y_carriage = mat(RGB.y_carriage);
    var ycz = L.y_carriage.z;
    var plate = box(L.y_carriage.dx, L.y_carriage.dy, ycz[1] - ycz[0], mats.y_carriage);
    plate.position.z = (ycz[0] + ycz[1]) / 2;
    yc.add(plate);
    var hub = new THREE.Mesh(CYL, mat(RGB.base));
    hub.rotation.x = Math.PI / 2;
    hub.scale.set(L.hub.r, L.hub.z[1] - L.hub.z[0], L.hub.r);
    hub.position.z = (L.hub.z[0] + L.hub.z[1]) / 2;
    yc.add(hub);
    var housing = new THREE.Mesh(CYL, mat(RGB.housing));
    housing.rotation.x = Math.PI / 2;
    housing.scale.set(L.housing.r, L.housing.z_top, L.housing.r);
    housing.position.z = L.housing.z_top / 2;
    yc.add(housing);
    scene.add(yc);

    // piston rod B -> M, rotary links B -> A_i, middle links A_i -> B_i, S joints
    mats.piston = mat(RGB.piston);
    var piston = rod(L.rod_r, mats.piston);
    scene.add(piston);
    var rotary = [], middle = [], jointsA = [], jointsB = [];
    var jointMat = mat(RGB.joint), w = L.rotary_link_width;
    for (var i = 0; i < 3; i++) {
      mats["rotary_link_" + (i + 1)] = mat(RGB.rotary_link);
      var link = box(1, w, 0.3 * w, mats["rotary_link_" + (i + 1)]);
      scene.add(link); rotary.push(link);
      mats["middle_link_" + (i + 1)] = mat(RGB.middle_link);
      var ml = rod(L.middle_link_r, mats["middle_link_" + (i + 1)]);
      scene.add(ml); middle.push(ml);
      var ja = new THREE.Mesh(SPH, jointMat), jb = new THREE.Mesh(SPH, jointMat);
      ja.scale.setScalar(L.joint_r); jb.scale.setScalar(L.joint_r);
      scene.add(ja); scene.add(jb); jointsA.push(ja); jointsB.push(jb);
    }
    var jointM = new THREE.Mesh(SPH, jointMat);
    jointM.scale.setScalar(1.2 * L.joint_r);
    scene.add(jointM);

    // platform: a triangle through b v'_i in {M}, its frame axes; placed by [R | M]
    var plat = new THREE.Group();
    plat.matrixAutoUpdate = false;
    var shape = new THREE.Shape();
    shape.moveTo(BV[0], BV[1]); shape.lineTo(BV[3], BV[4]); shape.lineTo(BV[6], BV[7]);
    shape.closePath();
    var thick = 0.03 * s;
    var pg = new THREE.ExtrudeGeometry(shape, { depth: thick, bevelEnabled: false });
    pg.translate(0, 0, -thick / 2);
    mats.platform = mat(RGB.platform, { transparent: true, opacity: 0.85 });
    plat.add(new THREE.Mesh(pg, mats.platform));
    plat.add(axes(L.axes_length.platform, 0.01 * s));
    scene.add(plat);

    function update(k) {
      var P = pointsAt(k), x = P.M[0], y = P.M[1], R = P.R;
      xc.position.set(x, 0, 0);
      yc.position.set(x, y, 0);
      placeRod(piston, P.B, P.M);
      for (var i = 0; i < 3; i++) {
        var Ai = P["A" + (i + 1)], Bi = P["B" + (i + 1)];
        rotary[i].position.set((P.B[0] + Ai[0]) / 2, (P.B[1] + Ai[1]) / 2, -0.3 * w * i);
        rotary[i].rotation.set(0, 0, THETA[3 * k + i]);
        rotary[i].scale.set(A, 1, 1);
        placeRod(middle[i], Ai, Bi);
        jointsA[i].position.set(Ai[0], Ai[1], Ai[2]);
        jointsB[i].position.set(Bi[0], Bi[1], Bi[2]);
      }
      jointM.position.set(P.M[0], P.M[1], P.M[2]);
      plat.matrix.set(R[0], R[1], R[2], P.M[0], R[3], R[4], R[5], P.M[1],
                      R[6], R[7], R[8], P.M[2], 0, 0, 0, 1);
      plat.matrixWorldNeedsUpdate = true;
      colour(k);
    }
    var shown = {};
    function colour(k) {
      Object.keys(BODY_ITEMS).forEach(function (body) {
        var m = HAS_MARGINS ? bodyMargin(body, k) : null;
        var rgb = m === null ? RGB[body.replace(/_\d$/, "")] : marginRGB(m);
        mats[body].color.setRGB(rgb[0], rgb[1], rgb[2]);
        shown[body] = rgb;
      });
    }

    var controls = new THREE.OrbitControls(camera, canvas);
    function resetCamera() {
      var c = new THREE.Vector3(cx, cy, (bb[0][2] + bb[1][2]) / 2);
      var diag = Math.hypot(bb[1][0] - bb[0][0], bb[1][1] - bb[0][1], bb[1][2] - bb[0][2]);
      var dir = new THREE.Vector3(1.25, -1.9, 1.0).normalize();
      camera.position.copy(c).addScaledVector(dir, 1.45 * diag);
      controls.target.copy(c);
      controls.update();
    }
    resetCamera();
    function render() { renderer.render(scene, camera); }
    controls.addEventListener("change", render);
    function resize() {
      var r = canvas.parentElement.getBoundingClientRect();
      renderer.setSize(Math.max(r.width, 1), Math.max(r.height, 1), false);
      camera.aspect = Math.max(r.width, 1) / Math.max(r.height, 1);
      camera.updateProjectionMatrix();
      render();
    }
    return { update: update, render: render, resize: resize, canvas: canvas, shown: shown,
             resetCamera: function () { resetCamera(); render(); } };
  }

  // --- plots (2D canvas) -----------------------------------------------------------------------
  function niceTicks(lo, hi, n) {
    var span = hi - lo, step = Math.pow(10, Math.floor(Math.log10(span / n)));
    var err = span / n / step;
    step *= err >= 7.5 ? 10 : err >= 3.5 ? 5 : err >= 1.5 ? 2 : 1;
    var out = [];
    for (var v = Math.ceil(lo / step) * step; v <= hi + 1e-9 * step; v += step) out.push(v);
    return out;
  }
  function fmt(v) {
    var a = Math.abs(v);
    if (a !== 0 && (a < 1e-3 || a >= 1e5)) return v.toExponential(2);
    return String(Number(v.toPrecision(4)));
  }
  function Plot(parent, title, unit, series) {
    var div = document.createElement("div");
    div.className = "plot";
    var bg = document.createElement("canvas"), fg = document.createElement("canvas");
    div.appendChild(bg); div.appendChild(fg);
    parent.insertBefore(div, document.getElementById("margins"));
    this.div = div; this.bg = bg; this.fg = fg; this.title = title; this.unit = unit;
    this.series = series;
    var lo = Infinity, hi = -Infinity;
    series.forEach(function (sr) {
      for (var k = 0; k < N; k++) { var v = sr.get(k); if (v < lo) lo = v; if (v > hi) hi = v; }
    });
    var pad = (hi - lo) * 0.08 || Math.max(Math.abs(hi) * 0.1, 1e-9);
    this.lo = lo - pad; this.hi = hi + pad;
    var self = this;
    fg.addEventListener("click", function (ev) {
      var r = fg.getBoundingClientRect();
      var t = (ev.clientX - r.left - self.x0) / (self.x1 - self.x0) * DURATION;
      api.setTime(Math.min(Math.max(t, 0), DURATION));
    });
  }
  Plot.prototype.layout = function () {
    var r = this.div.getBoundingClientRect(), dpr = window.devicePixelRatio || 1;
    [this.bg, this.fg].forEach(function (c) {
      c.width = Math.max(1, Math.round(r.width * dpr)); c.height = Math.max(1, Math.round(r.height * dpr));
    });
    this.w = r.width; this.h = r.height; this.dpr = dpr;
    this.x0 = 58; this.x1 = Math.max(this.x0 + 10, r.width - 10);
    this.y0 = 34; this.y1 = Math.max(this.y0 + 10, r.height - 20);
    this.drawBackground();
  };
  Plot.prototype.X = function (t) { return this.x0 + (this.x1 - this.x0) * t / (DURATION || 1); };
  Plot.prototype.Y = function (v) {
    return this.y1 - (this.y1 - this.y0) * (v - this.lo) / (this.hi - this.lo);
  };
  Plot.prototype.drawBackground = function () {
    var c = this.bg.getContext("2d"), self = this;
    c.setTransform(this.dpr, 0, 0, this.dpr, 0, 0);
    c.clearRect(0, 0, this.w, this.h);
    c.font = "11px system-ui, sans-serif";
    c.strokeStyle = "#e3e6eb"; c.fillStyle = "#5b6475"; c.lineWidth = 1;
    niceTicks(this.lo, this.hi, 4).forEach(function (v) {
      var y = Math.round(self.Y(v)) + 0.5;
      c.beginPath(); c.moveTo(self.x0, y); c.lineTo(self.x1, y); c.stroke();
      c.textAlign = "right"; c.textBaseline = "middle"; c.fillText(fmt(v), self.x0 - 4, y);
    });
    if (DURATION > 0) {
      niceTicks(0, DURATION, 6).forEach(function (t) {
        var x = Math.round(self.X(t)) + 0.5;
        c.beginPath(); c.moveTo(x, self.y0); c.lineTo(x, self.y1); c.stroke();
        c.textAlign = "center"; c.textBaseline = "top"; c.fillText(fmt(t), x, self.y1 + 3);
      });
    }
    c.strokeStyle = "#9aa1ad"; c.strokeRect(this.x0 + 0.5, this.y0 + 0.5, this.x1 - this.x0, this.y1 - this.y0);
    // violation marks on the time axis
    c.fillStyle = css(VIOLATION_RGB);
    VIOLATIONS.forEach(function (v) {
      v.samples.forEach(function (k) { c.fillRect(Math.round(self.X(REL[k])) - 1, self.y1 - 5, 2, 5); });
    });
    // the curves: min/max per pixel column when there are more samples than pixels (display only)
    this.series.forEach(function (sr) {
      c.strokeStyle = sr.color; c.lineWidth = sr.width || 1.5; c.setLineDash(sr.dash || []);
      c.beginPath();
      var cols = Math.max(1, Math.round(self.x1 - self.x0));
      if (N <= 2 * cols) {
        for (var k = 0; k < N; k++) {
          var x = self.X(REL[k]), y = self.Y(sr.get(k));
          if (k) c.lineTo(x, y); else c.moveTo(x, y);
        }
      } else {
        var k0 = 0;
        for (var col = 0; col < cols; col++) {
          var k1 = col === cols - 1 ? N : sampleAt(DURATION * (col + 1) / cols);
          if (k1 <= k0) continue;
          var mn = Infinity, mx = -Infinity;
          for (var kk = k0; kk < k1; kk++) { var v = sr.get(kk); if (v < mn) mn = v; if (v > mx) mx = v; }
          var xx = self.x0 + col + 0.5;
          if (col) c.lineTo(xx, self.Y(mn)); else c.moveTo(xx, self.Y(mn));
          c.lineTo(xx, self.Y(mx));
          k0 = k1;
        }
      }
      c.stroke();
    });
    c.setLineDash([]);
    c.fillStyle = "#1d2330"; c.textAlign = "left"; c.textBaseline = "top";
    c.font = "600 11px system-ui, sans-serif";
    c.fillText(this.title + " [" + this.unit + "]", this.x0, 4);
  };
  Plot.prototype.drawCursor = function (k) {
    var c = this.fg.getContext("2d"), self = this;
    c.setTransform(this.dpr, 0, 0, this.dpr, 0, 0);
    c.clearRect(0, 0, this.w, this.h);
    var x = Math.round(this.X(REL[k])) + 0.5;
    c.strokeStyle = "#1d2330"; c.lineWidth = 1;
    c.beginPath(); c.moveTo(x, this.y0); c.lineTo(x, this.y1); c.stroke();
    c.font = "11px system-ui, sans-serif"; c.textBaseline = "top"; c.textAlign = "right";
    var tx = this.x1;
    for (var j = this.series.length - 1; j >= 0; j--) {
      var sr = this.series[j], v = sr.get(k);
      c.fillStyle = sr.color;
      c.beginPath(); c.arc(x, this.Y(v), 2.5, 0, 2 * Math.PI); c.fill();
      var label = sr.name + " " + fmt(v);
      c.fillText(label, tx, 19);
      tx -= c.measureText(label).width + 12;
    }
  };

  function makePlots() {
    var aside = document.getElementById("plots");
    var col = function (arr, stride, j) { return function (k) { return arr[stride * k + j]; }; };
    var C = ["#1f77b4", "#ff7f0e", "#2ca02c"];
    var ls = [[], [6, 3], [2, 2]];
    plots.push(new Plot(aside, "prismatic actuators q_x, q_y, q_z", "m", [
      { name: "q_x", get: col(POSE, 6, 0), color: C[0] },
      { name: "q_y", get: col(POSE, 6, 1), color: C[1], dash: ls[1] },
      { name: "q_z", get: col(POSE, 6, 2), color: C[2], dash: ls[2] }]));
    plots.push(new Plot(aside, "rotary actuators theta_1..3", "rad", [0, 1, 2].map(function (i) {
      return { name: "theta" + (i + 1), get: col(THETA, 3, i), color: C[i], dash: ls[i],
               width: 3 - i * 0.7 };
    })));
    plots.push(new Plot(aside, "forces F_x, F_y, F_z", "N", [0, 1, 2].map(function (i) {
      return { name: ["F_x", "F_y", "F_z"][i], get: col(Q, 6, i), color: C[i], dash: ls[i] };
    })));
    plots.push(new Plot(aside, "torques tau_1..3", "N m", [0, 1, 2].map(function (i) {
      return { name: "tau" + (i + 1), get: col(Q, 6, 3 + i), color: C[i], dash: ls[i],
               width: 3 - i * 0.7 };
    })));
  }

  // --- time line, margins panel, readout ---------------------------------------------------------
  var slider = document.getElementById("slider"), clock = document.getElementById("clock");
  var playBtn = document.getElementById("play"), marks = document.getElementById("marks");
  function drawMarks() {
    var r = marks.getBoundingClientRect(), dpr = window.devicePixelRatio || 1;
    marks.width = Math.max(1, Math.round(r.width * dpr)); marks.height = Math.max(1, Math.round(r.height * dpr));
    var c = marks.getContext("2d");
    c.setTransform(dpr, 0, 0, dpr, 0, 0);
    c.clearRect(0, 0, r.width, r.height);
    var pad = 8, W = r.width - 2 * pad;          // the range input's thumb inset
    if (HAS_MARGINS) {                           // the smallest margin of all items, as a strip
      for (var px = 0; px < W; px++) {
        var k = sampleAt(DURATION * px / Math.max(W - 1, 1)), m = Infinity;
        for (var key in MARGINS) if (MARGINS[key][k] < m) m = MARGINS[key][k];
        c.fillStyle = css(marginRGB(m)); c.fillRect(pad + px, 0, 1, 5);
      }
    }
    c.fillStyle = css(VIOLATION_RGB);
    VIOLATIONS.forEach(function (v) {
      v.samples.forEach(function (k) {
        c.fillRect(pad + W * REL[k] / (DURATION || 1) - 1, 4, 2, r.height - 4);
      });
    });
  }
  function marginsPanel() {
    var el = document.getElementById("margins");
    if (!HAS_MARGINS && !VIOLATIONS.length) { el.style.display = "none"; return; }
    var h = "";
    if (HAS_MARGINS) {
      h += "<b>margins</b> (1 - use / limit) at the displayed sample<table id=\"margin-table\">";
      Object.keys(MARGINS).forEach(function (item) {
        h += "<tr><td><span class=\"sw\" data-item=\"" + item + "\"></span>" + item +
          "</td><td class=\"v\" data-item=\"" + item + "\"></td></tr>";
      });
      h += "</table>";
    }
    if (VIOLATIONS.length) {
      h += "<b>violations</b> (magenta marks on the time line)<ul id=\"violations\">";
      VIOLATIONS.forEach(function (v, j) { h += "<li data-j=\"" + j + "\"></li>"; });
      h += "</ul>";
    }
    el.innerHTML = h;
    Array.prototype.forEach.call(el.querySelectorAll("li"), function (li) {
      var v = VIOLATIONS[+li.getAttribute("data-j")];
      li.textContent = v.label;
      if (v.samples.length) li.addEventListener("click", function () { api.setTime(REL[v.samples[0]]); });
    });
  }
  function updateMargins(k) {
    if (!HAS_MARGINS) return;
    Array.prototype.forEach.call(document.querySelectorAll("#margins [data-item]"), function (e) {
      var m = MARGINS[e.getAttribute("data-item")][k];
      if (e.tagName === "TD") e.textContent = m.toFixed(3);
      else e.style.background = css(marginRGB(m));
    });
  }
  var readout = document.getElementById("readout");
  function updateReadout(k) {
    var o = 6 * k, d = 180 / Math.PI;
    readout.textContent =
      "x " + POSE[o].toFixed(4) + " m   roll  " + (d * POSE[o + 3]).toFixed(2) + "\u00b0\n" +
      "y " + POSE[o + 1].toFixed(4) + " m   pitch " + (d * POSE[o + 4]).toFixed(2) + "\u00b0\n" +
      "z " + POSE[o + 2].toFixed(4) + " m   yaw   " + (d * POSE[o + 5]).toFixed(2) + "\u00b0";
  }

  // --- showing a time --------------------------------------------------------------------------
  function show(t) {
    state.time = Math.min(Math.max(t, 0), DURATION);
    var k = sampleAt(state.time);
    state.k = k;
    if (view) { view.update(k); view.render(); }
    plots.forEach(function (p) { p.drawCursor(k); });
    slider.value = String(state.time);
    clock.textContent = "t = " + state.time.toFixed(3) + " / " + DURATION.toFixed(3) + " s  #" + k;
    updateMargins(k);
    updateReadout(k);
  }
  function frame(now) {
    if (!state.playing) { state.last = null; return; }
    if (state.last !== null) {
      var t = state.time + (now - state.last) / 1000 * state.speed;
      if (t > DURATION) {
        if (state.loop && DURATION > 0) t = t % DURATION;
        else { t = DURATION; show(t); api.pause(); return; }
      }
      show(t);
    }
    state.last = now;
    requestAnimationFrame(frame);
  }

  var api = {
    duration: DURATION,
    ready: false,
    setTime: function (t) {
      t = Number(t);
      if (!isFinite(t)) throw new Error("pp3rss.setTime: t must be a finite number of seconds");
      state.last = null;
      show(t);
      return state.k;
    },
    time: function () { return state.time; },
    sample: function () { return state.k; },
    points: function () {
      var P = pointsAt(state.k), out = {};
      ["B", "M", "A1", "A2", "A3", "B1", "B2", "B3"].forEach(function (n) { out[n] = P[n].slice(); });
      return out;
    },
    play: function () {
      if (state.playing) return;
      if (!state.loop && state.time >= DURATION) show(0);
      state.playing = true; state.last = null;
      playBtn.innerHTML = "&#10074;&#10074; pause";
      requestAnimationFrame(frame);
    },
    pause: function () {
      state.playing = false; state.last = null;
      playBtn.innerHTML = "&#9654; play";
    },
    setSpeed: function (s) {
      s = Number(s);
      if (!(s > 0)) throw new Error("pp3rss.setSpeed: speed must be positive");
      state.speed = s;
    },
    bodyColors: function () {
      var out = {};
      Object.keys(BODY_ITEMS).forEach(function (b) {
        var m = HAS_MARGINS ? bodyMargin(b, state.k) : null;
        out[b] = m === null ? RGB[b.replace(/_\d$/, "")].slice() : marginRGB(m);
      });
      return out;
    },
    margins: function (k) {
      k = k === undefined ? state.k : k;
      var out = {};
      Object.keys(MARGINS).forEach(function (i) { out[i] = MARGINS[i][k]; });
      return out;
    },
    violations: VIOLATIONS,
    canvas: function () { return view ? view.canvas : null; },
    setPose: function (pose, theta) {
      var k = state.k, j;
      for (j = 0; j < 6; j++) POSE[6 * k + j] = Number(pose[j]);
      for (j = 0; j < 3; j++) THETA[3 * k + j] = Number(theta[j]);
      if (view) { view.update(k); view.render(); }
      updateReadout(k);
    }
  };
  Object.defineProperty(api, "playing", { get: function () { return state.playing; } });
  Object.defineProperty(api, "speed", { get: function () { return state.speed; } });
  window.pp3rss = api;

  // --- set up ------------------------------------------------------------------------------------
  document.getElementById("meta").textContent =
    "robot: " + DATA.robot + "  \u00b7  " + N + " samples, " + DURATION.toFixed(3) +
    " s  \u00b7  forces: " + DATA.forces_source + "  \u00b7  drag to orbit, wheel to zoom, " +
    "right-drag to pan";
  var leg = "<span class=\"sw\" style=\"background:#d62728\"></span>x" +
    "<span class=\"sw\" style=\"background:#2ca02c\"></span>y" +
    "<span class=\"sw\" style=\"background:#1f4fd6\"></span>z axes (world at the origin, " +
    "platform at M)";
  if (HAS_MARGINS) {
    leg += "<br>margin <span class=\"sw\" style=\"background:" + css(marginRGB(1)) + "\"></span>" +
      "\u2265 0.6<span class=\"sw\" style=\"background:" + css(marginRGB(0.25)) + "\"></span>0.25" +
      "<span class=\"sw\" style=\"background:" + css(marginRGB(0)) + "\"></span>0" +
      "<span class=\"sw\" style=\"background:" + css(VIOLATION_RGB) + "\"></span>violated";
  }
  document.getElementById("legend3d").innerHTML = leg;
  slider.max = String(DURATION);
  slider.addEventListener("input", function () { api.setTime(Number(slider.value)); });
  playBtn.addEventListener("click", function () { if (state.playing) api.pause(); else api.play(); });
  document.getElementById("speed").addEventListener("change", function (e) { api.setSpeed(e.target.value); });
  document.getElementById("loop").addEventListener("change", function (e) { state.loop = e.target.checked; });
  document.addEventListener("keydown", function (e) {
    if (e.code === "Space" && e.target.tagName !== "INPUT" && e.target.tagName !== "SELECT") {
      e.preventDefault(); playBtn.click();
    }
  });
  if (N === 1) {                // a still pose: no time line, no curves
    document.getElementById("plots").style.display = "none";
    Array.prototype.forEach.call(document.querySelectorAll("footer > :not(#reset)"),
      function (e) { e.style.display = "none"; });
  }
  view = make3D();
  document.getElementById("reset").addEventListener("click", function () { if (view) view.resetCamera(); });
  if (N > 1) makePlots();
  marginsPanel();
  function relayout() {
    if (view) view.resize();
    plots.forEach(function (p) { p.layout(); });
    drawMarks();
    show(state.time);
  }
  window.addEventListener("resize", relayout);
  relayout();
  api.ready = true;
})();
