// @ts-check
// The pilot console: wires telemetry, charts, readouts and the command panels together.

import { Api, telemetryUrl } from "./api.js";
import { AlertCenter } from "./alerts.js";
import { RollingChart } from "./charts.js";
import { GainPanel } from "./gains.js";
import { GamepadPanel } from "./gamepad.js";
import { VehicleHealth } from "./health.js";
import { Hud } from "./hud.js";
import { Lease } from "./lease.js";
import { ModePanel, normalizeMode } from "./modes.js";
import { PrearmChecklist } from "./prearm.js";
import { AdviceBook } from "./advice.js";
import { AXES, Pilot } from "./pilot.js";
import { STALE_AFTER_MS, Telemetry } from "./telemetry.js";
import { ThrustBars, groupLimits } from "./thrust.js";
import { RecordingsPanel, ReplayControl } from "./replay.js";
import { MarksPanel } from "./marks.js";
import { ReplayVideo } from "./video.js";
import { TrajectoryPanel } from "./trajectories.js";
import { cm, deg, fmt, fromDeg, num } from "./units.js";
import { AlertVoice } from "./voice.js";
import { CriticalBanner, criticalLines } from "./banner.js";
import { flownAxes, flownValue } from "./flown.js";
import { GapMarks, charted, gapMarksPlugin, invalidLabel, markReadout, validityOf } from "./validity.js";

/** @typedef {import('./api.js').TelemetryFrame} TelemetryFrame */
/** @typedef {import('./api.js').ConfigOut} ConfigOut */
/** @typedef {import('./api.js').HistoryOut} HistoryOut */
/** @typedef {import('./api.js').RunSeriesOut} RunSeriesOut */
/** @typedef {import('./api.js').RunSummary} RunSummary */
/** @typedef {{id: string, label: string, run: () => void}} MessageAction */

const $ = (sel) => document.querySelector(sel);
const REDRAW_MS = 100; // charts at 10 Hz: smooth enough, cheap on a van's laptop
const HISTORY_S = 600; // the charts' longest window: filled from GET /api/history on load
const TELEMETRY_HZ = 20; // asked of the WebSocket
const DEPTH_TRIM_M = 0.01; // a gamepad trim press moves a held target this much
const PITCH_TRIM_RAD = fromDeg(0.5);
// Gamepad functions that are the console's own buttons (pressing the pad's is clicking them).
const PAD_BUTTONS = { arm: "#arm", disarm: "#disarm", manual: "#mode-manual", auto_depth: "#mode-auto-depth",
                      auto_pitch: "#mode-auto-pitch", hold: "#mode-hold", surface: "#mode-surface", mark: "#mark-btn" };
// Why the pilot's input has no effect (POST /api/manual's ignored_because), in the pilot's words.
const IGNORED_TEXT = {
  waiting_for_neutral: "Centre the stick to take control",
  not_armed: "Arm the vehicle first",
  estop_latched: "E-STOP is latched: press Manual to re-arm",
};
const PALETTE = ["#ff7edb", "#7dffb0", "#ffb347", "#9d8cff", "#5ce1e6", "#ff6b6b", "#c3e88d", "#f78c6c"];

// The token comes in the URL (?token=..., like Jupyter). Keep it for this tab and take it out of
// the address bar, so that it does not end up in screenshots or shared links.
function takeToken() {
  const url = new URL(location.href);
  const fromUrl = url.searchParams.get("token");
  if (fromUrl) {
    sessionStorage.setItem("acrov-token", fromUrl);
    url.searchParams.delete("token");
    history.replaceState(null, "", url.pathname + (url.search || "") + url.hash);
  }
  return fromUrl || sessionStorage.getItem("acrov-token");
}

// The message bar: "ok" goes after 4 s, "warn" and "error" after 10 s; "critical" (the E-STOP)
// stays until what it says no longer holds. `action` ({id, label, run}) is a button beside it.
/** @type {ReturnType<typeof setTimeout> | undefined} */
let messageTimer;
/** @param {string} text @param {string} [kind] @param {MessageAction | null} [action] */
function showMessage(text, kind = "ok", action = null) {
  const el = $("#message");
  $("#message-text").textContent = text;
  el.className = `message ${kind}`;
  el.dataset.kind = kind;
  el.hidden = false;
  const btn = $("#message-action");
  btn.hidden = !action;
  btn.dataset.action = action?.id ?? "";
  btn.textContent = action?.label ?? "";
  btn.onclick = action ? () => { hideMessage(); action.run(); } : null;
  clearTimeout(messageTimer);
  if (kind !== "critical") messageTimer = setTimeout(hideMessage, kind === "ok" ? 4000 : 10000);
}

function hideMessage() {
  clearTimeout(messageTimer);
  $("#message").hidden = true;
  $("#message").dataset.kind = "";
}

// How long ago, for a lease held this long [s].
function held(seconds) {
  if (!Number.isFinite(seconds)) return "";
  return seconds < 90 ? `${Math.round(seconds)} s` : `${Math.round(seconds / 60)} min`;
}

function setPill(el, state, text) {
  el.dataset.state = state;
  el.textContent = text;
}

