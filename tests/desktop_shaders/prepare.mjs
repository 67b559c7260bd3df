// prepare.mjs — inputs of the desktop-shader check (run.py): the model's factors and, per
// conformance case, the interpolated s_k, row scale and horizon (the package's CPU runtime,
// itself checked against the vectors), the case's texel and radiance records, and the
// assembled GLSL 3.30 entries of shaders/desktop/.
//   node tests/desktop_shaders/prepare.mjs OUT_DIR   (SKYSVD_TEST_MODEL, SKYSVD_TEST_VECTORS)
import { readFileSync, writeFileSync, mkdirSync } from 'node:fs';
import { join } from 'node:path';
import { loadModel } from '../../packages/skysvd-web/src/index.js';
import { assemble } from '../../scripts/gen-shaders.mjs';
import { parseConformance } from '../../packages/skysvd-web/test/conformance_file.mjs';
const out = process.argv[2];
if (!out) throw new Error('usage: node prepare.mjs OUT_DIR');
mkdirSync(out, { recursive: true });
const model = loadModel(readFileSync(process.env.SKYSVD_TEST_MODEL));
const file = parseConformance(readFileSync(process.env.SKYSVD_TEST_VECTORS, 'utf8'));
const g = model.gpuData();
const E = g.axes.elevationCount, Z = g.axes.azimuthCount, L = g.terms;
const cases = file.cases.map((c) => {
  const sunDeg = c.sun_elevation_rad * 180 / Math.PI;
  const k = model.coefficients(c.altitude_m, sunDeg);
  return { s: Array.from(k.s), rowScale: k.rowScale, horizon: g.axes.horizon_rad(k.altitude_m),
    texels: c.records.filter((r) => r.kind === 'texel').map((r) => r.numbers),
    radiance: c.records.filter((r) => r.kind === 'radiance').map((r) => r.numbers) };
});
writeFileSync(join(out, 'inputs.json'), JSON.stringify({ E, Z, L, transform: g.transformCode, t: Array.from(g.t), cs: Array.from(g.columnScale), cases, tol: file.tolerance }));
const shaders = new URL('../../shaders/desktop/', import.meta.url).pathname;
for (const f of ['fullscreen.vert', 'reconstruct.frag', 'probe.frag']) writeFileSync(join(out, `${f}.glsl`), assemble(`${shaders}${f}.glsl`));
