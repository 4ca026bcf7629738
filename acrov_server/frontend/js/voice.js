// @ts-check
// Audible alerts: a critical or warning alert is spoken when it is raised (the browser's speech
// synthesis), or toned where there is none (three beeps critical, one warning). Mutable; the choice
// is kept in this browser. A browser speaks only once the page has had a click or a key press.

const STORE_KEY = "acrov-audio-muted";
const REPEAT_AFTER_MS = 20_000; // an alert that flaps is said again at most this often

// What the pilot hears for an alert code (the alert's own message is for reading).
export const SPOKEN = {
  estop: "E-STOP latched",
  saturation: "Thruster saturation",
  saturation_sustained: "Thrusters saturated for five seconds",
  connection_lost: "Connection lost",
  lease_lost: "Pilot lease lost",
  heartbeat_lost: "Heartbeat lost",
  lease_expired: "Pilot lease expired",
  input_stale: "Pilot input stale",
  fs_pilot_input: "Pilot input failsafe",
  sensor_link_lost: "Sensor link lost",
  depth_sensor: "Depth sensor failed",
  leak: "Leak detected",
  loop_lockup: "Control loop stalled",
  power_stage: "Power stage not answering",
  oscillation: "Oscillation",
  overrun: "Control loop overrun",
};

export function spokenText(alert, severity) {
  const what = SPOKEN[alert.code] ?? String(alert.code).replaceAll("_", " ");
  return `${severity === "critical" ? "Critical" : "Warning"}. ${what}.`;
}

export class AlertVoice {
  constructor(button) {
    this.button = button;
    this.muted = localStorage.getItem(STORE_KEY) === "1";
    this.lastSaid = new Map(); // code -> performance.now()
    this.audio = null;
    button.onclick = () => this.setMuted(!this.muted);
    this.show();
  }

  setMuted(muted) {
    this.muted = muted;
    localStorage.setItem(STORE_KEY, muted ? "1" : "0");
    if (muted) globalThis.speechSynthesis?.cancel();
    this.show();
  }

  show() {
    this.button.dataset.muted = String(this.muted);
    this.button.setAttribute("aria-pressed", String(this.muted));
    this.button.textContent = this.muted ? "sound muted" : "sound on";
    this.button.title = this.muted ? "Alerts are silent: click to hear them" : "Critical and warning alerts are spoken: click to mute";
  }

  // An alert was raised ({code, severity, message}); severity already "critical" | "warning" | "info".
  raised(alert, severity) {
    if (this.muted || (severity !== "critical" && severity !== "warning")) return;
    const now = performance.now();
    if (now - (this.lastSaid.get(alert.code) ?? -Infinity) < REPEAT_AFTER_MS) return;
    this.lastSaid.set(alert.code, now);
    const text = spokenText(alert, severity);
    const synth = globalThis.speechSynthesis;
    if (synth && typeof globalThis.SpeechSynthesisUtterance === "function") {
      if (severity === "critical") synth.cancel(); // a critical one is not queued behind warnings
      const u = new SpeechSynthesisUtterance(text);
      u.rate = 1.1;
      synth.speak(u);
    } else {
      this.tone(severity === "critical" ? 3 : 1);
    }
  }

  tone(beeps) {
    const Ctx = globalThis.AudioContext ?? globalThis.webkitAudioContext;
    if (!Ctx) return;
    this.audio ??= new Ctx();
    const t0 = this.audio.currentTime;
    for (let i = 0; i < beeps; i++) {
      const osc = this.audio.createOscillator();
      const gain = this.audio.createGain();
      osc.frequency.value = beeps > 1 ? 880 : 660;
      gain.gain.value = 0.2;
      osc.connect(gain).connect(this.audio.destination);
      osc.start(t0 + i * 0.25);
      osc.stop(t0 + i * 0.25 + 0.15);
    }
  }
}
