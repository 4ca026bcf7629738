// @ts-check
// The recorded video in a replay: the frame shown at the slider's time (GET /api/runs/{id}/video/frame.jpg,
// the last frame captured at or before it on the telemetry clock) and, if asked, the telemetry subtitles
// (video.vtt, the cues the server wrote at 1 Hz). One frame request at a time: while one is in flight the
// latest asked-for time waits, so a fast slider or a fast play speed never piles up requests.

/** @typedef {{start: number, end: number, text: string}} Cue */

// "00:01:02.345" -> 62.345 s
/** @param {string} text @returns {number} */
export function vttSeconds(text) {
  const parts = text.trim().split(":").map(Number);
  return parts.reduce((acc, v) => acc * 60 + v, 0);
}

/** @param {string} vtt @returns {Cue[]} */
export function parseVtt(vtt) {
  /** @type {Cue[]} */
  const cues = [];
  for (const block of vtt.split(/\r?\n\r?\n/)) {
    const lines = block.split(/\r?\n/);
    const i = lines.findIndex((l) => l.includes("-->"));
    if (i < 0) continue;
    const [a, b] = lines[i].split("-->");
    cues.push({ start: vttSeconds(a), end: vttSeconds(b), text: lines.slice(i + 1).join("\n") });
  }
  return cues;
}

export class ReplayVideo {
  /**
   * @param {HTMLElement} pane the video pane (the live camera's <img> is #video)
   * @param {{headers: () => Record<string, string>, get: (path: string) => Promise<any>}} api
   */
  constructor(pane, api) {
    this.pane = pane;
    this.api = api;
    this.img = /** @type {HTMLImageElement} */ (pane.querySelector("#replay-video"));
    this.subEl = /** @type {HTMLElement} */ (pane.querySelector("#replay-subtitle"));
    this.subsBox = /** @type {HTMLInputElement | null} */ (document.querySelector("#replay-subs"));
    /** @type {string | null} */
    this.runId = null;
    /** @type {Cue[]} */
    this.cues = [];
    /** @type {number | null} */
    this.t0 = null;
    this.inFlight = false;
    /** @type {number | null} */
    this.pending = null;
    /** @type {string | null} */
    this.objectUrl = null;
    if (this.subsBox) this.subsBox.onchange = () => this.showSubtitle(Number(this.pane.dataset.replayT ?? 0));
  }

  /** @param {string} runId */
  async open(runId) {
    this.runId = runId;
    this.cues = [];
    this.t0 = null;
    let info;
    try {
      info = await this.api.get(`/api/runs/${encodeURIComponent(runId)}/video`);
    } catch {
      info = { frames: 0 };
    }
    if (this.runId !== runId) return;
    this.pane.dataset.replayVideo = info.frames ? "on" : "none";
    if (!info.frames) {
      this.img.hidden = true;
      return;
    }
    this.t0 = info.t0_s;
    this.img.hidden = false;
    if (info.subtitles) {
      try {
        const res = await fetch(`/api/runs/${encodeURIComponent(runId)}/video/video.vtt`, { headers: this.api.headers() });
        if (res.ok) this.cues = parseVtt(await res.text());
      } catch {
        /* no subtitles: the picture alone */
      }
    }
  }

  /** @param {number} t vehicle time [s] */
  show(t) {
    this.pane.dataset.replayT = String(t);
    this.showSubtitle(t);
    if (!this.runId || this.pane.dataset.replayVideo !== "on") return;
    if (this.inFlight) {
      this.pending = t;
      return;
    }
    this.fetchFrame(t);
  }

  /** @param {number} t */
  async fetchFrame(t) {
    const runId = this.runId;
    this.inFlight = true;
    try {
      const res = await fetch(`/api/runs/${encodeURIComponent(runId ?? "")}/video/frame.jpg?t_s=${t}`, { headers: this.api.headers() });
      if (res.ok && runId === this.runId) {
        const url = URL.createObjectURL(await res.blob());
        await new Promise((resolve) => {
          this.img.onload = resolve;
          this.img.onerror = resolve;
          this.img.src = url;
        });
        if (this.objectUrl) URL.revokeObjectURL(this.objectUrl);
        this.objectUrl = url;
        this.img.dataset.t = String(t);
        this.img.dataset.frame = res.headers.get("X-Frame") ?? "";
        this.img.dataset.frameT = res.headers.get("X-Frame-T-S") ?? "";
      }
    } catch {
      /* a frame that did not come: the next one will */
    } finally {
      this.inFlight = false;
      const next = this.pending;
      this.pending = null;
      if (next !== null && next !== t) this.fetchFrame(next);
    }
  }

  /** @param {number} t */
  showSubtitle(t) {
    const on = this.subsBox?.checked && this.t0 !== null && this.cues.length;
    const rel = t - (this.t0 ?? 0);
    const cue = on ? this.cues.find((c) => c.start <= rel && rel < c.end) : undefined;
    this.subEl.hidden = !cue;
    this.subEl.textContent = cue ? cue.text : "";
  }

  close() {
    this.runId = null;
    this.img.hidden = true;
    this.subEl.hidden = true;
    delete this.pane.dataset.replayVideo;
    if (this.objectUrl) URL.revokeObjectURL(this.objectUrl);
    this.objectUrl = null;
  }
}
