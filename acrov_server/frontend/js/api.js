// @ts-check
// The operator server's REST API (issue 5): SI units and radians on the wire.
// Every write carries the pilot token (Bearer) and, while we hold it, the pilot lease (X-Lease).
// Error bodies are {"detail": <string or [{loc, msg, type}]>, "code": "<stable code>"}: the
// console acts on `code` and tells the pilot what to do in words, not the API's text.
//
// The shapes of what the server sends are the declarations generated from its /openapi.json
// (frontend/types/api.d.ts, `make api-types`); the typedefs below name the ones the console reads,
// and `tsc` (make typecheck) checks every module against them.

/** @typedef {import('../types/api').components['schemas']} Schemas */
/** @typedef {Schemas['ErrorOut']} ErrorOut */
/** @typedef {ErrorOut['code']} ErrorCode */
/** @typedef {Schemas['TelemetryFrame']} TelemetryFrame */
/** @typedef {Schemas['ConfigOut']} ConfigOut */
/** @typedef {Schemas['HealthOut']} HealthOut */
/** @typedef {Schemas['HistoryOut']} HistoryOut */
/** @typedef {Schemas['ModeOut']} ModeOut */
/** @typedef {Schemas['ManualOut']} ManualOut */
/** @typedef {Schemas['SetpointOut']} SetpointOut */
/** @typedef {Schemas['AlertRecord']} AlertRecord */
/** @typedef {Schemas['AlertOut']} AlertOut */
/** @typedef {Schemas['ControllersOut']} ControllersOut */
/** @typedef {Schemas['ControllerInfo']} ControllerInfo */
/** @typedef {Schemas['GainsVerdictOut']} GainsVerdictOut */
/** @typedef {Schemas['GainsOut']} GainsOut */
/** @typedef {Schemas['TrajectorySummary']} TrajectorySummary */
/** @typedef {Schemas['TrajectoryDetail']} TrajectoryDetail */
/** @typedef {Schemas['TrajectoryCreated']} TrajectoryCreated */
/** @typedef {Schemas['TrajectoryStarted']} TrajectoryStarted */
/** @typedef {Schemas['LeaseState']} LeaseState */
/** @typedef {Schemas['LeaseOut']} LeaseOut */
/** @typedef {Schemas['Ok']} Ok */
/** @typedef {Schemas['RunSummary']} RunSummary */
/** @typedef {Schemas['RunDetail']} RunDetail */
/** @typedef {Schemas['RunSeriesOut']} RunSeriesOut */
/** @typedef {{id: string, label: string}} PilotAction */

import { inFormUnits, refusalText } from "./sentences.js";

export class ApiError extends Error {
  /**
   * @param {number} status
   * @param {string} message
   * @param {any} detail
   * @param {{code?: ErrorCode | null, raw?: string, retryAfterS?: number | null}} [options]
   */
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
/**
 * @param {ErrorOut | string | null} body
 * @param {number} status
 * @returns {string}
 */
export function describeError(body, status) {
  const detail = body && typeof body === "object" ? body.detail : body;
  if (Array.isArray(detail)) return detail.map((d) => String(d.msg)).join("; ");
  return detail ? String(detail) : `HTTP ${status}`;
}

// The lease holder named in a lease refusal ("... held by 'console-ab12' ..."), if any.
/** @param {unknown} text */
function quotedClient(text) {
  const m = /'([^']{1,64})'/.exec(String(text ?? ""));
  return m ? m[1] : null;
}

