// model.js — the `.skysvd` reader and the CPU runtime: crates/skysvd-runtime/src/{container,
// header,model}.rs. The Rust runtime is the reference: this copy accepts exactly the files it
// accepts, and its answers are checked against the conformance vectors (`skysvd conformance`).
// Pure ES module without DOM access (runs in Node and in browsers).
//
// File layout (little-endian, docs/formats.md):
//   0..8    magic "SKYSVDMD"          8..12  u32 version (1; 2 column groups; 3 a family; 4 coded)
//   12..16  u32 header length H        16..16+H  UTF-8 JSON header, space padded
//   ...     data blocks at the offsets the header lists
//   n-4..n  u32 CRC-32 (IEEE, as zlib) of bytes [0, n-4)
//
// Version 2 splits the sky map's elevation rows into contiguous bands ("groups", header
// "groups": [{first_row, rows, terms}]), each with its own factors g{i}_s, g{i}_t, ... over its
// rows; version 1 is one group of every row with the unprefixed blocks s, t, ... Both are read
// into the same groups, so everything after the reader has one code path. Version 4 has
// version 2's groups, condition axes optional, and blocks that may be deflated ("codec").
// The optional aerial perspective (header "aerial", blocks aerial_*) is read by aerial.js.
//
// Public angles are degrees (the names say so); inside, radians as in the Rust runtime.

import { Axes, cell } from './axes.js';
import { displayCode, exposureFromEv100, skyPercentile, EXPOSURE_PERCENTILE } from './display.js';
import { mapIrradiance, mapSh9, sh9Irradiance } from './lighting.js';
import { AerialModel, readAerial, spaceElevation_rad, SurfaceLight } from './aerial.js';
import { CONDITION_NAMES, blendRows, gridWeights, readConditionGrid, readConditions, resolveConditions } from './conditions.js';
import { addTerms, pow24 } from './transform.js';
import { inflateRaw, InflateError } from './inflate.js';

export const MAGIC = 'SKYSVDMD';
/** The newest format version this reader reads (it reads every version from 1). */
export const FORMAT_VERSION = 4;
/** The version of a model family (condition axes) whose blocks are stored as they are. */
export const FAMILY_VERSION = 3;
/** The version of a model whose blocks may be deflated (model.rs `CODED_VERSION`). */
export const CODED_VERSION = 4;
/** Terms a q8 model keeps as f16 floats (model.rs `Q8_LEAD_TERMS`). */
export const Q8_LEAD_TERMS = 4;
/** Highest viewpoint altitude a model may have, m (the runtime's geometry::VIEWPOINT_ALTITUDE_MAX_M). */
export const VIEWPOINT_ALTITUDE_MAX_M = 1e6;

const DEG = Math.PI / 180;

/** A model that cannot be read: the message names what is wrong. */
export class ModelError extends Error {
  constructor(message) {
    super(message);
    this.name = 'ModelError';
  }
}

// ---------------------------------------------------------------------------
// CRC-32 (IEEE 802.3 / zlib, reflected polynomial 0xEDB88320)

let CRC_TABLE = null;
/** CRC-32 of bytes[start, end), an unsigned 32-bit number. */
export function crc32(bytes, start = 0, end = bytes.length) {
  if (!CRC_TABLE) {
    CRC_TABLE = new Uint32Array(256);
    for (let n = 0; n < 256; n++) {
      let c = n;
      for (let k = 0; k < 8; k++) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
      CRC_TABLE[n] = c >>> 0;
    }
  }
  const t = CRC_TABLE;
  let c = 0xffffffff;
  for (let i = start; i < end; i++) c = t[(c ^ bytes[i]) & 0xff] ^ (c >>> 8);
  return (c ^ 0xffffffff) >>> 0;
}

// ---------------------------------------------------------------------------
// IEEE half floats

let HALF_TABLE = null;
/** Value of a half-float bit pattern (exact: every half is an f32). */
export function halfToFloat(h) {
  if (!HALF_TABLE) {
    HALF_TABLE = new Float32Array(65536);
    for (let b = 0; b < 65536; b++) {
      const s = b & 0x8000 ? -1 : 1;
      const e = (b >> 10) & 0x1f;
      const m = b & 0x3ff;
      HALF_TABLE[b] = e === 0 ? s * m * 2 ** -24 : e === 31 ? (m ? NaN : s * Infinity) : s * (1 + m / 1024) * 2 ** (e - 15);
    }
  }
  return HALF_TABLE[h & 0xffff];
}

/** Round-to-nearest-even float -> half bit pattern (for writing test models). */
export function floatToHalf(v) {
  const u32 = new Uint32Array(new Float32Array([v]).buffer);
  const x = u32[0];
  const sign = (x >>> 16) & 0x8000;
  const exp = (x >>> 23) & 0xff;
  let mant = x & 0x7fffff;
  if (exp === 0xff) return sign | 0x7c00 | (mant ? 0x200 : 0);
  const e = exp - 127 + 15;
  if (e >= 31) return sign | 0x7c00;
  if (e <= 0) {
    if (e < -10) return sign;
    mant |= 0x800000;
    const shift = 14 - e;
    let h = mant >>> shift;
    const rem = mant & ((1 << shift) - 1);
    const half = 1 << (shift - 1);
    if (rem > half || (rem === half && h & 1)) h++;
    return sign | h;
  }
  let h = (e << 10) | (mant >>> 13);
  const rem = mant & 0x1fff;
  if (rem > 0x1000 || (rem === 0x1000 && h & 1)) h++;
  return sign | h;
}

// ---------------------------------------------------------------------------
// Container (container.rs `Container::decode`, `block`)

const isObject = (v) => v !== null && typeof v === 'object' && !Array.isArray(v);
/** serde_json's as_f64: any JSON number. */
const asF64 = (v) => (typeof v === 'number' ? v : undefined);
/** serde_json's as_u64: a non-negative integer. */
const asU64 = (v) => (Number.isInteger(v) && v >= 0 ? v : undefined);
const ELEMENT_BYTES = { u8: 1, f16: 2, f32: 4 };

/**
 * Every block's [name, start, end] from a header, sorted by (start, end) (container.rs
 * `block_extents`); an error for a 'blocks' that is not an object, or a block without a
 * numeric offset and byte count.
 */
function blockExtents(header) {
  if (!('blocks' in header)) return [];
  const blocks = header.blocks;
  if (!isObject(blocks)) throw new ModelError("the header's 'blocks' is not an object");
  const extents = [];
  for (const [name, b] of Object.entries(blocks)) {
    const number = (key) => {
      const v = isObject(b) ? asU64(b[key]) : undefined;
      if (v === undefined) throw new ModelError(`block '${name}' lacks a byte count '${key}'`);
      return v;
    };
    const offset = number('offset');
    const len = number('bytes');
    if (offset + len > Number.MAX_SAFE_INTEGER) throw new ModelError(`block '${name}' ends beyond any file`);
    extents.push([name, offset, offset + len]);
  }
  // Stable, as Rust's sort_by_key.
  return extents.map((e, i) => [e, i]).sort((a, b) => a[0][1] - b[0][1] || a[0][2] - b[0][2] || a[1] - b[1]).map((x) => x[0]);
}

