// aerial.js — the aerial perspective: crates/skysvd-runtime/src/aerial/ (axes.rs, model.rs,
// light.rs) and geometry.rs, line for line (the Rust runtime is the reference; conformance
// vectors check this copy). The air between the eye and a surface at a finite distance d:
//
//   L_seen = L_surface · T(x, x_d) + L_in(x, x_d),
//
// L_in = M (f ⊙ M⁻¹ L_sky(θ, e)): f the fraction, per CIE XYZ channel, of the sky's radiance in
// that direction that the first d metres scatter toward the eye (stored factored like the sky:
// f ≈ column_scale Σ_k s'_k t'_k, the sky's rows), M the XYZ → linear sRGB matrix; T = exp(−τ)
// with τ the optical depth per linear-sRGB channel (altitude, elevation, distance; no sun
// dependence). Distance axis "quadratic": node j of n at d_j = D (j / (n − 1))², D the length of
// the view ray to the ground or the top of the atmosphere (docs/aerial-perspective.md).
// Pure ES module (Node and browsers). Radians inside, as the Rust runtime.

import { cell } from './axes.js';
import { sh9Irradiance } from './lighting.js';

const f32 = Math.fround;

/** The one distance mapping a file may name (aerial/axes.rs `DISTANCE_MAPPING`). */
export const DISTANCE_MAPPING = 'quadratic';
/** Largest optical depth a file may hold (aerial/model.rs `MAX_OPTICAL_DEPTH`): e^-50 is far below any display value. */
export const MAX_OPTICAL_DEPTH = 50;

// ---------------------------------------------------------------------------
// Colour spaces (colour.rs): CIE 1931 XYZ and linear sRGB (IEC 61966-2-1, D65), radiance units

/** Linear sRGB from XYZ, rows (colour.rs `XYZ_TO_LINEAR_SRGB`). */
export const XYZ_TO_LINEAR_SRGB = Object.freeze([
  [3.2404542, -1.5371385, -0.4985314],
  [-0.969266, 1.8760108, 0.041556],
  [0.0556434, -0.2040259, 1.0572252],
]);
/** XYZ from linear sRGB, rows: the inverse of XYZ_TO_LINEAR_SRGB (colour.rs `LINEAR_SRGB_TO_XYZ`). */
export const LINEAR_SRGB_TO_XYZ = Object.freeze([
  [0.4124564, 0.3575761, 0.1804375],
  [0.2126729, 0.7151522, 0.072175],
  [0.0193339, 0.119192, 0.9503041],
]);

/** m v for a 3 x 3 matrix of rows (f64). */
export function applyMatrix(m, v) {
  return m.map((row) => row[0] * v[0] + row[1] * v[1] + row[2] * v[2]);
}

// ---------------------------------------------------------------------------
// Ray geometry (geometry.rs): a ray from radius r (m) with direction cosine mu to the zenith.

/** Distance from (r, mu) to the sphere of radius `top` (r <= top), m. */
export function distanceToTop_m(top, r, mu) {
  const disc = r * r * (mu * mu - 1) + top * top;
  return Math.max(-r * mu + Math.sqrt(Math.max(disc, 0)), 0);
}

/** Distance from (r, mu) to the ground sphere, m, or null if the ray misses it. */
export function distanceToGround_m(bottom, r, mu) {
  if (mu >= 0) return null;
  const disc = r * r * (mu * mu - 1) + bottom * bottom;
  if (disc < 0) return null;
  return Math.max(-r * mu - Math.sqrt(disc), 0);
}

/**
 * Length of a view ray from (r, mu), m: to the ground if it meets it, else to the top of the
 * atmosphere; [length, meetsGround] (geometry.rs `view_ray_length_m`).
 */
export function viewRayLength_m(bottom, top, r, mu) {
  const ground = distanceToGround_m(bottom, r, mu);
  return ground === null ? [distanceToTop_m(top, r, mu), false] : [ground, true];
}

