// mrpatrol replay page: decodes the embedded trace and animates it on a canvas.
// Data layout (see mrpatrol/viz/html.py): typed arrays as base64, times in integer ms.
// State for tests and the console: window.mrpatrol.
(function () {
  "use strict";
  const t0 = performance.now();
  const D = JSON.parse(document.getElementById("replay-data").textContent);
  const TYPES = { uint8: Uint8Array, uint16: Uint16Array, uint32: Uint32Array,
                  int32: Int32Array, float32: Float32Array, float64: Float64Array };

  function decode(o) {
    const bin = atob(o.b64);
    const bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    return new TYPES[o.dtype](bytes.buffer);
  }

  // ---------------------------------------------------------------- data
  const N = D.n_vertices, K = D.n_agents, Q = D.time_unit;   // Q: seconds per time tick
  const xy = decode(D.positions);                            // N*2 metres
  const edges = decode(D.edges);                             // E*2 vertex ids
  const starts = decode(D.starts);
  const legOff = decode(D.legs.offsets), legStart = decode(D.legs.start),
        legEnd = decode(D.legs.end), legFrom = decode(D.legs.from), legTo = decode(D.legs.to);
  const visOff = decode(D.visits.offsets), visTime = decode(D.visits.time);
  const seriesMean = decode(D.series.mean), seriesMax = decode(D.series.max);
  const lut = decode(D.cmap);                                 // 256*3 RGB
  const T0 = D.t_from, T1 = D.t_to, VMAX = D.vmax;

  // ---------------------------------------------------------------- open world
  // D.world (null for a run without events): robot join/fail times, edge spans, markers
  const W = D.world;
  const nEdges = edges.length / 2;
  const spans = Array.from({ length: nEdges }, () => []);     // per edge: [start, end, state, factor, colour]
  if (W) for (const e of W.edges) spans[e.edge].push([e.start, e.end === null ? Infinity : e.end,
                                                     e.state, e.factor, e.colour]);
  const changed = spans.map((s) => s.length > 0);

  function robotState(a, t) {          // "absent" before it joins, "failed" from its fail time
    if (!W) return "alive";
    if (t < W.robots.join[a]) return "absent";
    const f = W.robots.fail[a];
    return f !== null && t >= f ? "failed" : "alive";
  }

  // interference (D.interference, null without): each robot's give-way times, ringed for ring_s
  const IFR = D.interference;
  const gaveWay = Array.from({ length: D.n_agents }, () => []);
  if (IFR) IFR.times.forEach((ti, i) => { if (IFR.robots[i] < gaveWay.length) gaveWay[IFR.robots[i]].push(ti); });
  function interfering(a, t) {         // gave way to another robot within the last ring_s seconds
    const ts = gaveWay[a];
    if (!ts || !ts.length) return false;
    let lo = 0, hi = ts.length;
    while (lo < hi) { const m = (lo + hi) >> 1; if (ts[m] <= t) lo = m + 1; else hi = m; }
    return lo > 0 && t - ts[lo - 1] < IFR.ring_s;
  }

  function edgeState(j, t) {           // {state: "open" | "closed" | "slow", factor, colour}
    let out = { state: "open", factor: 1, colour: D.edge_colour };
    for (const [s, e, state, factor, col] of spans[j]) {
      if (t < s || t >= e) continue;
      if (state === "closed") return { state: "closed", factor: out.factor, colour: col };
      out = { state: "slow", factor: factor, colour: col };
    }
    return out;
  }

  // last index i in [lo, hi) with arr[i] <= x, or lo - 1
  function lastLE(arr, lo, hi, x) {
    let a = lo, b = hi;
    while (a < b) { const m = (a + b) >> 1; if (arr[m] <= x) a = m + 1; else b = m; }
    return a - 1;
  }

  function idleness(v, t) {
    const lo = visOff[v], hi = visOff[v + 1];
    const i = lastLE(visTime, lo, hi, t / Q);
    return i < lo ? t : t - visTime[i] * Q;
  }

  function robotPosition(a, t) {
    const lo = legOff[a], hi = legOff[a + 1];
    const k = lastLE(legStart, lo, hi, t / Q);
    if (k < lo) { const s = starts[a]; return [xy[2 * s], xy[2 * s + 1]]; }
    const s = legStart[k] * Q, e = legEnd[k] * Q, f = legFrom[k], g = legTo[k];
    const u = e > s ? Math.min(1, Math.max(0, (t - s) / (e - s))) : 1;
    return [xy[2 * f] + u * (xy[2 * g] - xy[2 * f]), xy[2 * f + 1] + u * (xy[2 * g + 1] - xy[2 * f + 1])];
  }

  function colour(value) {
    const i = Math.max(0, Math.min(255, Math.round(value / VMAX * 255))) * 3;
    return "rgb(" + lut[i] + "," + lut[i + 1] + "," + lut[i + 2] + ")";
  }

  function clock(t) {
    const s = Math.floor(t + 1e-9);
    const h = Math.floor(s / 3600), m = Math.floor(s % 3600 / 60), sec = s % 60;
    return h + ":" + String(m).padStart(2, "0") + ":" + String(sec).padStart(2, "0");
  }

  function timeStep(span, target) {        // whole seconds, minutes or hours
    const raw = span / target;
    for (const s of [1, 2, 5, 10, 15, 30, 60, 120, 300, 600, 900, 1800, 3600, 7200, 10800, 21600, 43200])
      if (s >= raw) return s;
    return 86400 * Math.ceil(raw / 86400);
  }

  function niceStep(span, target) {
    const raw = span / target, p = Math.pow(10, Math.floor(Math.log10(raw)));
    for (const m of [1, 2, 5, 10]) if (m * p >= raw) return m * p;
    return 10 * p;
  }

  // ---------------------------------------------------------------- page
  const $ = (id) => document.getElementById(id);
  const mapCanvas = $("map"), seriesCanvas = $("series"), cbCanvas = $("colourbar");
  const tip = $("tip"), playBtn = $("play"), slider = $("slider"), speedSel = $("speed");
  const clockEl = $("clock"), idsBox = $("show-ids");
  for (const line of D.scenario) {
    const li = document.createElement("li"); li.textContent = line; $("scenario").appendChild(li);
  }
  for (const s of D.speeds) {
    const o = document.createElement("option"); o.value = s; o.textContent = s + "\u00d7";
    if (s === D.speedup) o.selected = true;
    speedSel.appendChild(o);
  }
  slider.min = T0; slider.max = T1; slider.step = "any"; slider.value = T0;

  const state = { t: T0, playing: false, speed: D.speedup, hover: -1 };
  const [bx0, bx1, by0, by1] = D.bounds;                     // metres shown
  const M = { left: 46, right: 10, top: 10, bottom: 32 };    // canvas margins (CSS px)
  let view = null;                                           // metres -> CSS px
  let staticLayer = null;
  const floor = new Image();

  function layout() {
    const dpr = window.devicePixelRatio || 1;
    const w = mapCanvas.clientWidth;
    if (view !== null && !(w > M.left + M.right)) return;    // a transient 0-width resize: keep the last layout
    const scale = (w - M.left - M.right) / (bx1 - bx0);
    const h = Math.round(M.top + M.bottom + (by1 - by0) * scale);
    mapCanvas.style.height = h + "px";
    mapCanvas.width = Math.round(w * dpr); mapCanvas.height = Math.round(h * dpr);
    view = { scale: scale, dpr: dpr, w: w, h: h,
             x: (x) => M.left + (x - bx0) * scale, y: (y) => M.top + (by1 - y) * scale };
    const typical = D.typical_edge_m * scale;
    view.rv = Math.max(3, Math.min(9, 0.3 * typical));
    view.rr = Math.max(7, 1.5 * view.rv);
    drawStatic();
    drawColourbar(h);
  }

  function drawStatic() {
    staticLayer = document.createElement("canvas");
    staticLayer.width = mapCanvas.width; staticLayer.height = mapCanvas.height;
    const c = staticLayer.getContext("2d");
    c.scale(view.dpr, view.dpr);
    c.fillStyle = "#fff"; c.fillRect(0, 0, view.w, view.h);
    c.save();
    c.beginPath(); c.rect(M.left, M.top, view.w - M.left - M.right, view.h - M.top - M.bottom); c.clip();
    if (D.floorplan && floor.complete && floor.naturalWidth) {
      const [l, r, b, t] = D.floorplan.extent;
      // smooth when shrinking a detailed plan; keep pixels crisp when enlarging a coarse one
      c.imageSmoothingEnabled = (r - l) * view.scale * view.dpr < floor.naturalWidth;
      c.drawImage(floor, view.x(l), view.y(t), (r - l) * view.scale, (t - b) * view.scale);
    }
    c.strokeStyle = D.edge_colour; c.lineWidth = 1.4;
    c.beginPath();
    for (let e = 0; e < edges.length; e += 2) {
      if (changed[e / 2]) continue;                          // drawn per frame (drawMap)
      const a = edges[e], b = edges[e + 1];
      c.moveTo(view.x(xy[2 * a]), view.y(xy[2 * a + 1]));
      c.lineTo(view.x(xy[2 * b]), view.y(xy[2 * b + 1]));
    }
    c.stroke();
    c.restore();
    // axes in metres
    c.strokeStyle = "#333"; c.lineWidth = 1;
    c.strokeRect(M.left, M.top, view.w - M.left - M.right, view.h - M.top - M.bottom);
    c.fillStyle = "#333"; c.font = "11px system-ui, 'DejaVu Sans', sans-serif";
    const step = niceStep(bx1 - bx0, Math.max(3, Math.floor(view.w / 90)));
    c.textAlign = "center"; c.textBaseline = "top";
    for (let x = Math.ceil(bx0 / step) * step; x <= bx1; x += step) {
      const px = view.x(x);
      c.beginPath(); c.moveTo(px, view.h - M.bottom); c.lineTo(px, view.h - M.bottom + 4); c.stroke();
      c.fillText(+x.toFixed(6) + "", px, view.h - M.bottom + 5);
    }
    c.fillText("x (m)", M.left + (view.w - M.left - M.right) / 2, view.h - 13);
    c.textAlign = "right"; c.textBaseline = "middle";
    const ystep = niceStep(by1 - by0, Math.max(2, Math.floor(view.h / 60)));
    for (let y = Math.ceil(by0 / ystep) * ystep; y <= by1; y += ystep) {
      const py = view.y(y);
      c.beginPath(); c.moveTo(M.left - 4, py); c.lineTo(M.left, py); c.stroke();
      c.fillText(+y.toFixed(6) + "", M.left - 6, py);
    }
    c.save(); c.translate(11, M.top + (view.h - M.top - M.bottom) / 2); c.rotate(-Math.PI / 2);
    c.textAlign = "center"; c.fillText("y (m)", 0, 0); c.restore();
  }

  function drawColourbar(h) {
    const dpr = view.dpr, w = 78;
    cbCanvas.width = w * dpr; cbCanvas.height = h * dpr; cbCanvas.style.height = h + "px";
    const c = cbCanvas.getContext("2d");
    c.scale(dpr, dpr);
    const top = M.top, bot = h - M.bottom, x = 6, bw = 14;
    for (let i = 0; i < 256; i++) {
      const y0 = bot - (i + 1) / 256 * (bot - top);
      c.fillStyle = colour(i / 255 * VMAX); c.fillRect(x, y0, bw, (bot - top) / 256 + 0.6);
    }
    c.strokeStyle = "#333"; c.strokeRect(x, top, bw, bot - top);
    c.fillStyle = "#333"; c.font = "11px system-ui, 'DejaVu Sans', sans-serif";
    c.textAlign = "left"; c.textBaseline = "middle";
    const step = niceStep(VMAX, 5);
    for (let v = 0; v <= VMAX - 0.35 * step; v += step) {
      const y = bot - v / VMAX * (bot - top);
      c.beginPath(); c.moveTo(x + bw, y); c.lineTo(x + bw + 4, y); c.stroke();
      c.fillText(+v.toFixed(6) + "", x + bw + 6, y);
    }
    c.fillText("\u2265" + VMAX.toFixed(0), x + bw + 6, top);   // colours saturate at the top
    c.save(); c.translate(w - 8, (top + bot) / 2); c.rotate(-Math.PI / 2); c.textAlign = "center";
    c.fillText("vertex idleness (s)", 0, 0); c.restore();
  }

  function drawMap() {
    const c = mapCanvas.getContext("2d");
    c.setTransform(1, 0, 0, 1, 0, 0);
    c.drawImage(staticLayer, 0, 0);
    c.setTransform(view.dpr, 0, 0, view.dpr, 0, 0);
    const t = state.t;
    c.save();
    for (let j = 0; j < nEdges; j++) {
      if (!changed[j]) continue;
      const s = edgeState(j, t), a = edges[2 * j], b = edges[2 * j + 1];
      c.strokeStyle = s.colour; c.lineWidth = s.state === "slow" ? 3 : 1.4;
      c.setLineDash(s.state === "closed" ? [6, 4] : []);
      c.beginPath(); c.moveTo(view.x(xy[2 * a]), view.y(xy[2 * a + 1]));
      c.lineTo(view.x(xy[2 * b]), view.y(xy[2 * b + 1])); c.stroke();
    }
    c.restore();
    c.lineWidth = 0.8; c.strokeStyle = "#000";
    for (let v = 0; v < N; v++) {
      c.beginPath(); c.arc(view.x(xy[2 * v]), view.y(xy[2 * v + 1]), view.rv, 0, 2 * Math.PI);
      c.fillStyle = colour(idleness(v, t)); c.fill(); c.stroke();
    }
    if (idsBox.checked) {
      c.fillStyle = "#222"; c.font = "10px system-ui, 'DejaVu Sans', sans-serif";
      c.textAlign = "left"; c.textBaseline = "bottom";
      for (let v = 0; v < N; v++) c.fillText(String(v), view.x(xy[2 * v]) + view.rv, view.y(xy[2 * v + 1]) - view.rv);
    }
    if (state.hover >= 0) {
      const v = state.hover;
      c.lineWidth = 2.5; c.strokeStyle = "#ff7f0e";
      c.beginPath(); c.arc(view.x(xy[2 * v]), view.y(xy[2 * v + 1]), view.rv + 3, 0, 2 * Math.PI); c.stroke();
    }
    const idFont = (a) => "bold " + Math.round((a < 10 ? 1.2 : 0.95) * view.rr) +
      "px system-ui, 'DejaVu Sans', sans-serif";
    c.textAlign = "center"; c.textBaseline = "middle"; c.lineWidth = 1;
    const order = Array.from({ length: K }, (_, a) => a)
      .filter((a) => robotState(a, t) !== "absent")
      .sort((a, b) => (robotState(b, t) === "failed") - (robotState(a, t) === "failed"));
    for (const a of order) {                  // failed robots first: live ones stay on top
      c.font = idFont(a);
      const p = robotPosition(a, t), px = view.x(p[0]), py = view.y(p[1]);
      if (interfering(a, t)) {               // gave way: a thick ring around it
        c.lineWidth = 2; c.strokeStyle = "#000";
        c.beginPath(); c.arc(px, py, view.rr + 3, 0, 2 * Math.PI); c.stroke(); c.lineWidth = 1;
      }
      c.beginPath(); c.arc(px, py, view.rr, 0, 2 * Math.PI);
      c.fillStyle = robotState(a, t) === "failed" ? W.failed_colour : D.robot_colour;
      c.fill(); c.strokeStyle = "#000"; c.stroke();
      c.fillStyle = "#fff"; c.fillText(String(a), px, py + 0.5);
    }
  }

  function drawSeries() {
    const dpr = window.devicePixelRatio || 1, w = seriesCanvas.clientWidth, h = seriesCanvas.clientHeight;
    if (seriesCanvas.width !== Math.round(w * dpr)) {
      seriesCanvas.width = Math.round(w * dpr); seriesCanvas.height = Math.round(h * dpr);
    }
    const c = seriesCanvas.getContext("2d");
    c.setTransform(dpr, 0, 0, dpr, 0, 0);
    c.fillStyle = "#fff"; c.fillRect(0, 0, w, h);
    const L = 46, R = 10, T = 18, B = 24, n = seriesMax.length;
    let top = 1;
    for (let i = 0; i < n; i++) if (seriesMax[i] > top) top = seriesMax[i];
    const sx = (t) => L + (t - T0) / Math.max(T1 - T0, 1e-9) * (w - L - R);
    const sy = (v) => h - B - v / top * (h - T - B);
    c.strokeStyle = "#333"; c.lineWidth = 1; c.strokeRect(L, T, w - L - R, h - T - B);
    c.fillStyle = "#333"; c.font = "11px system-ui, 'DejaVu Sans', sans-serif";
    c.textAlign = "right"; c.textBaseline = "middle";
    const vs = niceStep(top, 4);
    for (let v = 0; v <= top; v += vs) c.fillText(+v.toFixed(6) + "", L - 5, sy(v));
    c.textAlign = "center"; c.textBaseline = "top";
    const ts = timeStep(T1 - T0, Math.max(3, Math.floor(w / 110)));
    for (let t = Math.ceil(T0 / ts) * ts; t <= T1; t += ts) {
      const px = sx(t), half = c.measureText(clock(t)).width / 2;
      c.fillText(clock(t), Math.min(Math.max(px, half + 2), w - half - 2), h - B + 4);
    }
    c.textAlign = "left";
    let lx = L + 2;
    c.fillText("idleness over time (s):", lx, 3); lx += c.measureText("idleness over time (s):").width + 14;
    for (const [label, col] of [["max over vertices", "#d95f02"], ["mean over vertices", "#1b9e77"]]) {
      c.fillStyle = col; c.fillRect(lx, 8, 18, 3); lx += 24;
      c.fillStyle = "#333"; c.fillText(label, lx, 3); lx += c.measureText(label).width + 16;
    }
    // one vertical span per pixel column keeps 21,600 samples cheap to draw
    const cols = Math.max(1, Math.floor(w - L - R));
    for (const [arr, col] of [[seriesMax, "#d95f02"], [seriesMean, "#1b9e77"]]) {
      c.strokeStyle = col; c.lineWidth = 1.2; c.beginPath();
      for (let k = 0; k < cols; k++) {
        const i0 = Math.floor(k / cols * n), i1 = Math.max(i0 + 1, Math.floor((k + 1) / cols * n));
        let lo = Infinity, hi = -Infinity;
        for (let i = i0; i < i1 && i < n; i++) { if (arr[i] < lo) lo = arr[i]; if (arr[i] > hi) hi = arr[i]; }
        if (k === 0) c.moveTo(L + k, sy(hi)); else c.lineTo(L + k, sy(hi));
        if (lo !== hi) c.lineTo(L + k, sy(lo));
      }
      c.stroke();
    }
    if (W) {                                  // the world's changes: dashed lines, labelled
      c.save(); c.setLineDash([4, 3]); c.strokeStyle = "#444"; c.lineWidth = 1;
      c.fillStyle = "#333"; c.font = "10px system-ui, 'DejaVu Sans', sans-serif";
      c.textAlign = "left"; c.textBaseline = "top";
      W.events.forEach((ev, k) => {
        if (ev.t < T0 || ev.t > T1) return;
        const px = sx(ev.t);
        c.beginPath(); c.moveTo(px, T); c.lineTo(px, h - B); c.stroke();
        c.fillText(ev.label, px + 3, T + 2 + (k % 3) * 11);
      });
      c.restore();
    }
    c.strokeStyle = "#dc2626"; c.lineWidth = 1.5;
    c.beginPath(); c.moveTo(sx(state.t), T); c.lineTo(sx(state.t), h - B); c.stroke();
  }

  function updateTip() {
    const v = state.hover;
    if (v < 0) { tip.hidden = true; return; }
    const idle = idleness(v, state.t);
    tip.textContent = "vertex " + v + ": idleness " + idle.toFixed(1) + " s (last visit " +
      clock(state.t - idle) + ")";
    tip.hidden = false;
    const px = view.x(xy[2 * v]), py = view.y(xy[2 * v + 1]);
    tip.style.left = Math.min(px + 12, view.w - tip.offsetWidth - 4) + "px";
    tip.style.top = Math.max(0, py - 34) + "px";
  }

  function render() {
    drawMap(); drawSeries(); updateTip();
    clockEl.textContent = "t = " + clock(state.t) + " / " + clock(T1);
    slider.value = state.t;
    playBtn.innerHTML = state.playing ? "&#10074;&#10074; Pause" : "&#9654; Play";
  }

  // ---------------------------------------------------------------- interaction
  let lastFrame = null;
  function tick(now) {
    if (!state.playing) { lastFrame = null; return; }
    if (lastFrame !== null) {
      state.t = Math.min(T1, state.t + (now - lastFrame) / 1000 * state.speed);
      if (state.t >= T1) state.playing = false;
    }
    lastFrame = now;
    render();
    if (state.playing) requestAnimationFrame(tick);
  }
  function setPlaying(on) {
    if (on && state.t >= T1) state.t = T0;
    state.playing = on; render();
    if (on) requestAnimationFrame(tick);
  }
  function seek(t) { state.t = Math.max(T0, Math.min(T1, t)); render(); }

  playBtn.addEventListener("click", () => setPlaying(!state.playing));
  slider.addEventListener("input", () => seek(parseFloat(slider.value)));
  speedSel.addEventListener("change", () => { state.speed = parseFloat(speedSel.value); });
  idsBox.addEventListener("change", render);
  document.addEventListener("keydown", (ev) => {
    if (ev.code === "Space" && ev.target.tagName !== "SELECT") { ev.preventDefault(); setPlaying(!state.playing); }
  });
  seriesCanvas.addEventListener("click", (ev) => {
    const r = seriesCanvas.getBoundingClientRect();
    seek(T0 + (ev.clientX - r.left - 46) / (r.width - 56) * (T1 - T0));
  });
  mapCanvas.addEventListener("mousemove", (ev) => {
    const r = mapCanvas.getBoundingClientRect(), mx = ev.clientX - r.left, my = ev.clientY - r.top;
    let best = -1, bestD = Math.max(10, view.rv + 4);
    for (let v = 0; v < N; v++) {
      const d = Math.hypot(view.x(xy[2 * v]) - mx, view.y(xy[2 * v + 1]) - my);
      if (d < bestD) { bestD = d; best = v; }
    }
    if (best !== state.hover) { state.hover = best; render(); }
  });
  mapCanvas.addEventListener("mouseleave", () => { state.hover = -1; render(); });
  window.addEventListener("resize", () => { layout(); render(); });

  // ---------------------------------------------------------------- start
  function start() {
    layout(); render();
    window.mrpatrol.ready = true;
    window.mrpatrol.loadMs = performance.now() - t0;   // decode + first draw
    window.mrpatrol.readyAt = performance.now();        // since navigation start
    document.body.dataset.ready = "1";
  }
  window.mrpatrol = {
    state: state, ready: false, data: D,
    idleness: (v) => idleness(v, state.t),
    robotPositions: () => Array.from({ length: K }, (_, a) => robotPosition(a, state.t)),
    robotStates: () => Array.from({ length: K }, (_, a) => robotState(a, state.t)),
    interfering: () => Array.from({ length: K }, (_, a) => interfering(a, state.t)),
    // the edges that ever change, in their state now: {u, v, state, factor, colour}
    edgeStates: () => changed.flatMap((ch, j) => ch ? [{ u: edges[2 * j], v: edges[2 * j + 1],
                                                          ...edgeState(j, state.t) }] : []),
    events: () => (W ? W.events : []),
    vertexClient: (v) => {
      const r = mapCanvas.getBoundingClientRect();
      return [r.left + view.x(xy[2 * v]), r.top + view.y(xy[2 * v + 1])];
    },
    play: () => setPlaying(true), pause: () => setPlaying(false), seek: seek,
  };
  if (D.floorplan) {
    floor.onload = start;
    floor.onerror = start;
    floor.src = D.floorplan.png;
  } else {
    start();
  }
})();
