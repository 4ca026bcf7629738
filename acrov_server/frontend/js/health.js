// @ts-check
// Vehicle health at a glance: the link, the telemetry's age and frame rate, the pilot-input rate,
// the control loop's overruns and the vertical thrusters' saturation, each coloured by the
// thresholds below (docs/pilot-guide.md, "Health at a glance", lists them: keep both in step).
// From the telemetry frames (counted here) and GET /api/health (polled once a second).

import { STALE_AFTER_MS } from "./telemetry.js";

export const HEALTH_POLL_MS = 1000;
const OVERRUN_WINDOW_MS = 10_000;
const SATURATION_WINDOW_MS = 5_000;
const RATE_WINDOW_MS = 2_000;

// level(value) -> "ok" | "warn" | "bad"; the numbers are the pilot guide's.
export const THRESHOLDS = {
  // Telemetry age [ms]: past STALE_AFTER_MS (1 s) the readouts dim and nobody flies on them.
  ageMs: { warn: 250, bad: STALE_AFTER_MS },
  // Frames per second, as a fraction of what this console can get (min(20 Hz asked, the loop's rate)).
  frameRate: { warn: 0.75, bad: 0.4 },
  // Pilot inputs the server receives per second while this console sends, as a fraction of what it
  // can count (min(25 Hz sent, the loop's rate): it counts at most one per period): a 10 Hz loop
  // receiving 10 Hz is normal flight, not red.
  inputHz: { warn: 0.75, bad: 0.4 },
  // Loop overruns in the last 10 s.
  overruns: { warn: 1, bad: 5 },
  // Share of the last 5 s with thruster 5 or 6 at its limit.
  saturation: { warn: 0.001, bad: 0.5 },
  // Hardware link: time since the last good sensor packet [s] (0.5 s: the sensor failsafe disarms).
  linkAgeS: { warn: 0.2, bad: 0.5 },
};

// Higher is worse (age, overruns, saturation).
export function levelAbove(value, { warn, bad }) {
  if (!Number.isFinite(value)) return "idle";
  return value >= bad ? "bad" : value >= warn ? "warn" : "ok";
}

// Lower is worse (rates).
export function levelBelow(value, { warn, bad }) {
  if (!Number.isFinite(value)) return "idle";
  return value < bad ? "bad" : value < warn ? "warn" : "ok";
}

// Count events in a sliding window of wall time (performance.now() ms).
class Window {
  constructor(ms) {
    this.ms = ms;
    this.items = [];
  }

  push(at, value = 1) {
    this.items.push([at, value]);
    this.trim(at);
  }

  trim(now) {
    while (this.items.length && this.items[0][0] < now - this.ms) this.items.shift();
  }

  values(now) {
    this.trim(now);
    return this.items.map(([, v]) => v);
  }
}

export class VehicleHealth {
  // root: the health strip; cells are its [data-key] children. expectedHz(): the frame rate this
  // console can get; sending(): whether this console is sending pilot input now.
  constructor(root, api, { expectedHz, sending, inputReachHz = () => 25 }) {
    this.inputReachHz = inputReachHz;
    this.root = root;
    this.api = api;
    this.expectedHz = expectedHz;
    this.sending = sending;
    this.frames = new Window(RATE_WINDOW_MS);
    this.saturation = new Window(SATURATION_WINDOW_MS);
    /** The thrusters with a heave component (config's vertical groups): 5 and 6 on the AC-ROV. @type {number[]} */
    this.vertical = [4, 5];
    this.overruns = new Window(OVERRUN_WINDOW_MS); // [at, total overruns] per poll
    this.inputs = []; // [at, pilot_inputs] of the last two polls
    /** @type {import('./api.js').Schemas['LinkStats'] | null | undefined} */
    this.link = null; // the frame's (hardware only)
    this.validity = null; // the latest frame's, as validity.js's validityOf gives it
    this.dropped = 0;
    this.health = null;
    this.cells = Object.fromEntries([...root.querySelectorAll("[data-key]")].map((c) => [c.dataset.key, c]));
    this.timer = setInterval(() => this.poll(), HEALTH_POLL_MS);
    this.poll();
  }

  /** @param {import('./api.js').TelemetryFrame} f */
  onFrame(f) {
    const now = performance.now();
    this.frames.push(now);
    const sat = f.saturated;
    this.saturation.push(now, this.vertical.some((i) => sat[i]) ? 1 : 0);
    this.link = f.link;
    if (typeof f.dropped === "number") this.dropped = f.dropped;
  }

  // A lost sensor link turns the link and telemetry cells red, whatever the WebSocket's state.
  noteValidity(v) {
    this.validity = v;
  }

  sensorLink(out) {
    const v = this.validity;
    if (!v) return;
    const missing = !v.attitude.valid && ["missing", "sensor_link_lost"].includes(v.attitude.reason);
    if (!v.link || missing) {
      const age = `${v.attitude.ageS.toFixed(1)} s`;
      out.link = { text: v.link ? `no sensor data ${age}` : `NO SENSOR LINK ${age}`, level: v.link ? "warn" : "bad",
                   title: "No valid sensor packet from the vehicle: the numbers shown are the last valid ones" };
      if (!v.link) out.age = { text: `sensor data ${age} old`, level: "bad",
                               title: "The frames arrive, but they carry no measurement: the vehicle's sensors are silent" };
    }
  }