// ---------------------------------------------------------------------------
// Axes (aerial/axes.rs)

/** Direction and distance counts of the aerial perspective (its rows are the sky's). */
export class AerialAxes {
  constructor({ azimuthCount, elevationCount, distanceCount }) {
    this.azimuthCount = azimuthCount;
    this.elevationCount = elevationCount;
    this.distanceCount = distanceCount;
  }

  /** Checks counts (aerial/axes.rs `validate`); an error reason or null. */
  validate() {
    for (const [name, n] of [
      ['aerial azimuth count', this.azimuthCount],
      ['aerial elevation count', this.elevationCount],
      ['aerial distance count', this.distanceCount],
    ]) {
      if (!(n >= 2 && n <= 256)) return `invalid ${name}: ${n} is outside 2..=256`;
    }
    if (this.elevationCount % 2 !== 0) {
      return `invalid aerial elevation count: ${this.elevationCount} must be even (the horizon lies between the two middle rows)`;
    }
    return null;
  }

  /** The sky's axes with this grid's direction counts (their mappings are the aerial perspective's). */
  directions(sky) {
    return Object.assign(Object.create(Object.getPrototypeOf(sky)), sky, {
      azimuthCount: this.azimuthCount,
      elevationCount: this.elevationCount,
    });
  }

  /** Whether elevation row j looks below the horizon (its ray ends on the ground). */
  meetsGround(j) {
    return j < this.elevationCount / 2;
  }

  /** Stored nodes per direction and channel: 1 .. n - 1 (node 0 is zero by definition). */
  get storedNodes() {
    return this.distanceCount - 1;
  }

  /** Columns of the fraction matrix: [elevation][azimuth][node 1..n-1][channel]. */
  get columns() {
    return this.elevationCount * this.azimuthCount * this.storedNodes * 3;
  }

  /** Fraction of the view ray's length at node j: (j / (n - 1))^2. */
  nodeFraction(j) {
    const f = j / (this.distanceCount - 1);
    return f * f;
  }

  /** Fractional node coordinate of a distance that is `fraction` of the ray's length: sqrt(clamp(fraction, 0, 1)) (n - 1); NaN -> 0. */
  nodeCoord(fraction) {
    const f = Number.isNaN(fraction) ? 0 : Math.min(Math.max(fraction, 0), 1);
    return Math.sqrt(f) * (this.distanceCount - 1);
  }
}

// ---------------------------------------------------------------------------
// Reading (aerial/model.rs `AerialModel::read`)

const isObject = (v) => v !== null && typeof v === 'object' && !Array.isArray(v);

/**
 * The aerial perspective of a model file, or null when the header has no "aerial" field.
 * `c` is the reader's container, `sky` the model's Axes, `readFactors(prefix, rowShape,
 * columnShape, terms)` and `floatBlock(name, shape)` the model's own block readers (q8 terms
 * decoded exactly as the sky's). Throws `makeError(message)` for a damaged file.
 */
