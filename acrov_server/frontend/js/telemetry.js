// @ts-check
// The telemetry WebSocket: one JSON frame per control period, reconnecting with backoff.
// Connection states: "connecting", "connected", "stale" (open but silent), "lost", "refused"
// (the server closed it with 1008: a wrong token, or a page from another site).
// The token never goes in the URL: when we have one it is the socket's first message,
// {"token": "..."}, which a server that guards its reads requires within 5 s (and one that
// does not ignores).

import { watched } from "./api.js";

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
    this.lastFrameAt = 0;
    this.frames = 0;
    this.closed = false;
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
      if (ev.code === POLICY_VIOLATION) {
        this.refusal = ev.reason || "refused by the server";
        this.retryMs = Math.max(this.retryMs, 5000); // it will not change by itself: do not hammer
        this.setStatus("refused", this.refusal);
      } else {
        this.setStatus(this.frames ? "lost" : "connecting");
      }
      this.scheduleRetry();
    };
    ws.onerror = () => ws.close();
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
    this.retryMs = Math.min(this.retryMs * 2, 5000);
    setTimeout(() => this.connect(), wait);
  }

  checkStale() {
    if (this.status === "connected" && performance.now() - this.lastFrameAt > STALE_AFTER_MS) {
      this.setStatus("stale");
    }
  }

  close() {
    this.closed = true;
    clearInterval(this.staleTimer);
    this.ws?.close();
  }
}
