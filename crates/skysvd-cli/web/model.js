// model.js — parser and CPU-side evaluation of `.skysvd` models (format version 1).
//
// Pure ES module with no DOM access, so the Node tests can import it directly.
//
// File layout (little-endian):
//   0..8    ASCII magic "SKYSVDMD"
//   8..12   u32 version (= 1)
//   12..16  u32 header_bytes (UTF-8 JSON, space padded so that 16 + header_bytes % 16 == 0)
//   ...     data blocks at the offsets given in the header (multiples of 16)
//   n-4..n  u32 CRC-32 (IEEE / zlib) of bytes [0, n-4)

export const MAGIC = 'SKYSVDMD';
export const FORMAT_VERSION = 1;

/** A readable, user-facing model error. */
export class ModelError extends Error {
  constructor(message) {
    super(message);
    this.name = 'ModelError';
  }
}

// ---------------------------------------------------------------------------
// CRC-32 (IEEE 802.3 / zlib polynomial 0xEDB88320, reflected)

let CRC_TABLE = null;
function crcTable() {
  if (CRC_TABLE) return CRC_TABLE;
  CRC_TABLE = new Uint32Array(256);
  for (let n = 0; n < 256; n++) {
    let c = n;
    for (let k = 0; k < 8; k++) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
    CRC_TABLE[n] = c >>> 0;
  }
  return CRC_TABLE;
}

/** CRC-32 of bytes[start, end). Returns an unsigned 32-bit number. */
export function crc32(bytes, start = 0, end = bytes.length) {
  const t = crcTable();
  let c = 0xffffffff;
  for (let i = start; i < end; i++) c = t[(c ^ bytes[i]) & 0xff] ^ (c >>> 8);
  return (c ^ 0xffffffff) >>> 0;
}

// ---------------------------------------------------------------------------
// IEEE half floats

let HALF_TABLE = null;
/** Float32Array(65536) mapping every half bit pattern to its value. */
export function halfTable() {
  if (HALF_TABLE) return HALF_TABLE;
  HALF_TABLE = new Float32Array(65536);
  for (let h = 0; h < 65536; h++) {
    const s = h & 0x8000 ? -1 : 1;
    const e = (h >> 10) & 0x1f;
    const m = h & 0x3ff;
    let v;
    if (e === 0) v = s * m * 2 ** -24;
    else if (e === 31) v = m ? NaN : s * Infinity;
    else v = s * (1 + m / 1024) * 2 ** (e - 15);
    HALF_TABLE[h] = v;
  }
  return HALF_TABLE;
}

export function halfToFloat(h) {
  return halfTable()[h & 0xffff];
}

/** Round-to-nearest-even float -> half bit pattern (used by the test fixture). */
export function floatToHalf(v) {
  const f32 = new Float32Array(1);
  const u32 = new Uint32Array(f32.buffer);
  f32[0] = v;
  const x = u32[0];
  const sign = (x >>> 16) & 0x8000;
  const exp = (x >>> 23) & 0xff;
  let mant = x & 0x7fffff;
  if (exp === 0xff) return sign | 0x7c00 | (mant ? 0x200 : 0);
  let e = exp - 127 + 15;
  if (e >= 31) return sign | 0x7c00;
  if (e <= 0) {
    if (e < -10) return sign;
    mant |= 0x800000;
    const shift = 14 - e;
    let h = mant >>> shift;
    const rem = mant & ((1 << shift) - 1);
    const half = 1 << (shift - 1);
    if (rem > half || (rem === half && (h & 1))) h++;
    return sign | h;
  }
  let h = (e << 10) | (mant >>> 13);
  const rem = mant & 0x1fff;
  if (rem > 0x1000 || (rem === 0x1000 && (h & 1))) h++;
  return sign | h;
}

// ---------------------------------------------------------------------------
// Axis mappings (index coordinate x in [0, count-1], f = x / (count-1))

