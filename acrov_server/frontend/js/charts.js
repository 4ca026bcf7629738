// @ts-check
// Rolling time charts on uPlot (vendored, MIT): target and actual on the same axes.

import uPlot from "../vendor/uplot/uPlot.esm.js";

const REWIND_S = 1.0; // a frame up to this much older than the newest point is a duplicate, not a new session
const GAP_S = 2.0; // no frame for this much vehicle time [s]: the lines break there
const MAX_POINTS = 24000; // 20 minutes at 20 Hz: more than the longest window
const AXIS = { stroke: "#c9d4e3", grid: { stroke: "#27313d", width: 1 }, ticks: { stroke: "#3a4655", width: 1 } };

// Index of the first x >= x0 in a sorted array.
function lowerBound(xs, x0) {
  let lo = 0;
  let hi = xs.length;
  while (lo < hi) {
    const mid = (lo + hi) >> 1;
    if (xs[mid] < x0) lo = mid + 1;
    else hi = mid;
  }
  return lo;
}

export class RollingChart {
  // series: [{label, color, dash?, width?}]; options: {unit, invert, windowS, height, minSpan, plugins}
  /**
   * @param {HTMLElement} el
   * @param {any[]} series
   * @param {{unit?: string, invert?: boolean, windowS?: number, height?: number, minSpan?: number, plugins?: any[]}} [options]
   */
  constructor(el, series, { unit = "", invert = false, windowS = 60, height = 170, minSpan = 1, plugins = [] } = {}) {
    this.el = el;
    this.series = series;
    this.windowS = windowS;
    this.minSpan = minSpan;
    /** @type {[number[], ...(number | null)[][]]} */
    this.columns = [[], ...series.map(() => [])];
    this.until = null; // a replay's time: the window ends there instead of at the newest sample
    this.dirty = true;
    const opts = {
      width: Math.max(200, el.clientWidth || 600),
      height,
      legend: { live: false }, // labels only: the readouts carry the numbers
      cursor: { drag: { x: false, y: false } },
      plugins,
      scales: {
        x: { time: false },
        y: { dir: invert ? -1 : 1, range: (u, lo, hi) => this.yRange(lo, hi) },
      },
      axes: [
        { ...AXIS, label: "t [s]", labelSize: 16, size: 36 },
        { ...AXIS, label: unit, labelSize: 18, size: 52 },
      ],
      series: [
        { label: "t", value: (u, v) => (v == null ? "–" : v.toFixed(1)) },
        ...series.map((s) => ({
          label: s.label,
          stroke: s.color,
          width: s.width ?? 2,
          dash: s.dash,
          points: { show: false },
          spanGaps: false,
          value: (u, v) => (v == null ? "–" : v.toFixed(s.digits ?? 1)),
        })),
      ],
    };
    this.plot = new uPlot(opts, this.columns, el);
    this.resizer = new ResizeObserver(() => this.fit());
    this.resizer.observe(el);
  }

  // Keep a minimum span so that noise on a steady value does not fill the chart.
  yRange(lo, hi) {
    if (!Number.isFinite(lo) || !Number.isFinite(hi)) return [-this.minSpan, this.minSpan];
    const mid = (lo + hi) / 2;
    const half = Math.max((hi - lo) / 2, this.minSpan / 2) * 1.12;
    return [mid - half, mid + half];
  }

  fit() {
    const w = this.el.clientWidth;
    if (w > 0 && Math.abs(w - this.plot.width) > 2) this.plot.setSize({ width: w, height: this.plot.height });
  }

