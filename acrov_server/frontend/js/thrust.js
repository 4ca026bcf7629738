// @ts-check
// Six thrust bars centred on zero with the limit marked on both sides; red at saturation.

const NAMES = ["T1 fwd-port", "T2 aft-port", "T3 fwd-stbd", "T4 aft-stbd", "T5 front vert", "T6 rear vert"];
const SPAN = 1.25; // the track shows 125 % of the limit, so a bar at the limit stops short of the end

export class ThrustBars {
  constructor(el, { limitN = 1.1 } = {}) {
    this.el = el;
    this.rows = [];
    this.setLimit(limitN);
  }

  setLimit(limitN) {
    this.limitN = limitN;
    this.build();
  }

  build() {
    this.el.replaceChildren();
    this.rows = NAMES.map((name, i) => {
      const row = document.createElement("div");
      row.className = "thrust-row";
      row.dataset.testid = `thrust-${i + 1}`;
      const limitPct = 50 / SPAN;
      row.innerHTML = `
        <span class="thrust-name">${name}</span>
        <span class="thrust-track">
          <span class="thrust-limit" style="left:${50 - limitPct}%"></span>
          <span class="thrust-limit" style="left:${50 + limitPct}%"></span>
          <span class="thrust-zero"></span>
          <span class="thrust-fill"></span>
        </span>
        <span class="thrust-value">–</span>`;
      this.el.append(row);
      return { row, fill: row.querySelector(".thrust-fill"), value: row.querySelector(".thrust-value") };
    });
    const caption = document.createElement("div");
    caption.className = "caption";
    caption.textContent = `N, positive: vertical pushes down. Marks: limit ±${this.limitN.toFixed(2)} N`;
    this.el.append(caption);
  }

  /** @param {number[]} [thrust] the frame's thrust_n [N] @param {boolean[]} [saturated] */
  update(thrust = [], saturated = []) {
    this.rows.forEach((r, i) => {
      const f = Number(thrust[i]);
      const ok = Number.isFinite(f);
      const frac = ok ? Math.max(-1, Math.min(1, f / (this.limitN * SPAN))) : 0;
      const width = Math.abs(frac) * 50;
      r.fill.style.width = `${width}%`;
      r.fill.style.left = frac >= 0 ? "50%" : `${50 - width}%`;
      const sat = Boolean(saturated[i]);
      r.row.classList.toggle("saturated", sat);
      r.value.textContent = ok ? `${f >= 0 ? "+" : ""}${f.toFixed(2)}` : "–";
    });
  }
}
