// Validity is part of every value (issue 29): the frame's `validity` says per measurement whether
// its number is a measurement or the last valid one held, and how old that is. An invalid value
// is drawn dimmed and hatched with what is wrong and since when ("DEPTH INVALID 7.2 s",
// "NO SENSOR LINK"), never in the live colour, wherever it appears: the readouts, the HUD, the
// charts (a gap, and a mark where the value comes back) and the thrust bars.

const LIVE = Object.freeze({ valid: true, ageS: 0, reason: null });

function one(v) {
  if (!v || typeof v !== "object") return LIVE;
  return { valid: v.valid !== false, ageS: Number(v.age_s) || 0, reason: v.reason ?? null };
}

// The frame's validity, normalised: {link, depth, attitude, rates, thrust}; each {valid, ageS, reason}.
// A frame without it (an older server) falls back on state.valid for every measurement.
export function validityOf(frame) {
  const v = frame?.validity;
  if (!v) {
    const ok = frame?.state?.valid !== false;
    const m = ok ? LIVE : { valid: false, ageS: 0, reason: "missing" };
    return { link: true, depth: m, attitude: m, rates: m, thrust: LIVE };
  }
  return { link: v.sensor_link !== false, depth: one(v.depth), attitude: one(v.attitude), rates: one(v.rates),
           thrust: one(v.thrust) };
}

// The label of an invalid measurement: "NO SENSOR LINK 3.1 s" or "DEPTH INVALID 7.2 s" ("" while valid).
export function invalidLabel(what, m, { link = true } = {}) {
  if (m.valid) return "";
  const age = `${m.ageS.toFixed(1)} s`;
  if (!link || m.reason === "sensor_link_lost") return `NO SENSOR LINK ${age}`;
  if (m.reason === "missing") return `${what} NO DATA ${age}`;
  return `${what} INVALID ${age}`;
}

// Why, in words, for a tooltip.
const REASONS = {
  missing: "no sensor packet arrived",
  sensor_link_lost: "no valid sensor packet for the sensor failsafe's timeout: the vehicle was disarmed",
  depth_fault: "the depth board flags a fault",
  depth_nonfinite: "the depth sensor reads nonsense (not a number)",
  depth_out_of_range: "the depth read is outside what the sensor can read here",
  depth_jump: "the depth jumped faster than the vehicle can move",
  depth_stuck: "the depth has not changed for too long (a frozen sensor)",
  attitude_nonfinite: "the attitude sensor reads nonsense (not a number)",
  attitude_out_of_range: "the attitude read is impossible for this vehicle",
  power_stage_silent: "the power stage does not confirm the thrust packets",
};

export function reasonText(reason) {
  return REASONS[reason] ?? String(reason ?? "");
}

// A readout block (the element with .readout-value): data-valid, and its badge's text.
export function markReadout(readout, badge, what, m, opts) {
  const label = invalidLabel(what, m, opts);
  readout.dataset.valid = String(m.valid);
  if (badge.textContent !== label) badge.textContent = label;
  badge.hidden = m.valid;
  readout.title = m.valid ? "" : `Not a measurement: the last valid value, ${m.ageS.toFixed(1)} s old (${reasonText(m.reason)})`;
}

// The chart value of a measurement: NaN (a gap) while invalid.
export function charted(value, m) {
  return m.valid ? value : NaN;
}

// Marks a value that comes back after a gap on a chart: remembers where each gap ended.
export class GapMarks {
  constructor() {
    this.wasValid = true;
    this.returns = []; // vehicle times [s] where the value came back
  }

  note(t, valid) {
    if (valid && !this.wasValid) this.returns.push(t);
    this.wasValid = valid;
    if (this.returns.length > 200) this.returns.shift();
  }

  clear() {
    this.returns = [];
    this.wasValid = true;
  }
}

// A uPlot plugin drawing a dashed vertical mark and "back" at each time in marks.returns.
export function gapMarksPlugin(marks, color = "#ff3b3b") {
  return {
    hooks: {
      draw: [(u) => {
        const ctx = u.ctx;
        const { top, height } = u.bbox;
        ctx.save();
        ctx.strokeStyle = color;
        ctx.fillStyle = color;
        ctx.setLineDash([4, 4]);
        ctx.lineWidth = 1.5 * devicePixelRatio;
        ctx.font = `${11 * devicePixelRatio}px sans-serif`;
        for (const t of marks.returns) {
          const x = u.valToPos(t, "x", true);
          if (!Number.isFinite(x) || x < u.bbox.left || x > u.bbox.left + u.bbox.width) continue;
          ctx.beginPath();
          ctx.moveTo(x, top);
          ctx.lineTo(x, top + height);
          ctx.stroke();
          ctx.fillText("back", x + 3 * devicePixelRatio, top + 12 * devicePixelRatio);
        }
        ctx.restore();
      }],
    },
  };
}
