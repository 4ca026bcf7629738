// @ts-check
// The head-up display over the video pane: attitude indicator (roll, pitch), heading tape and depth
// tape with the target and the depth envelope, drawn in SVG. Centimetres and degrees here only:
// update() takes SI values (m, rad) as the frames and the replay series carry them.

import { cm, deg, fmt } from "./units.js";

const NS = "http://www.w3.org/2000/svg";
const W = 480; // the SVG's own units (viewBox): it scales to the pane
const H = 270;
const CX = 210; // the attitude indicator's centre
const CY = 140;
const PX_PER_DEG = 6; // pitch ladder: 6 units per degree (the AC-ROV pitches a few degrees)
const HEADING_SPAN_DEG = 60; // the heading tape shows +-30 deg
const HEADING_LABEL_MARGIN_DEG = 3; // a label closer than this to the tape's end would be cut: tick only
const TAPE_TOP = 40;
const TAPE_BOTTOM = 250;
const TAPE_X = 404;
const TAPE_W = 62;
const PX_PER_CM = 4; // the depth tape shows about +-26 cm around the depth

/** @param {string} name @param {Record<string, unknown>} [attrs] @param {Element | null} [parent] */
function el(name, attrs = {}, parent = null) {
  const node = document.createElementNS(NS, name);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, String(v));
  parent?.append(node);
  return node;
}

function text(parent, x, y, content, attrs = {}) {
  const t = el("text", { x, y, ...attrs }, parent);
  t.textContent = content;
  return t;
}

// Compass label of a heading [deg, 0..360).
function compass(d) {
  return { 0: "N", 90: "E", 180: "S", 270: "W" }[d] ?? String(d);
}

