// @ts-check
// Mode buttons, arm / disarm, the held setpoint, surface and e-stop.
//
// Armed (ArduSub's meaning): disarmed, the thrusters stay at zero whatever the mode. E-STOP
// latches and disarms; Manual is the re-arm after an E-STOP (it clears the latch and arms in
// manual). After an arm or a re-arm the stick must be centred once before it acts.

import { cm, deg, fromCm, fromDeg } from "./units.js";

const ARM_WHILE_LATCHED = "E-STOP is latched: press Manual to re-arm";

// ArduSub's modes by number (ArduSub/mode.h Mode::Number), for what the vehicle's HEARTBEAT reports.
/** @type {Record<number, string>} */
const ARDUSUB_MODES = { 0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 7: "CIRCLE", 9: "SURFACE",
                        16: "POSHOLD", 19: "MANUAL", 20: "MOTOR_DETECT", 21: "SURFTRAK" };

// frame.mode is ModeOut {auto_depth, auto_pitch, active, armed}; null before the first frame
// (then the armed state is not known).
/** @param {import('./api.js').ModeOut | null | undefined} mode @param {boolean} [armed] */
export function normalizeMode(mode, armed = mode?.armed) {
  if (!mode) return { active: "manual", autoDepth: false, autoPitch: false, vehicleMode: null, armed: null };
  return { active: mode.active, autoDepth: mode.auto_depth, autoPitch: mode.auto_pitch,
           vehicleMode: mode.vehicle_mode ?? null, armed: mode.active === "estop" ? false : armed };
}

// A number typed in a form, checked against [lo, hi] (in the form's units): {value} or {error}.
// Empty and non-numeric fields are errors, never 0.
export function checkedNumber(input, label, lo, hi, unit, { required = true, loOpen = false, why = "" } = {}) {
  const raw = input.value.trim();
  if (input.validity?.badInput || (raw === "" && required)) return { error: `${label}: a number is needed` };
  if (raw === "") return { value: null };
  const v = Number(raw);
  if (!Number.isFinite(v)) return { error: `${label}: a number is needed` };
  const r = (x) => +x.toFixed(1);
  if (loOpen ? v <= lo : v < lo) return { error: `${label}: ${v} ${unit} is below the ${loOpen ? "exclusive " : ""}minimum ${r(lo)} ${unit}` };
  if (v > hi) return { error: `${label}: ${v} ${unit} is above the limit ${r(hi)} ${unit}${why ? ` (${why})` : ""}` };
  return { value: v };
}

export class ModePanel {
  constructor(root, api, { trajectories, onMessage, onError, onArmed, onEstop, estopButton }) {
    this.api = api;
    this.onEstop = onEstop;
    // The setpoint's bounds [cm, deg] until GET /api/config gives this vehicle's.
    this.limits = { depthMinCm: 0, depthMaxCm: 104.8, pitchMaxDeg: 5.7 };
    this.trajectories = trajectories;
    this.onMessage = onMessage;
    this.onError = onError;
    this.onArmed = onArmed; // armed or re-armed: the stick must be centred once before it acts
    this.mode = normalizeMode(null);
    this.$ = (sel) => root.querySelector(sel);
    this.buttons = {
      manual: this.$("#mode-manual"),
      autoDepth: this.$("#mode-auto-depth"),
      autoPitch: this.$("#mode-auto-pitch"),
      trajectory: this.$("#mode-trajectory"),
      hold: this.$("#mode-hold"),
      surface: this.$("#mode-surface"),
    };
    this.armButton = this.$("#arm");
    this.disarmButton = this.$("#disarm");
    this.estopButton = estopButton;
    this.buttons.manual.onclick = () => this.manual();
    this.armButton.onclick = () => this.arm();
    this.disarmButton.onclick = () => this.disarm();
    this.buttons.autoDepth.onclick = () => this.act("auto-depth", () => api.setMode({ auto_depth: !this.mode.autoDepth }));
    this.buttons.autoPitch.onclick = () => this.act("auto-pitch", () => api.setMode({ auto_pitch: !this.mode.autoPitch }));
    this.buttons.trajectory.onclick = () => this.trajectory();
    this.buttons.hold.onclick = () => this.hold();
    this.buttons.surface.onclick = () => this.act("surface", () => api.surface());
    // The vehicle's own modes (ArduSub's ALT_HOLD, STABILIZE): shown when GET /api/config offers them.
    /** @type {HTMLButtonElement[]} */
    this.vehicleButtons = [...root.querySelectorAll("[data-vehicle-mode]")];
    for (const b of this.vehicleButtons) {
      const name = b.dataset.vehicleMode;
      b.onclick = () => this.act(`Vehicle ${b.textContent}`, () => api.setMode({ active: "vehicle", vehicle_mode: name }),
                                 `${b.textContent}: the vehicle's own mode flies; any other mode takes it back`);
      b.disabled = !api.canWrite;
    }
    estopButton.onclick = () => this.estop();
    // Escape is E-STOP from anywhere on the page, even while typing in a field: stopping must
    // never depend on where the focus is.
    addEventListener("keydown", (e) => {
      if (e.code === "Escape" && !e.repeat) this.estop();
    });
    this.$("#setpoint-form").onsubmit = (e) => {
      e.preventDefault();
      this.setpoint();
    };
    for (const id of ["#sp-depth", "#sp-pitch"]) this.$(id).addEventListener("input", () => this.checkSetpoint());
    for (const b of [...Object.values(this.buttons), this.armButton, this.disarmButton]) b.disabled = !api.canWrite;
    this.$("#setpoint-apply").disabled = !api.canWrite;
    if (!api.canWrite) this.armButton.title = this.disarmButton.title = "Needs the pilot token";
  }

