// @ts-check
// Trajectories: upload a JSON or CSV plan, or generate a dam scan, preview its profile, then start it.
// The plan's Start/Stop and progress sit in the Modes panel (in the first viewport); the rest here.

import { profileChart } from "./charts.js";
import { checkedNumber } from "./modes.js";
import { inFormUnits } from "./sentences.js";
import { cm, deg, fromCm, fromDeg, fmt } from "./units.js";

const CSV_HEADER = ["t_s", "depth_m", "pitch_rad"];
const MIN_POINTS = 2; // one point is no plan: nothing to fly between
const SCENARIO_ID = "scenario"; // the scenario's own plan: it comes with --scenario, never deleted
const DELETE_CONFIRM_MS = 4000; // a Delete asks once more; the question stands this long

// Parse a plan locally for the preview (the server validates it for real on upload).
export function parsePlan(text, filename) {
  let plan;
  if (/\.csv$/i.test(filename) || !text.trimStart().startsWith("{")) {
    const lines = text.split(/\r?\n/).map((l) => l.trim()).filter(Boolean);
    const header = lines.shift()?.split(",").map((h) => h.trim());
    if (!header || header.join(",") !== CSV_HEADER.join(",")) {
      throw new Error(`the CSV header must be exactly ${CSV_HEADER.join(",")}`);
    }
    const points = lines.map((l, i) => {
      const [t_s, depth_m, pitch_rad] = l.split(",").map(Number);
      if (![t_s, depth_m, pitch_rad].every(Number.isFinite)) throw new Error(`line ${i + 2}: three numbers expected`);
      return { t_s, depth_m, pitch_rad };
    });
    plan = { kind: "csv", name: filename.replace(/\.[^.]*$/, ""), points };
  } else {
    const obj = JSON.parse(text);
    if (!Array.isArray(obj.points)) throw new Error("a trajectory JSON needs a 'points' list");
    plan = { kind: "json", name: obj.name ?? filename.replace(/\.[^.]*$/, ""), points: obj.points, body: obj };
  }
  if (plan.points.length < MIN_POINTS) {
    throw new Error(`a plan needs at least ${MIN_POINTS} points (this one has ${plan.points.length})`);
  }
  return plan;
}

// A name no stored plan has: the name itself, or "name (2)", "name (3)"...
export function uniqueName(name, taken) {
  if (!taken.has(name)) return name;
  for (let k = 2; ; k++) if (!taken.has(`${name} (${k})`)) return `${name} (${k})`;
}

// The condition a refusal's code names, and whether it still holds in `mode` (normalizeMode's).
const STILL_HOLDS = {
  estop_latched: (m) => m.active === "estop",
  not_armed: (m) => m.armed === false,
  trajectory_running: (m) => m.active === "trajectory",
  surfacing: (m) => m.active === "surface",
};

export class TrajectoryPanel {
  constructor(root, api, { onMessage, onError }) {
    this.root = root;
    this.api = api;
    this.onMessage = onMessage;
    this.onError = onError;
    this.$ = (sel) => root.querySelector(sel);
    this.file = this.$("#trajectory-file");
    this.list = this.$("#trajectory-list");
    this.status = this.$("#trajectory-status");
    this.preview = this.$("#trajectory-preview");
    this.deleteBtn = this.$("#trajectory-delete");
    this.deleteAsked = null; // {id, timer} while the Delete asks for its second click
    this.startBtn = document.querySelector("#trajectory-start");
    this.stopBtn = document.querySelector("#trajectory-stop");
    this.progress = document.querySelector("#trajectory-progress");
    this.selectedLabel = document.querySelector("#trajectory-selected");
    this.selected = null; // {id, name, points, warnings}
    this.stored = []; // TrajectorySummary of every stored plan
    this.running = null; // the plan this console started, until the frames say it ended
    this.refusal = null; // the code of the refusal on show, cleared when its condition is gone
    // Dam-scan bounds [cm, cm/s, deg] until GET /api/config gives this vehicle's envelope.
    this.limits = { depthMinCm: 0, depthMaxCm: 104.8, speedMaxCmps: 8.3, ascentMaxCmps: 8.3, pitchMaxDeg: 5.7 };
    this.file.onchange = () => this.fileChosen();
    this.list.onchange = () => this.listChosen();
    this.$("#damscan-form").onsubmit = (e) => {
      e.preventDefault();
      this.damScan();
    };
    this.$("#damscan-form").addEventListener("input", () => this.checkDamScan());
    this.deleteBtn.onclick = () => this.deleteSelected();
    this.startBtn.onclick = () => this.start();
    this.stopBtn.onclick = () => this.stop();
    this.updateButtons();
  }

