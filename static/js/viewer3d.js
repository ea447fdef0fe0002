// The 3D view (viser, through the console's port at /viewer/ with a single-use ticket) never
// costs telemetry: it is collapsed until asked for (the choice is remembered), unloaded when
// collapsed, paused when off-screen or when the tab is hidden, and its drawing is bounded
// (MAX_FPS) and slowed down, to one frame in 4 s at worst, while the dive view renders fewer
// than 22 states/s: the frame is same-origin, its requestAnimationFrame is wrapped. Software
// WebGL otherwise starves the page (its frames are drawn on the page's own renderer).

import { api, rootUrl } from "./api.js";
import { $, say, ui } from "./store.js";

const FPS_STEPS = [0.25, 0.5, 1, 2, 3, 4, 6]; // frames/s the view may draw
export const MAX_FPS = FPS_STEPS[FPS_STEPS.length - 1];
const TELEMETRY_FLOOR_HZ = 22; // below this many states shown per second the view slows down
/** True when WebGL runs in software (SwiftShader, llvmpipe): then the frame renders at half its
 * box in each direction and is scaled up (a quarter of the pixels to draw). */
export function softwareWebGL() {
  try {
    const gl = document.createElement("canvas").getContext("webgl");
    if (!gl) return true;
    const ext = gl.getExtension("WEBGL_debug_renderer_info");
    const r = ext ? String(gl.getParameter(ext.UNMASKED_RENDERER_WEBGL)) : "";
    return /swiftshader|llvmpipe|software|softpipe/i.test(r);
  } catch (_) { return true; }
}
export const RENDER_SCALE = softwareWebGL() ? 2 : 1;
const KEY = "tetherctl.view3d";
const DESKTOP_MIN_PX = 600; // viser's phone layout is below 36em (576 px) of its window

export class View3D {
  constructor() {
    this.panel = $("view-panel");
    this.frame = $("viewer");
    this.url = null;
    this.open = false;
    this.onScreen = false;
    this.loaded = false;
    this.drawn = 0; // frames the view drew (bounded rate)
    this.step = 3; // index in FPS_STEPS, adapted: the telemetry comes first
    this.fps = FPS_STEPS[this.step];
    this.govern = { frames: 0, t: performance.now() };
    setInterval(() => this.governor(), 2000);
    $("view-toggle").onclick = () => this.setOpen(!this.open);
    new IntersectionObserver((entries) => {
      for (const e of entries) this.onScreen = e.isIntersecting;
      this.showState();
    }).observe(this.panel);
    document.addEventListener("visibilitychange", () => this.showState());
    this.frame.addEventListener("load", () => { this.quiet(); this.throttle(); });
    new ResizeObserver(() => this.fit()).observe($("viewer-box"));
  }

  /** After /info: the view's URL (relative to the console's root), or none at all. */
  configure(viewerUrl) {
    if (!viewerUrl) { $("view-toggle").hidden = true; return; }
    this.url = rootUrl(viewerUrl);
    $("viewer-link").href = this.url.toString();
    // a click on the toggle before /info answered is kept, not lost
    this.setOpen(this.open || localStorage.getItem(KEY) === "open");
  }

  setOpen(open) {
    this.open = open;
    if (!this.url) return; // before /info: remembered, applied by configure()
    localStorage.setItem(KEY, open ? "open" : "closed");
    this.panel.hidden = !open;
    $("view-toggle").classList.toggle("active", open);
    if (open && !this.loaded) this.load();
    if (!open && this.loaded) { this.frame.src = "about:blank"; this.loaded = false; }
    this.showState();
  }

  load() {
    this.loaded = true;
    // a single-use ticket, never the token; redeeming it sets the view's cookie (the "open" link reuses it)
    api("POST", "/viewer/ticket").then((t) => {
      if (!this.open) return;
      const u = new URL(this.url);
      u.searchParams.set("ticket", t.ticket);
      this.frame.src = u.toString();
    }, (err) => { this.loaded = false; say("message", `3D view: ${err.message}`, false); });
  }