const DEG = Math.PI / 180;

const ALTITUDE_MAPPINGS = ['quadratic', 'linear'];
const SUN_MAPPINGS = ['asinh', 'linear'];
/** Scale of the asinh sun-elevation mapping, degrees (docs/formats.md). */
const SUN_MAPPING_SCALE_DEG = 20;
const sunMapping = (deg) => Math.asinh(deg / SUN_MAPPING_SCALE_DEG);
const AZIMUTH_MAPPINGS = ['quadratic'];
const ELEVATION_MAPPINGS = ['horizon-sqrt'];

function clamp(x, lo, hi) {
  return x < lo ? lo : x > hi ? hi : x;
}

/** Fractional index coordinate of an altitude (metres) on the altitude axis, clamped. */
export function altitudeCoord(axis, h) {
  if (axis.count <= 1) return 0;
  let u = (h - axis.min_m) / (axis.max_m - axis.min_m);
  u = clamp(u, 0, 1);
  const f = axis.mapping === 'quadratic' ? Math.sqrt(u) : u;
  return f * (axis.count - 1);
}

/** Altitude (metres) of grid index i. */
export function altitudeAt(axis, i) {
  if (axis.count <= 1) return axis.min_m;
  const f = i / (axis.count - 1);
  return axis.min_m + (axis.max_m - axis.min_m) * (axis.mapping === 'quadratic' ? f * f : f);
}

/** Fractional index coordinate of a sun elevation (degrees), clamped. */
export function sunElevationCoord(axis, elDeg) {
  if (axis.count <= 1) return 0;
  let f;
  if (axis.mapping === 'asinh') {
    const a = sunMapping(axis.min_deg);
    const b = sunMapping(axis.max_deg);
    f = (sunMapping(clamp(elDeg, -90, 90)) - a) / (b - a);
  } else {
    f = (elDeg - axis.min_deg) / (axis.max_deg - axis.min_deg);
  }
  return clamp(f, 0, 1) * (axis.count - 1);
}

/** Sun elevation (degrees) of grid index i. */
export function sunElevationAt(axis, i) {
  if (axis.count <= 1) return axis.min_deg;
  const f = i / (axis.count - 1);
  if (axis.mapping === 'asinh') {
    const a = sunMapping(axis.min_deg);
    const b = sunMapping(axis.max_deg);
    return clamp(SUN_MAPPING_SCALE_DEG * Math.sinh(a + (b - a) * f), -90, 90);
  }
  return axis.min_deg + (axis.max_deg - axis.min_deg) * f;
}

/** Horizon elevation (radians, <= 0) seen from altitude h above a sphere of radius R. */
export function horizonElevation(R, h) {
  return -Math.acos(R / (R + Math.max(h, 0)));
}

/** Sky-map azimuth: f in [0,1] -> relative azimuth |theta| in [0, pi]. */
export function azimuthFromF(f) {
  return (Math.PI * (f + f * f)) / 2;
}
/** Relative azimuth (any angle, folded into [0, pi] by the mirror symmetry) -> f in [0,1]. */
export function azimuthToF(theta) {
  const a = ((theta % (2 * Math.PI)) + 2 * Math.PI) % (2 * Math.PI);
  const folded = a > Math.PI ? 2 * Math.PI - a : a;
  return (-1 + Math.sqrt(1 + (8 * clamp(folded, 0, Math.PI)) / Math.PI)) / 2;
}
/** Sky-map elevation: f in [0,1] -> elevation (radians) for horizon elevation delta. */
export function elevationFromF(f, delta) {
  if (f >= 0.5) {
    const q = (f - 0.5) / 0.5;
    return delta + (Math.PI / 2 - delta) * q * q;
  }
  const q = (0.5 - f) / 0.5;
  return delta - (delta + Math.PI / 2) * q * q;
}
/** Elevation (radians) -> f in [0,1] for horizon elevation delta. */
export function elevationToF(el, delta) {
  if (el >= delta) return 0.5 + 0.5 * Math.sqrt(clamp((el - delta) / (Math.PI / 2 - delta), 0, 1));
  return 0.5 - 0.5 * Math.sqrt(clamp((delta - el) / (delta + Math.PI / 2), 0, 1));
}

