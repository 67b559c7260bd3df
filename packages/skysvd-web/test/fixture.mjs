// fixture.mjs — synthesise a small but valid `.skysvd` model (format version 1).
//
// The sky is an analytic single-scattering-like approximation (Rayleigh + Mie + ozone
// optical depths, Kasten–Young air masses, a crude multiple-scattering boost, a Lambertian
// ground with aerial perspective, earth-shadow twilight dimming). It is tabulated on the
// same axes as the real bake and compressed with a genuine truncated SVD (row/column
// scaling + Gram-matrix Jacobi eigen-decomposition), so the viewer sees the real pipeline.
//
// Usage:  node packages/skysvd-web/test/fixture.mjs OUT.skysvd [--terms L] [--large]
// Module: import { makeFixtureModel, writeModel } from './fixture.mjs'

import { readFileSync, writeFileSync } from 'node:fs';
import { spawnSync } from 'node:child_process';
import { fileURLToPath } from 'node:url';
import { crc32, floatToHalf, loadModel, Q8_LEAD_TERMS } from '../src/model.js';
import { AerialAxes, TransmittanceAxes, rowGeometry, viewRayLength_m, applyMatrix, LINEAR_SRGB_TO_XYZ } from '../src/aerial.js';
import { Axes } from '../src/axes.js';

const DEG = Math.PI / 180;
const R_BOTTOM = 6360000;
const horizonElevation = (R, h) => -Math.acos(R / (R + Math.max(h, 0)));
const R_TOP = 6420000;
const TOA = [196.0, 188.0, 178.0];

function airmass(elDeg) {
  const e = Math.max(elDeg, -4.5);
  return 1 / (Math.sin(e * DEG) + 0.50572 * (e + 6.07995) ** -1.6364);
}

/**
 * The analytic sky's radiance split in two (rgb, W m^-2 sr^-1) at altitude h (m), sun
 * elevation (deg), relative azimuth, view elevation (rad): {inscatter, ground}, the light
 * scattered along the ray and the ground's reflection seen through it (zero above the horizon).
 */
function analyticParts(h, sunElDeg, relAz, el) {
  const tauR0 = [0.046, 0.108, 0.265];
  const tauO0 = [0.0098, 0.0282, 0.0013];
  const fR = Math.exp(-h / 8000);
  const fM = Math.exp(-h / 1200);
  const fO = Math.min(1, Math.max(0.4, 1 - h / 40000));
  const tauM = 0.02 * fM;
  const tau = [0, 1, 2].map((c) => tauR0[c] * fR + tauM + tauO0[c] * fO);
  const tauR = tauR0.map((t) => t * fR);
  const delta = horizonElevation(R_BOTTOM, h);
  const es = sunElDeg * DEG;
  const ms = airmass(sunElDeg);
  const twilight = sunElDeg >= 0 ? 1 : Math.exp(sunElDeg / 2);
  const sky = (elv) => {
    const cosg = Math.sin(elv) * Math.sin(es) + Math.cos(elv) * Math.cos(es) * Math.cos(relAz);
    const pR = (3 / (16 * Math.PI)) * (1 + cosg * cosg);
    const g = 0.76;
    const pM = (1 - g * g) / (4 * Math.PI * (1 + g * g - 2 * g * cosg) ** 1.5);
    const mv = airmass(Math.max(elv / DEG, 0)) * (1 + 3 * Math.max(0, -elv / DEG)); // below 0 at altitude
    const w = 0.55 * (1 - 0.6 * Math.sin(Math.max(elv, 0))); // scattering happens higher up for high views
    return [0, 1, 2].map((c) => {
      const ts = Math.exp(-tau[c] * ms * w);
      const single = ((tauR[c] * pR + tauM * pM) / tau[c]) * (1 - Math.exp(-tau[c] * mv));
      const multi = 0.9 * (tauR[c] / tau[c]) * (1 - Math.exp(-tau[c] * mv)) * (1 / (4 * Math.PI));
      return TOA[c] * twilight * ts * (single + multi);
    });
  };
  if (el >= delta) return { inscatter: sky(el), ground: [0, 0, 0] };
  // ground: Lambertian (albedo 0.1) lit by the attenuated sun plus some skylight, seen through haze
  const Lh = sky(Math.max(delta, 0) + 0.002);
  const dist = Math.min(Math.max(h, 1) / Math.max(Math.sin(-el), 1e-4), Math.sqrt(2 * R_BOTTOM * Math.max(h, 1)) + 2000);
  const parts = { inscatter: [0, 0, 0], ground: [0, 0, 0] };
  for (let c = 0; c < 3; c++) {
    const beta = (tauR0[c] + 0.02) / 8000;
    const tv = Math.exp(-beta * dist * Math.exp(-h / 16000));
    const ts = sunElDeg > 0 ? Math.exp(-tau[c] * ms) : 0;
    const lg = (0.1 / Math.PI) * (TOA[c] * ts * Math.max(Math.sin(es), 0) + 2.0 * Math.PI * Lh[c]);
    parts.ground[c] = lg * tv;
    parts.inscatter[c] = Lh[c] * (1 - tv);
  }
  return parts;
}

