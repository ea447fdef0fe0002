// REST client of the console: bearer token, browser session id, JSON errors -> messages.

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

function describe(status, body) {
  const d = body && body.detail;
  if (Array.isArray(d)) {
    return d.map((e) => `${(e.loc || []).filter((x) => x !== "body").join(".") || "body"}: ${e.msg}`).join("; ");
  }
  if (typeof d === "string") return d;
  return `HTTP ${status}`;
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
    res = await fetch(`api/v1${path}`, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
  } catch (err) {
    throw new ApiError(0, "backend unreachable", null);
  }
  let data = null;
  try { data = await res.json(); } catch (_) { data = null; }
  if (!res.ok) throw new ApiError(res.status, `${res.status}: ${describe(res.status, data)}`, data);
  return data;
}