// What the pilot reads for a refusal, per code (null: the server's own text). Keyed by the
// generated ErrorCode: a code the server adds without a sentence here fails `tsc`.
// `who` is who holds the pilot lease, `raw` the server's message.
/** @typedef {{who: string, raw: string, retryAfterS: number | null}} RefusalContext */
/** @type {Record<ErrorCode, ((c: RefusalContext) => string) | null>} */
const PILOT_TEXT = {
  input_not_neutral: () => "Centre the stick before arming",
  estop_latched: () => "E-STOP is latched: press Manual to re-arm",
  not_armed: () => "Arm the vehicle first",
  lease_required: ({ who }) => `${who} has control`,
  lease_held: ({ who }) => `${who} has control`,
  lease_mismatch: ({ who }) => `${who} has control: this console's lease was taken over`,
  no_lease: () => "This console no longer holds the lease (it expired or the server restarted): take control again",
  trajectory_running: () => "A trajectory is running: press Hold (or Stop) first",
  surfacing: () => "Surfacing: leave the surface mode first (Manual, or Auto depth)",
  no_trajectory: () => "No trajectory is running",
  gains_changed: () => "The gains changed while this edit was being checked: check it again, then Apply",
  no_good_gains: () => "No gains have held yet for this controller: nothing to revert to",
  other_controller: () => "Those are another controller's gains: switch to that controller first",
  sensor_link_lost: () => "No sensor data is arriving: arm again once the link is back",
  // The checks' own sentences: the server's message lists each failed one (the checklist shows them too).
  prearm_failed: ({ raw }) => `Not armed: ${raw.replace(/^arming refused by the pre-dive checks: /, "")}`,
  depth_sensor_failed: () => "The depth sensor has failed: fly the heave by hand, or disarm to float up",
  // The vehicle's own text (its PreArm line, its failsafe) is the useful part: the server's message shows it.
  vehicle_refuses_arming: null,
  unauthorized: () => "The pilot token was rejected: open the console with the URL printed by acrov serve",
  busy: ({ retryAfterS }) => `The server is busy: try again${retryAfterS ? ` in ${retryAfterS} s` : " in a moment"}`,
  request_timeout: () => "The request did not reach the server in time: try again",
  body_too_large: ({ raw }) => `Too large for the server: ${raw}`,
  host_not_allowed: () => "The server does not answer to this address: open the URL printed by acrov serve",
  not_supported: () => "This vehicle's backend cannot do that",
  // The reasons are the message, in the form's units.
  invalid_input: ({ raw }) => inFormUnits(raw),
  infeasible: ({ raw }) => inFormUnits(raw),
  gains_refused: ({ raw }) => inFormUnits(raw),
  // The server's text says it best.
  not_found: null,
  method_not_allowed: null,
  conflict: null,
};

// What the pilot should read for a refusal with a known code (null: show the server's text).
// `holder` is who holds the pilot lease now, as the latest telemetry frame says.
/**
 * @param {string | null} code
 * @param {string} raw
 * @param {{holder?: string | null, retryAfterS?: number | null}} [context]
 * @returns {string | null}
 */
export function pilotText(code, raw, { holder = null, retryAfterS = null } = {}) {
  const sentence = code !== null && Object.hasOwn(PILOT_TEXT, code) ? PILOT_TEXT[/** @type {ErrorCode} */ (code)] : null;
  if (!sentence) return null;
  return sentence({ who: holder ?? quotedClient(raw) ?? "Another client", raw, retryAfterS });
}

