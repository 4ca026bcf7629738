// @ts-check
// Gamepad mapping: which axis flies which pilot axis, and which button does what (E-STOP, arm,
// the modes, the depth and pitch trims); kept in this browser (localStorage), with a live view of
// the pad's axes and buttons. pilot.js reads the pad through it at 25 Hz.

const STORE_KEY = "acrov-gamepad-map";
const STICK_DEADZONE = 0.12;
export const PAD_AXES = 4;
export const PAD_BUTTONS = 17;
// Standard mapping's names, for the live view and the selects.
const BUTTON_NAMES = ["A", "B", "X", "Y", "LB", "RB", "LT", "RT", "Back", "Start", "L3", "R3",
                      "D-pad up", "D-pad down", "D-pad left", "D-pad right", "Home"];
const AXIS_NAMES = ["left X", "left Y", "right X", "right Y"];

// Pilot axes: a stick axis (index, inverted or not) or a pair of buttons/triggers (plus - minus).
// Heave is positive down, pitch positive nose-up, surge forward, sway starboard, yaw right.
export const PILOT_AXES = {
  heave: "Heave (down +)", pitch: "Pitch (nose up +)", surge: "Surge (forward +)", sway: "Sway (starboard +)",
  yaw: "Yaw (right +)",
};
// Button functions, in the order the mapping panel lists them.
export const ACTIONS = {
  estop: "E-STOP", arm: "Arm", disarm: "Disarm", manual: "Manual (also the re-arm)", auto_depth: "Auto depth",
  auto_pitch: "Auto pitch", hold: "Hold", surface: "Surface", depth_trim_up: "Depth trim: shallower 1 cm",
  depth_trim_down: "Depth trim: deeper 1 cm", pitch_trim_up: "Pitch trim: nose up 0.5°",
  pitch_trim_down: "Pitch trim: nose down 0.5°", mark: "Mark a finding (camera frame, telemetry)",
};

// The standard mapping as the console always had it, plus ArduSub-like buttons. Manual is not
// assigned: it also re-arms after an E-STOP, so it is for the pilot to assign knowingly.
export const DEFAULT_MAP = {
  axes: {
    yaw: { axis: 0, invert: false },
    heave: { axis: 1, invert: false },
    sway: { axis: 2, invert: false },
    surge: { axis: 3, invert: true },
    pitch: { plus: 7, minus: 6 },
  },
  buttons: {
    estop: 8, arm: 9, disarm: 4, manual: null, auto_depth: 2, auto_pitch: 3, hold: 1, surface: null,
    depth_trim_up: 12, depth_trim_down: 13, pitch_trim_up: 15, pitch_trim_down: 14, mark: null,
  },
};

function deadzone(v) {
  if (!Number.isFinite(v) || Math.abs(v) < STICK_DEADZONE) return 0;
  return Math.sign(v) * (Math.abs(v) - STICK_DEADZONE) / (1 - STICK_DEADZONE);
}

function buttonValue(b) {
  return b ? b.value ?? (b.pressed ? 1 : 0) : 0;
}

const isIndex = (v, n) => Number.isInteger(v) && v >= 0 && v < n;

// A stored mapping, checked field by field (a broken or old one falls back to the defaults there).
function sanitize(raw) {
  const out = structuredClone(DEFAULT_MAP);
  if (!raw || typeof raw !== "object") return out;
  for (const a of Object.keys(PILOT_AXES)) {
    const m = raw.axes?.[a];
    if (m && isIndex(m.axis, PAD_AXES)) out.axes[a] = { axis: m.axis, invert: Boolean(m.invert) };
    else if (m && isIndex(m.plus, PAD_BUTTONS) && isIndex(m.minus, PAD_BUTTONS)) out.axes[a] = { plus: m.plus, minus: m.minus };
    else if (m === null) out.axes[a] = null;
  }
  for (const k of Object.keys(ACTIONS)) {
    const v = raw.buttons?.[k];
    if (v === null || isIndex(v, PAD_BUTTONS)) out.buttons[k] = v;
  }
  return out;
}

export class GamepadMap {
  constructor() {
    let raw = null;
    try {
      raw = JSON.parse(localStorage.getItem(STORE_KEY) ?? "null");
    } catch {
      raw = null;
    }
    this.map = sanitize(raw);
    this.held = new Set(); // buttons down at the last read: an action fires on the press only
  }

  save() {
    localStorage.setItem(STORE_KEY, JSON.stringify(this.map));
  }

  reset() {
    this.map = structuredClone(DEFAULT_MAP);
    this.save();
  }

  setAxis(axis, source) {
    this.map.axes[axis] = source;
    this.save();
  }

  setButton(action, index) {
    // One button, one function: taking a button frees it elsewhere.
    for (const k of Object.keys(this.map.buttons)) if (this.map.buttons[k] === index && index !== null) this.map.buttons[k] = null;
    this.map.buttons[action] = index;
    this.save();
  }

  // The pilot axes from a pad, in [-1, 1] (dead zone applied).
  axes(pad) {
    const a = pad.axes ?? [];
    const b = pad.buttons ?? [];
    const out = {};
    for (const name of Object.keys(PILOT_AXES)) {
      const m = this.map.axes[name];
      if (!m) out[name] = 0;
      else if ("axis" in m) out[name] = (m.invert ? -1 : 1) * deadzone(a[m.axis]);
      else out[name] = deadzone(buttonValue(b[m.plus]) - buttonValue(b[m.minus]));
    }
    return out;
  }