/** Analytic radiance (rgb, W m^-2 sr^-1) at altitude h (m), sun elevation, relative azimuth, view elevation (rad). */
export function analyticSky(h, sunElDeg, relAz, el) {
  const { inscatter, ground } = analyticParts(h, sunElDeg, relAz, el);
  return inscatter.map((v, c) => v + ground[c]);
}

export function sunTransmittance(h, sunElDeg) {
  const delta = horizonElevation(R_BOTTOM, h);
  if (sunElDeg * DEG < delta) return [0, 0, 0];
  const fR = Math.exp(-h / 8000);
  const fM = Math.exp(-h / 1200);
  const tauR0 = [0.046, 0.108, 0.265];
  const tauO0 = [0.0098, 0.0282, 0.0013];
  const m = airmass(sunElDeg);
  return [0, 1, 2].map((c) => Math.exp(-(tauR0[c] * fR + 0.02 * fM + tauO0[c]) * m));
}

// Cyclic Jacobi eigen-decomposition of a symmetric n x n matrix (Float64Array, row-major).
function jacobiEigen(G, n) {
  const a = Float64Array.from(G);
  const v = new Float64Array(n * n);
  for (let i = 0; i < n; i++) v[i * n + i] = 1;
  for (let sweep = 0; sweep < 30; sweep++) {
    let off = 0;
    for (let p = 0; p < n; p++) for (let q = p + 1; q < n; q++) off += a[p * n + q] ** 2;
    let diag = 0;
    for (let p = 0; p < n; p++) diag += a[p * n + p] ** 2;
    if (off <= 1e-24 * diag) break;
    for (let p = 0; p < n; p++) {
      for (let q = p + 1; q < n; q++) {
        const apq = a[p * n + q];
        if (Math.abs(apq) < 1e-300) continue;
        const theta = (a[q * n + q] - a[p * n + p]) / (2 * apq);
        const t = Math.sign(theta || 1) / (Math.abs(theta) + Math.sqrt(theta * theta + 1));
        const c = 1 / Math.sqrt(t * t + 1);
        const s = t * c;
        for (let k = 0; k < n; k++) {
          const akp = a[k * n + p], akq = a[k * n + q];
          a[k * n + p] = c * akp - s * akq;
          a[k * n + q] = s * akp + c * akq;
        }
        for (let k = 0; k < n; k++) {
          const apk = a[p * n + k], aqk = a[q * n + k];
          a[p * n + k] = c * apk - s * aqk;
          a[q * n + k] = s * apk + c * aqk;
        }
        for (let k = 0; k < n; k++) {
          const vkp = v[k * n + p], vkq = v[k * n + q];
          v[k * n + p] = c * vkp - s * vkq;
          v[k * n + q] = s * vkp + c * vkq;
        }
      }
    }
  }
  const vals = Array.from({ length: n }, (_, i) => a[i * n + i]);
  return { vals, vecs: v };
}

/**
 * Truncated SVD of a rows x cols matrix M (Float64Array, row-major, already scaled) through its
 * Gram matrix: s [row][term] and t [term][column] with M ~ s t, the singular values split
 * evenly between them (sqrt(cols) normalisation, as the compressor).
 */