class Console {
  // `readonlyReason`: why a console opened with a token is read-only (the server rejected it).
  /** @param {{token: string | null, readonlyReason?: string | null}} options */
  constructor({ token, readonlyReason = null }) {
    this.api = new Api({ token });
    this.readonlyReason = readonlyReason;
    /** @type {ConfigOut | null} */
    this.config = null;
    /** @type {TelemetryFrame | null} */
    this.frame = null;
    this.dirty = false;
    this.limitN = 1.1;
    // The vertical chart's lines: the front and rear vertical thrusters (summed; 5 and 6 on the AC-ROV), their limits.
    /** @type {[number[], number[]]} */
    this.verticalGroups = [[4], [5]];
    /** @type {[number, number]} */
    this.chartLimits = [this.limitN, -this.limitN];
    this.thrustersKey = "";
    this.voice = new AlertVoice($("#audio-toggle"));
    this.alerts = new AlertCenter({ activeEl: $("#alerts-active"), historyEl: $("#alerts-history"),
                                    countEl: $("#alert-count"), indicatorEl: $("#alert-indicator"),
                                    onRaised: (a, severity) => this.voice.raised(a, severity) });
    this.hud = new Hud($("#video-pane"));
    this.instanceId = null;
    this.lastOfInstance = null; // the previous server's last frame, to say what a restart changed
    this.lease = new Lease(this.api, {
      onStatus: (s, detail) => this.leaseStatus(s, detail),
      onLost: (reason) => this.alerts.raise("lease_lost", `Pilot lease lost (${reason}). Take control again to fly.`),
    });
    /** @type {RollingChart} */ this.depthChart;
    /** @type {RollingChart} */ this.pitchChart;
    /** @type {RollingChart} */ this.thrustChart;
    this.buildCharts();
    this.thrust = new ThrustBars($("#thrust-bars"), { limitN: this.limitN });
    const say = (t, kind) => showMessage(t, kind);
    const fail = (t, err) => this.failed(t, err);
    this.trajectories = new TrajectoryPanel($("#trajectory-panel"), this.api, { onMessage: say, onError: fail });
    this.modes = new ModePanel($("#mode-panel"), this.api, {
      trajectories: this.trajectories, onMessage: say, onError: fail, estopButton: $("#estop"),
      onArmed: () => this.pilot.armed(),
      onEstop: () => showMessage("E-STOP: all thrusters off, latched.", "critical", this.action({ id: "rearm", label: "Re-arm (Manual)" })),
    });
    this.prearm = new PrearmChecklist($("#prearm"), this.api, { onMessage: say, onError: fail,
                                                                onArmed: () => this.pilot.armed() });
    this.advice = new AdviceBook(this.api, { onChange: () => this.alerts.render(), onMessage: say, onError: fail });
    this.alerts.advice = this.advice;
    this.alerts.canWrite = this.api.canWrite;
    this.gains = new GainPanel($("#gain-panel"), this.api, { onMessage: say });
    this.pilot = new Pilot(this.api, {
      scaleInput: $("#pilot-scale"),
      onCommand: (cmd, pad) => this.showPilot(cmd, pad),
      onRefused: (err) => this.failed(`Manual input refused: ${err.message}`, err),
      onIgnored: (reason) => this.pilotIgnored(reason),
      onEstop: () => this.modes.estop(),
      onButton: (action) => this.padAction(action),
      onPad: (pad) => this.gamepadPanel?.show(pad),
    });
    this.gamepadPanel = new GamepadPanel($("#gamepad-panel"), this.pilot.gamepadMap);
    addEventListener("gamepadconnected", (e) => showMessage(`Gamepad connected: ${e.gamepad?.id ?? "a gamepad"}`));
    this.health = new VehicleHealth($("#health"), this.api, {
      expectedHz: () => Math.min(TELEMETRY_HZ, this.config ? this.config.rate_hz * this.config.time_scale : TELEMETRY_HZ),
      sending: () => this.pilot.sending,
      inputReachHz: () => Math.min(25, this.config ? this.config.rate_hz * this.config.time_scale : 25),
    });
    this.recordings = new RecordingsPanel($("#runs-panel"), this.api, {
      onReplay: (series, run) => this.startReplay(series, run), onError: fail, onMessage: say,
      activeController: () => this.gains.state.active, canWrite: () => this.api.canWrite, onApplied: () => this.gains.load() });
    this.replay = new ReplayControl($("#replay-bar"), {
      onShow: (t, i) => this.showReplay(t, i), onExit: () => this.endReplay() });
    /** @type {Record<string, HTMLElement>} */ this.axisFills;
    /** @type {GapMarks | undefined} */ this.depthMarks; // where the depth came back after a gap (buildCharts)
    /** @type {GapMarks | undefined} */ this.pitchMarks;
    this.banner = new CriticalBanner($("#critical-banner"), { onAction: (id) => this.action({ id, label: id })?.run() });
    this.replayVideo = new ReplayVideo($("#video-pane"), this.api);
    this.marks = new MarksPanel($("#marks-panel"), this.api, {
      onJump: (m) => this.jumpToMark(m), onMessage: (text) => showMessage(text), onError: fail });
    this.marks.refresh();
    this.setupPilotPanel();
    this.setupReadOnly();
    $("#time-window").onchange = (e) => this.charts.forEach((c) => c.setWindow(Number(e.target.value)));
    $("#take-control").onclick = () => this.toggleControl();
    $("#no-control-take").onclick = () => this.toggleControl();
    $("#alert-indicator").onclick = () => $("#alerts-panel").scrollIntoView({ behavior: "smooth", block: "center" });
    $("#restart-dismiss").onclick = () => ($("#restart-notice").hidden = true);
  }

