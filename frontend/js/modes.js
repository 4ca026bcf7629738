// Mode buttons, arm / disarm, the held setpoint, surface and e-stop.
//
// Armed (ArduSub's meaning): disarmed, the thrusters stay at zero whatever the mode. E-STOP
// latches and disarms; Manual is the re-arm after an E-STOP (it clears the latch and arms in
// manual). After an arm or a re-arm the stick must be centred once before it acts.

import { fromCm, fromDeg } from "./units.js";

const ARM_WHILE_LATCHED = "E-STOP is latched: press Manual to re-arm";

// frame.mode is GET /api/mode's object {auto_depth, auto_pitch, active, armed}; accept a bare
// string too. `armed` is null when nobody said (an old frame).
export function normalizeMode(mode, armed = undefined) {
  const said = armed ?? (mode && typeof mode === "object" ? mode.armed : undefined);
  const arm = typeof said === "boolean" ? said : null;
  if (mode && typeof mode === "object") {
    return { active: String(mode.active ?? "manual"), autoDepth: Boolean(mode.auto_depth),
             autoPitch: Boolean(mode.auto_pitch), armed: mode.active === "estop" ? false : arm };
  }
  const active = String(mode ?? "manual");
  return { active, autoDepth: active === "auto", autoPitch: active === "auto", armed: active === "estop" ? false : arm };
}

export class ModePanel {
  constructor(root, api, { trajectories, onMessage, onError, onArmed, estopButton }) {
    this.api = api;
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
    for (const b of [...Object.values(this.buttons), this.armButton, this.disarmButton]) b.disabled = !api.canWrite;
    this.$("#setpoint-apply").disabled = !api.canWrite;
    if (!api.canWrite) this.armButton.title = this.disarmButton.title = "Needs the pilot token";
  }

  // One command; its answer (for a mode change {active, auto_depth, auto_pitch, armed}) or null.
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
    // No lease needed for e-stop (issue 5): send it at once, tell the pilot only if it failed.
    await this.act("E-STOP", () => this.api.estop(), "E-STOP: all thrusters off, latched. Press Manual to re-arm.");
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

  async setpoint() {
    const body = {};
    const d = this.$("#sp-depth").value;
    const p = this.$("#sp-pitch").value;
    if (d !== "") body.depth_m = fromCm(Number(d));
    if (p !== "") body.pitch_rad = fromDeg(Number(p));
    if (!Object.keys(body).length) return;
    await this.act("setpoint", () => this.api.setSetpoint(body));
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
    b.manual.classList.toggle("on", active === "manual" && !autoDepth && !autoPitch);
    b.autoDepth.classList.toggle("on", autoDepth && inAuto);
    b.autoPitch.classList.toggle("on", autoPitch && inAuto);
    b.trajectory.classList.toggle("on", active === "trajectory");
    b.hold.classList.toggle("on", active === "auto" && autoDepth && autoPitch);
    b.surface.classList.toggle("on", active === "surface");
    this.estopButton.classList.toggle("latched", active === "estop");
    b.autoDepth.setAttribute("aria-pressed", String(autoDepth));
    b.autoPitch.setAttribute("aria-pressed", String(autoPitch));
  }
}