function truncatedSvd(M, rows, cols, terms) {
  const G = new Float64Array(rows * rows);
  for (let p = 0; p < rows; p++) {
    for (let q = p; q < rows; q++) {
      let acc = 0;
      const op = p * cols, oq = q * cols;
      for (let j = 0; j < cols; j++) acc += M[op + j] * M[oq + j];
      G[p * rows + q] = G[q * rows + p] = acc;
    }
  }
  const { vals, vecs } = jacobiEigen(G, rows);
  const order = vals.map((v, i) => [v, i]).sort((x, y) => y[0] - x[0]).map((x) => x[1]);
  const L = Math.min(terms, rows);
  const sBlk = new Float32Array(rows * L);
  const tBlk = new Float32Array(L * cols);
  const norm = Math.sqrt(cols);
  for (let k = 0; k < L; k++) {
    const idx = order[k];
    const sigma = Math.sqrt(Math.max(vals[idx], 0));
    if (sigma === 0) continue;
    for (let j = 0; j < cols; j++) {
      let acc = 0;
      for (let r = 0; r < rows; r++) acc += vecs[r * rows + idx] * M[r * cols + j];
      tBlk[k * cols + j] = (acc / sigma) * norm;
    }
    for (let r = 0; r < rows; r++) sBlk[r * L + k] = (vecs[r * rows + idx] * sigma) / norm;
  }
  return { s: sBlk, t: tBlk, terms: L };
}

/** Divides each column of M (rows x cols) by its RMS (floored at 1e-30); returns the scales. */
function scaleColumns(M, rows, cols) {
  const scale = new Float32Array(cols);
  for (let j = 0; j < cols; j++) {
    let ss = 0;
    for (let r = 0; r < rows; r++) ss += M[r * cols + j] ** 2;
    scale[j] = Math.max(Math.sqrt(ss / rows), 1e-30);
    for (let r = 0; r < rows; r++) M[r * cols + j] /= scale[j];
  }
  return scale;
}

const ELEMENT_BYTES = { u8: 1, f16: 2, f32: 4 };

/**
 * Serialise a container (docs/formats.md): `header` (its `blocks` replaced) and `blocks`
 * [[name, dtype, shape, bytes (Uint8Array)]] in that order, each at a 16-byte boundary after
 * the header; `version` at bytes 8..12; the CRC-32 at the end.
 */
export function writeContainer(header, blocks, { version = 1, headerPadding = 0 } = {}) {
  header = { ...header, blocks: {} };
  // The offsets depend on the header length and vice versa: grow the header until it fits.
  let hb = 0;
  let headerText = '';
  let dataEnd = 0;
  for (let iter = 0; iter < 16; iter++) {
    let off = 16 + hb;
    for (const [name, dtype, shape, bytes] of blocks) {
      const n = shape.reduce((x, y) => x * y, 1);
      if (bytes.length !== n * ELEMENT_BYTES[dtype]) throw new Error(`block ${name}: ${bytes.length} bytes for shape [${shape}] of ${dtype}`);
      header.blocks[name] = { dtype, shape, offset: off, bytes: bytes.length };
      off += Math.ceil(bytes.length / 16) * 16;
    }
    dataEnd = off;
    const text = JSON.stringify(header);
    const len = Buffer.byteLength(text);
    if (len <= hb) {
      headerText = text + ' '.repeat(hb - len);
      break;
    }
    hb = Math.ceil((16 + len + headerPadding) / 16) * 16 - 16;
  }
  if (!headerText) throw new Error('header layout did not converge');
  const total = dataEnd + 4;
  const out = new Uint8Array(total);
  const dv = new DataView(out.buffer);
  for (let i = 0; i < 8; i++) out[i] = 'SKYSVDMD'.charCodeAt(i);
  dv.setUint32(8, version, true);
  const hbytes = Buffer.from(headerText, 'utf8');
  dv.setUint32(12, hbytes.length, true);
  out.set(hbytes, 16);
  for (const [name, , , bytes] of blocks) out.set(bytes, header.blocks[name].offset);
  dv.setUint32(total - 4, crc32(out, 0, total - 4), true);
  return out;
}

/** Little-endian bytes of float values in dtype 'f16' or 'f32'. */
function floatBytes(data, dtype) {
  const out = new Uint8Array(data.length * ELEMENT_BYTES[dtype]);
  const dv = new DataView(out.buffer);
  for (let i = 0; i < data.length; i++) {
    if (dtype === 'f16') dv.setUint16(2 * i, floatToHalf(data[i]), true);
    else dv.setFloat32(4 * i, data[i], true);
  }
  return out;
}

