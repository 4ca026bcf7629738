// @ts-check
// Recordings in the console: the server's runs (GET /api/runs) with their Table 8.3 metrics
// (GET /api/runs/{id}), and the replay of one run on the console's own charts and HUD from its
// recorded telemetry (GET /api/runs/{id}/series): a time slider, play / pause and play speeds.

import { cm, deg, fmt } from "./units.js";

const LIST_MAX = 8; // runs listed (newest first), each with its metrics
const TICK_MS = 100;
export const SPEEDS = [0.5, 1, 2, 5, 10];

// Index of the last sample at or before t in a sorted array (0 if t is before the first).
export function sampleAt(ts, t) {
  let lo = 0;
  let hi = ts.length - 1;
  if (!ts.length || t <= ts[0]) return 0;
  while (lo < hi) {
    const mid = (lo + hi + 1) >> 1;
    if (ts[mid] <= t) lo = mid;
    else hi = mid - 1;
  }
  return lo;
}

// A Table 8.3 metrics line in the console's units (cm, deg).
/** @param {import('./api.js').Schemas['RunMetrics']} m GET /api/runs/{id}'s metrics */
function metricsText(m) {
  const s = (v) => (v == null ? "not settled" : `${fmt(v, 1)} s`);
  const c = (v) => (v == null ? "–" : `${fmt(cm(v), 2)} cm`);
  const d = (v) => (v == null ? "–" : `${fmt(deg(v), 2)}°`);
  const [s5, s6] = m.saturation_fraction;
  return [
    ["Depth", `settling ${s(m.depth.settling_time_s)} · max ${c(m.depth.ss_max_error_m)} · RMSE ${c(m.depth.ss_rmse_m)} · at 15 s ${c(m.depth.error_at_15s_m)}`],
    ["Pitch", `settling ${s(m.pitch.settling_time_s)} · max ${d(m.pitch.ss_max_error_rad)} · RMSE ${d(m.pitch.ss_rmse_rad)}`],
    ["Thrust", `RMS ${m.rms_force_n == null ? "–" : `${fmt(m.rms_force_n, 3)} N`} · saturated T5 ${fmt(s5 * 100, 1)} % · T6 ${fmt(s6 * 100, 1)} %${m.surfaced ? " · surfaced" : ""}`],
  ];
}

export class RecordingsPanel {
  // onReplay(series, run): replay this run's series.
  constructor(root, api, { onReplay, onError }) {
    this.root = root;
    this.api = api;
    this.onReplay = onReplay;
    this.onError = onError;
    this.list = root.querySelector("#runs-list");
    root.querySelector("#runs-refresh").onclick = () => this.refresh();
  }

  async refresh() {
    let runs;
    try {
      runs = await this.api.runs();
    } catch (err) {
      this.list.replaceChildren(Object.assign(document.createElement("li"), { className: "caption", textContent: `Runs not available: ${err.message}` }));
      return;
    }
    const shown = runs.slice(0, LIST_MAX);
    const items = shown.map((r) => this.item(r));
    this.list.replaceChildren(...(items.length ? items : [Object.assign(document.createElement("li"), { className: "caption", textContent: "No recordings yet." })]));
    // One after the other: each is parsed in the server's worker, which other requests share.
    for (const [i, r] of shown.entries()) await this.loadMetrics(r, items[i]);
  }

  /** @param {import('./api.js').RunSummary} r */
  item(r) {
    const li = document.createElement("li");
    li.className = "run";
    li.dataset.testid = "run";
    li.dataset.run = r.id;
    const when = r.started ? new Date(r.started).toLocaleString([], { hour12: false }) : r.id;
    li.innerHTML = `<div class="run-head"><b class="run-title"></b><span class="caption run-sub"></span>
      <button class="btn run-replay" data-testid="run-replay">Replay</button>
      <button class="btn run-report" data-testid="run-report" title="Dive report: HTML (offline) and PDF">Report</button></div>
      <dl class="run-metrics mono" data-testid="run-metrics"><dd class="caption">metrics…</dd></dl>`;
    li.querySelector(".run-title").textContent = `${when}${r.active ? " · recording now" : ""}`;
    li.querySelector(".run-sub").textContent = `${r.scenario ?? "?"} · ${r.controller ?? "?"} · ${r.rows} periods`;
    li.querySelector(".run-replay").onclick = () => this.replay(r);
    li.querySelector(".run-report").onclick = () => this.report(r, li);
    return li;
  }