// Coded blocks (container.rs `Deflate`): chunks along `chunk_axis` (absent: one chunk), each
// raw DEFLATE of the chunk's byte planes after differences along `delta_axes`.

/** container.rs MAX_INFLATE_RATIO and its floor. */
const MAX_INFLATE_RATIO = 64;
const MIN_INFLATE_ALLOWANCE = 16 << 20;

/** container.rs `Deflate::from_header`: { chunkAxis, deltaAxes, sizes }, or an Error naming what is wrong. */
function readCodec(codec, shape, len) {
  const name = isObject(codec) && typeof codec.name === 'string' ? codec.name : '';
  if (name !== 'deflate') throw new Error(`codec '${name}' is not 'deflate'`);
  const axis = (v, key) => {
    const a = asU64(v);
    if (a === undefined || a >= shape.length) throw new Error(`codec.${key} ${JSON.stringify(v)} is not an axis of its shape [${shape.join(', ')}]`);
    return a;
  };
  const chunkAxis = 'chunk_axis' in codec ? axis(codec.chunk_axis, 'chunk_axis') : null;
  if (!Array.isArray(codec.delta_axes)) throw new Error("codec lacks a list 'delta_axes'");
  const deltaAxes = [];
  for (const v of codec.delta_axes) {
    const a = axis(v, 'delta_axes');
    if (a === chunkAxis || deltaAxes.includes(a)) {
      throw new Error(`codec.delta_axes ${JSON.stringify(codec.delta_axes)} repeat an axis or name the chunk axis`);
    }
    deltaAxes.push(a);
  }
  const count = chunkAxis === null ? 1 : shape[chunkAxis];
  const sizes = Array.isArray(codec.chunks) ? codec.chunks.map(asU64).filter((v) => v !== undefined) : [];
  if (sizes.length !== count) throw new Error(`codec.chunks lists ${sizes.length} chunks, its shape [${shape.join(', ')}] needs ${count}`);
  if (sizes.reduce((a, n) => a + n, 0) !== len) throw new Error(`codec.chunks do not add up to its ${len} stored bytes`);
  return { chunkAxis, deltaAxes, sizes };
}

/** container.rs `Deflate::decode`: the block's `needed` bytes from its stored chunks. */
function decodeChunks({ chunkAxis, deltaAxes, sizes }, stored, shape, elem, needed) {
  const prod = (a) => a.reduce((p, n) => p * n, 1);
  const [outer, count, inner] = chunkAxis === null
    ? [1, 1, prod(shape) * elem]
    : [prod(shape.slice(0, chunkAxis)), shape[chunkAxis], prod(shape.slice(chunkAxis + 1)) * elem];
  const chunkBytes = outer * inner;
  const n = chunkBytes / elem;
  const steps = deltaAxes.map((axis) => {
    let stride = 1;
    for (let j = axis + 1; j < shape.length; j++) if (j !== chunkAxis) stride *= shape[j];
    return [stride, shape[axis]];
  });
  const out = new Uint8Array(needed);
  const chunk = new Uint8Array(chunkBytes);
  const view = new DataView(chunk.buffer);
  const get = elem === 1 ? (x) => chunk[x] : elem === 2 ? (x) => view.getUint16(2 * x, true) : (x) => view.getUint32(4 * x, true);
  const set = elem === 1 ? (x, v) => { chunk[x] = v & 0xff; } : elem === 2 ? (x, v) => view.setUint16(2 * x, v & 0xffff, true) : (x, v) => view.setUint32(4 * x, v >>> 0, true);
  let start = 0;
  sizes.forEach((size, i) => {
    let planes;
    try {
      planes = inflateRaw(stored.subarray(start, start + size), chunkBytes);
    } catch (e) {
      if (!(e instanceof InflateError)) throw e;
      if (e.kind === 'long') throw new Error(`chunk ${i} inflates to more than the ${chunkBytes} bytes its shape needs`);
      if (e.kind === 'short') throw new Error(`chunk ${i} inflates to ${e.message}, its shape needs ${chunkBytes}`);
      throw new Error(`chunk ${i} is not a valid deflate stream`);
    }
    start += size;
    for (let b = 0; b < elem; b++) for (let x = 0; x < n; x++) chunk[x * elem + b] = planes[b * n + x];
    for (let k = steps.length - 1; k >= 0; k--) {
      const [stride, len] = steps[k];
      for (let x = 0; x < n; x++) if (Math.floor(x / stride) % len > 0) set(x, get(x) + get(x - stride));
    }
    for (let o = 0; o < outer; o++) out.set(chunk.subarray(o * inner, (o + 1) * inner), (o * count + i) * inner);
  });
  return out;
}

class Container {
  constructor(bytes) {
    const n = bytes.length;
    if (n < 20) throw new ModelError(`truncated: ${n} bytes is too short for a header`);
    let magic = '';
    for (let i = 0; i < 8; i++) magic += String.fromCharCode(bytes[i]);
    if (magic !== MAGIC) {
      throw new ModelError(`wrong magic ${JSON.stringify(magic)}: not a ${MAGIC} file (not a skysvd model)`);
    }
    const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
    const version = view.getUint32(8, true);
    if (!(version >= 1 && version <= FORMAT_VERSION)) {
      throw new ModelError(`unknown version ${version} (this reader reads versions 1 to ${FORMAT_VERSION})`);
    }
    const headerLen = view.getUint32(12, true);
    if (headerLen % 16 !== 0) {
      throw new ModelError(`header length ${headerLen} is not a multiple of 16 (the format pads it)`);
    }
    if (16 + headerLen + 4 > n) {
      throw new ModelError(`truncated: header of ${headerLen} bytes does not fit in ${n} bytes`);
    }
    let header;
    try {
      header = JSON.parse(new TextDecoder('utf-8', { fatal: true }).decode(bytes.subarray(16, 16 + headerLen)));
    } catch (e) {
      header = undefined;
    }
    if (!isObject(header)) throw new ModelError('the header is not a JSON object');
    // Size before checksum: a truncated file is reported as truncated, not as corrupt.
    const extents = blockExtents(header);
    const body = n - 4;
    const end = extents.length ? Math.max(...extents.map((e) => e[2])) : 16 + headerLen;
    if (end > body) throw new ModelError(`truncated: the header's blocks need ${end + 4} bytes, the file has ${n}`);
    // Where the writer puts blocks: after the header, 16-byte aligned, disjoint.
    let previous = null;
    for (const e of extents) {
      const [name, start] = e;
      if (start < 16 + headerLen || start % 16 !== 0) {
        throw new ModelError(`block '${name}' starts at byte ${start}, not on a 16-byte boundary after the header (which ends at ${16 + headerLen})`);
      }
      if (previous && start < previous[2]) throw new ModelError(`block '${name}' overlaps block '${previous[0]}'`);
      previous = e;
    }
    const stored = view.getUint32(body, true);
    const actual = crc32(bytes, 0, body);
    if (stored !== actual) {
      const hex = (v) => v.toString(16).padStart(8, '0');
      throw new ModelError(`checksum mismatch (stored ${hex(stored)}, computed ${hex(actual)}): the file is corrupt`);
    }
    this.bytes = bytes;
    this.view = view;
    this.version = version;
    this.header = header;
    /** Bytes inflated from coded blocks so far, held under MAX_INFLATE_RATIO. */
    this.inflated = 0;
  }

