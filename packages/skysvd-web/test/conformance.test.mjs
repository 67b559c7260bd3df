// conformance.test.mjs — the package against the Rust runtime's conformance vectors.
//
//   SKYSVD_TEST_MODEL=target/test-model/small.skysvd \
//   SKYSVD_TEST_VECTORS=target/test-model/small.conformance node --test packages/skysvd-web/test/
//
// Every record of the file (format: crates/skysvd-runtime/src/conformance.rs) is checked
// through the package's public API, within the file's own tolerances. With SKYSVD_BIN also a
// version-2 model cut from the test model (column groups of different terms, fixture.mjs
// regroup), the test table compressed with the default codec (version 4) and a model reaching
// above the atmosphere, each against the vectors the binary writes for it.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync, writeFileSync, mkdtempSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { spawnSync } from 'node:child_process';
import { loadModel, crc32 } from '../src/index.js';
import { parseConformance } from './conformance_file.mjs';
import { groupedTestModel, reachTestModel } from './fixture.mjs';

const MODEL = process.env.SKYSVD_TEST_MODEL;
const VECTORS = process.env.SKYSVD_TEST_VECTORS;
const skip = !(MODEL && VECTORS) && 'set SKYSVD_TEST_MODEL and SKYSVD_TEST_VECTORS (scripts/test.sh does)';
const DEG = 180 / Math.PI;

test('every conformance record matches within the file\'s tolerances', { skip }, () => {
  checkVectors(new Uint8Array(readFileSync(MODEL)), readFileSync(VECTORS, 'utf8'));
});

test('a version-2 model (column groups) matches its conformance vectors', { skip: skip || (!process.env.SKYSVD_BIN && 'set SKYSVD_BIN to make the vectors') }, () => {
  const dir = mkdtempSync(join(tmpdir(), 'skysvd-v2-'));
  const bytes = groupedTestModel(new Uint8Array(readFileSync(MODEL)));
  writeFileSync(join(dir, 'v2.skysvd'), bytes);
  const r = spawnSync(process.env.SKYSVD_BIN, ['conformance', join(dir, 'v2.skysvd'), '-o', join(dir, 'v2.conformance')], { encoding: 'utf8' });
  assert.equal(r.status, 0, `skysvd conformance refused the version-2 model: ${r.stderr}`);
  const model = checkVectors(bytes, readFileSync(join(dir, 'v2.conformance'), 'utf8'));
  assert.equal(model.info.version, 2);
  assert.ok(model.info.groups.length > 1);
});

test('a model reaching above the atmosphere (space above the limb) matches its conformance vectors', { skip: !process.env.SKYSVD_BIN && 'set SKYSVD_BIN to bake it' }, () => {
  const dir = mkdtempSync(join(tmpdir(), 'skysvd-reach-'));
  const bytes = reachTestModel(process.env.SKYSVD_BIN, dir);
  const r = spawnSync(process.env.SKYSVD_BIN, ['conformance', join(dir, 'reach.skysvd'), '-o', join(dir, 'reach.conformance')], { encoding: 'utf8' });
  assert.equal(r.status, 0, r.stderr);
  const model = checkVectors(bytes, readFileSync(join(dir, 'reach.conformance'), 'utf8'));
  // From 100 km the sky above the top's tangent (-acos(6420 / 6460) = -6.379 deg) is space.
  const map = model.skyMap(100e3, 10);
  assert.ok(Math.abs(map.space_rad * DEG + 6.3793) < 1e-3, `${map.space_rad * DEG}`);
  assert.deepEqual(map.radiance(30, -6.3), [0, 0, 0]);
  assert.ok(map.radiance(30, -7.5)[2] > 0);
});

test('a coded model (version 4, deflated blocks) matches its conformance vectors', { skip: !(process.env.SKYSVD_BIN && process.env.SKYSVD_TEST_TABLE) && 'set SKYSVD_BIN and SKYSVD_TEST_TABLE (scripts/test.sh does)' }, () => {
  const dir = mkdtempSync(join(tmpdir(), 'skysvd-coded-'));
  const path = join(dir, 'coded.skysvd');
  for (const args of [
    ['compress', '-q', process.env.SKYSVD_TEST_TABLE, '-o', path, '--offgrid-skies', '0'],
    ['conformance', path, '-o', join(dir, 'coded.conformance')],
  ]) {
    const r = spawnSync(process.env.SKYSVD_BIN, args, { encoding: 'utf8' });
    assert.equal(r.status, 0, `skysvd ${args[0]}: ${r.stderr}`);
  }
  const model = checkVectors(new Uint8Array(readFileSync(path)), readFileSync(join(dir, 'coded.conformance'), 'utf8'));
  assert.equal(model.info.version, 4);
  assert.ok(model.info.groups.length > 1, 'the default column groups');
});

