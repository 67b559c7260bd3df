// groups.test.mjs — models with column groups (format version 2): the reader and the CPU
// runtime reconstruct each group from its own factors, and the GPU packing of gpuData() (what
// renderer.js, three.js and the desktop test upload) sums, texel by texel, what skyMap() sums.
// Version-2 files are cut from version-1 ones (fixture.mjs regroup): with every group at the
// file's terms they must reconstruct exactly the file's sky; with fewer, each group's rows
// exactly what the file truncated to that many terms gives. Also on $SKYSVD_TEST_MODEL (the
// real q8 test model) when set; a test model that is already version 2 (compressed with column
// groups) is checked as it is by the packing test.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { loadModel } from '../src/index.js';
import { makeFixtureModel, regroup } from './fixture.mjs';

const f32 = Math.fround;
const VIEWPOINTS = [[0, 30], [1500, -3], [12000, 0.4], [20000, 80], [-10, -20]];

const models = [['fixture f16', makeFixtureModel({ A: 4, S: 8, E: 16, Z: 8, terms: 9, aerial: null })]];
if (process.env.SKYSVD_TEST_MODEL) models.push(['$SKYSVD_TEST_MODEL', new Uint8Array(readFileSync(process.env.SKYSVD_TEST_MODEL))]);

/** Bands of rows for a map of E rows: the horizon's two rows apart from the rest. */
const bands = (E) => [E / 2 - 1, 2, E / 2 - 1];

