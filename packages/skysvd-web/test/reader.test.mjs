// reader.test.mjs — the `.skysvd` reader: CRC, half floats, axes, the analytic fixture, and
// damaged or unusual files, each accepted or rejected exactly as the Rust reader does (checked
// against `skysvd conformance` when SKYSVD_BIN names the binary).
import { test } from 'node:test';
import assert from 'node:assert/strict';
import zlib from 'node:zlib';
import { mkdtempSync, writeFileSync, readFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { spawnSync } from 'node:child_process';
import { loadModel, ModelError, crc32 } from '../src/index.js';
import { halfToFloat, floatToHalf } from '../src/model.js';
import { Axes } from '../src/axes.js';
import { makeFixtureModel, analyticSky, regroup } from './fixture.mjs';

const DEG = Math.PI / 180;
const SMALL = { A: 3, S: 5, E: 8, Z: 6, terms: 3, headerPadding: 256 };
const small = makeFixtureModel(SMALL);
/** `small` as a version-2 file of three column groups (rows 0..3, 3..4, 4..8). */
const grouped = regroup(small, [{ rows: 3, terms: 3 }, { rows: 1, terms: 2 }, { rows: 4, terms: 1 }], { headerPadding: 256 });

const withCrc = (bytes) => {
  const b = Uint8Array.from(bytes);
  new DataView(b.buffer).setUint32(b.length - 4, crc32(b, 0, b.length - 4), true);
  return b;
};
const headerLength = (bytes) => new DataView(bytes.buffer, bytes.byteOffset).getUint32(12, true);
const headerOf = (bytes) => JSON.parse(Buffer.from(bytes.subarray(16, 16 + headerLength(bytes))).toString('utf8'));
/** `bytes` with an edited header (same length, space padded) and a fresh CRC. */
const patchHeader = (bytes, edit) => {
  const h = headerOf(bytes);
  edit(h);
  const n = headerLength(bytes);
  const text = JSON.stringify(h);
  assert.ok(Buffer.byteLength(text) <= n, 'the patched header must fit');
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

test('axis mappings invert (axes.rs mappings_invert)', () => {
  const a = new Axes({ altitudeCount: 32, altitudeMin_m: 0, altitudeMax_m: 20e3, sunCount: 128, sunMin_rad: -12 * DEG, sunMax_rad: 90 * DEG, azimuthCount: 64, elevationCount: 64, bottomRadius_m: 6360e3 });
  assert.equal(a.validate(), null);
  for (let i = 0; i < 32; i++) assert.ok(Math.abs(a.altitudeCoord(a.altitude_m(i)) - i) < 1e-9);
  for (let i = 0; i < 128; i++) assert.ok(Math.abs(a.sunCoord(a.sun_rad(i)) - i) < 1e-6);
  for (let i = 0; i < 64; i++) {
    assert.ok(Math.abs(a.azimuthCoord(a.azimuth_rad(i)) - i) < 1e-9);
    assert.ok(Math.abs(a.azimuthCoord(-a.azimuth_rad(i)) - i) < 1e-9);
    for (const h of [0, 7000, 20e3]) assert.ok(Math.abs(a.elevationCoord(a.elevation_rad(i, h), h) - i) < 1e-9);
  }
  // The horizon lies between the two middle rows, at -3.52 deg from 12 km.
  assert.ok(Math.abs(a.horizon_rad(12e3) / DEG + 3.52) < 0.05);
  assert.ok(a.elevation_rad(31, 12e3) < a.horizon_rad(12e3) && a.elevation_rad(32, 12e3) > a.horizon_rad(12e3));
});

test('the fixture reconstructs its analytic sky', () => {
  const m = loadModel(makeFixtureModel({ aerial: null }));
  assert.equal(m.info.terms, 12);
  assert.equal(m.info.aerial, null);
  const a = new Axes({ altitudeCount: 8, altitudeMin_m: 0, altitudeMax_m: 20000, sunCount: 32, sunMin_rad: -12 * DEG, sunMax_rad: 90 * DEG, azimuthCount: 32, elevationCount: 32, bottomRadius_m: 6360000 });
  const h = a.altitude_m(4);
  const sun = a.sun_rad(20) / DEG;
  const map = m.skyMap(h, sun);
  let num = 0;
  let den = 0;
  for (const [e, z] of [[20, 3], [25, 10], [28, 20], [31, 31], [10, 5]]) {
    const got = map.lookup(z, e);
    const want = analyticSky(h, sun, a.azimuth_rad(z), a.elevation_rad(e, h));
    for (let c = 0; c < 3; c++) {
      num += (got[c] - want[c]) ** 2;
      den += want[c] ** 2;
    }
  }
  assert.ok(Math.sqrt(num / den) < 0.05, `relative error ${Math.sqrt(num / den)}`);
  assert.ok(m.l98(h, sun) > 0);
  // The one-direction query is the map's lookup; the mirror image is the same radiance.
  assert.deepEqual(m.radiance(h, sun, 40, 10), map.radiance(40, 10));
  assert.deepEqual(m.radiance(h, sun, -40, 10), map.radiance(40, 10));
  // Out-of-range and NaN viewpoints clamp, as in Rust.
  assert.deepEqual(m.skyMap(-50, sun).values, m.skyMap(0, sun).values);
  assert.deepEqual(m.skyMap(NaN, NaN).values, m.skyMap(0, -12).values);
});

// Each damaged or unusual file: what the reader must say (null: accept it).
const VARIANTS = [
  ['too short', () => new Uint8Array(10), /truncated: 10 bytes/],
  ['wrong magic', () => withCrc(Uint8Array.from(Buffer.from('NOTAMODEL_______________________'))), /wrong magic/],
  ['version 5', () => { const b = Uint8Array.from(small); new DataView(b.buffer).setUint32(8, 5, true); return withCrc(b); }, /unknown version 5 \(this reader reads versions 1 to 4\)/],
  ['version 0', () => { const b = Uint8Array.from(small); new DataView(b.buffer).setUint32(8, 0, true); return withCrc(b); }, /unknown version 0/],
  ['cut short', () => small.subarray(0, small.length - 100), /truncated/],
  ['a flipped byte', () => { const b = Uint8Array.from(small); b[b.length - 50] ^= 0xff; return b; }, /checksum mismatch/],
  ['header longer than the file', () => { const b = Uint8Array.from(small); new DataView(b.buffer).setUint32(12, 1 << 30, true); return b; }, /truncated: header/],
  ['header not JSON', () => { const b = Uint8Array.from(small); b[16] = 0x7b; b[17] = 0x7b; return withCrc(b); }, /not a JSON object/],
  ['t of the wrong shape', () => patchHeader(small, (h) => { h.blocks.t.shape = [1, 2, 3, 3]; }), /block 't' has shape/],
  ['block past the end', () => patchHeader(small, (h) => { h.blocks.s.offset += 1 << 20; }), /truncated: the header's blocks need/],
  ['row_scale in f16', () => patchHeader(small, (h) => { h.blocks.row_scale.dtype = 'f16'; }), /block 'row_scale' has dtype 'f16', expected 'f32'/],
  ['block size wrong', () => patchHeader(small, (h) => { h.blocks.s.bytes -= 2; }), /block 's' holds/],
  ['elevation mapping linear', () => patchHeader(small, (h) => { h.sky_map.elevation_mapping = 'linear'; }), /sky_map.elevation_mapping 'linear' is not supported/],
  ['altitude mapping linear', () => patchHeader(small, (h) => { h.altitude.mapping = 'linear'; }), /altitude.mapping 'linear' is not supported/],
  ['sun mapping linear', () => patchHeader(small, (h) => { h.sun_elevation.mapping = 'linear'; }), /sun_elevation.mapping 'linear' is not supported/],
  ['one altitude', () => patchHeader(small, (h) => { h.altitude.count = 1; }), /altitude count: 1 is outside/],
  ['odd elevation count', () => patchHeader(small, (h) => { h.sky_map.elevation_count = 7; }), /must be even/],
  ['count not an integer', () => patchHeader(small, (h) => { h.sky_map.azimuth_count = 6.5; }), /azimuth_count = 6.5 is not a count/],
  ['a top below the ground', () => patchHeader(small, (h) => { h.planet.top_radius_m = h.planet.bottom_radius_m - 1000; }), /top is not above the ground/],
  ['altitudes above the highest viewpoint', () => patchHeader(small, (h) => { h.altitude.max_m = 2e6; }), /altitudes above 1000000 m/],
  ['channels', () => patchHeader(small, (h) => { h.channels = ['x', 'y', 'z']; }), /channels/],
  ['no transform', () => patchHeader(small, (h) => { delete h.transform; }), /header lacks 'transform'/],
  ['unknown transform', () => patchHeader(small, (h) => { h.transform = 'cubic'; }), /invalid transform: 'cubic'/],
  ['unknown precision', () => patchHeader(small, (h) => { h.precision = 'f64'; }), /invalid precision: 'f64'/],
  ['no terms', () => patchHeader(small, (h) => { h.terms = 0; }), /terms must be a count/],
  ['hash not hexadecimal', () => patchHeader(small, (h) => { h.atmosphere.hash = 'xyz'; }), /atmosphere.hash 'xyz' is not hexadecimal/],
  ['sun too large', () => patchHeader(small, (h) => { h.sun.angular_radius_rad = 0.2; }), /sun angular radius/],
  ['limb darkening above 1', () => patchHeader(small, (h) => { h.sun.limb_darkening_u = 1.5; }), /limb darkening/],
  ['two toa values', () => patchHeader(small, (h) => { h.sun.toa_irradiance_rgb = [1, 2]; }), /toa_irradiance_rgb must hold 3 numbers/],
  ['NaN in column_scale', () => { const b = Uint8Array.from(small); new DataView(b.buffer).setUint16(headerOf(small).blocks.column_scale.offset, 0x7e00, true); return withCrc(b); }, /block 'column_scale' holds non-finite values/],
  ['negative row_scale', () => { const b = Uint8Array.from(small); new DataView(b.buffer).setFloat32(headerOf(small).blocks.row_scale.offset, -1, true); return withCrc(b); }, /row_scale holds negative values/],
  // Accepted by the Rust reader (and so here), though an older viewer refused them.
  ['no format or version keys', () => patchHeader(small, (h) => { delete h.format; delete h.version; }), null],
  ['toa with an extra non-number', () => patchHeader(small, (h) => { h.sun.toa_irradiance_rgb = [1, 2, 'x', 3]; }), null],
  ['hash with a plus sign', () => patchHeader(small, (h) => { h.atmosphere.hash = '+5eed'; }), null],
  ['header length not a multiple of 16', () => { const b = Uint8Array.from(small); new DataView(b.buffer).setUint32(12, headerLength(small) - 8, true); return withCrc(b); }, /header length \d+ is not a multiple of 16/],
  ['a block inside the header', () => patchHeader(small, (h) => { h.blocks.extra = { dtype: 'u8', shape: [1], offset: 16, bytes: 1 }; }), /block 'extra' starts at byte 16, not on a 16-byte boundary after the header/],
  ['a misaligned block', () => patchHeader(small, (h) => { h.blocks.s.offset += 2; }), /block 's' starts at byte \d+, not on a 16-byte boundary/],
  ['overlapping blocks', () => patchHeader(small, (h) => { h.blocks.t.offset = h.blocks.s.offset; }), /overlaps block/],
  ['blocks not an object', () => patchHeader(small, (h) => { h.blocks = [1]; }), /'blocks' is not an object/],
  ['a block without a byte count', () => patchHeader(small, (h) => { delete h.blocks.s.bytes; }), /block 's' lacks a byte count 'bytes'/],
  ['sun below 1e-5 rad', () => patchHeader(small, (h) => { h.sun.angular_radius_rad = 5e-6; }), /below 1e-5 rad/],
  ['sun transmittance above 1.05', () => { const b = Uint8Array.from(small); new DataView(b.buffer).setUint16(headerOf(small).blocks.sun_transmittance.offset, floatToHalf(2), true); return withCrc(b); }, /sun_transmittance holds values outside/],
  ['radiance beyond 1e30', () => { const b = Uint8Array.from(small); new DataView(b.buffer).setFloat32(headerOf(small).blocks.row_scale.offset, 1e35, true); return withCrc(b); }, /can reconstruct radiance up to/],
  // The optional aerial perspective (aerial/model.rs `AerialModel::read`).
  ['no aerial field (its blocks unknown, ignored)', () => patchHeader(small, (h) => { delete h.aerial; }), null],
  ['aerial not an object', () => patchHeader(small, (h) => { h.aerial = 5; }), /aerial.azimuth_count must be a count in 0..=4096/],
  ['aerial azimuth count 1', () => patchHeader(small, (h) => { h.aerial.azimuth_count = 1; }), /aerial azimuth count: 1 is outside 2..=256/],
  ['aerial elevation count odd', () => patchHeader(small, (h) => { h.aerial.elevation_count = 15; }), /aerial elevation count: 15 must be even/],
  ['aerial distance count 5000', () => patchHeader(small, (h) => { h.aerial.distance_count = 5000; }), /aerial.distance_count must be a count in 0..=4096/],
  ['aerial distance mapping linear', () => patchHeader(small, (h) => { h.aerial.distance_mapping = 'linear'; }), /aerial.distance_mapping .*linear.* is not "quadratic"/],
  ['aerial without terms', () => patchHeader(small, (h) => { delete h.aerial.terms; }), /aerial.terms must be a count/],
  ['aerial with 0 terms', () => patchHeader(small, (h) => { h.aerial.terms = 0; }), /aerial.terms must be a count in 1..=4096/],
  ['aerial_sky_sh missing', () => patchHeader(small, (h) => { delete h.blocks.aerial_sky_sh; }), /missing block 'aerial_sky_sh'/],
  ['aerial_t of the wrong shape', () => patchHeader(small, (h) => { h.blocks.aerial_t.shape[1] = 4; }), /block 'aerial_t' has shape/],
  ['aerial_s in u8', () => patchHeader(small, (h) => { h.blocks.aerial_s.dtype = 'u8'; }), /block 'aerial_s' has dtype 'u8', expected 'f16'/],
  ['negative aerial column scale', () => { const b = Uint8Array.from(small); new DataView(b.buffer).setUint16(headerOf(small).blocks.aerial_column_scale.offset, floatToHalf(-1), true); return withCrc(b); }, /aerial_column_scale holds negative values/],
  ['optical depth above 50', () => { const b = Uint8Array.from(small); new DataView(b.buffer).setUint16(headerOf(small).blocks.aerial_transmittance_depth.offset + 2, floatToHalf(60), true); return withCrc(b); }, /aerial_transmittance_depth entry 1 is 60 \(outside 0..=50\)/],
  ['negative optical depth', () => { const b = Uint8Array.from(small); new DataView(b.buffer).setUint16(headerOf(small).blocks.aerial_transmittance_depth.offset, floatToHalf(-0.5), true); return withCrc(b); }, /aerial_transmittance_depth entry 0 is -0.5/],
  ['a model from before the transmittance grid', () => patchHeader(small, (h) => { delete h.aerial.transmittance; }), /aerial.transmittance is missing: .* compress its table again/],
  ['aerial transform log (no zero for node 0)', () => patchHeader(small, (h) => { h.aerial.transform = 'log'; }), /aerial.transform "log" is not "gamma" or "linear"/],
  ['aerial transform not a string', () => patchHeader(small, (h) => { h.aerial.transform = 2.4; }), /aerial.transform 2.4 is not "gamma" or "linear"/],
  ['aerial transform gamma', () => patchHeader(small, (h) => { h.aerial.transform = 'gamma'; }), null],
  ['transmittance rows odd', () => patchHeader(small, (h) => { h.aerial.transmittance.row_count = 15; }), /transmittance row count: 15 must be even/],
  ['transmittance row mapping other', () => patchHeader(small, (h) => { h.aerial.transmittance.row_mapping = 'horizon-sqrt'; }), /aerial.transmittance.row_mapping .*horizon-sqrt.* is not "ray-length-1.5"/],
  ['transmittance matrix not 3 x 3', () => patchHeader(small, (h) => { h.aerial.transmittance.xyz_to_rgb.pop(); }), /xyz_to_rgb must be 3 rows of 3 numbers/],
  ['transmittance matrix row not summing to 1', () => patchHeader(small, (h) => { h.aerial.transmittance.xyz_to_rgb[1][0] += 0.01; }), /xyz_to_rgb row 1 sums to .*, not 1/],
  ['aerial_transmittance_depth of the wrong shape', () => patchHeader(small, (h) => { h.aerial.transmittance.row_count = 14; }), /block 'aerial_transmittance_depth' has shape/],
  // Version 2: column groups (model.rs `read_group_layout`), each group's blocks g{i}_*.
  ['version 2 with three groups', () => grouped, null],
  // Version 3: a model family (conditions.rs `ConditionGrid`, model.rs `from_container`).
  ['groups called version 3 without condition_axes', () => { const b = Uint8Array.from(grouped); new DataView(b.buffer).setUint32(8, 3, true); return withCrc(b); }, /a version-3 file \(a model family\) needs condition_axes/],
  ['condition_axes in a version-2 file', () => patchHeader(grouped, (h) => { h.condition_axes = [{ name: 'ground_albedo', values: [0, 1] }]; }), /condition_axes need a version-3 file, not version 2/],
  ['condition_axes not a list', () => patchHeader(grouped, (h) => { h.condition_axes = 5; }), /invalid condition_axes: is not an array/],
  ['an unknown condition axis', () => patchHeader(grouped, (h) => { h.condition_axes = [{ name: 'haze', values: [0, 1] }]; }), /invalid condition_axes: \[0\]: unknown condition 'haze'/],
  ['a condition axis of one value', () => patchHeader(grouped, (h) => { h.condition_axes = [{ name: 'ozone_du', values: [300] }]; }), /'ozone_du': 1 values \(2..=64 expected\)/],
  ['condition values decreasing', () => patchHeader(grouped, (h) => { h.condition_axes = [{ name: 'ozone_du', values: [300, 200] }]; }), /'ozone_du': values must increase within 0..=1000 DU/],
  ['a condition axis twice', () => patchHeader(grouped, (h) => { h.condition_axes = [{ name: 'ground_albedo', values: [0, 1] }, { name: 'ground_albedo', values: [0, 1] }]; }), /\[1\]: 'ground_albedo' appears twice/],
  ['conditions of an unknown name', () => patchHeader(small, (h) => { h.atmosphere.conditions = { haze: 1 }; }), /invalid atmosphere.conditions: unknown condition 'haze'/],
  ['an albedo out of range', () => patchHeader(small, (h) => { h.atmosphere.conditions = { ground_albedo: 2 }; }), /invalid atmosphere.conditions: invalid ground_albedo: 2 is outside 0..=1/],
  ['an ozone column not a number', () => patchHeader(small, (h) => { h.atmosphere.conditions = { ozone_du: 'x' }; }), /invalid atmosphere.conditions: ozone_du is not a number/],
  ['conditions not an object', () => patchHeader(small, (h) => { h.atmosphere.conditions = [1]; }), /invalid atmosphere.conditions: is not an object/],
  ['conditions of the earth preset', () => patchHeader(small, (h) => { h.atmosphere.conditions = { visibility_km: 217.3, ozone_du: 300.03, ground_albedo: 0.1 }; }), null],
  ['version 1 with a groups field (ignored)', () => patchHeader(small, (h) => { h.groups = [{ first_row: 5, rows: 1, terms: 1 }]; }), null],
  ['version-1 blocks called version 2', () => { const b = Uint8Array.from(small); new DataView(b.buffer).setUint32(8, 2, true); return withCrc(b); }, /header lacks 'groups'/],
  ['groups not a list', () => patchHeader(grouped, (h) => { h.groups = { first_row: 0 }; }), /groups must be a list of 1..=8 groups/],
  ['no groups', () => patchHeader(grouped, (h) => { h.groups = []; }), /groups must be a list of 1..=8 groups/],
  ['a gap between groups', () => patchHeader(grouped, (h) => { h.groups[1].first_row = 4; }), /groups\[1\] starts at row 4, not at row 3 where the previous group ends/],
  ['overlapping groups', () => patchHeader(grouped, (h) => { h.groups[1].first_row = 2; }), /groups\[1\] starts at row 2, not at row 3/],
  ['groups not from row 0', () => patchHeader(grouped, (h) => { h.groups[0].first_row = 1; }), /groups\[0\] starts at row 1, not at row 0/],
  ['groups out of order', () => patchHeader(grouped, (h) => { h.groups.reverse(); }), /groups\[0\] starts at row 4, not at row 0/],
  ['groups short of the last row', () => patchHeader(grouped, (h) => { h.groups[2].rows = 3; }), /groups cover rows 0..7 of the sky map's 8/],
  ['a group past the last row', () => patchHeader(grouped, (h) => { h.groups[2].rows = 5; }), /groups\[2\].rows must be a count in 1..=4/],
  ['a group of no rows', () => patchHeader(grouped, (h) => { h.groups[1].rows = 0; }), /groups\[1\].rows must be a count in 1..=5/],
  ['a group without terms', () => patchHeader(grouped, (h) => { delete h.groups[2].terms; }), /groups\[2\].terms must be a count in 1..=4096/],
  ['a group of 0 terms', () => patchHeader(grouped, (h) => { h.groups[0].terms = 0; }), /groups\[0\].terms must be a count in 1..=4096/],
  ['a group of too many terms', () => patchHeader(grouped, (h) => { h.groups[0].terms = 5000; }), /groups\[0\].terms must be a count in 1..=4096/],
  ['a group not an object', () => patchHeader(grouped, (h) => { h.groups[1] = 3; }), /groups\[1\].first_row must be a count/],
  ['a group block missing', () => patchHeader(grouped, (h) => { delete h.blocks.g1_t; }), /missing block 'g1_t'/],
  ['unprefixed blocks in version 2', () => patchHeader(grouped, (h) => { h.blocks.s = h.blocks.g0_s; delete h.blocks.g0_s; }), /missing block 'g0_s'/],
  ["a group's t over every row", () => patchHeader(grouped, (h) => { h.blocks.g1_t.shape = [2, 8, 6, 3]; }), /block 'g1_t' has shape \[2, 8, 6, 3\], the header's axes need \[2, 1, 6, 3\]/],
  ["a group's s with the wrong terms", () => patchHeader(grouped, (h) => { h.groups[1].terms = 3; }), /block 'g1_s' has shape \[3, 5, 2\], the header's axes need \[3, 5, 3\]/],
  ['a group past the file', () => patchHeader(grouped, (h) => { h.groups[0].terms = 4; }), /block 'g0_s' has shape/],
  ['NaN in g2_t', () => { const b = Uint8Array.from(grouped); new DataView(b.buffer).setUint16(headerOf(grouped).blocks.g2_t.offset + 4, 0x7e00, true); return withCrc(b); }, /block 'g2_t' holds non-finite values/],
  ['a sum beyond 1e30 in group 1', () => {
    const b = regroup(makeFixtureModel({ ...SMALL, precision: 'f32' }), [{ rows: 3, terms: 3 }, { rows: 5, terms: 3 }]);
    new DataView(b.buffer).setFloat32(headerOf(b).blocks.g1_t.offset + 8, 1e36, true);
    return withCrc(b);
  }, /group 1: its factors can sum to .* in column 2,/],
  ['NaN in aerial_t', () => { const b = Uint8Array.from(small); new DataView(b.buffer).setUint16(headerOf(small).blocks.aerial_t.offset + 10, 0x7e00, true); return withCrc(b); }, /block 'aerial_t' holds non-finite values/],
];

test('damaged and unusual files: accepted or rejected with a message naming the problem', () => {
  for (const [name, make, pattern] of VARIANTS) {
    const bytes = make();
    if (pattern === null) {
      assert.doesNotThrow(() => loadModel(bytes), `${name} must be accepted`);
      continue;
    }
    assert.throws(() => loadModel(bytes), (e) => {
      assert.ok(e instanceof ModelError, `${name}: ${e}`);
      assert.match(e.message, pattern, name);
      return true;
    }, name);
  }
  assert.throws(() => loadModel('not bytes'), /ArrayBuffer or a Uint8Array/);
});

test('the Rust reader agrees on every variant', { skip: !process.env.SKYSVD_BIN && 'set SKYSVD_BIN to compare with the Rust reader' }, () => {
  const dir = mkdtempSync(join(tmpdir(), 'skysvd-variants-'));
  for (const [name, make, pattern] of VARIANTS) {
    const file = join(dir, 'variant.skysvd');
    writeFileSync(file, make());
    const r = spawnSync(process.env.SKYSVD_BIN, ['conformance', file, '-o', join(dir, 'out.txt')], { encoding: 'utf8' });
    if (pattern === null) assert.equal(r.status, 0, `${name}: Rust rejects it: ${r.stderr}`);
    else assert.notEqual(r.status, 0, `${name}: Rust accepts it`);
  }
  // And the fixture itself, in f16 and f32.
  for (const precision of ['f16', 'f32']) {
    const file = join(dir, `fixture-${precision}.skysvd`);
    writeFileSync(file, makeFixtureModel({ ...SMALL, precision }));
    const r = spawnSync(process.env.SKYSVD_BIN, ['conformance', file, '-o', join(dir, 'out.txt')], { encoding: 'utf8' });
    assert.equal(r.status, 0, r.stderr);
    assert.equal(loadModel(readFileSync(file)).info.precision, precision);
  }
});
