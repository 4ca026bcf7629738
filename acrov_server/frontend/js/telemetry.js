// @ts-check
// The telemetry WebSocket: one JSON frame per control period, reconnecting with backoff.
// Connection states: "connecting", "connected", "stale" (open but silent), "lost", "refused"
// (the server closed it with 1008: a wrong token, or a page from another site).
// The token never goes in the URL: when we have one it is the socket's first message,
// {"token": "..."}, which a server that guards its reads requires within 5 s (and one that
// does not notes: the socket may then carry commands).
// Commands (issue 27): {"id", "method", "path", "body", "lease"} on this already-open socket is
// the REST request, answered {"reply": id, "status", "body"}: a connected console never needs
// a new connection to stop the vehicle, however many connections someone else holds.

import { watched } from "./api.js";

const RETRY_MAX_MS = 1500; // a lost server: tried again at least this often [ms]
const REFUSED_RETRY_MS = 5000; // a refused token: it will not change by itself [ms]

export const STALE_AFTER_MS = 1000; // telemetry older than this is not flown on: the readouts dim and say so
const POLICY_VIOLATION = 1008; // the close code of a refused socket (token, Origin, rate)

/** @typedef {import('./api.js').TelemetryFrame} TelemetryFrame */
/** @typedef {"connecting" | "connected" | "stale" | "lost" | "refused"} TelemetryStatus */

export class Telemetry {
  /**
   * @param {string} url
   * @param {{token?: string | null, onFrame?: (frame: TelemetryFrame) => void,
   *          onStatus?: (status: TelemetryStatus, detail: string) => void}} options
   */
  constructor(url, { token = null, onFrame, onStatus }) {
    this.url = url;
    this.token = token;
    this.refusal = ""; // the server's reason for the last 1008 close
    this.onFrame = onFrame;
    this.onStatus = onStatus;
    /** @type {TelemetryStatus | null} */
    this.status = null;
    /** @type {WebSocket | null} */
    this.ws = null;
    this.retryMs = 500;
    this.retries = 0; // reconnection attempts since the page opened
    this.lastFrameAt = 0;
    this.frames = 0;
    this.closed = false;
    this.pending = new Map(); // command id -> {resolve, reject, timer}
    this.nextId = 1;
    this.staleTimer = setInterval(() => this.checkStale(), 250);
  }

  start() {
    this.connect();
    return this;
  }

  /** @param {TelemetryStatus} status @param {string} [detail] */
  setStatus(status, detail = "") {
    if (status === this.status) return;
    this.status = status;
    this.onStatus?.(status, detail);
  }

  connect() {
    if (this.closed) return;
    if (this.status !== "refused") this.setStatus(this.frames ? "lost" : "connecting");
    let ws;
    try {
      ws = new WebSocket(this.url);
    } catch {
      this.scheduleRetry();
      return;
    }
    this.ws = ws;
    // Sent even without a token ({"token": null}): a server that guards its reads then refuses
    // at once instead of waiting out its 5 s, and one that does not ignores it.
    ws.onopen = () => ws.send(JSON.stringify({ token: this.token || null }));
    ws.onmessage = (ev) => this.receive(ev.data);
    ws.onclose = (ev) => {
      if (this.ws !== ws) return;
      this.ws = null;
      this.failPending("the telemetry socket closed before the server answered");
      if (ev.code === POLICY_VIOLATION) {
        this.refusal = ev.reason || "refused by the server";
        this.retryMs = Math.max(this.retryMs, REFUSED_RETRY_MS); // it will not change by itself: do not hammer
        this.setStatus("refused", this.refusal);
      } else {
        this.setStatus(this.frames ? "lost" : "connecting");
      }
      this.scheduleRetry();
    };
    ws.onerror = () => ws.close();
  }

  // Whether a command can go on the socket now (open, and we sent it the token).
  get canCommand() {
    return Boolean(this.token && this.ws && this.ws.readyState === WebSocket.OPEN);
  }

  // Send a command; resolves {status, body} with the server's reply, rejects when the socket
  // is not open, closes first or no reply comes within `timeoutMs`.
  /**
   * @param {string} method
   * @param {string} path
   * @param {{body?: unknown, lease?: string | null, timeoutMs?: number}} [options]
   * @returns {Promise<{status: number, body: any}>}
   */
  command(method, path, { body, lease = null, timeoutMs = 5000 } = {}) {
    if (!this.canCommand) return Promise.reject(new Error("the telemetry socket is not open"));
    const id = this.nextId++;
    /** @type {{id: number, method: string, path: string, body?: unknown, lease?: string}} */
    const message = { id, method, path };
    if (body !== undefined) message.body = body;
    if (lease) message.lease = lease;
    return new Promise((resolve, reject) => {
      const timer = setTimeout(() => {
        this.pending.delete(id);
        reject(new Error(`no reply on the telemetry socket within ${timeoutMs} ms`));
      }, timeoutMs);
      this.pending.set(id, { resolve, reject, timer });
      try {
        this.ws?.send(JSON.stringify(message));
      } catch (err) {
        clearTimeout(timer);
        this.pending.delete(id);
        reject(err);
      }
    });
  }

  failPending(why) {
    for (const { reject, timer } of this.pending.values()) {
      clearTimeout(timer);
      reject(new Error(why));
    }
    this.pending.clear();
  }

  /** @param {string} data */
  receive(data) {
    /** @type {TelemetryFrame} */
    let frame;
    try {
      frame = JSON.parse(data);
    } catch {
      return; // a malformed frame is dropped, the next one will do
    }
    if (frame && typeof frame === "object" && "reply" in frame) {
      /** @type {{reply: number, status: number, body: unknown}} */
      const answer = /** @type {any} */ (frame); // a command's reply, not a frame
      const waiting = this.pending.get(answer.reply);
      if (waiting) {
        this.pending.delete(answer.reply);
        clearTimeout(waiting.timer);
        waiting.resolve({ status: answer.status, body: answer.body });
      }
      return;
    }
    this.frames += 1;
    this.lastFrameAt = performance.now();
    this.retryMs = 500;
    this.setStatus("connected");
    this.onFrame?.(watched(frame, "ws /ws/telemetry"));
  }

  // How old the newest frame is [ms] (Infinity before the first).
  ageMs() {
    return this.frames ? performance.now() - this.lastFrameAt : Infinity;
  }

  scheduleRetry() {
    if (this.closed) return;
    const wait = this.retryMs;
    this.retries += 1;
    // A lost server is tried again at least every RETRY_MAX_MS, so a restart shows within about that
    // (a 5 s cap showed one 8.6 s after the server was back); a refusal keeps its own longer wait.
    this.retryMs = Math.min(this.retryMs * 2, Math.max(RETRY_MAX_MS, this.retryMs));
    setTimeout(() => this.connect(), wait);
  }

  checkStale() {
    if (this.status === "connected" && performance.now() - this.lastFrameAt > STALE_AFTER_MS) {
      this.setStatus("stale");
    }
  }

  close() {
    this.closed = true;
    this.failPending("the console closed the telemetry socket");
    clearInterval(this.staleTimer);
    this.ws?.close();
  }
}
