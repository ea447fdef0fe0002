// Replay of a recorded run: the /api/v1/ws/replay/{id} websocket (read-only, this tab only),
// and the replay UI (run picker in the setup view, the replay bar, REPLAY banner, STOP (LIVE)).
// Frames have the live telemetry's shape plus replay fields (run_id, run_t0_s, run_t1_s,
// position_s, speed, playing, ended); commands go to nobody: the page disables them.

import { api, sessionId, token, wsUrl } from "./api.js";
import { $, fmt, say, ui } from "./store.js";

export const SPEEDS = [0.25, 0.5, 1, 2, 4, 8];

export class ReplayClient {
  /**
   * @param {string} url  ws URL with the token
   * @param {object} h  onFrame(msg) (snapshot and frames), onError(detail), onClose(code, reason)
   */
  constructor(url, h) {
    this.h = h;
    this.closed = false;
    this.ws = new WebSocket(url);
    this.ws.onmessage = (ev) => {
      let msg;
      try { msg = JSON.parse(ev.data); } catch (_) { return; }
      if (msg.type === "snapshot" || msg.type === "frame") this.h.onFrame(msg);
      else if (msg.type === "error") this.h.onError(msg.detail);
    };
    this.ws.onclose = (ev) => { if (!this.closed) this.h.onClose(ev.code, ev.reason); this.closed = true; };
    this.ws.onerror = () => { /* onclose follows */ };
  }

  send(msg) { if (this.ws.readyState === WebSocket.OPEN) this.ws.send(JSON.stringify(msg)); }
  play() { this.send({ op: "play" }); }
  pause() { this.send({ op: "pause" }); }
  seek(tS) { this.send({ op: "seek", t_s: tS }); }
  speed(factor) { this.send({ op: "speed", factor }); }
  close() { this.closed = true; try { this.ws.close(1000); } catch (_) { /* already closed */ } }
}

// ------------------------------------------------------------------ the replay UI (this tab only)


function runLabel(r) {
  const when = new Date(r.started_wall_s * 1000).toLocaleString();
  const dur = r.duration_s === null ? "empty" : mmss(r.duration_s);
  return `run ${r.id} · ${r.plant_kind} · ${dur} · ${when}${r.label ? ` · ${r.label}` : ""}${r.recording ? " (recording now)" : ""}`;
}

/** 75.4 -> "1:15". */
export function mmss(s) {
  if (s === null || s === undefined || !Number.isFinite(s)) return "—";
  const m = Math.floor(s / 60), sec = Math.floor(s - 60 * m);
  return `${m}:${String(sec).padStart(2, "0")}`;
}

/**
 * The replay bar and picker. ``hooks``: showState(state), plots (Plots), onChange() (the
 * replay started or ended: permissions, view), showLive().
 */
export class ReplayUI {
  constructor(hooks) {
    this.h = hooks;
    $("replay-refresh").onclick = () => this.loadRuns();
    $("replay-open").onclick = () => {
      const id = Number($("replay-run").value);
      if (!Number.isInteger(id) || id <= 0) { $("replay-message").textContent = "pick a recorded run first"; return; }
      this.start(id);
    };
    $("replay-live").onclick = () => this.stop(true);
    $("replay-play").onclick = () => {
      const r = ui.replay;
      if (!r) return;
      if (r.playing) r.client.pause(); else { if (r.ended) r.clearPlots = true; r.client.play(); }
    };
    $("replay-speed").onchange = (e) => { if (ui.replay) ui.replay.client.speed(Number(e.target.value)); };
    const seek = $("replay-seek");
    seek.oninput = () => { if (ui.replay) ui.replay.dragging = true; };
    seek.onchange = () => {
      const r = ui.replay;
      if (!r) return;
      r.dragging = false;
      r.clearPlots = true;
      r.client.seek(Math.min(r.t1, Math.max(r.t0, Number(seek.value))));
    };
    this.loadRuns();
  }

