// Alarms that mean something: severities tied to their consequence for the dive, newest first,
// a banner in the top bar, the tab title, a sound (Web Audio) and optional speech; mute;
// acknowledgement is shared by every console (POST /alarms/ack) and stays.

import { $, ui } from "./store.js";

const STRETCHED_NEAR_M = 1.05; // the V is close to stretched (config release.stretched_gap_m - margin)
const FEEDER_CODES = new Set(["feeder_stale", "feeder_fault", "feeder_implausible", "encoder_stall"]);
const RANK = { critical: 3, warning: 2, info: 1, recorded: 0 };

/**
 * The severity that fits the consequence, from the core's alarm and the state it came with.
 * Critical: the ROV dragged at the length limit (maximum length, V stretched or the ROV moving
 * away), a stretched V that no auto-release can relieve, the feeder link lost or faulty while
 * the feeder is powered. Otherwise the core's severity.
 * @returns {{severity: string, why: string}}
 */
export function classify(alarm, state) {
  const s = state || {};
  const core = alarm.severity || "recorded";
  const powered = s.feeder_state ? s.feeder_state === "powered" : s.mode && s.mode !== "hold";
  if (alarm.code === "length_max") {
    const pulling = (s.gap_m ?? 0) >= STRETCHED_NEAR_M || (s.rov_speed_m_s ?? 0) > 0.05;
    if (pulling) return { severity: "critical", why: "ROV dragged at the length limit: no cable left to pay out" };
    return { severity: core, why: "at the maximum length" };
  }
  if (alarm.code === "stretched") {
    if (/impossible|disabled|cannot/i.test(alarm.message || "")) {
      return { severity: "critical", why: "V stretched and no auto-release possible: the ROV pulls on the feeder" };
    }
    return { severity: core, why: "V stretched: auto-release will pay out" };
  }
  if (FEEDER_CODES.has(alarm.code) && powered) {
    return { severity: "critical", why: `feeder ${alarm.code === "feeder_stale" ? "link lost" : "fault"} while powered` };
  }
  return { severity: core, why: alarm.message || alarm.code };
}

export function alarmKey(a) { return `${a.code}@${a.since_t_s}`; }

const SPEAK_KEY = "tetherctl.speak";

/** Optional speech (speechSynthesis) for critical alarms and critical announcements: off by
 * default (the *speak* toggle, remembered), silenced by *Mute* (what is being said stops). */
class Speaker {
  constructor() { this.on = false; this.muted = false; }
  bind(toggle) {
    this.toggle = toggle;
    this.on = localStorage.getItem(SPEAK_KEY) === "on";
    toggle.checked = this.on;
    toggle.onchange = () => {
      this.on = toggle.checked;
      localStorage.setItem(SPEAK_KEY, this.on ? "on" : "off");
      if (!this.on) this.cancel();
    };
  }
  say(text) {
    if (!this.on || this.muted || ui.replay) return false;
    const synth = window.speechSynthesis;
    const Utterance = window.SpeechSynthesisUtterance;
    if (!synth || !Utterance) return false;
    try { synth.speak(new Utterance(text)); return true; } catch (_) { return false; } // no voice
  }
  cancel() { try { if (window.speechSynthesis) window.speechSynthesis.cancel(); } catch (_) { /* none */ } }
}
export const speaker = new Speaker();

/** Beeps through Web Audio: critical repeats every 2 s until acknowledged, a warning once. */
class Sounder {
  constructor() { this.ctx = null; this.muted = false; }
  context() {
    const Ctx = window.AudioContext || window.webkitAudioContext;
    if (!Ctx) return null;
    if (!this.ctx) this.ctx = new Ctx();
    if (this.ctx.state === "suspended") this.ctx.resume().catch(() => {});
    return this.ctx;
  }
  beep(freq, durS = 0.18, when = 0) {
    if (this.muted) return;
    const ctx = this.context();
    if (!ctx) return;
    const o = ctx.createOscillator(), g = ctx.createGain();
    o.type = "square";
    o.frequency.value = freq;
    g.gain.value = 0.08;
    o.connect(g).connect(ctx.destination);
    const t = ctx.currentTime + when;
    o.start(t);
    o.stop(t + durS);
  }
  critical() { this.beep(988); this.beep(740, 0.18, 0.22); }
  warning() { this.beep(660, 0.25); }
}