  // One command; its answer (for a mode change {active, auto_depth, auto_pitch, armed}) or null.
  /**
   * @template T
   * @param {string} what @param {() => Promise<T>} call @param {string | ((res: T) => string)} [done]
   * @returns {Promise<T | null>}
   */
  async act(what, call, done = `${what}: done`) {
    try {
      const res = await call();
      this.onMessage?.(typeof done === "function" ? done(res) : done);
      return res;
    } catch (err) {
      this.onError?.(`${what} refused: ${err.message}`, err);
      return null;
    }
  }

  // Manual disengages the autopilots; after an E-STOP it is the re-arm.
  async manual() {
    const latched = this.mode.active === "estop";
    const res = await this.act("Manual", () => this.api.setMode({ active: "manual" }),
                               latched ? "E-STOP cleared: re-armed in manual" : "Manual: you fly heave and pitch");
    if (res?.armed) this.onArmed?.();
  }

  async arm() {
    if (this.mode.active === "estop") {
      this.onError?.(ARM_WHILE_LATCHED);
      return;
    }
    const res = await this.act("Arm", () => this.api.arm(), "Armed: the thrusters are live");
    if (res) this.onArmed?.();
  }

  async disarm() {
    await this.act("Disarm", () => this.api.disarm(), "Disarmed: thrusters off until you arm again");
  }

  async estop() {
    if (!this.api.canWrite) {
      this.onError?.("E-STOP needs the pilot token: open the console with the URL that `acrov serve` printed " +
                     "(it ends with ?token=...). Read-only consoles cannot stop the vehicle.");
      return;
    }
    // No lease needed for e-stop (issue 5): send it at once. Its confirmation is no green
    // "done": it is a red banner that stays as long as the latch (onEstop).
    try {
      await this.api.estop();
      this.onEstop?.();
    } catch (err) {
      this.onError?.(`E-STOP refused: ${err.message}`, err);
    }
  }

  async hold() {
    if (this.mode.active === "trajectory") await this.act("hold", () => this.api.stopTrajectory());
    else await this.act("hold", () => this.api.setMode({ auto_depth: true, auto_pitch: true }));
  }

  async trajectory() {
    const plan = this.trajectories.selected;
    if (!plan?.id) {
      this.onError?.("Choose or upload a trajectory (or plan a dam scan) in the Trajectory panel first.");
      document.querySelector("#trajectory-panel")?.scrollIntoView({ behavior: "smooth" });
      return;
    }
    await this.trajectories.start();
  }

  // The vehicle modes GET /api/config offers (`vehicle_modes`): their buttons, the others hidden.
  /** @param {string[] | undefined} names */
  setVehicleModes(names) {
    const offered = new Set(names ?? []);
    for (const b of this.vehicleButtons) b.hidden = !offered.has(b.dataset.vehicleMode ?? "");
    const row = this.$("#vehicle-modes");
    if (row) row.hidden = offered.size === 0;
  }

