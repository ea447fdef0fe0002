// The feeder's commands (mode, targets, speed limit, armed-and-confirmed release, STOP) and who
// may use them now: a viewer, a replay or a lost link disables them with the reason shown.

import { api, ApiError } from "./api.js";
import { $, fmt, say, ui } from "./store.js";

// every control that commands the live system; STOP stays enabled for everyone
export const COMMAND_CONTROLS = "#controls-panel button, #controls-panel input, #controls-panel select, "
  + "#config-save, #ack-all, #lease-box button, #alarms button, "
  + "#length-proof-panel button, #length-proof-panel input";

/** Why commands are disabled now ('' when they are not). */
export function disabledReason() {
  if (ui.replay) return "Replay: commands are disabled; STOP still acts on the LIVE system.";
  if (ui.role === "viewer") return "Viewer: read only. Commands need an operator token (STOP works for everyone).";
  if (ui.link !== "live") return "No live link: commands are disabled until frames flow again.";
  return "";
}

export function applyPermissions() {
  const reason = disabledReason();
  const r = $("readonly-reason");
  r.textContent = reason;
  r.hidden = !reason;
  for (const el of document.querySelectorAll(COMMAND_CONTROLS)) {
    if (el.id === "operator-name") continue;
    if (reason) {
      if (!el.disabled) { el.dataset.permDisabled = "1"; el.disabled = true; }
      el.title = reason;
    } else if (el.dataset.permDisabled) {
      delete el.dataset.permDisabled;
      el.disabled = false;
      el.removeAttribute("title");
    }
  }
}

/** Send a command; its answer goes to ``area``'s message line. Returns the answer or null. */
export function makeCommand(onAuthLost) {
  return async function command(label, method, path, body, area = "message") {
    if (ui.replay && path !== "/stop") {
      say(area, `${label}: commands are disabled during a replay (Back to live first)`, false);
      return null;
    }
    ui.ownCommandMs = performance.now();
    try {
      const r = await api(method, path, body);
      say(area, `${label}: accepted`);
      return r;
    } catch (err) {
      say(area, `${label} refused: ${err.message}`, false);
      if (err instanceof ApiError && err.status === 401) onAuthLost();
      return null;
    }
  };
}

/** The mode select follows the current mode unless the pilot is choosing one. */
export function showModeSelect(mode) {
  const sel = $("mode-select");
  if (document.activeElement === sel || (ui.modeEditMs && performance.now() - ui.modeEditMs < 8000)) return;
  if (mode && sel.value !== mode && [...sel.options].some((o) => o.value === mode)) sel.value = mode;
}

export function showTargets(t) {
  ui.targets = t || ui.targets;
  if (!ui.targets) return;
  const parts = [];
  const g = ui.targets.gap_override_m, v = ui.targets.max_line_speed_m_s;
  parts.push(g === null || g === undefined ? "model gap target" : `gap override ${fmt(g, 2)} m`);
  if (v !== null && v !== undefined) parts.push(`speed limit ${fmt(v, 2)} m/s`);
  $("targets-active").textContent = parts.join(" · ");
}

