// display.js — exposure, tone curve, 8-bit codes and the auto-exposure key:
// crates/skysvd-runtime/src/display.rs (the reference; conformance vectors check this copy).

/** Luminous efficacy of the photopic peak, lm/W: luminance (cd/m^2) = 683 Y. */
export const LUMINOUS_EFFICACY_LM_PER_W = 683;

/** Luminance Y of linear sRGB (IEC 61966-2-1, D65): Y = 0.2126729 r + 0.7151522 g + 0.0721750 b. */
export const SRGB_LUMINANCE_WEIGHTS = [0.2126729, 0.7151522, 0.072175];

/** Percentile of the auto exposure: the sky's 98th-percentile luminance maps to x = 1. */
export const EXPOSURE_PERCENTILE = 0.98;

/** sRGB transfer function of a linear value clamped to [0, 1]: 12.92 x, or 1.055 x^(1/2.4) - 0.055. */
export function srgbEncode(linear) {
  const x = linear < 0 ? 0 : linear > 1 ? 1 : linear;
  return x <= 0.0031308 ? 12.92 * x : 1.055 * Math.pow(x, 1 / 2.4) - 0.055;
}

/** Tone curve of the renderers: y = 1 - exp(-max(x, 0)). */
export function toneMap(x) {
  return 1 - Math.exp(-Math.max(x, 0));
}

/**
 * 8-bit display code of an exposed linear value x = exposure * radiance:
 * round(255 * sRGB(1 - e^-x)); 0 for NaN or x <= 0 (display.rs `display_code`).
 */
export function displayCode(x) {
  if (Number.isNaN(x)) return 0;
  return Math.min(255, Math.floor(255 * srgbEncode(toneMap(x)) + 0.5));
}

/**
 * Linear exposure multiplier for an EV100 value, for radiance in W m^-2 sr^-1:
 * 683 / (1.2 * 2^EV100) (saturation-based, L_max = 1.2 * 2^EV100 cd/m^2).
 */
export function exposureFromEv100(ev100) {
  return LUMINOUS_EFFICACY_LM_PER_W / (1.2 * Math.pow(2, ev100));
}

/** Luminance weight Y of an rgb triple (at `offset` in `v`). */
export function luminanceWeight(v, offset = 0) {
  const w = SRGB_LUMINANCE_WEIGHTS;
  return w[0] * v[offset] + w[1] * v[offset + 1] + w[2] * v[offset + 2];
}

/**
 * Solid angle (sr, up to a constant factor) of each sky-map texel at an altitude: its
 * elevation band |sin e1 - sin e0| times its azimuth span |a1 - a0|, cell edges halfway between
 * samples (display.rs `texel_solid_angles`). Returns Float64Array [row][column].
 */
export function texelSolidAngles(axes, altitude_m) {
  const E = axes.elevationCount;
  const Z = axes.azimuthCount;
  const edges = (n, f) => {
    const out = new Float64Array(2 * n);
    for (let i = 0; i < n; i++) {
      out[2 * i] = i === 0 ? f(0) : 0.5 * (f(i - 1) + f(i));
      out[2 * i + 1] = i + 1 === n ? f(n - 1) : 0.5 * (f(i) + f(i + 1));
    }
    return out;
  };
  const el = edges(E, (k) => axes.elevation_rad(k, altitude_m));
  const az = edges(Z, (k) => axes.azimuth_rad(k));
  const w = new Float64Array(E * Z);
  for (let j = 0; j < E; j++) {
    const band = Math.abs(Math.sin(el[2 * j + 1]) - Math.sin(el[2 * j]));
    for (let i = 0; i < Z; i++) w[j * Z + i] = band * Math.abs(az[2 * i + 1] - az[2 * i]);
  }
  return w;
}

/**
 * The solid-angle-weighted `fraction` percentile of luminance Y over the sky-map texels above
 * the horizon (rows E/2..E) of a map [row][column][rgb] (display.rs `sky_percentile`): the
 * smallest Y (ascending order) whose cumulative solid angle reaches fraction * total, floored
 * at 1e-30. L98 (fraction 0.98) is the auto-exposure key: auto exposure = 1 / L98.
 */
export function skyPercentile(axes, altitude_m, values, fraction = EXPOSURE_PERCENTILE) {
  const weights = texelSolidAngles(axes, altitude_m);
  const E = axes.elevationCount;
  const Z = axes.azimuthCount;
  const first = Math.floor(E / 2);
  const n = (E - first) * Z;
  const ys = new Float64Array(n);
  const ws = new Float64Array(n);
  const order = new Uint32Array(n);
  for (let j = first, m = 0; j < E; j++) {
    for (let i = 0; i < Z; i++, m++) {
      const k = j * Z + i;
      ys[m] = luminanceWeight(values, 3 * k);
      ws[m] = weights[k];
      order[m] = m;
    }
  }
  order.sort((a, b) => ys[a] - ys[b]);
  let total = 0;
  for (let m = 0; m < n; m++) total += ws[order[m]];
  let acc = 0;
  for (let m = 0; m < n; m++) {
    acc += ws[order[m]];
    if (acc >= fraction * total) return Math.max(ys[order[m]], 1e-30);
  }
  return n ? Math.max(ys[order[n - 1]], 1e-30) : 1;
}