/** Bilinear helper: index coordinate x on an axis of `count` points -> [i0, i1, w]. */
export function lerpIndex(x, count) {
  if (count <= 1) return [0, 0, 0];
  const xc = clamp(x, 0, count - 1);
  let i0 = Math.floor(xc);
  if (i0 >= count - 1) i0 = count - 2;
  return [i0, i0 + 1, xc - i0];
}

// ---------------------------------------------------------------------------
// Parsing and validation

const DTYPE_SIZE = { u8: 1, f16: 2, f32: 4 };

function isFiniteNumber(x) {
  return typeof x === 'number' && Number.isFinite(x);
}
function isCount(x, min = 1) {
  return Number.isInteger(x) && x >= min && x <= 1 << 20;
}

function readBlock(view, spec, name) {
  const n = spec.shape.reduce((a, b) => a * b, 1);
  const out = new Float32Array(n);
  let raw = null;
  if (spec.dtype === 'f32') {
    for (let i = 0; i < n; i++) out[i] = view.getFloat32(spec.offset + 4 * i, true);
  } else if (spec.dtype === 'u8') {
    for (let i = 0; i < n; i++) out[i] = view.getUint8(spec.offset + i);
  } else {
    raw = new Uint16Array(n);
    const tab = halfTable();
    for (let i = 0; i < n; i++) {
      const h = view.getUint16(spec.offset + 2 * i, true);
      raw[i] = h;
      out[i] = tab[h];
    }
  }
  for (let i = 0; i < n; i++) {
    if (!Number.isFinite(out[i])) {
      throw new ModelError(`block "${name}" contains a non-finite value (${out[i]}) at element ${i}`);
    }
  }
  return { data: out, raw };
}

/**
 * Parse and validate a `.skysvd` model.
 * @param {ArrayBuffer|Uint8Array} input
 * @returns the model object (see the end of this function); throws ModelError.
 */