export function readAerial(header, sky, readFactors, floatBlock, makeError) {
  if (!('aerial' in header)) return null;
  const h = header.aerial;
  const count = (key) => {
    const v = isObject(h) ? h[key] : undefined;
    if (!(Number.isInteger(v) && v >= 0 && v <= 4096)) throw makeError(`aerial.${key} must be a count in 0..=4096`);
    return v;
  };
  const axes = new AerialAxes({
    azimuthCount: count('azimuth_count'),
    elevationCount: count('elevation_count'),
    distanceCount: count('distance_count'),
  });
  const why = axes.validate();
  if (why) throw makeError(why);
  const mapping = isObject(h) && typeof h.distance_mapping === 'string' ? h.distance_mapping : null;
  if (mapping !== DISTANCE_MAPPING) {
    throw makeError(`aerial.distance_mapping ${mapping === null ? 'None' : `Some(${JSON.stringify(mapping)})`} is not "${DISTANCE_MAPPING}"`);
  }
  const terms = count('terms');
  if (terms === 0) throw makeError('aerial.terms must be a count in 1..=4096');
  const columnShape = [axes.elevationCount, axes.azimuthCount, axes.storedNodes, 3];
  const { s, t } = readFactors('aerial_', [sky.altitudeCount, sky.sunCount], columnShape, terms);
  const columnScale = floatBlock('aerial_column_scale', columnShape);
  const opticalDepth = floatBlock('aerial_optical_depth', [sky.altitudeCount, axes.elevationCount, axes.storedNodes, 3]);
  const skySh = floatBlock('aerial_sky_sh', [sky.altitudeCount, sky.sunCount, 9, 3]);
  if (columnScale.some((v) => v < 0)) throw makeError('aerial_column_scale holds negative values');
  if (opticalDepth.some((v) => !(v >= 0 && v <= MAX_OPTICAL_DEPTH))) {
    throw makeError(`aerial_optical_depth holds values outside 0..=${MAX_OPTICAL_DEPTH}`);
  }
  // The SH feed irradiance sums and SH renderers: bounded as reconstructed radiance is (1e30).
  if (skySh.some((v) => Math.abs(v) > 1e30)) throw makeError('aerial_sky_sh holds values beyond the radiance bound');
  return new AerialModel(axes, terms, s, t, columnScale, opticalDepth, skySh);
}

// ---------------------------------------------------------------------------
// The stored aerial perspective and its reconstruction per frame

/** Rust's f32::max / f32::min: NaN-safe (the number wins over NaN). */
const nanMax = (a, b) => (Number.isNaN(a) ? b : Number.isNaN(b) ? a : Math.max(a, b));
const nanMin = (a, b) => (Number.isNaN(a) ? b : Number.isNaN(b) ? a : Math.min(a, b));

/**
 * One direction's nodes 0..n-1 per channel from its stored nodes 1..n-1 (times `scale` if
 * given), into out[o..o + 3n): node 0 is 0, values clamp to [0, max] and never decrease along
 * the nodes (aerial/model.rs `monotone_nodes`, f32).
 */
function monotoneNodes(out, o, stored, so, scale, max, n) {
  out[o] = out[o + 1] = out[o + 2] = 0;
  for (let c = 0; c < 3; c++) {
    let running = 0;
    for (let j = 0; j < n - 1; j++) {
      const k = so + j * 3 + c;
      const x = scale ? f32(stored[k] * scale[k]) : stored[k];
      running = nanMax(running, nanMin(x, max));
      out[o + (j + 1) * 3 + c] = running;
    }
  }
}

/** The aerial perspective of a model: its grid, factors, optical depths and per-row sky SH. */
export class AerialModel {
  constructor(axes, terms, s, t, columnScale, opticalDepth, skySh) {
    this.axes = axes;
    this.terms = terms;
    /** [altitude][sun][term], f32 (q8 terms decoded). */
    this.s = s;
    /** [term][elevation][azimuth][node 1..n-1][channel]. */
    this.t = t;
    /** [elevation][azimuth][node 1..n-1][channel]: f = column_scale Σ_k s_k t_k. */
    this.columnScale = columnScale;
    /** τ per channel, [altitude][elevation][node 1..n-1][channel]. */
    this.opticalDepth = opticalDepth;
    /** The sky's order-2 SH per row with the sun at bearing 0, [altitude][sun][coefficient][channel]. */
    this.skySh = skySh;
  }