  field(key) {
    if (!(key in this.header)) throw new ModelError(`header lacks '${key}'`);
    return this.header[key];
  }

  /**
   * [DataView, offset, count] of a block after checking its dtype, shape and size: the file's
   * bytes, or a coded block's inflated ones (container.rs `Container::block`).
   */
  block(name, dtype, shape) {
    const b = isObject(this.header.blocks) ? this.header.blocks[name] : undefined;
    if (b === undefined) throw new ModelError(`missing block '${name}'`);
    const got = isObject(b) && typeof b.dtype === 'string' ? b.dtype : '';
    if (got !== dtype) throw new ModelError(`block '${name}' has dtype '${got}', expected '${dtype}'`);
    const gotShape = isObject(b) && Array.isArray(b.shape) ? b.shape.map(asU64).filter((v) => v !== undefined) : [];
    if (gotShape.length !== shape.length || gotShape.some((v, i) => v !== shape[i])) {
      throw new ModelError(`block '${name}' has shape [${gotShape.join(', ')}], the header's axes need [${shape.join(', ')}]`);
    }
    const count = shape.reduce((a, c) => a * c, 1);
    const offset = isObject(b) && asU64(b.offset) !== undefined ? b.offset : Infinity;
    const len = isObject(b) && asU64(b.bytes) !== undefined ? b.bytes : 0;
    const needed = count * ELEMENT_BYTES[dtype];
    if (!isObject(b) || !('codec' in b)) {
      if (len !== needed) throw new ModelError(`block '${name}' holds ${len} bytes, its shape needs ${needed}`);
      if (!(offset + len <= this.bytes.length)) throw new ModelError(`block '${name}' lies outside the file`);
      return [this.view, offset, count];
    }
    const fail = (why) => new ModelError(`block '${name}': ${why}`);
    let coding;
    try {
      coding = readCodec(b.codec, shape, len);
    } catch (e) {
      throw fail(e.message);
    }
    if (!(offset + len <= this.bytes.length)) throw new ModelError(`block '${name}' lies outside the file`);
    const allowance = Math.max(this.bytes.length * MAX_INFLATE_RATIO, MIN_INFLATE_ALLOWANCE);
    this.inflated += needed;
    if (this.inflated > allowance) {
      throw fail(`the coded blocks inflate to more than ${MAX_INFLATE_RATIO}x the file's ${this.bytes.length} bytes`);
    }
    let decoded;
    try {
      decoded = decodeChunks(coding, this.bytes.subarray(offset, offset + len), shape, ELEMENT_BYTES[dtype], needed);
    } catch (e) {
      throw fail(e.message);
    }
    return [new DataView(decoded.buffer), 0, count];
  }

  f32Block(name, shape) {
    const [view, offset, count] = this.block(name, 'f32', shape);
    const out = new Float32Array(count);
    for (let i = 0; i < count; i++) out[i] = view.getFloat32(offset + 4 * i, true);
    return this.finite(name, out);
  }

  f16Block(name, shape) {
    const [view, offset, count] = this.block(name, 'f16', shape);
    const out = new Float32Array(count);
    for (let i = 0; i < count; i++) out[i] = halfToFloat(view.getUint16(offset + 2 * i, true));
    return this.finite(name, out);
  }

  u8Block(name, shape) {
    const [view, offset, count] = this.block(name, 'u8', shape);
    return new Uint8Array(view.buffer, view.byteOffset + offset, count);
  }

  finite(name, v) {
    for (let i = 0; i < v.length; i++) {
      if (!Number.isFinite(v[i])) throw new ModelError(`block '${name}' holds non-finite values (element ${i} is ${v[i]})`);
    }
    return v;
  }
}

// ---------------------------------------------------------------------------
// Header (header.rs `read_axes`, model.rs `from_container`)

function readAxes(c) {
  const num = (section, key) => {
    const s = c.field(section);
    const v = isObject(s) ? asF64(s[key]) : undefined;
    if (v === undefined) throw new ModelError(`header lacks a number ${section}.${key}`);
    return v;
  };
  const count = (section, key) => {
    const v = num(section, key);
    if (!Number.isInteger(v) || v < 0) throw new ModelError(`${section}.${key} = ${v} is not a count`);
    return v;
  };
  for (const [section, expected] of [['altitude', 'quadratic'], ['sun_elevation', 'asinh']]) {
    const s = c.field(section);
    const m = isObject(s) && typeof s.mapping === 'string' ? s.mapping : '';
    if (m !== expected) throw new ModelError(`${section}.mapping '${m}' is not supported (expected '${expected}')`);
  }
  const sky = c.field('sky_map');
  for (const [key, expected] of [['azimuth_mapping', 'quadratic'], ['elevation_mapping', 'horizon-sqrt']]) {
    const m = isObject(sky) && typeof sky[key] === 'string' ? sky[key] : '';
    if (m !== expected) throw new ModelError(`sky_map.${key} '${m}' is not supported (expected '${expected}')`);
  }
  const axes = new Axes({
    altitudeCount: count('altitude', 'count'),
    altitudeMin_m: num('altitude', 'min_m'),
    altitudeMax_m: num('altitude', 'max_m'),
    sunCount: count('sun_elevation', 'count'),
    sunMin_rad: num('sun_elevation', 'min_deg') * DEG,
    sunMax_rad: num('sun_elevation', 'max_deg') * DEG,
    azimuthCount: count('sky_map', 'azimuth_count'),
    elevationCount: count('sky_map', 'elevation_count'),
    bottomRadius_m: num('planet', 'bottom_radius_m'),
  });
  const why = axes.validate();
  if (why) throw new ModelError(`inconsistent header: ${why}`);
  const top = num('planet', 'top_radius_m');
  if (Number.isNaN(top) || top <= axes.bottomRadius_m) {
    throw new ModelError("inconsistent header: the atmosphere's top is not above the ground");
  }
  if (axes.altitudeMax_m > VIEWPOINT_ALTITUDE_MAX_M) {
    throw new ModelError(`inconsistent header: altitudes above ${VIEWPOINT_ALTITUDE_MAX_M} m (the highest viewpoint)`);
  }
  return [axes, top];
}

/** Smallest sun disc a header may give, rad (model.rs `MIN_SUN_ANGULAR_RADIUS_RAD`). */
const MIN_SUN_ANGULAR_RADIUS_RAD = 1e-5;
/** Largest radiance a model may reconstruct, W m^-2 sr^-1 (model.rs `MAX_RECONSTRUCTED_RADIANCE`). */
const MAX_RECONSTRUCTED_RADIANCE = 1e30;

