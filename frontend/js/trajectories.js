// Trajectories: upload a JSON or CSV plan, or generate a dam scan, preview its profile, then start it.

import { profileChart } from "./charts.js";
import { fromCm, fromDeg, fmt } from "./units.js";

const CSV_HEADER = ["t_s", "depth_m", "pitch_rad"];

// Parse a plan locally for the preview (the server validates it for real on upload).
export function parsePlan(text, filename) {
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
    return { kind: "csv", name: filename.replace(/\.[^.]*$/, ""), points };
  }
  const obj = JSON.parse(text);
  if (!Array.isArray(obj.points)) throw new Error("a trajectory JSON needs a 'points' list");
  return { kind: "json", name: obj.name ?? filename, points: obj.points, body: obj };
}

// GET /api/trajectories/{id}: the summary (where "points" is a count) plus the plan under "trajectory".
function pointsOf(body) {
  for (const list of [body?.trajectory?.points, body?.points]) if (Array.isArray(list)) return list;
  return [];
}

function listOf(body) {
  const items = Array.isArray(body) ? body : body?.trajectories ?? body?.items ?? [];
  return items.map((t) => ({ id: t.id, name: t.name ?? t.trajectory?.name ?? t.id, duration: t.duration_s }));
}

function warningsOf(body) {
  return (body?.warnings ?? []).map((w) => (typeof w === "string" ? w : w.message ?? JSON.stringify(w)));
}

export class TrajectoryPanel {
  constructor(root, api, { onMessage }) {
    this.root = root;
    this.api = api;
    this.onMessage = onMessage;
    this.$ = (sel) => root.querySelector(sel);
    this.file = this.$("#trajectory-file");
    this.list = this.$("#trajectory-list");
    this.status = this.$("#trajectory-status");
    this.preview = this.$("#trajectory-preview");
    this.startBtn = this.$("#trajectory-start");
    this.stopBtn = this.$("#trajectory-stop");
    this.progress = this.$("#trajectory-progress");
    this.selected = null; // {id, name, points}
    this.file.onchange = () => this.fileChosen();
    this.list.onchange = () => this.listChosen();
    this.$("#damscan-form").onsubmit = (e) => {
      e.preventDefault();
      this.damScan();
    };
    this.startBtn.onclick = () => this.start();
    this.stopBtn.onclick = () => this.stop();
    this.updateButtons();
  }

  async refreshList(selectId) {
    try {
      const items = listOf(await this.api.trajectories());
      this.list.replaceChildren(new Option("— stored plans —", ""),
        ...items.map((t) => new Option(`${t.name}${Number.isFinite(t.duration) ? ` (${t.duration.toFixed(0)} s)` : ""}`, t.id)));
      if (selectId) this.list.value = selectId;
      else if (!this.selected && items.length) {
        // Preselect the scenario's own plan (the thesis profile for `nominal`): one click to fly it.
        this.list.value = items[0].id;
        await this.listChosen();
      }
    } catch {
      /* the list is a convenience: uploads and scans still work */
    }
  }

  say(kind, lines) {
    this.status.className = `verdict ${kind}`;
    this.status.replaceChildren(...lines.map((l) => Object.assign(document.createElement("div"), { textContent: l })));
  }

  show(plan) {
    this.selected = plan;
    if (plan?.points?.length) {
      this.chart?.destroy();
      this.chart = profileChart(this.preview, plan.points);
    }
    this.updateButtons();
  }

  updateButtons() {
    this.startBtn.disabled = !this.api.canWrite || !this.selected?.id;
    this.stopBtn.disabled = !this.api.canWrite;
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
    this.show({ id: null, name: plan.name, points: plan.points });
    if (!this.api.canWrite) {
      this.say("info", [`${plan.points.length} points (preview only: uploading needs the pilot token)`]);
      return;
    }
    try {
      const res = plan.kind === "csv" ? await this.api.uploadTrajectoryCsv(text, plan.name)
                                      : await this.api.uploadTrajectoryJson(plan.body);
      this.show({ id: res.id, name: plan.name, points: plan.points });
      await this.refreshList(res.id);
      this.say(warningsOf(res).length ? "warning" : "ok", [`Uploaded "${plan.name}": ${plan.points.length} points, ` +
        `${fmt(plan.points.at(-1).t_s, 0)} s. Check the preview, then Start.`, ...warningsOf(res)]);
    } catch (err) {
      this.say("error", [`Upload refused: ${err.message}`]);
      this.show({ id: null, name: plan.name, points: plan.points });
    }
  }

  async listChosen() {
    const id = this.list.value;
    if (!id) return;
    try {
      const body = await this.api.trajectory(id);
      this.show({ id, name: body.name ?? body.trajectory?.name ?? id, points: pointsOf(body) });
      this.say("info", [`"${this.selected.name}" selected: ${this.selected.points.length} points.`]);
    } catch (err) {
      this.say("error", [`Cannot read plan ${id}: ${err.message}`]);
    }
  }

  damScanParams() {
    const v = (id) => Number(this.$(id).value);
    return {
      top_m: fromCm(v("#ds-top")),
      bottom_m: fromCm(v("#ds-bottom")),
      step_m: fromCm(v("#ds-step")),
      speed_mps: fromCm(v("#ds-speed")),
      dwell_s: v("#ds-dwell"),
      pitch_rad: fromDeg(v("#ds-pitch")),
      return_to_surface: this.$("#ds-return").checked,
    };
  }

  // The server generates the plan (one generator for every client); we preview what it made.
  async damScan() {
    if (!this.api.canWrite) {
      this.say("error", ["Planning a dam scan needs the pilot token (open the URL printed by acrov serve)."]);
      return;
    }
    try {
      const res = await this.api.damScan(this.damScanParams());
      const body = await this.api.trajectory(res.id);
      const points = pointsOf(body);
      this.show({ id: res.id, name: body.name ?? "dam scan", points });
      await this.refreshList(res.id);
      this.say(warningsOf(res).length ? "warning" : "ok", [`Dam scan planned: ${points.length} points, ` +
        `${fmt(points.at(-1)?.t_s, 0)} s. Check the preview, then Start.`, ...warningsOf(res)]);
    } catch (err) {
      this.say("error", [`Dam scan refused: ${err.message}`]);
    }
  }

  async start() {
    if (!this.selected?.id) return;
    try {
      await this.api.startTrajectory(this.selected.id);
      this.onMessage?.(`Trajectory "${this.selected.name}" started`);
      this.say("ok", [`"${this.selected.name}" started.`]);
    } catch (err) {
      this.say("error", [`Start refused: ${err.message}`]);
    }
  }

  async stop() {
    try {
      await this.api.stopTrajectory();
      this.say("info", ["Trajectory stopped: holding where it is."]);
    } catch (err) {
      this.say("error", [`Stop failed: ${err.message}`]);
    }
  }

  // frame.trajectory = {id, elapsed_s, duration_s} | null
  updateProgress(traj) {
    if (!traj) {
      this.progress.hidden = true;
      return;
    }
    this.progress.hidden = false;
    const frac = traj.duration_s > 0 ? Math.min(1, traj.elapsed_s / traj.duration_s) : 0;
    this.progress.querySelector(".bar").style.width = `${(frac * 100).toFixed(1)}%`;
    this.progress.querySelector(".label").textContent =
      `${fmt(traj.elapsed_s, 0)} / ${fmt(traj.duration_s, 0)} s`;
  }
}
