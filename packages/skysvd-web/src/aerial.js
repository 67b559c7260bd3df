// aerial.js — the aerial perspective: crates/skysvd-runtime/src/aerial/ (axes.rs, model.rs,
// light.rs) and geometry.rs, line for line (the Rust runtime is the reference; conformance
// vectors check this copy). The air between the eye and a surface at a finite distance d:
//
//   L_seen = L_surface · T(x, x_d) + L_in(x, x_d),
//
// L_in = M (f ⊙ M⁻¹ L_sky(θ, e)): f the fraction, per CIE XYZ channel, of the sky's radiance in
// that direction that the first d metres scatter toward the eye (stored factored like the sky:
// f ≈ column_scale Σ_k s'_k t'_k, the sky's rows), M the XYZ → linear sRGB matrix;
// T_rgb = clamp(A exp(−τ_xyz), 0, 1) with τ the optical depth per CIE XYZ channel on its own
// grid (aerial/transmittance.rs: altitude × view row on Bruneton's ray-length mapping ×
// distance node, no sun dependence, a monotone cubic between nodes). Fraction distance axis
// "quadratic": node j of n at d_j = D (j / (n − 1))², D the length of the view ray to the
// ground or the top of the atmosphere (docs/aerial-perspective.md).
// Pure ES module (Node and browsers). Radians inside, as the Rust runtime.

import { cell } from './axes.js';
import { sh9Irradiance } from './lighting.js';
import { addTerms, applyTransform } from './transform.js';

const f32 = Math.fround;

/** The one distance mapping a file may name (aerial/axes.rs `DISTANCE_MAPPING`). */
export const DISTANCE_MAPPING = 'quadratic';
/** Largest optical depth a file may hold (aerial/transmittance.rs `MAX_OPTICAL_DEPTH`): e^-50 is far below any display value. */
export const MAX_OPTICAL_DEPTH = 50;
/** The one transmittance row mapping a file may name (aerial/transmittance.rs `ROW_MAPPING`). */
export const ROW_MAPPING = 'ray-length-1.5';
/** The one transmittance distance-node mapping a file may name (aerial/transmittance.rs `NODE_MAPPING`). */
export const NODE_MAPPING = 'power-1.5';
/** The power of both transmittance mappings. */
const POWER = 1.5;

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

/** Distance from (r, mu) to where the ray leaves the sphere of radius `top`, m (0 if it never meets it). */
export function distanceToTop_m(top, r, mu) {
  const disc = r * r * (mu * mu - 1) + top * top;
  if (disc < 0) return 0;
  return Math.max(-r * mu + Math.sqrt(disc), 0);
}

/** Distance from (r, mu) to where the ray enters the sphere `top`: 0 inside it, null if it passes it (geometry.rs `distance_into_top`). */
export function distanceIntoTop_m(top, r, mu) {
  if (r <= top) return 0;
  const disc = r * r * (mu * mu - 1) + top * top;
  return mu < 0 && disc >= 0 ? Math.max(-r * mu - Math.sqrt(disc), 0) : null;
}

/** Length of a view ray's part in the air, m (geometry.rs `air_length_m`): its length less the vacuum before it enters. */
export function airLength_m(bottom, top, r, mu) {
  const [length] = viewRayLength_m(bottom, top, r, mu);
  const entry = distanceIntoTop_m(top, r, mu);
  return entry === null ? 0 : Math.max(length - entry, 0);
}

/**
 * Elevation above which a viewpoint sees space, rad (geometry.rs `space_elevation_rad`): above
 * the atmosphere's top, -acos(top / r) (higher rays pass it); inside it, Infinity.
 */
export function spaceElevation_rad(bottom, top, altitude_m) {
  const r = bottom + Math.max(altitude_m, 0);
  return r > top ? -Math.acos(top / r) : Infinity;
}

