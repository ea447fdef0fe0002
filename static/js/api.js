// REST client of the console: bearer token, browser session id, JSON errors -> plain words.
// Every URL is relative to the console's root (where static/ lives), so the console works
// under a proxy path (BlueOS, Cockpit) as well as at "/".

/** The console's root URL: this module is ROOT/static/js/api.js. */
export const ROOT = new URL("../../", import.meta.url);

/** A URL under the console's root ("api/v1/state" -> http://host/prefix/api/v1/state). */
export function rootUrl(path) { return new URL(path.replace(/^\//, ""), ROOT); }

/** The websocket URL of ``path`` under the root (ws: or wss: as the page). */
export function wsUrl(path, params) {
  const u = rootUrl(path);
  u.protocol = u.protocol === "https:" ? "wss:" : "ws:";
  for (const [k, v] of Object.entries(params || {})) if (v !== null && v !== undefined) u.searchParams.set(k, v);
  return u.toString();
}

const TOKEN_KEY = "tetherctl.token";
const SESSION_KEY = "tetherctl.session";

function randomId() {
  if (globalThis.crypto && crypto.randomUUID) return crypto.randomUUID();
  return "s" + Math.random().toString(36).slice(2) + Date.now().toString(36);
}

/** Take ?token=… from the URL (Jupyter style), keep it in sessionStorage, strip it from the URL. */
export function initToken() {
  const url = new URL(window.location.href);
  const fromUrl = url.searchParams.get("token");
  if (fromUrl) {
    sessionStorage.setItem(TOKEN_KEY, fromUrl);
    url.searchParams.delete("token");
    history.replaceState(null, "", url.pathname + url.search + url.hash);
  }
  return sessionStorage.getItem(TOKEN_KEY);
}

export function setToken(token) { sessionStorage.setItem(TOKEN_KEY, token); }
export function token() { return sessionStorage.getItem(TOKEN_KEY); }

export function sessionId() {
  let s = sessionStorage.getItem(SESSION_KEY);
  if (!s) { s = randomId().replace(/[^A-Za-z0-9_-]/g, "").slice(0, 64); sessionStorage.setItem(SESSION_KEY, s); }
  return s;
}

const NAME_KEY = "tetherctl.name";

/** The operator's display name (shown to the others in the lease status). */
export function operatorName() {
  const n = (localStorage.getItem(NAME_KEY) || "").trim();
  return /^[\w .@-]{1,40}$/.test(n) ? n : null;
}
export function setOperatorName(name) { localStorage.setItem(NAME_KEY, name.trim().slice(0, 40)); }

export class ApiError extends Error {
  constructor(status, message, body) { super(message); this.status = status; this.body = body; }
}

// field names as a pilot reads them
const LABELS = {
  target_length_m: "length target", gap_override_m: "gap target", max_line_speed_m_s: "speed limit",
  length_m: "release length", speed_m_s: "release speed", mode: "mode", surge_speed_m_s: "ROV speed",
  depth_m: "depth", yaw_rad: "heading", current_m_s: "current",
};
const UNITS = [[/_m_s2$/, " (m/s²)"], [/_m_s$/, " (m/s)"], [/_m$/, " (m)"], [/_s$/, " (s)"], [/_rad$/, " (rad)"]];

/** snake_case names in a message -> words ("limits.max_length_m" -> "max length (m)"). */
export function humanize(text) {
  return String(text).replace(/\b(?:[a-z]+\.)?([a-z]+(?:_[a-z0-9]+)+)\b/g, (_, name) => {
    if (LABELS[name]) return LABELS[name];
    let unit = "";
    for (const [re, u] of UNITS) if (re.test(name)) { unit = u; name = name.replace(re, ""); break; }
    return name.replace(/_/g, " ") + unit;
  });
}

function describe(status, body) {
  const d = body && body.detail;
  if (Array.isArray(d)) {
    return d.map((e) => {
      const loc = (e.loc || []).filter((x) => x !== "body");
      const name = loc.length ? String(loc[loc.length - 1]) : "";
      const msg = String(e.msg || "invalid").replace(/^Input should be/, "must be").replace(/^Value error, /, "");
      return name ? `${LABELS[name] || humanize(name)} ${msg}` : msg;
    }).join("; ");
  }
  if (typeof d === "string") return humanize(d);
  if (status === 401) return "not logged in (credential missing or no longer valid)";
  if (status === 403) return "not allowed for this role";
  return `the console answered ${status}`;
}

export async function api(method, path, body) {
  const headers = { "X-Tether-Session": sessionId() };
  const name = operatorName();
  if (name) headers["X-Tether-Name"] = name;
  const t = token();
  if (t) headers.Authorization = `Bearer ${t}`;
  if (body !== undefined) headers["Content-Type"] = "application/json";
  let res;
  try {
    res = await fetch(rootUrl(`api/v1${path}`), { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
  } catch (err) {
    throw new ApiError(0, "backend unreachable", null);
  }
  let data = null;
  try { data = await res.json(); } catch (_) { data = null; }
  if (!res.ok) throw new ApiError(res.status, describe(res.status, data), data);
  return data;
}