  push(t, values) {
    const xs = this.columns[0];
    const last = xs.length ? xs[xs.length - 1] : -Infinity;
    if (t <= last) {
      // A frame the history already holds (sent while it was read) is skipped; time that went
      // back further is a new session (a reset, another server).
      if (last - t < REWIND_S) return;
      this.clear();
    }
    // Frames missing for a while (a reconnection, a stalled tab): a gap, not a line across it.
    if (xs.length && t - last > GAP_S) {
      xs.push(last + 1e-3);
      this.columns.slice(1).forEach((c) => /** @type {(number | null)[]} */ (c).push(null));
    }
    xs.push(t);
    values.forEach((v, i) => this.columns[i + 1].push(Number.isFinite(v) ? v : null));
    if (xs.length > MAX_POINTS * 1.1) {
      const cut = xs.length - MAX_POINTS;
      this.columns.forEach((c) => c.splice(0, cut));
    }
    this.dirty = true;
  }

  // Replace everything with a recorded stretch (GET /api/history): t and one array per series.
  load(t, series) {
    this.columns = [Array.from(t), ...series.map((v) => Array.from(v, (x) => (Number.isFinite(x) ? x : null)))];
    this.dirty = true;
  }

  clear() {
    this.columns.forEach((c) => (c.length = 0));
    this.dirty = true;
  }

  // Draw the window ending at vehicle time t (a replay), or at the newest sample (null).
  setEnd(t) {
    this.until = t;
    this.dirty = true;
  }

  setWindow(seconds) {
    this.windowS = seconds;
    this.dirty = true;
  }

  latest(i) {
    const c = this.columns[i + 1];
    return c.length ? c[c.length - 1] : null;
  }

  // Draw only the visible window: cheap whatever the history length.
  redraw() {
    if (!this.dirty) return;
    this.dirty = false;
    const xs = this.columns[0];
    if (!xs.length) {
      this.plot.setData(this.columns);
      return;
    }
    const tEnd = this.until ?? xs[xs.length - 1];
    const tStart = tEnd - this.windowS;
    const from = Math.max(0, lowerBound(xs, tStart) - 1);
    const to = this.until === null ? xs.length : lowerBound(xs, this.until + 1e-9);
    const data = this.columns.map((c) => c.slice(from, Math.max(from, to)));
    this.plot.batch(() => {
      this.plot.setData(data, false);
      this.plot.setScale("x", { min: Math.max(tStart, xs[0]), max: Math.max(tEnd, xs[0] + 1) });
    });
  }
}

// The preview's pitch axis: at least +-PITCH_SPAN_DEG around the plan's pitch (a level plan's
// constant 0 deg would otherwise get uPlot's default range of 0-100 deg).
const PITCH_SPAN_DEG = 5;

/** @param {unknown} _u @param {number} lo @param {number} hi @returns {[number, number]} */
export function pitchRange(_u, lo, hi) {
  const pad = Math.max(0.1 * (hi - lo), 0.5);
  return [Math.min(lo - pad, -PITCH_SPAN_DEG), Math.max(hi + pad, PITCH_SPAN_DEG)];
}

// A static chart of a planned profile (trajectory preview): depth [cm] and pitch [deg] against t [s].
export function profileChart(el, points, { height = 160 } = {}) {
  el.replaceChildren();
  const t = points.map((p) => p.t_s);
  const depth = points.map((p) => p.depth_m * 100);
  const pitch = points.map((p) => (p.pitch_rad * 180) / Math.PI);
  const opts = {
    width: Math.max(220, el.clientWidth || 360),
    height,
    legend: { live: false },
    cursor: { drag: { x: false, y: false } },
    scales: { x: { time: false }, y: { dir: -1 }, deg: { range: pitchRange } },
    axes: [
      { ...AXIS, label: "t [s]", labelSize: 16, size: 34 },
      { ...AXIS, label: "depth [cm]", labelSize: 18, size: 48 },
      { ...AXIS, side: 1, scale: "deg", label: "pitch [deg]", labelSize: 18, size: 48, grid: { show: false } },
    ],
    series: [
      {},
      { label: "depth [cm]", stroke: "#38d6ff", width: 2, points: { show: false } },
      { label: "pitch [deg]", stroke: "#ffb347", width: 1.5, scale: "deg", points: { show: false } },
    ],
  };
  return new uPlot(opts, [t, depth, pitch], el);
}
