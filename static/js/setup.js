// The setup view (configuration, recorded runs, diagnostics: loop timing, raw counts, links)
// and the Dive / Setup switch. Engineering numbers live here, not in the dive view.

import { $, fmt, ui } from "./store.js";

export function showDiagnostics(s) {
  if ($("setup-view").hidden) return; // nobody looks: skip the work
  const proven = s.length_certain !== false;
  const pill = $("length-proof-state");
  pill.textContent = proven ? "proven" : "NOT PROVEN";
  pill.classList.toggle("pill-warn", !proven);
  $("length-shown").textContent = fmt(s.length_m, 2);
  $("mode-value").textContent = s.mode + (s.previous_mode && s.mode === "release" ? ` (then ${s.previous_mode})` : "");
  $("flex-value").textContent = s.flex_counts ?? "—";
  $("flex-signal-value").textContent = fmt(s.flex_signal, 3);
  $("pwm-value").textContent = fmt(s.pwm_command, 3);
  $("release-left-value").textContent = fmt(s.release_remaining_m, 2);
  $("rov-source-value").textContent = s.rov_speed_source || "—";
  const l = s.loop || {};
  $("loop-value").textContent = `${fmt(l.loop_hz, 0)} Hz · jitter p99 ${fmt(l.period_jitter_p99_ms, 2)} ms · max ${fmt(l.period_jitter_max_ms, 2)} ms · overruns ${l.overruns ?? "—"}`;
  $("compute-value").textContent = `p50 ${fmt(l.tick_compute_p50_ms, 2)} ms · p99 ${fmt(l.tick_compute_p99_ms, 2)} ms`;
  $("links-value").textContent = Object.entries(s.links || {})
    .map(([k, v]) => `${k} ${v.state} (${v.frames_ok} ok, ${v.frames_bad} bad)`).join(" · ") || "—";
}

export function showRate(hz) { $("rate-value").textContent = `${hz.toFixed(1)} states/s shown`; }

export function wireViews(onShow) {
  const show = (view) => {
    const dive = view === "dive";
    $("dive-view").hidden = !dive;
    $("setup-view").hidden = dive;
    $("tab-dive").classList.toggle("active", dive);
    $("tab-setup").classList.toggle("active", !dive);
    ui.view = view;
    onShow(view);
  };
  $("tab-dive").onclick = () => show("dive");
  $("tab-setup").onclick = () => show("setup");
  return show;
}