  // The button that resolves a refusal ({id, label} from pilotAction) with what it does.
  action(spec) {
    if (!spec || !this.api.canWrite) return null;
    const run = {
      "rearm": () => this.modes.manual(),
      "arm": () => this.modes.arm(),
      "take-control": () => this.toggleControl(),
      "leave-surface": () => this.modes.manual(),
      "hold": () => this.modes.hold(),
      "surface": () => this.modes.act("Surface", () => this.api.surface(), "Surfacing"),
    }[spec.id];
    return run ? { ...spec, run } : null;
  }

  buildCharts() {
    const win = Number($("#time-window").value);
    this.depthMarks ??= new GapMarks(); // where the depth (the pitch) came back after a gap
    this.pitchMarks ??= new GapMarks();
    this.depthChart = new RollingChart($("#chart-depth"), [
      { label: "depth", color: "#ffd23f", width: 2.5 },
      { label: "target", color: "#38d6ff", width: 2, dash: [8, 5] },
      { label: "setpoint", color: "#8aa4c0", width: 1, dash: [2, 4] },
    ], { unit: "cm", invert: true, windowS: win, minSpan: 6, plugins: [gapMarksPlugin(this.depthMarks)] });
    this.pitchChart = new RollingChart($("#chart-pitch"), [
      { label: "pitch", color: "#ffd23f", width: 2.5 },
      { label: "target", color: "#38d6ff", width: 2, dash: [8, 5] },
      { label: "setpoint", color: "#8aa4c0", width: 1, dash: [2, 4] },
    ], { unit: "deg", windowS: win, minSpan: 3, plugins: [gapMarksPlugin(this.pitchMarks)] });
    this.thrustChart = new RollingChart($("#chart-thrust"), [
      { label: "front", color: "#7dffb0", width: 2, digits: 2 },
      { label: "rear", color: "#ff7edb", width: 2, digits: 2 },
      { label: "+limit", color: "#ff3b3b", width: 1.5, dash: [4, 4], digits: 2 },
      { label: "−limit", color: "#ff3b3b", width: 1.5, dash: [4, 4], digits: 2 },
    ], { unit: "N", windowS: win, minSpan: 2.6, height: 150 });
    this.charts = [this.depthChart, this.pitchChart, this.thrustChart];
    this.estimatesChart = null;
    this.estimateKeys = "";
  }

  // Estimates depend on the controller (PID has none): rebuild the chart when their names change.
  ensureEstimatesChart(estimates) {
    // null is a value too (an estimate not defined yet): only the set of names matters here.
    const keys = Object.keys(estimates).filter((k) => estimates[k] === null || typeof estimates[k] === "number");
    const sig = keys.join(",");
    if (sig === this.estimateKeys) return keys;
    this.estimateKeys = sig;
    this.estimatesChart?.plot.destroy();
    this.estimatesChart?.resizer.disconnect();
    this.charts = this.charts.filter((c) => c !== this.estimatesChart);
    $("#chart-estimates").replaceChildren();
    this.estimatesChart = null;
    $("#estimates-note").textContent = keys.length ? "click a legend entry to hide it" : "none for this controller";
    if (keys.length) {
      this.estimatesChart = new RollingChart($("#chart-estimates"),
        keys.map((k, i) => ({ label: k, color: PALETTE[i % PALETTE.length], width: 1.8, digits: 3 })),
        { unit: "estimate", windowS: Number($("#time-window").value), minSpan: 0.1, height: 150 });
      this.charts.push(this.estimatesChart);
    }
    return keys;
  }

  setupReadOnly() {
    if (this.api.canWrite) return;
    $("#readonly-banner").hidden = false;
    $("#readonly-banner").dataset.reason = this.readonlyReason ? "rejected" : "no-token";
    if (this.readonlyReason) $("#readonly-reason").textContent = this.readonlyReason;
    $("#estop").classList.add("readonly");
    $("#estop").title = "E-STOP needs the pilot token: open the URL printed by `acrov serve` (…?token=…)";
    $("#take-control").disabled = true;
    $("#take-control").title = "Needs the pilot token";
    $("#pilot-enable").checked = false;
    $("#pilot-enable").disabled = true;
    this.lease.setReadOnly();
    this.leaseStatus("readonly");
  }

  setupPilotPanel() {
    const axes = $("#pilot-axes");
    /** @type {Record<string, HTMLElement>} */
    this.axisFills = {};
    for (const a of AXES) {
      const d = document.createElement("div");
      d.className = "axis";
      d.innerHTML = `${a}<div class="axis-track"><div class="axis-fill"></div></div>`;
      axes.append(d);
      this.axisFills[a] = d.querySelector(".axis-fill");
    }
    const scale = $("#pilot-scale");
    scale.oninput = () => ($("#pilot-scale-value").textContent = `${scale.value} %`);
    $("#pilot-enable").onchange = (e) => this.pilot.setEnabled(e.target.checked && this.api.canWrite);
    this.pilot.setEnabled(this.api.canWrite && $("#pilot-enable").checked);
  }

  showPilot(cmd, pad) {
    for (const a of AXES) {
      const v = cmd[a];
      const w = Math.abs(v) * 50;
      this.axisFills[a].style.width = `${w}%`;
      this.axisFills[a].style.left = v >= 0 ? "50%" : `${50 - w}%`;
    }
    const text = pad ? `Gamepad: ${pad}` : "No gamepad (press a button on it to connect). Releasing every control, or leaving the window, sends neutral.";
    if ($("#gamepad-status").textContent !== text) $("#gamepad-status").textContent = text;
  }

