/* cranesim replay page: playback, orbit camera, synchronized plot and two renderers.
 *
 * The data (replay-data JSON, written by orchestrator/reports/replay.py) holds world-frame poses per
 * frame: z is up, x forward, y port. Frames are uniform in time, so a time maps to a frame
 * index directly; poses are interpolated between frames so playback stays smooth at any
 * speed. The three.js renderer is used when the page was written with three.js inlined and
 * the browser has WebGL; otherwise a small canvas renderer draws the same scene.
 */
(function () {
  "use strict";

  const api = (window.cranesimReplay = { ready: false, errors: [], renderer: null, time: 0 });
  window.addEventListener("error", (e) => api.errors.push(String(e.message || e)));

  const D = JSON.parse(document.getElementById("replay-data").textContent);
  const T = D.t;
  const N = T.length;
  const T0 = T[0];
  const T1 = T[N - 1];
  const FPS = D.meta.fps;
  const FOV = 45; // vertical field of view (deg), the same in both renderers and in project()
  const SEA_SIZE = 500; // m, centred on the ship; the fog hides its edge
  const SKY = "#cfe0ee";
  const params = new URLSearchParams(window.location.search);

  // ------------------------------------------------------------------ sampling
  function frameAt(t) {
    if (N === 1) return [0, 0];
    const x = (t - T0) * FPS;
    if (!(x > 0)) return [0, 0];
    if (x >= N - 1) return [N - 2, 1];
    const i = Math.floor(x);
    return [i, x - i];
  }

  function vec3(arr, i, a) {
    const j = 3 * i;
    if (a === 0 || N === 1) return [arr[j], arr[j + 1], arr[j + 2]];
    return [arr[j] + a * (arr[j + 3] - arr[j]), arr[j + 1] + a * (arr[j + 4] - arr[j + 1]),
      arr[j + 2] + a * (arr[j + 5] - arr[j + 2])];
  }

  function quat(arr, i, a) { // normalised lerp, taking the short way round
    const j = 4 * i;
    const q0 = [arr[j], arr[j + 1], arr[j + 2], arr[j + 3]];
    if (a === 0 || N === 1) return normalise4(q0);
    let q1 = [arr[j + 4], arr[j + 5], arr[j + 6], arr[j + 7]];
    if (q0[0] * q1[0] + q0[1] * q1[1] + q0[2] * q1[2] + q0[3] * q1[3] < 0) q1 = q1.map((v) => -v);
    return normalise4(q0.map((v, k) => v + a * (q1[k] - v)));
  }

  function normalise4(q) {
    const n = Math.hypot(q[0], q[1], q[2], q[3]) || 1;
    return [q[0] / n, q[1] / n, q[2] / n, q[3] / n];
  }

  function scalar(arr, i, a) {
    if (!arr) return null;
    const v0 = arr[i];
    const v1 = N === 1 ? v0 : arr[i + 1];
    if (v0 === null || v1 === null) return null;
    return v0 + a * (v1 - v0);
  }

  function rotate(q, v) { // quaternion (w, x, y, z) applied to a vector
    const [w, x, y, z] = q;
    const tx = 2 * (y * v[2] - z * v[1]);
    const ty = 2 * (z * v[0] - x * v[2]);
    const tz = 2 * (x * v[1] - y * v[0]);
    return [v[0] + w * tx + (y * tz - z * ty), v[1] + w * ty + (z * tx - x * tz), v[2] + w * tz + (x * ty - y * tx)];
  }

  function quatMul(a, b) {
    return [a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
      a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
      a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
      a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]];
  }

  /** Everything drawn at time t, in world coordinates. */
  function snapshot(t) {
    const [i, a] = frameAt(t);
    const bodies = {};
    for (const name of Object.keys(D.bodies)) {
      bodies[name] = { p: vec3(D.bodies[name].p, i, a), q: quat(D.bodies[name].q, i, a) };
    }
    const cylinders = {};
    for (const name of Object.keys(D.cylinders)) {
      const c = D.cylinders[name];
      cylinders[name] = { a: vec3(c.a, i, a), b: vec3(c.b, i, a) };
    }
    return {
      t, bodies, cylinders,
      wire: { a: vec3(D.wire.a, i, a), b: vec3(D.wire.b, i, a) },
      eta: scalar(D.sea.eta, i, a) || 0,
      loadZ: scalar(D.plot.load_z, i, a), swayX: scalar(D.plot.sway_x, i, a), swayY: scalar(D.plot.sway_y, i, a),
      tension: scalar(D.plot.tension, i, a),
    };
  }

  // ------------------------------------------------------------------ sea surface
  /** Long-crested waves: the height depends on s = x cos(heading) + y sin(heading) only, so a
   * profile along s is summed over the components and the surface interpolates it. */
  function SeaField(sea) {
    const dx = Math.cos(sea.heading);
    const dy = Math.sin(sea.heading);
    const smax = 0.75 * SEA_SIZE;
    const n = 1024;
    const ds = (2 * smax) / (n - 1);
    const m = sea.omega.length;
    const cosKs = new Float32Array(m * n);
    const sinKs = new Float32Array(m * n);
    for (let c = 0; c < m; c++) {
      for (let j = 0; j < n; j++) {
        const ks = sea.k[c] * (-smax + j * ds);
        cosKs[c * n + j] = Math.cos(ks);
        sinKs[c * n + j] = Math.sin(ks);
      }
    }
    const profile = new Float32Array(n);
    let profileTime = NaN;
    function ramp(t) { // the ShipMotion unit's quintic start-up ramp
      if (!(sea.ramp_time > 0)) return 1;
      const s = Math.min(Math.max(t / sea.ramp_time, 0), 1);
      return s * s * s * (10 + s * (-15 + 6 * s));
    }
    this.update = function (t) {
      if (t === profileTime) return;
      profileTime = t;
      profile.fill(0);
      const r = ramp(t);
      for (let c = 0; c < m; c++) { // a cos(w t + phi - k s) = a (cos A cos ks + sin A sin ks)
        const A = sea.omega[c] * t + sea.phase[c];
        const ca = r * sea.amplitude[c] * Math.cos(A);
        const sa = r * sea.amplitude[c] * Math.sin(A);
        const off = c * n;
        for (let j = 0; j < n; j++) profile[j] += ca * cosKs[off + j] + sa * sinKs[off + j];
      }
    };
    this.height = function (x, y) {
      const u = (x * dx + y * dy + smax) / ds;
      const j = Math.min(Math.max(Math.floor(u), 0), n - 2);
      const f = Math.min(Math.max(u - j, 0), 1);
      return profile[j] + f * (profile[j + 1] - profile[j]);
    };
  }
  const seaField = D.sea.kind === "waves" ? new SeaField(D.sea) : null;

  // ------------------------------------------------------------------ camera
  const view = {
    target: D.view.target.slice(), distance: D.view.distance, azimuth: D.view.azimuth, elevation: D.view.elevation,
  };

  function cameraBasis(width, height) {
    const ce = Math.cos(view.elevation);
    const eye = [view.target[0] + view.distance * ce * Math.cos(view.azimuth),
      view.target[1] + view.distance * ce * Math.sin(view.azimuth),
      view.target[2] + view.distance * Math.sin(view.elevation)];
    const f = norm3(sub3(view.target, eye));
    const r = norm3(cross3(f, [0, 0, 1]));
    const u = cross3(r, f);
    const focal = (0.5 * height) / Math.tan((FOV * Math.PI) / 360);
    return { eye, f, r, u, focal, width, height };
  }

  function toCamera(b, p) {
    const d = sub3(p, b.eye);
    return [dot3(d, b.r), dot3(d, b.u), dot3(d, b.f)];
  }

  function sub3(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
  function add3(a, b) { return [a[0] + b[0], a[1] + b[1], a[2] + b[2]]; }
  function dot3(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
  function cross3(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }
  function norm3(a) { const n = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / n, a[1] / n, a[2] / n]; }

  const canvas = document.getElementById("view");

  /** Page (CSS pixel) coordinates of a world point, as both renderers draw it. */
  function project(p) {
    const rect = canvas.getBoundingClientRect();
    const b = cameraBasis(rect.width, rect.height);
    const c = toCamera(b, p);
    if (c[2] <= 0) return null;
    return [rect.left + 0.5 * rect.width + (b.focal * c[0]) / c[2], rect.top + 0.5 * rect.height - (b.focal * c[1]) / c[2]];
  }

  function rgbCss(rgba, shade, alpha) {
    const k = shade === undefined ? 1 : shade;
    const c = (v) => Math.max(0, Math.min(255, Math.round(255 * v * k)));
    return `rgba(${c(rgba[0])},${c(rgba[1])},${c(rgba[2])},${alpha === undefined ? rgba[3] : alpha})`;
  }

  const DECK_RGBA = [0.55, 0.58, 0.55, 1];
  const BARREL_RGBA = [0.5, 0.53, 0.57, 1];
  const ROD_RGBA = [0.86, 0.88, 0.9, 1];
  const WIRE_RGBA = [0.08, 0.08, 0.08, 1];
  const SEA_RGBA = [0.16, 0.42, 0.6, 0.72];
  const SEA_OPAQUE = [0.27, 0.5, 0.66, 1]; // SEA_RGBA over the sky colour
  const WIRE_RADIUS = 0.06; // drawn thicker than the real wire so it shows at a distance

  function cylinderParts(name, s) { // barrel from the lower pin, rod out to the upper pin
    const c = D.cylinders[name];
    const axis = sub3(s.b, s.a);
    const len = Math.hypot(axis[0], axis[1], axis[2]) || 1e-9;
    const dir = [axis[0] / len, axis[1] / len, axis[2] / len];
    const barrel = Math.min(0.9 * c.min_length, len);
    const rodStart = 0.4 * barrel;
    return [
      { a: s.a, b: add3(s.a, dir.map((v) => v * barrel)), r: 0.5 * c.bore + 0.04, rgba: BARREL_RGBA },
      { a: add3(s.a, dir.map((v) => v * rodStart)), b: s.b, r: 0.5 * c.rod, rgba: ROD_RGBA },
    ];
  }

  // ------------------------------------------------------------------ three.js renderer
  function ThreeView() {
    const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
    renderer.outputColorSpace = THREE.SRGBColorSpace;
    const scene = new THREE.Scene();
    scene.background = new THREE.Color(SKY);
    scene.fog = new THREE.Fog(SKY, 150, 240);
    const hemi = new THREE.HemisphereLight(0xffffff, 0x4a6a88, 1.5);
    hemi.position.set(0, 0, 1);
    scene.add(hemi);
    const sun = new THREE.DirectionalLight(0xffffff, 1.6);
    sun.position.set(-40, -60, 100);
    scene.add(sun);
    const camera = new THREE.PerspectiveCamera(FOV, 1, 0.5, 3000);
    camera.up.set(0, 0, 1);

    function color(rgba) { return new THREE.Color().setRGB(rgba[0], rgba[1], rgba[2], THREE.SRGBColorSpace); }
    function material(rgba) {
      return new THREE.MeshLambertMaterial({ color: color(rgba), transparent: rgba[3] < 1, opacity: rgba[3] });
    }

    const groups = {};
    for (const name of Object.keys(D.bodies)) {
      groups[name] = new THREE.Group();
      scene.add(groups[name]);
    }
    for (const s of D.shapes) {
      let geometry;
      let mat = material(s.rgba);
      if (s.kind === "box") {
        geometry = new THREE.BoxGeometry(2 * s.size[0], 2 * s.size[1], 2 * s.size[2]);
        if (s.name === "hull") { // the deck is the hull's top face (+z, group 4)
          const side = mat;
          mat = [side, side, side, side, material(DECK_RGBA), side];
        }
      } else if (s.kind === "cylinder") { // MuJoCo cylinders run along z, three.js ones along y
        geometry = new THREE.CylinderGeometry(s.size[0], s.size[0], 2 * s.size[1], 32).rotateX(Math.PI / 2);
      } else if (s.kind === "capsule") {
        geometry = new THREE.CapsuleGeometry(s.size[0], 2 * s.size[1], 8, 16).rotateX(Math.PI / 2);
      } else {
        geometry = new THREE.SphereGeometry(s.size[0], 24, 16);
      }
      const mesh = new THREE.Mesh(geometry, mat);
      mesh.position.set(s.pos[0], s.pos[1], s.pos[2]);
      mesh.quaternion.set(s.quat[1], s.quat[2], s.quat[3], s.quat[0]);
      (groups[s.body] || scene).add(mesh);
    }

    const unitRod = new THREE.CylinderGeometry(1, 1, 1, 16).translate(0, 0.5, 0); // y from 0 to 1
    const Y = new THREE.Vector3(0, 1, 0);
    function rodMesh(rgba) { const m = new THREE.Mesh(unitRod, material(rgba)); scene.add(m); return m; }
    function placeRod(mesh, a, b, r) {
      const d = new THREE.Vector3(b[0] - a[0], b[1] - a[1], b[2] - a[2]);
      const len = d.length();
      mesh.position.set(a[0], a[1], a[2]);
      if (len > 1e-9) mesh.quaternion.setFromUnitVectors(Y, d.divideScalar(len));
      mesh.scale.set(r, Math.max(len, 1e-6), r);
    }
    const cylMeshes = {};
    for (const name of Object.keys(D.cylinders)) cylMeshes[name] = [rodMesh(BARREL_RGBA), rodMesh(ROD_RGBA)];
    const wire = rodMesh(WIRE_RGBA);

    const seaSegments = seaField ? 128 : 1;
    const seaGeometry = new THREE.PlaneGeometry(SEA_SIZE, SEA_SIZE, seaSegments, seaSegments); // in x-y, normal +z
    const seaMesh = new THREE.Mesh(seaGeometry, new THREE.MeshLambertMaterial({
      color: color(SEA_RGBA), transparent: true, opacity: SEA_RGBA[3], side: THREE.DoubleSide,
    }));
    scene.add(seaMesh);

    this.name = "three";
    this.label = `three.js r${THREE.REVISION} (WebGL)`;
    this.draw = function (s) {
      const w = canvas.clientWidth;
      const h = canvas.clientHeight;
      renderer.setPixelRatio(window.devicePixelRatio || 1);
      renderer.setSize(w, h, false);
      for (const name of Object.keys(s.bodies)) {
        const b = s.bodies[name];
        groups[name].position.set(b.p[0], b.p[1], b.p[2]);
        groups[name].quaternion.set(b.q[1], b.q[2], b.q[3], b.q[0]);
      }
      for (const name of Object.keys(s.cylinders)) {
        cylinderParts(name, s.cylinders[name]).forEach((part, k) => placeRod(cylMeshes[name][k], part.a, part.b, part.r));
      }
      placeRod(wire, s.wire.a, s.wire.b, WIRE_RADIUS);
      if (seaField) {
        seaField.update(s.t);
        const pos = seaGeometry.attributes.position;
        for (let k = 0; k < pos.count; k++) pos.setZ(k, seaField.height(pos.getX(k), pos.getY(k)));
        pos.needsUpdate = true;
        seaGeometry.computeVertexNormals();
      } else {
        seaMesh.position.z = s.eta;
      }
      const b = cameraBasis(w, h);
      scene.fog.near = view.distance + 80; // the sea's edge fades out at any zoom
      scene.fog.far = view.distance + 220;
      camera.aspect = w / Math.max(h, 1);
      camera.position.set(b.eye[0], b.eye[1], b.eye[2]);
      camera.lookAt(view.target[0], view.target[1], view.target[2]);
      camera.updateProjectionMatrix();
      renderer.render(scene, camera);
    };
  }

  // ------------------------------------------------------------------ canvas renderer
  /** Flat-shaded convex polyhedra sorted back to front (painter's algorithm). */
  function CanvasView(reason) {
    const ctx = canvas.getContext("2d");
    const LIGHT = norm3([-0.4, -0.6, 1.0]);

    function polyhedron(s) {
      const v = [];
      const f = [];
      const sz = s.size;
      if (s.kind === "box") {
        for (const x of [-1, 1]) for (const y of [-1, 1]) for (const z of [-1, 1]) v.push([x * sz[0], y * sz[1], z * sz[2]]);
        // vertex index = 4 (x > 0) + 2 (y > 0) + (z > 0); faces wound outwards
        f.push([0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]);
      } else {
        const n = 14;
        const r = sz[0];
        const h = s.kind === "sphere" ? sz[0] : s.kind === "capsule" ? sz[1] + sz[0] : sz[1];
        for (let k = 0; k < n; k++) {
          const a = (2 * Math.PI * k) / n;
          v.push([r * Math.cos(a), r * Math.sin(a), -h], [r * Math.cos(a), r * Math.sin(a), h]);
        }
        for (let k = 0; k < n; k++) {
          const k1 = (k + 1) % n;
          f.push([2 * k, 2 * k1, 2 * k1 + 1, 2 * k + 1]);
        }
        f.push([...Array(n).keys()].map((k) => 2 * (n - 1 - k)), [...Array(n).keys()].map((k) => 2 * k + 1));
      }
      const q = [s.quat[0], s.quat[1], s.quat[2], s.quat[3]];
      const local = v.map((p) => add3(rotate(q, p), s.pos));
      const colors = f.map((face) => s.rgba);
      if (s.name === "hull") colors[5] = DECK_RGBA; // the +z face (indices 1, 5, 7, 3)
      return { body: s.body, local, faces: f, colors };
    }
    const polys = D.shapes.map(polyhedron);

    this.name = "canvas";
    this.label = `built-in canvas renderer (${reason})`;
    this.draw = function (s) {
      const dpr = window.devicePixelRatio || 1;
      const w = canvas.clientWidth;
      const h = canvas.clientHeight;
      if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
        canvas.width = Math.round(w * dpr);
        canvas.height = Math.round(h * dpr);
      }
      ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
      ctx.fillStyle = SKY;
      ctx.fillRect(0, 0, w, h);
      const b = cameraBasis(w, h);
      const near = 0.5;
      const items = [];
      const screen = (c) => [0.5 * w + (b.focal * c[0]) / c[2], 0.5 * h - (b.focal * c[1]) / c[2]];

      function addPolygon(world, rgba, cull) {
        const cam = world.map((p) => toCamera(b, p));
        if (cam.some((c) => c[2] < near)) return;
        const n = norm3(cross3(sub3(world[1], world[0]), sub3(world[2], world[0])));
        if (cull && dot3(n, sub3(b.eye, world[0])) <= 0) return;
        const shade = 0.5 + 0.5 * Math.abs(dot3(n, LIGHT));
        const depth = cam.reduce((acc, c) => acc + c[2], 0) / cam.length;
        items.push({ depth, pts: cam.map(screen), fill: rgbCss(rgba, shade) });
      }

      for (const poly of polys) {
        const pose = s.bodies[poly.body];
        const world = pose ? poly.local.map((p) => add3(rotate(pose.q, p), pose.p)) : poly.local;
        poly.faces.forEach((face, k) => addPolygon(face.map((i) => world[i]), poly.colors[k], true));
      }
      const segments = [];
      for (const name of Object.keys(s.cylinders)) segments.push(...cylinderParts(name, s.cylinders[name]));
      segments.push({ a: s.wire.a, b: s.wire.b, r: WIRE_RADIUS, rgba: WIRE_RGBA });
      for (const seg of segments) {
        const ca = toCamera(b, seg.a);
        const cb = toCamera(b, seg.b);
        if (ca[2] < near || cb[2] < near) continue;
        const depth = 0.5 * (ca[2] + cb[2]);
        items.push({ depth, line: [screen(ca), screen(cb)], width: Math.max(1, (2 * seg.r * b.focal) / depth),
          stroke: rgbCss(seg.rgba) });
      }
      // The sea goes first, opaque, and everything else over it: depth-sorting the big hull
      // faces against sea tiles cannot be right both above and below the waterline.
      const objects = items.splice(0, items.length);
      const g = 28;
      const step = SEA_SIZE / g;
      if (seaField) seaField.update(s.t);
      const height = (x, y) => (seaField ? seaField.height(x, y) : s.eta);
      for (let i = 0; i < g; i++) {
        for (let j = 0; j < g; j++) {
          const x0 = -0.5 * SEA_SIZE + i * step;
          const y0 = -0.5 * SEA_SIZE + j * step;
          const quad = [[x0, y0], [x0 + step, y0], [x0 + step, y0 + step], [x0, y0 + step]].map(([x, y]) => [x, y, height(x, y)]);
          addPolygon(quad, SEA_OPAQUE, false);
        }
      }
      items.sort((p, q) => q.depth - p.depth);
      objects.sort((p, q) => q.depth - p.depth);
      items.push(...objects);
      ctx.lineCap = "round";
      ctx.lineJoin = "round";
      for (const it of items) {
        if (it.line) {
          ctx.strokeStyle = it.stroke;
          ctx.lineWidth = it.width;
          ctx.beginPath();
          ctx.moveTo(it.line[0][0], it.line[0][1]);
          ctx.lineTo(it.line[1][0], it.line[1][1]);
          ctx.stroke();
        } else {
          ctx.fillStyle = it.fill;
          ctx.beginPath();
          it.pts.forEach((p, k) => (k ? ctx.lineTo(p[0], p[1]) : ctx.moveTo(p[0], p[1])));
          ctx.closePath();
          ctx.fill();
          ctx.strokeStyle = it.fill; // hides the hairline seams antialiasing leaves between tiles
          ctx.lineWidth = 0.6;
          ctx.stroke();
        }
      }
    };
  }

  // ------------------------------------------------------------------ choosing a renderer
  function makeView() {
    const forced = params.get("renderer");
    if (typeof THREE === "undefined") {
      return new CanvasView("three.js not bundled: run `npm ci` in the cranesim checkout, then " +
        "`cranesim view DIR --rewrite`");
    }
    if (forced === "canvas") return new CanvasView("asked for in the URL");
    try {
      return new ThreeView();
    } catch (err) { // no WebGL: the canvas renderer needs none
      console.warn("WebGL unavailable, using the canvas renderer:", err && err.message);
      return new CanvasView("WebGL is not available in this browser");
    }
  }

  // ------------------------------------------------------------------ plot
  const plot = document.getElementById("plot");
  const plotCtx = plot.getContext("2d");
  const plotBg = document.createElement("canvas");
  const PLOT = { left: 42, right: 8, top: 16, gap: 24, bottom: 18 };

  function series(arr) { return arr ? arr.map((v) => (v === null ? NaN : v)) : null; }
  const plotSeries = {
    z: series(D.plot.load_z), sx: series(D.plot.sway_x), sy: series(D.plot.sway_y),
  };

  function range(...arrays) {
    let lo = Infinity;
    let hi = -Infinity;
    for (const a of arrays) for (const v of a) if (Number.isFinite(v)) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
    if (!Number.isFinite(lo)) return [-1, 1];
    const pad = Math.max(0.08 * (hi - lo), 0.05);
    return [lo - pad, hi + pad];
  }

  function plotPanels() {
    const w = plot.width;
    const h = plot.height;
    const ph = (h - PLOT.top - PLOT.gap - PLOT.bottom) / 2;
    return [
      { y0: PLOT.top, h: ph, range: range(plotSeries.z), lines: [[plotSeries.z, "#b83a24"]], label: "payload z [m]" },
      { y0: PLOT.top + ph + PLOT.gap, h: ph, range: range(plotSeries.sx, plotSeries.sy),
        lines: [[plotSeries.sx, "#1f5fa8"], [plotSeries.sy, "#d98a00"]], label: "sway x, y [deg]" },
    ].map((p) => ({ ...p, x0: PLOT.left, w: w - PLOT.left - PLOT.right }));
  }
  const panels = plotPanels();
  const tx = (p, t) => p.x0 + (T1 > T0 ? ((t - T0) / (T1 - T0)) * p.w : 0);
  const ty = (p, v) => p.y0 + p.h - ((v - p.range[0]) / (p.range[1] - p.range[0])) * p.h;

  function drawPlotBackground() {
    plotBg.width = plot.width;
    plotBg.height = plot.height;
    const g = plotBg.getContext("2d");
    g.fillStyle = "#ffffff";
    g.fillRect(0, 0, plot.width, plot.height);
    g.font = "11px system-ui, sans-serif";
    for (const p of panels) {
      g.strokeStyle = "#c8d0d8";
      g.strokeRect(p.x0, p.y0, p.w, p.h);
      g.fillStyle = "#333";
      g.fillText(p.label, p.x0, p.y0 - 4);
      g.textAlign = "right";
      g.fillText(p.range[1].toFixed(1), p.x0 - 3, p.y0 + 9);
      g.fillText(p.range[0].toFixed(1), p.x0 - 3, p.y0 + p.h);
      g.textAlign = "left";
      for (const [values, colour] of p.lines) {
        g.strokeStyle = colour;
        g.lineWidth = 1.3;
        g.beginPath();
        let pen = false;
        for (let k = 0; k < N; k++) {
          if (!Number.isFinite(values[k])) { pen = false; continue; }
          const x = tx(p, T[k]);
          const y = ty(p, values[k]);
          if (pen) g.lineTo(x, y); else g.moveTo(x, y);
          pen = true;
        }
        g.stroke();
      }
    }
    const last = panels[panels.length - 1];
    g.fillStyle = "#333";
    g.fillText(`${T0.toFixed(1)} s`, last.x0, last.y0 + last.h + 13);
    g.textAlign = "right";
    g.fillText(`${T1.toFixed(1)} s`, last.x0 + last.w, last.y0 + last.h + 13);
    g.fillStyle = "#1f5fa8";
    g.fillText("x", last.x0 + last.w - 14, last.y0 - 4);
    g.fillStyle = "#d98a00";
    g.fillText("y", last.x0 + last.w, last.y0 - 4);
  }

  function drawPlot(s) {
    plotCtx.drawImage(plotBg, 0, 0);
    plotCtx.strokeStyle = "#222";
    plotCtx.lineWidth = 1;
    const values = [[s.loadZ], [s.swayX, s.swayY]];
    panels.forEach((p, k) => {
      const x = tx(p, s.t);
      plotCtx.beginPath();
      plotCtx.moveTo(x, p.y0);
      plotCtx.lineTo(x, p.y0 + p.h);
      plotCtx.stroke();
      values[k].forEach((v, j) => {
        if (v === null || !Number.isFinite(v)) return;
        plotCtx.fillStyle = p.lines[j][1];
        plotCtx.beginPath();
        plotCtx.arc(x, ty(p, v), 3, 0, 2 * Math.PI);
        plotCtx.fill();
      });
    });
  }

  // ------------------------------------------------------------------ playback and controls
  const state = { t: T0, playing: true, speed: 1, dirty: true, last: null };
  const ui = {
    play: document.getElementById("play"), speed: document.getElementById("speed"),
    slider: document.getElementById("slider"), clock: document.getElementById("clock"),
    readout: document.getElementById("readout"),
  };

  function fmt(v, digits, unit) { return v === null || !Number.isFinite(v) ? "-" : `${v.toFixed(digits)} ${unit}`; }

  function setTime(t) {
    state.t = Math.min(Math.max(Number(t) || 0, T0), T1);
    state.dirty = true;
  }

  function setPlaying(on) {
    state.playing = on && N > 1;
    if (state.playing && state.t >= T1) state.t = T0;
    ui.play.textContent = state.playing ? "Pause" : "Play";
    state.last = null;
  }

  let view3d = null;
  function redraw() {
    const s = snapshot(state.t);
    view3d.draw(s);
    drawPlot(s);
    ui.slider.value = String(state.t);
    ui.clock.textContent = `t = ${state.t.toFixed(2)} s / ${T1.toFixed(2)} s`;
    ui.readout.textContent = `payload z ${fmt(s.loadZ, 2, "m")} \u00b7 sway ${fmt(s.swayX, 1, "\u00b0")} / ` +
      `${fmt(s.swayY, 1, "\u00b0")} \u00b7 tension ${fmt(s.tension, 1, "kN")}`;
    api.time = state.t;
    state.dirty = false;
  }

  function tick(now) {
    if (state.playing) {
      if (state.last !== null) {
        let t = state.t + ((now - state.last) / 1000) * state.speed;
        if (t > T1) t = T0 + ((t - T0) % Math.max(T1 - T0, 1e-9)); // loop
        setTime(t);
      }
      state.last = now;
    }
    if (state.dirty) redraw();
    window.requestAnimationFrame(tick);
  }

  function bindControls() {
    ui.slider.min = String(T0);
    ui.slider.max = String(T1);
    ui.play.addEventListener("click", () => setPlaying(!state.playing));
    ui.speed.addEventListener("change", () => { state.speed = Number(ui.speed.value) || 1; });
    ui.slider.addEventListener("input", () => setTime(Number(ui.slider.value)));
    window.addEventListener("keydown", (e) => {
      if (e.target && e.target.tagName === "SELECT") return;
      if (e.code === "Space") { e.preventDefault(); setPlaying(!state.playing); }
      if (e.code === "ArrowRight") setTime(state.t + 1 / FPS);
      if (e.code === "ArrowLeft") setTime(state.t - 1 / FPS);
    });
    window.addEventListener("resize", () => { state.dirty = true; });

    let drag = null;
    canvas.addEventListener("contextmenu", (e) => e.preventDefault());
    canvas.addEventListener("pointerdown", (e) => {
      drag = { x: e.clientX, y: e.clientY, pan: e.button !== 0 || e.shiftKey };
      canvas.setPointerCapture(e.pointerId);
      canvas.classList.add("dragging");
    });
    canvas.addEventListener("pointermove", (e) => {
      if (!drag) return;
      const dx = e.clientX - drag.x;
      const dy = e.clientY - drag.y;
      drag.x = e.clientX;
      drag.y = e.clientY;
      if (drag.pan) { // move the target in the camera's screen plane
        const b = cameraBasis(canvas.clientWidth, canvas.clientHeight);
        const k = view.distance / b.focal;
        view.target = add3(view.target, add3(b.r.map((v) => -v * dx * k), b.u.map((v) => v * dy * k)));
      } else {
        view.azimuth -= dx * 0.008;
        view.elevation = Math.min(Math.max(view.elevation + dy * 0.006, -0.2), 1.5);
      }
      state.dirty = true;
    });
    const endDrag = () => { drag = null; canvas.classList.remove("dragging"); };
    canvas.addEventListener("pointerup", endDrag);
    canvas.addEventListener("pointercancel", endDrag);
    canvas.addEventListener("wheel", (e) => {
      e.preventDefault();
      view.distance = Math.min(Math.max(view.distance * Math.exp(e.deltaY * 0.001), 5), 1500);
      state.dirty = true;
    }, { passive: false });

    let plotDrag = false;
    const seekFromPlot = (e) => {
      const rect = plot.getBoundingClientRect();
      const p = panels[0];
      const x = ((e.clientX - rect.left) / rect.width) * plot.width;
      setTime(T0 + ((x - p.x0) / p.w) * (T1 - T0));
    };
    plot.addEventListener("pointerdown", (e) => { plotDrag = true; plot.setPointerCapture(e.pointerId); seekFromPlot(e); });
    plot.addEventListener("pointermove", (e) => { if (plotDrag) seekFromPlot(e); });
    plot.addEventListener("pointerup", () => { plotDrag = false; });
  }

  function describe() {
    const m = D.meta;
    document.getElementById("title").textContent = m.title;
    const status = m.status ? ` \u00b7 ${m.status}` : "";
    document.getElementById("subtitle").textContent =
      `${m.system || "run"}${status} \u00b7 ${T0.toFixed(1)}\u2013${T1.toFixed(1)} s \u00b7 ${m.frames} frames at ` +
      `${m.fps.toFixed(1)} fps \u00b7 payload ${(m.load_mass / 1000).toFixed(1)} t` + (D.sea.note ? ` \u00b7 ${D.sea.note}` : "") +
      (m.error ? ` \u00b7 error: ${m.error}` : "");
    document.getElementById("renderer").textContent = `renderer: ${view3d.label}`;
  }

  function start() {
    view3d = makeView();
    api.renderer = view3d.name;
    describe();
    drawPlotBackground();
    bindControls();
    const t = params.get("t");
    const speed = Number(params.get("speed"));
    if (speed > 0) {
      state.speed = speed;
      const option = [...ui.speed.options].find((o) => Number(o.value) === speed);
      if (option) ui.speed.value = option.value;
    }
    // a time in the URL opens paused there (a link to a moment); play=1 plays from it
    setTime(t !== null ? Number(t) : T0);
    setPlaying(t === null ? params.get("play") !== "0" : params.get("play") === "1");
    redraw();
    api.ready = true;
    document.body.dataset.ready = "1";
    window.requestAnimationFrame(tick);
  }

  api.setTime = (t) => { setTime(t); redraw(); return state.t; };
  api.play = (on) => setPlaying(on !== false);
  api.project = (p) => project(p);
  api.payloadScreen = () => project(snapshot(state.t).bodies.load.p);
  api.view = view;
  api.frames = N;

  start();
})();
