// @ts-check
// Alerts: the server's active alerts (in every frame) and the console's own (connection, lease),
// with a history of when each was raised and cleared.

const HISTORY_MAX = 300;
const FOLD_MS = 60_000;

function clock(date = new Date()) {
  return date.toLocaleTimeString([], { hour12: false });
}

function severityClass(severity) {
  const s = String(severity ?? "warning").toLowerCase();
  if (s.startsWith("crit") || s === "error" || s === "alarm") return "critical";
  if (s.startsWith("info")) return "info";
  return "warning";
}

export class AlertCenter {
  // onRaised(alert, severity): a server or console alert has just been raised (the voice says it).
  /**
   * @param {{activeEl: HTMLElement, historyEl: HTMLElement, countEl: HTMLElement, indicatorEl: HTMLElement,
   *          onChange?: () => void, onRaised?: (alert: {code: string, message: string}, severity: string) => void}} elements
   */
  constructor({ activeEl, historyEl, countEl, indicatorEl, onChange, onRaised }) {
    /** @type {{decorate: (li: HTMLElement, code: string, canWrite: boolean) => void} | null} */
    this.advice = null; // the advisor's alerts (advice_*): their plot and actions (advice.js)
    this.canWrite = false;
    this.onRaised = onRaised;
    this.activeEl = activeEl;
    this.indicatorEl = indicatorEl; // the top bar's count: the alerts are seen without scrolling
    this.historyEl = historyEl;
    this.countEl = countEl;
    this.onChange = onChange;
    this.server = new Map(); // code -> alert, as in the latest frame
    this.local = new Map(); // code -> alert raised by the console itself
    this.history = [];
    this.seededActive = new Set(); // codes the server's history left raised, not yet seen in a frame
    this.seeds = 0; // how many times the server's history was read (tests wait for a reconnection's)
    this.stale = false; // no telemetry: the server's alerts shown are the last known ones
    this.render();
  }

  // The frame's list is the whole truth about server alerts now (a dropped frame loses none).
  /** @param {import('./api.js').AlertOut[]} alerts */
  updateServer(alerts) {
    const seen = new Map();
    for (const a of alerts) seen.set(a.code, a);
    let changed = false;
    for (const [code, a] of seen) {
      if (!this.server.has(code)) {
        // Active when the server's history was read: that history has its raised line already.
        if (!this.seededActive.delete(code)) this.log("raised", code, a.message, a.severity);
        this.onRaised?.(a, severityClass(a.severity));
        changed = true;
      } else if (this.server.get(code)?.message !== a.message) {
        this.updateMessage(code, a.message, a.severity); // one line per raise, with its latest message
        changed = true;
      }
    }
    for (const [code, a] of this.server) {
      if (!seen.has(code)) {
        this.log("cleared", code, a.message, a.severity);
        changed = true;
      }
    }
    this.server = seen;
    if (changed) this.render();
  }

  raise(code, message, severity = "critical") {
    const prev = this.local.get(code);
    if (prev && prev.message === message) return;
    this.local.set(code, { code, message, severity, since: Date.now() / 1000 });
    this.log("raised", code, message, severity, Date.now(), "console");
    if (!prev) this.onRaised?.(this.local.get(code), severityClass(severity));
    this.render();
  }

  clear(code) {
    const a = this.local.get(code);
    if (!a) return;
    this.local.delete(code);
    this.log("cleared", code, a.message, a.severity, Date.now(), "console");
    this.render();
  }

  // The history of the server's alerts is the server's own (GET /api/alerts, oldest first), read at
  // every (re)connection: it replaces what this console logged of them, so that a reconnection or a
  // reload repeats no line. An "updated" record (the same alert with a new message: a failsafe's
  // outcome, an overrun's count) is the raised line's latest message, not a line of its own. The
  // console's own alerts (connection, lease) are kept and merged by time.
  /** @param {import('./api.js').AlertRecord[]} list GET /api/alerts */
  seedHistory(list) {
    const own = this.history.filter((h) => h.origin === "console");
    this.history = [];
    this.seededActive.clear();
    for (const a of list.slice(-100)) {
      if (a.event === "cleared") this.seededActive.delete(a.code);
      else this.seededActive.add(a.code);
      if (a.event === "updated" && this.updateMessage(a.code, a.message, a.severity)) continue;
      this.log(a.event === "cleared" ? "cleared" : "raised", a.code, a.message, a.severity, a.wall * 1000, "server");
    }
    this.history.push(...own);
    this.history.sort((x, y) => x.at - y.at);
    for (const [code, a] of this.server) { // raised since the server answered: not in its list yet
      if (!this.seededActive.has(code)) this.log("raised", code, a.message, a.severity, Date.now(), "server");
    }
    this.seededActive = new Set([...this.seededActive].filter((code) => !this.server.has(code)));
    this.seeds += 1;
    this.render();
  }