  async loadRuns() {
    const sel = $("replay-run");
    try {
      const runs = await api("GET", "/runs");
      const keep = sel.value;
      sel.innerHTML = "";
      for (const r of [...runs].reverse()) {
        if (!r.ticks) continue;
        const o = document.createElement("option");
        o.value = String(r.id);
        o.textContent = runLabel(r);
        sel.appendChild(o);
      }
      if (!sel.options.length) sel.innerHTML = '<option value="">no recorded runs</option>';
      else if (keep && [...sel.options].some((o) => o.value === keep)) sel.value = keep;
      $("replay-message").textContent = "";
    } catch (err) {
      $("replay-message").textContent = `recordings: ${err.message}`;
    }
  }

  frame(msg) {
    const r = ui.replay;
    if (!r) return;
    if (msg.type === "snapshot") {
      r.t0 = msg.run_t0_s; r.t1 = msg.run_t1_s;
      const seek = $("replay-seek");
      seek.min = String(r.t0); seek.max = String(r.t1);
      seek.step = msg.run && msg.run.loop_hz ? String(1 / msg.run.loop_hz) : "0.01";
      $("replay-range").textContent = `${fmt(r.t0, 2)} – ${fmt(r.t1, 2)} (${mmss(r.t1 - r.t0)})`;
      $("replay-banner").textContent = `REPLAY · run ${msg.run_id} (${msg.state.plant_kind}) · not live`;
    }
    if (r.clearPlots) { this.h.plots.clear(); r.clearPlots = false; }
    r.position = msg.position_s; r.playing = msg.playing; r.speed = msg.speed; r.ended = msg.ended;
    this.h.showState(msg.state);
    this.h.plots.push(msg.state);
    $("replay-time").textContent = fmt(msg.state.t_s, 2);
    $("replay-time").dataset.tS = String(msg.state.t_s);
    const wall = msg.state.wall_time_s ? new Date(msg.state.wall_time_s * 1000).toLocaleTimeString() : "—";
    $("replay-clock").textContent = `${mmss(msg.state.t_s - r.t0)} · recorded ${wall}`;
    if (!r.dragging) $("replay-seek").value = String(msg.position_s);
    $("replay-play").textContent = msg.playing ? "Pause" : (msg.ended ? "Play again" : "Play");
    const speedSel = $("replay-speed");
    if (Number(speedSel.value) !== msg.speed && document.activeElement !== speedSel) speedSel.value = String(msg.speed);
  }

  start(runId) {
    this.stop(false);
    const url = wsUrl(`api/v1/ws/replay/${runId}`, { token: token(), session: sessionId() });
    ui.replay = { runId, t0: 0, t1: 0, position: 0, playing: true, speed: 1, ended: false, dragging: false, clearPlots: true };
    ui.replay.client = new ReplayClient(url, {
      onFrame: (msg) => this.frame(msg),
      onError: (detail) => { $("replay-message").textContent = `replay: ${detail}`; },
      onClose: (code, reason) => {
        if (!ui.replay) return;
        say("message", `replay closed${reason ? `: ${reason}` : ""} (${code}); back to live`, code === 1000);
        this.stop(true);
      },
    });
    document.body.classList.add("replaying");
    $("replay-banner").hidden = false;
    $("replay-banner").textContent = `REPLAY · run ${runId} · not live`;
    $("sim-banner").hidden = true;
    $("replay-controls").hidden = false;
    $("replay-speed").value = "1";
    $("values-title").textContent = "Replayed values (recorded, not live)";
    $("view-live-note").hidden = false;
    const stop = $("stop-btn");
    stop.textContent = "STOP (LIVE)";
    stop.title = "Feeder to hold on the LIVE system (not the replay)";
    this.h.onChange(true);
  }

  stop(showLive) {
    const r = ui.replay;
    if (!r) return;
    ui.replay = null;
    r.client.close();
    document.body.classList.remove("replaying");
    $("replay-banner").hidden = true;
    $("sim-banner").hidden = !(ui.info && ui.info.plant_kind === "sim");
    $("replay-controls").hidden = true;
    $("replay-message").textContent = "";
    $("values-title").textContent = "Live values";
    $("view-live-note").hidden = true;
    const stop = $("stop-btn");
    stop.textContent = "STOP";
    stop.title = "Feeder to hold (any role)";
    this.h.onChange(false);
    if (showLive) {
      this.h.plots.clear();
      if (ui.live) { this.h.showState(ui.live); this.h.plots.push(ui.live); }
    }
  }
}
