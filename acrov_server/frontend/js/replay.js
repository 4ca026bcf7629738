// @ts-check
// Recordings in the console: the server's runs (GET /api/runs) with their Table 8.3 metrics
// (GET /api/runs/{id}), the replay of one run on the console's own charts and HUD from its
// recorded telemetry (GET /api/runs/{id}/series): a time slider, play / pause and play speeds; and
// the retune of a run (POST /api/runs/{id}/retune starts it, GET reads it): the identified plant, the proposed gains and the
// current and proposed gains side by side on a simulated replay, applied only by the pilot's Apply
// (the ordinary gain edit: the validator, then Revert in the Gains panel).

import { cm, deg, fmt } from "./units.js";

const LIST_MAX = 8; // runs listed (newest first), each with its metrics
const RETUNE_POLL_MS = 1000; // a retune takes tens of seconds: its state read once a second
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

/** @typedef {import('./api.js').Schemas['RetuneResult']} RetuneResult */
/** @typedef {import('./api.js').Schemas['GainsReport']} GainsReport */

// The gains a retune proposes that differ from the run's (the partial edit Apply sends).
/** @param {RetuneResult} r @returns {Record<string, unknown>} */
export function retuneChanges(r) {
  const cur = r.current.gains;
  return Object.fromEntries(Object.entries(r.proposed.gains).filter(([k, v]) => JSON.stringify(cur[k]) !== JSON.stringify(v)));
}

// A phase margin of the validator's margins, in degrees ("–" when the controller has no fixed-gain loop).
/** @param {Record<string, any>} margins @param {string} axis */
function phaseMargin(margins, axis) {
  const loop = margins[`${axis}_margins`] ?? margins[`${axis}_fixed_gain_margins`];
  const pm = loop?.phase_margin_deg;
  return loop == null ? "–" : pm == null ? "∞" : `${fmt(pm, 0)}°`;
}

// The side by side: one row per figure, the current and the proposed gains' values.
/** @param {GainsReport} c @param {GainsReport} p */
function comparisonRows(c, p) {
  const settle = (g) => (g.settling_time_s == null ? "not settled" : `${fmt(g.settling_time_s, 1)} s`);
  return [
    ["settling", settle(c), settle(p)],
    ["depth RMSE", `${fmt(cm(c.depth_rmse_m), 2)} cm`, `${fmt(cm(p.depth_rmse_m), 2)} cm`],
    ["pitch RMSE", `${fmt(deg(c.pitch_rmse_rad), 2)}°`, `${fmt(deg(p.pitch_rmse_rad), 2)}°`],
    ["RMS thrust", `${fmt(c.rms_force_n, 2)} N`, `${fmt(p.rms_force_n, 2)} N`],
    ["depth PM", phaseMargin(c.margins, "depth"), phaseMargin(p.margins, "depth")],
    ["pitch PM", phaseMargin(c.margins, "pitch"), phaseMargin(p.margins, "pitch")],
    ["validator", c.validator_ok ? "ok" : "refuses", p.validator_ok ? "ok" : "refuses"],
  ];
}

// Four significant digits (identified values and gains span 0.01 to 100), no trailing zeros.
/** @param {number} v */
const sig = (v) => (Number.isFinite(v) ? String(Number(v.toPrecision(4))) : "–");

/** @param {string} tag @param {string} [text] @param {string} [className] */
function el(tag, text, className) {
  const e = document.createElement(tag);
  if (text !== undefined) e.textContent = text;
  if (className) e.className = className;
  return e;
}

/** @param {string[][]} rows @param {string[]} head */
function table(rows, head) {
  const t = el("table", undefined, "retune-table mono");
  const tr = el("tr");
  tr.append(...head.map((h) => el("th", h)));
  t.append(tr, ...rows.map((r) => { const row = el("tr"); row.append(...r.map((v) => el("td", v))); return row; }));
  return t;
}

