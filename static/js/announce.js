// Every change this operator did not make is announced, with the reason and who: a STOP from
// elsewhere, another operator's command, a takeover, a lease that expired (feeder to HOLD),
// and the core's own decisions (auto-release, fail-safe, back from a release).

import { speaker } from "./alarms.js";
import { $, ui } from "./store.js";

const MODE = (m) => String(m || "?").replace(/_/g, " ").toUpperCase();
const FRESH_S = 3; // an event this recent explains a mode change seen now

/** The announcement of one server event (an accepted command), or null. */
export function eventText(e, me) {
  const who = e.name || "somebody";
  const b = e.body || {};
  switch (e.action) {
    case "stop": return { text: `STOP by ${who} → feeder HOLD`, level: "critical" };
    case "mode": return { text: `mode ${MODE(b.mode)}${b.target_length_m ? ` (${b.target_length_m} m)` : ""} by ${who}`, level: "warn" };
    case "targets": {
      const parts = [];
      if (b.gap_override_m !== null && b.gap_override_m !== undefined) parts.push(`gap target ${b.gap_override_m} m`);
      if (b.clear_gap_override) parts.push("model gap target");
      if (b.max_line_speed_m_s !== null && b.max_line_speed_m_s !== undefined) parts.push(`speed limit ${b.max_line_speed_m_s} m/s`);
      if (b.target_length_m !== null && b.target_length_m !== undefined) parts.push(`length target ${b.target_length_m} m`);
      return { text: `${parts.join(", ") || "targets"} set by ${who}`, level: "warn" };
    }
    case "release": return { text: `cable release ${b.length_m} m by ${who}`, level: "warn" };
    case "lease.take": {
      // events come before the frame's lease: the holder shown is still the one taken from
      const fromMe = (ui.lease && ui.lease.holder_tag === me.sessionTag) || ui.lastHolderTag === me.sessionTag;
      if (/taken over from/.test(e.reason || "")) return { text: `${who} took over control${fromMe ? " from you" : ` (${e.reason})`}`, level: "critical" };
      return { text: `${who} took control`, level: "info" };
    }
    case "lease.release": return { text: `${who} released control`, level: "info" };
    case "lease.request": return { text: `${who} asks for control`, level: "warn" };
    case "lease.expired+stop": {
      const mine = e.tag === me.sessionTag;
      return { text: `${mine ? "your" : `the`} control lease${mine ? "" : ` of ${who}`} expired (silent) → feeder HOLD`, level: "critical" };
    }
    case "sim.reset": return { text: `simulation reset by ${who}`, level: "warn" };
    case "config": case "config.put": return { text: `controller configuration changed by ${who}`, level: "warn" };
    default:
      if (e.action && e.action.startsWith("sim.")) return null; // driving the simulated ROV: not the feeder
      if (e.action && e.action.startsWith("alarm")) return null;
      return { text: `${e.action} by ${who}`, level: "info" };
  }
}

/** Events to announce: newer than ``seenId``, not made by this session (a lease expiry always). */
export function newEvents(events, seenId, me) {
  return (events || []).filter((e) => e.id > seenId && (e.tag !== me.sessionTag || e.action === "lease.expired+stop"));
}

/**
 * The core's own decisions between two consecutive states: what changed without a command
 * (``recent``: the server's events, ``fresh`` when they are recent enough to explain it).
 * @returns {{text: string, level: string}[]}
 */
