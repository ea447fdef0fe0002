// The console's shared state (one object; the modules read it, app.js writes most of it).

export const $ = (id) => document.getElementById(id);

export const fmt = (v, digits = 3) => {
  if (v === null || v === undefined || Number.isNaN(v)) return "—";
  const s = Number(v).toFixed(digits);
  return /^-0\.?0*$/.test(s) ? s.slice(1) : s; // no "-0.00"
};

export const ui = {
  info: null, // GET /info
  config: null, // the controller configuration (limits, staleness, release)
  role: null, // "operator" | "viewer"
  sessionTag: null, // the tag lease views and events show for this tab's session
  name: null, // this tab's display name, as the server knows it
  lease: null,
  state: null, // the state shown (live, or the replay's)
  live: null, // newest live state (kept while replaying)
  targets: null, // active operator targets (gap override, speed limit)
  link: "connecting", // the telemetry link state
  replay: null, // while replaying: { client, runId, t0, t1, position, playing, speed, dragging }
  framesShown: 0, // states rendered (rate measurements)
};

/** Where each message goes: one line per area, so one area never overwrites another's. */
export function say(area, text, ok = true) {
  const m = $(area) || $("message");
  m.textContent = `${new Date().toLocaleTimeString()} ${text}`;
  m.className = `message ${ok ? "ok" : "err"}`;
}
