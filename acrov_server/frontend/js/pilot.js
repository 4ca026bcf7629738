// @ts-check
// Manual piloting by keyboard and gamepad, sent at 25 Hz to POST /api/manual.
// Deadman: releasing every key and centring the sticks is neutral, and so is losing focus;
// neutral is sent for half a second after the last input, then sending stops (the server
// also goes neutral on its own when input is older than 0.5 s).
// The server answers whether the input acted: not while the vehicle is disarmed or e-stopped,
// nor after an arm or a re-arm until the stick has been neutral once (`waiting_for_neutral`).
// The console reports each such reason once, when it starts, not at 25 Hz.

import { GamepadMap } from "./gamepad.js";
import { clamp } from "./units.js";

export const AXES = ["heave", "pitch", "surge", "sway", "yaw"];
const PERIOD_MS = 40; // 25 Hz
const NEUTRAL_TAIL_MS = 500;

// Physical keys (KeyboardEvent.code, layout independent) -> [axis, direction].
// Heave is positive down (NED), pitch positive nose-up, sway positive starboard, yaw positive right.
export const KEYMAP = {
  KeyW: ["surge", +1], KeyS: ["surge", -1],
  KeyA: ["sway", -1], KeyD: ["sway", +1],
  KeyQ: ["yaw", -1], KeyE: ["yaw", +1],
  KeyR: ["heave", -1], KeyF: ["heave", +1],
  KeyT: ["pitch", +1], KeyG: ["pitch", -1],
};

const neutral = () => Object.fromEntries(AXES.map((a) => [a, 0]));

function isTyping(target) {
  const tag = target?.tagName;
  return tag === "INPUT" || tag === "TEXTAREA" || tag === "SELECT" || target?.isContentEditable;
}

// The gamepad goes through its mapping (gamepad.js: assignable, kept in the browser). By default:
// left stick = yaw (x) and heave (y, up = ascend), right stick = sway (x) and surge (y, up =
// forward), triggers = pitch (right nose-up, left nose-down), Back / Select (button 8) = E-STOP.
export class Pilot {
  // onButton(action): a mapped gamepad button other than E-STOP was pressed (arm, a mode, a trim);
  // onPad(pad | null): the pad read this tick, for the live view.
  constructor(api, { onCommand, onRefused, onIgnored, onEstop, onButton, onPad, scaleInput }) {
    this.api = api;
    this.gamepadMap = new GamepadMap();
    this.onButton = onButton;
    this.onPad = onPad;
    this.lastSent = -Infinity; // when input last went out (the health strip's "sending")
    this.onCommand = onCommand;
    this.onRefused = onRefused;
    this.onIgnored = onIgnored; // (reason | null): why the input has no effect; null once it acts again
    this.ignored = null;
    this.onEstop = onEstop;
    this.scaleInput = scaleInput; // a range input: keyboard deflection 10-100 %
    this.keys = new Set();
    this.enabled = false;
    this.lastActive = -Infinity; // no input yet: the deadman has nothing to neutralise
    this.inFlight = false;
    this.gamepadName = null;
    this.command = neutral();
    this.refusedUntil = 0;
    addEventListener("keydown", (e) => this.keyDown(e));
    addEventListener("keyup", (e) => this.keyUp(e));
    addEventListener("blur", () => this.deadman("focus lost"));
    document.addEventListener("visibilitychange", () => document.hidden && this.deadman("page hidden"));
    addEventListener("gamepaddisconnected", () => this.deadman("gamepad disconnected"));
    this.timer = setInterval(() => this.tick(), PERIOD_MS);
  }

  setEnabled(on) {
    this.enabled = on;
    if (!on) this.deadman("disabled");
  }

  keyDown(e) {
    if (!(e.code in KEYMAP) || isTyping(e.target) || e.ctrlKey || e.metaKey || e.altKey) return;
    e.preventDefault();
    this.keys.add(e.code);
  }

  keyUp(e) {
    this.keys.delete(e.code);
  }

  deadman(reason) {
    this.keys.clear();
    this.command = neutral();
    this.reason = reason;
    this.onCommand?.(this.command, this.gamepadName);
    if (this.enabled && performance.now() - this.lastActive < 5000) this.send(this.command, true);
  }

  keyboardAxes() {
    const out = neutral();
    const scale = this.scaleInput ? Number(this.scaleInput.value) / 100 : 1;
    for (const code of this.keys) {
      const [axis, dir] = KEYMAP[code];
      out[axis] += dir * scale;
    }
    return out;
  }

  readGamepad() {
    const pads = navigator.getGamepads ? /** @type {Gamepad[]} */ ([...navigator.getGamepads()].filter(Boolean)) : [];
    const pad = pads.find((p) => p.connected && p.mapping === "standard") ?? pads.find((p) => p.connected);
    this.gamepadName = pad ? pad.id : null;
    this.onPad?.(pad ?? null);
    // Actions on the press, not while held: a held E-STOP must not fight the re-arm. E-STOP
    // works even with piloting unticked; the other buttons only when it is ticked.
    for (const action of this.gamepadMap.pressed(pad)) {
      if (action === "estop") this.onEstop?.();
      else if (this.enabled) this.onButton?.(action);
    }
    return pad ? this.gamepadMap.axes(pad) : neutral();
  }

  tick() {
    const kb = this.keyboardAxes();
    const pad = document.hasFocus() ? this.readGamepad() : neutral();
    const cmd = Object.fromEntries(AXES.map((a) => [a, clamp(kb[a] + pad[a], -1, 1)]));
    this.command = cmd;
    this.onCommand?.(cmd, this.gamepadName);
    if (!this.enabled) return;
    const active = AXES.some((a) => cmd[a] !== 0);
    const now = performance.now();
    if (active) this.lastActive = now;
    if (active || now - this.lastActive < NEUTRAL_TAIL_MS) this.send(cmd, false);
  }

  // Input went out within the last second (the health strip rates the server's reception then).
  get sending() {
    return performance.now() - this.lastSent < 1000;
  }

  get neutral() {
    return AXES.every((a) => this.command[a] === 0);
  }

  // Just armed or re-armed: the server waits for a neutral stick before the stick acts. If the
  // controls are centred right now, say so at once, so that the first deflection flies.
  armed() {
    if (this.enabled && this.neutral) this.send(neutral(), true);
  }

  noteAnswer(res) {
    const reason = res && res.applied === false ? String(res.ignored_because ?? "ignored") : null;
    if (reason === this.ignored) return;
    this.ignored = reason;
    this.onIgnored?.(reason);
  }

  async send(cmd, force) {
    if (this.inFlight && !force) return; // never queue up: the next tick carries the newest input
    if (!force && performance.now() < this.refusedUntil) return;
    this.inFlight = true;
    this.lastSent = performance.now();
    try {
      this.noteAnswer(await this.api.manual(cmd));
    } catch (err) {
      if (err.status === 401 || err.status === 409) {
        this.onRefused?.(err);
        this.refusedUntil = performance.now() + 2000; // refused: do not hammer the server at 25 Hz
      }
    } finally {
      this.inFlight = false;
    }
  }
}