// The action that resolves a refusal, as a button next to its message: {id, label} or null.
/**
 * @param {string | null} code
 * @returns {PilotAction | null}
 */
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
/**
 * @template T
 * @param {T} value
 * @param {string} where
 * @param {string} [path]
 * @returns {T}
 */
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
  /** @param {{base?: string, token?: string | null}} [options] */
  constructor({ base = "", token = null } = {}) {
    this.base = base;
    this.token = token;
    /** @type {string | null} */
    this.leaseId = null;
    /** @type {string | null} */
    this.leaseHolder = null; // who holds the lease, from the latest frame (for "<client> has control")
    this.socket = null; // the telemetry socket (telemetry.js): writes go on it while it is open
  }

  get canWrite() {
    return Boolean(this.token);
  }

  /** @param {Record<string, string>} [extra] @returns {Record<string, string>} */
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
  /**
   * The answer's body (parsed JSON, else its text); a non-2xx answer throws an ApiError.
   * @param {string} method
   * @param {string} path
   * @param {{json?: unknown, text?: string, contentType?: string, signal?: AbortSignal, headers?: Record<string, string>}} [options]
   * @returns {Promise<any>}
   */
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

  /**
   * The same request over REST (a new connection).
   * @param {string} method
   * @param {string} path
   * @param {{json?: unknown, text?: string, contentType?: string, signal?: AbortSignal, headers?: Record<string, string>}} [options]
   * @returns {Promise<any>}
   */
  async fetchRequest(method, path, { json, text, contentType, signal, headers } = {}) {
    /** @type {RequestInit & {headers: Record<string, string>}} */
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
    /** @type {any} */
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
      /** @type {ErrorOut | string | null} */
      const error = watched(body, `error ${route}`);
      const raw = describeError(error, status);
      const code = error && typeof error === "object" && typeof error.code === "string" ? error.code : null;
      const said = refusalText(error, status); // in the pilot's words and units (sentences.js)
      const text = pilotText(code, said, { holder: this.leaseHolder, retryAfterS }) ?? said;
      throw new ApiError(status, text, error, { code, raw, retryAfterS });
    }
    return watched(body, route);
  }

  /** @param {string} path */
  get(path) { return this.request("GET", path); }
  /** @param {string} path @param {unknown} json */
  post(path, json) { return this.request("POST", path, { json }); }
  /** @param {string} path @param {unknown} json */
  put(path, json) { return this.request("PUT", path, { json }); }
  /** @param {string} path @param {unknown} json */
  patch(path, json) { return this.request("PATCH", path, { json }); }
  /** @param {string} path */
  del(path) { return this.request("DELETE", path); }

  // --- typed helpers, one per endpoint the console uses (the answer's type is the route's) ---
  /** @returns {Promise<ConfigOut>} */
  config() { return this.get("/api/config"); }
  /** @returns {Promise<Ok>} */
  checkToken() { return this.get("/api/token"); }
  /** @param {number} seconds @returns {Promise<HistoryOut>} */
  history(seconds) { return this.get(`/api/history?seconds=${encodeURIComponent(seconds)}`); }
  /** @returns {Promise<TelemetryFrame>} */
  state() { return this.get("/api/state"); }
  /** @param {number} windowS @returns {Promise<HealthOut>} */
  health(windowS) { return this.get(`/api/health?window_s=${encodeURIComponent(windowS)}`); }
  /** @returns {Promise<RunSummary[]>} */
  runs() { return this.get("/api/runs"); }
  /** @param {string} id @returns {Promise<RunDetail>} */
  run(id) { return this.get(`/api/runs/${encodeURIComponent(id)}`); }
  /** @param {string} id @param {number} [maxSamples] @returns {Promise<RunSeriesOut>} */
  runSeries(id, maxSamples = 6000) { return this.get(`/api/runs/${encodeURIComponent(id)}/series?max_samples=${maxSamples}`); }
  // Starts a run's retune (tens of seconds in the server's worker); retuneJob() reads it until it is done.
  /** @param {string} id @param {string} [controller] @returns {Promise<Schemas['RetuneJobOut']>} */
  retune(id, controller) {
    const query = controller ? `?controller=${encodeURIComponent(controller)}` : "";
    return this.post(`/api/runs/${encodeURIComponent(id)}/retune${query}`, {});
  }
  /** @param {string} id @returns {Promise<Schemas['RetuneJobOut']>} */
  retuneJob(id) { return this.get(`/api/runs/${encodeURIComponent(id)}/retune`); }
  /** @returns {Promise<AlertRecord[]>} */
  alerts() { return this.get("/api/alerts"); }
  /** @returns {Promise<ModeOut>} */
  mode() { return this.get("/api/mode"); }
  /** @param {Schemas['ModeIn']} change @returns {Promise<ModeOut>} */
  setMode(change) { return this.put("/api/mode", change); }
  /** @param {Schemas['SetpointIn']} sp @returns {Promise<SetpointOut>} */
  setSetpoint(sp) { return this.put("/api/setpoint", sp); }
  /** @returns {Promise<ModeOut>} */
  estop() { return this.post("/api/estop", {}); }
  /** @param {boolean} [force] past failed pre-dive checks: the simulator only, recorded as forced @returns {Promise<ModeOut>} */
  arm(force = false) { return this.post(force ? "/api/arm?force=true" : "/api/arm", {}); }
  /** @returns {Promise<Schemas['PrearmOut']>} */
  prearm() { return this.get("/api/prearm"); }
  /** @returns {Promise<Schemas['DepthZeroOut']>} */
  zeroDepth() { return this.post("/api/depth/zero", {}); }
  /** @returns {Promise<ModeOut>} */
  disarm() { return this.post("/api/disarm", {}); }
  /** @returns {Promise<ModeOut>} */
  surface() { return this.post("/api/surface", {}); }
  /** @param {Schemas['ManualIn']} axes @returns {Promise<ManualOut>} */
  manual(axes) { return this.post("/api/manual", axes); }

  /** @returns {Promise<ControllersOut>} */
  controllers() { return this.get("/api/controllers"); }
  /** @param {string} name @param {Record<string, unknown> | null} [gains] @returns {Promise<GainsVerdictOut>} */
  switchController(name, gains) { return this.put("/api/controller", gains ? { name, gains } : { name }); }
  /** @param {Record<string, unknown>} gains @returns {Promise<GainsVerdictOut>} */
  validateGains(gains) { return this.post("/api/controller/gains/validate", gains); }
  /** @param {Record<string, unknown>} gains @returns {Promise<GainsVerdictOut>} */
  applyGains(gains) { return this.patch("/api/controller/gains", gains); }
  /** @returns {Promise<GainsOut>} */
  revertGains() { return this.post("/api/controller/gains/revert", {}); }
  /** @returns {Promise<Schemas['AdviceOut'][]>} */
  advice() { return this.get("/api/advice"); }
  /** @param {string} code @returns {Promise<Schemas['Ok']>} */
  dismissAdvice(code) { return this.post(`/api/advice/${encodeURIComponent(code)}/dismiss`, {}); }
  /** @returns {Promise<GainsOut>} */
  saveGains() { return this.post("/api/controller/gains/save", {}); }

  /** @returns {Promise<TrajectorySummary[]>} */
  trajectories() { return this.get("/api/trajectories"); }
  /** @param {string} id @returns {Promise<TrajectoryDetail>} */
  trajectory(id) { return this.get(`/api/trajectories/${encodeURIComponent(id)}`); }
  /** @param {unknown} obj @returns {Promise<TrajectoryCreated>} */
  uploadTrajectoryJson(obj) { return this.post("/api/trajectories", obj); }
  /** @param {string} text @param {string} [name] @returns {Promise<TrajectoryCreated>} */
  uploadTrajectoryCsv(text, name) {
    const q = name ? `?name=${encodeURIComponent(name)}` : "";
    return this.request("POST", `/api/trajectories${q}`, { text, contentType: "text/csv" });
  }
  /** @param {string} id @returns {Promise<Schemas['Ok']>} */
  deleteTrajectory(id) { return this.del(`/api/trajectories/${encodeURIComponent(id)}`); }
  /** @param {Schemas['DamScanIn']} params @returns {Promise<TrajectoryCreated>} */
  damScan(params) { return this.post("/api/trajectories/dam-scan", params); }
  /** @param {string} id @returns {Promise<TrajectoryStarted>} */
  startTrajectory(id) { return this.post(`/api/trajectories/${encodeURIComponent(id)}/start`, {}); }
  /** @returns {Promise<ModeOut>} */
  stopTrajectory() { return this.post("/api/trajectories/stop", {}); }

  // With `resumeId` (the lease this tab held before a reload) the server resumes that lease.
  /** @param {string} client @param {{force?: boolean, resumeId?: string | null}} [options] @returns {Promise<LeaseOut>} */
  acquireLease(client, { force = false, resumeId = null } = {}) {
    return this.request("POST", "/api/lease", { json: { client, force }, headers: resumeId ? { "X-Lease": resumeId } : {} });
  }
  /** @returns {Promise<LeaseState | null>} */
  lease() { return this.get("/api/lease"); }
  /** @returns {Promise<LeaseOut>} */
  heartbeat() { return this.post("/api/lease/heartbeat", {}); }
  /** @returns {Promise<Ok>} */
  releaseLease() { return this.del("/api/lease"); }
}

// The WebSocket URL of the telemetry stream, relative to the page. Never with the token in it
// (URLs end up in logs and histories): the socket sends it as its first message instead.
/** @param {number} [rateHz] */
export function telemetryUrl(rateHz = 20) {
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  const q = new URLSearchParams({ rate: String(rateHz) });
  return `${proto}//${location.host}/ws/telemetry?${q}`;
}