for (const [name, bytes] of models) {
  const file = loadModel(bytes);
  const { rows: E, cols: Z } = file.info.sky_map;
  const L = file.info.terms;
  const cut = file.info.version === 1 ? false : 'the file is version 2 already: nothing to cut';

  test(`${name}: groups at the file's terms reconstruct the file's sky exactly`, { skip: cut }, () => {
    const v2 = loadModel(regroup(bytes, bands(E).map((rows) => ({ rows, terms: L }))));
    assert.equal(v2.info.version, 2);
    assert.equal(v2.info.terms, 3 * L);
    assert.deepEqual(v2.info.groups, [
      { first_row: 0, rows: E / 2 - 1, terms: L }, { first_row: E / 2 - 1, rows: 2, terms: L }, { first_row: E / 2 + 1, rows: E / 2 - 1, terms: L },
    ]);
    for (const [h, sun] of VIEWPOINTS) {
      assert.deepEqual(v2.skyMap(h, sun).values, file.skyMap(h, sun).values, `viewpoint ${h} m, ${sun} deg`);
      assert.deepEqual(v2.l98(h, sun), file.l98(h, sun));
      assert.deepEqual(v2.sh9(h, sun, 40), file.sh9(h, sun, 40));
    }
  });

  test(`${name}: each group's rows are the file truncated to that group's terms`, { skip: cut }, () => {
    const layout = bands(E).map((rows, i) => ({ rows, terms: [Math.min(3, L), L, Math.max(1, L - 5)][i] }));
    const v2 = loadModel(regroup(bytes, layout));
    const truncated = layout.map((g) => loadModel(regroup(bytes, [{ rows: E, terms: g.terms }])));
    assert.equal(truncated[0].info.version, 1, 'one group is written as version 1');
    assert.equal(truncated[0].info.terms, layout[0].terms);
    for (const [h, sun] of VIEWPOINTS) {
      const got = v2.skyMap(h, sun).values;
      let first = 0;
      layout.forEach((g, i) => {
        const want = truncated[i].skyMap(h, sun).values;
        const [a, b] = [first * Z * 3, (first + g.rows) * Z * 3];
        assert.deepEqual(got.subarray(a, b), want.subarray(a, b), `group ${i} at ${h} m, ${sun} deg`);
        first += g.rows;
      });
      // The groups' s side by side in coefficients().
      const c = v2.coefficients(h, sun).s;
      let offset = 0;
      layout.forEach((g, i) => {
        assert.deepEqual(c.subarray(offset, offset + g.terms), truncated[i].coefficients(h, sun).s);
        offset += g.terms;
      });
    }
  });

  test(`${name}: gpuData's u_terms and u_s sum what skyMap sums (the shader on the CPU)`, () => {
    const layout = bands(E).map((rows, i) => ({ rows, terms: [Math.min(2, L), L, Math.max(1, L - 3)][i] }));
    for (const model of cut ? [file] : [file, loadModel(regroup(bytes, layout))]) {
      const g = model.gpuData();
      const largest = Math.max(...model.info.groups.map((x) => x.terms));
      assert.equal(g.termVectors, Math.ceil(largest / 4));
      assert.equal(g.layers, 4 * g.termVectors);
      assert.equal(g.t.length, g.layers * E * Z * 4);
      for (const [h, sun] of VIEWPOINTS) {
        const c = model.coefficients(h, sun);
        const w = g.termWeights(c.s);
        assert.equal(w.length, E * g.layers);
        const map = model.skyMap(h, sun).values;
        let worst = 0;
        for (let y = 0; y < E; y++) {
          for (let x = 0; x < Z; x++) {
            // skysvd_reconstruct: acc += w_k t_k over every layer, f32, in layer order.
            const acc = [0, 0, 0];
            for (let k = 0; k < g.layers; k++) {
              for (let ch = 0; ch < 3; ch++) acc[ch] = f32(acc[ch] + f32(w[y * g.layers + k] * g.t[((k * E + y) * Z + x) * 4 + ch]));
            }
            for (let ch = 0; ch < 3; ch++) {
              const value = model.info.transform === 'linear' ? acc[ch] : model.info.transform === 'log' ? Math.exp(acc[ch]) : Math.max(acc[ch], 0) ** 2.4;
              const got = value * g.columnScale[(y * Z + x) * 3 + ch] * c.rowScale;
              const want = map[(y * Z + x) * 3 + ch];
              worst = Math.max(worst, Math.abs(got - want) / (Math.abs(want) + 1e-6));
            }
          }
        }
        // Only the transform and the order of the scales' products differ (a few f32 ulp).
        assert.ok(worst < 1e-5, `${model.info.groups.length} group(s) at ${h} m, ${sun} deg: worst ${worst}`);
      }
      // Past a group's terms its rows hold zeros, in u_terms and in u_s.
      for (const grp of model.info.groups) {
        for (let k = grp.terms; k < g.layers; k++) {
          const a = (k * E + grp.first_row) * Z * 4;
          assert.ok(g.t.subarray(a, a + grp.rows * Z * 4).every((v) => v === 0), `layer ${k} in rows of a group of ${grp.terms} terms`);
        }
        const w = g.termWeights(model.coefficients(1000, 10).s);
        for (let y = grp.first_row; y < grp.first_row + grp.rows; y++) assert.ok(w.subarray(y * g.layers + grp.terms, (y + 1) * g.layers).every((v) => v === 0));
      }
    }
  });
}

test('the GPU limits: a model whose largest group needs more layers, or a map beyond the texture size, is refused by name', async () => {
  const { checkReconstructionLimits } = await import('../src/renderer.js');
  const bytes = makeFixtureModel({ A: 3, S: 5, E: 8, Z: 6, terms: 9, aerial: null });
  const grouped = loadModel(regroup(bytes, [{ rows: 4, terms: 3 }, { rows: 4, terms: 9 }])).gpuData();
  assert.equal(grouped.layers, 12);
  const gpu = (layers, size) => ({ MAX_ARRAY_TEXTURE_LAYERS: 1, MAX_TEXTURE_SIZE: 2, getParameter(p) { return p === 1 ? layers : size; } });
  assert.deepEqual(checkReconstructionLimits(gpu(12, 8), grouped), { layers: 12, size: 8 });
  assert.throws(() => checkReconstructionLimits(gpu(8, 8), grouped), /largest factor group has 9 terms, 12 texture layers .* allows only 8/);
  assert.throws(() => checkReconstructionLimits(gpu(8, 8), loadModel(bytes).gpuData()), /the model has 9 terms, 12 texture layers/);
  assert.throws(() => checkReconstructionLimits(gpu(256, 7), grouped), /sky map 6x8 .* texture size limit 7/);
});