  failed(text, err) {
    const el = $("#message");
    showMessage(text, "error", this.action(err?.action));
    el.title = err?.raw && err.raw !== err.message ? `server: ${err.raw}` : "";
  }

  // The pilot's input has no effect (reason), or acts again (null): one message when it starts,
  // and a hint in the piloting panel for as long as it lasts.
  pilotIgnored(reason) {
    const hint = $("#pilot-hint");
    const text = reason ? IGNORED_TEXT[reason] ?? `Input ignored by the server (${reason})` : "";
    hint.textContent = text;
    hint.dataset.reason = reason ?? "";
    hint.hidden = !reason;
    if (reason) showMessage(text, "warn");
  }

  async toggleControl() {
    try {
      if (this.lease.held) {
        await this.lease.release();
        showMessage("Control released");
      } else {
        const res = await this.takeLease();
        this.alerts.clear("lease_lost");
        showMessage(res?.resumed ? "You have control again (the same lease, resumed)" : "You have control");
      }
    } catch (err) {
      this.failed(`Take control failed: ${err.message}`, err);
    }
  }

  // Someone else holds the lease (409 lease_held): the pilot may take it over, knowingly.
  async takeLease() {
    try {
      return await this.lease.take();
    } catch (err) {
      if (err.code !== "lease_held" && !(err.status === 409 && !err.code)) throw err;
      const who = this.lease.holder ?? this.api.leaseHolder;
      if (!confirm(`${err.message}.\n\nTake control from ${who ?? "that client"}?`)) throw err;
      return await this.lease.take({ force: true });
    }
  }

  // The lease pill: who holds the lease now (every console, from every frame), for how long,
  // and whether it is this console.
  leaseStatus(status = this.lease.status, detail = this.leaseDetail ?? "") {
    this.leaseDetail = detail;
    // Without the telemetry nobody here knows who holds the lease now (the server may be down).
    if (this.telemetry && this.telemetry.status !== "connected" && status !== "readonly") status = "unknown";
    const nameEl = $("#console-name");
    if (nameEl.textContent !== `this: ${this.lease.clientName}`) nameEl.textContent = `this: ${this.lease.clientName}`;
    const pill = $("#lease-status");
    const cur = this.lease.current;
    const who = cur ? `${cur.client} has control` : "nobody has control";
    const since = cur ? ` · ${held(cur.since_s)}` : "";
    const text = {
      readonly: `read-only · ${who}${since}`,
      none: cur ? `${who}${since}` : "no lease: nobody has control",
      held: `YOU HAVE CONTROL${since}`,
      other: `${who}${since}`,
      resumable: `your lease (before the reload)${since}`,
      lost: `LEASE LOST · ${who}`,
      unknown: "lease unknown: no connection",
    }[status] ?? status;
    if (pill.textContent !== text || pill.dataset.state !== status) setPill(pill, status, text);
    pill.dataset.holder = cur?.client ?? "";
    pill.dataset.mine = String(status === "held");
    pill.title = [cur ? `${cur.client} has held the pilot lease for ${held(cur.since_s)}` +
      (status === "held" ? " (this console)" : "") : "Nobody holds the pilot lease", detail].filter(Boolean).join(". ");
    $("#take-control").textContent = status === "held" ? "Release control" : status === "resumable" ? "Resume control" : "Take control";
  }

  // Telemetry older than STALE_AFTER_MS: the readouts dim (body.no-telemetry) and say how old.
  showTelemetryAge() {
    const el = $("#telemetry-age");
    const age = this.telemetry?.ageMs() ?? Infinity;
    const old = this.frame !== null && age > STALE_AFTER_MS;
    el.hidden = !old;
    if (old) el.textContent = `TELEMETRY ${Number.isFinite(age) ? (age / 1000).toFixed(1) : "–"} s OLD: do not fly on these numbers`;
  }

  connectionStatus(status, detail = "") {
    const text = { connecting: "connecting…", connected: "connected", stale: "NO TELEMETRY", lost: "CONNECTION LOST",
                   refused: "TELEMETRY REFUSED" }[status];
    setPill($("#connection-status"), status, text);
    $("#connection-status").title = detail;
    // Without telemetry every number on screen is old: dim them so nobody flies on them.
    document.body.classList.toggle("no-telemetry", status !== "connected");
    this.alerts.setStale(status !== "connected");
    if (status === "lost") this.alerts.raise("connection_lost", "Connection to the server lost: reconnecting. The vehicle keeps its last mode.");
    else if (status === "stale") this.alerts.raise("connection_lost", `No telemetry for more than ${STALE_AFTER_MS / 1000} s.`);
    else if (status === "refused") this.alerts.raise("connection_lost", `The server refused the telemetry: ${detail}`);
    else if (status === "connected") {
      const wasLost = this.alerts.local.has("connection_lost");
      this.alerts.clear("connection_lost");
      if (wasLost) this.reload(); // the server may have restarted: refresh what it knows
    }
  }

  async reload() {
    try {
      this.config = await this.api.config();
    } catch {
      this.config = null; // the forms keep their last limits; the next reconnection reads it again
    }
    if (this.config) this.applyConfig();
    this.gains.load();
    this.trajectories.refreshList();
    this.api.alerts().then((h) => this.alerts.seedHistory(h)).catch(() => {});
    this.recordings.refresh();
    if (!this.replay.active) await this.fillHistory();
  }