export class Hud {
  // pane: the video pane (its <img> shows the camera); svg goes over it.
  constructor(pane) {
    this.pane = pane;
    this.limits = { depthMinCm: 0, depthMaxCm: 104.8 };
    const svg = el("svg", { viewBox: `0 0 ${W} ${H}`, class: "hud", "data-testid": "hud",
                            preserveAspectRatio: "xMidYMid meet", role: "img", "aria-label": "Head-up display" });
    pane.append(svg);
    this.svg = svg;
    const defs = el("defs", {}, svg);
    const clip = el("clipPath", { id: "hud-att-clip" }, defs);
    el("circle", { cx: CX, cy: CY, r: 95 }, clip);
    const tapeClip = el("clipPath", { id: "hud-tape-clip" }, defs);
    el("rect", { x: TAPE_X, y: TAPE_TOP, width: TAPE_W, height: TAPE_BOTTOM - TAPE_TOP }, tapeClip);
    const headClip = el("clipPath", { id: "hud-head-clip" }, defs);
    el("rect", { x: CX - 120, y: 2, width: 240, height: 30 }, headClip);

    // Attitude: the horizon and pitch ladder move (roll, pitch); the vehicle symbol stays.
    const att = el("g", { "clip-path": "url(#hud-att-clip)" }, svg);
    this.horizon = el("g", { class: "hud-horizon" }, att);
    el("rect", { x: CX - 400, y: CY - 800, width: 800, height: 800, class: "hud-sky" }, this.horizon);
    el("rect", { x: CX - 400, y: CY, width: 800, height: 800, class: "hud-water" }, this.horizon);
    el("line", { x1: CX - 400, y1: CY, x2: CX + 400, y2: CY, class: "hud-line hud-horizon-line" }, this.horizon);
    for (let d = -20; d <= 20; d += 2.5) {
      if (d === 0) continue;
      const y = CY - d * PX_PER_DEG;
      const half = d % 5 === 0 ? 34 : 16;
      el("line", { x1: CX - half, y1: y, x2: CX + half, y2: y, class: "hud-line thin" }, this.horizon);
      if (d % 5 === 0) {
        text(this.horizon, CX + half + 4, y + 4, String(d), { class: "hud-small" });
        text(this.horizon, CX - half - 4, y + 4, String(d), { class: "hud-small", "text-anchor": "end" });
      }
    }
    el("path", { d: `M${CX - 60},${CY} h40 l10,10 l10,-10 h40`, class: "hud-vehicle" }, svg);
    el("circle", { cx: CX, cy: CY, r: 2.5, class: "hud-vehicle-dot" }, svg);
    // The roll scale: ticks at 0, 10, 20, 30 and 45 deg, and a pointer that turns with the roll.
    const rollScale = el("g", {}, svg);
    for (const d of [-45, -30, -20, -10, 0, 10, 20, 30, 45]) {
      const a = ((d - 90) * Math.PI) / 180;
      const r1 = 100;
      const r2 = d % 30 === 0 ? 110 : 106;
      el("line", { x1: CX + r1 * Math.cos(a), y1: CY + r1 * Math.sin(a), x2: CX + r2 * Math.cos(a),
                   y2: CY + r2 * Math.sin(a), class: "hud-line thin" }, rollScale);
    }
    this.rollPointer = el("path", { d: `M${CX},${CY - 99} l-6,10 h12 z`, class: "hud-pointer" }, svg);
    this.rollText = text(svg, 12, 24, "roll –", { class: "hud-value", "data-testid": "hud-roll" });
    this.pitchText = text(svg, 12, 44, "pitch –", { class: "hud-value", "data-testid": "hud-pitch" });

    // Heading tape along the top.
    this.headingTape = el("g", { "clip-path": "url(#hud-head-clip)" }, svg);
    el("path", { d: `M${CX},34 l-5,7 h10 z`, class: "hud-pointer" }, svg);
    this.headingText = text(svg, CX, 54, "–", { class: "hud-value hud-box-text", "text-anchor": "middle",
                                                "data-testid": "hud-heading" });

    // Depth tape on the right: deeper is lower; beyond the envelope hatched red.
    el("rect", { x: TAPE_X, y: TAPE_TOP, width: TAPE_W, height: TAPE_BOTTOM - TAPE_TOP, class: "hud-tape-bg" }, svg);
    this.depthTape = el("g", { "clip-path": "url(#hud-tape-clip)" }, svg);
    const mid = (TAPE_TOP + TAPE_BOTTOM) / 2;
    el("rect", { x: TAPE_X - 4, y: mid - 12, width: TAPE_W + 8, height: 24, class: "hud-box" }, svg);
    this.depthText = text(svg, TAPE_X + TAPE_W / 2, mid + 5, "–", { class: "hud-value hud-box-text",
                                                                   "text-anchor": "middle", "data-testid": "hud-depth" });
    text(svg, TAPE_X + TAPE_W / 2, TAPE_TOP - 6, "depth cm", { class: "hud-small", "text-anchor": "middle" });
    this.targetText = text(svg, TAPE_X - 6, TAPE_BOTTOM + 14, "", { class: "hud-small hud-target-text",
                                                                  "text-anchor": "start", "data-testid": "hud-depth-target" });
    this.modeText = text(svg, 12, H - 12, "", { class: "hud-value", "data-testid": "hud-mode" });
    this.replayText = text(svg, W / 2, H - 12, "", { class: "hud-replay", "text-anchor": "middle",
                                                     "data-testid": "hud-replay" });
    // Invalid measurements (issue 29): the tape hatched and labelled, the attitude texts dimmed.
    const hatch = el("pattern", { id: "hud-hatch", width: 8, height: 8, patternUnits: "userSpaceOnUse",
                                  patternTransform: "rotate(45)" }, defs);
    el("rect", { width: 8, height: 8, class: "hud-hatch-bg" }, hatch);
    el("line", { x1: 0, y1: 0, x2: 0, y2: 8, class: "hud-hatch-line" }, hatch);
    this.depthInvalid = el("g", { class: "hud-invalid", "data-testid": "hud-depth-invalid", visibility: "hidden" }, svg);
    el("rect", { x: TAPE_X, y: TAPE_TOP, width: TAPE_W, height: TAPE_BOTTOM - TAPE_TOP, fill: "url(#hud-hatch)" },
       this.depthInvalid);
    this.depthInvalidText = text(this.depthInvalid, TAPE_X + TAPE_W / 2, TAPE_TOP + 16, "",
                                 { class: "hud-invalid-text", "text-anchor": "middle" });
    this.depthInvalidAge = text(this.depthInvalid, TAPE_X + TAPE_W / 2, TAPE_TOP + 30, "",
                                { class: "hud-invalid-text", "text-anchor": "middle" });
    this.attitudeInvalid = text(svg, CX, CY + 50, "", { class: "hud-invalid-text hud-invalid-big", "text-anchor": "middle",
                                                      "data-testid": "hud-attitude-invalid", visibility: "hidden" });
    this.state = null;
  }

  // validity: {depth, attitude} as validity.js's validityOf gives them, with their labels.
  showValidity(v) {
    const depthOk = !v || v.depth.valid;
    const attOk = !v || v.attitude.valid;
    this.svg.dataset.depthValid = String(depthOk);
    this.svg.dataset.attitudeValid = String(attOk);
    this.depthInvalid.setAttribute("visibility", depthOk ? "hidden" : "visible");
    this.attitudeInvalid.setAttribute("visibility", attOk ? "hidden" : "visible");
    if (!depthOk) {
      const [what, ...rest] = v.depthLabel.split(/ (?=[\d.]+ s$)/);
      this.depthInvalidText.textContent = what.replace("DEPTH ", "").replace("NO SENSOR LINK", "NO LINK");
      this.depthInvalidAge.textContent = rest.join(" ");
    }
    if (!attOk) this.attitudeInvalid.textContent = v.attitudeLabel;
  }

  // The depth envelope [m] (GET /api/config's): the tape hatches what lies beyond it.
  /** @param {import('./api.js').Schemas['Envelope']} env */
  setLimits(env) {
    if (!env) return;
    this.limits = { depthMinCm: cm(env.depth_min_m), depthMaxCm: cm(env.depth_max_m) };
    if (this.state) this.update(this.state);
  }