/**
 * Serialise a model. blocks: {row_scale, s, t, column_scale, sun_transmittance} as
 * Float32Arrays; groups (optional, format version 2 when given): [{rows, terms, s, t}] in row
 * order, s [altitude][sun][term] and t [term][row in group][azimuth][rgb], replacing `terms`
 * and blocks s, t; aerial (optional): {axes: {azimuth, elevation, distance}, terms,
 * transmittance: {axes: {altitude, row, distance}, xyzToRgb}, blocks: {aerial_s, aerial_t,
 * aerial_column_scale, aerial_transmittance_depth, aerial_sky_sh}}, float blocks in the
 * model's precision (f16 or f32; docs/formats.md).
 */
export function writeModel({ axes, terms, precision = 'f16', blocks, groups = null, sun, hash = '5eed5eed5eed5eed', planet, headerPadding = 0, aerial = null }) {
  const { A, S, E, Z } = axes;
  const factorSpecs = groups
    ? groups.flatMap((g, i) => [[`g${i}_s`, precision, [A, S, g.terms], g.s], [`g${i}_t`, precision, [g.terms, g.rows, Z, 3], g.t]])
    : [['s', precision, [A, S, terms], blocks.s], ['t', precision, [terms, E, Z, 3], blocks.t]];
  const specs = [
    ['row_scale', 'f32', [A, S], blocks.row_scale],
    ...factorSpecs,
    ['column_scale', precision, [E, Z, 3], blocks.column_scale],
    ['sun_transmittance', precision, [A, S, 3], blocks.sun_transmittance],
  ];
  if (aerial) {
    const { elevation: ae, azimuth: az, distance: ad } = aerial.axes;
    const columns = [ae, az, ad - 1, 3];
    const b = aerial.blocks;
    const ta = aerial.transmittance.axes;
    specs.push(
      ['aerial_s', precision, [A, S, aerial.terms], b.aerial_s],
      ['aerial_t', precision, [aerial.terms, ...columns], b.aerial_t],
      ['aerial_column_scale', precision, columns, b.aerial_column_scale],
      ['aerial_transmittance_depth', precision, [ta.altitude, ta.row, ta.distance - 1, 3], b.aerial_transmittance_depth],
      ['aerial_sky_sh', precision, [A, S, 9, 3], b.aerial_sky_sh],
    );
  }
  let firstRow = 0;
  const header = {
    format: 'skysvd-model',
    version: groups ? 2 : 1,
    atmosphere: { name: 'fixture-analytic', hash },
    channels: ['r', 'g', 'b'],
    radiance_unit: 'W m^-2 sr^-1 (CIE 1931-weighted linear sRGB; luminance cd/m^2 = 683 * (0.2126 r + 0.7152 g + 0.0722 b))',
    planet: planet || { bottom_radius_m: R_BOTTOM, top_radius_m: R_TOP },
    altitude: { count: A, min_m: axes.altitude.min_m, max_m: axes.altitude.max_m, mapping: 'quadratic' },
    sun_elevation: { count: S, min_deg: axes.sun.min_deg, max_deg: axes.sun.max_deg, mapping: 'asinh' },
    sky_map: { azimuth_count: Z, elevation_count: E, azimuth_mapping: 'quadratic', elevation_mapping: 'horizon-sqrt' },
    sun,
    terms: groups ? groups.reduce((n, g) => n + g.terms, 0) : terms,
    ...(groups && { groups: groups.map((g) => ({ first_row: (firstRow += g.rows) - g.rows, rows: g.rows, terms: g.terms })) }),
    precision,
    transform: 'linear',
  };
  if (aerial) {
    header.aerial = {
      azimuth_count: aerial.axes.azimuth,
      elevation_count: aerial.axes.elevation,
      distance_count: aerial.axes.distance,
      distance_mapping: 'quadratic',
      terms: aerial.terms,
      float_terms: aerial.terms,
      transmittance: {
        altitude_count: aerial.transmittance.axes.altitude,
        row_count: aerial.transmittance.axes.row,
        distance_count: aerial.transmittance.axes.distance,
        row_mapping: 'ray-length-1.5',
        distance_mapping: 'power-1.5',
        xyz_to_rgb: aerial.transmittance.xyzToRgb,
      },
    };
  }
  const bytes = specs.map(([name, dtype, shape, data]) => [name, dtype, shape, floatBytes(data, dtype)]);
  return writeContainer(header, bytes, { version: header.version, headerPadding });
}

