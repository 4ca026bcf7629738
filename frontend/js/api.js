// The operator server's REST API (issue 5): SI units and radians on the wire.
// Every write carries the pilot token (Bearer) and, while we hold it, the pilot lease (X-Lease).
// Error bodies are {"detail": <string or [{loc, msg, type}]>, "code": "<stable code>"}: the
// console acts on `code` and tells the pilot what to do in words, not the API's text.

export class ApiError extends Error {
  constructor(status, message, detail, { code = null, raw = message, retryAfterS = null } = {}) {
    super(message);
    this.status = status;
    this.detail = detail; // the whole error body, as the server sent it
    this.code = code; // the server's stable code (null if the body had none)
    this.raw = raw; // the server's own text, for tooltips and logs
    this.retryAfterS = retryAfterS;
    this.action = pilotAction(code); // {id, label}: the button that resolves it, or null
  }
}

// Every error body is ErrorOut: {"detail": "...", "code": "..."}, or for 422 {"detail": [{"loc", "msg", "type"}]}
// whose messages already start with the field's name. One readable line.
export function describeError(body, status) {
  const detail = body && typeof body === "object" ? body.detail : body;
  if (Array.isArray(detail)) return detail.map((d) => String(d.msg)).join("; ");
  return detail ? String(detail) : `HTTP ${status}`;
}

// The lease holder named in a lease refusal ("... held by 'console-ab12' ..."), if any.
function quotedClient(text) {
  const m = /'([^']{1,64})'/.exec(String(text ?? ""));
  return m ? m[1] : null;
}

// Metres and m/s in a server message, in the console's units (the forms are in cm and cm/s).
export function inFormUnits(text) {
  const cmOf = (v) => `${+(Number(v) * 100).toFixed(1)}`;
  return String(text)
    .replace(/\[(-?\d+(?:\.\d+)?), (-?\d+(?:\.\d+)?)\] m\b(?!\/)/g, (_, a, b) => `[${cmOf(a)}, ${cmOf(b)}] cm`)
    .replace(/([+-]?\d+(?:\.\d+)?) m\/s\b(?!\^)/g, (_, v) => `${cmOf(v)} cm/s`)
    .replace(/([+-]?\d+(?:\.\d+)?) m\b(?![/^])/g, (_, v) => `${cmOf(v)} cm`);
}

// What the pilot should read for a refusal with a known code (null: show the server's text).
// `holder` is who holds the pilot lease now, as the latest telemetry frame says.
export function pilotText(code, raw, { holder = null, retryAfterS = null } = {}) {
  const who = holder ?? quotedClient(raw) ?? "Another client";
  switch (code) {
    case "input_not_neutral": return "Centre the stick before arming";
    case "estop_latched": return "E-STOP is latched: press Manual to re-arm";
    case "not_armed": return "Arm the vehicle first";
    case "lease_required":
    case "lease_held": return `${who} has control`;
    case "lease_mismatch": return `${who} has control: this console's lease was taken over`;
    case "no_lease": return "This console no longer holds the lease (it expired or the server restarted): take control again";
    case "trajectory_running": return "A trajectory is running: press Hold (or Stop) first";
    case "surfacing": return "Surfacing: leave the surface mode first (Manual, or Auto depth)";
    case "no_trajectory": return "No trajectory is running";
    case "gains_changed": return "The gains changed while this edit was being checked: check it again, then Apply";
    case "no_good_gains": return "No gains have held yet for this controller: nothing to revert to";
    case "sensor_link_lost": return "No sensor data is arriving: arm again once the link is back";
    case "depth_sensor_failed": return "The depth sensor has failed: fly the heave by hand, or disarm to float up";
    case "unauthorized": return "The pilot token was rejected: open the console with the URL printed by acrov serve";
    case "busy": return `The server is busy: try again${retryAfterS ? ` in ${retryAfterS} s` : " in a moment"}`;
    case "request_timeout": return "The request did not reach the server in time: try again";
    case "body_too_large": return `Too large for the server: ${raw}`;
    case "host_not_allowed": return "The server does not answer to this address: open the URL printed by acrov serve";
    case "not_supported": return "This vehicle's backend cannot do that";
    case "invalid_input":
    case "infeasible":
    case "gains_refused": return inFormUnits(raw); // the reasons are the message, in the form's units
    default: return null; // not_found, conflict...: the server's text
  }
}

// The action that resolves a refusal, as a button next to its message: {id, label} or null.
export function pilotAction(code) {
  switch (code) {
    case "estop_latched": return { id: "rearm", label: "Re-arm (Manual)" };
    case "not_armed": return { id: "arm", label: "Arm" };
    case "lease_required":
    case "lease_held":
    case "lease_mismatch":
    case "no_lease": return { id: "take-control", label: "Take control" };
    case "surfacing": return { id: "leave-surface", label: "Leave surface mode" };
    case "trajectory_running": return { id: "hold", label: "Hold" };
    default: return null;
  }
}

