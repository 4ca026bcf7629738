// @ts-check
// SI and radians on the wire, centimetres and degrees on the screen (reference section 1).

export const M_TO_CM = 100;
export const RAD_TO_DEG = 180 / Math.PI;

export const cm = (m) => (Number.isFinite(m) ? m * M_TO_CM : NaN);
export const deg = (rad) => (Number.isFinite(rad) ? rad * RAD_TO_DEG : NaN);
export const fromCm = (c) => c / M_TO_CM;
export const fromDeg = (d) => d / RAD_TO_DEG;

// A fixed-width number for readouts ("-" when missing, so a blank is never mistaken for zero).
export function fmt(value, digits = 1) {
  return Number.isFinite(value) ? value.toFixed(digits) : "–";
}

// A finite number from a nested telemetry field, or NaN.
export function num(obj, key) {
  const v = obj?.[key];
  return typeof v === "number" && Number.isFinite(v) ? v : NaN;
}

export function clamp(x, lo, hi) {
  return Math.min(hi, Math.max(lo, x));
}