/**
 * A model with column groups made from a version-1 file (any precision, q8 included): group
 * i of `groups` ([{rows, terms}], in row order, covering every elevation row) keeps the first
 * `terms` (<= the file's) terms of the file's SVD over its rows: g{i}_s, g{i}_t and the q8
 * blocks g{i}_s_q8, g{i}_t_q8, g{i}_q8_codes cut from s, t, s_q8, t_q8, q8_codes (F_i = min(4,
 * L_i) float terms for q8, L_i otherwise); the other blocks as they are. With every group at
 * the file's terms it reconstructs exactly what the file does. One group gives a version-1
 * file (as the writer: version 2 only for several groups).
 */
export function regroup(bytes, groups, { headerPadding = 0 } = {}) {
  const dv = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  if (dv.getUint32(8, true) !== 1) throw new Error('regroup reads a version-1 file');
  const header = JSON.parse(Buffer.from(bytes.subarray(16, 16 + dv.getUint32(12, true))).toString('utf8'));
  const L = header.terms;
  const q8 = header.precision === 'q8';
  const lead = q8 ? Math.min(L, Q8_LEAD_TERMS) : L;
  const { altitude: { count: A }, sun_elevation: { count: S }, sky_map: { elevation_count: E, azimuth_count: Z } } = header;
  const raw = (name) => {
    const b = header.blocks[name];
    return bytes.subarray(b.offset, b.offset + b.bytes);
  };
  const elementBytes = (name) => ELEMENT_BYTES[header.blocks[name].dtype];
  /** Of a block [rows..., K] (K values per row): the first k of each row. */
  const leading = (name, K, k) => {
    const src = raw(name);
    const e = elementBytes(name);
    const rows = src.length / (K * e);
    const out = new Uint8Array(rows * k * e);
    for (let r = 0; r < rows; r++) out.set(src.subarray(r * K * e, (r * K + k) * e), r * k * e);
    return out;
  };
  /** Of a block [K, E, Z, 3]: terms 0..k over elevation rows [first, first + rows). */
  const band = (name, k, first, rows) => {
    const src = raw(name);
    const row = Z * 3 * elementBytes(name);
    const out = new Uint8Array(k * rows * row);
    for (let j = 0; j < k; j++) out.set(src.subarray((j * E + first) * row, (j * E + first + rows) * row), j * rows * row);
    return out;
  };
  if (groups.reduce((n, g) => n + g.rows, 0) !== E) throw new Error(`the groups must cover the ${E} elevation rows`);
  const dtype = (name) => header.blocks[name].dtype;
  const factorNames = new Set(['s', 't', 's_q8', 't_q8', 'q8_codes']);
  const factorBlocks = [];
  let first = 0;
  groups.forEach(({ rows, terms }, i) => {
    if (!(terms >= 1 && terms <= L)) throw new Error(`group ${i}: ${terms} terms, the file has ${L}`);
    const p = groups.length === 1 ? '' : `g${i}_`;
    const f = q8 ? Math.min(terms, Q8_LEAD_TERMS) : terms;
    const q = terms - f;
    factorBlocks.push([`${p}s`, dtype('s'), [A, S, f], leading('s', lead, f)], [`${p}t`, dtype('t'), [f, rows, Z, 3], band('t', f, first, rows)]);
    if (q > 0) {
      factorBlocks.push(
        [`${p}s_q8`, 'u8', [A, S, q], leading('s_q8', L - lead, q)],
        [`${p}t_q8`, 'u8', [q, rows, Z, 3], band('t_q8', q, first, rows)],
        [`${p}q8_codes`, 'f32', [q, 4], raw('q8_codes').subarray(0, q * 16)],
      );
    }
    first += rows;
  });
  const copy = (n) => [n, header.blocks[n].dtype, header.blocks[n].shape, raw(n)];
  const others = Object.keys(header.blocks).filter((n) => !factorNames.has(n) && n !== 'row_scale')
    .sort((a, b) => header.blocks[a].offset - header.blocks[b].offset);
  // Block order as the compressor writes it: row_scale, the factors, then the rest.
  const blocks = [copy('row_scale'), ...factorBlocks, ...others.map(copy)];
  const version = groups.length === 1 ? 1 : 2;
  const out = { ...header, version, terms: groups.reduce((n, g) => n + g.terms, 0) };
  delete out.float_terms;
  if (version === 1) {
    if (q8 || 'float_terms' in header) out.float_terms = q8 ? Math.min(groups[0].terms, Q8_LEAD_TERMS) : groups[0].terms;
  } else {
    first = 0;
    out.groups = groups.map(({ rows, terms }) => ({ first_row: (first += rows) - rows, rows, terms }));
  }
  return writeContainer(out, blocks, { version, headerPadding });
}