export function parseModel(input) {
  const bytes = input instanceof Uint8Array ? input : new Uint8Array(input);
  const n = bytes.length;
  if (n < 16 + 4) {
    throw new ModelError(`file is too short to be a skysvd model (${n} bytes)`);
  }
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  let magic = '';
  for (let i = 0; i < 8; i++) magic += String.fromCharCode(bytes[i]);
  if (magic !== MAGIC) {
    throw new ModelError(`not a skysvd model: bad magic ${JSON.stringify(magic)} (expected "${MAGIC}")`);
  }
  const version = view.getUint32(8, true);
  if (version !== FORMAT_VERSION) {
    throw new ModelError(`unsupported model format version ${version} (this viewer reads version ${FORMAT_VERSION})`);
  }
  const headerBytes = view.getUint32(12, true);
  if (16 + headerBytes + 4 > n) {
    throw new ModelError(`file is truncated: header claims ${headerBytes} bytes but the file has ${n} bytes`);
  }
  const stored = view.getUint32(n - 4, true);
  const computed = crc32(bytes, 0, n - 4);
  if (stored !== computed) {
    throw new ModelError(
      `checksum mismatch — the file is corrupt or truncated (stored CRC-32 0x${stored.toString(16).padStart(8, '0')}, ` +
        `computed 0x${computed.toString(16).padStart(8, '0')})`,
    );
  }
  let header;
  try {
    const text = new TextDecoder('utf-8', { fatal: true }).decode(bytes.subarray(16, 16 + headerBytes));
    header = JSON.parse(text);
  } catch (e) {
    throw new ModelError(`header is not valid UTF-8 JSON: ${e.message}`);
  }
  if (!header || typeof header !== 'object' || Array.isArray(header)) throw new ModelError('header JSON is not an object');
  if (header.format !== 'skysvd-model') throw new ModelError(`header "format" is ${JSON.stringify(header.format)}, expected "skysvd-model"`);
  if (header.version !== FORMAT_VERSION) throw new ModelError(`header "version" is ${JSON.stringify(header.version)}, expected ${FORMAT_VERSION}`);

  const need = (cond, msg) => {
    if (!cond) throw new ModelError(`invalid header: ${msg}`);
  };
  const ch = header.channels;
  need(Array.isArray(ch) && ch.length === 3 && ch[0] === 'r' && ch[1] === 'g' && ch[2] === 'b', 'channels must be ["r","g","b"]');
  const planet = header.planet || {};
  need(isFiniteNumber(planet.bottom_radius_m) && planet.bottom_radius_m > 0, 'planet.bottom_radius_m must be a positive number');
  need(isFiniteNumber(planet.top_radius_m) && planet.top_radius_m > planet.bottom_radius_m, 'planet.top_radius_m must exceed bottom_radius_m');

  const alt = header.altitude || {};
  need(isCount(alt.count), 'altitude.count must be a positive integer');
  need(isFiniteNumber(alt.min_m) && isFiniteNumber(alt.max_m) && (alt.max_m > alt.min_m || alt.count === 1), 'altitude.min_m/max_m must be numbers with max > min');
  need(ALTITUDE_MAPPINGS.includes(alt.mapping), `altitude.mapping ${JSON.stringify(alt.mapping)} is not supported (${ALTITUDE_MAPPINGS.join(', ')})`);

  const sun = header.sun_elevation || {};
  need(isCount(sun.count), 'sun_elevation.count must be a positive integer');
  need(isFiniteNumber(sun.min_deg) && isFiniteNumber(sun.max_deg) && (sun.max_deg > sun.min_deg || sun.count === 1), 'sun_elevation.min_deg/max_deg must be numbers with max > min');
  need(sun.min_deg >= -90 && sun.max_deg <= 90, 'sun_elevation range must lie within [-90, 90] degrees');
  need(SUN_MAPPINGS.includes(sun.mapping), `sun_elevation.mapping ${JSON.stringify(sun.mapping)} is not supported (${SUN_MAPPINGS.join(', ')})`);

  const sm = header.sky_map || {};
  need(isCount(sm.azimuth_count, 2) && isCount(sm.elevation_count, 2), 'sky_map.azimuth_count/elevation_count must be integers >= 2');
  need(AZIMUTH_MAPPINGS.includes(sm.azimuth_mapping), `sky_map.azimuth_mapping ${JSON.stringify(sm.azimuth_mapping)} is not supported`);
  need(ELEVATION_MAPPINGS.includes(sm.elevation_mapping), `sky_map.elevation_mapping ${JSON.stringify(sm.elevation_mapping)} is not supported`);

  const sd = header.sun || {};
  need(isFiniteNumber(sd.angular_radius_rad) && sd.angular_radius_rad > 0 && sd.angular_radius_rad < 0.5, 'sun.angular_radius_rad must be a small positive number');
  need(isFiniteNumber(sd.limb_darkening_u) && sd.limb_darkening_u >= 0 && sd.limb_darkening_u <= 1, 'sun.limb_darkening_u must lie in [0, 1]');
  need(Array.isArray(sd.toa_irradiance_rgb) && sd.toa_irradiance_rgb.length === 3 && sd.toa_irradiance_rgb.every((v) => isFiniteNumber(v) && v >= 0), 'sun.toa_irradiance_rgb must be three non-negative numbers');

  const L = header.terms;
  need(isCount(L), 'terms must be a positive integer');
  // How the term sum becomes radiance (docs/formats.md): linear, log (exp) or gamma (^2.4).
  const transform = header.transform === undefined ? 'linear' : header.transform;
  need(['linear', 'log', 'gamma'].includes(transform), `transform ${JSON.stringify(header.transform)} is not linear, log or gamma`);
  need(L <= 1024, 'terms must not exceed 1024');

  // q8 (docs/formats.md): the first float_terms terms as floats, the rest 8-bit codes.
  const precision = header.precision;
  need(['q8', 'f16', 'f32'].includes(precision), `precision ${JSON.stringify(precision)} is not q8, f16 or f32`);
  const F = precision === 'q8' ? Math.min(4, L) : L;
  need(header.float_terms === undefined || header.float_terms === F, `float_terms ${JSON.stringify(header.float_terms)} should be ${F} for ${precision}`);
  const Q = L - F;

  const A = alt.count;
  const S = sun.count;
  const E = sm.elevation_count;
  const Z = sm.azimuth_count;
  const expected = {
    row_scale: [A, S],
    s: [A, S, F],
    t: [F, E, Z, 3],
    column_scale: [E, Z, 3],
    sun_transmittance: [A, S, 3],
  };
  if (Q > 0) {
    expected.s_q8 = [A, S, Q];
    expected.t_q8 = [Q, E, Z, 3];
    expected.q8_codes = [Q, 4];
  }
  const blocks = header.blocks;
  need(blocks && typeof blocks === 'object', 'blocks missing');
  const dataStart = 16 + headerBytes;
  const dataEnd = n - 4;
  const ranges = [];
  for (const [name, shape] of Object.entries(expected)) {
    const b = blocks[name];
    need(b && typeof b === 'object', `block "${name}" missing`);
    need(b.dtype in DTYPE_SIZE, `block "${name}" has unsupported dtype ${JSON.stringify(b.dtype)}`);
    need(Array.isArray(b.shape) && b.shape.length === shape.length && b.shape.every((v, i) => v === shape[i]),
      `block "${name}" has shape ${JSON.stringify(b.shape)}, expected ${JSON.stringify(shape)}`);
    const count = shape.reduce((x, y) => x * y, 1);
    need(b.bytes === count * DTYPE_SIZE[b.dtype], `block "${name}" is ${b.bytes} bytes, expected ${count * DTYPE_SIZE[b.dtype]}`);
    need(Number.isInteger(b.offset) && b.offset % 16 === 0, `block "${name}" offset ${b.offset} is not a multiple of 16`);
    if (b.offset < dataStart || b.offset + b.bytes > dataEnd) {
      throw new ModelError(`file is truncated or inconsistent: block "${name}" spans bytes ${b.offset}..${b.offset + b.bytes} but data lies in ${dataStart}..${dataEnd}`);
    }
    ranges.push([b.offset, b.offset + b.bytes, name]);
  }
  ranges.sort((a, b) => a[0] - b[0]);
  for (let i = 1; i < ranges.length; i++) {
    need(ranges[i][0] >= ranges[i - 1][1], `blocks "${ranges[i - 1][2]}" and "${ranges[i][2]}" overlap`);
  }

  const rowScale = readBlock(view, blocks.row_scale, 'row_scale').data;
  for (let i = 0; i < rowScale.length; i++) {
    if (rowScale[i] < 0) throw new ModelError(`block "row_scale" has a negative value at element ${i}`);
  }
  let sBlk = readBlock(view, blocks.s, 's');
  let tBlk = readBlock(view, blocks.t, 't');
  if (Q > 0) {
    // Decode value = offset + step * code per term and merge with the float terms.
    const codes = readBlock(view, blocks.q8_codes, 'q8_codes').data;
    const sq = readBlock(view, blocks.s_q8, 's_q8').data;
    const tq = readBlock(view, blocks.t_q8, 't_q8').data;
    const rows = A * S;
    const cols = E * Z * 3;
    const s = new Float32Array(rows * L);
    for (let r = 0; r < rows; r++) {
      for (let k = 0; k < F; k++) s[r * L + k] = sBlk.data[r * F + k];
      for (let q = 0; q < Q; q++) s[r * L + F + q] = codes[4 * q] + codes[4 * q + 1] * sq[r * Q + q];
    }
    const t = new Float32Array(L * cols);
    t.set(tBlk.data);
    for (let q = 0; q < Q; q++) {
      const [offset, step] = [codes[4 * q + 2], codes[4 * q + 3]];
      for (let c = 0; c < cols; c++) t[(F + q) * cols + c] = offset + step * tq[q * cols + c];
    }
    sBlk = { data: s, raw: null };
    tBlk = { data: t, raw: null };
  }
  const columnScale = readBlock(view, blocks.column_scale, 'column_scale').data;
  const sunT = readBlock(view, blocks.sun_transmittance, 'sun_transmittance').data;

  // log(row_scale) for geometric interpolation; zero rows get a tiny floor.
  const logRowScale = new Float64Array(rowScale.length);
  for (let i = 0; i < rowScale.length; i++) logRowScale[i] = Math.log(Math.max(rowScale[i], 1e-30));

  return {
    header,
    byteLength: n,
    A, S, L, E, Z,
    altitudeAxis: alt,
    sunAxis: sun,
    bottomRadius: planet.bottom_radius_m,
    topRadius: planet.top_radius_m,
    sun: {
      angularRadius: sd.angular_radius_rad,
      limbU: sd.limb_darkening_u,
      toa: sd.toa_irradiance_rgb.slice(),
    },
    rowScale,
    logRowScale,
    s: sBlk.data,
    t: tBlk.data,
    tHalf: tBlk.raw, // Uint16Array of half bit patterns when dtype is f16, else null
    transform,
    columnScale,
    sunTransmittance: sunT,
  };
}