/**
 * model.rs `check_reconstruction_bound` for one factor group: the largest value any viewpoint
 * can reconstruct, bounded column by column (the group's columns) from max_row |s_k| |t_k|,
 * f(u) and the scales, stays finite: u = sum_k max|s_k| |t_k[c]| within the transform's range
 * (linear 1e30, gamma 1e15, log 80) and f(u) column_scale[c] max(row_scale) <= 1e30.
 */
function checkReconstructionBound(terms, transform, s, t, rowScale, columnScale) {
  for (const v of [rowScale, columnScale]) {
    for (let i = 0; i < v.length; i++) if (v[i] < 0) throw new ModelError('row_scale or column_scale holds negative values');
  }
  const cols = columnScale.length;
  const sMax = new Float64Array(terms);
  for (let r = 0; r < s.length / terms; r++) {
    for (let k = 0; k < terms; k++) sMax[k] = Math.max(sMax[k], Math.abs(s[r * terms + k]));
  }
  let maxRowScale = 0;
  for (let i = 0; i < rowScale.length; i++) maxRowScale = Math.max(maxRowScale, rowScale[i]);
  const limit = { linear: MAX_RECONSTRUCTED_RADIANCE, gamma: 1e15, log: 80 }[transform];
  let worst = 0;
  for (let c = 0; c < cols; c++) {
    let u = 0;
    for (let k = 0; k < terms; k++) u += sMax[k] * Math.abs(t[k * cols + c]);
    if (Number.isNaN(u) || u > limit) {
      throw new ModelError(`its factors can sum to ${u.toExponential()} in column ${c}, beyond the ${transform} transform's range ${limit.toExponential()}: reconstruction would overflow`);
    }
    const g = transform === 'linear' ? u : transform === 'log' ? Math.exp(u) : Math.pow(u, 2.4);
    worst = Math.max(worst, g * columnScale[c]);
  }
  const bound = worst * maxRowScale;
  if (Number.isNaN(bound) || bound > MAX_RECONSTRUCTED_RADIANCE) {
    throw new ModelError(`its factors and scales can reconstruct radiance up to ${bound.toExponential()} W m^-2 sr^-1, above the 1e30 a model may hold`);
  }
}

const TRANSFORMS = ['linear', 'log', 'gamma'];
const TRANSFORM_CODE = { linear: 0, log: 1, gamma: 2 };
const PRECISIONS = ['f16', 'f32', 'q8'];

/**
 * model.rs `read_factors`: the factors of one SVD, `${prefix}s` [rows..., terms] and
 * `${prefix}t` [terms, columns...], as Float32Arrays s [row][term] and t [term][column]. A q8
 * model stores its first Q8_LEAD_TERMS terms as floats and the rest as 8-bit codes
 * (`${prefix}s_q8`, `${prefix}t_q8`) with per-term (offset, step) pairs (`${prefix}q8_codes`):
 * value = offset + step * code, in f32 as Rust's Quantiser::value.
 */
function readFactors(c, block, prefix, precision, terms, rowShape, columnShape) {
  const lead = precision === 'q8' ? Math.min(terms, Q8_LEAD_TERMS) : terms;
  const rows = rowShape.reduce((a, b) => a * b, 1);
  const cols = columnShape.reduce((a, b) => a * b, 1);
  const s = block(`${prefix}s`, [...rowShape, lead]);
  const t = block(`${prefix}t`, [lead, ...columnShape]);
  if (lead === terms) return { s, t };
  const q = terms - lead;
  const params = c.f32Block(`${prefix}q8_codes`, [q, 4]);
  const sCodes = c.u8Block(`${prefix}s_q8`, [...rowShape, q]);
  const sFull = new Float32Array(rows * terms);
  for (let r = 0; r < rows; r++) {
    for (let k = 0; k < lead; k++) sFull[r * terms + k] = s[r * lead + k];
    for (let k = 0; k < q; k++) sFull[r * terms + lead + k] = Math.fround(params[4 * k] + Math.fround(params[4 * k + 1] * sCodes[r * q + k]));
  }
  const tCodes = c.u8Block(`${prefix}t_q8`, [q, ...columnShape]);
  const tFull = new Float32Array(terms * cols);
  tFull.set(t);
  for (let k = 0; k < q; k++) {
    const offset = params[4 * k + 2];
    const step = params[4 * k + 3];
    const base = (lead + k) * cols;
    for (let j = 0; j < cols; j++) tFull[base + j] = Math.fround(offset + Math.fround(step * tCodes[k * cols + j]));
  }
  return { s: sFull, t: tFull };
}

/** Most terms one SVD (a group, the aerial perspective) may have. */
const MAX_TERMS = 4096;

/**
 * The factor groups a file declares (model.rs `read_groups`): version 1 is one group of every
 * elevation row with the header's `terms` and the unprefixed blocks; version 2 lists
 * `groups: [{first_row, rows, terms}]`, contiguous from row 0 and covering every elevation
 * row, each with rows >= 1 and terms in 1..=4096, blocks prefixed `g{i}_`. Returns
 * [{firstRow, rows, terms, prefix}].
 */
function readGroups(c, elevationCount) {
  const count = (v, what, min, max) => {
    const n = asU64(v);
    if (!(n >= min && n <= max)) throw new ModelError(`${what} must be a count in ${min}..=${max}`);
    return n;
  };
  const rows = elevationCount;
  if (c.version === 1) return [{ firstRow: 0, rows, terms: count(c.field('terms'), 'terms', 1, MAX_TERMS), prefix: '' }];
  const list = c.field('groups');
  if (!(Array.isArray(list) && list.length >= 1 && list.length <= rows)) throw new ModelError(`groups must be a list of 1..=${rows} groups`);
  let next = 0;
  const groups = list.map((g, i) => {
    const field = (key) => (isObject(g) ? g[key] : undefined);
    const firstRow = count(field('first_row'), `groups[${i}].first_row`, 0, rows);
    if (firstRow !== next) throw new ModelError(`groups[${i}] starts at row ${firstRow}, not at row ${next} where the previous group ends`);
    const n = count(field('rows'), `groups[${i}].rows`, 1, rows - firstRow);
    const terms = count(field('terms'), `groups[${i}].terms`, 1, MAX_TERMS);
    next = firstRow + n;
    return { firstRow, rows: n, terms, prefix: `g${i}_` };
  });
  if (next !== rows) throw new ModelError(`groups cover rows 0..${next} of the sky map's ${rows}`);
  return groups;
}

