// axes.js — the axes of a model and their mappings: crates/skysvd-runtime/src/axes.rs, line
// for line (the Rust runtime is the reference; conformance vectors check this copy).
//
// Every axis maps an index coordinate x in [0, n - 1] (f = x / (n - 1)) to a value; samples
// sit at integer x. Radians inside; the public API (model.js) takes degrees.
//   altitude "quadratic":      h = h_min + (h_max - h_min) f^2
//   sun elevation "asinh":     asinh(phi / 20 deg) uniform in f
//   sky-map azimuth "quadratic": relative azimuth theta = pi (f + f^2) / 2 over [0, pi]
//   sky-map elevation "horizon-sqrt": horizon delta(h) = -acos(R / (R + h)) at f = 1/2;
//     above it phi = delta + (pi/2 - delta)(2f - 1)^2, below phi = delta - (delta + pi/2)(1 - 2f)^2

const PI = Math.PI;
const HALF_PI = Math.PI / 2;

/** Scale of the sun-elevation mapping, rad (20 deg). */
export const SUN_MAPPING_SCALE_RAD = (20 * PI) / 180;

const sunMapping = (rad) => Math.asinh(rad / SUN_MAPPING_SCALE_RAD);
const clamp = (x, lo, hi) => (x < lo ? lo : x > hi ? hi : x);

/** Cell of a fractional coordinate: [index, weight of the next sample] (axes.rs `cell`). */
export function cell(coord, count) {
  if (count < 2) return [0, 0];
  const c = clamp(coord, 0, count - 1);
  const i = Math.min(Math.floor(c), count - 2);
  return [i, c - i];
}

/** Euclidean remainder, as Rust's f64::rem_euclid (result in [0, m)). */
function remEuclid(x, m) {
  const r = x % m;
  return r < 0 ? r + m : r;
}

/** The axes of a model (TableAxes): counts, ranges in metres and radians, planet radius. */
export class Axes {
  constructor({ altitudeCount, altitudeMin_m, altitudeMax_m, sunCount, sunMin_rad, sunMax_rad, azimuthCount, elevationCount, bottomRadius_m }) {
    this.altitudeCount = altitudeCount;
    this.altitudeMin_m = altitudeMin_m;
    this.altitudeMax_m = altitudeMax_m;
    this.sunCount = sunCount;
    this.sunMin_rad = sunMin_rad;
    this.sunMax_rad = sunMax_rad;
    this.azimuthCount = azimuthCount;
    this.elevationCount = elevationCount;
    this.bottomRadius_m = bottomRadius_m;
  }

  /** Sky-map texels (rows x columns). */
  get directions() {
    return this.azimuthCount * this.elevationCount;
  }

  /** Altitude clamped to the axis (NaN -> the minimum). */
  clampAltitude(altitude_m) {
    return Number.isNaN(altitude_m) ? this.altitudeMin_m : clamp(altitude_m, this.altitudeMin_m, this.altitudeMax_m);
  }

  /** Sun elevation clamped to the axis (NaN -> the minimum), rad. */
  clampSun(sun_rad) {
    return Number.isNaN(sun_rad) ? this.sunMin_rad : clamp(sun_rad, this.sunMin_rad, this.sunMax_rad);
  }

  /** Fractional altitude index: sqrt((h - min) / (max - min)) (n - 1), clamped. */
  altitudeCoord(altitude_m) {
    const f = clamp((altitude_m - this.altitudeMin_m) / (this.altitudeMax_m - this.altitudeMin_m), 0, 1);
    return Math.sqrt(f) * (this.altitudeCount - 1);
  }

  /** Altitude of grid index i, m. */
  altitude_m(i) {
    const f = i / (this.altitudeCount - 1);
    return this.altitudeMin_m + (this.altitudeMax_m - this.altitudeMin_m) * f * f;
  }