  // A mapped gamepad button (E-STOP aside: the pilot sends it at once): the console's own button
  // for arm and the modes, a step of the held target for the trims.
  padAction(action) {
    if (action in PAD_BUTTONS) {
      $(PAD_BUTTONS[action]).click();
      return;
    }
    const trims = { depth_trim_up: ["depth", -DEPTH_TRIM_M], depth_trim_down: ["depth", DEPTH_TRIM_M],
                    pitch_trim_up: ["pitch", PITCH_TRIM_RAD], pitch_trim_down: ["pitch", -PITCH_TRIM_RAD] };
    if (action in trims) this.trim(...trims[action]);
  }

  // A trim moves the held target by a step, within the envelope; an axis not held has none to move.
  async trim(axis, step) {
    const ref = this.frame?.reference;
    const target = axis === "depth" ? ref?.target_depth_m : ref?.target_pitch_rad;
    if (target === null || target === undefined) {
      showMessage(`${axis === "depth" ? "Depth" : "Pitch"} trim: the ${axis} is not held (press Auto ${axis} first)`, "warn");
      return;
    }
    const env = this.config?.envelope;
    let next = target + step;
    if (env && axis === "depth") next = Math.max(env.depth_min_m, Math.min(env.depth_max_m, next));
    if (env && axis === "pitch") next = Math.max(-env.max_pitch_rad, Math.min(env.max_pitch_rad, next));
    try {
      await this.api.setSetpoint(axis === "depth" ? { depth_m: next } : { pitch_rad: next });
      showMessage(axis === "depth" ? `Depth target ${fmt(cm(next), 1)} cm` : `Pitch target ${fmt(deg(next), 1)} deg`);
    } catch (err) {
      this.failed(`Trim refused: ${err.message}`, err);
    }
  }

  // Replay of a recorded run on the charts and the HUD (the readouts stay live: they are the vehicle now).
  /** @param {RunSeriesOut} series @param {Pick<RunSummary, "id">} run */
  startReplay(series, run) {
    const t = series.t_s;
    const c = (xs, f) => xs.map((v) => (v === null ? NaN : f(v)));
    const none = t.map(() => NaN);
    this.depthChart.load(t, [c(series.depth_m, cm), c(series.reference_depth_m, cm), none]);
    this.pitchChart.load(t, [c(series.pitch_rad, deg), c(series.reference_pitch_rad, deg), none]);
    const [high, low] = this.chartLimits;
    this.thrustChart.load(t, [c(series.thrust5_n, Number), c(series.thrust6_n, Number), t.map(() => high),
                              t.map(() => low)]);
    this.estimatesChart?.clear();
    document.body.classList.add("replaying");
    this.replayVideo.open(run.id).then(() => this.replay.active && this.replayVideo.show(this.replay.t));
    this.replay.open(series, run);
  }

  // A mark's moment in the replay of its recording.
  async jumpToMark(m) {
    if (!m.run_id) return;
    try {
      this.startReplay(await this.api.runSeries(m.run_id), { id: m.run_id });
      this.replay.seek(m.t_s);
    } catch (err) {
      this.failed(`Replay of ${m.run_id} failed: ${err.message}`, err);
    }
  }

  /** @param {number} t @param {number} i */
  showReplay(t, i) {
    const s = /** @type {RunSeriesOut} */ (this.replay.series); // called while a replay is shown
    this.replayIndex = i;
    this.dirty = true;
    this.replayVideo.show(t);
    for (const ch of this.charts) ch.setEnd(t);
    this.charts.forEach((ch) => ch.redraw());
    this.hud.update({ depth_m: s.depth_m[i], pitch_rad: s.pitch_rad[i], roll_rad: s.roll_rad[i], yaw_rad: s.yaw_rad[i],
                      reference_depth_m: s.reference_depth_m[i], target_depth_m: null, mode: "",
                      replay: `REPLAY · t ${fmt(s.t_s[i], 1)} s` });
  }

  endReplay() {
    document.body.classList.remove("replaying");
    $("#live-strip").hidden = true;
    this.replayIndex = null;
    this.replayVideo.close();
    for (const ch of this.charts) ch.setEnd(null);
    this.dirty = true;
    this.fillHistory();
  }

  // The charts start with the recent flight (GET /api/history), not empty.
  async fillHistory() {
    let h;
    try {
      h = await this.api.history(HISTORY_S);
    } catch {
      return; // the charts fill from the frames
    }
    const t = h.t_s;
    const c = (xs, f) => xs.map((v) => (v === null ? NaN : f(v)));
    this.depthChart.load(t, [c(h.depth_m, cm), c(h.reference_depth_m, cm), c(h.target_depth_m, cm)]);
    this.pitchChart.load(t, [c(h.pitch_rad, deg), c(h.reference_pitch_rad, deg), c(h.target_pitch_rad, deg)]);
    const [high, low] = this.chartLimits;
    this.thrustChart.load(t, [c(h.thrust5_n, Number), c(h.thrust6_n, Number), t.map(() => high), t.map(() => low)]);
    this.charts.forEach((ch) => ch.redraw());
  }