/** Reads every rule of model.rs `from_container`; returns the fields of a SkyModel. */
function readModel(bytes) {
  const c = new Container(bytes);
  const [axes, top] = readAxes(c);
  const channels = c.field('channels');
  if (!(Array.isArray(channels) && channels.length === 3 && channels[0] === 'r' && channels[1] === 'g' && channels[2] === 'b')) {
    throw new ModelError(`channels ${JSON.stringify(channels)} are not ["r","g","b"]`);
  }
  const declared = readGroups(c, axes.elevationCount);
  const precisionText = c.field('precision');
  const precision = typeof precisionText === 'string' ? precisionText : '';
  if (!PRECISIONS.includes(precision)) {
    throw new ModelError(`invalid precision: '${precision}' (expected q8, f16 or f32)`);
  }
  const transformText = c.field('transform');
  const transform = typeof transformText === 'string' ? transformText : '';
  if (!TRANSFORMS.includes(transform)) {
    throw new ModelError(`invalid transform: '${transform}' (expected gamma, log or linear)`);
  }
  // A family's condition axes (conditions.rs `ConditionGrid::from_header`).
  let grid = [];
  if ('condition_axes' in c.header) {
    try {
      grid = readConditionGrid(c.header.condition_axes);
    } catch (e) {
      throw new ModelError(e.message);
    }
  }
  if (c.version !== CODED_VERSION && (c.version === FAMILY_VERSION) === (grid.length === 0)) {
    throw new ModelError(grid.length === 0
      ? `a version-${FAMILY_VERSION} file (a model family) needs condition_axes`
      : `condition_axes need a version-${FAMILY_VERSION} file, not version ${c.version}`);
  }
  const conditionShape = grid.map((a) => a.values.length);
  const nc = conditionShape.reduce((n, k) => n * k, 1);
  const atmosphere = c.field('atmosphere');
  const hashText = isObject(atmosphere) && typeof atmosphere.hash === 'string' ? atmosphere.hash : '';
  // Rust's u64::from_str_radix(_, 16): an optional '+', hex digits, a value below 2^64.
  if (!/^\+?[0-9a-fA-F]+$/.test(hashText) || BigInt('0x' + hashText.replace('+', '')) >= 1n << 64n) {
    throw new ModelError(`atmosphere.hash '${hashText}' is not hexadecimal`);
  }
  let conditions = [null, null, null];
  if (isObject(atmosphere) && 'conditions' in atmosphere) {
    try {
      conditions = readConditions(atmosphere.conditions);
    } catch (e) {
      throw new ModelError(e.message);
    }
  }
  // A family shows its default conditions (the header's, else each axis's first value).
  for (const a of grid) {
    const [lo, hi] = [a.values[0], a.values[a.values.length - 1]];
    const v = conditions[a.condition];
    conditions[a.condition] = v === null ? lo : Math.min(Math.max(v, lo), hi);
  }
  const sunHeader = c.field('sun');
  const sunNumber = (key) => {
    const v = isObject(sunHeader) ? asF64(sunHeader[key]) : undefined;
    if (v === undefined) throw new ModelError(`header lacks a number sun.${key}`);
    return v;
  };
  const angularRadius_rad = sunNumber('angular_radius_rad');
  const limbU = sunNumber('limb_darkening_u');
  if (!(angularRadius_rad > 0 && angularRadius_rad <= 0.1)) {
    throw new ModelError(`invalid sun angular radius: ${angularRadius_rad} rad is outside (0, 0.1]`);
  }
  if (!(limbU >= 0 && limbU <= 1)) throw new ModelError(`invalid sun limb darkening: u = ${limbU} is outside [0, 1]`);
  // A disc below 1e-5 rad would make the disc radiance E / (pi rho^2 (1 - u/3)) overflow.
  if (angularRadius_rad < MIN_SUN_ANGULAR_RADIUS_RAD) {
    throw new ModelError(`sun.angular_radius_rad ${angularRadius_rad.toExponential()} is below 1e-5 rad`);
  }
  // As Rust's filter_map(as_f64): entries that are not numbers are skipped.
  const toa = isObject(sunHeader) && Array.isArray(sunHeader.toa_irradiance_rgb) ? sunHeader.toa_irradiance_rgb.filter((v) => typeof v === 'number') : [];
  // Bounded so that radiance stays finite (the Sun gives ~1.4e3 W m^-2 in total).
  if (toa.length !== 3 || toa.some((v) => !(v >= 0 && v <= 1e6))) {
    throw new ModelError('sun.toa_irradiance_rgb must hold 3 numbers in 0..=1e6 W m^-2');
  }
  const { altitudeCount: na, sunCount: ns, elevationCount: ne, azimuthCount: nz } = axes;
  const rowShape = [...conditionShape, na, ns];
  const rowScale = c.f32Block('row_scale', rowShape);
  for (let i = 0; i < rowScale.length; i++) {
    if (rowScale[i] < 0) throw new ModelError(`row_scale holds negative values (element ${i})`);
  }
  const block = (name, shape) => (precision === 'f32' ? c.f32Block(name, shape) : c.f16Block(name, shape));
  const factors = (prefix, rowShape, columnShape, L) => readFactors(c, block, prefix, precision, L, rowShape, columnShape);
  const columnScale = block('column_scale', [ne, nz, 3]);
  const sunTransmittance = block('sun_transmittance', [...rowShape, 3]);
  // Each group's factors over its own rows: s [altitude][sun][term], t [term][row][azimuth][rgb].
  let offset = 0;
  const rowColumns = nz * 3;
  const groups = declared.map(({ firstRow, rows, terms, prefix }, i) => {
    const { s, t } = factors(prefix, rowShape, [rows, nz, 3], terms);
    const scale = columnScale.subarray(firstRow * rowColumns, (firstRow + rows) * rowColumns);
    try {
      checkReconstructionBound(terms, transform, s, t, rowScale, scale);
    } catch (e) {
      throw e instanceof ModelError ? new ModelError(`group ${i}: ${e.message}`) : e;
    }
    const group = { firstRow, rows, terms, offset, s, t };
    offset += terms;
    return group;
  });
  const terms = offset;
  // Every group's s_k side by side, [altitude][sun][group g's terms from its offset]: the
  // interpolation over the (altitude, sun) rows is then the same for one group or many.
  const s = new Float32Array(nc * na * ns * terms);
  for (const g of groups) {
    for (let r = 0; r < nc * na * ns; r++) s.set(g.s.subarray(r * g.terms, (r + 1) * g.terms), r * terms + g.offset);
  }
  // A transmittance as a linear-sRGB channel sees it: slightly outside [0, 1] is possible.
  for (let i = 0; i < sunTransmittance.length; i++) {
    const v = sunTransmittance[i];
    if (!(v >= -0.05 && v <= 1.05)) throw new ModelError('sun_transmittance holds values outside -0.05..=1.05');
  }
  const aerial = readAerial(c.header, axes, factors, block, (why) => new ModelError(why), {
    q8: precision === 'q8',
    u8Block: (name, shape) => c.u8Block(name, shape),
    conditionShape,
  });
  const m = {
    version: c.version, axes, top, terms, groups, precision, transform, rowScale, s, columnScale, sunTransmittance, aerial,
    toa, angularRadius_rad, limbU, header: c.header, grid, conditions,
    atmosphere: { name: isObject(atmosphere) && typeof atmosphere.name === 'string' ? atmosphere.name : '', hash: hashText },
  };
  // A family keeps every condition's rows and shows the blend at its conditions.
  m.family = grid.length ? { rowScale, s, sunTransmittance, aerial } : null;
  return grid.length ? atConditions(m, conditions) : m;
}

