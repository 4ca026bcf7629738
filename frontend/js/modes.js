// Mode buttons, the held setpoint, surface and e-stop.

import { fromCm, fromDeg } from "./units.js";

// frame.mode is GET /api/mode's object {auto_depth, auto_pitch, active}; accept a bare string too.
export function normalizeMode(mode) {
  if (mode && typeof mode === "object") {
    return { active: String(mode.active ?? "manual"), autoDepth: Boolean(mode.auto_depth), autoPitch: Boolean(mode.auto_pitch) };
  }
  const active = String(mode ?? "manual");
  return { active, autoDepth: active === "auto", autoPitch: active === "auto" };
}

export class ModePanel {
  constructor(root, api, { trajectories, onMessage, onError, estopButton }) {
    this.api = api;
    this.trajectories = trajectories;
    this.onMessage = onMessage;
    this.onError = onError;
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
    this.estopButton = estopButton;
    this.buttons.manual.onclick = () => this.act("manual", () => api.setMode({ active: "manual" }));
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
    for (const b of Object.values(this.buttons)) b.disabled = !api.canWrite;
    this.$("#setpoint-apply").disabled = !api.canWrite;
  }

  async act(what, call, done = `${what}: done`) {
    try {
      await call();
      this.onMessage?.(done);
    } catch (err) {
      this.onError?.(`${what} refused: ${err.message}`, err);
    }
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

  update(mode) {
    this.mode = normalizeMode(mode);
    const { active, autoDepth, autoPitch } = this.mode;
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
