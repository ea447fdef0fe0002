// tetherctl operator console: live values, plots, commands, lease, alarms, simulation driving.

import { api, ApiError, initToken, operatorName, sessionId, setOperatorName, setToken, token } from "./api.js";
import { Telemetry } from "./telemetry.js";
import { Plots } from "./plots.js";
import { SimDriver } from "./sim.js";
import { ConfigEditor } from "./config.js";
import { ReplayClient } from "./replay.js";

const $ = (id) => document.getElementById(id);
const fmt = (v, digits = 3) => (v === null || v === undefined || Number.isNaN(v) ? "—" : Number(v).toFixed(digits));

const ui = {
  info: null,
  role: null,
  sessionTag: null, // the tag lease views show for this tab's session
  lease: null,
  state: null,
  config: null,
  lastFrameMs: 0,
  linkOpen: false,
  armTimer: null,
  replay: null, // while replaying: { client, runId, t0, t1, position, playing, speed, dragging }
  live: null, // newest live state (kept while replaying)
};

// expose for tests and the curious
window.tetherctl = ui;

function say(text, ok = true) {
  const m = $("message");
  m.textContent = `${new Date().toLocaleTimeString()} ${text}`;
  m.className = `message ${ok ? "ok" : "err"}`;
}

async function command(label, method, path, body) {
  if (ui.replay && path !== "/stop") {
    say(`${label}: commands are disabled during a replay (Back to live first)`, false);
    return null;
  }
  try {
    const r = await api(method, path, body);
    say(`${label}: accepted`);
    return r;
  } catch (err) {
    say(`${label}: refused — ${err.message}`, false);
    if (err instanceof ApiError && err.status === 401) showLogin();
    return null;
  }
}

// ------------------------------------------------------------------ live values

function ageClass(ageS, maxS) {
  if (ageS === null || ageS === undefined) return "none";
  if (ageS > maxS) return "red";
  if (ageS > 0.5 * maxS) return "amber";
  return "";
}

function maxAges() {
  const st = ui.config && ui.config.staleness;
  return {
    flex: st ? st.flex_max_age_s : 0.5,
    feeder: st ? st.feeder_max_age_s : 0.3,
    vehicle: st ? st.vehicle_max_age_s : 3.0,
  };
}

function showState(s) {
  ui.state = s;
  $("mode-value").textContent = s.mode + (s.previous_mode && s.mode === "release" ? ` (then ${s.previous_mode})` : "");
  $("gap-value").textContent = fmt(s.gap_m);
  $("target-gap-value").textContent = fmt(s.target_gap_m);
  $("length-value").textContent = fmt(s.length_m);
  $("target-length-value").textContent = fmt(s.target_length_m);
  $("feeder-speed-value").textContent = fmt(s.feeder_speed_m_s);
  $("rov-speed-value").textContent = fmt(s.rov_speed_m_s) + (s.rov_speed_source && s.rov_speed_source !== "none" ? ` (${s.rov_speed_source})` : "");
  $("depth-value").textContent = fmt(s.depth_m, 2);
  $("flex-value").textContent = s.flex_counts ?? "—";
  $("release-left-value").textContent = fmt(s.release_remaining_m, 2);
  const l = s.loop;
  $("loop-value").textContent = `${fmt(l.loop_hz, 0)} Hz · ${fmt(l.period_jitter_p99_ms, 2)} ms · overruns ${l.overruns ?? "—"}`;
  const max = maxAges();
  for (const k of ["flex", "feeder", "vehicle"]) {
    const age = s.ages[`${k}_s`];
    const el = $(`age-${k}`);
    el.textContent = `${k} ${age === null ? "never" : `${(age * 1000).toFixed(0)} ms`}`;
    el.className = `age ${ageClass(age, max[k])}`;
  }
  $("failsafe").hidden = !s.failsafe;
  showAlarms(s.alarms);
  if (s.sim) {
    const traj = s.sim.trajectory;
    $("trajectory-status").textContent = traj ? `${traj} ${fmt(s.sim.trajectory_t_s, 1)} / ${fmt(s.sim.trajectory_duration_s, 0)} s` : "";
  }
}