  // The mode the vehicle itself reports (its HEARTBEAT's custom_mode, frame.link.vehicle_mode), beside
  // its buttons: the truth of a hand-off, and of a change the vehicle made by itself.
  /** @param {import('./api.js').Schemas['LinkStats'] | null | undefined} link */
  showReported(link) {
    const el = this.$("#vehicle-reported");
    if (!el) return;
    const n = link?.vehicle_mode;
    el.textContent = n == null ? "–" : (ARDUSUB_MODES[n] ?? `mode ${n}`);
  }

  // This vehicle's envelope (GET /api/config's `envelope`): the setpoint form's bounds.
  /** @param {import('./api.js').Schemas['Envelope']} env */
  setLimits(env) {
    this.limits = { depthMinCm: cm(env.depth_min_m), depthMaxCm: cm(env.depth_max_m), pitchMaxDeg: deg(env.max_pitch_rad) };
    const l = this.limits;
    Object.assign(this.$("#sp-depth"), { min: String(l.depthMinCm), max: l.depthMaxCm.toFixed(1) });
    Object.assign(this.$("#sp-pitch"), { min: (-l.pitchMaxDeg).toFixed(1), max: l.pitchMaxDeg.toFixed(1) });
    this.checkSetpoint();
  }

  // Checked as the pilot types: the body to send, or null (and the errors shown, Set target disabled).
  checkSetpoint() {
    const l = this.limits;
    const depth = checkedNumber(this.$("#sp-depth"), "Depth", l.depthMinCm, l.depthMaxCm, "cm", { required: false });
    const pitch = checkedNumber(this.$("#sp-pitch"), "Pitch", -l.pitchMaxDeg, l.pitchMaxDeg, "deg", { required: false });
    const errors = [depth.error, pitch.error].filter(Boolean);
    this.$("#sp-depth").classList.toggle("invalid", Boolean(depth.error));
    this.$("#sp-pitch").classList.toggle("invalid", Boolean(pitch.error));
    const el = this.$("#setpoint-error");
    el.textContent = errors.join("; ");
    el.hidden = !errors.length;
    this.$("#setpoint-apply").disabled = !this.api.canWrite || errors.length > 0;
    if (errors.length) return null;
    const body = {};
    if (depth.value !== null) body.depth_m = fromCm(depth.value);
    if (pitch.value !== null) body.pitch_rad = fromDeg(pitch.value);
    return body;
  }

  async setpoint() {
    const body = this.checkSetpoint();
    if (!body || !Object.keys(body).length) return;
    await this.act("Set target", () => this.api.setSetpoint(body), "Target set");
  }

  update(mode, armed) {
    this.mode = normalizeMode(mode, armed);
    const { active, autoDepth, autoPitch } = this.mode;
    const latched = active === "estop";
    if (this.api.canWrite) {
      this.armButton.disabled = latched;
      this.armButton.title = latched ? ARM_WHILE_LATCHED : "Let the thrusters run (the stick must be centred)";
      this.disarmButton.title = "Thrusters to zero whatever the mode (a running trajectory stops, holding)";
    }
    this.armButton.classList.toggle("on", this.mode.armed === true);
    this.armButton.setAttribute("aria-pressed", String(this.mode.armed === true));
    this.disarmButton.classList.toggle("engaged", this.mode.armed === false);
    this.disarmButton.setAttribute("aria-pressed", String(this.mode.armed === false));
    const b = this.buttons;
    const inAuto = active === "auto" || active === "manual";
    const holding = active === "auto" && autoDepth && autoPitch; // Hold is lit alone: one mode button lit
    b.manual.classList.toggle("on", active === "manual" && !autoDepth && !autoPitch);
    b.autoDepth.classList.toggle("on", autoDepth && inAuto && !holding);
    b.autoPitch.classList.toggle("on", autoPitch && inAuto && !holding);
    b.trajectory.classList.toggle("on", active === "trajectory");
    b.hold.classList.toggle("on", active === "auto" && autoDepth && autoPitch);
    b.surface.classList.toggle("on", active === "surface");
    for (const v of this.vehicleButtons) {
      const on = active === "vehicle" && this.mode.vehicleMode === v.dataset.vehicleMode;
      v.classList.toggle("on", on);
      v.setAttribute("aria-pressed", String(on));
    }
    this.estopButton.classList.toggle("latched", active === "estop");
    b.autoDepth.setAttribute("aria-pressed", String(autoDepth));
    b.autoPitch.setAttribute("aria-pressed", String(autoPitch));
    this.trajectories.noteState(this.mode);
  }
}