/**
 * The model's per-sky rows blended at the conditions `values` of its family's grid
 * (conditions.js `gridWeights`): s_k, the sun's transmittance and the SH linearly, the row
 * scales geometrically — the runtime's blend between skies, so that its (altitude, sun)
 * interpolation of the result is the multilinear one of `SkyModel::row_weights` — and the
 * aerial optical depths linearly in their own coordinate (1/V: `SkyModel::depth_weights`).
 */
function atConditions(m, values) {
  const f = m.family;
  const w = gridWeights(m.grid, values);
  const rows = m.axes.altitudeCount * m.axes.sunCount;
  let aerial = f.aerial;
  if (aerial) {
    const tr = aerial.transmittance;
    const perCondition = tr.axes.shape.reduce((n, k) => n * k, 1);
    const transmittance = Object.assign(Object.create(Object.getPrototypeOf(tr)), tr, {
      depth: blendRows(tr.depth, 1, perCondition, gridWeights(m.grid, values, 'depth')),
    });
    aerial = new AerialModel(aerial.axes, aerial.terms, blendRows(aerial.s, rows, aerial.terms, w), aerial.t,
      aerial.columnScale, aerial.transform, transmittance, blendRows(aerial.skySh, rows, 27, w));
  }
  return {
    ...m,
    conditions: values,
    rowScale: blendRows(f.rowScale, rows, 1, w, true),
    s: blendRows(f.s, rows, m.terms, w),
    sunTransmittance: blendRows(f.sunTransmittance, rows, 3, w),
    aerial,
  };
}

// ---------------------------------------------------------------------------
// Runtime (model.rs `SkyModel`, `SkyMap`)

// The runtime computes sky maps in f32; this copy repeats its f32 arithmetic operation by
// operation (Math.fround after each one), so that its maps match the reference to the last
// bit or so and quantities that cancel (SH coefficients of a symmetric sky) agree too.
const f32 = Math.fround;
/** One reconstructed sky map: linear sRGB radiance [row][column][rgb], W m^-2 sr^-1. */
export class SkyMap {
  constructor(axes, altitude_m, sun_rad, values, space_rad = Infinity) {
    this._axes = axes;
    /** Sky-map rows (elevation) and columns (relative azimuth). */
    this.rows = axes.elevationCount;
    this.cols = axes.azimuthCount;
    /** Float32Array [row][column][rgb]. */
    this.values = values;
    /** The viewpoint after clamping to the model's axes. */
    this.altitude_m = altitude_m;
    this.sun_elevation_deg = sun_rad / DEG;
    /** Elevation of the geometric horizon, degrees (rows rows/2.. lie above it). */
    this.horizon_deg = axes.horizon_rad(altitude_m) / DEG;
    /** Above this elevation (rad) the viewpoint sees space: radiance 0 (Infinity inside the atmosphere). */
    this.space_rad = space_rad;
  }

  /** Radiance in a direction (azimuth relative to the sun, elevation; degrees), bilinear. */
  radiance(view_azimuth_deg, view_elevation_deg) {
    return this._radiance(view_azimuth_deg * DEG, view_elevation_deg * DEG);
  }

  /** SkyMap::radiance in radians: NaN angles read as 0; space above space_rad; else a bilinear lookup. */
  _radiance(azimuth_rad, elevation_rad) {
    const a = this._axes;
    const az = Number.isFinite(azimuth_rad) ? azimuth_rad : 0;
    const el = Number.isFinite(elevation_rad) ? elevation_rad : 0;
    if (el > this.space_rad) return [0, 0, 0];
    return this.lookup(a.azimuthCoord(az), a.elevationCoord(el, this.altitude_m));
  }

  /** Bilinear lookup at fractional (column, row) coordinates, texels at integers. */
  lookup(column, row) {
    const [i, fi] = cell(column, this.cols);
    const [j, fj] = cell(row, this.rows);
    const Z = this.cols;
    const v = this.values;
    const p00 = (j * Z + i) * 3;
    const p01 = p00 + 3;
    const p10 = p00 + 3 * Z;
    const p11 = p10 + 3;
    // f32, as model.rs `lookup`: (1 - fj)((1 - fi) v00 + fi v01) + fj((1 - fi) v10 + fi v11).
    const a = f32(fi);
    const b = f32(fj);
    const na = f32(1 - a);
    const nb = f32(1 - b);
    const out = [0, 0, 0];
    for (let c = 0; c < 3; c++) {
      const top = f32(f32(na * v[p00 + c]) + f32(a * v[p01 + c]));
      const bottom = f32(f32(na * v[p10 + c]) + f32(a * v[p11 + c]));
      out[c] = f32(f32(nb * top) + f32(b * bottom));
    }
    return out;
  }

  /** The auto-exposure key L98: solid-angle-weighted 98th percentile of Y above the horizon. */
  l98() {
    return skyPercentile(this._axes, this.altitude_m, this.values, EXPOSURE_PERCENTILE);
  }

  /** Sky irradiance (W m^-2, sun disc excluded) on a surface of world normal [x east, y north, z up]. */
  irradiance(normal, sun_azimuth_deg) {
    return mapIrradiance(this, normal, sun_azimuth_deg * DEG);
  }

  /** Order-2 SH coefficients of the sky (world frame), 9 x [r, g, b]. */
  sh9(sun_azimuth_deg) {
    return mapSh9(this, sun_azimuth_deg * DEG);
  }
}