  applyConfig() {
    const c = /** @type {ConfigOut} */ (this.config); // called once it is read
    this.limitN = c.thruster_limit_n;
    const key = JSON.stringify(c.thrusters);
    if (key !== this.thrustersKey) { // the plant's thrusters: their bars, names and limits
      this.thrustersKey = key;
      this.thrust.setThrusters(c.thrusters);
      const of = (/** @type {string} */ g) => c.thrusters.flatMap((t, i) => (t.group === g ? [i] : []));
      this.verticalGroups = [of("front"), of("rear")];
      this.health.vertical = [...of("front"), ...of("rear")];
      this.chartLimits = groupLimits(c.thrusters);
    }
    if (!this.frame) this.showArmed(c.armed, null);
    this.modes.setLimits(c.envelope);
    this.modes.setVehicleModes(c.vehicle_modes);
    this.hud.setLimits(c.envelope);
    this.showCamera(c.camera_url);
    this.trajectories.setLimits(c.envelope);
    const url = c.viser_url;
    const link = $("#scene-link");
    if (url) {
      link.href = url;
      link.textContent = "open in a new tab ↗";
    } else {
      link.removeAttribute("href");
      link.textContent = "3D scene not running";
    }
    this.sceneUrl = url;
  }

  // The camera's MJPEG stream under the HUD, or the neutral background without one.
  showCamera(url) {
    const pane = $("#video-pane");
    const img = $("#video");
    if (!url) {
      img.hidden = true;
      img.removeAttribute("src");
      pane.dataset.camera = "none";
      $("#video-caption").textContent = "No camera configured (acrov serve --camera-url URL)";
      return;
    }
    if (img.getAttribute("src") === url) return;
    img.onload = () => (pane.dataset.camera = "on");
    img.onerror = () => {
      pane.dataset.camera = "error";
      img.hidden = true;
      $("#video-caption").textContent = `Camera not reachable: ${url}`;
    };
    img.hidden = false;
    img.src = url;
  }

  toggleScene() {
    const wrap = $("#scene-frame-wrap");
    if (!wrap.hidden) {
      wrap.hidden = true;
      wrap.replaceChildren(); // unload: WebGL is not free
      $("#scene-toggle").textContent = "Show here";
      return;
    }
    if (!this.sceneUrl) return;
    const frame = document.createElement("iframe");
    frame.src = this.sceneUrl;
    frame.title = "3D scene";
    wrap.replaceChildren(frame);
    wrap.hidden = false;
    $("#scene-toggle").textContent = "Hide";
  }

  /** @param {TelemetryFrame} f */
  onFrame(f) {
    // A new instance id: the server restarted, and whatever it knew of us is gone. (A reset
    // renews the run, not the instance: it is no restart.)
    if (this.instanceId && f.instance_id !== this.instanceId) {
      this.restarted(this.frame, f);
      this.lease.serverRestarted();
      this.reload();
    }
    this.instanceId = f.instance_id;
    this.frame = f;
    this.lease.noteHolder(f.lease);
    const s = f.state;
    const ref = f.reference;
    const t = f.t;
    this.health.onFrame(f);
    this.advice.update(f.alerts);
    this.alerts.updateServer(f.alerts);
    this.dirty = true;
    if (this.replay.active) return; // the charts show the recording; the readouts stay live
    // target = the shaped reference the controller tracks; setpoint = where a held axis is heading.
    // An invalid measurement is a gap on its chart (not the held value as a line), and its return is marked.
    const v = validityOf(f);
    this.depthMarks?.note(t, v.depth.valid);
    this.pitchMarks?.note(t, v.attitude.valid);
    const flown = flownAxes(f); // a target no controller flies is no line
    this.depthChart.push(t, [charted(cm(num(s, "depth_m")), v.depth), flownValue(cm(num(ref, "depth_m")), flown.depth),
                             flownValue(cm(num(ref, "target_depth_m")), flown.depth)]);
    this.pitchChart.push(t, [charted(deg(num(s, "pitch_rad")), v.attitude), flownValue(deg(num(ref, "pitch_rad")), flown.pitch),
                             flownValue(deg(num(ref, "target_pitch_rad")), flown.pitch)]);
    const th = f.thrust_n;
    const sum = (/** @type {number[]} */ cols) => (cols.length === 1 ? th[cols[0]] : cols.reduce((a, i) => a + th[i], 0));
    this.thrustChart.push(t, [sum(this.verticalGroups[0]), sum(this.verticalGroups[1]), ...this.chartLimits]);
    const est = f.estimates;
    const keys = this.ensureEstimatesChart(est);
    if (this.estimatesChart) this.estimatesChart.push(t, keys.map((k) => (est[k] === null ? NaN : est[k])));
  }

  // The full-width notice of a server restart: what the vehicle's state was and is now.
  restarted(before, after) {
    const modeText = (f) => {
      const m = normalizeMode(f.mode, f.armed);
      const axes = [m.autoDepth && "depth", m.autoPitch && "pitch"].filter(Boolean).join("+");
      return m.active === "auto" ? `auto ${axes}` : m.active;
    };
    const target = (v, f) => (v === null ? "none (manual)" : f(v));
    const items = [];
    const diff = (what, a, b) => items.push(a === b ? `${what}: ${b} (unchanged)` : `${what}: ${a} → ${b}`);
    if (before) {
      diff("mode", modeText(before), modeText(after));
      diff("armed", before.armed ? "armed" : "disarmed", after.armed ? "armed" : "disarmed");
      diff("target depth", target(before.reference.target_depth_m, (v) => `${fmt(cm(v), 1)} cm`),
           target(after.reference.target_depth_m, (v) => `${fmt(cm(v), 1)} cm`));
      diff("target pitch", target(before.reference.target_pitch_rad, (v) => `${fmt(deg(v), 1)} deg`),
           target(after.reference.target_pitch_rad, (v) => `${fmt(deg(v), 1)} deg`));
      diff("controller", before.controller, after.controller);
      diff("vehicle time", `${fmt(before.t, 1)} s`, `${fmt(after.t, 1)} s`);
      if (this.lease.held) items.push("pilot lease: this console's lease is gone: take control again");
    }
    $("#restart-summary").textContent = "The vehicle's state is the new server's: check it before flying on.";
    $("#restart-changes").replaceChildren(...items.map((t) => Object.assign(document.createElement("li"), { textContent: t })));
    $("#restart-notice").hidden = false;
  }

