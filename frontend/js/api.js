// The operator server's REST API (issue 5): SI units and radians on the wire.
// Every write carries the pilot token (Bearer) and, while we hold it, the pilot lease (X-Lease).

export class ApiError extends Error {
  constructor(status, message, detail) {
    super(message);
    this.status = status;
    this.detail = detail;
  }
}

// FastAPI answers {"detail": "..."} or {"detail": [{"loc": [...], "msg": "..."}]}; make one readable line.
export function describeError(body, status) {
  const detail = body && typeof body === "object" ? body.detail ?? body.message ?? body.error : body;
  if (Array.isArray(detail)) {
    return detail
      .map((d) => {
        if (typeof d !== "object" || d === null) return String(d);
        const where = Array.isArray(d.loc) ? d.loc.filter((p) => p !== "body").join(".") : d.field ?? "";
        const msg = d.msg ?? d.message ?? JSON.stringify(d);
        return where ? `${where}: ${msg}` : msg;
      })
      .join("; ");
  }
  if (detail && typeof detail === "object") {
    if (Array.isArray(detail.reasons)) return detail.reasons.join("; ");
    if (Array.isArray(detail.errors)) return detail.errors.map((e) => e.message ?? e.msg ?? String(e)).join("; ");
    return detail.message ?? JSON.stringify(detail);
  }
  return detail ? String(detail) : `HTTP ${status}`;
}

export class Api {
  constructor({ base = "", token = null } = {}) {
    this.base = base;
    this.token = token;
    this.leaseId = null;
  }

  get canWrite() {
    return Boolean(this.token);
  }

  headers(extra = {}) {
    const h = { ...extra };
    if (this.token) h.Authorization = `Bearer ${this.token}`;
    if (this.leaseId) h["X-Lease"] = this.leaseId;
    return h;
  }

  async request(method, path, { json, text, contentType, signal } = {}) {
    const init = { method, headers: this.headers(), signal };
    if (json !== undefined) {
      init.headers["Content-Type"] = "application/json";
      init.body = JSON.stringify(json);
    } else if (text !== undefined) {
      init.headers["Content-Type"] = contentType ?? "text/plain";
      init.body = text;
    }
    const res = await fetch(this.base + path, init);
    const raw = await res.text();
    let body = raw;
    try {
      body = raw ? JSON.parse(raw) : null;
    } catch {
      /* not JSON: keep the text */
    }
    if (!res.ok) throw new ApiError(res.status, describeError(body, res.status), body);
    return body;
  }

  get(path) { return this.request("GET", path); }
  post(path, json) { return this.request("POST", path, { json }); }
  put(path, json) { return this.request("PUT", path, { json }); }
  patch(path, json) { return this.request("PATCH", path, { json }); }
  del(path) { return this.request("DELETE", path); }

  // --- typed helpers, one per endpoint the console uses ---
  config() { return this.get("/api/config"); }
  state() { return this.get("/api/state"); }
  alerts() { return this.get("/api/alerts"); }
  mode() { return this.get("/api/mode"); }
  setMode(change) { return this.put("/api/mode", change); }
  setSetpoint(sp) { return this.put("/api/setpoint", sp); }
  estop() { return this.post("/api/estop", {}); }
  surface() { return this.post("/api/surface", {}); }
  manual(axes) { return this.post("/api/manual", axes); }

  controllers() { return this.get("/api/controllers"); }
  switchController(name, gains) { return this.put("/api/controller", gains ? { name, gains } : { name }); }
  validateGains(gains) { return this.post("/api/controller/gains/validate", gains); }
  applyGains(gains) { return this.patch("/api/controller/gains", gains); }
  revertGains() { return this.post("/api/controller/gains/revert", {}); }
  saveGains() { return this.post("/api/controller/gains/save", {}); }

  trajectories() { return this.get("/api/trajectories"); }
  trajectory(id) { return this.get(`/api/trajectories/${encodeURIComponent(id)}`); }
  uploadTrajectoryJson(obj) { return this.post("/api/trajectories", obj); }
  uploadTrajectoryCsv(text, name) {
    const q = name ? `?name=${encodeURIComponent(name)}` : "";
    return this.request("POST", `/api/trajectories${q}`, { text, contentType: "text/csv" });
  }
  damScan(params) { return this.post("/api/trajectories/dam-scan", params); }
  startTrajectory(id) { return this.post(`/api/trajectories/${encodeURIComponent(id)}/start`, {}); }
  stopTrajectory() { return this.post("/api/trajectories/stop", {}); }

  acquireLease(client, force = false) { return this.post("/api/lease", force ? { client, force } : { client }); }
  heartbeat() { return this.post("/api/lease/heartbeat", {}); }
  releaseLease() { return this.del("/api/lease"); }
}

// The WebSocket URL of the telemetry stream, relative to the page.
export function telemetryUrl(rateHz = 20, token = null) {
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  const q = new URLSearchParams({ rate: String(rateHz) });
  if (token) q.set("token", token); // only needed when the server also guards reads
  return `${proto}//${location.host}/ws/telemetry?${q}`;
}