  // GET /api/config's envelope: the dam-scan form's bounds.
  /** @param {import('./api.js').Schemas['Envelope']} env */
  setLimits(env) {
    this.limits = { depthMinCm: cm(env.depth_min_m), depthMaxCm: cm(env.depth_max_m),
                    speedMaxCmps: cm(env.max_descent_rate_mps), ascentMaxCmps: cm(env.max_ascent_rate_mps),
                    pitchMaxDeg: deg(env.max_pitch_rad) };
    const l = this.limits;
    for (const id of ["#ds-top", "#ds-bottom"]) this.$(id).max = l.depthMaxCm.toFixed(1);
    this.$("#ds-speed").max = Math.min(l.speedMaxCmps, l.ascentMaxCmps).toFixed(1);
    this.$("#ds-pitch").min = (-l.pitchMaxDeg).toFixed(1);
    this.$("#ds-pitch").max = l.pitchMaxDeg.toFixed(1);
    this.checkDamScan();
  }

  async refreshList(selectId) {
    try {
      this.stored = await this.api.trajectories();
    } catch {
      return; /* the list is a convenience: uploads and scans still work */
    }
    const items = this.stored;
    this.list.replaceChildren(new Option("— stored plans —", ""),
      ...items.map((t) => new Option(`${t.name} (${t.duration_s.toFixed(0)} s)`, t.id)));
    if (selectId) this.list.value = selectId;
    else if (!this.selected && items.length) {
      // Preselect the scenario's own plan (the thesis profile for `nominal`): one click to fly it.
      this.list.value = (items.find((t) => t.id === "scenario") ?? items[0]).id;
      await this.listChosen();
    }
  }

  say(kind, lines, code = null) {
    this.refusal = code;
    this.status.className = `verdict ${kind}`;
    this.status.dataset.kind = kind;
    this.status.replaceChildren(...lines.map((l) => Object.assign(document.createElement("div"), { textContent: l })));
  }

  // The selected plan, with the server's warnings about it (e.g. a thruster it saturates).
  saySelected() {
    const p = this.selected;
    if (!p) return;
    this.say(p.warnings.length ? "warning" : "info",
             [`"${p.name}" selected: ${p.points.length} points.`, ...p.warnings.map((w) => `Warning: ${inFormUnits(w)}`)]);
  }

  show(plan) {
    this.selected = plan;
    this.selectedLabel.textContent = plan?.id ? plan.name : "none";
    if (plan?.points?.length) {
      this.chart?.destroy();
      this.chart = profileChart(this.preview, plan.points);
    }
    this.updateButtons();
  }

  updateButtons() {
    this.startBtn.disabled = !this.api.canWrite || !this.selected?.id;
    this.stopBtn.disabled = !this.api.canWrite;
    this.deleteBtn.disabled = !this.api.canWrite || !this.selected?.id || this.selected.id === SCENARIO_ID;
    if (this.deleteAsked && this.deleteAsked.id !== this.selected?.id) this.cancelDelete();
  }

  cancelDelete() {
    if (this.deleteAsked) clearTimeout(this.deleteAsked.timer);
    this.deleteAsked = null;
    this.deleteBtn.textContent = "Delete";
    this.deleteBtn.classList.remove("danger");
  }

  // Two clicks: the first asks (the button says what it will delete), the second deletes.
  async deleteSelected() {
    const plan = this.selected;
    if (!plan?.id || plan.id === SCENARIO_ID) return;
    if (this.deleteAsked?.id !== plan.id) {
      this.cancelDelete();
      this.deleteAsked = { id: plan.id, timer: setTimeout(() => this.cancelDelete(), DELETE_CONFIRM_MS) };
      this.deleteBtn.textContent = `Delete "${plan.name}"?`;
      this.deleteBtn.classList.add("danger");
      return;
    }
    this.cancelDelete();
    try {
      await this.api.deleteTrajectory(plan.id);
    } catch (err) {
      this.say("error", [`Delete of "${plan.name}" refused: ${err.message}`], err.code);
      return;
    }
    this.selected = null;
    this.selectedLabel.textContent = "none";
    this.updateButtons();
    await this.refreshList();
    this.say("ok", [`Deleted "${plan.name}" (and its file in the data folder).`]);
  }