// ---------------------------------------------------------------------------
// Interpolation at the current (altitude, sun elevation)

/**
 * Bilinear interpolation of s_k (linear), row_scale (geometric) and the sun transmittance
 * (linear) at altitude h (m) and sun elevation (deg). `out` (optional) is reused.
 */
export function interpolate(model, h, sunElDeg, out) {
  const { A, S, L } = model;
  const [a0, a1, wa] = lerpIndex(altitudeCoord(model.altitudeAxis, h), A);
  const [s0, s1, ws] = lerpIndex(sunElevationCoord(model.sunAxis, sunElDeg), S);
  const w00 = (1 - wa) * (1 - ws);
  const w01 = (1 - wa) * ws;
  const w10 = wa * (1 - ws);
  const w11 = wa * ws;
  const r00 = a0 * S + s0;
  const r01 = a0 * S + s1;
  const r10 = a1 * S + s0;
  const r11 = a1 * S + s1;
  const res = out || { s: new Float32Array(L), rowScale: 0, sunTransmittance: [0, 0, 0] };
  const sv = model.s;
  for (let k = 0; k < L; k++) {
    res.s[k] = w00 * sv[r00 * L + k] + w01 * sv[r01 * L + k] + w10 * sv[r10 * L + k] + w11 * sv[r11 * L + k];
  }
  const lr = model.logRowScale;
  res.rowScale = Math.exp(w00 * lr[r00] + w01 * lr[r01] + w10 * lr[r10] + w11 * lr[r11]);
  const st = model.sunTransmittance;
  for (let c = 0; c < 3; c++) {
    res.sunTransmittance[c] = w00 * st[r00 * 3 + c] + w01 * st[r01 * 3 + c] + w10 * st[r10 * 3 + c] + w11 * st[r11 * 3 + c];
  }
  res.weights = { a0, a1, wa, s0, s1, ws };
  return res;
}