  async poll() {
    let h;
    try {
      h = await this.api.health(OVERRUN_WINDOW_MS / 1000);
    } catch {
      this.health = null; // shown as unknown until the server answers again
      return;
    }
    const now = performance.now();
    this.health = h;
    this.overruns.push(now, h.overruns);
    this.inputs.push([now, h.pilot_inputs]);
    if (this.inputs.length > 2) this.inputs.shift();
  }

  // What each cell shows: {text, level, title}.
  figures(ageMs, connected) {
    const now = performance.now();
    const out = {};
    const fps = this.frames.values(now).length / (RATE_WINDOW_MS / 1000);
    const expected = this.expectedHz();
    // Link: on the simulator there is none; the telemetry's connection is the console's link.
    const l = this.link;
    if (!connected) out.link = { text: "no telemetry", level: "bad", title: "The console's connection to the server" };
    else if (!l) out.link = { text: "simulated", level: "idle", title: "Sim backend: no hardware link" };
    else {
      const age = l.last_good_age_s;
      out.link = { text: `${Number.isFinite(l.rate_hz) ? /** @type {number} */ (l.rate_hz).toFixed(0) : "–"} Hz · lost ${l.lost}`,
                   level: levelAbove(age ?? Infinity, THRESHOLDS.linkAgeS),
                   title: `Last good sensor packet ${age == null ? "never" : `${age.toFixed(2)} s ago`}; CRC errors ${l.crc_errors}` };
    }
    out.age = { text: Number.isFinite(ageMs) ? `${(ageMs / 1000).toFixed(2)} s` : "–",
                level: Number.isFinite(ageMs) ? levelAbove(ageMs, THRESHOLDS.ageMs) : "bad",
                title: "Time since the newest telemetry frame arrived" };
    out.fps = { text: `${fps.toFixed(0)} / ${expected.toFixed(0)} Hz${this.dropped ? ` · ${this.dropped} dropped` : ""}`,
                level: levelBelow(fps / expected, THRESHOLDS.frameRate),
                title: "Telemetry frames per second received, of what this console can get" };
    const [a, b] = this.inputs;
    const inputHz = a && b && b[0] > a[0] ? ((b[1] - a[1]) * 1000) / (b[0] - a[0]) : NaN;
    const sending = this.sending();
    out.input = { text: Number.isFinite(inputHz) ? `${inputHz.toFixed(0)} Hz` : "–",
                  level: sending ? levelBelow(inputHz / this.inputReachHz(), THRESHOLDS.inputHz) : "idle",
                  title: sending ? "Pilot inputs per second the server receives (this console sends 25)"
                    : "Pilot inputs per second the server receives (this console is not sending: idle)" };
    const totals = this.overruns.values(now);
    const recent = totals.length ? totals[totals.length - 1] - totals[0] : NaN;
    // The total goes in the title: beside the recent count it did not fit the cell at 1024 px.
    out.overruns = { text: this.health ? `${recent} in 10 s` : "–",
                     level: this.health ? levelAbove(recent, THRESHOLDS.overruns) : "idle",
                     title: "Control periods that ran late (the machine is overloaded)" +
                       (this.health ? `: ${this.health.overruns} since the server started` : "") };
    const sat = this.saturation.values(now);
    const share = sat.length ? sat.reduce((x, y) => x + y, 0) / sat.length : NaN;
    out.saturation = { text: Number.isFinite(share) ? `${Math.round(share * 100)} % of 5 s` : "–",
                       level: levelAbove(share, THRESHOLDS.saturation),
                       title: "Share of the last 5 s with a vertical thruster (5 or 6) at its limit" };
    if (connected) this.sensorLink(out);
    const cam = this.health?.camera;
    out.camera = !cam ? { text: "none", level: "idle", title: "No camera configured (acrov serve --camera-url URL)" }
      : { text: cam.state === "streaming" ? `ok · ${cam.recorded_frames ?? 0} rec` : cam.state,
          level: cam.state === "streaming" ? "ok" : cam.state === "late" ? "warn" : "bad",
          title: `Camera ${cam.state}; last frame ${cam.last_frame_age_s == null ? "never" : `${cam.last_frame_age_s.toFixed(1)} s ago`}` +
                 `; ${cam.frames} frames read${cam.detail ? `; ${cam.detail}` : ""}` };
    return out;
  }

  render(ageMs, connected) {
    const figures = this.figures(ageMs, connected);
    for (const [key, f] of Object.entries(figures)) {
      const cell = this.cells[key];
      if (!cell) continue;
      const value = cell.querySelector(".health-value");
      if (value.textContent !== f.text) value.textContent = f.text;
      cell.dataset.level = f.level;
      cell.title = f.title;
    }
  }
}