  render() {
    this.showTelemetryAge();
    this.leaseStatus();
    this.health.render(this.telemetry?.ageMs() ?? Infinity, this.telemetry?.status === "connected");
    this.showBanner();
    if (!this.dirty || !this.frame) return;
    this.dirty = false;
    const f = this.frame;
    const s = f.state;
    const ref = f.reference;
    $("#depth-value").textContent = fmt(cm(num(s, "depth_m")), 1);
    $("#pitch-value").textContent = fmt(deg(num(s, "pitch_rad")), 1);
    const flown = flownAxes(f); // targets only while a controller flies them
    $("#depth-ref").textContent = flown.depth ? fmt(cm(num(ref, "depth_m")), 1) : "–";
    $("#pitch-ref").textContent = flown.pitch ? fmt(deg(num(ref, "pitch_rad")), 1) : "–";
    $("#depth-ref").dataset.flown = String(flown.depth);
    $("#pitch-ref").dataset.flown = String(flown.pitch);
    $("#depth-rate").textContent = fmt(cm(num(s, "depth_rate_mps")), 1);
    $("#roll-value").textContent = fmt(deg(num(s, "roll_rad")), 1);
    $("#clock").textContent = `t ${fmt(f.t, 1)} s`;
    this.showMode(f.mode, f.armed, f.alerts);
    this.modes.showReported(f.link);
    $("#controller-pill").textContent = `ctrl ${f.controller}`;
    this.gains.noteActive(f.controller);
    this.thrust.update(f.thrust_n, f.saturated);
    this.trajectories.updateProgress(f.trajectory, normalizeMode(f.mode, f.armed));
    this.renderEstimates(f.estimates);
    const validity = this.showValidity(f);
    if (this.replay.active) this.showReplayReadouts(f);
    this.showControl();
    if (!this.replay.active) {
      this.hud.update({ depth_m: num(s, "depth_m"), pitch_rad: num(s, "pitch_rad"), roll_rad: num(s, "roll_rad"),
                        yaw_rad: num(s, "yaw_rad"), reference_depth_m: flownValue(num(ref, "depth_m"), flown.depth),
                        target_depth_m: flown.depth ? ref.target_depth_m : null, mode: $("#mode-pill").textContent,
                        replay: null, validity });
      this.charts.forEach((c) => c.redraw());
    }
  }

  // In replay the readouts show the recorded vehicle, as the HUD does; the live one is in its own strip.
  showReplayReadouts(f) {
    const r = this.replay.series;
    const i = this.replayIndex;
    const at = (k, conv) => (r && i != null && r[k]?.[i] != null ? fmt(conv(r[k][i]), 1) : "–");
    $("#depth-value").textContent = at("depth_m", cm);
    $("#pitch-value").textContent = at("pitch_rad", deg);
    $("#depth-ref").textContent = at("reference_depth_m", cm);
    $("#pitch-ref").textContent = at("reference_pitch_rad", deg);
    $("#depth-rate").textContent = "–";
    $("#roll-value").textContent = at("roll_rad", deg);
    for (const id of ["#depth-ref", "#pitch-ref"]) $(id).dataset.flown = "true";
    $("[data-testid=depth-readout]").dataset.valid = "true";
    $("[data-testid=pitch-readout]").dataset.valid = "true";
    $("#depth-invalid").hidden = $("#pitch-invalid").hidden = true;
    const s = f.state;
    $("#live-values").textContent = `depth ${fmt(cm(num(s, "depth_m")), 1)} cm · pitch ${fmt(deg(num(s, "pitch_rad")), 1)} deg · ` +
      `${f.armed ? "armed" : "disarmed"} · ${$("#mode-pill").textContent}`;
    $("#live-strip").hidden = false;
    document.querySelector(".readouts").dataset.replay = "true";
  }

  // Who commands, before the click: without the lease (another console holds it) the command
  // controls are visibly inactive and say who has control (E-STOP stays live: it needs no lease).
  showControl() {
    const status = this.lease.status;
    const holder = this.lease.current?.client ?? null;
    const other = this.api.canWrite && holder !== null && !this.lease.held && status !== "unknown";
    document.body.classList.toggle("not-in-control", other);
    $("#no-control").hidden = !other;
    if (other) $("#no-control-text").textContent = `${holder} has control:`;
  }

  // The critical banner over the flight view (banner.js), from the latest frame, the lease and the link.
  showBanner() {
    const connected = !this.telemetry || this.telemetry.status === "connected";
    const ageMs = this.telemetry?.ageMs() ?? Infinity;
    this.banner.show(criticalLines(this.frame, {
      lease: { status: connected ? this.lease.status : "unknown", holder: this.lease.current?.client ?? null },
      telemetry: { connected: connected || this.frame === null, ageS: ageMs / 1000 },
    }));
  }

