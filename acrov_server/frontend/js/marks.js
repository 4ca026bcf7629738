// @ts-check
// Marks: a finding saved with the camera's current frame, the telemetry of that instant and a note
// (POST /api/marks), from the Mark button, the M key or a mapped gamepad button; listed with their
// snapshots, their note and severity editable (PATCH /api/marks/{id}), each a jump into the replay.

export const MARK_KEY = "KeyM";
const SEVERITIES = ["info", "minor", "major", "critical"];

/**
 * @typedef {{id: string, t_s: number, note: string, severity: string, source: string, snapshot: string | null,
 *            without_camera: string | null, run_id: string | null, telemetry: Record<string, any>}} Mark
 */

/** @param {EventTarget | null} target */
function isTyping(target) {
  const el = /** @type {HTMLElement | null} */ (target);
  const tag = el?.tagName;
  return tag === "INPUT" || tag === "TEXTAREA" || tag === "SELECT" || Boolean(el?.isContentEditable);
}

export class MarksPanel {
  /**
   * @param {HTMLElement} root the marks panel
   * @param {{headers: () => Record<string, string>, get: (p: string) => Promise<any>,
   *          request: (m: string, p: string, o?: any) => Promise<any>, canWrite: boolean}} api
   * @param {{onJump: (m: Mark) => void, onMessage: (text: string) => void, onError: (text: string, err: any) => void}} hooks
   */
  constructor(root, api, { onJump, onMessage, onError }) {
    this.root = root;
    this.api = api;
    this.onJump = onJump;
    this.onMessage = onMessage;
    this.onError = onError;
    this.list = /** @type {HTMLElement} */ (root.querySelector("#marks-list"));
    this.note = /** @type {HTMLInputElement} */ (root.querySelector("#mark-note"));
    this.severity = /** @type {HTMLSelectElement} */ (root.querySelector("#mark-severity"));
    this.button = /** @type {HTMLButtonElement} */ (root.querySelector("#mark-btn"));
    this.severity.replaceChildren(...SEVERITIES.map((s) => Object.assign(document.createElement("option"), { value: s, textContent: s })));
    this.button.onclick = () => this.mark("console");
    /** @type {string[]} */
    this.urls = [];
    addEventListener("keydown", (e) => {
      if (e.code !== MARK_KEY || isTyping(e.target) || e.ctrlKey || e.metaKey || e.altKey || e.repeat) return;
      e.preventDefault();
      this.mark("key");
    });
  }

  /** @param {"console" | "key" | "gamepad"} source */
  async mark(source) {
    try {
      /** @type {Mark} */
      const m = await this.api.request("POST", `/api/marks?source=${source}`, { json: { note: this.note.value, severity: this.severity.value } });
      this.note.value = "";
      this.onMessage(`Mark ${m.id} at t ${m.t_s.toFixed(1)} s${m.snapshot ? " with the camera frame" : ` — ${m.without_camera}`}`);
      await this.refresh();
    } catch (err) {
      this.onError(`Mark refused: ${/** @type {Error} */ (err).message}`, err);
    }
  }

  async refresh() {
    /** @type {Mark[]} */
    let marks;
    try {
      marks = await this.api.get("/api/marks");
    } catch {
      return;
    }
    for (const u of this.urls) URL.revokeObjectURL(u);
    this.urls = [];
    this.list.replaceChildren(...marks.map((m) => this.item(m)));
    this.root.dataset.marks = String(marks.length);
  }

  /** @param {Mark} m */
  item(m) {
    const li = document.createElement("li");
    li.className = "mark";
    li.dataset.testid = "mark";
    li.dataset.mark = m.id;
    li.dataset.severity = m.severity;
    li.innerHTML = `<div class="mark-head"><b class="mono"></b> <span class="caption"></span>
      <button class="btn mark-jump" data-testid="mark-jump">Replay</button></div>
      <input class="mark-note-edit" data-testid="mark-note-edit" maxlength="2000" aria-label="Note">`;
    /** @type {HTMLElement} */ (li.querySelector("b")).textContent = `${m.id} · t ${m.t_s.toFixed(1)} s · ${m.severity}`;
    /** @type {HTMLElement} */ (li.querySelector(".caption")).textContent =
      `${(m.telemetry.depth_m * 100).toFixed(0)} cm · ${m.source}${m.snapshot ? "" : " · no frame"}`;
    const edit = /** @type {HTMLInputElement} */ (li.querySelector(".mark-note-edit"));
    edit.value = m.note;
    edit.onchange = async () => {
      try {
        await this.api.request("PATCH", `/api/marks/${encodeURIComponent(m.id)}`, { json: { note: edit.value } });
      } catch (err) {
        this.onError(`Note not saved: ${/** @type {Error} */ (err).message}`, err);
      }
    };
    /** @type {HTMLButtonElement} */ (li.querySelector(".mark-jump")).onclick = () => this.onJump(m);
    if (m.snapshot && m.run_id) {
      const img = document.createElement("img");
      img.className = "mark-snapshot";
      img.dataset.testid = "mark-snapshot";
      img.alt = `snapshot of ${m.id}`;
      li.append(img);
      fetch(`/api/runs/${encodeURIComponent(m.run_id)}/marks/${encodeURIComponent(m.id)}.jpg`, { headers: this.api.headers() })
        .then((r) => (r.ok ? r.blob() : null))
        .then((b) => {
          if (!b) return;
          const url = URL.createObjectURL(b);
          this.urls.push(url);
          img.src = url;
        })
        .catch(() => {});
    }
    return li;
  }
}