function tickFrameAge() {
  const el = $("age-frame");
  if (!ui.lastFrameMs) { el.textContent = "frame —"; el.className = "age none"; return; }
  const age = (performance.now() - ui.lastFrameMs) / 1000;
  el.textContent = `frame ${(age * 1000).toFixed(0)} ms`;
  el.className = `age ${ageClass(age, 1.0)}`;
}

// ------------------------------------------------------------------ alarms

function alarmKey(a) { return `${a.code}@${a.since_t_s}`; }

function showAlarms(alarms) {
  const ul = $("alarms");
  const keys = alarms.map((a) => alarmKey(a) + (a.acknowledged_by || "")).join("|") + ui.role + !!ui.replay;
  if (ul.dataset.keys === keys) return;
  ul.dataset.keys = keys;
  ul.innerHTML = "";
  if (!alarms.length) { ul.innerHTML = '<li class="none">none</li>'; return; }
  for (const a of alarms) {
    const li = document.createElement("li");
    li.className = `${a.severity || "recorded"}${a.acknowledged_by ? " acked" : ""}`;
    // a replayed alarm carries its code only (severity, message and start are not recorded)
    const wall = ui.state && a.since_t_s !== null && a.since_t_s !== undefined
      ? new Date((ui.state.wall_time_s - (ui.state.t_s - a.since_t_s)) * 1000) : null;
    li.innerHTML = `<span class="time">${wall ? wall.toLocaleTimeString() : ""}</span><span class="sev">${a.severity || "recorded"}</span><span class="code">${a.code}</span><span class="msg"></span><span class="by"></span>`;
    li.querySelector(".msg").textContent = a.message || "";
    if (a.acknowledged_by) li.querySelector(".by").textContent = `ack: ${a.acknowledged_by}`;
    else if (ui.role === "operator" && !ui.replay) {
      const b = document.createElement("button");
      b.textContent = "ack";
      b.className = "ack";
      b.onclick = () => ack(a);
      li.appendChild(b);
    }
    ul.appendChild(li);
  }
}

async function ack(a) {
  await command(`acknowledge ${a.code}`, "POST", "/alarms/ack", { code: a.code, since_t_s: a.since_t_s });
}

// ------------------------------------------------------------------ lease

function showLease(lease) {
  if (!lease) return;
  ui.lease = lease;
  // the server never tells anyone the holder's session id, only its tag (ours comes with the
  // telemetry snapshot)
  const held = lease.holder_tag !== null && lease.holder_tag !== undefined;
  const mine = held && lease.holder_tag === ui.sessionTag;
  let text = held ? `lease: ${mine ? "you" : lease.holder_name}` : "lease: free";
  if (lease.requested_by) text += ` · requested by ${lease.requested_by}`;
  $("lease-status").textContent = text;
  const op = ui.role === "operator";
  $("lease-take").hidden = !op || held;
  $("lease-request").hidden = !op || !held || mine;
  $("lease-force").hidden = !op || !held || mine;
  $("lease-release").hidden = !op || !mine;
}

async function refreshLease() {
  try { showLease(await api("GET", "/lease")); } catch (_) { /* shown by the link state */ }
}

// ------------------------------------------------------------------ link state

function setLink(state, detail) {
  const pill = $("link-status");
  ui.linkOpen = state === "open";
  document.body.classList.toggle("offline", !ui.linkOpen);
  if (state === "open") { pill.textContent = "live"; pill.className = "pill pill-ok"; $("gone").hidden = true; return; }
  pill.textContent = state === "connecting" ? "connecting…" : "offline";
  pill.className = `pill ${state === "connecting" ? "pill-warn" : "pill-bad"}`;
  if (state === "closed" && detail.attempt >= 2) {
    $("gone").hidden = false;
    $("gone-detail").textContent = `The console lost its connection to tetherctl (attempt ${detail.attempt}).`;
  }
}