export function wireCommands(command) {
  $("stop-btn").onclick = () => command("STOP", "POST", "/stop");
  $("mode-select").onchange = () => { ui.modeEditMs = performance.now(); };
  $("apply-mode").onclick = async () => {
    const mode = $("mode-select").value;
    const body = { mode };
    const tl = $("target-length").value;
    if (mode === "length" && tl !== "") body.target_length_m = Number(tl);
    await command(`mode ${mode}`, "PUT", "/mode", body);
    ui.modeEditMs = 0;
  };
  $("apply-gap").onclick = () => command("gap target", "PUT", "/targets", { gap_override_m: Number($("gap-override").value) });
  $("clear-gap").onclick = () => command("model gap target", "PUT", "/targets", { clear_gap_override: true });
  $("apply-speed").onclick = () => command("speed limit", "PUT", "/targets", { max_line_speed_m_s: Number($("speed-limit").value) });
  // issue 20: prove a length that was carried over (a restart, a jump)
  $("length-confirm").onclick = () =>
    command("confirm length", "POST", "/length/reference", { confirm: true }, "length-message");
  $("length-set").onclick = () => {
    const v = $("length-reference").value;
    if (v === "" || !(Number(v) >= 0)) { say("length-message", "set length: give the length read at the mark, m", false); return; }
    command(`length ${Number(v)} m`, "POST", "/length/reference", { length_m: Number(v) }, "length-message");
  };
  $("usv-follow-on").onclick = () => command("USV follow", "PUT", "/usv/follow", { enabled: true });
  $("usv-follow-off").onclick = () => command("USV hold", "PUT", "/usv/follow", { enabled: false });

  // cable release: arm, then confirm within release_confirm_s, else it disarms by itself
  const arm = $("release-arm");
  const confirm = $("release-confirm");
  const disarm = (why) => {
    clearInterval(ui.armTimer);
    ui.armTimer = null;
    confirm.hidden = true;
    arm.hidden = false;
    if (why) say("message", why, false);
  };
  arm.onclick = () => {
    if (disabledReason()) { say("message", disabledReason(), false); return; }
    const length = Number($("release-length").value);
    const speed = Number($("release-speed").value);
    if (!(length > 0) || !(speed > 0)) { say("message", "release: give a length and a speed > 0", false); return; }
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
}

const USV_TEXT = { off: "NOT STEERED", holding: "HOLDING", following: "FOLLOWING", held: "HELD (stale input)" };

/** Plan view (issue 14): the ROV's and the USV's recent tracks, north up, the USV's band
 * (usv.outer_m) around it, scaled to fit; points a step apart, bounded. */
export const plan = { rov: [], usv: [], max: 600, outerM: 8 };
ui.plan = plan; // window.tetherctl.plan: what the page has drawn

function pushPoint(track, n, e) {
  if (n === null || n === undefined || e === null || e === undefined) return;
  const last = track[track.length - 1];
  if (last && Math.hypot(last[0] - n, last[1] - e) < 0.25) return;
  track.push([n, e]);
  if (track.length > plan.max) track.shift();
}

function drawPlan() {
  const c = $("plan-view");
  const ctx = c.getContext("2d");
  ctx.fillStyle = "#0e1620";
  ctx.fillRect(0, 0, c.width, c.height);
  const pts = plan.rov.concat(plan.usv);
  if (!pts.length) return;
  let [n0, n1, e0, e1] = [Infinity, -Infinity, Infinity, -Infinity];
  for (const [n, e] of pts) { n0 = Math.min(n0, n); n1 = Math.max(n1, n); e0 = Math.min(e0, e); e1 = Math.max(e1, e); }
  const span = Math.max(n1 - n0, e1 - e0, 2 * plan.outerM + 2);
  const k = (Math.min(c.width, c.height) - 12) / span;
  const cn = (n0 + n1) / 2, ce = (e0 + e1) / 2;
  const xy = ([n, e]) => [c.width / 2 + (e - ce) * k, c.height / 2 - (n - cn) * k];
  const line = (track, colour) => {
    ctx.strokeStyle = colour; ctx.lineWidth = 1.5; ctx.beginPath();
    track.forEach((p, i) => { const [x, y] = xy(p); if (i) ctx.lineTo(x, y); else ctx.moveTo(x, y); });
    ctx.stroke();
  };
  line(plan.usv, "#f0f0f5");
  line(plan.rov, "#3c78e6");
  const u = plan.usv[plan.usv.length - 1];
  if (u) {
    const [x, y] = xy(u);
    ctx.strokeStyle = "#5a6b7c"; ctx.setLineDash([3, 3]); ctx.beginPath();
    ctx.arc(x, y, plan.outerM * k, 0, 2 * Math.PI); ctx.stroke(); ctx.setLineDash([]);
  }
}

/** The USV carrying the feeder (issue 14): shown only when there is one. */
export function showUsv(s) {
  const row = $("usv-row");
  const state = s.usv_state || "none";
  row.hidden = state === "none";
  if (row.hidden) return;
  const badge = $("usv-state");
  badge.textContent = USV_TEXT[state] || state.toUpperCase();
  badge.className = `state-badge usv usv-${state}`;
  $("usv-offset").textContent = s.usv_offset_m === null || s.usv_offset_m === undefined
    ? "offset —" : `offset ${fmt(s.usv_offset_m, 1)} m`;
  if (s.plan) {
    pushPoint(plan.rov, s.plan.rov_north_m, s.plan.rov_east_m);
    pushPoint(plan.usv, s.plan.usv_north_m, s.plan.usv_east_m);
    if (ui.config && ui.config.usv) plan.outerM = ui.config.usv.outer_m;
    drawPlan();
  }
}

/** Input bounds from the controller's configuration (what the core accepts, no more). */
export function applyLimits(config) {
  if (!config) return;
  const lim = config.limits || {};
  if (lim.max_line_speed_m_s) $("speed-limit").max = String(lim.max_line_speed_m_s);
  if (lim.max_length_m) { $("target-length").max = String(lim.max_length_m); }
  if (lim.min_length_m) { $("target-length").min = String(lim.min_length_m); }
  const rel = config.release || {};
  if (rel.max_speed_m_s) $("release-speed").max = String(rel.max_speed_m_s);
}
