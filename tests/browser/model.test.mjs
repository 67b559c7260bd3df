// model.test.mjs — Node unit tests of the viewer's model parser (web/model.js); no browser.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import zlib from 'node:zlib';
import { readFileSync } from 'node:fs';
import { execFileSync } from 'node:child_process';
import {
  crc32, parseModel, halfToFloat, floatToHalf, interpolate, radianceAt, skyPercentile,
  azimuthFromF, azimuthToF, elevationFromF, elevationToF, horizonElevation,
  altitudeAt, altitudeCoord, sunElevationAt, sunElevationCoord, lerpIndex, ModelError,
} from '../../crates/skysvd-cli/web/model.js';
import { makeFixtureModel, writeModel, analyticSky } from './make_fixture.mjs';

const SMALL = { A: 3, S: 5, E: 8, Z: 6, terms: 3 };
const small = makeFixtureModel(SMALL);
const withCrc = (bytes) => {
  const b = Uint8Array.from(bytes);
  new DataView(b.buffer).setUint32(b.length - 4, crc32(b, 0, b.length - 4), true);
  return b;
};
const headerOf = (bytes) => {
  const n = new DataView(bytes.buffer, bytes.byteOffset).getUint32(12, true);
  return JSON.parse(Buffer.from(bytes.subarray(16, 16 + n)).toString('utf8'));
};
/** Re-encode `bytes` with a modified header (same length, space padded) and a fresh CRC. */
const patchHeader = (bytes, edit) => {
  const h = headerOf(bytes);
  edit(h);
  const n = new DataView(bytes.buffer, bytes.byteOffset).getUint32(12, true);
  const text = JSON.stringify(h);
  assert.ok(Buffer.byteLength(text) <= n, 'patched header must fit');
  const b = Uint8Array.from(bytes);
  b.set(Buffer.from(text.padEnd(n, ' '), 'utf8'), 16);
  return withCrc(b);
};

test('crc32 matches zlib and the standard check value', () => {
  assert.equal(crc32(Buffer.from('123456789')), 0xcbf43926);
  if (zlib.crc32) assert.equal(crc32(small, 0, small.length - 4), zlib.crc32(small.subarray(0, small.length - 4)));
});

test('half floats round-trip', () => {
  for (const v of [0, 1, -2, 0.5, 65504, 6.1035156e-5, 5.96e-8, 1234.5, -0.0001]) {
    const back = halfToFloat(floatToHalf(v));
    assert.ok(Math.abs(back - v) <= Math.abs(v) * 1e-3 + 6e-8, `${v} -> ${back}`);
  }
  assert.equal(halfToFloat(0x3c00), 1);
  assert.equal(halfToFloat(0xc000), -2);
  assert.equal(halfToFloat(0x7bff), 65504);
});

test('axis mappings invert', () => {
  for (const f of [0, 0.1, 0.37, 0.5, 0.8, 1]) {
    assert.ok(Math.abs(azimuthToF(azimuthFromF(f)) - f) < 1e-12);
    for (const h of [0, 1000, 20000]) {
      const d = horizonElevation(6360000, h);
      assert.ok(Math.abs(elevationToF(elevationFromF(f, d), d) - f) < 1e-9, `f=${f} h=${h}`);
    }
  }
  assert.equal(azimuthFromF(1), Math.PI);
  assert.ok(Math.abs(elevationFromF(0.5, -0.05) + 0.05) < 1e-15);
  assert.equal(elevationFromF(1, -0.05), Math.PI / 2);
  assert.equal(elevationFromF(0, -0.05), -Math.PI / 2);
  const alt = { count: 32, min_m: 0, max_m: 20000, mapping: 'quadratic' };
  const sun = { count: 128, min_deg: -12, max_deg: 90, mapping: 'asinh' };
  for (const i of [0, 5, 17, 31]) assert.ok(Math.abs(altitudeCoord(alt, altitudeAt(alt, i)) - i) < 1e-9);
  for (const i of [0, 40, 127]) assert.ok(Math.abs(sunElevationCoord(sun, sunElevationAt(sun, i)) - i) < 1e-9);
  assert.equal(altitudeCoord(alt, -5), 0);
  assert.equal(altitudeCoord(alt, 1e9), 31);
  assert.deepEqual(lerpIndex(31, 32), [30, 31, 1]);
  assert.deepEqual(lerpIndex(2.25, 32), [2, 3, 0.25]);
});

test('fixture parses and reconstructs the analytic sky', () => {
  const m = parseModel(makeFixtureModel());
  assert.equal(m.L, 12);
  assert.equal(m.header.format, 'skysvd-model');
  // at a grid node, the reconstruction is close to the analytic radiance
  const a = 4, s = 20;
  const h = altitudeAt(m.altitudeAxis, a);
  const se = sunElevationAt(m.sunAxis, s);
  const it = interpolate(m, h, se);
  const delta = horizonElevation(m.bottomRadius, h);
  let num = 0, den = 0;
  for (const [e, z] of [[20, 3], [25, 10], [28, 20], [31, 31], [10, 5]]) {
    const got = radianceAt(m, it, h, azimuthFromF(z / (m.Z - 1)), elevationFromF(e / (m.E - 1), delta));
    const want = analyticSky(h, se, azimuthFromF(z / (m.Z - 1)), elevationFromF(e / (m.E - 1), delta));
    for (let c = 0; c < 3; c++) { num += (got[c] - want[c]) ** 2; den += want[c] ** 2; }
  }
  assert.ok(Math.sqrt(num / den) < 0.05, `relative error ${Math.sqrt(num / den)}`);
  assert.ok(skyPercentile(m, it) > 0);
});