/** Checks every record of the vectors `text` made from the model file `bytes`; returns the model. */
function checkVectors(bytes, text) {
  const file = parseConformance(text);
  assert.equal(file.model.bytes, bytes.length, 'the vectors were made from another model file');
  assert.equal(file.model.crc, crc32(bytes, 0, bytes.length - 4).toString(16).padStart(8, '0'), 'the vectors were made from another model file');
  const model = loadModel(bytes);
  assert.equal(model.info.terms, file.model.terms);
  assert.equal(model.info.transform, file.model.transform);
  assert.equal(model.info.precision, file.model.precision);
  const { relative, absolute, codes } = file.tolerance;
  const counts = {};
  const failures = [];
  let worstRelative = 0;
  const near = (got, want, what) => {
    const bound = relative * Math.abs(want) + absolute;
    const err = Math.abs(got - want);
    worstRelative = Math.max(worstRelative, err / (Math.abs(want) + absolute));
    if (!(err <= bound)) failures.push(`${what}: got ${got}, expected ${want} (|diff| ${err.toExponential(2)} > ${bound.toExponential(2)})`);
  };
  for (const c of file.cases) {
    const h = c.altitude_m;
    const sunDeg = c.sun_elevation_rad * DEG;
    const sunAzDeg = c.sun_azimuth_rad * DEG;
    const map = model.skyMap(h, sunDeg);
    for (const r of c.records) {
      const where = `case ${c.line} / ${r.line}`;
      counts[r.kind] = (counts[r.kind] || 0) + 1;
      const f = r.numbers;
      switch (r.kind) {
        case 'texel': {
          const k = (f[0] * map.cols + f[1]) * 3;
          for (let ch = 0; ch < 3; ch++) near(map.values[k + ch], f[2 + ch], `${where} channel ${ch}`);
          break;
        }
        case 'radiance': {
          const got = model.radiance(h, sunDeg, f[0] * DEG, f[1] * DEG);
          for (let ch = 0; ch < 3; ch++) near(got[ch], f[2 + ch], `${where} channel ${ch}`);
          break;
        }
        case 'sun': {
          const got = [...model.sunRadiance(h, sunDeg), ...model.sunIrradiance(h, sunDeg), ...model.sunTransmittance(h, sunDeg)];
          got.forEach((v, i) => near(v, f[i], `${where} value ${i}`));
          break;
        }
        case 'l98':
          near(model.l98(h, sunDeg), f[0], where);
          break;
        case 'display': {
          const rgb = model.radiance(h, sunDeg, f[1] * DEG, f[2] * DEG);
          for (let ch = 0; ch < 3; ch++) {
            const got = model.displayCode(f[0] * rgb[ch]);
            if (!(Math.abs(got - f[3 + ch]) <= codes)) failures.push(`${where} channel ${ch}: code ${got}, expected ${f[3 + ch]}`);
          }
          break;
        }
        case 'irradiance': {
          const got = model.irradiance(h, sunDeg, sunAzDeg, [f[0], f[1], f[2]]);
          for (let ch = 0; ch < 3; ch++) near(got[ch], f[3 + ch], `${where} channel ${ch}`);
          break;
        }
        case 'sh9': {
          const got = model.sh9(h, sunDeg, sunAzDeg)[f[0]];
          for (let ch = 0; ch < 3; ch++) near(got[ch], f[1 + ch], `${where} channel ${ch}`);
          break;
        }
        case 'aerial': {
          const ap = model.aerialVolume(h, sunDeg).aerialPerspective(map, f[0], f[1], f[2]);
          [...ap.inscatter, ...ap.transmittance].forEach((v, i) => near(v, f[3 + i], `${where} value ${i}`));
          break;
        }
        case 'surface': {
          const light = model.surfaceLight(f[0], f[1] * DEG);
          const got = [...light.sun_transmittance, ...light.sun_irradiance, ...light.skyIrradiance([f[2], f[3], f[4]], c.sun_azimuth_rad)];
          got.forEach((v, i) => near(v, f[5 + i], `${where} value ${i}`));
          break;
        }
        default:
          failures.push(`${where}: unknown record kind '${r.kind}'`);
      }
    }
  }
  const kinds = ['texel', 'radiance', 'sun', 'l98', 'display', 'irradiance', 'sh9', ...(model.info.aerial ? ['aerial', 'surface'] : [])];
  for (const kind of kinds) {
    assert.ok(counts[kind] > 0, `the vectors hold no '${kind}' record`);
  }
  console.log(`# ${file.cases.length} cases, records ${JSON.stringify(counts)}, worst |diff| / (|expected| + absolute) ${worstRelative.toExponential(2)}`);
  assert.deepEqual(failures.slice(0, 20), [], `${failures.length} values out of tolerance`);
  return model;
}