  /**
   * One frame's volume at a viewpoint (aerial/model.rs `volume_into`): f = clamp(column_scale
   * Σ_k s_k t_k, 0, 1) with s_k bilinear over the sky's rows (f32), node 0 = 0, a running
   * maximum along the nodes and 1 at the last node of rays that do not meet the ground; τ at
   * the viewpoint altitude, linear in the altitude coordinate, non-decreasing; each elevation
   * row's ray length. `sky` the model's Axes, radii in m, sun elevation in rad.
   */
  volume(sky, bottom_m, top_m, altitude_m, sun_rad) {
    const a = this.axes;
    const L = this.terms;
    const coefficients = new Float32Array(L);
    for (const [row, w] of sky.rowWeights(altitude_m, sun_rad)) {
      const w32 = f32(w);
      for (let k = 0; k < L; k++) coefficients[k] = f32(coefficients[k] + f32(w32 * this.s[row * L + k]));
    }
    const cols = a.columns;
    const sums = new Float32Array(cols);
    for (let k = 0; k < L; k++) {
      const c = coefficients[k];
      const base = k * cols;
      for (let j = 0; j < cols; j++) sums[j] = f32(sums[j] + f32(c * this.t[base + j]));
    }
    const nd = a.distanceCount;
    const stored = a.storedNodes;
    const directionsCount = a.elevationCount * a.azimuthCount;
    const fraction = new Float32Array(directionsCount * nd * 3);
    for (let d = 0; d < directionsCount; d++) monotoneNodes(fraction, d * nd * 3, sums, d * stored * 3, this.columnScale, 1, nd);
    for (let j = 0; j < a.elevationCount; j++) {
      if (a.meetsGround(j)) continue;
      for (let i = 0; i < a.azimuthCount; i++) fraction.fill(1, ((j * a.azimuthCount + i) * nd + nd - 1) * 3, ((j * a.azimuthCount + i) * nd + nd) * 3);
    }
    // Optical depth at the viewpoint: linear in the altitude coordinate.
    const h = sky.clampAltitude(altitude_m);
    const [ia, fa] = cell(sky.altitudeCoord(h), sky.altitudeCount);
    const slab = a.elevationCount * stored * 3;
    const lower = ia * slab;
    const upper = Math.min(ia + 1, sky.altitudeCount - 1) * slab;
    const fa32 = f32(fa);
    const blended = new Float32Array(slab);
    for (let k = 0; k < slab; k++) {
      const x = this.opticalDepth[lower + k];
      blended[k] = f32(x + f32(fa32 * f32(this.opticalDepth[upper + k] - x)));
    }
    const opticalDepth = new Float32Array(a.elevationCount * nd * 3);
    for (let j = 0; j < a.elevationCount; j++) monotoneNodes(opticalDepth, j * nd * 3, blended, j * stored * 3, null, MAX_OPTICAL_DEPTH, nd);
    const directions = a.directions(sky);
    const r = bottom_m + h;
    const rowLength_m = new Float64Array(a.elevationCount);
    for (let j = 0; j < a.elevationCount; j++) {
      rowLength_m[j] = viewRayLength_m(bottom_m, top_m, r, Math.sin(directions.elevation_rad(j, h)))[0];
    }
    const sun = Number.isNaN(sun_rad) ? sky.sunMin_rad : Math.min(Math.max(sun_rad, sky.sunMin_rad), sky.sunMax_rad);
    return new AerialVolume({ axes: a, directions, altitude_m: h, sun_rad: sun, bottom_m, top_m, fraction, opticalDepth, rowLength_m });
  }

  /**
   * The sky's SH at a point of altitude `altitude_m` with the sun at `sun_rad` above its
   * horizon, bilinear over the rows, sun at bearing 0: 9 x [r, g, b] (aerial/light.rs
   * `surface_light`'s sky_sh9_sun_frame, f32).
   */
  skySh9SunFrame(sky, altitude_m, sun_rad) {
    const sh = Array.from({ length: 9 }, () => [0, 0, 0]);
    for (const [row, w] of sky.rowWeights(altitude_m, sun_rad)) {
      const w32 = f32(w);
      for (let k = 0; k < 9; k++) for (let c = 0; c < 3; c++) sh[k][c] = f32(sh[k][c] + f32(w32 * this.skySh[(row * 9 + k) * 3 + c]));
    }
    return sh;
  }
}