  // The actions whose button went down since the last read (E-STOP first).
  pressed(pad) {
    const down = new Set();
    (pad?.buttons ?? []).forEach((b, i) => b?.pressed && down.add(i));
    const fresh = [...down].filter((i) => !this.held.has(i));
    this.held = down;
    return Object.keys(ACTIONS).filter((k) => this.map.buttons[k] !== null && fresh.includes(this.map.buttons[k]));
  }
}

// The mapping panel: selects for every axis and function, and the live view of the pad.
export class GamepadPanel {
  constructor(root, map) {
    this.root = root;
    this.map = map;
    this.live = root.querySelector("#gamepad-live");
    this.table = root.querySelector("#gamepad-map");
    root.querySelector("#gamepad-reset").onclick = () => {
      map.reset();
      this.build();
    };
    this.build();
  }

  build() {
    const rows = [];
    const axisOptions = [["none", "none"], ...AXIS_NAMES.flatMap((n, i) => [[`a${i}`, `axis ${i} (${n})`], [`a${i}-`, `axis ${i} (${n}) inverted`]]),
                         ["b7-6", "RT − LT (triggers)"], ["b6-7", "LT − RT (triggers)"], ["b5-4", "RB − LB"], ["b12-13", "D-pad up − down"]];
    for (const [axis, label] of Object.entries(PILOT_AXES)) {
      rows.push(this.row(label, `gamepad-axis-map-${axis}`, axisOptions, this.axisValue(axis), (v) => this.map.setAxis(axis, this.axisSource(v))));
    }
    const buttonOptions = [["none", "none"], ...BUTTON_NAMES.map((n, i) => [String(i), `button ${i} (${n})`])];
    for (const [action, label] of Object.entries(ACTIONS)) {
      const v = this.map.map.buttons[action];
      rows.push(this.row(label, `gamepad-button-map-${action}`, buttonOptions, v === null ? "none" : String(v), (x) => {
        this.map.setButton(action, x === "none" ? null : Number(x));
        this.build(); // a button taken from another function shows there as none
      }));
    }
    this.table.replaceChildren(...rows);
  }

  axisValue(axis) {
    const m = this.map.map.axes[axis];
    if (!m) return "none";
    return "axis" in m ? `a${m.axis}${m.invert ? "-" : ""}` : `b${m.plus}-${m.minus}`;
  }

  axisSource(v) {
    if (v === "none") return null;
    const stick = /^a(\d)(-?)$/.exec(v);
    if (stick) return { axis: Number(stick[1]), invert: stick[2] === "-" };
    const [plus, minus] = v.slice(1).split("-").map(Number);
    return { plus, minus };
  }

  row(label, testid, options, value, onChange) {
    const tr = document.createElement("label");
    tr.className = "gamepad-row";
    tr.append(Object.assign(document.createElement("span"), { textContent: label }));
    const sel = document.createElement("select");
    sel.dataset.testid = testid;
    for (const [v, text] of options) sel.append(Object.assign(document.createElement("option"), { value: v, textContent: text }));
    sel.value = value;
    sel.onchange = () => onChange(sel.value);
    tr.append(sel);
    return tr;
  }

  // The pad's raw inputs now (or none), and which function each button has.
  show(pad) {
    if (!pad) {
      if (this.live.dataset.connected !== "false") {
        this.live.dataset.connected = "false";
        this.live.replaceChildren(Object.assign(document.createElement("div"), { className: "caption", textContent: "No gamepad: press a button on it to connect." }));
      }
      return;
    }
    if (this.live.dataset.connected !== "true" || this.live.dataset.pad !== pad.id) {
      this.live.dataset.connected = "true";
      this.live.dataset.pad = pad.id;
      this.live.replaceChildren();
      this.axisEls = [...Array(PAD_AXES).keys()].map((i) => {
        const d = document.createElement("div");
        d.className = "pad-axis";
        d.dataset.testid = `pad-axis-${i}`;
        d.innerHTML = `<span>${AXIS_NAMES[i]}</span><div class="axis-track"><div class="axis-fill"></div></div><b class="mono"></b>`;
        this.live.append(d);
        return d;
      });
      const buttons = document.createElement("div");
      buttons.className = "pad-buttons";
      this.buttonEls = [...Array(PAD_BUTTONS).keys()].map((i) => {
        const b = document.createElement("span");
        b.className = "pad-button";
        b.dataset.testid = `pad-button-${i}`;
        buttons.append(b);
        return b;
      });
      this.live.append(buttons);
    }
    const actionOf = Object.fromEntries(Object.entries(this.map.map.buttons).filter(([, v]) => v !== null).map(([k, v]) => [v, k]));
    (pad.axes ?? []).slice(0, PAD_AXES).forEach((v, i) => {
      const el = /** @type {HTMLElement[]} */ (this.axisEls)[i];
      const x = Number.isFinite(v) ? v : 0;
      const w = Math.abs(x) * 50;
      const fill = el.querySelector(".axis-fill");
      fill.style.width = `${w}%`;
      fill.style.left = x >= 0 ? "50%" : `${50 - w}%`;
      el.dataset.value = x.toFixed(2);
      el.querySelector("b").textContent = x.toFixed(2);
    });
    /** @type {HTMLElement[]} */ (this.buttonEls).forEach((el, i) => {
      const b = pad.buttons?.[i];
      const pressed = Boolean(b?.pressed);
      el.dataset.pressed = String(pressed);
      const label = `${BUTTON_NAMES[i]}${actionOf[i] ? `: ${ACTIONS[actionOf[i]]}` : ""}`;
      if (el.textContent !== label) el.textContent = label;
    });
  }
}