export function coreChanges(prev, s, recent, me) {
  const out = [];
  if (!prev || !s) return out;
  const explained = (recent || []).some((e) => e.fresh);
  if (!prev.failsafe && s.failsafe) {
    const cause = (s.alarms || []).find((a) => a.severity === "critical");
    out.push({ text: `FAIL-SAFE: feeder held — ${cause ? cause.message || cause.code : "an input is stale"}`, level: "critical" });
  } else if (prev.failsafe && !s.failsafe) {
    out.push({ text: "fail-safe cleared: inputs fresh again", level: "info" });
  }
  if (prev.mode !== s.mode && !explained) {
    if (s.mode === "release" && prev.mode !== "release") {
      // the core releases by itself for one reason only: the V stretched for release.stretched_time_s
      // (its "stretched" alarm is raised only when no release can start, so it is rarely there)
      const gap = typeof s.gap_m === "number" ? ` (gap ${s.gap_m.toFixed(2)} m)` : "";
      const left = typeof s.release_remaining_m === "number" ? ` ${s.release_remaining_m.toFixed(1)} m` : "";
      out.push({ text: `auto-release by the controller: the V-system was stretched${gap}, paying out${left}`, level: "critical", kind: "mode" });
    } else if (prev.mode === "release") {
      out.push({ text: `cable release finished → ${MODE(s.mode)}`, level: "info", kind: "mode" });
    } else if (s.mode === "hold" && !s.failsafe) {
      out.push({ text: `feeder to HOLD by the controller (from ${MODE(prev.mode)})`, level: "critical", kind: "mode" });
    } else if (!s.failsafe) {
      out.push({ text: `mode ${MODE(prev.mode)} → ${MODE(s.mode)} (not by you)`, level: "warn", kind: "mode" });
    }
  }
  return out;
}

export class Announcer {
  constructor(onCritical) {
    this.seenId = null; // null until the first snapshot: what was before is not news
    this.prev = null;
    this.recent = []; // [{id, seenMs, action, tag}]
    this.onCritical = onCritical;
    this.pending = []; // mode changes waiting for the event that may explain them
    setInterval(() => this.flush(), 250);
    ui.announcer = this; // for the tests and the console's debugging (window.tetherctl)
    $("announce-clear").onclick = () => { $("announcements").innerHTML = ""; $("announce-box").hidden = true; };
  }

  me() { return { sessionTag: ui.sessionTag }; }

  /** A frame's events (the server's newest accepted commands). */
  events(events) {
    if (!events) return;
    const maxId = events.reduce((m, e) => Math.max(m, e.id), 0);
    if (this.seenId === null) { this.seenId = maxId; return; }
    // events that can explain a feeder change (driving the simulated ROV cannot)
    for (const e of events) {
      if (e.id > this.seenId && !/^sim\.(rov|current)$/.test(e.action)) this.recent.push({ ...e, seenMs: performance.now() });
    }
    for (const e of newEvents(events, this.seenId, this.me())) {
      const a = eventText(e, this.me());
      if (a) this.add(a, e.wall_time_s);
    }
    this.seenId = Math.max(this.seenId, maxId);
  }

  /** A live state: the core's decisions since the previous one. */
  state(s) {
    const now = performance.now();
    this.recent = this.recent.filter((e) => now - e.seenMs < FRESH_S * 1000);
    const recent = this.recent.map((e) => ({ ...e, fresh: true }));
    if (ui.ownCommandMs && now - ui.ownCommandMs < FRESH_S * 1000) recent.push({ fresh: true, tag: ui.sessionTag });
    for (const a of coreChanges(this.prev, s, recent, this.me())) {
      // a command's event can reach us a frame after its effect: wait a little for it
      if (a.kind === "mode") this.pending.push({ a, atMs: now, wall: s.wall_time_s });
      else this.add(a, s.wall_time_s);
    }
    this.prev = s;
    this.flush();
  }

  flush() {
    const now = performance.now();
    const own = ui.ownCommandMs || -Infinity;
    this.pending = this.pending.filter((p) => {
      if (now - p.atMs < 700) return true;
      const explained = own >= p.atMs - FRESH_S * 1000
        || this.recent.some((e) => e.seenMs >= p.atMs - FRESH_S * 1000 && e.seenMs <= p.atMs + 700);
      if (!explained) this.add(p.a, p.wall);
      return false;
    });
  }

  reset() { this.prev = null; }

  add(a, wallS) {
    const ul = $("announcements");
    const li = document.createElement("li");
    li.className = a.level;
    const t = document.createElement("span");
    t.className = "time";
    t.textContent = new Date((wallS || Date.now() / 1000) * 1000).toLocaleTimeString();
    li.append(t, a.text);
    ul.prepend(li);
    while (ul.children.length > 6) ul.lastChild.remove();
    $("announce-box").hidden = false;
    if (a.level === "critical") {
      speaker.say(a.text.replace(/→/g, "to").replace(/—/g, ","));
      if (this.onCritical) this.onCritical(a);
    }
  }
}
