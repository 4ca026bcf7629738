// @ts-check
// Controller selector and gain panel: a form built from the gains' JSON Schema; every edit is
// checked by the server's validator (dry run) and its verdict shown before Apply is allowed.

import { ApiError } from "./api.js";

const VALIDATE_DEBOUNCE_MS = 300;

// GET /api/controllers (ControllersOut) -> {active, list: [{name, description, schema, defaults, values}]}.
/** @typedef {import('./api.js').ControllersOut} ControllersOut */
/** @typedef {{name: string, description: string, schema: Record<string, any>, defaults: Record<string, any>,
 *             values: Record<string, any>, active: boolean}} ControllerView */

/** @param {ControllersOut} body @returns {{active: string | null, list: ControllerView[]}} */
export function normalizeControllers(body) {
  const list = body.controllers.map((c) => ({
    name: c.name,
    description: c.description,
    schema: c.gains_schema,
    defaults: c.defaults,
    values: c.current,
    active: c.active,
  }));
  return { active: body.active, list };
}

function resolve(schema, root) {
  let s = schema ?? {};
  for (let i = 0; i < 8 && s.$ref; i++) {
    const path = s.$ref.replace(/^#\//, "").split("/");
    s = path.reduce((o, k) => o?.[k], root) ?? {};
  }
  if (s.allOf?.length === 1) return { ...resolve(s.allOf[0], root), ...s, allOf: undefined };
  if (s.anyOf) {
    const notNull = s.anyOf.filter((x) => x.type !== "null");
    if (notNull.length === 1) return { ...resolve(notNull[0], root), ...s, anyOf: undefined };
  }
  return s;
}

// Flatten a schema to editable leaves: [{path: ["depth", "kp"], kind, schema}].
export function leaves(schema, root = schema, path = []) {
  const s = resolve(schema, root);
  if (s.type === "object" || s.properties) {
    return Object.entries(s.properties ?? {}).flatMap(([k, sub]) => leaves(sub, root, [...path, k]));
  }
  if (s.type === "array" && (s.prefixItems || s.items)) {
    const n = s.prefixItems?.length ?? s.minItems ?? 0;
    return Array.from({ length: n }, (_, i) => leaves(s.prefixItems?.[i] ?? s.items, root, [...path, i])).flat();
  }
  const kind = s.type === "boolean" ? "boolean" : s.type === "integer" ? "integer" : s.type === "string" ? "string" : "number";
  return [{ path, kind, schema: s }];
}

const getPath = (obj, path) => path.reduce((o, k) => (o == null ? undefined : o[k]), obj);

// Set a leaf in a partial change, copying arrays whole (a PATCH merges objects, not array items).
function setPath(change, values, path, value) {
  let dst = change;
  let src = values;
  for (let i = 0; i < path.length - 1; i++) {
    const k = path[i];
    const nextIsIndex = typeof path[i + 1] === "number";
    src = src?.[k];
    if (dst[k] === undefined) dst[k] = nextIsIndex ? [...(src ?? [])] : {};
    dst = dst[k];
  }
  dst[path[path.length - 1]] = value;
}

// GainsVerdictOut {ok, errors, warnings} (the gain routes' answer).
/** @param {import('./api.js').GainsVerdictOut} body */
function verdictLists(body) {
  return { warnings: [...body.warnings], errors: [...body.errors], refused: !body.ok };
}

export class GainPanel {
  constructor(root, api, { onMessage }) {
    this.root = root;
    this.api = api;
    this.onMessage = onMessage;
    this.select = root.querySelector("#controller-select");
    this.form = root.querySelector("#gain-form");
    this.verdict = root.querySelector("#gain-verdict");
    this.buttons = {
      switch: root.querySelector("#controller-switch"),
      validate: root.querySelector("#gains-validate"),
      apply: root.querySelector("#gains-apply"),
      revert: root.querySelector("#gains-revert"),
      save: root.querySelector("#gains-save"),
      reset: root.querySelector("#gains-reset"),
    };
    /** @type {{active: string | null, list: ControllerView[]}} */
    this.state = { active: null, list: [] };
    this.inputs = [];
    this.problems = []; // fields that hold no number (empty, or not a number)
    this.validated = null; // JSON of the change the last successful validation covered
    /** @type {ReturnType<typeof setTimeout> | undefined} */
    this.timer = undefined;
    this.buttons.switch.onclick = () => this.switchController();
    this.buttons.validate.onclick = () => this.validate();
    this.buttons.apply.onclick = () => this.apply();
    this.buttons.revert.onclick = () => this.run("revert", () => this.api.revertGains(), "Reverted to the last gains that held");
    this.buttons.save.onclick = () => this.run("save", () => this.api.saveGains(), "Saved as the vehicle's profile");
    this.buttons.reset.onclick = () => this.renderForm();
    this.select.onchange = () => this.renderForm(this.select.value);
  }

  get controller() {
    return this.state.list.find((c) => c.name === (this.shown ?? this.state.active));
  }

  async load() {
    try {
      this.state = normalizeControllers(await this.api.controllers());
    } catch (err) {
      this.showVerdict("error", [`cannot read the controllers: ${err.message}`]);
      return;
    }
    this.select.replaceChildren(
      ...this.state.list.map((c) => new Option(c.name === this.state.active ? `${c.name} (active)` : c.name, c.name)),
    );
    this.select.value = this.state.active ?? "";
    this.renderForm(this.state.active);
  }

  // The frame names the running controller: reload when it changes under us (another client).
  /** @param {string} name the frame's controller */
  noteActive(name) {
    if (name && this.state.active && name !== this.state.active && !this.loading) {
      this.loading = true;
      this.load().finally(() => (this.loading = false));
    }
  }

  renderForm(name = this.shown ?? this.state.active) {
    this.shown = name;
    const c = this.controller;
    this.form.replaceChildren();
    this.inputs = [];
    this.validated = null;
    this.updateButtons();
    if (!c) return;
    const editingActive = c.name === this.state.active;
    for (const leaf of leaves(c.schema)) {
      const value = getPath(editingActive ? c.values : c.defaults, leaf.path);
      this.form.append(this.field(leaf, value, getPath(c.defaults, leaf.path)));
    }
    this.showVerdict("info", [editingActive ? "Edit a gain: the validator checks it before you can apply it."
                                            : `Showing ${c.name}'s defaults: press Switch to fly it.`]);
  }

  field(leaf, value, def) {
    const s = leaf.schema;
    const id = `gain-${leaf.path.join("-")}`;
    const row = document.createElement("label");
    row.className = "gain-row";
    row.title = s.description ?? "";
    const input = document.createElement("input");
    input.id = id;
    input.dataset.path = JSON.stringify(leaf.path);
    input.dataset.testid = `gain-${leaf.path.join(".")}`;
    if (leaf.kind === "boolean") {
      input.type = "checkbox";
      input.checked = Boolean(value);
    } else {
      input.type = leaf.kind === "string" ? "text" : "number";
      input.step = leaf.kind === "integer" ? "1" : "any";
      if (s.minimum !== undefined) input.min = s.minimum;
      if (s.maximum !== undefined) input.max = s.maximum;
      input.value = value ?? "";
    }
    input.dataset.initial = leaf.kind === "boolean" ? String(Boolean(value)) : String(value ?? "");
    input.disabled = !this.api.canWrite || this.shown !== this.state.active;
    input.addEventListener("input", () => this.edited(input));
    const name = document.createElement("span");
    name.className = "gain-name";
    name.textContent = s.title && leaf.path.length === 1 ? s.title : leaf.path.join(".");
    const hint = document.createElement("span");
    hint.className = "gain-hint";
    hint.textContent = def !== undefined ? `default ${def}` : "";
    row.append(name, input, hint);
    this.inputs.push({ input, leaf });
    return row;
  }

  // The edited fields as a partial change (null: nothing edited). An empty or non-numeric
  // number field is no change of 0: it is a problem, listed in `this.problems`, and no change
  // is sent while there is one.
  change() {
    const values = this.controller?.values ?? {};
    const change = {};
    let any = false;
    this.problems = [];
    for (const { input, leaf } of this.inputs) {
      const now = leaf.kind === "boolean" ? String(input.checked) : input.value;
      const numeric = leaf.kind === "number" || leaf.kind === "integer";
      const bad = numeric && (input.validity.badInput || now.trim() === "" || !Number.isFinite(Number(now)));
      input.classList.toggle("invalid", bad);
      if (bad) {
        this.problems.push(`${leaf.path.join(".")}: a number is needed (the field is empty or not a number)`);
        continue;
      }
      if (now === input.dataset.initial) continue;
      any = true;
      const v = leaf.kind === "boolean" ? input.checked : leaf.kind === "string" ? now : Number(now);
      setPath(change, values, leaf.path, v);
    }
    return any && !this.problems.length ? change : null;
  }

  edited(input) {
    input.classList.toggle("changed", (input.type === "checkbox" ? String(input.checked) : input.value) !== input.dataset.initial);
    this.validated = null;
    this.updateButtons();
    clearTimeout(this.timer);
    if (this.problems.length) {
      this.showVerdict("error", ["Not checked: fix these first.", ...this.problems]);
      return;
    }
    this.timer = setTimeout(() => this.validate(), VALIDATE_DEBOUNCE_MS);
  }

  updateButtons() {
    const change = this.change();
    const canWrite = this.api.canWrite;
    const onActive = this.shown === this.state.active;
    this.buttons.validate.disabled = !canWrite || !change;
    this.buttons.apply.disabled = !canWrite || !change || this.validated !== JSON.stringify(change);
    this.buttons.revert.disabled = !canWrite || !onActive;
    this.buttons.save.disabled = !canWrite || !onActive;
    this.buttons.switch.disabled = !canWrite || onActive;
    this.buttons.reset.disabled = !change && !this.problems.length;
  }

  showVerdict(kind, lines) {
    this.verdict.className = `verdict ${kind}`;
    this.verdict.dataset.kind = kind;
    this.verdict.replaceChildren(...lines.map((l) => Object.assign(document.createElement("div"), { textContent: l })));
  }

  // `first`: lines said before the verdict (why it was checked again).
  async validate(first = []) {
    const change = this.change();
    if (!change || !this.api.canWrite) return;
    const key = JSON.stringify(change);
    try {
      const { warnings, errors, refused } = verdictLists(await this.api.validateGains(change));
      if (key !== JSON.stringify(this.change())) return; // edited again meanwhile
      if (refused) {
        this.showVerdict("error", [...first, "Refused by the validator:", ...errors, ...warnings]);
      } else {
        this.validated = key;
        this.showVerdict(warnings.length || first.length ? "warning" : "ok",
                         [...first, ...(warnings.length ? ["Safe, with warnings:", ...warnings]
                                                        : ["Validator: no warnings. Apply when ready."])]);
      }
    } catch (err) {
      this.showVerdict("error", [err instanceof ApiError && err.status === 422 ? `Refused: ${err.message}` : `Validation failed: ${err.message}`]);
    }
    this.updateButtons();
  }

  async apply() {
    const change = this.change();
    if (!change) return;
    try {
      const { warnings } = verdictLists(await this.api.applyGains(change));
      await this.load();
      this.showVerdict(warnings.length ? "warning" : "ok", ["Applied.", ...warnings]);
      this.onMessage?.("Gains applied");
    } catch (err) {
      if (err.code === "gains_changed") {
        // Someone changed the gains while the server checked ours: nothing was applied. Check
        // the edit again against the gains flying now; the pilot applies it again, knowingly.
        this.validated = null;
        this.updateButtons();
        await this.validate(["Not applied: the gains changed while this edit was being checked. " +
                             "Checked again against the current gains: press Apply again."]);
        return;
      }
      this.showVerdict("error", [`Not applied: ${err.message}`]);
    }
  }

  async run(what, call, okText) {
    try {
      await call();
      await this.load();
      this.showVerdict("ok", [okText]);
      this.onMessage?.(okText);
    } catch (err) {
      this.showVerdict("error", [`${what} failed: ${err.message}`]);
    }
  }

  async switchController() {
    const name = this.select.value;
    await this.run("switch", () => this.api.switchController(name), `Switched to ${name} (bumpless)`);
  }
}
