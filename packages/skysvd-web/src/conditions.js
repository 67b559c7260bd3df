// Conditions of a model and the axes of a model family (crates/skysvd-runtime/src/conditions.rs,
// docs/formats.md "Model families"): the header's fields read with the Rust reader's checks and
// messages, and the weights of the baked conditions at requested ones. The web package selects
// a family's conditions by blending its per-sky rows once (`SkyModel.withConditions`): the
// result is a model of one atmosphere, which every renderer and shader here already draws.

/** [header name, label, unit as printed, [min, max]] in the order visibility, ozone, albedo. */
export const CONDITION_NAMES = Object.freeze([
  ['visibility_km', 'visibility', ' km', [1, 10000]],
  ['ozone_du', 'ozone', ' DU', [0, 1000]],
  ['ground_albedo', 'ground albedo', '', [0, 1]],
]);
const MAX_AXIS_VALUES = 64;
const MAX_FAMILY_CONDITIONS = 256;

/** Rust's numbers::num: plain for 1e-4 <= |x| < 1e15 (and 0), exponent form otherwise. */
function num(x) {
  if (Number.isNaN(x)) return 'NaN';
  if (!Number.isFinite(x)) return x > 0 ? 'infinity' : '-infinity';
  if (x === 0 || (Math.abs(x) >= 1e-4 && Math.abs(x) < 1e15)) return String(x);
  const [m, e] = x.toExponential().split('e');
  return `${m}e${Number(e)}`;
}

const isObject = (v) => v !== null && typeof v === 'object' && !Array.isArray(v);

/** Checks [v, o, a] (null: unset) against the ranges; the message of Rust's `Conditions::validate`. */
function validate(values) {
  CONDITION_NAMES.forEach(([name, , unit, [lo, hi]], i) => {
    const v = values[i];
    if (v !== null && !(Number.isFinite(v) && v >= lo && v <= hi)) {
      throw new Error(`invalid ${name}: ${num(v)}${unit} is outside ${num(lo)}..=${num(hi)}${unit}`);
    }
  });
}

/** `atmosphere.conditions` → [visibility_km, ozone_du, ground_albedo], null where absent. */
export function readConditions(v, what = 'atmosphere.conditions') {
  const bad = (why) => new Error(`invalid ${what}: ${why}`);
  if (!isObject(v)) throw bad('is not an object');
  const unknown = Object.keys(v).find((k) => !CONDITION_NAMES.some(([n]) => n === k));
  if (unknown !== undefined) throw bad(`unknown condition '${unknown}'`);
  const values = CONDITION_NAMES.map(([name]) => {
    if (!(name in v)) return null;
    if (typeof v[name] !== 'number') throw bad(`${name} is not a number`);
    return v[name];
  });
  try {
    validate(values);
  } catch (e) {
    throw bad(e.message);
  }
  return values;
}

/** `condition_axes` → [{condition, name, values}], checked as `ConditionGrid::from_header`. */
export function readConditionGrid(v, what = 'condition_axes') {
  const bad = (why) => new Error(`invalid ${what}: ${why}`);
  if (!Array.isArray(v)) throw bad('is not an array');
  const axes = [];
  v.forEach((item, k) => {
    const name = isObject(item) && typeof item.name === 'string' ? item.name : '';
    const condition = CONDITION_NAMES.findIndex(([n]) => n === name);
    if (condition < 0) throw bad(`[${k}]: unknown condition '${name}'`);
    if (axes.some((a) => a.condition === condition)) throw bad(`[${k}]: '${name}' appears twice`);
    const values = isObject(item) && Array.isArray(item.values) ? item.values.map((x) => (typeof x === 'number' ? x : NaN)) : [];
    if (!(values.length >= 2 && values.length <= MAX_AXIS_VALUES)) {
      throw bad(`[${k}] '${name}': ${values.length} values (2..=${MAX_AXIS_VALUES} expected)`);
    }
    const [, , unit, [lo, hi]] = CONDITION_NAMES[condition];
    if (values.some((x) => !(Number.isFinite(x) && x >= lo && x <= hi)) || values.some((x, i) => i > 0 && x <= values[i - 1])) {
      throw bad(`[${k}] '${name}': values must increase within ${num(lo)}..=${num(hi)}${unit}`);
    }
    axes.push({ condition, name, values });
  });
  const count = axes.reduce((n, a) => n * a.values.length, 1);
  if (count > MAX_FAMILY_CONDITIONS) throw bad(`${count} conditions (at most ${MAX_FAMILY_CONDITIONS})`);
  return axes;
}