/**
 * One frame's aerial perspective (aerial/model.rs `AerialVolume`): the fraction volume
 * [elevation][azimuth][node 0..n-1][channel] in [0, 1], the optical depth
 * [elevation][node 0..n-1][channel] at the viewpoint altitude, each elevation row's ray length.
 * Reuse it for every query of the frame.
 */
export class AerialVolume {
  constructor({ axes, directions, altitude_m, sun_rad, bottom_m, top_m, fraction, opticalDepth, rowLength_m }) {
    this.axes = axes;
    /** The direction axes (the sky's mappings with the aerial grid's counts). */
    this.directions = directions;
    /** The viewpoint, clamped to the model's axes. */
    this.altitude_m = altitude_m;
    this.sun_rad = sun_rad;
    this.bottom_m = bottom_m;
    this.top_m = top_m;
    this.fraction = fraction;
    this.opticalDepth = opticalDepth;
    this.rowLength_m = rowLength_m;
  }

  /**
   * Fraction of the sky's radiance scattered in (per XYZ channel), and transmittance (per
   * linear-sRGB channel), over the first `distance_m` of the view ray at a relative azimuth
   * and elevation (rad): bilinear over the direction grid; within each elevation row j the
   * distance is read in that row's own node cell (node_coord(d / D_j)), linear in distance
   * between its nodes; T = exp(-τ). A positive distance of at least the pixel's own ray length D(e) is the
   * whole ray (fraction exactly 1); 0 is the eye. Distance NaN or <= 0 -> 0; NaN angles -> 0
   * (aerial/model.rs `segment`). Returns [fraction, transmittance].
   */
  segment(azimuth_rad, elevation_rad, distance_m) {
    const a = this.axes;
    const dirs = this.directions;
    const az = Number.isFinite(azimuth_rad) ? azimuth_rad : 0;
    const el = Number.isFinite(elevation_rad) ? elevation_rad : 0;
    const d = distance_m > 0 ? distance_m : 0;
    const [i, fi] = cell(dirs.azimuthCoord(az), a.azimuthCount);
    const [j, fj] = cell(dirs.elevationCoord(el, this.altitude_m), a.elevationCount);
    const nd = a.distanceCount;
    const fraction = [0, 0, 0];
    const depth = [0, 0, 0];
    for (const [row, wr] of [[j, 1 - fj], [j + 1, fj]]) {
      const length = this.rowLength_m[row];
      const u = !(d > 0) ? 0 : length > 0 ? a.nodeCoord(d / length) : nd - 1;
      const [k, fu] = cell(u, nd);
      // Linear in distance between the cell's two nodes (aerial/model.rs `segment`).
      const lo = a.nodeFraction(k);
      const hi = a.nodeFraction(k + 1);
      const fk = d > 0 && length > 0 ? Math.min(Math.max((d / length - lo) / (hi - lo), 0), 1) : fu;
      const node = (col, n) => ((row * a.azimuthCount + col) * nd + n) * 3;
      for (let c = 0; c < 3; c++) {
        const along = (col) => {
          const x0 = this.fraction[node(col, k) + c];
          const x1 = this.fraction[node(col, k + 1) + c];
          return x0 + fk * (x1 - x0);
        };
        const f = (1 - fi) * along(i) + fi * along(i + 1);
        fraction[c] = f32(fraction[c] + f32(wr * f));
        const at = (n) => this.opticalDepth[(row * nd + n) * 3 + c];
        depth[c] = f32(depth[c] + f32(wr * (at(k) + fk * (at(k + 1) - at(k)))));
      }
    }
    const r = this.bottom_m + this.altitude_m;
    const [whole] = viewRayLength_m(this.bottom_m, this.top_m, r, Math.sin(el));
    // (A zero-length segment is the eye even on the ground, where the ray's length is 0.)
    return [d > 0 && d >= whole ? [1, 1, 1] : fraction, depth.map((t) => f32(Math.exp(-t)))];
  }

