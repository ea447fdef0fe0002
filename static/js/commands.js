// The feeder's commands (mode, targets, speed limit, armed-and-confirmed release, STOP) and who
// may use them now: a viewer, a replay or a lost link disables them with the reason shown.

import { api, ApiError } from "./api.js";
import { $, fmt, say, ui } from "./store.js";

// every control that commands the live system; STOP stays enabled for everyone
export const COMMAND_CONTROLS = "#controls-panel button, #controls-panel input, #controls-panel select, "
  + "#config-save, #ack-all, #lease-box button, #alarms button";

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
