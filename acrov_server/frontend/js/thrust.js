// @ts-check
// One thrust bar per thruster (named by the plant file), centred on zero, each with its own forward and reverse
// limits marked; red at saturation. One scale for all bars (the largest limit), so that the bars compare.

/** @typedef {import("../types/api").components["schemas"]["ThrusterOut"]} ThrusterOut */

const SPAN = 1.25; // the track shows 125 % of the largest limit, so a bar at the limit stops short of the end

/** The AC-ROV's six until the server's config names the vehicle's thrusters. @param {number} limitN */
function acrovThrusters(limitN) {
  const names = ["1 front-port", "2 rear-port", "3 front-starboard", "4 rear-starboard", "5 front vertical",
                 "6 rear vertical"];
  return names.map((name, i) => /** @type {ThrusterOut} */ ({
    name, limit_forward_n: limitN, limit_reverse_n: -limitN, group: i === 4 ? "front" : i === 5 ? "rear" : null,
  }));
}

export class ThrustBars {
  constructor(el, { limitN = 1.1 } = {}) {
    this.el = el;
    this.rows = [];
    /** @type {ThrusterOut[]} */
    this.thrusters = acrovThrusters(limitN);
    this.scaleN = limitN * SPAN;
    this.build();
  }

  /** The vehicle's thrusters (GET /api/config's `thrusters`); rebuilds the bars. @param {ThrusterOut[]} thrusters */
  setThrusters(thrusters) {
    this.thrusters = thrusters.length ? thrusters : acrovThrusters(1.1);
    this.build();
  }

  build() {
    this.el.replaceChildren();
    const largest = Math.max(...this.thrusters.map((t) => Math.max(t.limit_forward_n, -t.limit_reverse_n)));
    this.scaleN = largest * SPAN;
    this.rows = this.thrusters.map((t, i) => {
      const row = document.createElement("div");
      row.className = "thrust-row";
      row.dataset.testid = `thrust-${i + 1}`;
      const fwd = 50 + 50 * (t.limit_forward_n / this.scaleN);
      const rev = 50 + 50 * (t.limit_reverse_n / this.scaleN);
      row.innerHTML = `
        <span class="thrust-name"></span>
        <span class="thrust-track">
          <span class="thrust-limit" style="left:${rev}%"></span>
          <span class="thrust-limit" style="left:${fwd}%"></span>
          <span class="thrust-zero"></span>
          <span class="thrust-fill"></span>
        </span>
        <span class="thrust-value">–</span>`;
      const name = /** @type {HTMLElement} */ (row.querySelector(".thrust-name"));
      name.textContent = t.name; // the plant file's text: never parsed as markup
      name.title = `${t.name}: limits +${t.limit_forward_n.toFixed(2)} / ${t.limit_reverse_n.toFixed(2)} N`;
      this.el.append(row);
      return { row, fill: row.querySelector(".thrust-fill"), value: row.querySelector(".thrust-value") };
    });
    const caption = document.createElement("div");
    caption.className = "caption";
    const fwd = Math.max(...this.thrusters.map((t) => t.limit_forward_n));
    const rev = Math.min(...this.thrusters.map((t) => t.limit_reverse_n));
    const marks = fwd === -rev ? `limit ±${fwd.toFixed(2)} N` : `limits +${fwd.toFixed(2)} / ${rev.toFixed(2)} N`;
    caption.textContent = `N, positive: vertical pushes down. Marks: ${marks}`;
    this.el.append(caption);
  }

  /** @param {number[]} [thrust] the frame's thrust_n [N] @param {boolean[]} [saturated] */
  update(thrust = [], saturated = []) {
    this.rows.forEach((r, i) => {
      const f = Number(thrust[i]);
      const ok = Number.isFinite(f);
      const frac = ok ? Math.max(-1, Math.min(1, f / this.scaleN)) : 0;
      const width = Math.abs(frac) * 50;
      r.fill.style.width = `${width}%`;
      r.fill.style.left = frac >= 0 ? "50%" : `${50 - width}%`;
      const sat = Boolean(saturated[i]);
      r.row.classList.toggle("saturated", sat);
      const shown = ok ? f.toFixed(2) : "";
      // A round-off below a hundredth of a newton (the pseudo-inverse's 1e-17) is no "-0.00".
      r.value.textContent = !ok ? "–" : shown === "-0.00" ? "+0.00" : `${f >= 0 ? "+" : ""}${shown}`;
    });
  }
}

/** The vertical chart's limit lines [N]: the front and rear groups' summed limits (±1.1 N on the AC-ROV).
 * @param {ThrusterOut[]} thrusters @returns {[number, number]} */
export function groupLimits(thrusters) {
  const sum = (/** @type {string} */ g, /** @type {(t: ThrusterOut) => number} */ f) =>
    thrusters.filter((t) => t.group === g).reduce((a, t) => a + f(t), 0);
  const high = Math.max(sum("front", (t) => t.limit_forward_n), sum("rear", (t) => t.limit_forward_n));
  const low = Math.min(sum("front", (t) => t.limit_reverse_n), sum("rear", (t) => t.limit_reverse_n));
  return [high, low];
}