  // A name a stored plan already has gets a suffix: say so, so nobody starts the wrong one.
  nameFor(name) {
    const unique = uniqueName(name, new Set(this.stored.map((t) => t.name)));
    return { name: unique, note: unique === name ? [] : [`A plan named "${name}" is already stored: this one is stored as "${unique}".`] };
  }

  async fileChosen() {
    const f = this.file.files?.[0];
    if (!f) return;
    const text = await f.text();
    let plan;
    try {
      plan = parsePlan(text, f.name);
    } catch (err) {
      this.say("error", [`${f.name}: ${err.message}`]);
      return;
    }
    const previous = this.selected; // a refused upload leaves it selected, as it was
    this.show({ id: null, name: plan.name, points: plan.points, warnings: [] });
    if (!this.api.canWrite) {
      this.say("info", [`${plan.points.length} points (preview only: uploading needs the pilot token)`]);
      return;
    }
    const { name, note } = this.nameFor(plan.name);
    try {
      const res = plan.kind === "csv" ? await this.api.uploadTrajectoryCsv(text, name)
                                      : await this.api.uploadTrajectoryJson({ ...plan.body, name });
      this.show({ id: res.id, name, points: plan.points, warnings: res.warnings });
      await this.refreshList(res.id);
      this.say(res.warnings.length ? "warning" : "ok", [`Uploaded "${name}": ${plan.points.length} points, ` +
        `${fmt(plan.points.at(-1).t_s, 0)} s. Check the preview, then Start.`, ...note, ...res.warnings.map(inFormUnits)]);
    } catch (err) {
      this.show(previous);
      if (previous?.id) this.list.value = previous.id;
      this.say("error", [`Upload of "${plan.name}" refused: ${err.message}`,
                         previous?.id ? `The selected plan is still "${previous.name}".` : "No plan selected."], err.code);
    }
  }

  async listChosen() {
    const id = this.list.value;
    if (!id) return;
    try {
      const body = await this.api.trajectory(id);
      this.show({ id, name: body.name, points: body.trajectory.points, warnings: body.warnings });
      this.saySelected();
    } catch (err) {
      this.say("error", [`Cannot read plan ${id}: ${err.message}`]);
    }
  }

  // The dam-scan form checked as the pilot types, in its units: {params} or {errors}.
  checkDamScan() {
    const l = this.limits;
    const speedMax = this.$("#ds-return").checked ? Math.min(l.speedMaxCmps, l.ascentMaxCmps) : l.speedMaxCmps;
    const f = {
      top: checkedNumber(this.$("#ds-top"), "Top", l.depthMinCm, l.depthMaxCm, "cm"),
      bottom: checkedNumber(this.$("#ds-bottom"), "Bottom", l.depthMinCm, l.depthMaxCm, "cm", { loOpen: true }),
      step: checkedNumber(this.$("#ds-step"), "Step", 0, l.depthMaxCm, "cm", { loOpen: true }),
      speed: checkedNumber(this.$("#ds-speed"), "Speed", 0, speedMax, "cm/s", { loOpen: true, why: "what the vertical thrusters allow" }),
      dwell: checkedNumber(this.$("#ds-dwell"), "Dwell", 0, 3600, "s"),
      pitch: checkedNumber(this.$("#ds-pitch"), "Pitch", -l.pitchMaxDeg, l.pitchMaxDeg, "deg"),
    };
    const errors = Object.values(f).map((x) => x.error).filter(Boolean);
    if (!errors.length && /** @type {number} */ (f.top.value) >= /** @type {number} */ (f.bottom.value)) errors.push(`Top (${f.top.value} cm) must be shallower than Bottom (${f.bottom.value} cm)`);
    for (const [k, x] of Object.entries(f)) this.$(`#ds-${k}`).classList.toggle("invalid", Boolean(x.error));
    const el = this.$("#damscan-error");
    el.replaceChildren(...errors.map((e) => Object.assign(document.createElement("div"), { textContent: e })));
    el.hidden = !errors.length;
    this.$("[data-testid=damscan-preview]").disabled = !this.api.canWrite || errors.length > 0;
    if (errors.length) return { errors };
    return {
      params: {
        top_m: fromCm(f.top.value),
        bottom_m: fromCm(f.bottom.value),
        step_m: fromCm(f.step.value),
        speed_mps: fromCm(f.speed.value),
        dwell_s: f.dwell.value,
        pitch_rad: fromDeg(f.pitch.value),
        return_to_surface: this.$("#ds-return").checked,
      },
    };
  }