  /** Fractional sun-elevation index: (asinh(phi/s) - asinh(min/s)) / (asinh(max/s) - asinh(min/s)) (n - 1). */
  sunCoord(sun_rad) {
    const a = sunMapping(this.sunMin_rad);
    const b = sunMapping(this.sunMax_rad);
    return clamp((sunMapping(sun_rad) - a) / (b - a), 0, 1) * (this.sunCount - 1);
  }

  /** Sun elevation of grid index i, rad. */
  sun_rad(i) {
    const f = i / (this.sunCount - 1);
    const a = sunMapping(this.sunMin_rad);
    const b = sunMapping(this.sunMax_rad);
    return clamp(SUN_MAPPING_SCALE_RAD * Math.sinh(a + (b - a) * f), -HALF_PI, HALF_PI);
  }

  /** Bilinear weights over the (altitude, sun) rows: [[row, weight] x 4] (axes.rs `row_weights`). */
  rowWeights(altitude_m, sun_rad) {
    const e = this.clampSun(sun_rad);
    const [ia, fa] = cell(this.altitudeCoord(this.clampAltitude(altitude_m)), this.altitudeCount);
    const [is, fs] = cell(this.sunCoord(e), this.sunCount);
    const n = this.sunCount;
    return [
      [ia * n + is, (1 - fa) * (1 - fs)],
      [ia * n + is + 1, (1 - fa) * fs],
      [(ia + 1) * n + is, fa * (1 - fs)],
      [(ia + 1) * n + is + 1, fa * fs],
    ];
  }

  /**
   * The aerial fraction's weights over the (altitude, sun) rows: linear in altitude, the
   * Catmull-Rom cubic through the four sun rows around the sun (an end row standing in for a
   * missing neighbour): [[row, weight] x 8] (axes.rs `fraction_row_weights`).
   */
  fractionRowWeights(altitude_m, sun_rad) {
    const [ia, fa] = cell(this.altitudeCoord(this.clampAltitude(altitude_m)), this.altitudeCount);
    return this._sunCubicWeights(ia, fa, sun_rad);
  }

  /**
   * For an eye below the first altitude row of a ground-level axis (altitudeMin_m = 0): the
   * fraction's weights for the elevation rows that meet the ground, the upper row's
   * (h / h1)^power (1/γ of the fraction's transform); null elsewhere (axes.rs
   * `ground_fraction_row_weights`).
   */
  groundFractionRowWeights(altitude_m, sun_rad, power) {
    const h = this.clampAltitude(altitude_m);
    const [ia, fa] = cell(this.altitudeCoord(h), this.altitudeCount);
    if (ia !== 0 || this.altitudeMin_m !== 0 || !(fa > 0)) return null;
    return this._sunCubicWeights(0, clamp(h / this.altitude_m(1), 0, 1) ** power, sun_rad);
  }

  /** Weights linear over the altitude cell (ia, fa), Catmull-Rom over the sun's four rows. */
  _sunCubicWeights(ia, fa, sun_rad) {
    const e = this.clampSun(sun_rad);
    const [is, t] = cell(this.sunCoord(e), this.sunCount);
    const n = this.sunCount;
    const [t2, t3] = [t * t, t * t * t];
    const sun = [
      [Math.max(is - 1, 0), (-t3 + 2 * t2 - t) / 2],
      [is, (3 * t3 - 5 * t2 + 2) / 2],
      [is + 1, (-3 * t3 + 4 * t2 + t) / 2],
      [Math.min(is + 2, n - 1), (t3 - t2) / 2],
    ];
    const out = [];
    for (const [a, wa] of [[ia, 1 - fa], [ia + 1, fa]]) for (const [s, ws] of sun) out.push([a * n + s, wa * ws]);
    return out;
  }

  /** Relative azimuth of sky-map column i, rad in [0, pi]: pi (f + f^2) / 2. */
  azimuth_rad(i) {
    return this.azimuthAtCoord(i);
  }

  /** Relative azimuth at a fractional column, rad: pi (f + f^2) / 2, f = column / (n - 1). */
  azimuthAtCoord(column) {
    const f = column / (this.azimuthCount - 1);
    return PI * (f + f * f) * 0.5;
  }

