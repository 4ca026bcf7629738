// Critical conditions in a banner over the flight view (issue 29), the way ground stations do it:
// E-STOP, a leak, the sensor link lost, the depth sensor failed, disarmed by a failsafe, the lease
// lost, no telemetry. One line each: what it is, what the vehicle is doing now (from the frame's
// armed state and mode, i.e. what the failsafe that acted really did, not what it intended) and
// the one action the pilot has. It lies over the lower part of the video pane (position
// absolute): it never moves the readouts or the HUD.

import { normalizeMode } from "./modes.js";
import { validityOf } from "./validity.js";

// Failsafe alerts that may have disarmed the vehicle (docs/failsafes.md).
const DISARMING = ["sensor_link_lost", "fs_pilot_input", "heartbeat_lost", "leak", "depth_sensor", "power_stage"];

// What the vehicle is doing now, in a few words.
function doing(frame) {
  const m = normalizeMode(frame.mode, frame.armed);
  if (m.active === "estop") return "thrusters off, latched: it floats up";
  if (!m.armed) return "disarmed, thrusters off: it floats up";
  if (m.active === "surface") return "armed, surfacing under control";
  if (m.active === "trajectory") return "armed, flying the plan";
  if (m.active === "auto") {
    const axes = [m.autoDepth && "depth", m.autoPitch && "pitch"].filter(Boolean).join(" and ");
    return `armed, holding ${axes}${m.autoDepth ? "" : "; you fly the heave"}`;
  }
  return "armed, manual: you fly it";
}

// The banner's lines for this frame: [{code, text, action: {id, label} | null, hint}].
// lease: {status, holder}; telemetry: {connected, ageS}.
/**
 * @param {any} frame
 * @param {{lease?: {status: string, holder: string | null} | null, telemetry?: {connected: boolean, ageS: number}}} [options]
 */
export function criticalLines(frame, { lease = null, telemetry = { connected: true, ageS: 0 } } = {}) {
  const lines = [];
  if (!telemetry.connected) {
    lines.push({ code: "no_telemetry", text: `NO TELEMETRY ${Number.isFinite(telemetry.ageS) ? telemetry.ageS.toFixed(1) : "–"} s: ` +
                 "every number is old; the vehicle keeps its last mode", action: null, hint: "Wait for the link, or stop at the vehicle" });
  }
  if (lease?.status === "lost") {
    lines.push({ code: "lease_lost", text: `LEASE LOST: ${lease.holder ? `${lease.holder} has control` : "nobody has control"}, ` +
                 "this console cannot command", action: { id: "take-control", label: "Take control" }, hint: "" });
  }
  if (!frame) return lines;
  const m = normalizeMode(frame.mode, frame.armed);
  const alerts = new Map((frame.alerts ?? []).map((a) => [a.code, a]));
  const v = validityOf(frame);
  const now = doing(frame);
  if (m.active === "estop") {
    lines.push({ code: "estop", text: `E-STOP: ${now}`, action: { id: "rearm", label: "Re-arm (Manual)" }, hint: "" });
  }
  if (alerts.has("leak")) {
    const act = m.armed && m.active !== "surface" && m.active !== "estop" ? { id: "surface", label: "Surface" } : null;
    lines.push({ code: "leak", text: `LEAK: ${now}`, action: act, hint: act ? "" : "Recover the vehicle" });
  }
  if (!v.link || alerts.has("sensor_link_lost")) {
    lines.push({ code: "sensor_link_lost", text: `NO SENSOR LINK ${v.attitude.ageS.toFixed(1)} s: ${now}`, action: null,
                 hint: "Check the tether; arm again once it is back" });
  }
  const depthBad = alerts.has("depth_sensor") || (!v.depth.valid && v.link && String(v.depth.reason).startsWith("depth"));
  if (depthBad && v.link) {
    const hint = !m.armed || m.active === "estop" ? "Recover the vehicle" : m.autoDepth ? "Watch the depth: it is the last good one"
      : "Fly the heave by hand";
    lines.push({ code: "depth_sensor", text: `DEPTH SENSOR FAILED ${v.depth.ageS.toFixed(1)} s: ${now}`, action: null, hint });
  }
  const said = new Set(lines.map((l) => l.code));
  const by = DISARMING.find((c) => alerts.has(c));
  if (!m.armed && m.active !== "estop" && by && !said.has("sensor_link_lost") && !said.has("leak")) {
    lines.push({ code: "disarmed_failsafe", text: `DISARMED by a failsafe (${by}): thrusters off, it floats up`,
                 action: v.link ? { id: "arm", label: "Arm" } : null, hint: "" });
  }
  return lines;
}

export class CriticalBanner {
  // el: the banner's element (in the video pane); onAction(id): run the action of a line's button.
  constructor(el, { onAction }) {
    this.el = el;
    this.onAction = onAction;
    this.signature = "";
    this.rows = new Map();
  }

  show(lines) {
    const sig = lines.map((l) => `${l.code}:${l.action?.id ?? ""}`).join("|");
    if (sig !== this.signature) {
      this.signature = sig;
      this.rows.clear();
      this.el.replaceChildren(...lines.map((l) => this.row(l)));
    }
    for (const l of lines) {
      const r = this.rows.get(l.code);
      if (r.text.textContent !== l.text) r.text.textContent = l.text;
      if (r.hint && r.hint.textContent !== l.hint) r.hint.textContent = l.hint;
      r.line.title = [l.text, l.hint].filter(Boolean).join(". ");
    }
    this.el.hidden = lines.length === 0;
    this.el.dataset.count = String(lines.length);
  }

  row(l) {
    const line = document.createElement("div");
    line.className = "critical-line";
    line.dataset.code = l.code;
    line.dataset.testid = `banner-${l.code}`;
    const text = document.createElement("span");
    text.className = "critical-text";
    line.append(text);
    let hint = null;
    if (l.action) {
      const b = document.createElement("button");
      b.className = "btn critical-action";
      b.dataset.action = l.action.id;
      b.textContent = l.action.label;
      b.onclick = () => this.onAction?.(l.action.id);
      line.append(b);
    } else if (l.hint !== undefined) {
      hint = document.createElement("span");
      hint.className = "critical-hint";
      line.append(hint);
    }
    this.rows.set(l.code, { line, text, hint });
    return line;
  }
}
