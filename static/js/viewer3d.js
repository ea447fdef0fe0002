// The 3D view (viser, through the console's port at /viewer/ with a single-use ticket) never
// costs telemetry: it is collapsed until asked for (the choice is remembered), unloaded when
// collapsed, paused when off-screen or when the tab is hidden, and its drawing is bounded to
// MAX_FPS (the frame is same-origin: its requestAnimationFrame is wrapped). Software WebGL on
// the page's own thread otherwise starves the dive view.

import { api, rootUrl } from "./api.js";
import { $, say, ui } from "./store.js";

export const MAX_FPS = 2;
const KEY = "tetherctl.view3d";

export class View3D {
  constructor() {
    this.panel = $("view-panel");
    this.frame = $("viewer");
    this.url = null;
    this.open = false;
    this.onScreen = false;
    this.loaded = false;
    this.drawn = 0; // frames the view drew (bounded rate)
    $("view-toggle").onclick = () => this.setOpen(!this.open);
    new IntersectionObserver((entries) => {
      for (const e of entries) this.onScreen = e.isIntersecting;
      this.showState();
    }).observe(this.panel);
    document.addEventListener("visibilitychange", () => this.showState());
    this.frame.addEventListener("load", () => this.throttle());
  }

  /** After /info: the view's URL (relative to the console's root), or none at all. */
  configure(viewerUrl) {
    if (!viewerUrl) { $("view-toggle").hidden = true; return; }
    this.url = rootUrl(viewerUrl);
    $("viewer-link").href = this.url.toString();
    this.setOpen(localStorage.getItem(KEY) === "open");
  }

  setOpen(open) {
    if (!this.url) return;
    this.open = open;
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

  paused() { return !this.open || !this.onScreen || document.hidden; }

  showState() {
    const el = $("view-state");
    el.textContent = !this.open ? "off" : this.paused() ? "paused" : `≤ ${MAX_FPS} fps`;
    if (ui.view3d !== this) ui.view3d = this;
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
      if (queue.length && !this.paused() && now - last >= 1000 / MAX_FPS - 2) {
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