/** A loaded `.skysvd` model. Radiance in linear sRGB, W m^-2 sr^-1. */
export class SkyModel {
  constructor(bytes, model = null) {
    const m = model ?? readModel(bytes);
    this._bytes = bytes;
    this._m = m;
    this._axes = m.axes;
    this._cache = null;
    this._aerialCache = null;
    const a = m.axes;
    /** Everything a renderer or a UI needs to know about the model. */
    this.info = Object.freeze({
      bytes: bytes.length,
      /** The format version of the file (1: one group, 2: column groups). */
      version: m.version,
      /** Terms of every group together (a version-1 model's L). */
      terms: m.terms,
      /** The factor groups: contiguous bands of elevation rows, each with its own terms. */
      groups: Object.freeze(m.groups.map((g) => Object.freeze({ first_row: g.firstRow, rows: g.rows, terms: g.terms }))),
      precision: m.precision,
      transform: m.transform,
      atmosphere: Object.freeze({ ...m.atmosphere }),
      altitude: Object.freeze({ count: a.altitudeCount, min_m: a.altitudeMin_m, max_m: a.altitudeMax_m }),
      sun_elevation: Object.freeze({ count: a.sunCount, min_deg: a.sunMin_rad / DEG, max_deg: a.sunMax_rad / DEG }),
      sky_map: Object.freeze({ rows: a.elevationCount, cols: a.azimuthCount }),
      bottom_radius_m: a.bottomRadius_m,
      top_radius_m: m.top,
      sun: Object.freeze({ angular_radius_rad: m.angularRadius_rad, limb_darkening_u: m.limbU, toa_irradiance_rgb: Object.freeze([...m.toa]) }),
      /** The conditions shown: visibility_km, ozone_du, ground_albedo (null where undefined). */
      conditions: Object.freeze(Object.fromEntries(CONDITION_NAMES.map(([name], i) => [name, m.conditions[i]]))),
      /** A model family's condition axes ([] for one atmosphere): {name, values}. */
      condition_axes: Object.freeze(m.grid.map((a) => Object.freeze({ name: a.name, values: Object.freeze([...a.values]) }))),
      /** The aerial perspective's grid and terms, or null when the file has none. */
      aerial: m.aerial && Object.freeze({
        azimuth_count: m.aerial.axes.azimuthCount,
        elevation_count: m.aerial.axes.elevationCount,
        distance_count: m.aerial.axes.distanceCount,
        terms: m.aerial.terms,
        /** g of the fraction f = column_scale g(sum): 'gamma' or 'linear' (older files). */
        transform: m.aerial.transform,
        /** The transmittance grid's counts (altitudes x rows x distance nodes). */
        transmittance_altitude_count: m.aerial.transmittance.axes.altitudeCount,
        transmittance_row_count: m.aerial.transmittance.axes.rowCount,
        transmittance_distance_count: m.aerial.transmittance.axes.distanceCount,
      }),
      header: m.header,
    });
  }

  /**
   * The model at other conditions (`SkyModel::set_conditions`): {visibility_km, ozone_du,
   * ground_albedo}, each absent, null or NaN to keep; a family interpolates between its baked
   * conditions (ln V for visibility), clamped to its axes. A new model of one atmosphere — every
   * renderer and shader draws it as any other; this one is unchanged. Throws ModelError for a
   * condition the model does not vary (and for any other than its own, with one atmosphere).
   */
  withConditions(request) {
    const m = this._m;
    let values;
    try {
      values = resolveConditions(m.conditions, m.grid, request);
    } catch (e) {
      throw new ModelError(e.message);
    }
    return new SkyModel(this._bytes, m.family ? atConditions(m, values) : m);
  }

  /**
   * The interpolated coefficients at a viewpoint: s_k linear and row_scale geometric
   * (bilinear in log), over the four (altitude, sun) rows around it (f32 s_k, as the runtime).
   * Returns {s: Float32Array(terms), rowScale, altitude_m, sun_rad} (viewpoint clamped to the
   * axes); s holds the groups' s_g,k one after the other (group g's from the sum of the
   * earlier groups' terms, info.groups' order).
   */
  coefficients(altitude_m, sun_elevation_deg) {
    const m = this._m;
    const a = this._axes;
    const sun = sun_elevation_deg * DEG;
    const L = m.terms;
    const s = new Float32Array(L);
    let logScale = 0;
    for (const [row, w] of a.rowWeights(altitude_m, sun)) {
      logScale += w * Math.log(Math.max(m.rowScale[row], 1e-30));
      const w32 = f32(w);
      for (let k = 0; k < L; k++) s[k] = f32(s[k] + f32(w32 * m.s[row * L + k]));
    }
    return { s, rowScale: f32(Math.exp(logScale)), altitude_m: a.clampAltitude(altitude_m), sun_rad: a.clampSun(sun) };
  }

  /**
   * Reconstructs the sky map at a viewpoint (the paper's display step): for an elevation row
   * of group g, radiance[row][col][c] = row_scale * column_scale[row][col][c] *
   * f(sum_{k < L_g} s_g,k t_g,k[row - first_row_g][col][c]), f the model's transform (linear:
   * x, log: e^x, gamma: max(x, 0)^2.4). f32 as the runtime.
   */
  skyMap(altitude_m, sun_elevation_deg) {
    const m = this._m;
    const { s, rowScale, altitude_m: h, sun_rad } = this.coefficients(altitude_m, sun_elevation_deg);
    const cols = this._axes.directions * 3;
    const rowColumns = this._axes.azimuthCount * 3;
    const acc = new Float32Array(cols);
    for (const g of m.groups) {
      // The group's rows are one contiguous run of the map: [first row, first row + rows).
      const sum = acc.subarray(g.firstRow * rowColumns, (g.firstRow + g.rows) * rowColumns);
      addTerms(sum, 0, sum.length, s.subarray(g.offset, g.offset + g.terms), g.t, sum.length);
    }
    const cs = m.columnScale;
    const out = acc;
    if (m.transform === 'linear') for (let j = 0; j < cols; j++) out[j] = f32(acc[j] * f32(rowScale * cs[j]));
    else if (m.transform === 'log') for (let j = 0; j < cols; j++) out[j] = f32(f32(Math.exp(acc[j])) * f32(rowScale * cs[j]));
    else for (let j = 0; j < cols; j++) out[j] = f32(pow24(acc[j]) * f32(rowScale * cs[j]));
    return new SkyMap(this._axes, h, sun_rad, out, spaceElevation_rad(this._axes.bottomRadius_m, m.top, h));
  }

  /** The last map, reused while the viewpoint stays the same (for the one-shot queries below). */
  _map(altitude_m, sun_elevation_deg) {
    const c = this._cache;
    if (c && Object.is(c.h, altitude_m) && Object.is(c.sun, sun_elevation_deg)) return c.map;
    const map = this.skyMap(altitude_m, sun_elevation_deg);
    this._cache = { h: altitude_m, sun: sun_elevation_deg, map };
    return map;
  }

  /** Radiance [r, g, b] for one direction: view azimuth relative to the sun, view elevation (degrees). */
  radiance(altitude_m, sun_elevation_deg, view_azimuth_deg, view_elevation_deg) {
    return this._map(altitude_m, sun_elevation_deg).radiance(view_azimuth_deg, view_elevation_deg);
  }

  /** Transmittance to the sun per channel (bilinear over the axes). */
  sunTransmittance(altitude_m, sun_elevation_deg) {
    const out = [0, 0, 0];
    const st = this._m.sunTransmittance;
    for (const [row, w] of this._axes.rowWeights(altitude_m, sun_elevation_deg * DEG)) {
      const w32 = f32(w);
      for (let c = 0; c < 3; c++) out[c] = f32(out[c] + f32(w32 * st[row * 3 + c]));
    }
    return out;
  }

  /** Solar irradiance on a surface facing the sun, W m^-2: E = T(h, phi_sun) E_toa. */
  sunIrradiance(altitude_m, sun_elevation_deg) {
    const t = this.sunTransmittance(altitude_m, sun_elevation_deg);
    return t.map((v, c) => f32(v * this._m.toa[c]));
  }

