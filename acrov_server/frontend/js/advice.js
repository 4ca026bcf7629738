// @ts-check
// Advice while flying (the server's advisor): each advice_<code> alert in the alerts panel gets its
// evidence plotted (a small line of its series), its action (Apply: the ordinary gain edit, undone
// by the Gains panel's Revert) and Dismiss. The details come from GET /api/advice, asked again
// whenever the set of advice alerts or their messages change.

/** @typedef {import('./api.js').Schemas['AdviceOut']} AdviceOut */

export const ADVICE_PREFIX = "advice_";

// The evidence's series worth plotting: [t, value] pairs (the server's choice: AdviceOut.plot).
/** @param {AdviceOut} advice @returns {number[][] | null} */
export function evidenceSeries(advice) {
  return advice.plot.length >= 2 ? advice.plot : null;
}

// A sparkline of [t, value] pairs as an SVG polyline, 160 x 32 px.
/** @param {number[][]} series */
export function sparkline(series) {
  const ns = "http://www.w3.org/2000/svg";
  const svg = document.createElementNS(ns, "svg");
  svg.setAttribute("viewBox", "0 0 160 32");
  svg.setAttribute("class", "advice-plot");
  const ts = series.map((p) => p[0]), vs = series.map((p) => p[1]);
  const t0 = Math.min(...ts), t1 = Math.max(...ts), v0 = Math.min(...vs), v1 = Math.max(...vs);
  const x = (t) => (t1 > t0 ? ((t - t0) / (t1 - t0)) * 158 + 1 : 80);
  const y = (v) => (v1 > v0 ? 31 - ((v - v0) / (v1 - v0)) * 30 : 16);
  const line = document.createElementNS(ns, "polyline");
  line.setAttribute("points", series.map((p) => `${x(p[0]).toFixed(1)},${y(p[1]).toFixed(1)}`).join(" "));
  svg.append(line);
  return svg;
}

export class AdviceBook {
  /**
   * @param {import('./api.js').Api} api
   * @param {{onChange: () => void, onMessage?: (t: string) => void, onError?: (t: string, err?: unknown) => void}} hooks
   */
  constructor(api, { onChange, onMessage, onError }) {
    this.api = api;
    this.onChange = onChange;
    this.onMessage = onMessage;
    this.onError = onError;
    /** @type {Map<string, AdviceOut>} code (advice_...) -> details */
    this.details = new Map();
    this.key = "";
  }

  // The frame's alerts: ask for the details when the advice among them changed.
  /** @param {{code: string, message: string}[]} alerts */
  update(alerts) {
    const key = alerts.filter((a) => a.code.startsWith(ADVICE_PREFIX)).map((a) => `${a.code}:${a.message}`).join("|");
    if (key === this.key) return;
    this.key = key;
    if (!key) {
      this.details.clear();
      this.onChange();
      return;
    }
    this.api.advice().then((list) => {
      this.details = new Map(list.map((a) => [ADVICE_PREFIX + a.code, a]));
      this.onChange();
    }).catch(() => {});
  }

  /** @param {string} alertCode */
  async apply(alertCode) {
    const a = this.details.get(alertCode);
    const changes = a?.action?.kind === "gains" ? /** @type {Record<string, unknown>} */ (a.action.changes) : null;
    if (!changes) return;
    try {
      await this.api.applyGains(changes);
      this.onMessage?.(`Applied the advised gains (${Object.entries(changes).map(([k, v]) => `${k} ${v}`).join(", ")}): Revert in the Gains panel undoes it`);
    } catch (err) {
      this.onError?.(`The advised gains were refused: ${err instanceof Error ? err.message : String(err)}`, err);
    }
  }

  /** @param {string} alertCode */
  async dismiss(alertCode) {
    try {
      await this.api.dismissAdvice(alertCode.slice(ADVICE_PREFIX.length));
    } catch (err) {
      this.onError?.(`Dismiss refused: ${err instanceof Error ? err.message : String(err)}`, err);
    }
  }

  // The advice's part of its alert line: the plot, Apply (a gain change) and Dismiss.
  /** @param {HTMLElement} li @param {string} alertCode @param {boolean} canWrite */
  decorate(li, alertCode, canWrite) {
    li.classList.add("advice");
    const a = this.details.get(alertCode);
    const series = a ? evidenceSeries(a) : null;
    if (series) li.append(sparkline(series));
    const bar = document.createElement("span");
    bar.className = "advice-actions";
    if (a?.action?.kind === "gains") {
      const apply = Object.assign(document.createElement("button"), { className: "btn small", textContent: String(a.action.label ?? "Apply") });
      apply.dataset.testid = `advice-apply-${a.code}`;
      apply.disabled = !canWrite;
      apply.onclick = () => this.apply(alertCode);
      bar.append(apply);
    }
    const dismiss = Object.assign(document.createElement("button"), { className: "btn small", textContent: "Dismiss" });
    dismiss.dataset.testid = `advice-dismiss-${alertCode.slice(ADVICE_PREFIX.length)}`;
    dismiss.disabled = !canWrite;
    dismiss.onclick = () => this.dismiss(alertCode);
    bar.append(dismiss);
    li.append(bar);
  }
}