  // The newest line of ``code`` still raised takes the new message; false if there is none to take it.
  updateMessage(code, message, severity) {
    const last = this.history.findLast((h) => h.code === code);
    if (!last || last.kind !== "raised") return false;
    last.message = message;
    last.severity = severityClass(severity);
    return true;
  }

  log(kind, code, message, severity, atMs = Date.now(), origin = "server") {
    if (this.foldFlapping(kind, code, atMs, message, severity)) return;
    this.history.push({ when: clock(new Date(atMs)), at: atMs, kind, code, message, origin,
                        severity: severityClass(severity), count: 1 });
    if (this.history.length > HISTORY_MAX) this.history.splice(0, this.history.length - HISTORY_MAX);
    this.onChange?.();
  }

  // An alert that clears and comes back within a minute is one line with a count, so that a
  // flapping alert (e.g. loop overruns under load) does not push the others out of sight.
  // A folded raise is the line's latest message too (its first frame may carry the outcome already).
  foldFlapping(kind, code, now, message, severity) {
    const i = this.history.findLastIndex((h) => h.code === code);
    const last = this.history[i];
    if (!last || now - last.at > FOLD_MS) return false;
    const bump = (entry) => {
      entry.count += 1;
      entry.at = now;
      entry.when = clock(new Date(now));
      entry.message = message;
      entry.severity = severityClass(severity);
      return true;
    };
    if (kind === "cleared") return last.kind === "raised" && last.count > 1; // a folded line logs no clears
    if (kind !== "raised") return false;
    if (last.kind === "raised" && last.count > 1) return bump(last);
    if (last.kind !== "cleared") return false;
    const j = this.history.findLastIndex((h, k) => k < i && h.code === code && h.kind === "raised");
    if (j < 0 || now - this.history[j].at > FOLD_MS) return false;
    this.history.splice(i, 1);
    return bump(this.history[j]);
  }

  setStale(stale) {
    if (stale === this.stale) return;
    this.stale = stale;
    this.render();
  }

  active() {
    return [...this.local.values(), ...this.server.values()];
  }

  render() {
    const active = this.active();
    this.countEl.textContent = active.length ? String(active.length) : "";
    this.countEl.classList.toggle("hidden", !active.length);
    if (this.indicatorEl) {
      const worst = active.some((a) => severityClass(a.severity) === "critical") ? "critical"
        : active.some((a) => severityClass(a.severity) === "warning") ? "warning" : active.length ? "info" : "none";
      this.indicatorEl.dataset.severity = worst;
      this.indicatorEl.dataset.count = String(active.length);
      this.indicatorEl.textContent = active.length ? `▲ ${active.length} ALERT${active.length > 1 ? "S" : ""}` : "no alerts";
      this.indicatorEl.title = active.length ? active.map((a) => `${a.code}: ${a.message}`).join("\n") : "No active alerts";
    }
    this.activeEl.replaceChildren(
      ...(active.length
        ? active.map((a) => {
            const li = document.createElement("li");
            const stale = this.stale && !this.local.has(a.code);
            li.className = `alert ${severityClass(a.severity)}${stale ? " stale" : ""}`;
            li.dataset.code = a.code;
            li.innerHTML = `<b></b><span></span>`;
            li.querySelector("b").textContent = a.code;
            li.querySelector("span").textContent = (stale ? "(last known) " : "") + (a.message ?? "");
            if (this.advice && a.code.startsWith("advice_")) this.advice.decorate(li, a.code, this.canWrite);
            return li;
          })
        : [Object.assign(document.createElement("li"), { className: "alert none", textContent: "No active alerts" })]),
    );
    this.historyEl.replaceChildren(
      ...this.history
        .slice()
        .reverse()
        .map((h) => {
          const li = document.createElement("li");
          li.className = `history ${h.severity} ${h.kind}`;
          const times = h.count > 1 ? ` (×${h.count} in the last minute)` : "";
          li.textContent = `${h.when}  ${h.kind === "cleared" ? "✓" : "▲"} ${h.code}${times}: ${h.message}`;
          return li;
        }),
    );
  }
}
