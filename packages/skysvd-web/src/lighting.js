// lighting.js — the light the sky casts: irradiance on a surface and order-2 spherical
// harmonics, crates/skysvd-runtime/src/lighting.rs (the reference; conformance vectors check
// this copy). Both integrate a sky map's bilinear interpolant over the whole sphere by
// sub-cells of exact solid angle, mirrored about the sun's vertical plane; the sun disc is
// excluded.
// World frame x east, y north, z up; the sun at bearing sun_azimuth_rad.


/**
 * Real SH basis of order <= 2 at a unit direction (x, y, z), order Y00, Y1-1, Y10, Y11, Y2-2,
 * Y2-1, Y20, Y21, Y22 (Sloan): 0.282095; 0.488603 (y, z, x); 1.092548 xy, 1.092548 yz,
 * 0.315392 (3z^2 - 1), 1.092548 xz, 0.546274 (x^2 - y^2).
 */
export function sh9Basis([x, y, z]) {
  return [
    0.2820947917738781,
    0.4886025119029199 * y,
    0.4886025119029199 * z,
    0.4886025119029199 * x,
    1.0925484305920793 * x * y,
    1.0925484305920793 * y * z,
    0.3153915652525201 * (3 * z * z - 1),
    1.0925484305920793 * x * z,
    0.5462742152960396 * (x * x - y * y),
  ];
}

const SH_BAND = [Math.PI, (2 * Math.PI) / 3, (2 * Math.PI) / 3, (2 * Math.PI) / 3, Math.PI / 4, Math.PI / 4, Math.PI / 4, Math.PI / 4, Math.PI / 4];

/**
 * Irradiance (W m^-2) on a surface of normal n (any length: it is normalised; zero or
 * non-finite gives zeros) from radiance SH coefficients: E(n) = sum A_l L_lm Y_lm(n), A0 = pi,
 * A1 = 2 pi / 3, A2 = pi / 4 (Ramamoorthi & Hanrahan), >= 0 (lighting.rs `sh9_irradiance`).
 */
export function sh9Irradiance(coefficients, normal) {
  const n = unit(normal);
  if (!n) return [0, 0, 0];
  const y = sh9Basis(n);
  const e = [0, 0, 0];
  for (let k = 0; k < 9; k++) for (let c = 0; c < 3; c++) e[c] += SH_BAND[k] * coefficients[k][c] * y[k];
  return e.map((v) => Math.max(v, 0));
}

/** n / |n|, scaled by its largest component first (no finite normal overflows); null for a zero or non-finite normal (lighting.rs `unit`). */
function unit(n) {
  const m = Math.max(Math.abs(n[0]), Math.abs(n[1]), Math.abs(n[2]));
  if (!(Number.isFinite(m) && m > 0)) return null;
  const v = n.map((x) => x / m);
  const len = Math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  return v.map((x) => x / len);
}

/**
 * Visits the quadrature samples of the sphere (lighting.rs `for_each_sample`): each cell
 * between four texels is split into 3 x 2 (row x column) sub-cells in map coordinates, each
 * sampled at its centre by the map's bilinear lookup and weighted by its exact solid angle
 * |sin e1 - sin e0| (theta1 - theta0); every sample is used twice, mirrored about the sun's
 * vertical plane (weights sum to 4 pi). Calls f(direction, solid angle, [r, g, b]).
 */
function forEachSample(map, sunAzimuth_rad, f) {
  const SUB_ROWS = 3;
  const SUB_COLUMNS = 2;
  const a = map._axes;
  const h = map.altitude_m;
  const sunAz = Number.isFinite(sunAzimuth_rad) ? sunAzimuth_rad : 0;
  const rows = (a.elevationCount - 1) * SUB_ROWS;
  const columns = (a.azimuthCount - 1) * SUB_COLUMNS;
  const columnData = [];
  for (let c = 0; c < columns; c++) {
    const x = (c + 0.5) / SUB_COLUMNS;
    const theta = a.azimuthAtCoord(x);
    const span = a.azimuthAtCoord((c + 1) / SUB_COLUMNS) - a.azimuthAtCoord(c / SUB_COLUMNS);
    columnData.push([x, span, Math.sin(sunAz + theta), Math.cos(sunAz + theta), Math.sin(sunAz - theta), Math.cos(sunAz - theta)]);
  }
  for (let r = 0; r < rows; r++) {
    const e = (k) => a.elevationAtCoord(k / SUB_ROWS, h);
    const band = Math.abs(Math.sin(e(r + 1)) - Math.sin(e(r)));
    const ec = e(r + 0.5);
    const se = Math.sin(ec);
    const ce = Math.cos(ec);
    const y = (r + 0.5) / SUB_ROWS;
    for (const [x, span, s1, c1, s2, c2] of columnData) {
      const l = ec > map.space_rad ? [0, 0, 0] : map.lookup(x, y);
      const w = band * span;
      f([ce * s1, ce * c1, se], w, l);
      f([ce * s2, ce * c2, se], w, l);
    }
  }
}

/**
 * Sky irradiance on a surface of world normal `normal` (any length), W m^-2 per channel:
 * E(n) = integral of L(w) max(0, n.w) dw over the sphere; a zero or non-finite normal gives zeros.
 */
export function mapIrradiance(map, normal, sunAzimuth_rad) {
  const n = unit(normal);
  if (!n) return [0, 0, 0];
  const e = [0, 0, 0];
  forEachSample(map, sunAzimuth_rad, (d, w, l) => {
    const cos = n[0] * d[0] + n[1] * d[1] + n[2] * d[2];
    if (cos > 0) for (let c = 0; c < 3; c++) e[c] += l[c] * cos * w;
  });
  return e;
}

/** Order-2 SH coefficients L_lm = integral of L(w) Y_lm(w) dw (world frame): 9 x [r, g, b]. */
export function mapSh9(map, sunAzimuth_rad) {
  const sh = Array.from({ length: 9 }, () => [0, 0, 0]);
  forEachSample(map, sunAzimuth_rad, (d, w, l) => {
    const y = sh9Basis(d);
    for (let m = 0; m < 9; m++) for (let c = 0; c < 3; c++) sh[m][c] += l[c] * y[m] * w;
  });
  return sh;
}
