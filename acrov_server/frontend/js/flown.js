// What is flown is what is shown (issue 29): a target is drawn only while a controller flies it.
// Disarmed, E-STOP latched, manual (or surfaced) an axis has no target: "–", greyed, no marker.

import { normalizeMode } from "./modes.js";

// {depth, pitch}: whether a controller drives each axis in this frame (armed and not latched).
export function flownAxes(frame) {
  if (!frame) return { depth: false, pitch: false };
  const m = normalizeMode(frame.mode, frame.armed);
  if (!m.armed || m.active === "estop" || m.active === "manual") return { depth: false, pitch: false };
  if (m.active === "trajectory") return { depth: true, pitch: true };
  if (m.active === "surface") {
    const surfaced = (frame.alerts ?? []).some((a) => a.code === "surfaced");
    return { depth: !surfaced, pitch: !surfaced };
  }
  return { depth: Boolean(m.autoDepth), pitch: Boolean(m.autoPitch) };
}

// A target value, or NaN when its axis is not flown.
export function flownValue(value, flown) {
  return flown ? value : NaN;
}
