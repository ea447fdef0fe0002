// Telemetry websocket: reconnection with bounded back-off, "retry now", and a link state that
// follows the frames themselves (newest frame wins).
//
// Link states (onState): "connecting" (socket opening), "live" (frames arrive), "stale" (the
// socket is open but no frame for STALE_S: a frozen server, a Wi-Fi drop), "closed" (socket
// gone, next try scheduled), "auth" (the credential was refused: 4401/4403). Any frame makes
// the link live again at once, whatever the state before.

export const STALE_S = 1.5; // the server sends 25 frames/s and a pong a second
const MAX_BACKOFF_S = 5;

export class Telemetry {
  /**
   * @param {() => string} urlFn  builds the ws URL (token and session as query parameters)
   * @param {object} handlers  onSnapshot(msg), onFrame(msg), onState(state, info), onAuthFailed(reason)
   */
  constructor(urlFn, handlers) {
    this.urlFn = urlFn;
    this.h = handlers;
    this.ws = null;
    this.attempt = 0;
    this.retryAt = 0;
    this.retryTimer = null;
    this.lastMessageMs = 0;
    this.lastFrameMs = 0;
    this.state = "connecting";
    this.stopped = false;
    this.pingTimer = null;
    this.frames = 0; // frames received (rate measurements)
    this.watch = setInterval(() => this.checkStale(), 250);
  }

  start() { this.connect(); }

  setState(state, info = {}) {
    if (state === this.state && state !== "closed") return;
    this.state = state;
    this.h.onState(state, info);
  }

  connect() {
    if (this.stopped) return;
    clearTimeout(this.retryTimer);
    this.retryTimer = null;
    this.setState("connecting", { attempt: this.attempt });
    this.connectingSince = performance.now();
    let ws;
    try { ws = new WebSocket(this.urlFn()); } catch (err) { this.scheduleRetry(); return; }
    this.ws = ws;
    ws.onopen = () => {
      this.pingTimer = setInterval(() => {
        if (ws.readyState === WebSocket.OPEN) ws.send('{"type":"ping"}');
      }, 1000);
    };
    ws.onmessage = (ev) => {
      if (ws !== this.ws) return;
      this.lastMessageMs = performance.now();
      let msg;
      try { msg = JSON.parse(ev.data); } catch (_) { return; }
      if (msg.type === "snapshot") {
        this.attempt = 0;
        this.lastFrameMs = this.lastMessageMs;
        this.setState("live", {});
        this.h.onSnapshot(msg);
      } else if (msg.type === "frame") {
        // flow control (?ack=1): the server sends at most two frames ahead of our acks,
        // so a slow page reads the newest state instead of a backlog
        if (ws.readyState === WebSocket.OPEN) ws.send(`{"type":"ack","seq":${msg.seq}}`);
        this.frames += 1;
        this.lastFrameMs = this.lastMessageMs;
        this.setState("live", {});
        this.h.onFrame(msg);
      }
    };
    ws.onclose = (ev) => {
      clearInterval(this.pingTimer);
      if (ws !== this.ws) return;
      this.ws = null;
      if (ev.code === 4401 || ev.code === 4403) {
        this.setState("auth", { reason: ev.reason, code: ev.code });
        this.h.onAuthFailed(ev.reason, ev.code);
        return;
      }
      this.scheduleRetry();
    };
    ws.onerror = () => { /* onclose follows */ };
  }

  /** Frames stopped while the socket looks open: say so (and recover on the next frame). */
  checkStale() {
    const now = performance.now();
    if (this.state === "connecting" && this.connectingSince && now - this.connectingSince > 6000) {
      this.retryNow(false); // a handshake that never completes (a frozen server): start over
      return;
    }
    if (this.state === "stale" && this.silenceS() > 10) { this.retryNow(false); return; }
    if (this.state !== "live" || !this.lastFrameMs) return;
    if ((now - this.lastFrameMs) / 1000 > STALE_S) this.setState("stale", { silenceS: this.silenceS() });
  }

  scheduleRetry() {
    if (this.stopped) return;
    this.attempt += 1;
    const delayS = Math.min(MAX_BACKOFF_S, 0.5 * 2 ** Math.min(this.attempt - 1, 6)) * (0.8 + 0.4 * Math.random());
    this.retryAt = performance.now() + delayS * 1000;
    this.setState("closed", { attempt: this.attempt, retryInS: delayS });
    this.retryTimer = setTimeout(() => this.connect(), delayS * 1000);
  }

  /** Try again now (the "retry now" button; also after logging in again). */
  retryNow(resetBackoff = true) {
    if (this.ws) { const old = this.ws; this.ws = null; clearInterval(this.pingTimer); try { old.close(); } catch (_) { /* gone */ } }
    if (resetBackoff) { this.attempt = 0; this.connect(); } else this.scheduleRetry();
  }

  /** Seconds since the last frame (Infinity before the first). */
  silenceS() { return this.lastFrameMs ? (performance.now() - this.lastFrameMs) / 1000 : Infinity; }
  retryInS() { return Math.max(0, (this.retryAt - performance.now()) / 1000); }
}