export class RecordingsPanel {
  // onReplay(series, run): replay this run's series. activeController(): the server's controller now
  // (a retune's gains apply to it only); canWrite(): the console has the token; onApplied: gains changed.
  constructor(root, api, { onReplay, onError, onMessage, activeController, canWrite, onApplied }) {
    this.root = root;
    this.api = api;
    this.onReplay = onReplay;
    this.onError = onError;
    this.onMessage = onMessage;
    this.activeController = activeController ?? (() => null);
    /** @type {() => boolean} */
    this.canWrite = canWrite ?? (() => false);
    this.onApplied = onApplied;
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
      <button class="btn run-report" data-testid="run-report" title="Dive report: HTML (offline) and PDF">Report</button>
      <button class="btn run-retune-btn" data-testid="run-retune-btn" title="Identify the plant from this dive, design gains on it and compare them with the dive's in simulation (nothing is applied)">Retune</button></div>
      <dl class="run-metrics mono" data-testid="run-metrics"><dd class="caption">metrics…</dd></dl>
      <div class="run-retune" data-testid="run-retune" hidden></div>`;
    li.querySelector(".run-title").textContent = `${when}${r.active ? " · recording now" : ""}`;
    li.querySelector(".run-sub").textContent = `${r.scenario ?? "?"} · ${r.controller ?? "?"} · ${r.rows} periods`;
    li.querySelector(".run-replay").onclick = () => this.replay(r);
    li.querySelector(".run-report").onclick = () => this.report(r, li);
    const retune = /** @type {HTMLButtonElement} */ (li.querySelector(".run-retune-btn"));
    retune.disabled = !this.canWrite();
    if (!this.canWrite()) retune.title = "Retune needs the pilot token (it runs seconds of work on the server)";
    retune.onclick = () => this.retune(r, li);
    return li;
  }

  // The retune of a run, computed in the server's worker, shown under the run: nothing is applied.
  /** @param {import('./api.js').RunSummary} r @param {HTMLElement} li */
  async retune(r, li) {
    const btn = /** @type {HTMLButtonElement} */ (li.querySelector(".run-retune-btn"));
    const box = /** @type {HTMLElement} */ (li.querySelector(".run-retune"));
    btn.disabled = true;
    btn.textContent = "Retune…";
    box.hidden = false;
    box.dataset.state = "running";
    box.replaceChildren(el("p", "Identifying the plant, designing and simulating (seconds)…", "caption"));
    try {
      let job = await this.api.retune(r.id);
      while (job.state === "running") {
        await new Promise((done) => setTimeout(done, RETUNE_POLL_MS));
        job = await this.api.retuneJob(r.id);
      }
      if (job.state === "done" && job.result) {
        this.showRetune(box, job.result);
        box.dataset.state = "done";
      } else {
        box.dataset.state = "refused";
        box.replaceChildren(el("p", `Retune refused: ${job.problems.join("; ")}`, "verdict error"));
      }
    } catch (err) {
      box.dataset.state = "refused";
      box.replaceChildren(el("p", `Retune refused: ${err instanceof Error ? err.message : String(err)}`, "verdict error"));
    } finally {
      btn.disabled = !this.canWrite();
      btn.textContent = "Retune";
    }
  }

  /** @param {HTMLElement} box @param {RetuneResult} res */
  showRetune(box, res) {
    const params = res.parameters.map((p) => [p.key.replace(/^vehicle\./, ""), sig(p.value),
      `[${sig(p.ci_low)}, ${sig(p.ci_high)}]`, p.kept_because ? "kept (out of range)" : p.identifiable ? "yes" : "no",
      p.recording_plant_value == null ? "–" : sig(p.recording_plant_value)]);
    const changes = retuneChanges(res);
    const gains = Object.entries(changes).map(([k, v]) => [k, sig(Number(res.current.gains[k])), sig(Number(v))]);
    const head = el("p", `${res.controller} on the identified plant, scenario ${res.scenario} (plant ${res.recording_plant}):`, "caption");
    const params_t = table(params, ["identified", "value", "95 % interval", "identifiable", "plant"]);
    params_t.dataset.testid = "retune-parameters";
    const side = table(comparisonRows(res.current, res.proposed), ["simulated", "current", "proposed"]);
    side.dataset.testid = "retune-comparison";
    const gains_t = table(gains, ["gain", "current", "proposed"]);
    gains_t.dataset.testid = "retune-gains";
    const design = el("ul", undefined, "retune-design caption");
    design.append(...res.design.map((d) => el("li", d)));
    const apply = /** @type {HTMLButtonElement} */ (el("button", "Apply proposed gains", "btn primary"));
    apply.dataset.testid = "retune-apply";
    const active = this.activeController();
    const why = !this.canWrite() ? "needs the pilot token"
      : !Object.keys(changes).length ? "the proposal changes nothing"
      : !res.proposed.validator_ok ? "the validator refuses the proposal on the identified plant"
      : active !== res.controller ? `the server flies ${active ?? "another controller"} now, not ${res.controller}`
      : "";
    apply.disabled = why !== "";
    apply.title = why || "The ordinary gain edit: the server's validator checks it, Revert in the Gains panel undoes it";
    apply.onclick = () => this.applyRetune(changes, apply);
    box.replaceChildren(head, params_t, side, gains_t, design, apply, ...(why ? [el("span", ` (${why})`, "caption")] : []));
  }

  /** @param {Record<string, unknown>} changes @param {HTMLButtonElement} btn */
  async applyRetune(changes, btn) {
    btn.disabled = true;
    try {
      await this.api.applyGains(changes);
      btn.textContent = "Applied";
      this.onMessage?.("Applied the retune's gains: Revert in the Gains panel undoes it");
      this.onApplied?.();
    } catch (err) {
      btn.disabled = false;
      this.onError?.(`The retune's gains were refused: ${err instanceof Error ? err.message : String(err)}`, err);
    }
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
