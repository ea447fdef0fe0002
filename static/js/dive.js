// The dive view's instruments: the gap (value, target, the ±band in colour, trend), the
// deployed length with PAY OUT / HAUL IN, the ROV's speed and depth, the mode and the feeder
// state in the top bar, the input ages. Also used by the Cockpit widget (widget.js).

import { $, fmt } from "./store.js";

export const GAP_BAND_M = 0.15; // "in band": |gap - target| <= 0.15 m (the evaluation's band)
const SCALE_MAX_M = 1.3; // the gap scale: 0 .. beyond the stretched threshold
// the modes whose drive is powered (the speed loop drives the motor), from the core's mode
// table as /info serves it (mode_specs): their badge is "auto"
let poweredModes = new Set();

/** The served mode table (GET /info's mode_specs). */
export function setModeSpecs(specs) {
  poweredModes = new Set((specs || []).filter((s) => s.drive === "powered").map((s) => s.mode));
}

/** A short trend of the gap: m/s over about one second of states. */
export class Trend {
  constructor(windowS = 1.0) { this.windowS = windowS; this.points = []; }
  push(t, v) {
    if (v === null || v === undefined) { this.points.length = 0; return null; }
    if (this.points.length && t < this.points[this.points.length - 1][0]) this.points.length = 0;
    this.points.push([t, v]);
    while (this.points.length > 2 && t - this.points[0][0] > this.windowS) this.points.shift();
    const [t0, v0] = this.points[0];
    return t - t0 > 0.2 ? (v - v0) / (t - t0) : null;
  }
}

export function bandClass(gap, target) {
  if (gap === null || gap === undefined || target === null || target === undefined) return "";
  const d = Math.abs(gap - target);
  return d <= GAP_BAND_M ? "in-band" : d <= 2 * GAP_BAND_M ? "near-band" : "out-band";
}

const pct = (v) => `${(100 * Math.min(SCALE_MAX_M, Math.max(0, v))) / SCALE_MAX_M}%`;

/** The gap instrument inside ``root`` (elements found by id: gap-value, gap-band, ...). */
export function showGap(s, trendMs, ids = {}) {
  const id = (k) => $(ids[k] || k);
  const gap = s.gap_m, target = s.target_gap_m;
  id("gap-value").textContent = fmt(gap, 3);
  id("target-gap-value").textContent = fmt(target, 2);
  const inst = id("gap-instrument");
  inst.classList.remove("in-band", "near-band", "out-band");
  const cls = bandClass(gap, target);
  if (cls) inst.classList.add(cls);
  const dev = id("gap-deviation");
  if (dev) dev.textContent = gap !== null && target !== null && gap !== undefined && target !== undefined
    ? `(${gap - target >= 0 ? "+" : "−"}${Math.abs(gap - target).toFixed(2)})` : "";
  const band = id("gap-band"), mark = id("gap-target-mark"), marker = id("gap-marker");
  if (target !== null && target !== undefined) {
    band.hidden = false; mark.hidden = false;
    band.style.left = pct(target - GAP_BAND_M);
    band.style.width = `calc(${pct(target + GAP_BAND_M)} - ${pct(target - GAP_BAND_M)})`;
    mark.style.left = pct(target);
  } else { band.hidden = true; mark.hidden = true; }
  if (gap !== null && gap !== undefined) { marker.hidden = false; marker.style.left = pct(gap); } else marker.hidden = true;
  const tr = id("gap-trend");
  if (trendMs === null || trendMs === undefined) { tr.textContent = "·"; tr.title = "gap trend: —"; }
  else {
    tr.textContent = trendMs > 0.02 ? "↑" : trendMs < -0.02 ? "↓" : "→";
    tr.title = `gap trend ${trendMs >= 0 ? "+" : ""}${trendMs.toFixed(2)} m/s`;
  }
}

export function modeClass(mode) {
  if (mode === "hold") return "mode-hold";
  if (mode === "release") return "mode-release";
  if (poweredModes.has(mode)) return "mode-auto";
  return "mode-other";
}

export function showMode(s, badgeId = "mode-badge", feederId = "feeder-state") {
  const badge = $(badgeId);
  const extra = s.mode === "release" && s.previous_mode ? ` → ${s.previous_mode}` : "";
  badge.textContent = (s.failsafe ? "FAIL-SAFE " : "") + String(s.mode || "—").replace(/_/g, " ") + extra;
  badge.className = `state-badge ${modeClass(s.mode)}`;
  const fs = $(feederId);
  if (fs) {
    const state = s.feeder_state || "unknown";
    fs.textContent = state === "free-wheel" ? "FREE-WHEEL" : state.toUpperCase();
    fs.className = `state-badge feeder fs-${state}`;
  }
}

export function payoutText(speed) {
  if (speed === null || speed === undefined) return ["—", "still"];
  if (speed > 0.01) return [`PAY OUT ${speed.toFixed(2)} m/s`, "out"];
  if (speed < -0.01) return [`HAUL IN ${(-speed).toFixed(2)} m/s`, "in"];
  return ["STOPPED", "still"];
}

export function showLength(s, maxLength, ids = {}) {
  const id = (k) => $(ids[k] || k);
  id("length-value").textContent = fmt(s.length_m, 2);
  const proof = id("length-proof");
  if (proof) proof.hidden = s.length_certain !== false; // issue 20: carried over, not counted
  const tl = id("target-length-value");
  if (tl) tl.textContent = fmt(s.target_length_m, 2);
  const mx = id("max-length-value");
  if (mx) mx.textContent = fmt(maxLength, 1);
  const [text, cls] = payoutText(s.feeder_speed_m_s);
  const p = id("payout");
  p.textContent = text;
  p.className = `payout value ${cls}`;
  const fsv = id("feeder-speed-value");
  if (fsv) fsv.textContent = fmt(s.feeder_speed_m_s, 2);
}

export function ageClass(ageS, maxS) {
  if (ageS === null || ageS === undefined) return "none";
  if (ageS > maxS) return "red";
  if (ageS > 0.5 * maxS) return "amber";
  return "";
}

export function showRov(s) {
  $("rov-speed-value").textContent = fmt(s.rov_speed_m_s, 2);
  $("depth-value").textContent = fmt(s.depth_m, 2);
}

/** Input ages; when the link is down every chip is red (the ages are as old as the link). */
export function showAges(s, maxAges, linkDown) {
  for (const k of ["flex", "feeder", "vehicle"]) {
    const age = s.ages ? s.ages[`${k}_s`] : null;
    const el = $(`age-${k}`);
    el.textContent = `${k} ${age === null || age === undefined ? "never" : `${(age * 1000).toFixed(0)} ms`}`;
    el.className = `age ${linkDown ? "red" : ageClass(age, maxAges[k])}`;
  }
  $("failsafe").hidden = !s.failsafe;
}

export function showFrameAge(lastFrameMs, linkDown) {
  const el = $("age-frame");
  if (!lastFrameMs) { el.textContent = "frame —"; el.className = `age ${linkDown ? "red" : "none"}`; return; }
  const age = (performance.now() - lastFrameMs) / 1000;
  el.textContent = `frame ${age < 10 ? `${(age * 1000).toFixed(0)} ms` : `${age.toFixed(0)} s`}`;
  el.className = `age ${linkDown ? "red" : ageClass(age, 1.0)}`;
}
