// Pilot language for every refusal (issue 29): a table from the error's field and kind to a
// sentence in the console's words and units (cm, deg, cm/s), never a raw field path such as
// "points[2].depth_m" nor pydantic's wording ("Input should be ..."). The server's 422 bodies are
// [{loc, msg, type}] (acrov_server/web/errors.py); its other refusals carry a stable code that
// api.js's pilotText turns into words. The server's own text stays in the message's tooltip.

// A field's name in the pilot's words, and the unit it is shown in. Unknown fields get their
// name without the unit suffix and underscores ("max_rate_mps" -> "max rate").
const FIELDS = {
  depth_m: ["depth", "cm"], pitch_rad: ["pitch", "deg"], t_s: ["time", "s"], roll_rad: ["roll", "deg"],
  top_m: ["top", "cm"], bottom_m: ["bottom", "cm"], step_m: ["step", "cm"], speed_mps: ["speed", "cm/s"],
  dwell_s: ["dwell", "s"], return_to_surface: ["return to the surface", ""], name: ["name", ""],
  points: ["points", ""], client: ["console name", ""], force: ["take over", ""], active: ["mode", ""],
  auto_depth: ["auto depth", ""], auto_pitch: ["auto pitch", ""], heave: ["heave stick", ""], pitch: ["pitch stick", ""],
  surge: ["surge stick", ""], sway: ["sway stick", ""], yaw: ["yaw stick", ""], stamp: ["input time", ""],
  kind: ["event kind", ""], duration_s: ["duration", "s"], delay_s: ["delay", "s"], force_n: ["force", "N"],
  delta_n: ["buoyancy change", "N"], lever_arm_m: ["lever arm", "cm"], direction: ["direction", ""],
  seed: ["seed", ""], default_gains: ["default gains", ""], trajectory_id: ["trajectory", ""], gains: ["gains", ""],
  seconds: ["time window", "s"], window_s: ["time window", "s"], max_samples: ["samples", ""],
  rate: ["frame rate", "Hz"], csv: ["CSV", ""], body: ["request", ""],
};

const SCALE = { cm: 100, deg: 180 / Math.PI, "cm/s": 100 };

// {words, unit} of one field name.
function field(name) {
  if (name in FIELDS) return { words: FIELDS[name][0], unit: FIELDS[name][1] };
  const m = /^(.*?)_(m|rad|mps|radps|s|n|nm|hz)$/.exec(name);
  const unit = m ? { m: "cm", rad: "deg", mps: "cm/s", radps: "deg/s", s: "s", n: "N", nm: "N m", hz: "Hz" }[m[2]] : "";
  return { words: (m ? m[1] : name).replaceAll("_", " "), unit };
}

// "point 3's depth", "the speed", "gain kp" from a loc (["body", "points", 2, "depth_m"]).
export function fieldWords(loc) {
  const parts = (loc ?? []).filter((p) => !["body", "query", "path", "header"].includes(p));
  const names = parts.filter((p) => typeof p === "string");
  const index = parts.findLast((p) => typeof p === "number");
  const last = names.at(-1);
  if (last === undefined) return { words: "the request", unit: "" };
  const f = field(last);
  if (names[0] === "points" && index !== undefined) {
    return { words: last === "points" ? `point ${index + 1}` : `point ${index + 1}'s ${f.words}`, unit: f.unit };
  }
  if (names[0] === "gains" && names.length > 1) return { words: `gain ${f.words}`, unit: f.unit };
  return { words: `the ${f.words}`, unit: f.unit };
}

// A number of the server (SI) in the field's unit.
function shown(v, unit) {
  const x = Number(v) * (SCALE[unit] ?? 1);
  return `${+x.toFixed(unit === "s" || unit === "" ? 3 : 1)}${unit ? ` ${unit}` : ""}`;
}

const CAPITAL = (s) => s.charAt(0).toUpperCase() + s.slice(1);
const NUMBER = /(-?\d+(?:\.\d+)?(?:e[-+]?\d+)?)/i;