/** Reconstruct one sky-map texel (row e, column z) from interpolated coefficients. */
/** The model's transform of a term sum into (scaled) radiance; see docs/formats.md. */
const TRANSFORMS = {
  linear: (x) => x,
  log: (x) => Math.exp(x),
  gamma: (x) => Math.pow(Math.max(x, 0), 2.4),
};

export function skyMapTexel(model, interp, e, z, out = [0, 0, 0]) {
  const { L, E, Z } = model;
  const t = model.t;
  const base = (e * Z + z) * 3;
  let r = 0, g = 0, b = 0;
  for (let k = 0; k < L; k++) {
    const sk = interp.s[k];
    const o = k * E * Z * 3 + base;
    r += sk * t[o];
    g += sk * t[o + 1];
    b += sk * t[o + 2];
  }
  const cs = model.columnScale;
  const rs = interp.rowScale;
  const f = TRANSFORMS[model.transform];
  out[0] = rs * cs[base] * f(r);
  out[1] = rs * cs[base + 1] * f(g);
  out[2] = rs * cs[base + 2] * f(b);
  return out;
}

/**
 * CPU radiance in a direction (relative azimuth to the sun in radians, elevation in radians),
 * using exactly the viewer's sky-map lookup (bilinear, texel centres, horizon-side clamping).
 */
