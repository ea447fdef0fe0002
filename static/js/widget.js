// The Cockpit widget (static/widget.html): gap instrument, length, mode and feeder state, STOP.
// Made for Cockpit's iframe widget: every URL is relative to the console's root, so it works
// under a proxy path; the console must list Cockpit's origin in frame_ancestors
// (TETHER_FRAME_ANCESTORS) to be framed by it.

import { api, initToken, sessionId, token, wsUrl } from "./api.js";
import { Telemetry } from "./telemetry.js";
import { setModeSpecs, showGap, showLength, showMode, Trend } from "./dive.js";
import { classify } from "./alarms.js";
import { $, say, ui } from "./store.js";

window.tetherctl = ui;

function main() {
  initToken();
  const trend = new Trend(1.0);
  $("stop-btn").onclick = async () => {
    try { await api("POST", "/stop"); say("w-message", "STOP: accepted"); } catch (err) { say("w-message", `STOP refused: ${err.message}`, false); }
  };
  if (!token()) { $("link-status").textContent = "no token"; say("w-message", "open the widget with ?token=… (a viewer token is enough to watch; STOP works for every role)", false); return; }
  const show = (s) => {
    ui.state = s;
    ui.framesShown += 1;
    showMode(s);
    showGap(s, trend.push(s.t_s, s.gap_m));
    showLength(s, null);
    const b = $("alarm-banner");
    const top = (s.alarms || []).map((a) => ({ ...a, ...classify(a, s) })).find((a) => a.severity === "critical" && !a.acknowledged_by);
    b.hidden = !top;
    if (top) { b.className = "alarm-banner critical"; b.textContent = `CRITICAL: ${top.why}`; }
  };
  api("GET", "/info").then((info) => { setModeSpecs(info.mode_specs); if (ui.state) showMode(ui.state); }).catch(() => {});
  const t = new Telemetry(
    () => wsUrl("api/v1/ws/telemetry", { token: token(), session: sessionId(), ack: "1" }),
    {
      onSnapshot: (msg) => { ui.role = msg.role; show(msg.state); },
      onFrame: (msg) => show(msg.state),
      onState: (state) => {
        ui.link = state;
        const live = state === "live";
        document.body.classList.toggle("link-down", !live);
        $("link-status").textContent = live ? "live" : state === "auth" ? "logged out" : "offline";
        $("link-status").className = `pill ${live ? "pill-ok" : "pill-bad"}`;
      },
      onAuthFailed: () => say("w-message", "credential no longer valid: open the widget with a new ?token=…", false),
    },
  );
  t.start();
  ui.telemetry = t;
}

main();
