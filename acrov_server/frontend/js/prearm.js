// @ts-check
// The pre-dive checklist before Arm: each check green (pass), amber (warn: shown, the arm goes on),
// red (fail: the arm is refused) or grey (off), with its reason; polled from GET /api/prearm while
// the vehicle is disarmed (docs/pilot-guide.md, "Before the dive"). Zero depth at the surface. On
// the simulator, a forced arm past the failed checks, after the pilot confirms it (recorded as forced).

export const PREARM_POLL_MS = 1000;

/** @typedef {import('./api.js').Schemas['PrearmOut']} PrearmOut */
/** @typedef {import('./api.js').Schemas['PrearmCheckOut']} PrearmCheckOut */

// The checks' names as the pilot reads them.
const LABELS = /** @type {Record<string, string>} */ ({
  sensor_link: "Sensor link", depth_zero: "Depth zero", attitude: "Level and still", thrusters: "Thrusters",
  leak: "Leak", gains: "Gains", plan: "Plan", disk: "Recording space", clock: "Clock",
});

export class PrearmChecklist {
  /**
   * @param {HTMLElement} root the checklist's box
   * @param {import('./api.js').Api} api
   * @param {{onMessage?: (text: string) => void, onError?: (text: string, err?: unknown) => void,
   *          onArmed?: () => void, confirm?: (text: string) => boolean}} hooks
   */
  constructor(root, api, { onMessage, onError, onArmed, confirm }) {
    this.root = root;
    this.api = api;
    this.onMessage = onMessage;
    this.onError = onError;
    this.onArmed = onArmed;
    this.confirm = confirm ?? ((text) => window.confirm(text));
    this.forceButton = /** @type {HTMLButtonElement} */ (root.querySelector("#force-arm"));
    this.forceButton.onclick = () => this.forceArm();
    this.list = /** @type {HTMLElement} */ (root.querySelector("#prearm-list"));
    this.zeroButton = /** @type {HTMLButtonElement} */ (root.querySelector("#zero-depth"));
    this.zeroButton.disabled = !api.canWrite;
    this.zeroButton.onclick = () => this.zero();
    /** @type {ReturnType<typeof setInterval> | null} */ this.timer = null;
    /** @type {PrearmOut | null} */ this.last = null;
  }

  // Each frame's armed state: poll while disarmed, hide the list while armed.
  /** @param {boolean | null} armed */
  update(armed) {
    const show = armed === false;
    this.root.hidden = !show;
    if (show && this.timer === null) {
      this.poll();
      this.timer = setInterval(() => this.poll(), PREARM_POLL_MS);
    } else if (!show && this.timer !== null) {
      clearInterval(this.timer);
      this.timer = null;
    }
  }

  async poll() {
    try {
      this.show(await this.api.prearm());
    } catch {
      // A read that fails leaves the last list: the connection's own status says why.
    }
  }

  /** @param {PrearmOut} out */
  show(out) {
    this.last = out;
    this.root.dataset.ok = String(out.ok);
    this.list.replaceChildren(...out.checks.map((c) => this.item(c)));
    // Only where a forced arm exists (the simulator), only while a check refuses, only with the token.
    this.forceButton.hidden = !(out.force_allowed && !out.ok && this.api.canWrite);
  }

  // The simulator's forced arm: the pilot confirms, naming what is overridden; the server records it.
  async forceArm() {
    const failed = (this.last?.checks ?? []).filter((c) => c.state === "fail");
    const names = failed.map((c) => `${LABELS[c.name] ?? c.name}: ${c.reason}`).join("\n");
    if (!this.confirm(`Arm the SIMULATED vehicle past these failed pre-dive checks?\n\n${names}\n\n` +
                      "The run records it as a forced arm.")) return;
    try {
      await this.api.arm(true);
      this.onMessage?.(`Forced arm (simulator): ${failed.map((c) => LABELS[c.name] ?? c.name).join(", ")} overridden, recorded`);
      this.onArmed?.();
    } catch (err) {
      this.onError?.(`Forced arm refused: ${err instanceof Error ? err.message : String(err)}`, err);
    }
  }

  /** @param {PrearmCheckOut} c */
  item(c) {
    const li = document.createElement("li");
    li.className = `prearm-item ${c.state}`;
    li.dataset.testid = `prearm-${c.name}`;
    li.dataset.state = c.state;
    const name = document.createElement("b");
    name.textContent = LABELS[c.name] ?? c.name;
    li.append(name, ` ${c.reason}`);
    li.title = c.state === "fail" ? "Refuses the arm" : c.state === "warn" ? "Shown: the arm goes on" : "";
    return li;
  }

  async zero() {
    try {
      const out = await this.api.zeroDepth();
      this.onMessage?.(`Depth zeroed: ${(out.depth_offset_m * 100).toFixed(1)} cm taken as the surface`);
      this.poll();
    } catch (err) {
      this.onError?.(`Zero depth refused: ${err instanceof Error ? err.message : String(err)}`, err);
    }
  }
}