  // The server generates the plan (one generator for every client); we preview what it made.
  async damScan() {
    if (!this.api.canWrite) {
      this.say("error", ["Planning a dam scan needs the pilot token (open the URL printed by acrov serve)."]);
      return;
    }
    const { params, errors } = this.checkDamScan();
    if (!params) {
      this.say("error", ["Dam scan not planned:", ...errors]);
      return;
    }
    const { name, note } = this.nameFor("dam scan");
    try {
      const res = await this.api.damScan({ ...params, name });
      const body = await this.api.trajectory(res.id);
      const points = body.trajectory.points;
      this.show({ id: res.id, name, points, warnings: res.warnings });
      await this.refreshList(res.id);
      this.say(res.warnings.length ? "warning" : "ok", [`Dam scan planned: ${points.length} points, ` +
        `${fmt(points.at(-1).t_s, 0)} s. Check the preview, then Start.`, ...note, ...res.warnings.map(inFormUnits)]);
    } catch (err) {
      this.say("error", [`Dam scan refused: ${err.message}`], err.code);
    }
  }

  async start() {
    if (!this.selected?.id) return;
    try {
      await this.api.startTrajectory(this.selected.id);
      this.running = this.selected;
      this.onMessage?.(`Trajectory "${this.selected.name}" started`);
      this.say("ok", [`"${this.selected.name}" started.`]);
    } catch (err) {
      this.say("error", [`Start refused: ${err.message}`], err.code);
      this.onError?.(`Start refused: ${err.message}`, err);
    }
  }

  async stop() {
    try {
      await this.api.stopTrajectory();
      this.say("info", ["Trajectory stopped: holding the plan's depth and pitch of that moment."]);
    } catch (err) {
      this.say("error", [`Stop failed: ${err.message}`], err.code);
    }
  }

  // The mode changed (a frame): a refusal whose condition is gone is no longer shown.
  noteState(mode) {
    const holds = STILL_HOLDS[this.refusal];
    if (holds && !holds(mode)) {
      if (this.selected?.id) this.saySelected();
      else this.say("info", ["No plan selected."]);
    }
  }

  // frame.trajectory (TrajectoryProgress | null) and the frame's mode: the progress, and the
  // status when the plan ends however it ends (Hold, Stop, Disarm, E-STOP, its last point).
  /** @param {import('./api.js').TelemetryFrame['trajectory']} traj @param {ReturnType<typeof import('./modes.js').normalizeMode>} mode */
  updateProgress(traj, mode) {
    if (!traj || mode.active !== "trajectory") {
      this.progress.hidden = true;
      if (this.running) {
        const why = mode.active === "estop" ? "stopped by the E-STOP" : mode.active === "surface" ? "left for the surface mode"
          : "stopped: holding the plan's depth and pitch of that moment";
        this.say("info", [`"${this.running.name}" ${why}.`]);
        this.running = null;
      }
      return;
    }
    this.progress.hidden = false;
    this.running ??= { name: traj.name }; // started by another console: this one follows it too
    const frac = traj.duration_s > 0 ? Math.min(1, traj.elapsed_s / traj.duration_s) : 0;
    this.progress.querySelector(".bar").style.width = `${(frac * 100).toFixed(1)}%`;
    const phase = traj.phase === "finished" ? "finished, holding its last point" : traj.phase;
    this.progress.querySelector(".label").textContent =
      `${traj.name}: ${fmt(traj.elapsed_s, 0)} / ${fmt(traj.duration_s, 0)} s (${phase})`;
    this.progress.dataset.phase = traj.phase;
  }
}