  // Each readout, the thrust bars and the health cells say whether their value is a measurement
  // (validity.js); returns the validity with its labels, for the HUD.
  showValidity(f) {
    const v = validityOf(f);
    const opts = { link: v.link };
    const depthLabel = invalidLabel("DEPTH", v.depth, opts);
    const attitudeLabel = invalidLabel("PITCH", v.attitude, opts);
    markReadout($("[data-testid=depth-readout]"), $("#depth-invalid"), "DEPTH", v.depth, opts);
    markReadout($("[data-testid=pitch-readout]"), $("#pitch-invalid"), "PITCH", v.attitude, opts);
    if (!v.depth.valid) $("#depth-rate").textContent = "–"; // a held depth has no rate
    const bars = $("#thrust-bars");
    bars.dataset.valid = String(v.thrust.valid);
    const thrustLabel = invalidLabel("THRUST", v.thrust, opts).replace("THRUST INVALID", "THRUST NOT CONFIRMED");
    $("#thrust-invalid").textContent = thrustLabel;
    $("#thrust-invalid").hidden = v.thrust.valid;
    this.health.noteValidity(v);
    return { ...v, depthLabel, attitudeLabel };
  }

  // The mode pill, the armed pill and the mode buttons, from a frame (the frames are the truth:
  // a command's answer would be overtaken by a frame already on its way, and flicker).
  showMode(modeObj, armedTop, alerts) {
    const mode = normalizeMode(modeObj, armedTop);
    const pill = $("#mode-pill");
    pill.dataset.active = mode.active;
    const axes = [mode.autoDepth && "depth", mode.autoPitch && "pitch"].filter(Boolean).join("+");
    // Surface mode: a controlled ascent, then the thrusters off (the server's "surfaced" alert).
    const surfaced = alerts.some((a) => a.code === "surfaced");
    pill.textContent = mode.active === "estop" ? "E-STOP LATCHED"
      : mode.active === "surface" ? (surfaced ? "SURFACED: thrusters off" : "SURFACE: ascending")
      : mode.active === "trajectory" ? "trajectory"
      : mode.active === "vehicle" ? `vehicle: ${(mode.vehicleMode ?? "").toUpperCase()}`
      : `${mode.active}${axes ? ` (auto ${axes})` : ""}`;
    // The E-STOP's message stays while the latch does, and goes with it (on the frame that shows
    // the latch released: a frame sent before the E-STOP arrived must not take it away).
    if (this.shownActive === "estop" && mode.active !== "estop" && $("#message").dataset.kind === "critical") hideMessage();
    this.shownActive = mode.active;
    this.showArmed(mode.armed, mode.active);
    this.modes.update(modeObj, armedTop);
    this.prearm.update(typeof armedTop === "boolean" ? armedTop : null);
    // A hint that no longer holds goes (the next input that is ignored will say why again).
    const ignored = this.pilot.ignored;
    if ((ignored === "not_armed" && mode.armed) || (ignored === "estop_latched" && mode.active !== "estop")) {
      this.pilot.noteAnswer(null);
    }
  }

  showArmed(armed, active) {
    const pill = $("#armed-status");
    const state = armed === true ? "armed" : armed === false ? "disarmed" : "unknown";
    if (pill.dataset.state === state && pill.dataset.active === String(active)) return;
    pill.dataset.state = state;
    pill.dataset.active = String(active);
    pill.textContent = { armed: "ARMED", disarmed: "DISARMED", unknown: "armed –" }[state];
    pill.title = armed === true ? "Armed: the thrusters follow the mode"
      : active === "estop" ? "Disarmed by the E-STOP: press Manual to re-arm"
      : armed === false ? "Disarmed: thrusters at zero whatever the mode. Press Arm to fly" : "Armed state not known yet";
  }

  renderEstimates(est) {
    const el = $("#estimates-table");
    const entries = Object.entries(est ?? {}).filter(([, v]) => typeof v === "number");
    el.replaceChildren(...entries.map(([k, v]) => {
      const span = document.createElement("span");
      span.innerHTML = `${k} <b></b>`;
      span.querySelector("b").textContent = Number(v).toPrecision(4);
      return span;
    }));
  }

  async start() {
    $("#scene-toggle").onclick = () => this.toggleScene();
    await this.reload();  // config, plans, alerts and the charts' history before the first frame
    this.telemetry = new Telemetry(telemetryUrl(TELEMETRY_HZ), {
      token: this.api.token,
      onFrame: (f) => this.onFrame(f),
      onStatus: (s, detail) => this.connectionStatus(s, detail),
    }).start();
    this.api.socket = this.telemetry; // commands go on the open socket, REST when it is not
    setInterval(() => this.render(), REDRAW_MS);
  }
}

// The token is checked before anything is drawn: a rejected one gives a read-only console that
// says why, not one that looks armed and is refused at the first command.
async function checkedToken() {
  const token = takeToken();
  if (!token) return { token: null };
  try {
    await new Api({ token }).checkToken();
    return { token };
  } catch (err) {
    if (err.status !== 401) return { token }; // the server is not up yet: the commands will tell
    sessionStorage.removeItem("acrov-token");
    return { token: null, readonlyReason: "the pilot token in this console's URL was rejected by the server " +
                                          "(mistyped, or from an earlier run of acrov serve)." };
  }
}

const app = new Console(await checkedToken());
window.acrovConsole = app; // for debugging from the browser's devtools (and the browser tests)
app.start();