test('a model written by the Rust CLI parses (when SKYSVD_TEST_MODEL is set)', { skip: !process.env.SKYSVD_TEST_MODEL }, () => {
  const m = parseModel(new Uint8Array(readFileSync(process.env.SKYSVD_TEST_MODEL)));
  assert.ok(m.L >= 1);
  const it = interpolate(m, 1000, 30);
  const zen = radianceAt(m, it, 1000, Math.PI / 2, Math.PI / 2);
  assert.ok(zen[2] > 0, 'zenith radiance is positive');
});

test('the viewer decodes a CLI model to the radiance `skysvd query --model` gives', { skip: !(process.env.SKYSVD_TEST_MODEL && process.env.SKYSVD_BIN) }, () => {
  const path = process.env.SKYSVD_TEST_MODEL;
  const m = parseModel(new Uint8Array(readFileSync(path)));
  assert.equal(m.header.precision, 'q8', 'the compress default stores 8-bit terms');
  // Deterministic points over every axis, off the grid.
  const rows = [];
  for (let i = 0; i < 240; i++) {
    const f = (k) => ((i * [0.618034, 0.414214, 0.732051, 0.236068][k]) % 1);
    rows.push([20000 * f(0) ** 2, -10 + 100 * f(1), 360 * f(2), -80 + 169 * f(3)]);
  }
  const csv = ['altitude_m,sun_elevation_deg,view_azimuth_deg,view_elevation_deg', ...rows.map((r) => r.join(','))].join('\n');
  const out = execFileSync(process.env.SKYSVD_BIN, ['query', '--model', path, '-q'], { input: csv }).toString().trim().split('\n');
  assert.equal(out.length, rows.length + 1);
  const DEG = Math.PI / 180;
  rows.forEach(([h, sun, az, el], i) => {
    const want = out[i + 1].split(',').slice(4, 7).map(Number);
    const got = radianceAt(m, interpolate(m, h, sun), h, az * DEG, el * DEG);
    const scale = Math.max(...want.map(Math.abs), 1e-12);
    for (let c = 0; c < 3; c++) {
      // f32 sums and a fast pow in Rust, doubles in JS.
      assert.ok(Math.abs(got[c] - want[c]) <= 2e-3 * scale, `row ${i} channel ${c}: ${got[c]} vs ${want[c]}`);
    }
  });
});

const expectError = (bytes, re) => {
  assert.throws(() => parseModel(bytes), (e) => e instanceof ModelError && re.test(e.message), `expected ${re}`);
};

test('corrupt or inconsistent files give readable errors', () => {
  expectError(new Uint8Array(10), /too short/);
  expectError(withCrc(Uint8Array.from(Buffer.from('NOTAMODEL_______________________'))), /bad magic/);
  const v2 = Uint8Array.from(small);
  new DataView(v2.buffer).setUint32(8, 2, true);
  expectError(withCrc(v2), /unsupported model format version 2/);
  expectError(small.subarray(0, small.length - 100), /checksum mismatch|truncated/);
  const flipped = Uint8Array.from(small);
  flipped[flipped.length - 50] ^= 0xff;
  expectError(flipped, /checksum mismatch/);
  const badLen = Uint8Array.from(small);
  new DataView(badLen.buffer).setUint32(12, 1 << 30, true);
  expectError(badLen, /truncated/);
  expectError(patchHeader(small, (h) => { h.blocks.t.shape = [1, 2, 3, 3]; }), /shape/);
  expectError(patchHeader(small, (h) => { h.blocks.s.offset += 16; }), /spans|overlap|truncated/);
  expectError(patchHeader(small, (h) => { h.blocks.s.offset += 2; }), /multiple of 16/);
  expectError(patchHeader(small, (h) => { h.sky_map.elevation_mapping = 'linear'; }), /elevation_mapping/);
  expectError(patchHeader(small, (h) => { h.channels = ['x', 'y', 'z']; }), /channels/);
  expectError(patchHeader(small, (h) => { h.format = 'other'; }), /format/);
  const badJson = Uint8Array.from(small);
  badJson[16] = 0x7b; badJson[17] = 0x7b;
  expectError(withCrc(badJson), /header is not valid/);
});

test('non-finite data is rejected', () => {
  const m = parseModel(small);
  const h = headerOf(small);
  const b = Uint8Array.from(small);
  new DataView(b.buffer).setFloat32(h.blocks.column_scale.offset, NaN, true);
  expectError(withCrc(b), /non-finite/);
  assert.ok(m.columnScale.every(Number.isFinite));
});

test('f32 precision models are accepted', () => {
  const bytes = makeFixtureModel({ ...SMALL, precision: 'f32' });
  const m = parseModel(bytes);
  assert.equal(m.tHalf, null);
  assert.equal(m.header.blocks.t.dtype, 'f32');
  assert.ok(writeModel);
});
