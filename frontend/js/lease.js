// The pilot lease: "take control" acquires it, a heartbeat keeps it, losing it is an alert.
// The server drops manual axes to neutral after 5 s without heartbeat, so we beat every second.

const HEARTBEAT_MS = 1000;

export class Lease {
  constructor(api, { onStatus, onLost }) {
    this.api = api;
    this.onStatus = onStatus;
    this.onLost = onLost;
    this.timer = null;
    this.failures = 0;
    this.status = "none"; // none | held | other | lost
    this.clientName = `console-${Math.random().toString(36).slice(2, 8)}`;
    addEventListener("pagehide", () => this.releaseOnExit());
  }

  get held() {
    return this.status === "held";
  }

  setStatus(status, detail = "") {
    this.status = status;
    this.onStatus?.(status, detail);
  }

  async take({ force = false } = {}) {
    const res = await this.api.acquireLease(this.clientName, force);
    this.api.leaseId = res?.lease_id ?? res?.id ?? null;
    if (!this.api.leaseId) throw new Error("the server gave no lease_id");
    this.failures = 0;
    clearInterval(this.timer);
    // Beat every second, and at least as often as the server asks.
    const period = Math.min(HEARTBEAT_MS, 1000 * (Number(res?.heartbeat_s) || Infinity));
    this.timer = setInterval(() => this.beat(), period);
    this.setStatus("held", res?.expires_s ? `expires ${Number(res.expires_s).toFixed(0)} s after the last beat` : "");
  }

  async beat() {
    try {
      await this.api.heartbeat();
      this.failures = 0;
    } catch (err) {
      // An HTTP answer means the server no longer knows our lease; a network error may pass.
      if (err.status) this.lose(`heartbeat refused: ${err.message}`);
      else if (++this.failures >= 5) this.lose("heartbeat not answered for 5 s");
    }
  }

  lose(reason) {
    clearInterval(this.timer);
    this.timer = null;
    this.api.leaseId = null;
    this.setStatus("lost", reason);
    this.onLost?.(reason);
  }

  async release() {
    clearInterval(this.timer);
    this.timer = null;
    try {
      await this.api.releaseLease();
    } finally {
      this.api.leaseId = null;
      this.setStatus("none");
    }
  }

  // A write answered 409: someone else holds the lease.
  noteConflict(message) {
    if (!this.held) this.setStatus("other", message);
  }

  releaseOnExit() {
    if (!this.api.leaseId) return;
    fetch("/api/lease", { method: "DELETE", headers: this.api.headers(), keepalive: true }).catch(() => {});
  }
}
