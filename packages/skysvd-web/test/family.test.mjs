// family.test.mjs — model families (docs/formats.md "Model families"): a family baked and
// compressed by the Rust CLI (SKYSVD_BIN), read here, its conditions selected with
// `withConditions`, and every answer checked against the Rust runtime's (`skysvd query
// --model` with condition columns): sky radiance and aerial segments (their transmittance
// blended in 1/V, the rest in ln V) at, between and beyond the baked conditions.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { mkdtempSync, readFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { spawnSync } from 'node:child_process';
import { loadModel, ModelError } from '../src/index.js';

const BIN = process.env.SKYSVD_BIN;
const skip = !BIN && 'set SKYSVD_BIN to bake a family with the Rust CLI';

function run(args, input = '') {
  const r = spawnSync(BIN, args, { input, encoding: 'utf8' });
  assert.equal(r.status, 0, `${args.join(' ')}: ${r.stderr}`);
  return r.stdout;
}

/** An earth family over visibilities 15 / 60 km and ground albedos 0.1 / 0.9 (orders 2, a small grid). */
function bakeFamily() {
  const dir = mkdtempSync(join(tmpdir(), 'skysvd-family-'));
  const shards = [['15', '0.9'], ['60', '0.9'], ['15', '0.1'], ['60', '0.1']].map(([visibility, albedo]) => {
    const out = join(dir, `v${visibility}-a${albedo}.skytable`);
    run(['bake', '-q', '--orders', '2', '--altitudes', '3', '--sun-elevations', '6', '--sky-map', '16x16',
      '--aerial-grid', '8x8x4', '--visibility-km', visibility, '--ground-albedo', albedo, '-o', out]);
    return out;
  });
  const model = join(dir, 'family.skysvd');
  run(['compress', '-q', ...shards, '-o', model, '--offgrid-skies', '0']);
  return model;
}

test('a family selects its conditions as the Rust runtime does', { skip }, () => {
  const path = bakeFamily();
  const family = loadModel(readFileSync(path));
  assert.equal(family.info.version, 4, 'a coded family');
  assert.deepEqual(family.info.condition_axes.map((a) => a.name), ['visibility_km', 'ground_albedo']);
  assert.deepEqual([...family.info.condition_axes[1].values], [0.1, 0.9]);
  assert.equal(family.info.conditions.ground_albedo, 0.9);
  const rows = [];
  for (const [visibility, albedo] of [['15', '0.1'], ['25', '0.35'], ['60', '0.9'], ['5', '1'], ['', '']]) {
    for (const [h, sun, az, el, d] of [[0, 30, 90, 10, 5000], [1200, 4, 0, 2, 40000], [3000, 60, 170, -20, ''], [500, -3, 30, 45, 1e5]]) {
      rows.push([h, sun, az, el, d, visibility, albedo]);
    }
  }
  const csv = `altitude_m,sun_elevation_deg,view_azimuth_deg,view_elevation_deg,distance_m,visibility_km,ground_albedo\n${rows.map((r) => r.join(',')).join('\n')}\n`;
  const rust = run(['query', '-q', '--model', path], csv).trim().split('\n').slice(1).map((l) => l.split(',').slice(7).map(Number));
  let worst = 0;
  rows.forEach(([h, sun, az, el, d, visibility, albedo], i) => {
    const number = (x) => (x === '' ? null : Number(x));
    const m = family.withConditions({ visibility_km: number(visibility), ground_albedo: number(albedo) });
    const ap = m.aerialPerspective(h, sun, az, el, d === '' ? Infinity : d);
    const got = [...ap.inscatter, ...ap.transmittance];
    const want = [...rust[i].slice(0, 3), ...rust[i].slice(4)];
    got.forEach((v, c) => {
      const rel = Math.abs(v - want[c]) / Math.max(Math.abs(want[c]), 1e-6);
      worst = Math.max(worst, rel);
      assert.ok(rel < 2e-5, `row ${i} (${rows[i]}) channel ${c}: ${v} vs Rust ${want[c]}`);
    });
  });
  console.log(`# family vs Rust: worst relative difference ${worst.toExponential(2)} over ${rows.length} segments`);
  // The selected model is one atmosphere at those conditions; the family itself is unchanged.
  const mid = family.withConditions({ ground_albedo: 0.5 });
  assert.equal(mid.info.conditions.ground_albedo, 0.5);
  assert.equal(family.info.conditions.ground_albedo, 0.9);
  assert.equal(family.withConditions({ ground_albedo: NaN }).info.conditions.ground_albedo, 0.9);
  assert.throws(() => family.withConditions({ ozone_du: 250 }), (e) => e instanceof ModelError
    && /ozone 250 DU was asked for, but the model holds a family varying only visibility_km, ground_albedo/.test(e.message));
});
