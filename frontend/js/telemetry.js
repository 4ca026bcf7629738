// The telemetry WebSocket: one JSON frame per control period, reconnecting with backoff.
// Connection states: "connecting", "connected", "stale" (open but silent), "lost".

const STALE_AFTER_MS = 1500; // several frame periods without data: the link or the loop is stuck

export class Telemetry {
  constructor(url, { onFrame, onStatus }) {
    this.url = url;
    this.onFrame = onFrame;
    this.onStatus = onStatus;
    this.status = null;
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

  setStatus(status) {
    if (status === this.status) return;
    this.status = status;
    this.onStatus?.(status);
  }

  connect() {
    if (this.closed) return;
    this.setStatus(this.frames ? "lost" : "connecting");
    let ws;
    try {
      ws = new WebSocket(this.url);
    } catch {
      this.scheduleRetry();
      return;
    }
    this.ws = ws;
    ws.onmessage = (ev) => this.receive(ev.data);
    ws.onclose = () => {
      if (this.ws !== ws) return;
      this.ws = null;
      this.setStatus(this.frames ? "lost" : "connecting");
      this.scheduleRetry();
    };
    ws.onerror = () => ws.close();
  }

  receive(data) {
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
    this.onFrame?.(frame);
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