function showLogin() { $("login").hidden = false; }

// ------------------------------------------------------------------ commands

function wireCommands() {
  $("stop-btn").onclick = () => command("STOP", "POST", "/stop");
  $("apply-mode").onclick = () => {
    const mode = $("mode-select").value;
    const body = { mode };
    const tl = $("target-length").value;
    if (mode === "length" && tl !== "") body.target_length_m = Number(tl);
    command(`mode ${mode}`, "PUT", "/mode", body);
  };
  $("apply-gap").onclick = () => command("gap target", "PUT", "/targets", { gap_override_m: Number($("gap-override").value) });
  $("clear-gap").onclick = () => command("model gap target", "PUT", "/targets", { clear_gap_override: true });
  $("apply-speed").onclick = () => command("speed limit", "PUT", "/targets", { max_line_speed_m_s: Number($("speed-limit").value) });

  // cable release: arm, then confirm within release_confirm_s, else it disarms by itself
  const arm = $("release-arm");
  const confirm = $("release-confirm");
  const disarm = (why) => {
    clearInterval(ui.armTimer);
    ui.armTimer = null;
    confirm.hidden = true;
    arm.hidden = false;
    if (why) say(why, false);
  };
  arm.onclick = () => {
    const length = Number($("release-length").value);
    const speed = Number($("release-speed").value);
    if (!(length > 0) || !(speed > 0)) { say("release: give a length and a speed > 0", false); return; }
    let left = ui.info ? ui.info.release_confirm_s : 5;
    arm.hidden = true;
    confirm.hidden = false;
    confirm.textContent = `Confirm release ${length} m (${Math.ceil(left)} s)`;
    ui.armTimer = setInterval(() => {
      left -= 0.25;
      if (left <= 0) { disarm("release: not confirmed in time, disarmed"); return; }
      confirm.textContent = `Confirm release ${length} m (${Math.ceil(left)} s)`;
    }, 250);
    confirm.onclick = async () => {
      disarm();
      await command(`release ${length} m`, "POST", "/release", { length_m: length, speed_m_s: speed });
    };
  };

  $("lease-take").onclick = async () => showLease(await command("take control", "POST", "/lease", { force: false }));
  $("lease-force").onclick = async () => showLease(await command("take over", "POST", "/lease", { force: true }));
  $("lease-request").onclick = async () => showLease(await command("request control", "POST", "/lease/request"));
  $("lease-release").onclick = async () => showLease(await command("release control", "DELETE", "/lease"));
  $("ack-all").onclick = () => { if (ui.state) for (const a of ui.state.alarms) if (!a.acknowledged_by) ack(a); };
  $("login-go").onclick = () => { setToken($("login-token").value.trim()); location.reload(); };
  const nameInput = $("operator-name");
  nameInput.value = operatorName() || "";
  nameInput.onchange = () => { setOperatorName(nameInput.value); say(`name: ${operatorName() || "(default)"} (used for new commands)`); };
}

// ------------------------------------------------------------------ start