/**
 * The version-2 test model of the conformance tests (Node, browser, desktop): `bytes` (a
 * version-1 file) cut into three column groups — the rows below the horizon's two, those two,
 * the rows above — of different terms (all of them at the horizon, where the sky changes
 * fastest; fewer elsewhere), so each group's factors and term count matter. A file that is
 * already version 2 (a test model compressed with column groups) is returned as it is.
 */
export function groupedTestModel(bytes) {
  const m = loadModel(bytes);
  if (m.info.version === 2) return bytes;
  const { rows: E } = m.info.sky_map;
  const L = m.info.terms;
  return regroup(bytes, [
    { rows: E / 2 - 1, terms: Math.max(1, Math.ceil(L / 3)) },
    { rows: 2, terms: L },
    { rows: E / 2 - 1, terms: Math.max(1, Math.ceil(L / 2)) },
  ]);
}

/**
 * The reach test model of the conformance tests (Node, browser): a real bake by `bin` (the
 * skysvd binary) of viewpoints 0 to 100 km — above the atmosphere's 60 km top, where the sky
 * above the limb is space — on small axes, with an aerial perspective, into
 * `dir`/reach.skysvd; returns its bytes (about 10 s: the atmosphere's solve).
 */
export function reachTestModel(bin, dir) {
  const table = `${dir}/reach.skytable`;
  const model = `${dir}/reach.skysvd`;
  for (const args of [
    ['bake', '-q', '--altitudes', '3', '--altitude-max', '100000', '--sun-elevations', '6', '--sky-map', '16x16', '--aerial-grid', '8x16x9', '-o', table],
    ['compress', '-q', table, '-o', model, '--column-groups', 'one', '--offgrid-skies', '0'],
  ]) {
    const r = spawnSync(bin, args, { encoding: 'utf8' });
    if (r.status !== 0) throw new Error(`skysvd ${args[0]} of the reach test model failed: ${r.stderr}`);
  }
  return new Uint8Array(readFileSync(model));
}

const SCALE_HEIGHT_M = 8000;
const BETA0 = [0.046, 0.108, 0.265].map((t) => (t + 0.02) / SCALE_HEIGHT_M);

/**
 * The analytic optical depth (rgb) of the first d metres of a view ray from altitude h (m) at
 * elevation el (rad): an exponential atmosphere along a straight ray,
 * τ_c = β_c e^(-h/H) (H / μ)(1 - e^(-d μ / H)), μ = sin el, β_c = (τ_R,c + 0.02) / H, H = 8 km,
 * capped at 50.
 */
export function analyticOpticalDepth(h, el, d) {
  const mu = Math.sin(el);
  const x = (d * mu) / SCALE_HEIGHT_M;
  const path = Math.abs(x) < 1e-9 ? d : (SCALE_HEIGHT_M / mu) * (1 - Math.exp(-x));
  return BETA0.map((b) => Math.min(b * Math.exp(-h / SCALE_HEIGHT_M) * path, 50));
}

/**
 * The analytic fraction (per CIE XYZ channel) of the sky's radiance that the first d metres of
 * a view ray scatter toward the eye: the in-scatter in rgb, L_in,c(d) = s_c L_c (1 -
 * e^(-τ_c(d))) / (1 - e^(-τ_c(D))) (D the ray's length, s_c the analytic sky's in-scatter share
 * of the whole ray, 1 above the horizon), in XYZ over the whole ray's XYZ.
 */
export function analyticFraction(h, sunElDeg, relAz, el, d) {
  return fractionOfParts(analyticParts(h, sunElDeg, relAz, el), h, el, d);
}

/** analyticFraction for a direction whose analytic radiance is split as `parts`. */
function fractionOfParts({ inscatter, ground }, h, el, d) {
  const [D] = viewRayLength_m(R_BOTTOM, R_TOP, R_BOTTOM + h, Math.sin(el));
  const part = analyticOpticalDepth(h, el, Math.min(d, D));
  const whole = analyticOpticalDepth(h, el, D);
  const rgb = inscatter.map((v, c) => {
    const w = 1 - Math.exp(-whole[c]);
    return v * (w > 0 ? (1 - Math.exp(-part[c])) / w : 1);
  });
  const xyz = applyMatrix(LINEAR_SRGB_TO_XYZ, rgb);
  const all = applyMatrix(LINEAR_SRGB_TO_XYZ, inscatter.map((v, c) => v + ground[c]));
  return xyz.map((v, c) => (all[c] > 0 ? Math.min(Math.max(v / all[c], 0), 1) : 1));
}