/** The shaders' u_space (skysvd_lookup.glsl): spaceElevation_rad, or 0 (none) inside the atmosphere. */
export function spaceUniform(bottom, top, altitude_m) {
  const e = spaceElevation_rad(bottom, top, altitude_m);
  return Number.isFinite(e) ? e : 0;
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
export function readAerial(header, sky, readFactors, floatBlock, makeError, { q8 = false, u8Block = null, conditionShape = [] } = {}) {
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
  // Absent: a file from before the gamma fraction (aerial/model.rs `read_transform`).
  const transform = isObject(h) && 'transform' in h ? h.transform : 'linear';
  if (transform !== 'gamma' && transform !== 'linear') {
    throw makeError(`aerial.transform ${JSON.stringify(transform)} is not "gamma" or "linear"`);
  }
  const columnShape = [axes.elevationCount, axes.azimuthCount, axes.storedNodes, 3];
  // A family's per-sky blocks have its condition dimensions first (docs/formats.md).
  const rows = [...conditionShape, sky.altitudeCount, sky.sunCount];
  const { s, t } = readFactors('aerial_', rows, columnShape, terms);
  const columnScale = floatBlock('aerial_column_scale', columnShape);
  const transmittance = readTransmittanceHeader(h, makeError);
  transmittance.depth = floatBlock('aerial_transmittance_depth', [...conditionShape, ...transmittance.axes.shape]);
  const shShape = [...rows, 9, 3];
  // A q8 file written before the 8-bit SH holds them as floats (aerial/model.rs `read`).
  const blocks = isObject(header.blocks) ? header.blocks : {};
  let skySh;
  if (q8 && u8Block && 'aerial_sky_sh_q8' in blocks) {
    const codes = u8Block('aerial_sky_sh_q8', shShape);
    const scales = floatBlock('aerial_sky_sh_scale', [...rows, 3]);
    if (scales.some((v) => !(Number.isFinite(v) && v >= 0))) throw makeError('aerial_sky_sh_scale holds values that are not finite and >= 0');
    skySh = skyShFromQ8(codes, scales);
  } else {
    skySh = floatBlock('aerial_sky_sh', shShape);
  }
  if (columnScale.some((v) => v < 0)) throw makeError('aerial_column_scale holds negative values');
  const why2 = transmittance.check();
  if (why2) throw makeError(why2);
  // The SH feed irradiance sums and SH renderers: bounded as reconstructed radiance is (1e30).
  if (skySh.some((v) => Math.abs(v) > 1e30)) throw makeError('aerial_sky_sh holds values beyond the radiance bound');
  return new AerialModel(axes, terms, s, t, columnScale, transform, transmittance, skySh);
}

/**
 * The values of a q8 model's 8-bit sky SH (aerial/model.rs `sky_sh_from_q8`, f32): per row and
 * channel v = (code - 128) / 127 * scale, codes [row][coefficient][channel], scales [row][channel].
 */
function skyShFromQ8(codes, scales) {
  const out = new Float32Array(codes.length);
  for (let i = 0; i < codes.length; i++) {
    const row = Math.floor(i / 27);
    out[i] = f32(f32(f32(codes[i] - 128) / 127) * scales[row * 3 + (i % 3)]);
  }
  return out;
}

// ---------------------------------------------------------------------------
// The stored aerial perspective and its reconstruction per frame

/** Rust's f32::max / f32::min: NaN-safe (the number wins over NaN). */
const nanMax = (a, b) => (Number.isNaN(a) ? b : Number.isNaN(b) ? a : Math.max(a, b));
const nanMin = (a, b) => (Number.isNaN(a) ? b : Number.isNaN(b) ? a : Math.min(a, b));

/**
 * One direction's nodes 0..n-1 per channel from its stored term sums at nodes 1..n-1,
 * f = scale g(sum), into out[o..o + 3n): node 0 is 0, values clamp to [0, 1] and never
 * decrease along the nodes (aerial/model.rs `monotone_nodes`, f32).
 */
function monotoneNodes(out, o, stored, so, scale, n, transform) {
  out[o] = out[o + 1] = out[o + 2] = 0;
  for (let c = 0; c < 3; c++) {
    let running = 0;
    for (let j = 0; j < n - 1; j++) {
      const k = so + j * 3 + c;
      const x = applyTransform(transform, stored[k], scale[k]);
      running = nanMax(running, nanMin(x, 1));
      out[o + (j + 1) * 3 + c] = running;
    }
  }
}

/** The aerial perspective of a model: its grid, factors, transmittance grid and per-row sky SH. */
export class AerialModel {
  constructor(axes, terms, s, t, columnScale, transform, transmittance, skySh) {
    this.axes = axes;
    this.terms = terms;
    /** [altitude][sun][term], f32 (q8 terms decoded). */
    this.s = s;
    /** [term][elevation][azimuth][node 1..n-1][channel]. */
    this.t = t;
    /** [elevation][azimuth][node 1..n-1][channel]: f = column_scale g(Σ_k s_k t_k). */
    this.columnScale = columnScale;
    /** g of f = column_scale g(sum): 'gamma' (max(sum, 0)^2.4) or 'linear'. */
    this.transform = transform;
    /** The transmittance on its own grid (TransmittanceModel). */
    this.transmittance = transmittance;
    /** The sky's order-2 SH per row with the sun at bearing 0, [altitude][sun][coefficient][channel]. */
    this.skySh = skySh;
  }

  /**
   * One frame's volume at a viewpoint (aerial/model.rs `volume_into`): f = clamp(column_scale
   * g(Σ_k s_k t_k), 0, 1) (g this.transform) with s_k blended over the sky's rows (f32; Axes.fractionRowWeights:
   * linear in altitude, cubic in the sun), node 0 = 0, a running
   * maximum along the nodes and 1 at the last node of rays that do not meet the ground; the
   * transmittance volume at the viewpoint altitude; each elevation row's ray length. `sky` the model's Axes, radii in m, sun elevation in rad.
   */
  volume(sky, bottom_m, top_m, altitude_m, sun_rad) {
    const a = this.axes;
    const nd = a.distanceCount;
    const directionsCount = a.elevationCount * a.azimuthCount;
    const rows = sky.fractionRowWeights(altitude_m, sun_rad);
    const fraction = this._fraction(rows, sky.groundFractionRowWeights(altitude_m, sun_rad, this.groundRowPower) ?? rows);
    const nodes = Float64Array.from({ length: nd }, (_, q) => a.nodeFraction(q));
    const slope = new Float32Array(fraction.length);
    for (let d = 0; d < directionsCount; d++) nodeSlopes(nodes, fraction, d * nd * 3, slope);
    const h = sky.clampAltitude(altitude_m);
    const transmittance = this.transmittance.volume(sky, bottom_m, top_m, h);
    const directions = a.directions(sky);
    const r = bottom_m + h;
    const rowLength_m = new Float64Array(a.elevationCount);
    for (let j = 0; j < a.elevationCount; j++) {
      rowLength_m[j] = airLength_m(bottom_m, top_m, r, Math.sin(directions.elevation_rad(j, h)));
    }
    const sun = Number.isNaN(sun_rad) ? sky.sunMin_rad : Math.min(Math.max(sun_rad, sky.sunMin_rad), sky.sunMax_rad);
    return new AerialVolume({ axes: a, directions, altitude_m: h, sun_rad: sun, bottom_m, top_m, fraction, slope, transmittance, rowLength_m });
  }

  /**
   * The power of the upper altitude row's weight for a low eye's ground rows: 1/γ of the
   * transform (aerial/model.rs `ground_row_power`).
   */
  get groundRowPower() {
    return this.transform === 'gamma' ? 1 / 2.4 : 1;
  }

  /**
   * The fraction volume alone for the row weights `weights`, and `groundWeights` for the
   * elevation rows that meet the ground (the first half of the columns, rows [elevation] first)
   * (aerial/model.rs `fraction_into`): [elevation][azimuth][node][channel], f32.
   */
  _fraction(weights, groundWeights) {
    const a = this.axes;
    const L = this.terms;
    const blended = (w) => {
      const coefficients = new Float32Array(L);
      for (const [row, wr] of w) {
        const w32 = f32(wr);
        for (let k = 0; k < L; k++) coefficients[k] = f32(coefficients[k] + f32(w32 * this.s[row * L + k]));
      }
      return coefficients;
    };
    const [sky, ground] = [blended(weights), blended(groundWeights)];
    const cols = a.columns;
    const half = (a.elevationCount / 2) * a.azimuthCount * a.storedNodes * 3;
    const sums = new Float32Array(cols);
    addTerms(sums, 0, half, ground, this.t, cols);
    addTerms(sums, half, cols, sky, this.t, cols);
    const nd = a.distanceCount;
    const stored = a.storedNodes;
    const directionsCount = a.elevationCount * a.azimuthCount;
    const fraction = new Float32Array(directionsCount * nd * 3);
    for (let d = 0; d < directionsCount; d++) monotoneNodes(fraction, d * nd * 3, sums, d * stored * 3, this.columnScale, nd, this.transform);
    for (let j = 0; j < a.elevationCount; j++) {
      if (a.meetsGround(j)) continue;
      for (let i = 0; i < a.azimuthCount; i++) fraction.fill(1, ((j * a.azimuthCount + i) * nd + nd - 1) * 3, ((j * a.azimuthCount + i) * nd + nd) * 3);
    }
    return fraction;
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
 * [elevation][azimuth][node 0..n-1][channel] in [0, 1], the transmittance volume at the
 * viewpoint altitude (TransmittanceVolume), each elevation row's ray length through the air
 * (from above the atmosphere, after the vacuum before it). Reuse it for
 * every query of the frame.
 */
export class AerialVolume {
  constructor({ axes, directions, altitude_m, sun_rad, bottom_m, top_m, fraction, slope, transmittance, rowLength_m }) {
    this.axes = axes;
    /** The direction axes (the sky's mappings with the aerial grid's counts). */
    this.directions = directions;
    /** The viewpoint, clamped to the model's axes. */
    this.altitude_m = altitude_m;
    this.sun_rad = sun_rad;
    this.bottom_m = bottom_m;
    this.top_m = top_m;
    this.fraction = fraction;
    /** df/dx at each node (the same layout; x the fraction of the row's ray): the monotone cubic's slopes. */
    this.slope = slope;
    this.transmittance = transmittance;
    this.rowLength_m = rowLength_m;
  }

  /**
   * Fraction of the sky's radiance scattered in (per XYZ channel), and transmittance (per
   * linear-sRGB channel), over the first `distance_m` of the view ray at a relative azimuth
   * and elevation (rad): bilinear over the direction grid; each elevation row read at its
   * rowFraction of its ray (a ground row seen from a ground pixel at d / D of the pixel's
   * own ray, any other row at d / D_j), in its node cell (nodeCoord(x)), with the monotone
   * cubic between its nodes; T from the transmittance volume. A positive distance of at least the pixel's own ray length D(e) is the
   * whole ray (fraction exactly 1); 0 is the eye. Distance NaN or <= 0 -> 0; NaN angles -> 0
   * (aerial/model.rs `segment`). Returns [fraction, transmittance].
   */
  segment(azimuth_rad, elevation_rad, distance_m) {
    const a = this.axes;
    const dirs = this.directions;
    const az = Number.isFinite(azimuth_rad) ? azimuth_rad : 0;
    const el = Number.isFinite(elevation_rad) ? elevation_rad : 0;
    const d = distance_m > 0 ? distance_m : 0;
    const r = this.bottom_m + this.altitude_m;
    // The distance into the air (d itself inside the atmosphere).
    const entry = distanceIntoTop_m(this.top_m, r, Math.sin(el)) ?? 0;
    const dAir = d > entry ? d - entry : 0;
    const [whole, groundPixel] = viewRayLength_m(this.bottom_m, this.top_m, r, Math.sin(el));
    const pixelAir_m = Math.max(whole - entry, 0);
    const [i, fi] = cell(dirs.azimuthCoord(az), a.azimuthCount);
    const [j, fj] = cell(dirs.elevationCoord(el, this.altitude_m), a.elevationCount);
    const nd = a.distanceCount;
    const fraction = [0, 0, 0];
    for (const [row, wr] of [[j, 1 - fj], [j + 1, fj]]) {
      const x = dAir > 0 ? rowFraction(a.meetsGround(row), groundPixel, Math.min(dAir, pixelAir_m), pixelAir_m, this.rowLength_m[row]) : 0;
      const [k] = cell(a.nodeCoord(x), nd);
      // The monotone cubic in distance between the cell's two nodes (aerial/model.rs `segment`).
      const lo = a.nodeFraction(k);
      const hi = a.nodeFraction(k + 1);
      const t = Math.min(Math.max((x - lo) / (hi - lo), 0), 1);
      const at = (col, n, c) => ((row * a.azimuthCount + col) * nd + n) * 3 + c;
      for (let c = 0; c < 3; c++) {
        const along = (col) => {
          const [i0, i1] = [at(col, k, c), at(col, k + 1, c)];
          return hermite(this.fraction[i0], this.fraction[i1], this.slope[i0], this.slope[i1], hi - lo, t);
        };
        const f = (1 - fi) * along(i) + fi * along(i + 1);
        fraction[c] = f32(fraction[c] + f32(wr * f));
      }
    }
    // (A zero-length segment is the eye even on the ground, where the ray's length is 0.)
    return [d > 0 && d >= whole ? [1, 1, 1] : fraction, this.transmittance.transmittance(el, d)];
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
// The transmittance on its own grid (aerial/transmittance.rs)

/** Counts of the transmittance grid (its altitudes the sky's mapping and range). */
export class TransmittanceAxes {
  constructor({ altitudeCount, rowCount, distanceCount }) {
    this.altitudeCount = altitudeCount;
    this.rowCount = rowCount;
    this.distanceCount = distanceCount;
  }

  /** Checks counts; an error reason or null. */
  validate() {
    for (const [name, n] of [
      ['transmittance altitude count', this.altitudeCount],
      ['transmittance row count', this.rowCount],
      ['transmittance distance count', this.distanceCount],
    ]) {
      if (!(n >= 2 && n <= 256)) return `invalid ${name}: ${n} is outside 2..=256`;
    }
    if (this.rowCount % 2 !== 0) {
      return `invalid transmittance row count: ${this.rowCount} must be even (the horizon lies between the two middle rows)`;
    }
    return null;
  }

  /** The sky's axes with this grid's altitude count (its altitudeCoord is the grid's). */
  altitudes(sky) {
    return Object.assign(Object.create(Object.getPrototypeOf(sky)), sky, { altitudeCount: this.altitudeCount });
  }

  /** Whether row j looks below the horizon. */
  meetsGround(j) {
    return j < this.rowCount / 2;
  }

  get storedNodes() {
    return this.distanceCount - 1;
  }

  /** Shape of the stored optical depths: [altitude][row][node 1..n-1][channel]. */
  get shape() {
    return [this.altitudeCount, this.rowCount, this.storedNodes, 3];
  }

  /** Fraction of the row's ray at node q: u^1.5 (sky rows), 1 - (1 - u)^1.5 (ground rows). */
  nodeFraction(ground, q) {
    const u = q / (this.distanceCount - 1);
    return ground ? 1 - (1 - u) ** POWER : u ** POWER;
  }

  /** Fractional node coordinate of the fraction x of the row's ray (x clamped to [0, 1], NaN -> 0). */
  nodeCoord(ground, x) {
    const v = Number.isNaN(x) ? 0 : Math.min(Math.max(x, 0), 1);
    return (ground ? 1 - (1 - v) ** (1 / POWER) : v ** (1 / POWER)) * (this.distanceCount - 1);
  }

  /** Direction cosine of row j seen from the viewpoint of `g` (rowGeometry): the ray-length mapping. */
  rowMu(j, g) {
    const f = j / (this.rowCount - 1);
    const ground = f < 0.5;
    const x = Math.abs(2 * f - 1) ** POWER;
    const [dMin, dMax] = rowRange(g, ground);
    if (ground && dMax - dMin < 1) return Math.sin(g.horizon_rad - (g.horizon_rad + Math.PI / 2) * x);
    const d = dMax - x * (dMax - dMin);
    if (d <= 0) return ground ? -1 : 1;
    const mu = ground ? -(g.rho * g.rho + d * d) / (2 * g.r * d) : (g.bigH * g.bigH - g.rho * g.rho - d * d) / (2 * g.r * d);
    return Math.min(Math.max(mu, -1), 1);
  }

  /** Fractional row coordinate of a view direction of cosine mu (the inverse of rowMu). */
  rowCoord(mu, g) {
    const [length, ground] = viewRayLength_m(g.bottom_m, g.top_m, g.r, mu);
    const [dMin, dMax] = rowRange(g, ground);
    const x = ground && dMax - dMin < 1
      ? (g.horizon_rad - Math.asin(Math.min(Math.max(mu, -1), 1))) / (g.horizon_rad + Math.PI / 2)
      : (dMax - length) / (dMax - dMin);
    const s = 0.5 * Math.min(Math.max(x, 0), 1) ** (1 / POWER);
    const f = ground ? 0.5 - s : 0.5 + s;
    return Math.min(Math.max(f, 0), 1) * (this.rowCount - 1);
  }
}

/** The viewpoint's geometry for the row mapping (aerial/transmittance.rs `RowGeometry`). */
export function rowGeometry(bottom_m, top_m, altitude_m) {
  const r = bottom_m + Math.max(altitude_m, 0);
  return {
    bottom_m,
    top_m,
    r,
    rho: Math.sqrt(Math.max(r * r - bottom_m * bottom_m, 0)),
    bigH: Math.sqrt(Math.max(top_m * top_m - bottom_m * bottom_m, 0)),
    horizon_rad: -Math.acos(Math.min(bottom_m / r, 1)),
  };
}

/** (d_min, d_max) of the ray lengths of ground rows or sky rows. */
function rowRange(g, ground) {
  return ground ? [g.r - g.bottom_m, g.rho] : [g.top_m - g.r, g.rho + g.bigH];
}

/**
 * The monotone cubic's slope at node i (Fritsch & Butland; aerial/cubic.rs `butland_slope`)
 * from the nodes x and the secants of their values, secant[k] = (y[k+1] - y[k]) / (x[k+1] -
 * x[k]) (0 where the nodes coincide).
 */
function butlandSlope(x, secant, i) {
  const n = x.length;
  if (i === 0) return secant[0];
  if (i === n - 1) return secant[n - 2];
  const d0 = secant[i - 1];
  const d1 = secant[i];
  if (d0 * d1 <= 0) return 0;
  const h0 = x[i] - x[i - 1];
  const h1 = x[i + 1] - x[i];
  return (3 * (h0 + h1)) / ((2 * h1 + h0) / d0 + (h1 + 2 * h0) / d1);
}

/** The cubic Hermite interpolant on [x0, x0 + h] at t in [0, 1]. */
function hermite(y0, y1, m0, m1, h, t) {
  const [t2, t3] = [t * t, t * t * t];
  return (2 * t3 - 3 * t2 + 1) * y0 + (t3 - 2 * t2 + t) * h * m0 + (-2 * t3 + 3 * t2) * y1 + (t3 - t2) * h * m1;
}

/**
 * The slopes of `values` ([node][3 channels] from `offset`, at the node positions `x`) into
 * `out` at the same offset (aerial/cubic.rs `node_slopes_into`).
 */
function nodeSlopes(x, values, offset, out) {
  const n = x.length;
  const secant = new Float64Array(n - 1);
  for (let c = 0; c < 3; c++) {
    for (let k = 0; k + 1 < n; k++) {
      const h = x[k + 1] - x[k];
      secant[k] = h > 0 ? (values[offset + (k + 1) * 3 + c] - values[offset + k * 3 + c]) / h : 0;
    }
    for (let q = 0; q < n; q++) out[offset + q * 3 + c] = butlandSlope(x, secant, q);
  }
}

/** The fraction of a row's ray at which a segment of length d (<= the pixel's ray) is read (aerial/transmittance.rs `row_fraction`). */
function rowFraction(groundRow, groundPixel, d, pixel_m, row_m) {
  if (groundRow && groundPixel) return pixel_m > 0 ? Math.min(d / pixel_m, 1) : 1;
  return row_m > 0 ? Math.min(d / row_m, 1) : 1;
}

/** The header's "aerial.transmittance" (aerial/model.rs `read_transmittance_header`); its depth still to read. */
function readTransmittanceHeader(h, makeError) {
  const t = isObject(h) ? h.transmittance : undefined;
  if (t === undefined) {
    throw makeError("aerial.transmittance is missing: the model's aerial perspective predates the transmittance grid (its aerial_optical_depth block is no longer read); compress its table again");
  }
  const count = (key) => {
    const v = isObject(t) ? t[key] : undefined;
    if (!(Number.isInteger(v) && v >= 0 && v <= 4096)) throw makeError(`aerial.transmittance.${key} must be a count in 0..=4096`);
    return v;
  };
  const axes = new TransmittanceAxes({ altitudeCount: count('altitude_count'), rowCount: count('row_count'), distanceCount: count('distance_count') });
  const why = axes.validate();
  if (why) throw makeError(why);
  for (const [key, want] of [['row_mapping', ROW_MAPPING], ['distance_mapping', NODE_MAPPING]]) {
    const got = typeof t[key] === 'string' ? t[key] : null;
    if (got !== want) throw makeError(`aerial.transmittance.${key} ${got === null ? 'None' : `Some(${JSON.stringify(got)})`} is not "${want}"`);
  }
  const rows = t.xyz_to_rgb;
  const ok = Array.isArray(rows) && rows.length === 3 && rows.every((r) => Array.isArray(r) && r.length === 3 && r.every((v) => typeof v === 'number'));
  if (!ok) throw makeError('aerial.transmittance.xyz_to_rgb must be 3 rows of 3 numbers');
  return new TransmittanceModel(axes, rows.map((r) => [...r]), null);
}

/** The stored transmittance (aerial/transmittance.rs `TransmittanceModel`). */
export class TransmittanceModel {
  constructor(axes, xyzToRgb, depth) {
    this.axes = axes;
    /** A of T_rgb = clamp(A T_xyz, 0, 1), rows. */
    this.xyzToRgb = xyzToRgb;
    /** τ per XYZ channel, [altitude][row][node 1..n-1][channel]. */
    this.depth = depth;
  }

  /** What a reader refuses (aerial/transmittance.rs `check`): an error reason or null. */
  check() {
    const len = this.axes.shape.reduce((a, b) => a * b, 1);
    if (this.depth.length === 0 || this.depth.length % len !== 0) {
      return `aerial_transmittance_depth holds ${this.depth.length} values, not a multiple of its shape [${this.axes.shape.join(', ')}]'s ${len}`;
    }
    const i = this.depth.findIndex((v) => !(v >= 0 && v <= MAX_OPTICAL_DEPTH));
    if (i >= 0) return `aerial_transmittance_depth entry ${i} is ${this.depth[i]} (outside 0..=${MAX_OPTICAL_DEPTH})`;
    for (let c = 0; c < 3; c++) {
      const row = this.xyzToRgb[c];
      if (row.some((v) => !Number.isFinite(v) || Math.abs(v) > 16)) return `aerial.transmittance.xyz_to_rgb row ${c} holds a value that is not finite or beyond ±16`;
      const sum = row[0] + row[1] + row[2];
      if (Math.abs(sum - 1) > 1e-6) return `aerial.transmittance.xyz_to_rgb row ${c} sums to ${sum}, not 1 (a clear segment must transmit everything)`;
    }
    return null;
  }

  /**
   * One frame's volume (aerial/transmittance.rs `volume_into`): per row the nodes linear in the
   * altitude coordinate (f32), node 0 = 0, clamped with a running maximum, their slopes, and
   * the rows' lengths. `altitude_m` already clamped to the sky's axes.
   */
  volume(sky, bottom_m, top_m, altitude_m) {
    const a = this.axes;
    const [nd, stored] = [a.distanceCount, a.storedNodes];
    const h = sky.clampAltitude(altitude_m);
    const [ia, fa] = cell(a.altitudes(sky).altitudeCoord(h), a.altitudeCount);
    const fa32 = f32(fa);
    const slab = a.rowCount * stored * 3;
    const [lower, upper] = [ia * slab, (ia + 1) * slab];
    const g = rowGeometry(bottom_m, top_m, h);
    const depth = new Float32Array(a.rowCount * nd * 3);
    const slope = new Float32Array(a.rowCount * nd * 3);
    const rowLength_m = new Float64Array(a.rowCount);
    const x = new Float64Array(nd);
    for (let j = 0; j < a.rowCount; j++) {
      const ground = a.meetsGround(j);
      for (let q = 0; q < nd; q++) x[q] = a.nodeFraction(ground, q);
      for (let c = 0; c < 3; c++) {
        let running = 0;
        for (let q = 1; q < nd; q++) {
          const k = (j * stored + q - 1) * 3 + c;
          const lo = this.depth[lower + k];
          const blended = f32(lo + f32(fa32 * f32(this.depth[upper + k] - lo)));
          running = nanMax(running, nanMin(blended, MAX_OPTICAL_DEPTH));
          depth[(j * nd + q) * 3 + c] = running;
        }
      }
      nodeSlopes(x, depth, j * nd * 3, slope);
      rowLength_m[j] = viewRayLength_m(bottom_m, top_m, g.r, a.rowMu(j, g))[0];
    }
    return new TransmittanceVolume({ axes: a, xyzToRgb: this.xyzToRgb, geometry: g, depth, slope, rowLength_m });
  }
}

/** One frame's transmittance (aerial/transmittance.rs `TransmittanceVolume`). */
export class TransmittanceVolume {
  constructor({ axes, xyzToRgb, geometry, depth, slope, rowLength_m }) {
    this.axes = axes;
    this.xyzToRgb = xyzToRgb;
    this.geometry = geometry;
    /** [row][node 0..n-1][channel], non-decreasing, node 0 = 0. */
    this.depth = depth;
    /** [row][node][channel]: dτ/dx at the node. */
    this.slope = slope;
    this.rowLength_m = rowLength_m;
  }

  /** τ per XYZ channel of the first distance_m of the view ray at elevation_rad (aerial/transmittance.rs `depth_xyz`). */
  depthXyz(elevation_rad, distance_m) {
    const a = this.axes;
    const g = this.geometry;
    const mu = Math.sin(elevation_rad);
    const [pixel_m, groundPixel] = viewRayLength_m(g.bottom_m, g.top_m, g.r, mu);
    const d = distance_m > 0 ? Math.min(distance_m, pixel_m) : 0;
    const out = [0, 0, 0];
    if (!(d > 0)) return out;
    const nd = a.distanceCount;
    const [j, fj] = cell(a.rowCoord(mu, g), a.rowCount);
    for (const [row, wr] of [[j, 1 - fj], [j + 1, fj]]) {
      const ground = a.meetsGround(row);
      const x = rowFraction(ground, groundPixel, d, pixel_m, this.rowLength_m[row]);
      const [k] = cell(a.nodeCoord(ground, x), nd);
      const [x0, x1] = [a.nodeFraction(ground, k), a.nodeFraction(ground, k + 1)];
      const t = Math.min(Math.max((x - x0) / (x1 - x0), 0), 1);
      for (let c = 0; c < 3; c++) {
        const [i0, i1] = [(row * nd + k) * 3 + c, (row * nd + k + 1) * 3 + c];
        out[c] += wr * hermite(this.depth[i0], this.depth[i1], this.slope[i0], this.slope[i1], x1 - x0, t);
      }
    }
    return out;
  }

  /** T_rgb = clamp(A exp(-τ_xyz), 0, 1), f32; exactly 1 for an empty segment (aerial/transmittance.rs `transmittance`). */
  transmittance(elevation_rad, distance_m) {
    const tau = this.depthXyz(elevation_rad, distance_m);
    if (tau.every((v) => v === 0)) return [1, 1, 1];
    const t = tau.map((v) => Math.exp(-v));
    return this.xyzToRgb.map((row) => f32(Math.min(Math.max(row[0] * t[0] + row[1] * t[1] + row[2] * t[2], 0), 1)));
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