  /**
   * Radiance at the centre of the sun's disc, W m^-2 sr^-1: E / (pi rho^2 (1 - u/3)); toward
   * the limb multiply by 1 - u (1 - cos a'), cos a' = sqrt(1 - (angle / rho)^2).
   */
  sunRadiance(altitude_m, sun_elevation_deg) {
    const m = this._m;
    const solid = Math.PI * m.angularRadius_rad ** 2 * (1 - m.limbU / 3);
    return this.sunIrradiance(altitude_m, sun_elevation_deg).map((v) => f32(v / solid));
  }

  /** The auto-exposure key L98 (luminance weight Y, W m^-2 sr^-1); auto exposure = 1 / L98. */
  l98(altitude_m, sun_elevation_deg) {
    return this._map(altitude_m, sun_elevation_deg).l98();
  }

  /** Sky irradiance (W m^-2, sun disc excluded) on a surface of world normal [x east, y north, z up]. */
  irradiance(altitude_m, sun_elevation_deg, sun_azimuth_deg, normal) {
    return this._map(altitude_m, sun_elevation_deg).irradiance(normal, sun_azimuth_deg);
  }

  /** Order-2 SH coefficients of the sky, world frame: 9 x [r, g, b] (sh9Irradiance turns them into irradiance). */
  sh9(altitude_m, sun_elevation_deg, sun_azimuth_deg) {
    return this._map(altitude_m, sun_elevation_deg).sh9(sun_azimuth_deg);
  }

  /** The 8-bit display code of an exposed value x: round(255 sRGB(1 - e^-x)). */
  displayCode(x) {
    return displayCode(x);
  }

  /** Exposure multiplier of an EV100 value: 683 / (1.2 * 2^EV100). */
  exposureFromEv100(ev100) {
    return exposureFromEv100(ev100);
  }

  /** The aerial perspective, or a ModelError saying the file has none. */
  _aerial() {
    if (!this._m.aerial) throw new ModelError('the model has no aerial perspective (bake without --no-aerial and compress again)');
    return this._m.aerial;
  }

  /**
   * One frame's aerial volume at a viewpoint (aerial.js AerialVolume: its segment() and
   * aerialPerspective() take radians), or null when the model has none.
   */
  aerialVolume(altitude_m, sun_elevation_deg) {
    const m = this._m;
    if (!m.aerial) return null;
    return m.aerial.volume(this._axes, this._axes.bottomRadius_m, m.top, altitude_m, sun_elevation_deg * DEG);
  }

  /**
   * In-scatter (W m^-2 sr^-1) and transmittance of the first `distance_m` metres of one view
   * ray (azimuth relative to the sun, elevation; degrees): {inscatter: RGB, transmittance: RGB},
   * L_seen = L_surface * transmittance + inscatter. A distance of at least the ray's length
   * gives the sky's radiance. Throws ModelError when the model has no aerial perspective.
   */
  aerialPerspective(altitude_m, sun_elevation_deg, view_azimuth_deg, view_elevation_deg, distance_m) {
    this._aerial();
    const c = this._aerialCache;
    let volume;
    if (c && Object.is(c.h, altitude_m) && Object.is(c.sun, sun_elevation_deg)) volume = c.volume;
    else {
      volume = this.aerialVolume(altitude_m, sun_elevation_deg);
      this._aerialCache = { h: altitude_m, sun: sun_elevation_deg, volume };
    }
    return volume.aerialPerspective(this._map(altitude_m, sun_elevation_deg), view_azimuth_deg * DEG, view_elevation_deg * DEG, distance_m);
  }

  /**
   * The light at a surface point of altitude `altitude_m` with the sun `sun_elevation_deg`
   * above that point's horizon (aerial.js SurfaceLight): sun transmittance and irradiance, and
   * the sky's SH from the model's per-row table, bilinear over the rows. Throws ModelError when
   * the model has no aerial perspective (the table is part of it).
   */
  surfaceLight(altitude_m, sun_elevation_deg) {
    const sh = this._aerial().skySh9SunFrame(this._axes, altitude_m, sun_elevation_deg * DEG);
    return new SurfaceLight(this.sunTransmittance(altitude_m, sun_elevation_deg), this.sunIrradiance(altitude_m, sun_elevation_deg), sh);
  }

  /**
   * What a GPU reconstruction needs (renderer.js, three.js; layouts in shaders/README.md):
   * {terms, groups (info.groups), layers, termVectors (SKYSVD_TERM_VECTORS = layers / 4),
   * t, columnScale, transform, transformCode, axes, termWeights(s, out)}.
   *   t: the texels of u_terms, RGBA [layer][row][column] (alpha 0): layer k holds, in the
   *     rows of each group g, t_g,k, and zeros where k >= L_g; layers = 4 ceil(max_g L_g / 4).
   *   columnScale: RGB [row][column].
   *   termWeights(s, out?): the texels of u_s for coefficients(...).s, RGBA [row][vector j]
   *     (termVectors x rows): row y's group's s_g,4j .. s_g,4j+3, zeros past L_g.
   */
  gpuData() {
    const m = this._m;
    const a = this._axes;
    const rowTexels = a.azimuthCount;
    const E = a.elevationCount;
    const maxTerms = Math.max(...m.groups.map((g) => g.terms));
    const termVectors = Math.ceil(maxTerms / 4);
    const layers = 4 * termVectors;
    const t = new Float32Array(layers * E * rowTexels * 4);
    for (const g of m.groups) {
      const n = g.rows * rowTexels;
      for (let k = 0; k < g.terms; k++) {
        const to = (k * E + g.firstRow) * rowTexels * 4;
        for (let i = 0; i < n; i++) {
          const from = (k * n + i) * 3;
          t[to + 4 * i] = g.t[from];
          t[to + 4 * i + 1] = g.t[from + 1];
          t[to + 4 * i + 2] = g.t[from + 2];
        }
      }
    }
    const termWeights = (s, out = new Float32Array(E * layers)) => {
      out.fill(0);
      for (const g of m.groups) {
        const coefficients = s.subarray(g.offset, g.offset + g.terms);
        for (let y = g.firstRow; y < g.firstRow + g.rows; y++) out.set(coefficients, y * layers);
      }
      return out;
    };
    return {
      terms: m.terms, groups: this.info.groups, layers, termVectors, t, termWeights,
      columnScale: m.columnScale, transform: m.transform, transformCode: TRANSFORM_CODE[m.transform], axes: a,
    };
  }
}

/** Reads a `.skysvd` model from an ArrayBuffer or a Uint8Array; throws ModelError naming what is wrong. */
export function loadModel(input) {
  let bytes;
  if (input instanceof Uint8Array) bytes = input;
  else if (input instanceof ArrayBuffer) bytes = new Uint8Array(input);
  else if (ArrayBuffer.isView(input)) bytes = new Uint8Array(input.buffer, input.byteOffset, input.byteLength);
  else throw new ModelError(`loadModel needs an ArrayBuffer or a Uint8Array, got ${input === null ? 'null' : typeof input}`);
  return new SkyModel(bytes);
}

export { sh9Irradiance, displayCode, exposureFromEv100 };