// The contract check (tests/browser): when the page defines `__acrovReads` (a Set), every field
// the console reads of a server answer is recorded as "<where>: a.b[].c", to be compared with
// /openapi.json. Otherwise the body is returned as it is.
const NOT_FIELDS = new Set(["then", "toJSON", "constructor", "length", "valueOf", "toString"]);
export function watched(value, where, path = "") {
  const reads = globalThis.__acrovReads;
  if (!reads || value === null || typeof value !== "object") return value;
  const isArray = Array.isArray(value);
  return new Proxy(value, {
    get(target, key, receiver) {
      const v = Reflect.get(target, key, receiver);
      if (typeof key === "symbol" || NOT_FIELDS.has(key)) return v;
      if (isArray) {
        if (!/^\d+$/.test(key)) return v; // map, slice, ...: not a field
        key = "[]";
      }
      const sub = path ? (isArray ? `${path}${key}` : `${path}.${key}`) : key;
      reads.add(`${where}: ${sub}`);
      return watched(v, where, sub);
    },
  });
}

// How long an E-STOP waits for the socket's reply before it is also sent over REST [ms] (the
// loop applies it within a period; a reply later than this means the socket is in trouble).
export const ESTOP_SOCKET_WAIT_MS = 500;

export class Api {
  constructor({ base = "", token = null } = {}) {
    this.base = base;
    this.token = token;
    this.leaseId = null;
    this.leaseHolder = null; // who holds the lease, from the latest frame (for "<client> has control")
    this.socket = null; // the telemetry socket (telemetry.js): writes go on it while it is open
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

  // A write goes on the open telemetry socket (issue 27: no new connection, so nobody holding
  // the server's connections can keep it out), else over REST. E-STOP goes over REST too when
  // the socket gives no answer within a short while; other commands never go twice: a socket
  // that closed after sending one says so instead (the pilot checks the mode and retries).
  async request(method, path, { json, text, contentType, signal, headers } = {}) {
    if (method !== "GET" && text === undefined && !headers && this.socket?.canCommand) {
      const isEstop = method === "POST" && path === "/api/estop";
      let reply = null;
      try {
        reply = await this.socket.command(method, path, { body: json, lease: this.leaseId,
                                                          timeoutMs: isEstop ? ESTOP_SOCKET_WAIT_MS : 5000 });
      } catch (err) {
        if (!isEstop) throw new ApiError(0, `No answer from the server (${err.message}): check the vehicle's mode before trying again`, null, { code: null, raw: err.message });
      }
      if (reply && !(isEstop && reply.status === 401)) return this.answer(method, path, reply.status, reply.body, null);
    }
    return this.fetchRequest(method, path, { json, text, contentType, signal, headers });
  }

  async fetchRequest(method, path, { json, text, contentType, signal, headers } = {}) {
    const init = { method, headers: { ...this.headers(), ...headers }, signal };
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
    return this.answer(method, path, res.status, body, Number(res.headers.get("Retry-After")) || null);
  }

  // The body of a 2xx answer, else an ApiError with the pilot's words (REST and socket alike).
  answer(method, path, status, body, retryAfterS) {
    const route = `${method} ${path.split("?")[0]}`;
    if (status < 200 || status >= 300) {
      body = watched(body, `error ${route}`);
      const raw = describeError(body, status);
      const code = body && typeof body === "object" && typeof body.code === "string" ? body.code : null;
      const text = pilotText(code, raw, { holder: this.leaseHolder, retryAfterS }) ?? raw;
      throw new ApiError(status, text, body, { code, raw, retryAfterS });
    }
    return watched(body, route);
  }

  get(path) { return this.request("GET", path); }
  post(path, json) { return this.request("POST", path, { json }); }
  put(path, json) { return this.request("PUT", path, { json }); }
  patch(path, json) { return this.request("PATCH", path, { json }); }
  del(path) { return this.request("DELETE", path); }

  // --- typed helpers, one per endpoint the console uses ---
  config() { return this.get("/api/config"); }
  checkToken() { return this.get("/api/token"); }
  history(seconds) { return this.get(`/api/history?seconds=${encodeURIComponent(seconds)}`); }
  state() { return this.get("/api/state"); }
  health(windowS) { return this.get(`/api/health?window_s=${encodeURIComponent(windowS)}`); }
  runs() { return this.get("/api/runs"); }
  run(id) { return this.get(`/api/runs/${encodeURIComponent(id)}`); }
  runSeries(id, maxSamples = 6000) { return this.get(`/api/runs/${encodeURIComponent(id)}/series?max_samples=${maxSamples}`); }
  alerts() { return this.get("/api/alerts"); }
  mode() { return this.get("/api/mode"); }
  setMode(change) { return this.put("/api/mode", change); }
  setSetpoint(sp) { return this.put("/api/setpoint", sp); }
  estop() { return this.post("/api/estop", {}); }
  arm() { return this.post("/api/arm", {}); }
  disarm() { return this.post("/api/disarm", {}); }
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

  // With `resumeId` (the lease this tab held before a reload) the server resumes that lease.
  acquireLease(client, { force = false, resumeId = null } = {}) {
    return this.request("POST", "/api/lease", { json: { client, force }, headers: resumeId ? { "X-Lease": resumeId } : {} });
  }
  lease() { return this.get("/api/lease"); }
  heartbeat() { return this.post("/api/lease/heartbeat", {}); }
  releaseLease() { return this.del("/api/lease"); }
}

// The WebSocket URL of the telemetry stream, relative to the page. Never with the token in it
// (URLs end up in logs and histories): the socket sends it as its first message instead.
export function telemetryUrl(rateHz = 20) {
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  const q = new URLSearchParams({ rate: String(rateHz) });
  return `${proto}//${location.host}/ws/telemetry?${q}`;
}