/** The fixture's transmittance grid: 6 altitudes x 16 rows x 8 nodes. */
export const FIXTURE_TRANSMITTANCE = new TransmittanceAxes({ altitudeCount: 6, rowCount: 16, distanceCount: 8 });
/**
 * The fixture's A of T_rgb = A T_xyz: rows summing to 1 (a clear segment transmits everything)
 * with no negative entries, so the analytic τ (not a physical spectrum's XYZ averages) give a
 * monotone T_rgb; a real model's A (negative entries) is checked against the reference in Rust.
 */
export const FIXTURE_XYZ_TO_RGB = [
  [0.8, 0.15, 0.05],
  [0.1, 0.8, 0.1],
  [0.05, 0.15, 0.8],
];

/**
 * The analytic optical depths (taken as the XYZ channels') on the transmittance grid of
 * `tAxes` over `grid`'s altitude range: [altitude][row][node 1..n-1][channel].
 */
function transmittanceFixture(grid, tAxes) {
  const depth = new Float32Array(tAxes.shape.reduce((a, b) => a * b, 1));
  const altitudes = tAxes.altitudes(grid);
  const stored = tAxes.storedNodes;
  for (let a = 0; a < tAxes.altitudeCount; a++) {
    const h = altitudes.altitude_m(a);
    const g = rowGeometry(R_BOTTOM, R_TOP, h);
    for (let j = 0; j < tAxes.rowCount; j++) {
      const mu = tAxes.rowMu(j, g);
      const [D] = viewRayLength_m(R_BOTTOM, R_TOP, g.r, mu);
      for (let q = 1; q < tAxes.distanceCount; q++) {
        depth.set(analyticOpticalDepth(h, Math.asin(mu), D * tAxes.nodeFraction(tAxes.meetsGround(j), q)), ((a * tAxes.rowCount + j) * stored + q - 1) * 3);
      }
    }
  }
  return depth;
}

/**
 * The analytic aerial perspective on the fixture's grid (the rows of `grid`, directions of
 * `aerialAxes`), at the nodes d_k = D (k / (n - 1))^2 of each ray, compressed by the same
 * truncated SVD (column scaling only), with the sky SH of `skyModel` per row; the analytic
 * optical depths on FIXTURE_TRANSMITTANCE.
 */
function aerialFixture(grid, aerialAxes, terms, skyModel) {
  const { azimuth: NZ, elevation: NE, distance: ND } = aerialAxes;
  const ap = new AerialAxes({ azimuthCount: NZ, elevationCount: NE, distanceCount: ND });
  const directions = ap.directions(grid);
  const { altitudeCount: A, sunCount: S } = grid;
  const rows = A * S;
  const stored = ND - 1;
  const cols = NE * NZ * stored * 3;
  const M = new Float64Array(rows * cols);
  const sh = new Float32Array(rows * 27);
  const length = (h, el) => viewRayLength_m(R_BOTTOM, R_TOP, R_BOTTOM + h, Math.sin(el))[0];
  for (let a = 0; a < A; a++) {
    const h = grid.altitude_m(a);
    for (let s = 0; s < S; s++) {
      const se = grid.sun_rad(s) / DEG;
      const r = a * S + s;
      skyModel.skyMap(h, se).sh9(0).forEach((v, k) => sh.set(v, (r * 9 + k) * 3));
      for (let e = 0; e < NE; e++) {
        const el = directions.elevation_rad(e, h);
        for (let z = 0; z < NZ; z++) {
          const parts = analyticParts(h, se, directions.azimuth_rad(z), el);
          for (let k = 1; k < ND; k++) M.set(fractionOfParts(parts, h, el, length(h, el) * ap.nodeFraction(k)), r * cols + ((e * NZ + z) * stored + k - 1) * 3);
        }
      }
    }
  }
  const columnScale = scaleColumns(M, rows, cols);
  const svd = truncatedSvd(M, rows, cols, terms);
  return {
    axes: aerialAxes,
    terms: svd.terms,
    transmittance: {
      axes: { altitude: FIXTURE_TRANSMITTANCE.altitudeCount, row: FIXTURE_TRANSMITTANCE.rowCount, distance: FIXTURE_TRANSMITTANCE.distanceCount },
      xyzToRgb: FIXTURE_XYZ_TO_RGB,
    },
    blocks: { aerial_s: svd.s, aerial_t: svd.t, aerial_column_scale: columnScale, aerial_transmittance_depth: transmittanceFixture(grid, FIXTURE_TRANSMITTANCE), aerial_sky_sh: sh },
  };
}