// SI values and raw paths in a server sentence, in the pilot's words.
export function inPilotWords(text) {
  return String(text)
    .replace(/\bpoints\[(\d+)\]\.(\w+)/g, (_, i, k) => `point ${Number(i) + 1}'s ${field(k).words}`)
    .replace(/\b(?:body|query|path)\.([\w.[\]]+)/g, (_, p) => p.split(/[.[\]]+/).filter(Boolean).map((k) => field(k).words).join(" "))
    .replace(/\b([a-z]+(?:_[a-z]+)*_(?:m|rad|mps|radps|s|n|nm))\b/g, (_, k) => field(k).words)
    .replace(/\bExtra inputs are not permitted\b/g, "not something this vehicle's server takes")
    .replace(/\bField required\b/g, "missing")
    .replace(/\b[Ii]nput should be a valid (?:number|float|integer)[^;,]*/g, "a number is needed")
    .replace(/\b[Ii]nput should be a valid string\b/g, "text is needed")
    .replace(/\b[Ii]nput should be a valid (?:dictionary|object)[^;,]*/g, "named values are needed")
    .replace(/\b[Ii]nput should be a valid list\b/g, "a list is needed")
    .replace(/\bInput should be\b/g, "It must be").replace(/\binput should be\b/g, "it must be")
    .replace(/\bValue error, /g, "");
}

// One 422 problem ({loc, msg, type}) as a sentence.
export function problemSentence(p) {
  const { words, unit } = fieldWords(p.loc);
  const type = String(p.type ?? "");
  // The server's msg begins with the field's path ("points.2.depth_m: ..."): the rule is after it.
  const rule = String(p.msg ?? "").replace(/^[\w.[\]]+: /, "");
  const n = NUMBER.exec(rule)?.[1];
  const who = CAPITAL(words);
  switch (type) {
    case "greater_than_equal": return `${who} must be at least ${shown(n, unit)}`;
    case "greater_than": return `${who} must be more than ${shown(n, unit)}`;
    case "less_than_equal": return `${who} must be at most ${shown(n, unit)}`;
    case "less_than": return `${who} must be less than ${shown(n, unit)}`;
    case "missing": return `${who} is missing`;
    case "extra_forbidden": return `${who} is not something this vehicle's server takes`;
    case "finite_number": return `${who} must be a number (not infinite, not NaN)`;
    case "float_type": case "float_parsing": case "int_type": case "int_parsing": case "int_from_float":
      return `${who} must be a number`;
    case "bool_type": case "bool_parsing": return `${who} must be on or off (true or false)`;
    case "string_type": return `${who} must be text`;
    case "string_too_long": return `${who} is too long (at most ${n} characters)`;
    case "string_too_short": return `${who} is too short`;
    case "too_long": return `${who}: too many (at most ${n})`;
    case "too_short": return `${who}: too few (at least ${n})`;
    case "list_type": return `${who} must be a list`;
    case "dict_type": case "model_type": case "model_attributes_type": return `${who} must be an object of named values`;
    case "literal_error": case "enum": return `${who} must be one of ${inPilotWords(rule.replace(/^Input should be /, ""))}`;
    case "json_invalid": return "The request is not valid JSON";
    default: return `${who}: ${inPilotWords(inFormUnits(rule))}`;
  }
}

// Metres, m/s and m/s^2 in a server message (a refusal, a plan's warning), in the console's units.
/** @param {unknown} text @returns {string} */
export function inFormUnits(text) {
  const cmOf = (v) => `${+(Number(v) * 100).toFixed(1)}`;
  return String(text)
    .replace(/([+-]?\d+(?:\.\d+)?) m\/s\^2/g, (_, v) => `${cmOf(v)} cm/s²`)
    .replace(/\[(-?\d+(?:\.\d+)?), (-?\d+(?:\.\d+)?)\] m\b(?!\/)/g, (_, a, b) => `[${cmOf(a)}, ${cmOf(b)}] cm`)
    .replace(/([+-]?\d+(?:\.\d+)?) m\/s\b(?!\^)/g, (_, v) => `${cmOf(v)} cm/s`)
    .replace(/([+-]?\d+(?:\.\d+)?) m\b(?![/^])/g, (_, v) => `${cmOf(v)} cm`);
}

// The whole refusal's text from its body ({detail, code}): the sentences of a 422, or the server's words made pilot's.
export function refusalText(body, status) {
  const detail = body && typeof body === "object" ? body.detail : body;
  if (Array.isArray(detail)) return detail.map((d) => problemSentence(d)).join("; ");
  return detail ? inPilotWords(inFormUnits(String(detail))) : `HTTP ${status}`;
}