async function main() {
  initToken();
  wireCommands();
  if (!token()) { showLogin(); setLink("closed", { attempt: 0 }); return; }
  const plots = new Plots($("plots"));
  $("plot-window").onchange = (e) => plots.setWindow(Number(e.target.value));
  plots.setWindow(Number($("plot-window").value));

  const telemetry = new Telemetry(
    () => {
      const proto = location.protocol === "https:" ? "wss" : "ws";
      return `${proto}://${location.host}${location.pathname.replace(/[^/]*$/, "")}api/v1/ws/telemetry?token=${encodeURIComponent(token())}&session=${encodeURIComponent(sessionId())}&ack=1${operatorName() ? `&name=${encodeURIComponent(operatorName())}` : ""}`;
    },
    {
      onSnapshot: async (msg) => {
        ui.role = msg.role;
        ui.sessionTag = msg.session_tag;
        $("role").textContent = msg.role;
        document.body.classList.toggle("readonly", msg.role !== "operator");
        showLease(msg.lease);
        ui.live = msg.state;
        if (!ui.replay) { showState(msg.state); plots.push(msg.state); }
        ui.lastFrameMs = performance.now();
        await loadInfo();
      },
      onFrame: (msg) => {
        // the live link stays open during a replay (link state, lease, the live STOP) but
        // the values and plots show the replay
        ui.lastFrameMs = performance.now();
        ui.live = msg.state;
        if (!ui.replay) { showState(msg.state); plots.push(msg.state); }
        if (msg.lease) showLease({ ...ui.lease, ...msg.lease, you_hold_it: msg.lease.holder_tag === ui.sessionTag });
      },
      onState: (state, detail) => setLink(state, detail),
      onAuthFailed: (reason) => { setLink("closed", { attempt: 0 }); showLogin(); say(`login failed: ${reason}`, false); },
    },
  );
  telemetry.start();
  setInterval(() => {
    tickFrameAge();
    if (!ui.linkOpen) $("gone-retry").textContent = telemetry.retryInS().toFixed(1);
    else if (telemetry.silenceS() > 3) setLink("closed", { attempt: 2 });
  }, 250);
  new SimDriver(command, () => ui);
  ui.configEditor = new ConfigEditor(say);
  wireReplay(plots);
}

// ------------------------------------------------------------------ replay (this tab only)

// every control that commands the live system; STOP stays enabled (it acts on the LIVE system)
const COMMAND_CONTROLS = "#controls-panel button, #controls-panel input, #controls-panel select, "
  + "#sim-panel button, #sim-panel input, #sim-panel select, #config-save, #ack-all, #lease-box button, #alarms button";

function setCommandsDisabled(disabled) {
  for (const el of document.querySelectorAll(COMMAND_CONTROLS)) {
    if (disabled) { if (!el.disabled) { el.dataset.replayDisabled = "1"; el.disabled = true; } }
    else if (el.dataset.replayDisabled) { delete el.dataset.replayDisabled; el.disabled = false; }
  }
}

function runLabel(r) {
  const when = new Date(r.started_wall_s * 1000).toLocaleString();
  const dur = r.duration_s === null ? "empty" : `${r.duration_s.toFixed(1)} s`;
  return `run ${r.id} · ${r.plant_kind} · ${dur} · ${when}${r.label ? ` · ${r.label}` : ""}${r.recording ? " (recording now)" : ""}`;
}