export class AlarmPanel {
  constructor(ack) {
    this.ack = ack; // (alarm) => Promise
    this.sound = new Sounder();
    this.heard = new Set(); // alarm keys already sounded once
    this.list = [];
    this.baseTitle = document.title;
    this.renderKey = "";
    // browsers allow sound after a gesture: create the context on the first one
    const unlock = () => { this.sound.context(); window.removeEventListener("pointerdown", unlock); };
    window.addEventListener("pointerdown", unlock);
    speaker.bind($("alarm-speak"));
    const mute = $("alarm-mute");
    mute.onclick = () => {
      this.sound.muted = !this.sound.muted;
      speaker.muted = this.sound.muted;
      if (speaker.muted) speaker.cancel();
      mute.textContent = this.sound.muted ? "Unmute" : "Mute";
      mute.setAttribute("aria-pressed", String(this.sound.muted));
    };
    $("ack-all").onclick = () => { for (const a of this.list) if (!a.acknowledged_by) this.ack(a); };
    setInterval(() => this.repeat(), 2000);
  }

  /** The alarms of one state (newest first), with their consequence severities. */
  update(alarms, state) {
    const list = (alarms || []).map((a) => ({ ...a, ...classify(a, state) }));
    list.sort((a, b) => (b.since_t_s ?? -Infinity) - (a.since_t_s ?? -Infinity));
    this.list = list;
    this.render(list, state);
    this.banner(list);
    for (const a of list) {
      const k = alarmKey(a);
      if (this.heard.has(k) || a.acknowledged_by || ui.replay) continue;
      this.heard.add(k);
      if (a.severity === "critical") this.sound.critical(); else if (a.severity === "warning") this.sound.warning();
      this.speak(a);
    }
    if (this.heard.size > 200) this.heard = new Set(list.map(alarmKey));
  }

  repeat() {
    if (ui.replay) return;
    if (this.list.some((a) => a.severity === "critical" && !a.acknowledged_by)) this.sound.critical();
  }

  /** Critical alarms only are spoken (a warning beeps once). */
  speak(a) {
    if (a.severity === "critical") speaker.say(`critical: ${a.why}`);
  }

  banner(list) {
    const b = $("alarm-banner");
    const top = list.filter((a) => !a.acknowledged_by).sort((x, y) => RANK[y.severity] - RANK[x.severity])[0];
    if (!top || (top.severity !== "critical" && top.severity !== "warning")) {
      b.hidden = true;
      document.title = this.baseTitle;
      return;
    }
    const more = list.filter((a) => !a.acknowledged_by).length - 1;
    b.hidden = false;
    b.className = `alarm-banner ${top.severity}`;
    b.textContent = `${top.severity === "critical" ? "CRITICAL" : "WARNING"}: ${top.why}${more > 0 ? ` (+${more})` : ""}`;
    b.title = top.message || top.why;
    document.title = `⚠ ${top.why} · ${this.baseTitle}`;
  }

  render(list, state) {
    const ul = $("alarms");
    const key = list.map((a) => alarmKey(a) + a.severity + (a.acknowledged_by || "")).join("|") + ui.role + !!ui.replay;
    if (key === this.renderKey) return;
    this.renderKey = key;
    ul.innerHTML = "";
    if (!list.length) { ul.innerHTML = '<li class="none">none</li>'; return; }
    for (const a of list) {
      const li = document.createElement("li");
      li.className = `${a.severity}${a.acknowledged_by ? " acked" : ""}`;
      li.dataset.code = a.code;
      // a replayed alarm carries its code only (severity, message and start are not recorded)
      const wall = state && a.since_t_s !== null && a.since_t_s !== undefined && state.wall_time_s
        ? new Date((state.wall_time_s - (state.t_s - a.since_t_s)) * 1000) : null;
      li.innerHTML = '<span class="time"></span><span class="sev"></span><span class="msg"></span><span class="by"></span>';
      li.querySelector(".time").textContent = wall ? wall.toLocaleTimeString() : "";
      li.querySelector(".sev").textContent = a.severity;
      li.querySelector(".msg").textContent = a.why === a.message || !a.message ? `${a.why} (${a.code})` : `${a.why} — ${a.message} (${a.code})`;
      if (a.acknowledged_by) li.querySelector(".by").textContent = `ack: ${a.acknowledged_by}`;
      else if (ui.role === "operator" && !ui.replay) {
        const b = document.createElement("button");
        b.textContent = "ack";
        b.className = "ack cmd";
        b.onclick = () => this.ack(a);
        li.appendChild(b);
      }
      ul.appendChild(li);
    }
  }
}
