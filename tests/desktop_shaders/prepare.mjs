// prepare.mjs — inputs of the desktop-shader check (run.py), for the test model and for a
// version-2 model (column groups) cut from it (fixture.mjs groupedTestModel; its vectors from
// `skysvd conformance`, the binary $SKYSVD_BIN or target/release/skysvd): per model, its GPU
// textures as the web renderer uploads them (model.gpuData(): u_terms, column scale) and, per
// conformance case, the texels of u_s (the interpolated s_g,k of each row's group), row scale
// and horizon (the package's CPU runtime, itself checked against the vectors), the case's
// texel and radiance records; and the assembled GLSL 3.30 entries of shaders/desktop/.
//   node tests/desktop_shaders/prepare.mjs OUT_DIR   (SKYSVD_TEST_MODEL, SKYSVD_TEST_VECTORS)
import { readFileSync, writeFileSync, mkdirSync } from 'node:fs';
import { join } from 'node:path';
import { spawnSync } from 'node:child_process';
import { fileURLToPath } from 'node:url';
import { loadModel } from '../../packages/skysvd-web/src/index.js';
import { assemble } from '../../scripts/gen-shaders.mjs';
import { parseConformance } from '../../packages/skysvd-web/test/conformance_file.mjs';
import { groupedTestModel } from '../../packages/skysvd-web/test/fixture.mjs';
const out = process.argv[2];
if (!out) throw new Error('usage: node prepare.mjs OUT_DIR');
mkdirSync(out, { recursive: true });

/** The inputs of one model (file bytes, its vectors' text); u_terms into OUT_DIR/NAME.terms.f32. */
function inputs(name, bytes, vectors) {
  const model = loadModel(bytes);
  const file = parseConformance(vectors);
  if (file.model.bytes !== bytes.length) throw new Error(`${name}: the vectors were made from another model`);
  const g = model.gpuData();
  const cases = file.cases.map((c) => {
    const k = model.coefficients(c.altitude_m, c.sun_elevation_rad * 180 / Math.PI);
    return { s: Array.from(g.termWeights(k.s)), rowScale: k.rowScale, horizon: g.axes.horizon_rad(k.altitude_m),
      texels: c.records.filter((r) => r.kind === 'texel').map((r) => r.numbers),
      radiance: c.records.filter((r) => r.kind === 'radiance').map((r) => r.numbers) };
  });
  // u_terms as uploaded: RGBA f32 [layer][row][column], little-endian.
  writeFileSync(join(out, `${name}.terms.f32`), new Uint8Array(g.t.buffer, g.t.byteOffset, g.t.byteLength));
  return { name, E: g.axes.elevationCount, Z: g.axes.azimuthCount, vectors: g.termVectors, groups: g.groups.length,
    transform: g.transformCode, cs: Array.from(g.columnScale), cases, tol: file.tolerance };
}

const bytes = new Uint8Array(readFileSync(process.env.SKYSVD_TEST_MODEL));
const grouped = groupedTestModel(bytes);
writeFileSync(join(out, 'v2.skysvd'), grouped);
const bin = process.env.SKYSVD_BIN || fileURLToPath(new URL('../../target/release/skysvd', import.meta.url));
const r = spawnSync(bin, ['conformance', join(out, 'v2.skysvd'), '-o', join(out, 'v2.conformance')], { encoding: 'utf8' });
if (r.status !== 0) throw new Error(`${bin} conformance refused the version-2 model: ${r.stderr || r.error}`);
const models = [
  inputs('test-model', bytes, readFileSync(process.env.SKYSVD_TEST_VECTORS, 'utf8')),
  inputs('grouped', grouped, readFileSync(join(out, 'v2.conformance'), 'utf8')),
];
writeFileSync(join(out, 'inputs.json'), JSON.stringify(models));
const shaders = new URL('../../shaders/desktop/', import.meta.url).pathname;
for (const f of ['fullscreen.vert', 'reconstruct.frag', 'probe.frag']) writeFileSync(join(out, `${f}.glsl`), assemble(`${shaders}${f}.glsl`));
