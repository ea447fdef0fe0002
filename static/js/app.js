// tetherctl operator console: composition of the modules (one concern each).
//   api.js        REST client, token, session, relative URLs, errors in plain words
//   telemetry.js  the telemetry websocket and the link state that follows the frames
//   store.js      shared state, per-area message lines
//   dive.js       the dive view's instruments (gap, length, ROV, mode and feeder state)
//   alarms.js     alarm severities by consequence, list, banner, sound, speech, title
//   announce.js   changes made by somebody else or by the core, announced
//   commands.js   feeder commands, permissions with their reason
//   lease.js      the control lease box
//   sim.js        simulation driving and reset
//   plots.js      uPlot charts
//   replay.js     recorded runs replayed in this tab
//   viewer3d.js   the 3D view, collapsible, paused and bounded
//   setup.js      setup view (diagnostics) and the view switch
//   config.js     controller configuration editor

import { api, initToken, operatorName, sessionId, setOperatorName, setToken, token, wsUrl } from "./api.js";
import { Telemetry } from "./telemetry.js";
import { Plots } from "./plots.js";
import { SimDriver, trajectoryText } from "./sim.js";
import { ConfigEditor } from "./config.js";
import { ReplayUI } from "./replay.js";
import { $, say, ui } from "./store.js";
import { setModeSpecs, showAges, showFrameAge, showGap, showLength, showMode, showRov, Trend } from "./dive.js";
import { AlarmPanel } from "./alarms.js";
import { Announcer } from "./announce.js";
import { applyLimits, applyPermissions, makeCommand, showModeSelect, showTargets, showUsv, wireCommands } from "./commands.js";
import { refreshLease, showLease, wireLease } from "./lease.js";
import { View3D } from "./viewer3d.js";
import { showDiagnostics, showRate, wireViews } from "./setup.js";

// exposed for tests and the curious
window.tetherctl = ui;

const trend = new Trend(1.0);
let telemetry = null;

function maxAges() {
  const st = ui.config && ui.config.staleness;
  return {
    flex: st ? st.flex_max_age_s : 0.5,
    feeder: st ? st.feeder_max_age_s : 0.3,
    vehicle: st ? st.vehicle_max_age_s : 3.0,
  };
}

const linkDown = () => ui.link !== "live" && !ui.replay;

/** Render one state (live or replayed) in both views. */
function showState(s) {
  ui.state = s;
  ui.framesShown += 1;
  showMode(s);
  showGap(s, trend.push(s.t_s, s.gap_m));
  showLength(s, ui.config && ui.config.limits ? ui.config.limits.max_length_m : null);
  showRov(s);
  showAges(s, maxAges(), linkDown());
  showModeSelect(s.mode);
  showUsv(s);
  ui.alarms.update(s.alarms, s);
  if (s.sim) $("trajectory-status").textContent = trajectoryText(s.sim);
  showDiagnostics(s);
}

// ------------------------------------------------------------------ link state

function showLogin(reason) {
  $("login-reason").textContent = reason || "No token.";
  $("login").hidden = false;
  $("gone").hidden = true;
}

function setLink(state, detail) {
  ui.link = state === "live" ? "live" : state;
  const pill = $("link-status");
  const live = state === "live";
  document.body.classList.toggle("link-down", !live);
  pill.textContent = live ? "live" : state === "connecting" ? "connecting…" : state === "auth" ? "logged out" : "offline";
  pill.className = `pill ${live ? "pill-ok" : state === "connecting" ? "pill-warn" : "pill-bad"}`;
  pill.title = state === "stale" ? "no frames: the console does not answer" : "telemetry link";
  if (live) { $("gone").hidden = true; $("login").hidden = true; }
  else if (state === "stale") {
    $("gone").hidden = false;
    $("gone-title").textContent = "No frames.";
    $("gone-detail").textContent = "tetherctl does not answer: the values shown are old.";
    $("gone-retry-text").hidden = true;
  } else if (state === "closed" && detail.attempt >= 2 && $("login").hidden) {
    $("gone").hidden = false;
    $("gone-title").textContent = "Backend gone.";
    $("gone-detail").textContent = `The console lost its connection to tetherctl (attempt ${detail.attempt}).`;
    $("gone-retry-text").hidden = false;
  }
  showAges(ui.state || { ages: {} }, maxAges(), linkDown());
  applyPermissions();
}

// ------------------------------------------------------------------ start

async function loadInfo(view3d) {
  if (ui.info) return;
  try {
    ui.info = await api("GET", "/info");
    const cfg = await api("GET", "/config");
    ui.config = cfg.config;
  } catch (err) { say("message", `could not load console info: ${err.message}`, false); return; }
  const info = ui.info;
  setModeSpecs(info.mode_specs);
  if (ui.state) showMode(ui.state); // the badge of the state shown, now with the table
  applyLimits(ui.config);
  $("sim-banner").hidden = info.plant_kind !== "sim" || !!ui.replay;
  $("sim-panel").hidden = info.plant_kind !== "sim";
  // hardware chosen but not described yet (the BlueOS image's first start): say what to do
  $("setup-banner").textContent = info.setup_required ? `SETUP REQUIRED · ${info.setup_required}` : "";
  $("setup-banner").hidden = !info.setup_required;
  const sel = $("mode-select");
  sel.innerHTML = "";
  for (const m of info.modes) { const o = document.createElement("option"); o.value = m; o.textContent = m; sel.appendChild(o); }
  if (ui.state) sel.value = ui.state.mode;
  const tsel = $("trajectory-select");
  tsel.innerHTML = "";
  for (const t of info.trajectories) { const o = document.createElement("option"); o.value = t; o.textContent = t; tsel.appendChild(o); }
  view3d.configure(info.viewer_url);
  showHints(info);
  refreshLease();
  applyPermissions();
}

