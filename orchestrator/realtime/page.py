"""The live view's page (served by :class:`orchestrator.realtime.live.LiveServer` at ``/``).

One self-contained HTML document (no external scripts or styles: the machine running the
crane may have no network), kept as a Python string so it ships inside the package. Its
script connects to ``/ws`` on the same host, reconnects every second when the run is not
(yet) there, fills the numbers table from each frame and draws the crane on a canvas:
flat-shaded geoms from the scene message, posed per frame, sorted back to front.

Hooks for tests: ``body[data-state]`` is ``connecting``, ``live`` or ``ended``;
``#frames`` counts frames received; ``#sim-time`` is the simulated time; each number is in
``#v-<key>``; ``window.cranesimLive`` holds the last frame and any script errors.
"""

PAGE = r"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>cranesim live</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<style>
  :root { color-scheme: dark; }
  body { margin: 0; font: 14px/1.35 system-ui, sans-serif; background: #11161c; color: #dde4ea;
         display: grid; grid-template-columns: 1fr 340px; grid-template-rows: auto 1fr 170px; height: 100vh; }
  header { grid-column: 1 / 3; padding: 6px 12px; background: #1b232c; display: flex; gap: 18px;
           align-items: baseline; }
  header b { font-size: 15px; }
  #status { padding: 1px 8px; border-radius: 8px; background: #555; }
  body[data-state="live"] #status { background: #1f7a3a; }
  body[data-state="ended"] #status { background: #6b4d12; }
  #view { width: 100%; height: 100%; display: block; cursor: grab; }
  #view-wrap { grid-column: 1; grid-row: 2; position: relative; min-height: 0; }
  #plot-wrap { grid-column: 1; grid-row: 3; position: relative; min-height: 0; }
  #hint { position: absolute; left: 10px; bottom: 6px; color: #8a98a6; font-size: 12px; }
  aside { grid-column: 2; grid-row: 2 / 4; overflow-y: auto; background: #161d24; padding: 8px 12px; }
  table { width: 100%; border-collapse: collapse; }
  td { padding: 3px 2px; border-bottom: 1px solid #222c36; }
  td.v { text-align: right; font-variant-numeric: tabular-nums; font-weight: 600; }
  td.u { color: #8a98a6; width: 44px; padding-left: 6px; }
  #plot { width: 100%; height: 100%; display: block; background: #0d1217; }
  .legend span { margin-right: 12px; }
</style>
</head>
<body data-state="connecting">
<header>
  <b>cranesim live</b>
  <span id="status">connecting</span>
  <span>t = <span id="sim-time">-</span> s</span>
  <span>lag <span id="lag">-</span> ms</span>
  <span>RTF <span id="rtf">-</span></span>
  <span>frames <span id="frames">0</span></span>
  <span id="system" style="color:#8a98a6"></span>
</header>
<div id="view-wrap"><canvas id="view"></canvas><div id="hint">drag: orbit, wheel: zoom, double-click: reset</div></div>
<aside><table id="numbers"><tbody></tbody></table><pre id="errors" style="color:#f66"></pre></aside>
<div id="plot-wrap"><canvas id="plot"></canvas>
  <div class="legend" style="position:absolute; left:8px; top:4px; font-size:12px">
    <span style="color:#f0c04a">tip z</span><span style="color:#f06a4a">payload z</span>
    <span style="color:#4ab0f0">heave</span><span style="color:#aaa">last 30 s</span></div></div>
<script>
"use strict";
const live = window.cranesimLive = { frames: 0, frame: null, scene: null, errors: [] };
window.addEventListener("error", (e) => {
  live.errors.push(String(e.message));
  document.getElementById("errors").textContent = live.errors.join("\n");
});
const $ = (id) => document.getElementById(id);
const view = $("view"), plot = $("plot");
let scene = null, cam = null, trail = [], history = [];

function setState(state, text) { document.body.dataset.state = state; $("status").textContent = text || state; }

function buildTable(numbers) {
  const body = $("numbers").tBodies[0];
  body.textContent = "";
  for (const n of numbers) {
    const tr = body.insertRow();
    tr.insertCell().textContent = n.label;
    const v = tr.insertCell(); v.className = "v"; v.id = "v-" + n.key; v.textContent = "-";
    const u = tr.insertCell(); u.className = "u"; u.textContent = n.unit;
  }
}

function fmt(value, digits) {
  if (value === null || value === undefined) return "-";
  if (typeof value === "number") return value.toFixed(digits);
  return String(value);
}

function onFrame(f) {
  live.frames += 1; live.frame = f;
  $("frames").textContent = live.frames;
  if (f.t !== null) $("sim-time").textContent = f.t.toFixed(2);
  $("lag").textContent = f.lag_ms === null || f.lag_ms === undefined ? "-" : f.lag_ms.toFixed(2);
  $("rtf").textContent = f.rtf === null || f.rtf === undefined ? "-" : f.rtf.toFixed(2);
  if (scene) for (const n of scene.numbers) {
    const cell = $("v-" + n.key);
    if (cell) cell.textContent = fmt(f.values[n.key], n.digits);
  }
  if (f.status === "ended") setState("ended", "run ended");
  if (f.t !== null) {
    if (history.length && f.t < history[history.length - 1].t) history = [];
    history.push({ t: f.t, tip: f.values.tip_z, load: f.values.load_z, heave: f.values.heave });
    while (history.length && history[0].t < f.t - 30) history.shift();
  }
  if (f.scene) {
    trail.push(f.scene.bodies.load.slice(0, 3));
    if (trail.length > 200) trail.shift();
  }
  draw();
}

// ------------------------------------------------------------------ 3-D view
function resetCamera() {
  cam = { yaw: -2.0, pitch: 0.3, dist: 55, target: [18, -8, 8] };
}
resetCamera();
let dragging = null;
view.addEventListener("mousedown", (e) => { dragging = [e.clientX, e.clientY]; });
window.addEventListener("mouseup", () => { dragging = null; });
window.addEventListener("mousemove", (e) => {
  if (!dragging) return;
  cam.yaw -= (e.clientX - dragging[0]) * 0.008;
  cam.pitch = Math.max(-0.2, Math.min(1.5, cam.pitch + (e.clientY - dragging[1]) * 0.008));
  dragging = [e.clientX, e.clientY]; draw();
});
view.addEventListener("wheel", (e) => {
  e.preventDefault();
  cam.dist = Math.max(10, Math.min(400, cam.dist * Math.exp(e.deltaY * 0.001)));
  draw();
}, { passive: false });
view.addEventListener("dblclick", () => { resetCamera(); draw(); });

function quatMat(q) {
  let [w, x, y, z] = q; const n = Math.hypot(w, x, y, z) || 1; w /= n; x /= n; y /= n; z /= n;
  return [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
          2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
          2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)];
}
const mul = (r, v) => [r[0] * v[0] + r[1] * v[1] + r[2] * v[2], r[3] * v[0] + r[4] * v[1] + r[5] * v[2],
                       r[6] * v[0] + r[7] * v[1] + r[8] * v[2]];
const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];

// Each geom as a solid in its own frame: vertices and faces (vertex indices).
function solid(shape) {
  const s = shape.size;
  if (shape.kind === "box") {
    const v = [];
    for (let i = 0; i < 8; i++) v.push([(i & 1 ? 1 : -1) * s[0], (i & 2 ? 1 : -1) * s[1], (i & 4 ? 1 : -1) * s[2]]);
    return { v, f: [[0, 2, 6, 4], [1, 5, 7, 3], [0, 4, 5, 1], [2, 3, 7, 6], [0, 1, 3, 2], [4, 6, 7, 5]] };
  }
  const n = 14, r = s[0], h = shape.kind === "sphere" ? s[0] : s[1] + (shape.kind === "capsule" ? s[0] : 0);
  const v = [], f = [];
  for (let i = 0; i < n; i++) {
    const a = 2 * Math.PI * i / n;
    v.push([r * Math.cos(a), r * Math.sin(a), -h], [r * Math.cos(a), r * Math.sin(a), h]);
    const j = (i + 1) % n;
    f.push([2 * i, 2 * j, 2 * j + 1, 2 * i + 1]);
  }
  f.push([...Array(n).keys()].map((i) => 2 * i), [...Array(n).keys()].map((i) => 2 * i + 1));
  return { v, f };
}

function camera(w, h) {
  const cy = Math.cos(cam.yaw), sy = Math.sin(cam.yaw), cp = Math.cos(cam.pitch), sp = Math.sin(cam.pitch);
  const eye = add(cam.target, [cam.dist * cp * cy, cam.dist * cp * sy, cam.dist * sp]);
  const focal = 1.2 * Math.min(w, h);
  return {
    eye,
    project(p) {
      const x = p[0] - cam.target[0], y = p[1] - cam.target[1], z = p[2] - cam.target[2];
      const right = -sy * x + cy * y, toward = cp * (cy * x + sy * y) + sp * z;
      const up = -sp * (cy * x + sy * y) + cp * z;
      const d = Math.max(0.5, cam.dist - toward);
      return [w / 2 + focal * right / d, h / 2 - focal * up / d, d];
    },
  };
}

function draw() {
  const dpr = window.devicePixelRatio || 1;
  for (const c of [view, plot]) {
    const w = Math.round(c.clientWidth * dpr), h = Math.round(c.clientHeight * dpr);
    if (c.width !== w || c.height !== h) { c.width = w; c.height = h; }
  }
  drawView(); drawPlot();
}

function drawView() {
  const ctx = view.getContext("2d"), w = view.width, h = view.height;
  ctx.fillStyle = "#1a2633"; ctx.fillRect(0, 0, w, h);
  const f = live.frame;
  if (!scene || !scene.shapes) {
    ctx.fillStyle = "#8a98a6"; ctx.font = "16px system-ui";
    ctx.fillText(scene ? "no crane in this system: numbers only" : "waiting for the run ...", 20, 30);
    return;
  }
  if (!f || !f.scene) return;
  const c = camera(w, h), light = [0.3, 0.5, 0.8];
  // The sea: a square around the crane at the sea surface, drawn first (the background).
  const seaZ = f.scene.sea, R = 120;
  const sea = [[-R, -R], [R, -R], [R, R], [-R, R]].map(([x, y]) => c.project([x + 8, y - 4, seaZ]));
  ctx.fillStyle = "rgba(30, 80, 130, 0.85)"; ctx.beginPath();
  sea.forEach((p, i) => (i ? ctx.lineTo(p[0], p[1]) : ctx.moveTo(p[0], p[1]))); ctx.closePath(); ctx.fill();
  const polys = [];
  for (const shape of scene.shapes) {
    const pose = f.scene.bodies[shape.body];
    if (!pose) continue;
    const pb = pose.slice(0, 3), rb = pose.slice(3), rg = quatMat(shape.quat);
    const sol = shape._solid || (shape._solid = solid(shape));
    const world = sol.v.map((v) => add(pb, mul(rb, add(shape.pos, mul(rg, v)))));
    const centre = world.reduce((a, p) => add(a, p), [0, 0, 0]).map((x) => x / world.length);
    for (const face of sol.f) {
      const pts = face.map((i) => world[i]);
      const mid = pts.reduce((a, p) => add(a, p), [0, 0, 0]).map((x) => x / pts.length);
      let n = cross(sub(pts[1], pts[0]), sub(pts[2], pts[0]));
      if (dot(n, sub(mid, centre)) < 0) n = n.map((x) => -x);
      if (dot(n, sub(c.eye, mid)) <= 0) continue;  // faces away from the camera
      const len = Math.hypot(...n) || 1;
      const shade = 0.35 + 0.65 * Math.abs(dot(n, light)) / (len * Math.hypot(...light));
      const scr = pts.map((p) => c.project(p));
      polys.push({ scr, depth: scr.reduce((a, p) => a + p[2], 0) / scr.length, rgba: shape.rgba, shade });
    }
  }
  polys.sort((a, b) => b.depth - a.depth);
  for (const p of polys) {
    const [r, g, b] = p.rgba.map((x) => Math.round(255 * Math.min(1, x * p.shade)));
    ctx.fillStyle = `rgb(${r},${g},${b})`; ctx.beginPath();
    p.scr.forEach((q, i) => (i ? ctx.lineTo(q[0], q[1]) : ctx.moveTo(q[0], q[1]))); ctx.closePath(); ctx.fill();
    ctx.strokeStyle = "rgba(0,0,0,0.25)"; ctx.lineWidth = 1; ctx.stroke();
  }
  const line = (a, b, colour, width) => {
    const p = c.project(a), q = c.project(b);
    ctx.strokeStyle = colour; ctx.lineWidth = width;
    ctx.beginPath(); ctx.moveTo(p[0], p[1]); ctx.lineTo(q[0], q[1]); ctx.stroke();
  };
  for (const [a, b] of f.scene.cylinders) line(a, b, "#c8ccd0", 5);
  line(f.scene.tip, f.scene.hook, "#e8e8e8", 1.5);
  if (trail.length > 1) {
    ctx.strokeStyle = "rgba(240, 106, 74, 0.8)"; ctx.lineWidth = 1.5; ctx.beginPath();
    trail.forEach((p, i) => { const q = c.project(p); i ? ctx.lineTo(q[0], q[1]) : ctx.moveTo(q[0], q[1]); });
    ctx.stroke();
  }
}

function drawPlot() {
  const ctx = plot.getContext("2d"), w = plot.width, h = plot.height;
  ctx.fillStyle = "#0d1217"; ctx.fillRect(0, 0, w, h);
  if (history.length < 2) return;
  const t1 = history[history.length - 1].t, t0 = t1 - 30;
  const series = [["tip", "#f0c04a"], ["load", "#f06a4a"], ["heave", "#4ab0f0"]];
  let lo = Infinity, hi = -Infinity;
  for (const s of history) {
    for (const [k] of series) if (typeof s[k] === "number") { lo = Math.min(lo, s[k]); hi = Math.max(hi, s[k]); }
  }
  if (!isFinite(lo)) return;
  const pad = Math.max(0.5, 0.1 * (hi - lo)); lo -= pad; hi += pad;
  const X = (t) => (t - t0) / 30 * w, Y = (v) => h - (v - lo) / (hi - lo) * (h - 20) - 4;
  ctx.strokeStyle = "#26313c"; ctx.fillStyle = "#6d7a86"; ctx.font = "11px system-ui";
  for (let k = 0; k <= 4; k++) {
    const v = lo + (hi - lo) * k / 4; ctx.beginPath(); ctx.moveTo(0, Y(v)); ctx.lineTo(w, Y(v)); ctx.stroke();
    ctx.fillText(v.toFixed(1) + " m", w - 50, Y(v) - 2);
  }
  for (const [k, colour] of series) {
    ctx.strokeStyle = colour; ctx.lineWidth = 1.5; ctx.beginPath(); let started = false;
    for (const s of history) {
      if (typeof s[k] !== "number") continue;
      started ? ctx.lineTo(X(s.t), Y(s[k])) : ctx.moveTo(X(s.t), Y(s[k])); started = true;
    }
    ctx.stroke();
  }
}
window.addEventListener("resize", draw);

// ------------------------------------------------------------------ connection
function connect() {
  const scheme = location.protocol === "https:" ? "wss://" : "ws://";
  const ws = new WebSocket(scheme + location.host + "/ws" + location.search);  // the search holds a token
  ws.onopen = () => setState("live", "live");
  ws.onmessage = (e) => {
    const msg = JSON.parse(e.data);
    if (msg.type === "scene") {
      scene = live.scene = msg; trail = []; history = [];
      buildTable(msg.numbers);
      $("system").textContent = (msg.system || "") + (msg.rtf ? "  (paced at RTF " + msg.rtf + ")" : "");
      setState("live", "live");
    } else if (msg.type === "frame") onFrame(msg);
  };
  ws.onclose = () => {
    if (document.body.dataset.state !== "ended") setState("connecting", "waiting for a run");
    setTimeout(connect, 1000);
  };
}
draw();
connect();
</script>
</body>
</html>
"""