async function loadRuns() {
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

function showReplayFrame(msg, plots) {
  const r = ui.replay;
  if (!r) return;
  if (msg.type === "snapshot") {
    r.t0 = msg.run_t0_s; r.t1 = msg.run_t1_s;
    const seek = $("replay-seek");
    seek.min = String(r.t0); seek.max = String(r.t1);
    seek.step = msg.run && msg.run.loop_hz ? String(1 / msg.run.loop_hz) : "0.01";
    $("replay-range").textContent = `${fmt(r.t0, 2)} – ${fmt(r.t1, 2)}`;
    $("replay-banner").textContent = `REPLAY · run ${msg.run_id} (${msg.state.plant_kind}) · not live`;
  }
  if (r.clearPlots) { plots.clear(); r.clearPlots = false; }
  r.position = msg.position_s; r.playing = msg.playing; r.speed = msg.speed; r.ended = msg.ended;
  showState(msg.state);
  plots.push(msg.state);
  $("replay-time").textContent = fmt(msg.state.t_s, 2);
  $("replay-time").dataset.tS = String(msg.state.t_s);
  if (!r.dragging) $("replay-seek").value = String(msg.position_s);
  $("replay-play").textContent = msg.playing ? "Pause" : (msg.ended ? "Play again" : "Play");
  const speedSel = $("replay-speed");
  if (Number(speedSel.value) !== msg.speed && document.activeElement !== speedSel) speedSel.value = String(msg.speed);
}

function startReplay(runId, plots) {
  stopReplay(false);
  const proto = location.protocol === "https:" ? "wss" : "ws";
  const url = `${proto}://${location.host}${location.pathname.replace(/[^/]*$/, "")}api/v1/ws/replay/${runId}?token=${encodeURIComponent(token())}&session=${encodeURIComponent(sessionId())}`;
  ui.replay = { runId, t0: 0, t1: 0, position: 0, playing: true, speed: 1, ended: false, dragging: false, clearPlots: true };
  ui.replay.client = new ReplayClient(url, {
    onFrame: (msg) => showReplayFrame(msg, plots),
    onError: (detail) => { $("replay-message").textContent = `replay: ${detail}`; },
    onClose: (code, reason) => {
      if (!ui.replay) return;
      say(`replay closed${reason ? `: ${reason}` : ""} (${code}); back to live`, code === 1000);
      stopReplay(true);
    },
  });
  document.body.classList.add("replaying");
  $("replay-banner").hidden = false;
  $("replay-banner").textContent = `REPLAY · run ${runId} · not live`;
  $("sim-banner").hidden = true;
  $("replay-pick").hidden = true;
  $("replay-controls").hidden = false;
  $("replay-speed").value = "1";
  $("values-title").textContent = "Replayed values (recorded, not live)";
  $("view-live-note").hidden = false;
  const stop = $("stop-btn");
  stop.textContent = "STOP (LIVE)";
  stop.title = "Feeder to hold on the LIVE system (not the replay)";
  setCommandsDisabled(true);
}

function stopReplay(showLive) {
  const r = ui.replay;
  if (!r) return;
  ui.replay = null;
  r.client.close();
  document.body.classList.remove("replaying");
  $("replay-banner").hidden = true;
  $("sim-banner").hidden = !(ui.info && ui.info.plant_kind === "sim");
  $("replay-pick").hidden = false;
  $("replay-controls").hidden = true;
  $("replay-message").textContent = "";
  $("values-title").textContent = "Live values";
  $("view-live-note").hidden = true;
  const stop = $("stop-btn");
  stop.textContent = "STOP";
  stop.title = "Feeder to hold (any role)";
  setCommandsDisabled(false);
  if (showLive) {
    ui.plots.clear();
    if (ui.live) { showState(ui.live); ui.plots.push(ui.live); }
  }
}

function wireReplay(plots) {
  ui.plots = plots;
  $("replay-refresh").onclick = () => loadRuns();
  $("replay-open").onclick = () => {
    const id = Number($("replay-run").value);
    if (!Number.isInteger(id) || id <= 0) { $("replay-message").textContent = "pick a recorded run first"; return; }
    startReplay(id, plots);
  };
  $("replay-live").onclick = () => stopReplay(true);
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
  loadRuns();
}

async function loadInfo() {
  if (ui.info) return;
  try {
    ui.info = await api("GET", "/info");
    const cfg = await api("GET", "/config");
    ui.config = cfg.config;
  } catch (err) { say(`could not load console info: ${err.message}`, false); return; }
  const info = ui.info;
  $("sim-banner").hidden = info.plant_kind !== "sim";
  $("sim-panel").hidden = info.plant_kind !== "sim";
  const sel = $("mode-select");
  sel.innerHTML = "";
  for (const m of info.modes) { const o = document.createElement("option"); o.value = m; o.textContent = m; sel.appendChild(o); }
  const tsel = $("trajectory-select");
  tsel.innerHTML = "";
  for (const t of info.trajectories) { const o = document.createElement("option"); o.value = t; o.textContent = t; tsel.appendChild(o); }
  if (info.viewer_url) {
    // the 3D view comes through the console's own port (/viewer/): the frame gets a single-use
    // ticket, never the token; redeeming it sets the view's cookie, which the "open" link reuses
    const url = new URL(info.viewer_url, location.href);
    $("viewer-link").href = url.toString();
    api("POST", "/viewer/ticket").then((t) => {
      url.searchParams.set("ticket", t.ticket);
      $("viewer").src = url.toString();
    }, (err) => say(`3D view: ${err.message}`, false));
  } else {
    $("view-panel").hidden = true;
  }
  refreshLease();
}

main();