export function radianceAt(model, interp, h, relAz, el) {
  const { E, Z } = model;
  const delta = horizonElevation(model.bottomRadius, h);
  const xz = azimuthToF(relAz) * (Z - 1);
  let xe = elevationToF(el, delta) * (E - 1);
  const mid = 0.5 * (E - 1);
  xe = el >= delta ? Math.max(xe, Math.ceil(mid)) : Math.min(xe, Math.floor(mid));
  const [z0, z1, wz] = lerpIndex(xz, Z);
  const [e0, e1, we] = lerpIndex(xe, E);
  const out = [0, 0, 0];
  const tmp = [0, 0, 0];
  const acc = (e, z, w) => {
    skyMapTexel(model, interp, e, z, tmp);
    out[0] += w * tmp[0];
    out[1] += w * tmp[1];
    out[2] += w * tmp[2];
  };
  acc(e0, z0, (1 - we) * (1 - wz));
  acc(e0, z1, (1 - we) * wz);
  acc(e1, z0, we * (1 - wz));
  acc(e1, z1, we * wz);
  return out;
}

/** Luminance-weight of an rgb radiance (cd/m^2 = 683 * this). */
export function luminanceWeight(rgb) {
  return 0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2];
}

/**
 * Auto-exposure key: 98th percentile of the luminance weight over a few dozen sky-map
 * texels above the horizon (8 azimuth columns x 6 elevation rows).
 */
export function skyPercentile(model, interp, p = 0.98) {
  const { E, Z } = model;
  const firstAbove = Math.ceil(0.5 * (E - 1));
  const rows = [];
  const nRows = 6;
  for (let i = 0; i < nRows; i++) {
    rows.push(Math.min(E - 1, Math.round(firstAbove + ((E - 1 - firstAbove) * i) / (nRows - 1))));
  }
  const cols = [];
  const nCols = 8;
  for (let i = 0; i < nCols; i++) cols.push(Math.round(((Z - 1) * i) / (nCols - 1)));
  const ys = [];
  const tmp = [0, 0, 0];
  for (const e of rows) for (const z of cols) ys.push(Math.max(0, luminanceWeight(skyMapTexel(model, interp, e, z, tmp))));
  ys.sort((a, b) => a - b);
  const idx = Math.min(ys.length - 1, Math.max(0, Math.round(p * (ys.length - 1))));
  return ys[idx];
}

/** Sun disc centre radiance (rgb) for an interpolated sun transmittance. */
export function sunCentreRadiance(model, transmittance) {
  const r = model.sun.angularRadius;
  const u = model.sun.limbU;
  const k = 1 / (Math.PI * r * r * (1 - u / 3));
  return [0, 1, 2].map((c) => Math.max(0, transmittance[c]) * model.sun.toa[c] * k);
}