/**
 * Build the analytic fixture and compress it. Returns the model file bytes. aerial: the aerial
 * perspective's grid and terms ({azimuth, elevation, distance, terms}), or null for none.
 */
export function makeFixtureModel({ A = 8, S = 32, E = 32, Z = 32, terms = 12, precision = 'f16', headerPadding = 0, aerial = { azimuth: 8, elevation: 16, distance: 8, terms: 8 } } = {}) {
  const axes = {
    A, S, E, Z,
    altitude: { count: A, min_m: 0, max_m: 20000, mapping: 'quadratic' },
    sun: { count: S, min_deg: -12, max_deg: 90, mapping: 'asinh' },
  };
  const grid = new Axes({
    altitudeCount: A, altitudeMin_m: 0, altitudeMax_m: 20000, sunCount: S, sunMin_rad: -12 * DEG, sunMax_rad: 90 * DEG,
    azimuthCount: Z, elevationCount: E, bottomRadius_m: R_BOTTOM,
  });
  const rows = A * S;
  const cols = E * Z * 3;
  const M = new Float64Array(rows * cols);
  const sunT = new Float32Array(rows * 3);
  for (let a = 0; a < A; a++) {
    const h = grid.altitude_m(a);
    for (let s = 0; s < S; s++) {
      const se = grid.sun_rad(s) / DEG;
      const r = a * S + s;
      const st = sunTransmittance(h, se);
      sunT.set(st, r * 3);
      for (let e = 0; e < E; e++) {
        const el = grid.elevation_rad(e, h);
        for (let z = 0; z < Z; z++) {
          const az = grid.azimuth_rad(z);
          const L = analyticSky(h, se, az, el);
          const j = (e * Z + z) * 3;
          M[r * cols + j] = L[0];
          M[r * cols + j + 1] = L[1];
          M[r * cols + j + 2] = L[2];
        }
      }
    }
  }
  // row and column scaling
  const rowScale = new Float32Array(rows);
  for (let r = 0; r < rows; r++) {
    let ss = 0;
    for (let j = 0; j < cols; j++) ss += M[r * cols + j] ** 2;
    rowScale[r] = Math.max(Math.sqrt(ss / cols), 1e-30);
    for (let j = 0; j < cols; j++) M[r * cols + j] /= rowScale[r];
  }
  const colScale = scaleColumns(M, rows, cols);
  const { s: sBlk, t: tBlk, terms: L } = truncatedSvd(M, rows, cols, terms);
  const model = {
    axes,
    terms: L,
    precision,
    headerPadding,
    sun: { angular_radius_rad: 0.004675, limb_darkening_u: 0.6, toa_irradiance_rgb: TOA },
    blocks: { row_scale: rowScale, s: sBlk, t: tBlk, column_scale: colScale, sun_transmittance: sunT },
  };
  if (!aerial) return writeModel(model);
  // The per-row sky SH of the aerial blocks come from the model's own reconstruction.
  const sky = loadModel(writeModel(model));
  const { terms: aerialTerms, ...aerialAxes } = aerial;
  return writeModel({ ...model, aerial: aerialFixture(grid, aerialAxes, aerialTerms, sky) });
}

// As a script with an output path (without one, e.g. when the test runner loads this file,
// it writes nothing).
if (process.argv[1] && fileURLToPath(import.meta.url) === process.argv[1] && process.argv.length > 2) {
  const args = process.argv.slice(2);
  const out = args.find((a, i) => !a.startsWith('--') && args[i - 1] !== '--terms');
  if (!out) throw new Error('usage: node fixture.mjs OUT.skysvd [--terms L] [--large]');
  const ti = args.indexOf('--terms');
  const opts = {};
  if (ti >= 0) opts.terms = parseInt(args[ti + 1], 10);
  if (args.includes('--large')) Object.assign(opts, { A: 16, S: 64, E: 64, Z: 64, terms: opts.terms || 12 });
  const t0 = Date.now();
  const bytes = makeFixtureModel(opts);
  writeFileSync(out, bytes);
  console.log(`wrote ${out}: ${bytes.length} bytes in ${Date.now() - t0} ms`);
}