/**
 * The interpolation coordinate (conditions.rs `Blending`): for visibility ln V for
 * radiance-like rows, 1/V for optical depths ('depth'); the value otherwise.
 */
const coordinate = (axis, v, blending) => (axis.condition !== 0 ? v : blending === 'depth' ? 1 / v : Math.log(v));

/** `ConditionAxis::cell`: the cell and the upper value's weight for v, clamped (NaN: the first). */
function cell(axis, v, blending) {
  const x = axis.values;
  const n = x.length;
  let value = Number.isNaN(v) ? x[0] : v;
  value = Math.min(Math.max(value, x[0]), x[n - 1]);
  let i = 0;
  while (i + 2 < n && x[i + 1] <= value) i++;
  const a = coordinate(axis, x[i], blending);
  const b = coordinate(axis, x[i + 1], blending);
  const f = Math.min(Math.max((coordinate(axis, value, blending) - a) / (b - a), 0), 1);
  return [i, Number.isFinite(f) ? f : 0];
}

/**
 * `ConditionGrid::weights`: [[grid index, weight]] for the values [v, o, a] (every axis's set);
 * `blending` 'radiance' (default) or 'depth' (the aerial transmittance's optical depths).
 */
export function gridWeights(axes, values, blending = 'radiance') {
  let out = [[0, 1]];
  for (const axis of axes) {
    const n = axis.values.length;
    const [i, f] = cell(axis, values[axis.condition] ?? NaN, blending);
    out = out.flatMap(([k, w]) => [[k * n + i, w * (1 - f)], [k * n + i + 1, w * f]]).filter(([, w]) => w > 0);
  }
  return out;
}

/** "visibility 20 km, ground albedo 0.5" (what is set), as `Conditions::describe`. */
export function describeConditions(values) {
  const parts = CONDITION_NAMES.flatMap(([, label, unit], i) => (values[i] === null ? [] : [`${label} ${num(values[i])}${unit}`]));
  return parts.length ? parts.join(', ') : 'no stated conditions';
}

/**
 * `SkyModel::resolve_conditions`: the values a model shows for a request {visibility_km,
 * ozone_du, ground_albedo} (absent, null or NaN: keep), each clamped to its axis; a condition
 * the model does not vary must be its own (within 1e-6), else an Error naming both.
 */
export function resolveConditions(current, axes, request) {
  const want = CONDITION_NAMES.map(([name]) => {
    const v = request?.[name];
    if (v === undefined || v === null) return null;
    if (typeof v !== 'number') throw new Error(`invalid conditions: ${name} must be a number`);
    return v;
  });
  const values = [...current];
  const fixed = [null, null, null];
  for (let i = 0; i < 3; i++) {
    const axis = axes.find((a) => a.condition === i);
    if (axis && want[i] !== null && !Number.isNaN(want[i])) {
      values[i] = Math.min(Math.max(want[i], axis.values[0]), axis.values[axis.values.length - 1]);
    } else if (!axis) fixed[i] = want[i];
  }
  const satisfied = fixed.every((w, i) => w === null || (current[i] !== null
    && Math.abs(current[i] - w) <= 1e-6 * Math.max(Math.abs(current[i]), Math.abs(w), 1e-300)));
  if (!satisfied) {
    const holds = axes.length === 0 ? 'one atmosphere' : `a family varying only ${axes.map((a) => a.name).join(', ')}`;
    throw new Error(`invalid conditions: ${describeConditions(fixed)} was asked for, but the model holds ${holds} (${describeConditions(current)})`);
  }
  return values;
}

/**
 * Blends a family's per-sky array `[condition][row][width]` (rows per condition, `width` values
 * each) at grid weights into one condition's `[row][width]`; `geometric`: exp Σ w ln max(x, 1e-30)
 * (the row scales, as the runtime blends them between skies).
 */
export function blendRows(data, rows, width, weights, geometric = false) {
  const n = rows * width;
  const out = new Float32Array(n);
  if (geometric) {
    for (let j = 0; j < n; j++) {
      let log = 0;
      for (const [c, w] of weights) log += w * Math.log(Math.max(data[c * n + j], 1e-30));
      out[j] = Math.exp(log);
    }
  } else {
    for (let j = 0; j < n; j++) {
      let sum = 0;
      for (const [c, w] of weights) sum += w * data[c * n + j];
      out[j] = sum;
    }
  }
  return out;
}
