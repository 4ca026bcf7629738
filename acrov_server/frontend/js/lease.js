// @ts-check
// The pilot lease: "take control" acquires it, a heartbeat keeps it, losing it is an alert.
// The server drops manual axes to neutral after 5 s without heartbeat, so we beat every second.
//
// Across a reload: the lease id and this console's client name are kept in sessionStorage (per
// tab), and Take control presents the id (X-Lease), so the server resumes the same lease
// instead of asking to force it. That is also why leaving the page does not release the lease
// (a reload cannot be told from a close): an abandoned lease loses its heartbeat after 5 s
// and expires after 30 s. A duplicated tab inherits the stored id; it asks the other tabs
// (BroadcastChannel) whether one of them flies with it, and forgets it if one does, so two
// tabs never share one lease.

const HEARTBEAT_MS = 1000;
const STORE_KEY = "acrov-lease"; // {id, client}
const CLIENT_KEY = "acrov-client";

function newClientName() {
  return `console-${Math.random().toString(36).slice(2, 8)}`;
}

function storage() {
  try {
    return window.sessionStorage;
  } catch {
    return null; // storage disabled: no resume, everything else works
  }
}

export class Lease {
  constructor(api, { onStatus, onLost }) {
    this.api = api;
    this.onStatus = onStatus;
    this.onLost = onLost;
/** @type {ReturnType<typeof setInterval> | undefined} */
    this.timer = undefined;
    this.failures = 0;
    this.status = "none"; // none | held | other | resumable | lost
    this.holder = null; // who holds the lease (from telemetry), when it is not us
    this.current = null; // the frame's lease as it is: {client, since_s} or null (nobody)
    this.store = storage();
    this.clientName = this.store?.getItem(CLIENT_KEY) || newClientName();
    this.store?.setItem(CLIENT_KEY, this.clientName);
    this.stored = this.readStored(); // {id, client}: the lease this tab held before a reload
    this.watchOtherTabs();
  }

  get held() {
    return this.status === "held";
  }

  readStored() {
    try {
      const v = JSON.parse(this.store?.getItem(STORE_KEY) ?? "null");
      return v && typeof v.id === "string" ? v : null;
    } catch {
      return null;
    }
  }

  remember(id) {
    this.stored = id ? { id, client: this.clientName } : null;
    if (id) this.store?.setItem(STORE_KEY, JSON.stringify(this.stored));
    else this.store?.removeItem(STORE_KEY);
  }

  // A duplicated tab starts with a copy of this tab's sessionStorage: the tab that flies with
  // the lease answers, and the copy forgets it (and takes a name of its own).
  watchOtherTabs() {
    if (typeof BroadcastChannel !== "function") return;
    const channel = new BroadcastChannel("acrov-lease");
    this.channel = channel;
    this.channel.onmessage = (ev) => {
      const msg = ev.data ?? {};
      if (msg.ask && this.held && msg.ask === this.api.leaseId) channel.postMessage({ mine: msg.ask });
      else if (msg.mine && !this.held && msg.mine === this.stored?.id) {
        this.remember(null);
        this.clientName = newClientName();
        this.store?.setItem(CLIENT_KEY, this.clientName);
        if (this.status === "resumable") this.setStatus("other");
      }
    };
    if (this.stored) this.channel.postMessage({ ask: this.stored.id });
  }

  setStatus(status, detail = "") {
    this.status = status;
    this.onStatus?.(status, detail, this.holder);
  }

  async take({ force = false } = {}) {
    const resumeId = this.stored?.id ?? null;
    let res;
    try {
      res = await this.api.acquireLease(this.clientName, { force, resumeId });
    } catch (err) {
      // Our old lease is gone (taken over, expired, or another server): do not present it again.
      if (err.status === 409 && resumeId) this.remember(null);
      throw err;
    }
    this.api.leaseId = res.lease_id;
    this.remember(this.api.leaseId);
    this.holder = null;
    this.failures = 0;
    clearInterval(this.timer);
    // Beat every second, and at least as often as the server asks.
    const period = Math.min(HEARTBEAT_MS, 1000 * res.heartbeat_s);
    this.timer = setInterval(() => this.beat(), period);
    const expiry = `expires ${Number(res.expires_s).toFixed(0)} s after the last beat`;
    this.setStatus("held", [res.resumed ? "resumed after a reload" : "", expiry].filter(Boolean).join("; "));
    return res;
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
    this.timer = undefined;
    this.api.leaseId = null;
    this.remember(null);
    this.lostReason = reason;
    this.setStatus("lost", reason);
    this.onLost?.(reason);
  }

  async release() {
    clearInterval(this.timer);
    this.timer = undefined;
    try {
      await this.api.releaseLease();
    } finally {
      this.api.leaseId = null;
      this.remember(null);
      this.setStatus("none");
    }
  }

  // Every frame says who holds the lease (never its id): while we do not hold it, show who does.
  // LEASE LOST stays until the pilot takes control again (it is news, not a state to flicker).
  /** @param {import('./api.js').LeaseState | null} lease the frame's */
  noteHolder(lease) {
    const client = lease ? String(lease.client) : null;
    this.current = lease ? { client, since_s: Number(lease.since_s) } : null;
    this.api.leaseHolder = client && !(this.held && client === this.clientName) ? client : null;
    if (this.held || this.status === "readonly") return;
    const mine = client !== null && client === this.stored?.client;
    let status = "other";
    if (this.status === "lost") status = "lost";
    else if (client === null || (client === this.clientName && !mine)) status = "none"; // none, or our own just released
    else if (mine) status = "resumable";
    if (status === this.status && client === this.holder) return;
    this.holder = client;
    const detail = status === "lost" ? this.lostReason
      : status === "resumable" ? "this tab held the lease before the page was reloaded: take control to resume it" : "";
    this.setStatus(status, detail);
  }

  setReadOnly() {
    this.status = "readonly";
  }

  // The server restarted (new instance_id): whatever lease we held died with it.
  serverRestarted() {
    if (this.held) this.lose("the server restarted");
    else this.remember(null);
  }
}