  // s: {depth_m, pitch_rad, roll_rad, yaw_rad, reference_depth_m, target_depth_m, mode, replay}
  update(s) {
    this.state = s;
    const roll = deg(s.roll_rad);
    const pitch = deg(s.pitch_rad);
    const r = Number.isFinite(roll) ? roll : 0;
    const p = Number.isFinite(pitch) ? Math.max(-25, Math.min(25, pitch)) : 0;
    // Nose up: the horizon goes down; roll to starboard: it turns the other way.
    this.horizon.setAttribute("transform", `rotate(${-r} ${CX} ${CY}) translate(0 ${p * PX_PER_DEG})`);
    this.rollPointer.setAttribute("transform", `rotate(${-r} ${CX} ${CY})`);
    this.rollText.textContent = `roll ${fmt(roll, 1)}°`;
    this.pitchText.textContent = `pitch ${fmt(pitch, 1)}°`;
    this.drawHeading(deg(s.yaw_rad));
    this.drawDepth(cm(s.depth_m), cm(s.reference_depth_m), s.target_depth_m == null ? NaN : cm(s.target_depth_m));
    this.modeText.textContent = s.mode ?? "";
    this.replayText.textContent = s.replay ?? "";
    this.svg.dataset.replay = String(Boolean(s.replay));
    this.showValidity(s.validity ?? null);
  }

  drawHeading(yawDeg) {
    const g = this.headingTape;
    g.replaceChildren();
    if (!Number.isFinite(yawDeg)) {
      this.headingText.textContent = "hdg –";
      return;
    }
    const hdg = ((yawDeg % 360) + 360) % 360;
    const k = 240 / HEADING_SPAN_DEG;
    const first = Math.ceil((hdg - HEADING_SPAN_DEG / 2) / 5) * 5;
    for (let d = first; d <= hdg + HEADING_SPAN_DEG / 2; d += 5) {
      const x = CX + (d - hdg) * k;
      const major = d % 10 === 0;
      el("line", { x1: x, y1: 32, x2: x, y2: major ? 22 : 27, class: "hud-line thin" }, g);
      const whole = Math.abs(d - hdg) <= HEADING_SPAN_DEG / 2 - HEADING_LABEL_MARGIN_DEG;
      if (major && whole) text(g, x, 17, compass(((d % 360) + 360) % 360), { class: "hud-small", "text-anchor": "middle" });
    }
    this.headingText.textContent = `hdg ${String(Math.round(hdg) % 360).padStart(3, "0")}°`;
  }

  drawDepth(depthCm, refCm, targetCm) {
    const g = this.depthTape;
    g.replaceChildren();
    if (!Number.isFinite(depthCm)) {
      this.depthText.textContent = "–";
      return;
    }
    const mid = (TAPE_TOP + TAPE_BOTTOM) / 2;
    const y = (c) => mid + (c - depthCm) * PX_PER_CM;
    const { depthMinCm, depthMaxCm } = this.limits;
    // Beyond the envelope: hatched red, with the limit drawn.
    if (Number.isFinite(depthMaxCm)) {
      el("rect", { x: TAPE_X, y: y(depthMaxCm), width: TAPE_W, height: 400, class: "hud-out",
                   "data-testid": "hud-envelope-max" }, g);
      el("line", { x1: TAPE_X, y1: y(depthMaxCm), x2: TAPE_X + TAPE_W, y2: y(depthMaxCm), class: "hud-limit" }, g);
    }
    if (Number.isFinite(depthMinCm)) {
      el("rect", { x: TAPE_X, y: y(depthMinCm) - 400, width: TAPE_W, height: 400, class: "hud-out" }, g);
      el("line", { x1: TAPE_X, y1: y(depthMinCm), x2: TAPE_X + TAPE_W, y2: y(depthMinCm), class: "hud-limit" }, g);
    }
    const span = (TAPE_BOTTOM - TAPE_TOP) / 2 / PX_PER_CM;
    for (let c = Math.ceil((depthCm - span) / 2) * 2; c <= depthCm + span; c += 2) {
      const major = c % 10 === 0;
      el("line", { x1: TAPE_X, y1: y(c), x2: TAPE_X + (major ? 14 : 7), y2: y(c), class: "hud-line thin" }, g);
      if (major) text(g, TAPE_X + 18, y(c) + 4, String(c), { class: "hud-small" });
    }
    // The reference the controller tracks (cyan), and where a held depth is heading (dashed).
    if (Number.isFinite(refCm)) {
      const yr = Math.max(TAPE_TOP, Math.min(TAPE_BOTTOM, y(refCm)));
      el("path", { d: `M${TAPE_X + TAPE_W},${yr} l-14,-7 v14 z`, class: "hud-target", "data-testid": "hud-ref-marker" }, g);
    }
    if (Number.isFinite(targetCm)) {
      el("line", { x1: TAPE_X, y1: y(targetCm), x2: TAPE_X + TAPE_W, y2: y(targetCm), class: "hud-setpoint" }, g);
    }
    this.depthText.textContent = fmt(depthCm, 1);
    this.targetText.textContent = Number.isFinite(refCm) ? `target ${fmt(refCm, 1)} cm` : "";
  }
}