  /** Fractional column of a relative azimuth (any angle, folded into [0, pi]): f = (sqrt(1 + 8 theta/pi) - 1) / 2. */
  azimuthCoord(azimuth_rad) {
    const a = remEuclid(azimuth_rad, 2 * PI);
    const theta = a > PI ? 2 * PI - a : a;
    const f = (-1 + Math.sqrt(1 + (8 * theta) / PI)) * 0.5;
    return clamp(f, 0, 1) * (this.azimuthCount - 1);
  }

  /** Elevation of the geometric horizon seen from an altitude, rad (<= 0): -acos(R / (R + h)). */
  horizon_rad(altitude_m) {
    const R = this.bottomRadius_m;
    return -Math.acos(Math.min(R / (R + Math.max(altitude_m, 0)), 1));
  }

  /** Elevation of sky-map row j seen from an altitude, rad. */
  elevation_rad(j, altitude_m) {
    return this.elevationAtCoord(j, altitude_m);
  }

  /** Elevation at a fractional row seen from an altitude, rad (the "horizon-sqrt" mapping). */
  elevationAtCoord(row, altitude_m) {
    const f = row / (this.elevationCount - 1);
    const delta = this.horizon_rad(altitude_m);
    if (f >= 0.5) return delta + (HALF_PI - delta) * (2 * f - 1) ** 2;
    return delta - (delta + HALF_PI) * (1 - 2 * f) ** 2;
  }

  /** Fractional row of an elevation seen from an altitude: f = 1/2 +- sqrt(|e - delta| / span) / 2. */
  elevationCoord(elevation_rad, altitude_m) {
    const delta = this.horizon_rad(altitude_m);
    const e = clamp(elevation_rad, -HALF_PI, HALF_PI);
    const f = e >= delta
      ? 0.5 + 0.5 * Math.sqrt((e - delta) / (HALF_PI - delta))
      : 0.5 - 0.5 * Math.sqrt((delta - e) / (delta + HALF_PI));
    return clamp(f, 0, 1) * (this.elevationCount - 1);
  }

  /** Checks counts and ranges (axes.rs `validate`); returns an error reason or null. */
  validate() {
    for (const [name, n] of [
      ['altitude count', this.altitudeCount],
      ['sun elevation count', this.sunCount],
      ['sky-map azimuth count', this.azimuthCount],
      ['sky-map elevation count', this.elevationCount],
    ]) {
      if (!(n >= 2 && n <= 4096)) return `invalid ${name}: ${n} is outside 2..=4096`;
    }
    if (this.elevationCount % 2 !== 0) {
      return `invalid sky-map elevation count: ${this.elevationCount} must be even (the horizon lies between the two middle rows)`;
    }
    const { altitudeMin_m: h0, altitudeMax_m: h1 } = this;
    if (!(Number.isFinite(h0) && Number.isFinite(h1) && h0 >= 0 && h1 > h0)) {
      return `invalid altitude range: ${h0}..${h1} m must satisfy 0 <= min < max`;
    }
    const { sunMin_rad: lo, sunMax_rad: hi } = this;
    if (!(Number.isFinite(lo) && Number.isFinite(hi) && lo >= -HALF_PI && hi <= HALF_PI + 1e-12 && hi > lo)) {
      return `invalid sun elevation range: ${(lo * 180) / PI}°..${(hi * 180) / PI}° must satisfy -90 <= min < max <= 90`;
    }
    if (!(Number.isFinite(this.bottomRadius_m) && this.bottomRadius_m > 0)) {
      return `invalid planet radius: ${this.bottomRadius_m} m`;
    }
    return null;
  }
}

/** Unit direction of a bearing and an elevation (rad), world frame x east, y north, z up. */
export function direction(azimuth_rad, elevation_rad) {
  const ce = Math.cos(elevation_rad);
  return [ce * Math.sin(azimuth_rad), ce * Math.cos(azimuth_rad), Math.sin(elevation_rad)];
}