  async loadMetrics(r, li) {
    const dl = li.querySelector(".run-metrics");
    try {
      const detail = await this.api.run(r.id);
      const m = detail.metrics;
      if (!m) {
        dl.replaceChildren(Object.assign(document.createElement("dd"), { className: "caption", textContent: `no metrics: ${detail.metrics_error ?? "too short"}` }));
        return;
      }
      dl.replaceChildren(...metricsText(m).flatMap(([k, v]) => [Object.assign(document.createElement("dt"), { textContent: k }),
                                                                 Object.assign(document.createElement("dd"), { textContent: v })]));
      dl.dataset.loaded = "true";
    } catch (err) {
      dl.replaceChildren(Object.assign(document.createElement("dd"), { className: "caption", textContent: `no metrics: ${err.message}` }));
    }
  }

  // The dive report (POST /api/runs/{id}/report, built in the server's worker), opened in a new tab.
  async report(r, li) {
    const btn = li.querySelector(".run-report");
    btn.disabled = true;
    btn.textContent = "Report…";
    try {
      const out = await this.api.post(`/api/runs/${encodeURIComponent(r.id)}/report?pdf=true`, {});
      const base = `/api/runs/${encodeURIComponent(r.id)}/report/`;
      li.dataset.report = base + "report.html";
      window.open(base + "report.html", "_blank");
      btn.textContent = `Report (${out.images} images)`;
    } catch (err) {
      btn.textContent = "Report";
      this.onError?.(`Report of ${r.id} failed: ${err.message}`, err);
    } finally {
      btn.disabled = false;
    }
  }

  async replay(r) {
    try {
      this.onReplay(await this.api.runSeries(r.id), r);
    } catch (err) {
      this.onError?.(`Replay of ${r.id} failed: ${err.message}`, err);
    }
  }
}

// The replay bar: a slider over the run's vehicle time, play / pause, the speed; show(t) draws.
export class ReplayControl {
  constructor(root, { onShow, onExit }) {
    this.root = root;
    this.onShow = onShow;
    this.onExit = onExit;
    this.slider = root.querySelector("#replay-slider");
    this.playBtn = root.querySelector("#replay-play");
    this.speedSel = root.querySelector("#replay-speed");
    this.timeEl = root.querySelector("#replay-time");
    this.titleEl = root.querySelector("#replay-title");
    this.speedSel.replaceChildren(...SPEEDS.map((s) => Object.assign(document.createElement("option"), { value: String(s), textContent: `${s}×`, selected: s === 1 })));
    this.slider.oninput = () => this.seek(Number(this.slider.value));
    this.playBtn.onclick = () => (this.playing ? this.pause() : this.play());
    root.querySelector("#replay-exit").onclick = () => this.exit();
    /** @type {import('./api.js').RunSeriesOut | null} */
    this.series = null;
    /** @type {number} */ this.t0; // set by load()
    /** @type {number} */ this.t1;
    /** @type {number} */ this.t;
    /** @type {ReturnType<typeof setInterval> | undefined} */
    this.timer = undefined;
  }

  get active() {
    return this.series !== null;
  }

  /** @param {import('./api.js').RunSeriesOut} series @param {Pick<import('./api.js').RunSummary, "id">} run (only its id is shown) */
  open(series, run) {
    this.series = series;
    this.run = run;
    const ts = series.t_s;
    this.t0 = ts[0];
    this.t1 = ts[ts.length - 1];
    this.slider.min = String(this.t0);
    this.slider.max = String(this.t1);
    this.slider.step = "0.1";
    this.titleEl.textContent = `REPLAY ${run.id}`;
    this.root.hidden = false;
    this.seek(this.t0);
  }

  seek(t) {
    this.t = Math.max(this.t0, Math.min(this.t1, t));
    this.slider.value = String(this.t);
    this.timeEl.textContent = `t ${fmt(this.t, 1)} / ${fmt(this.t1, 1)} s`;
    this.root.dataset.t = String(this.t);
    this.onShow(this.t, sampleAt(/** @type {import('./api.js').RunSeriesOut} */ (this.series).t_s, this.t));
  }

  play() {
    if (this.t >= this.t1) this.seek(this.t0);
    this.playing = true;
    this.playBtn.textContent = "Pause";
    this.playBtn.dataset.playing = "true";
    let last = performance.now();
    clearInterval(this.timer);
    this.timer = setInterval(() => {
      const now = performance.now();
      const step = ((now - last) / 1000) * Number(this.speedSel.value); // vehicle seconds
      last = now;
      this.seek(this.t + step);
      if (this.t >= this.t1) this.pause();
    }, TICK_MS);
  }

  pause() {
    this.playing = false;
    clearInterval(this.timer);
    this.playBtn.textContent = "Play";
    this.playBtn.dataset.playing = "false";
  }

  exit() {
    this.pause();
    this.series = null;
    this.root.hidden = true;
    this.onExit();
  }
}