function showHints(info) {
  if (localStorage.getItem("tetherctl.hints") === "done" || ui.role !== "operator") return;
  const steps = ["1. Take control (top right)", "2. Mode gap → Set mode", info.plant_kind === "sim" ? "3. Start a trajectory (Simulation)" : "3. Dive"];
  $("hint-text").textContent = steps.join(" · ") + ". STOP (red, top right) holds the feeder at any time.";
  $("hints").hidden = false;
  $("hints-close").onclick = () => { localStorage.setItem("tetherctl.hints", "done"); $("hints").hidden = true; };
}

function main() {
  initToken();
  const command = makeCommand(() => showLogin("Your credential is no longer valid (the console restarted?): log in again."));
  ui.alarms = new AlarmPanel((a) => command(`acknowledge ${a.code}`, "POST", "/alarms/ack", { code: a.code, since_t_s: a.since_t_s }));
  wireCommands(command);
  wireLease(command);
  const nameInput = $("operator-name");
  nameInput.value = operatorName() || "";
  nameInput.onchange = () => { setOperatorName(nameInput.value); say("message", `name: ${operatorName() || "(default)"} (used for new commands)`); };
  $("login-go").onclick = () => {
    setToken($("login-token").value.trim());
    $("login").hidden = true;
    if (telemetry) telemetry.retryNow(); else location.reload();
  };
  $("login-token").onkeydown = (e) => { if (e.key === "Enter") $("login-go").click(); };
  applyPermissions();
  if (!token()) { showLogin("No token."); setLink("auth", {}); return; }

  const plots = new Plots($("plots"), $("plots-dive"));
  ui.plots = plots;
  $("plot-window").onchange = (e) => plots.setWindow(Number(e.target.value));
  plots.setWindow(Number($("plot-window").value));
  const view3d = new View3D();
  const announcer = new Announcer();
  wireViews((view) => { setTimeout(plots.resize, 0); if (view === "setup" && ui.state) showDiagnostics(ui.state); });

  telemetry = new Telemetry(
    () => wsUrl("api/v1/ws/telemetry", { token: token(), session: sessionId(), ack: "1", name: operatorName() }),
    {
      onSnapshot: (msg) => {
        ui.role = msg.role;
        ui.sessionTag = msg.session_tag;
        ui.name = msg.name;
        $("role").textContent = msg.role;
        document.body.classList.toggle("readonly", msg.role !== "operator");
        showLease(msg.lease);
        showTargets(msg.targets);
        announcer.events(msg.events);
        announcer.reset();
        ui.live = msg.state;
        if (!ui.replay) { showState(msg.state); plots.push(msg.state); announcer.state(msg.state); }
        ui.lastFrameMs = performance.now();
        applyPermissions();
        loadInfo(view3d);
      },
      onFrame: (msg) => {
        // the live link stays open during a replay (link state, lease, the live STOP) but
        // the values and plots show the replay
        ui.lastFrameMs = performance.now();
        ui.live = msg.state;
        announcer.events(msg.events);
        if (msg.targets) showTargets(msg.targets);
        if (!ui.replay) { showState(msg.state); plots.push(msg.state); announcer.state(msg.state); }
        if (msg.lease) showLease({ ...ui.lease, ...msg.lease, you_hold_it: msg.lease.holder_tag === ui.sessionTag });
      },
      onState: (state, detail) => setLink(state, detail),
      onAuthFailed: (reason, code) => {
        showLogin(code === 4403
          ? `This session belongs to another credential (${reason}): log in again.`
          : "Your credential is no longer valid (expired, or the console restarted with new tokens): log in again.");
      },
    },
  );
  telemetry.start();
  ui.telemetry = telemetry;
  $("retry-now").onclick = () => telemetry.retryNow();
  let rateFrames = 0, rateT = performance.now();
  setInterval(() => {
    showFrameAge(ui.lastFrameMs, linkDown());
    if (ui.link === "closed") $("gone-retry").textContent = telemetry.retryInS().toFixed(1);
    const now = performance.now();
    if (now - rateT >= 2000) { showRate(((ui.framesShown - rateFrames) * 1000) / (now - rateT)); rateFrames = ui.framesShown; rateT = now; }
  }, 250);
  new SimDriver(command, () => ui);
  ui.configEditor = new ConfigEditor((text, ok = true) => say("setup-message", text, ok));
  ui.replayUI = new ReplayUI({
    showState,
    plots,
    onChange: (replaying) => {
      applyPermissions();
      announcer.reset();
      if (replaying) $("tab-dive").click();
    },
  });
}

main();
