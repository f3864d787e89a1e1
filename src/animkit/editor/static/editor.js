// animkit editor: the page add-on (see animkit/editor/page.py).  Loaded before viser's own script.
//
// * the 3D view's antialiasing (off on software WebGL by default, see below), and viser's empty background
//   quad left out of every frame (it draws nothing without a background image);
// * keyboard shortcuts a Blender user tries first (captured before viser's camera keys);
// * a warning when the tab closes with unsaved changes (beforeunload);
// * a graph editor (the selected bone's curves: keys and tangent handles drag) and a dope sheet (every bone's
//   keys: select, move, copy, paste, delete) in a panel along the bottom of the page.
//
// The server publishes its state as JSON in hidden elements [data-animkit=anim|doc]; commands go back through a
// hidden text widget of viser's (label "animkit-bridge"), resent until the server acknowledges them.
(() => {
  "use strict";
  if (window.animkit) return;
  const CONFIG = window.animkitConfig || {};

  // ------------------------------------------------------------------ the 3D view's WebGL context
  // Multisampling costs a software rasteriser (SwiftShader, llvmpipe: no GPU) a large share of every frame.
  // antialias "auto" turns it off there only (a real GPU keeps it); "on" / "off" force it.  viser asks for its
  // context after this script ran, so the choice is made in getContext.
  const glInfo = {antialias: null, renderer: null, software: null};
  const SOFTWARE = /swiftshader|llvmpipe|softpipe|software|microsoft basic render/i;
  function probeRenderer(orig) {
    try {
      const gl = orig.call(document.createElement("canvas"), "webgl");
      if (!gl) return "";
      const ext = gl.getExtension("WEBGL_debug_renderer_info");
      const name = String(gl.getParameter(ext ? ext.UNMASKED_RENDERER_WEBGL : gl.RENDERER) || "");
      const lose = gl.getExtension("WEBGL_lose_context");
      if (lose) lose.loseContext();
      return name;
    } catch (e) {
      return "";
    }
  }
  const origGetContext = HTMLCanvasElement.prototype.getContext;
  HTMLCanvasElement.prototype.getContext = function (kind, options) {
    if (kind === "webgl2" || kind === "webgl") {
      const want = CONFIG.antialias || "auto";
      if (glInfo.software === null) {  // (the server's shading "auto" follows it too)
        glInfo.renderer = probeRenderer(origGetContext);
        glInfo.software = SOFTWARE.test(glInfo.renderer);
      }
      const aa = want === "on" ? true : want === "off" ? false : !glInfo.software;
      if (!aa) options = Object.assign({}, options || {}, {antialias: false});
      glInfo.antialias = options && options.antialias === false ? false : true;
    }
    return origGetContext.call(this, kind, options);
  };

  const BRIDGE_LABEL = "animkit-bridge";
  const TAB = Math.random().toString(36).slice(2, 10) + Date.now().toString(36);
  const ak = (window.animkit = {
    tab: TAB, anim: null, doc: null, pending: [], nextId: 1, sent: 0,
    view: "graph", shown: true, units: "frames", keySel: [], graphKey: null, hidden: {},
    commands: [],  // every command queued: [id, name, args] (tests read it)
    gl: glInfo, config: CONFIG,
  });

  // ------------------------------------------------------------------ state published by the server
  function readState() {
    for (const el of document.querySelectorAll("[data-animkit]")) {
      const kind = el.getAttribute("data-animkit");
      const text = el.textContent;
      if (ak["_" + kind] === text) continue;
      ak["_" + kind] = text;
      try {
        ak[kind] = JSON.parse(text);
      } catch (e) {
        continue;
      }
      if (kind === "anim") {
        const ack = (ak.anim.acks || {})[TAB] || 0;
        ak.pending = ak.pending.filter((c) => c[0] > ack);
      }
      if (kind === "doc") {
        const rows = new Set((ak.doc.rows || []).map((r) => r.id));
        ak.keySel = ak.keySel.filter((k) => rows.has(k[0]));
      }
      drawSoon();
    }
    hideBridge();
  }
  // state updates (every frame during playback) redraw the panel once per animation frame at most
  let drawQueued = false;
  function drawSoon() {
    if (drawQueued) return;
    drawQueued = true;
    requestAnimationFrame(() => { drawQueued = false; draw(); });
  }

  // ------------------------------------------------------------------ the bridge
  let bridgeEl = null;
  function bridge() {
    if (bridgeEl && bridgeEl.isConnected) return bridgeEl;
    bridgeEl = null;
    for (const lab of document.querySelectorAll("label")) {
      if (lab.textContent !== BRIDGE_LABEL) continue;
      let row = lab;
      while (row && !row.querySelector("input")) row = row.parentElement;
      if (row) bridgeEl = row.querySelector("input");
      break;
    }
    return bridgeEl;
  }
  function hideBridge() {
    const input = bridge();
    if (!input) return;
    let box = input;
    for (let i = 0; i < 12 && box.parentElement; i++) {
      if (box.querySelector("label")) break;
      box = box.parentElement;
    }
    const outer = box.parentElement || box;
    if (outer.style.display !== "none") outer.style.display = "none";
  }
  function send(name, args, coalesce) {
    if (coalesce) {  // a drag: only its latest update matters (still in order with the rest)
      const last = ak.pending[ak.pending.length - 1];
      if (last && last[1] === name && last[3] === coalesce && last[0] > ak.sent) {
        last[2] = args || {};
        flushSoon();
        return;
      }
    }
    const cmd = [ak.nextId++, name, args || {}, coalesce || null];
    ak.pending.push(cmd);
    ak.commands.push(cmd);
    if (ak.commands.length > 500) ak.commands.splice(0, 100);
    flushSoon();
  }
  ak.send = send;
  let flushTimer = null;
  let lastFlush = 0;
  function flushSoon() {
    if (flushTimer !== null) return;
    const wait = Math.max(0, 60 - (performance.now() - lastFlush));
    flushTimer = setTimeout(flush, wait);
  }
  function flush() {
    flushTimer = null;
    if (!ak.pending.length) return;
    const input = bridge();
    if (!input) {
      flushTimer = setTimeout(flush, 200);
      return;
    }
    lastFlush = performance.now();
    const text = JSON.stringify({tab: TAB, cmds: ak.pending.map((c) => [c[0], c[1], c[2]])});
    const setter = Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, "value").set;
    setter.call(input, text);
    input.dispatchEvent(new Event("input", {bubbles: true}));
    ak.sent = ak.pending[ak.pending.length - 1][0];
    // viser may drop an update that follows another within 50 ms: resend until acknowledged
    setTimeout(() => { if (ak.pending.length) flushSoon(); }, 250);
  }

  // ------------------------------------------------------------------ viser's background quad
  // viser draws a screen-filling quad for a background image on every frame, also when there is none: its
  // fragment shader then discards every pixel (uniform "enabled" false), so the draw changes nothing, but a
  // software rasteriser still runs the shader for each of the canvas's pixels (a third of a frame here).  The
  // draw is skipped while "enabled" is false: the picture is the same.  (Found by its fragment shader.)
  const bgPrograms = new WeakSet();
  const bgEnabledLoc = new WeakMap();  // uniform location -> its program
  const bgEnabled = new WeakMap();  // program -> the value of "enabled"
  const glStats = (ak.glStats = {backgroundSkipped: 0});
  let glProgram = null;
  function isBackground(gl, prog) {
    try {
      for (const sh of gl.getAttachedShaders(prog) || []) {
        const src = gl.getShaderSource(sh) || "";
        if (src.includes("readDepth(sampler2D depthMap") && src.includes("uniform bool enabled")) return true;
      }
    } catch (e) {
      return false;
    }
    return false;
  }
  for (const Ctx of [window.WebGL2RenderingContext, window.WebGLRenderingContext]) {
    if (!Ctx) continue;
    const P = Ctx.prototype;
    const link = P.linkProgram, loc = P.getUniformLocation, use = P.useProgram, u1i = P.uniform1i;
    P.linkProgram = function (prog) {
      if (prog && isBackground(this, prog)) bgPrograms.add(prog);
      return link.call(this, prog);
    };
    P.getUniformLocation = function (prog, name) {
      const l = loc.call(this, prog, name);
      if (l && name === "enabled" && bgPrograms.has(prog)) bgEnabledLoc.set(l, prog);
      return l;
    };
    P.useProgram = function (prog) {
      glProgram = prog;
      return use.call(this, prog);
    };
    P.uniform1i = function (l, v) {
      const prog = l && bgEnabledLoc.get(l);
      if (prog) bgEnabled.set(prog, !!v);
      return u1i.call(this, l, v);
    };
    for (const f of ["drawElements", "drawArrays"]) {
      const draw = P[f];
      P[f] = function (...a) {
        if (held()) return undefined;
        if (glProgram && bgPrograms.has(glProgram) && !bgEnabled.get(glProgram)) {
          glStats.backgroundSkipped++;
          return undefined;
        }
        return draw.apply(this, a);
      };
    }
    for (const f of ["clear", "drawElementsInstanced", "drawArraysInstanced", "drawRangeElements"]) {
      const orig = P[f];
      if (!orig) continue;
      P[f] = function (...a) {
        if (held()) return undefined;
        return orig.apply(this, a);
      };
    }
  }

  // ------------------------------------------------------------------ no stale frame while an answer is on its way
  // A value sent from a GUI slider comes back from the server as a new pose within a few milliseconds, but the
  // animation frame in which the slider moved would redraw the 3D view unchanged (viser renders for 250 ms after
  // each change): on software WebGL that frame takes ~20 ms, and the answer waits behind it.  So the view's draws
  // are left out (the canvas keeps its picture) from a slider's input until the next message batch from the
  // server arrives, for at most HOLD_MS.  The choice is made once per task, so a frame is drawn whole or not at all.
  const HOLD_MS = 50;
  const hold = (ak.hold = {until: 0, frames: 0});
  let heldNow = null;
  function held() {
    if (heldNow === null) {
      heldNow = performance.now() < hold.until;
      if (heldNow) hold.frames++;
      queueMicrotask(() => { heldNow = null; });
    }
    return heldNow;
  }
  function holdView() { hold.until = performance.now() + HOLD_MS; }
  function releaseView() { hold.until = 0; }
  function onSlider(e) {
    const t = e.target;
    if (t && t.closest && t.closest("[role=slider], .mantine-Slider-root")) holdView();
  }
  for (const type of ["pointerdown", "pointermove"]) {
    window.addEventListener(type, (e) => { if (e.buttons) onSlider(e); }, true);
  }
  window.addEventListener("keydown", onSlider, true);
  const OrigWorker = window.Worker;
  if (OrigWorker) {
    window.Worker = class extends OrigWorker {
      constructor(...a) {
        super(...a);
        this.addEventListener("message", releaseView);
      }
    };
  }

  // ------------------------------------------------------------------ keyboard
  function typing(t) {
    const tag = t && t.tagName;
    return tag === "INPUT" || tag === "TEXTAREA" || tag === "SELECT" || (t && t.isContentEditable);
  }
  window.addEventListener("keydown", (e) => {
    if (typing(e.target)) return;
    const ctrl = e.ctrlKey || e.metaKey;
    const k = e.key;
    let cmd = null;
    let args = {};
    if (ctrl && (k === "z" || k === "Z")) cmd = e.shiftKey ? "redo" : "undo";
    else if (ctrl && (k === "y" || k === "Y")) cmd = "redo";
    else if (ctrl && (k === "c" || k === "C")) {
      if (ak.keySel.length) { cmd = "copy_keys"; args = {items: ak.keySel}; } else cmd = "copy_pose";
    } else if (ctrl && (k === "v" || k === "V")) {
      if (e.shiftKey) { cmd = "paste_pose"; args = {mirror: true}; }
      else cmd = "paste";
    } else if (ctrl) return;
    else if (e.altKey && (k === "i" || k === "I" || e.code === "KeyI")) cmd = "clear_key";
    else if (e.altKey) return;
    else if (k === "i" || k === "I") cmd = "key";
    else if (k === " ") cmd = "play";
    else if (k === "ArrowRight") { cmd = "step"; args = {n: e.shiftKey ? "end" : 1}; }
    else if (k === "ArrowLeft") { cmd = "step"; args = {n: e.shiftKey ? "start" : -1}; }
    else if (k === "ArrowUp") { cmd = "jump"; args = {to: "next"}; }
    else if (k === "ArrowDown") { cmd = "jump"; args = {to: "previous"}; }
    else if (k === "r" || k === "R") { cmd = "gizmo"; args = {mode: "rotate"}; }
    else if (k === "g" || k === "G") { cmd = "gizmo"; args = {mode: "translate"}; }
    else if (k === "Escape") { cmd = "gizmo"; args = {mode: "none"}; }
    else if (k === "Home" || k === "f" || k === "F") cmd = "frame_view";
    else if ((k === "Delete" || k === "x" || k === "X") && (ak.keySel.length || ak.graphKey)) {
      cmd = "delete_keys";
      args = {items: ak.keySel.length ? ak.keySel : [[ak.doc.bone, ak.graphKey.frame]]};
      ak.keySel = []; ak.graphKey = null;
    }
    else return;
    e.preventDefault();
    e.stopImmediatePropagation();
    if (!e.repeat || cmd === "step") send(cmd, args);
  }, true);
  window.addEventListener("keyup", (e) => {
    if (typing(e.target)) return;
    if (["ArrowLeft", "ArrowRight", "ArrowUp", "ArrowDown", " "].includes(e.key)) e.stopImmediatePropagation();
  }, true);

  // ------------------------------------------------------------------ unsaved changes
  window.addEventListener("beforeunload", (e) => {
    if (ak.anim && ak.anim.dirty) {
      e.preventDefault();
      e.returnValue = "";
      return "";
    }
  });

  // ------------------------------------------------------------------ the bottom panel
  const H = 250;
  let panel, canvas, ctx, bar;
  function button(text, title, fn) {
    const b = document.createElement("button");
    b.textContent = text;
    b.title = title;
    b.dataset.animkit = text;
    b.style.cssText = "font:12px sans-serif;margin-right:4px;padding:1px 6px;border:1px solid #bbb;" +
      "border-radius:3px;background:#fff;cursor:pointer";
    b.addEventListener("click", (e) => { e.stopPropagation(); fn(); draw(); });
    bar.appendChild(b);
    return b;
  }
  function build() {
    panel = document.createElement("div");
    panel.id = "animkit-panel";
    panel.style.cssText = "position:fixed;left:0;bottom:0;height:" + H + "px;z-index:20;background:rgba(255,255," +
      "255,0.94);border-top:1px solid #ccc;border-right:1px solid #ccc;font:12px sans-serif;user-select:none";
    bar = document.createElement("div");
    bar.style.cssText = "height:22px;padding:2px 4px;display:flex;align-items:center";
    panel.appendChild(bar);
    button("Graph", "Graph editor: the selected bone's curves", () => { ak.view = "graph"; ak.shown = true; });
    button("Dope sheet", "Keys of every bone and property", () => { ak.view = "dope"; ak.shown = true; });
    button("Frames / s", "x axis in frames or seconds", () => { ak.units = ak.units === "frames" ? "seconds" : "frames"; });
    button("Fit", "Fit the curves", () => { fitY = null; });
    button("Hide", "Hide / show this panel", () => { ak.shown = !ak.shown; });
    const info = document.createElement("span");
    info.id = "animkit-info";
    info.style.cssText = "margin-left:8px;color:#555;white-space:nowrap;overflow:hidden";
    bar.appendChild(info);
    canvas = document.createElement("canvas");
    canvas.id = "animkit-canvas";
    canvas.style.cssText = "display:block";
    panel.appendChild(canvas);
    ctx = canvas.getContext("2d");
    document.body.appendChild(panel);
    canvas.addEventListener("mousedown", onDown);
    window.addEventListener("mousemove", onMove, true);
    window.addEventListener("mouseup", onUp, true);
    canvas.addEventListener("wheel", (e) => { e.preventDefault(); e.stopPropagation(); zoom(e); }, {passive: false});
    canvas.addEventListener("dblclick", (e) => { e.stopPropagation(); fitY = null; draw(); });
    window.addEventListener("resize", () => { sizeCache = null; draw(); });
  }

  // geometry of the drawing area
  const L = 46, R = 10, T = 8, B = 20, LABELS = 110;
  let fitY = null;  // [lo, hi] of the graph's value axis, null: fit
  // The panel leaves viser's control panel uncovered.  Finding that panel scans the page's text, so the element
  // is remembered while it stays in the page, and the size is measured at most every 100 ms (and on resize).
  let sidePanel = null;
  let sizeCache = null;
  function findSidePanel() {
    if (sidePanel && sidePanel.isConnected) return sidePanel;
    sidePanel = null;
    for (const el of document.querySelectorAll("div")) {
      if (el.textContent && el.textContent.startsWith("animkit editor") && el.getBoundingClientRect().width > 200) {
        sidePanel = el;
        break;
      }
    }
    return sidePanel;
  }
  function size() {
    if (sizeCache && performance.now() - sizeCache.at < 100) return sizeCache;
    const el = findSidePanel();
    let right = el ? window.innerWidth - el.getBoundingClientRect().left : 0;
    right = Math.min(Math.max(right, 0), window.innerWidth * 0.6);
    sizeCache = {w: Math.max(200, window.innerWidth - right - 8), h: H - 26, at: performance.now()};
    return sizeCache;
  }
  // The server frames the figure in the part of the 3D view the panels leave uncovered: it is told the view's
  // size and the panels' extent whenever they change (the first report frames this tab's view).
  let insetsSent = null;
  let rendererSent = false;
  function reportInsets(bottom) {
    if (!rendererSent && glInfo.software !== null) {  // the mesh's shading follows a software renderer
      rendererSent = true;
      send("renderer", {software: glInfo.software, name: glInfo.renderer || ""});
    }
    const el = findSidePanel();
    const right = el ? Math.max(0, window.innerWidth - el.getBoundingClientRect().left) : 0;
    const now = {width: window.innerWidth, height: window.innerHeight, right: Math.round(right), bottom: bottom};
    if (insetsSent && ["width", "height", "right", "bottom"].every((k) => Math.abs(insetsSent[k] - now[k]) < 2)) return;
    insetsSent = now;
    send("view_insets", now, "insets");
  }
  function xRange() {
    const d = ak.doc;
    return [d.start, Math.max(d.end, d.start + 1)];
  }
  function xOf(f, w, left) {
    const [a, b] = xRange();
    return left + (f - a) / (b - a) * (w - left - R);
  }
  function fOf(x, w, left) {
    const [a, b] = xRange();
    return a + (x - left) / (w - left - R) * (b - a);
  }
  function yRange() {
    if (fitY) return fitY;
    let lo = Infinity, hi = -Infinity;
    for (const c of ak.doc.comps || []) {
      if (ak.hidden[c.name]) continue;
      for (const v of c.samples) { if (v < lo) lo = v; if (v > hi) hi = v; }
      for (const k of c.keys) { if (k[1] < lo) lo = k[1]; if (k[1] > hi) hi = k[1]; }
    }
    if (!isFinite(lo)) { lo = -1; hi = 1; }
    if (hi - lo < 1e-3) { lo -= 0.5; hi += 0.5; }
    const pad = 0.08 * (hi - lo);
    return [lo - pad, hi + pad];
  }
  function yOf(v, h) { const [a, b] = yRange(); return T + (1 - (v - a) / (b - a)) * (h - T - B); }
  function vOf(y, h) { const [a, b] = yRange(); return a + (1 - (y - T) / (h - T - B)) * (b - a); }
  function label(f) {
    return ak.units === "frames" ? String(Math.round(f)) : (f / ak.doc.fps).toFixed(2) + "s";
  }
  function ticks(a, b, n) {
    const raw = (b - a) / n;
    const mag = Math.pow(10, Math.floor(Math.log10(raw)));
    const step = [1, 2, 5, 10].map((s) => s * mag).find((s) => s >= raw) || raw;
    const out = [];
    for (let v = Math.ceil(a / step) * step; v <= b + 1e-9; v += step) out.push(v);
    return out;
  }

  function draw() {
    if (!panel) { if (document.body) build(); else return; }
    panel.style.display = ak.doc ? "block" : "none";
    if (!ak.doc) return;
    const {w, h} = size();
    panel.style.width = w + "px";
    canvas.style.display = ak.shown ? "block" : "none";
    panel.style.height = (ak.shown ? H : 26) + "px";
    const info = document.getElementById("animkit-info");
    const d = ak.doc;
    const frame = ak.anim ? ak.anim.frame : d.start;
    if (info) info.textContent = ak.view === "graph"
      ? `${d.bone} - ${d.kind}${d.tangents ? " (drag keys and tangent handles)" : " (drag keys)"} - frame ${frame}`
      : `dope sheet - ${ak.keySel.length} selected (drag to move, Ctrl+C / Ctrl+V, Delete) - frame ${frame}`;
    reportInsets(ak.shown ? H : 26);
    if (!ak.shown) return;
    if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
    ctx.clearRect(0, 0, w, h);
    ctx.font = "11px sans-serif";
    if (ak.view === "graph") drawGraph(w, h, frame); else drawDope(w, h, frame);
  }

  function drawAxis(w, h, left, frame) {
    const [a, b] = xRange();
    ctx.strokeStyle = "#e4e4e4";
    ctx.fillStyle = "#666";
    ctx.textAlign = "center";
    const unit = ak.units === "frames" ? 1 : ak.doc.fps;
    for (const t of ticks(a / unit, b / unit, Math.max(2, (w - left) / 70))) {
      const x = xOf(t * unit, w, left);
      ctx.beginPath(); ctx.moveTo(x, T); ctx.lineTo(x, h - B); ctx.stroke();
      ctx.fillText(ak.units === "frames" ? String(Math.round(t)) : t.toFixed(2) + "s", x, h - 6);
    }
    const x = xOf(frame, w, left);
    ctx.strokeStyle = "#3a7bd5";
    ctx.lineWidth = 2;
    ctx.beginPath(); ctx.moveTo(x, T); ctx.lineTo(x, h - B); ctx.stroke();
    ctx.lineWidth = 1;
  }

  function handlePoints(c, k, w, h) {
    // where a key's tangent handles are drawn: Bezier control points a third of the neighbouring segment
    // away (Blender); Hermite: a fixed screen length along the tangent
    const d = ak.doc;
    const i = c.keys.indexOf(k);
    const out = [];
    for (const side of ["in", "out"]) {
      const slope = side === "in" ? k[2] : k[3];
      let df;
      if (d.bezier) {
        const nb = side === "in" ? c.keys[i - 1] : c.keys[i + 1];
        df = nb ? (nb[0] - k[0]) / 3 : (side === "in" ? -4 : 4);
      } else {
        const px = 40 / Math.max(1e-9, (w - L - R) / (xRange()[1] - xRange()[0]));
        df = side === "in" ? -px : px;
      }
      out.push({side, f: k[0] + df, v: k[1] + slope * df});
    }
    return out;
  }

  function drawGraph(w, h, frame) {
    const d = ak.doc;
    drawAxis(w, h, L, frame);
    const [lo, hi] = yRange();
    ctx.textAlign = "right";
    ctx.fillStyle = "#666";
    for (const v of ticks(lo, hi, 4)) {
      const y = yOf(v, h);
      ctx.strokeStyle = "#eee";
      ctx.beginPath(); ctx.moveTo(L, y); ctx.lineTo(w - R, y); ctx.stroke();
      ctx.fillText(v.toFixed(Math.abs(hi - lo) < 1 ? 2 : 1), L - 4, y + 4);
    }
    let legendX = L + 6;
    for (const c of d.comps) {
      ctx.fillStyle = ak.hidden[c.name] ? "#bbb" : c.color;
      ctx.textAlign = "left";
      ctx.fillText(c.name, legendX, T + 10);
      c._legend = [legendX, legendX + ctx.measureText(c.name).width];
      legendX += ctx.measureText(c.name).width + 12;
      if (ak.hidden[c.name]) continue;
      ctx.strokeStyle = c.color;
      ctx.setLineDash(c.c >= 3 ? [5, 3] : []);
      ctx.beginPath();
      c.samples.forEach((v, i) => {
        const x = xOf(d.start + i * d.step, w, L), y = yOf(v, h);
        if (i === 0) ctx.moveTo(x, y); else ctx.lineTo(x, y);
      });
      ctx.stroke();
      ctx.setLineDash([]);
      for (const k of c.keys) {
        const x = xOf(k[0], w, L), y = yOf(k[1], h);
        const sel = ak.graphKey && ak.graphKey.c === c.c && ak.graphKey.frame === k[0];
        ctx.fillStyle = sel ? "#ff8c00" : "#222";
        ctx.fillRect(x - 4, y - 4, 8, 8);
        if (sel && d.tangents) {
          for (const hp of handlePoints(c, k, w, h)) {
            const hx = xOf(hp.f, w, L), hy = yOf(hp.v, h);
            ctx.strokeStyle = "#ff8c00";
            ctx.beginPath(); ctx.moveTo(x, y); ctx.lineTo(hx, hy); ctx.stroke();
            ctx.beginPath(); ctx.arc(hx, hy, 4, 0, 2 * Math.PI); ctx.fill();
          }
        }
      }
    }
    if (!d.has_keys) {
      ctx.fillStyle = "#888";
      ctx.textAlign = "center";
      ctx.fillText(`${d.bone} has no keys: its current values (press I to key)`, (L + w) / 2, h / 2);
    }
  }

  function drawDope(w, h, frame) {
    const d = ak.doc;
    drawAxis(w, h, LABELS, frame);
    const rows = d.rows || [];
    const rh = 14;
    const top = T + 2;
    const visible = Math.floor((h - B - top) / rh);
    dopeScroll = Math.max(0, Math.min(dopeScroll, Math.max(0, rows.length - visible)));
    ctx.textAlign = "left";
    const sel = new Set(ak.keySel.map((k) => k[0] + "@" + k[1]));
    rows.slice(dopeScroll, dopeScroll + visible).forEach((r, i) => {
      const y = top + i * rh + rh / 2;
      if (r.id === d.bone) { ctx.fillStyle = "#fff3e0"; ctx.fillRect(0, y - rh / 2, w, rh); }
      ctx.fillStyle = r.kind === "bone" ? "#333" : "#7a4";
      ctx.fillText(r.label, 4, y + 4);
      for (const [f0, f1] of r.runs) {
        for (let f = f0; f <= f1; f++) {
          const x = xOf(f, w, LABELS);
          if (f1 - f0 > 200 && f !== f0 && f !== f1 && (f - f0) % Math.ceil((f1 - f0) / 200)) continue;
          ctx.fillStyle = sel.has(r.id + "@" + f) ? "#ff8c00" : "#444";
          ctx.beginPath(); ctx.moveTo(x, y - 4); ctx.lineTo(x + 4, y); ctx.lineTo(x, y + 4); ctx.lineTo(x - 4, y);
          ctx.fill();
        }
      }
    });
    if (box) {
      ctx.strokeStyle = "#3a7bd5";
      ctx.strokeRect(box.x0, box.y0, box.x1 - box.x0, box.y1 - box.y0);
    }
  }
  let dopeScroll = 0;

  // ------------------------------------------------------------------ mouse
  let drag = null;
  let box = null;
  function pos(e) { const r = canvas.getBoundingClientRect(); return [e.clientX - r.left, e.clientY - r.top]; }
  function hasKey(row, f) { return row.runs.some(([a, b]) => f >= a && f <= b); }

  function onDown(e) {
    e.stopPropagation();
    if (!ak.doc) return;
    const [x, y] = pos(e);
    const {w, h} = size();
    const d = ak.doc;
    if (y > h - B) {  // the ruler: scrub
      drag = {kind: "scrub", left: ak.view === "graph" ? L : LABELS};
      send("frame", {frame: Math.round(fOf(x, w, drag.left))}, "scrub");
      return;
    }
    if (ak.view === "graph") {
      for (const c of d.comps) {  // legend toggles a component
        if (c._legend && y < T + 14 && x >= c._legend[0] && x <= c._legend[1]) {
          ak.hidden[c.name] = !ak.hidden[c.name]; draw(); return;
        }
      }
      if (ak.graphKey && d.tangents) {  // a tangent handle of the selected key
        const c = d.comps.find((cc) => cc.c === ak.graphKey.c);
        const k = c && c.keys.find((kk) => kk[0] === ak.graphKey.frame);
        if (k) {
          for (const hp of handlePoints(c, k, w, h)) {
            if (Math.hypot(xOf(hp.f, w, L) - x, yOf(hp.v, h) - y) < 7) {
              drag = {kind: "tangent", c: c.c, frame: k[0], value: k[1], side: hp.side, broken: e.shiftKey,
                savedFit: fitY};
              fitY = yRange();  // the value axis holds still while dragging (updates would refit it)
              return;
            }
          }
        }
      }
      let best = null;
      for (const c of d.comps) {
        if (ak.hidden[c.name]) continue;
        for (const k of c.keys) {
          const dd = Math.hypot(xOf(k[0], w, L) - x, yOf(k[1], h) - y);
          if (dd < 7 && (!best || dd < best.dd)) best = {dd, c: c.c, frame: k[0], value: k[1]};
        }
      }
      if (best) {
        ak.graphKey = {c: best.c, frame: best.frame};
        drag = {kind: "key", c: best.c, frame: best.frame, x0: x, y0: y, v0: best.value, moved: false,
          savedFit: fitY};
        fitY = yRange();
      } else ak.graphKey = null;
      draw();
      return;
    }
    // dope sheet
    const rh = 14, top = T + 2;
    const ri = Math.floor((y - top) / rh) + dopeScroll;
    const row = (d.rows || [])[ri];
    const f = Math.round(fOf(x, w, LABELS));
    if (row && x > LABELS - 6 && hasKey(row, f) && Math.abs(xOf(f, w, LABELS) - x) < 7) {
      const id = [row.id, f];
      const on = ak.keySel.some((k) => k[0] === row.id && k[1] === f);
      if (e.shiftKey) {
        ak.keySel = on ? ak.keySel.filter((k) => !(k[0] === row.id && k[1] === f)) : ak.keySel.concat([id]);
      } else if (!on) ak.keySel = [id];
      drag = {kind: "move", x0: x, items: ak.keySel.slice(), offset: 0};
    } else if (row && x < LABELS) {
      if (row.kind === "bone") send("select_bone", {bone: row.id});
      ak.keySel = [];
    } else {
      box = {x0: x, y0: y, x1: x, y1: y, add: e.shiftKey};
      drag = {kind: "box"};
    }
    draw();
  }

  function onMove(e) {
    if (!drag) return;
    e.stopPropagation();
    const [x, y] = pos(e);
    const {w, h} = size();
    const d = ak.doc;
    if (drag.kind === "scrub") {
      send("frame", {frame: Math.round(fOf(x, w, drag.left))}, "scrub");
    } else if (drag.kind === "key") {
      if (!drag.moved && Math.hypot(x - drag.x0, y - drag.y0) < 3) return;
      drag.moved = true;
      const nf = Math.max(0, Math.round(drag.frame + (fOf(x, w, L) - fOf(drag.x0, w, L))));
      const v = drag.v0 + (vOf(y, h) - vOf(drag.y0, h));
      drag.newFrame = nf;
      send("key_drag", {bone: d.bone, frame: drag.frame, comp: drag.c, value: v, new_frame: nf}, "key_drag");
    } else if (drag.kind === "tangent") {
      const f = fOf(x, w, L), v = vOf(y, h);
      let df = f - drag.frame;
      if (drag.side === "in" && df > -1e-3) df = -1e-3;
      if (drag.side === "out" && df < 1e-3) df = 1e-3;
      const slope = (v - drag.value) / df;
      send("tangent", {bone: d.bone, frame: drag.frame, comp: drag.c, slope, side: drag.broken ? drag.side : "both"},
        "tangent");
    } else if (drag.kind === "move") {
      const off = Math.round(fOf(x, w, LABELS) - fOf(drag.x0, w, LABELS));
      if (off !== drag.offset) {
        drag.offset = off;
        send("move_keys", {items: drag.items, offset: off}, "move_keys");
      }
    } else if (drag.kind === "box") {
      box.x1 = x; box.y1 = y;
      draw();
    }
  }

  function onUp(e) {
    if (!drag) return;
    e.stopPropagation();
    const d = ak.doc;
    if (drag.kind === "key" && drag.moved && drag.newFrame !== undefined) ak.graphKey.frame = drag.newFrame;
    if (drag.kind === "move" && drag.offset) ak.keySel = drag.items.map(([r, f]) => [r, f + drag.offset]);
    if (drag.kind === "box" && box) {
      const {w} = size();
      const rh = 14, top = T + 2;
      const [x0, x1] = [Math.min(box.x0, box.x1), Math.max(box.x0, box.x1)];
      const [y0, y1] = [Math.min(box.y0, box.y1), Math.max(box.y0, box.y1)];
      const picked = box.add ? ak.keySel.slice() : [];
      (d.rows || []).forEach((r, i) => {
        const y = top + (i - dopeScroll) * rh + rh / 2;
        if (y < y0 || y > y1) return;
        for (const [a, b] of r.runs) {
          for (let f = a; f <= b; f++) {
            const x = xOf(f, w, LABELS);
            if (x >= x0 && x <= x1) picked.push([r.id, f]);
          }
        }
      });
      ak.keySel = picked;
      box = null;
    }
    if (drag.kind !== "box") send("commit", {});
    if (drag.kind === "key" || drag.kind === "tangent") fitY = drag.savedFit;
    drag = null;
    draw();
  }

  function zoom(e) {
    if (ak.view === "dope") { dopeScroll += e.deltaY > 0 ? 3 : -3; draw(); return; }
    const {h} = size();
    const [a, b] = yRange();
    const [, y] = pos(e);
    const c = vOf(y, h);
    const s = e.deltaY > 0 ? 1.25 : 0.8;
    fitY = [c + (a - c) * s, c + (b - c) * s];
    draw();
  }

  // ------------------------------------------------------------------ geometry for scripts and tests
  // page coordinates of what the panel draws, and graph coordinates of a page point (the scale as drawn now)
  ak.where = {
    key(c, frame) {
      const comp = ak.doc.comps.find((cc) => cc.c === c);
      const k = comp && comp.keys.find((kk) => kk[0] === frame);
      if (!k) return null;
      const {w, h} = size(), r = canvas.getBoundingClientRect();
      return [r.left + xOf(k[0], w, L), r.top + yOf(k[1], h)];
    },
    handle(c, frame, side) {
      const comp = ak.doc.comps.find((cc) => cc.c === c);
      const k = comp && comp.keys.find((kk) => kk[0] === frame);
      if (!k) return null;
      const {w, h} = size(), r = canvas.getBoundingClientRect();
      const hp = handlePoints(comp, k, w, h).find((p) => p.side === side);
      return [r.left + xOf(hp.f, w, L), r.top + yOf(hp.v, h)];
    },
    dope(id, frame) {
      const i = (ak.doc.rows || []).findIndex((row) => row.id === id);
      if (i < 0) return null;
      const {w} = size(), r = canvas.getBoundingClientRect();
      return [r.left + xOf(frame, w, LABELS), r.top + T + 2 + (i - dopeScroll) * 14 + 7];
    },
    graph(px, py) {  // [frame, value] under a page point of the graph
      const {w, h} = size(), r = canvas.getBoundingClientRect();
      return [fOf(px - r.left, w, L), vOf(py - r.top, h)];
    },
    ruler(frame) {  // a point of the ruler (click or drag it to scrub)
      const {w, h} = size(), r = canvas.getBoundingClientRect();
      return [r.left + xOf(frame, w, ak.view === "graph" ? L : LABELS), r.top + h - B / 2];
    },
  };

  // ------------------------------------------------------------------ start
  function start() {
    build();
    new MutationObserver(readState).observe(document.body, {subtree: true, childList: true, characterData: true});
    setInterval(readState, 300);
    readState();
  }
  if (document.body) start(); else document.addEventListener("DOMContentLoaded", start);
})();