  /** Software WebGL draws on the page's own thread: slow the view down when the dive view
   * renders fewer than TELEMETRY_FLOOR_HZ states per second, speed it up again when it can. */
  governor() {
    const now = performance.now();
    const hz = ((ui.framesShown - this.govern.frames) * 1000) / (now - this.govern.t);
    this.govern = { frames: ui.framesShown, t: now };
    if (this.paused() || ui.link !== "live") return;
    if (hz < TELEMETRY_FLOOR_HZ && this.step > 0) this.step -= 1;
    else if (hz > TELEMETRY_FLOOR_HZ + 1.5 && this.step < FPS_STEPS.length - 1) this.step += 1;
    this.fps = FPS_STEPS[this.step];
    this.showState();
  }

  /** The frame at 1/scale of its box, scaled up (software WebGL: up to RENDER_SCALE, a quarter
   * of the pixels to draw), but never narrower than DESKTOP_MIN_PX: below that viser switches
   * to its phone layout, a bottom sheet over the scene that no server call can minimize. */
  fit() {
    const box = $("viewer-box");
    const w = box.clientWidth, h = box.clientHeight;
    if (!w || !h) return;
    const scale = Math.max(1, Math.min(RENDER_SCALE, w / DESKTOP_MIN_PX));
    this.scale = scale;
    this.frame.style.width = `${Math.ceil(w / scale)}px`;
    this.frame.style.height = `${Math.ceil(h / scale)}px`;
    this.frame.style.transform = `scale(${scale})`;
  }

  paused() { return !this.open || !this.onScreen || document.hidden; }

  showState() {
    const el = $("view-state");
    el.textContent = !this.open ? "off" : this.paused() ? "paused" : `≤ ${this.fps} fps`;
    $("view-soft").hidden = !(this.open && RENDER_SCALE > 1);
    if (ui.view3d !== this) ui.view3d = this;
  }

  /** viser's notifications (its software-WebGL notice, never closed by itself) would cover
   * the scene in the dashboard's box: hidden inside the frame (same origin); the panel's
   * state pill says "software WebGL" instead. */
  quiet() {
    let doc;
    try { doc = this.frame.contentDocument; if (!doc || !doc.head) return; } catch (_) { return; }
    if (doc.getElementById("tetherctl-quiet")) return;
    const style = doc.createElement("style");
    style.id = "tetherctl-quiet";
    style.textContent = ".mantine-Notifications-root { display: none !important; }";
    doc.head.appendChild(style);
  }

  /** Bound the frame's drawing: its rAF callbacks run at most MAX_FPS, none while paused. */
  throttle() {
    let win;
    try { win = this.frame.contentWindow; if (!win || win.location.href === "about:blank") return; } catch (_) { return; }
    if (win.__tetherThrottled) return;
    win.__tetherThrottled = true;
    const raf = win.requestAnimationFrame.bind(win);
    const queue = [];
    let last = 0;
    const pump = () => {
      const now = performance.now();
      if (queue.length && !this.paused() && now - last >= 1000 / this.fps - 2) {
        last = now;
        this.drawn += 1;
        const run = queue.splice(0, queue.length);
        raf((t) => {
          const t0 = performance.now();
          for (const cb of run) { try { cb(t); } catch (e) { setTimeout(() => { throw e; }); } }
          this.drawMs = performance.now() - t0;
          this.drawMsMax = Math.max(this.drawMsMax || 0, this.drawMs);
        });
      }
    };
    setInterval(pump, 1000 / MAX_FPS / 2);
    let nextId = 1;
    const cancelled = new Set();
    win.requestAnimationFrame = (cb) => {
      const id = nextId++;
      queue.push((t) => { if (!cancelled.delete(id)) cb(t); });
      return id;
    };
    win.cancelAnimationFrame = (id) => { cancelled.add(id); };
  }
}