  /**
   * In-scatter (W m^-2 sr^-1, linear sRGB) and transmittance of the first `distance_m` of a
   * view ray, `map` the sky map of the same viewpoint and sun: L_in = M (f ⊙ M⁻¹ L_sky(θ, e))
   * in f64 (the sky map's radiance itself where f = 1 in every channel, the whole ray), T as
   * segment() (aerial/model.rs `aerial_perspective`). Angles in rad. {inscatter, transmittance}.
   */
  aerialPerspective(map, azimuth_rad, elevation_rad, distance_m) {
    const [f, transmittance] = this.segment(azimuth_rad, elevation_rad, distance_m);
    const sky = map._radiance(azimuth_rad, elevation_rad);
    if (f.every((v) => v >= 1)) return { inscatter: sky, transmittance };
    const xyz = applyMatrix(LINEAR_SRGB_TO_XYZ, sky);
    return { inscatter: applyMatrix(XYZ_TO_LINEAR_SRGB, xyz.map((v, c) => f[c] * v)).map(f32), transmittance };
  }
}

// ---------------------------------------------------------------------------
// Light at a surface point (aerial/light.rs)

/**
 * SH coefficients of the sky turned about the vertical by a bearing β (clockwise from north, as
 * a sun moving from bearing 0 to β): L'(d) = L(R(-β) d). Per band each (m, -m) pair turns by
 * m β in Sloan's order: (Y1-1, Y11) ∝ (y, x) and (Y2-1, Y21) ∝ (yz, xz) by β, (Y2-2, Y22) ∝
 * (xy, (x² - y²)/2) by 2β (aerial/light.rs `rotate_sh9_about_up`).
 */
export function rotateSh9AboutUp(sh, bearing_rad) {
  const b = Number.isFinite(bearing_rad) ? bearing_rad : 0;
  const [s1, c1] = [Math.sin(b), Math.cos(b)];
  const [s2, c2] = [Math.sin(2 * b), Math.cos(2 * b)];
  const out = sh.map((v) => [...v]);
  const turn = (p, q, s, c) => {
    for (let ch = 0; ch < 3; ch++) {
      const [x, y] = [sh[p][ch], sh[q][ch]];
      out[p][ch] = f32(x * c - y * s);
      out[q][ch] = f32(x * s + y * c);
    }
  };
  turn(1, 3, s1, c1);
  turn(5, 7, s1, c1);
  turn(4, 8, s2, c2);
  return out;
}

/** Sun and sky light at a surface point's altitude (aerial/light.rs `SurfaceLight`). */
export class SurfaceLight {
  constructor(sunTransmittance, sunIrradiance, skySh9SunFrame) {
    /** Transmittance from the point to the sun per channel. */
    this.sun_transmittance = sunTransmittance;
    /** Solar irradiance on a surface facing the sun, W m^-2 (times max(0, n.s) for a normal n). */
    this.sun_irradiance = sunIrradiance;
    /** The sky's order-2 SH with the sun at bearing 0 (sun disc excluded), 9 x [r, g, b]. */
    this.sky_sh9_sun_frame = skySh9SunFrame;
  }

  /**
   * Sky irradiance (W m^-2) on a surface of world normal `normal` (any length) for a sun at
   * bearing `sun_azimuth_rad`: the SH irradiance of the normal turned into the sun's frame, R(-β) n.
   */
  skyIrradiance(normal, sun_azimuth_rad) {
    const b = Number.isFinite(sun_azimuth_rad) ? sun_azimuth_rad : 0;
    const [s, c] = [Math.sin(b), Math.cos(b)];
    const n = [normal[0] * c - normal[1] * s, normal[0] * s + normal[1] * c, normal[2]];
    return sh9Irradiance(this.sky_sh9_sun_frame, n);
  }

  /** The sky's SH in the world frame for a sun at bearing `sun_azimuth_rad`. */
  skySh9(sun_azimuth_rad) {
    return rotateSh9AboutUp(this.sky_sh9_sun_frame, sun_azimuth_rad);
  }
}
