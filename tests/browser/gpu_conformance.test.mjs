// gpu_conformance.test.mjs — the package's shaders on the GPU (headless Chromium, SwiftShader)
// against the Rust runtime's conformance vectors:
//   * reconstruct.frag.glsl for every `case`, the float texture read back (RGBA32F with
//     EXT_color_buffer_float), times row_scale, against its `texel` records;
//   * the lookup of skysvd_lookup.glsl (probe.frag.glsl) at every `radiance` direction.
//
//   SKYSVD_BIN=target/release/skysvd SKYSVD_TEST_MODEL=target/test-model/small.skysvd \
//   SKYSVD_TEST_VECTORS=target/test-model/small.conformance node --test tests/browser/
//
// GPU tolerance: |got - want| <= 2e-4 |want| + 1e-6 (twice the file's relative tolerance):
// the GPU sums the terms in f32 like the runtime, but its exp/pow (the gamma transform's
// x^2.4) are allowed a few ulp more than a CPU's libm and may be computed as exp2(y log2 x),
// which loses ~|y log2 x| ulp; and the compiler may fuse multiply-adds. The worst error seen
// is printed; SwiftShader stays within the file's own 1e-4.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { launchBrowser, startServer, modelPath } from './helpers.mjs';
import { parseConformance } from '../../packages/skysvd-web/test/conformance_file.mjs';

const VECTORS = process.env.SKYSVD_TEST_VECTORS;
const GPU_RELATIVE = 2e-4;
let server;
let browser;

before(async () => {
  if (!VECTORS) return;
  server = await startServer();
  browser = await launchBrowser();
});

after(async () => {
  if (browser) await browser.close();
  if (server) await server.close();
});

test('GPU reconstruction and lookup match the conformance vectors', { skip: !VECTORS && 'set SKYSVD_TEST_VECTORS (scripts/test.sh does)' }, async () => {
  const file = parseConformance(readFileSync(VECTORS, 'utf8'));
  assert.equal(file.model.bytes, readFileSync(modelPath()).length, 'the vectors were made from another model');
  const DEG = 180 / Math.PI;
  const cases = file.cases.map((c) => ({
    altitude_m: c.altitude_m,
    sun_elevation_deg: c.sun_elevation_rad * DEG,
    texels: c.records.filter((r) => r.kind === 'texel').map((r) => r.numbers),
    radiance: c.records.filter((r) => r.kind === 'radiance').map((r) => r.numbers),
  }));
  const context = await browser.newContext();
  const page = await context.newPage();
  const errors = [];
  page.on('pageerror', (e) => errors.push(String(e)));
  try {
    // Any page of the server's origin can import the package; ?nowebgl2 keeps the viewer idle.
    await page.goto(server.url + '?nowebgl2');
    const results = await page.evaluate(async (cases) => {
      const pkg = await import('/skysvd-web/src/index.js');
      const model = pkg.loadModel(await (await fetch('/model.skysvd')).arrayBuffer());
      const canvas = document.createElement('canvas');
      canvas.width = canvas.height = 4;
      const gl = canvas.getContext('webgl2');
      const sky = new pkg.SkyRenderer(gl);
      sky.setModel(model);
      const out = [];
      for (const c of cases) {
        const map = sky.readSkyMap(c.altitude_m, c.sun_elevation_deg);
        const texels = c.texels.map(([row, col]) => {
          const k = (row * map.cols + col) * 4;
          return [0, 1, 2].map((ch) => map.texels[k + ch] * map.rowScale);
        });
        const radiance = sky.probe(c.altitude_m, c.sun_elevation_deg, c.radiance.flatMap((r) => [r[0], r[1]]));
        out.push({ texels, radiance: Array.from(radiance) });
      }
      const info = gl.getExtension('WEBGL_debug_renderer_info');
      return { format: sky.targetFormat, renderer: gl.getParameter(info ? info.UNMASKED_RENDERER_WEBGL : gl.RENDERER), out };
    }, cases);
    assert.equal(results.format, 'RGBA32F', 'the test needs float32 render targets');
    const { absolute } = file.tolerance;
    const failures = [];
    let worst = 0;
    let checked = 0;
    const check = (got, want, what) => {
      const err = Math.abs(got - want);
      worst = Math.max(worst, err / (Math.abs(want) + absolute));
      checked++;
      if (!(err <= GPU_RELATIVE * Math.abs(want) + absolute)) failures.push(`${what}: GPU ${got}, runtime ${want}`);
    };
    cases.forEach((c, i) => {
      const r = results.out[i];
      c.texels.forEach((t, j) => t.slice(2).forEach((want, ch) => check(r.texels[j][ch], want, `case ${i} texel ${t[0]},${t[1]} channel ${ch}`)));
      c.radiance.forEach((t, j) => t.slice(2).forEach((want, ch) => check(r.radiance[3 * j + ch], want, `case ${i} radiance ${t[0]},${t[1]} channel ${ch}`)));
    });
    console.log(`# GPU (${results.renderer}, ${results.format}): ${checked} values, worst |diff| / (|expected| + ${absolute}) = ${worst.toExponential(2)}`);
    const expected = cases.reduce((n, c) => n + 3 * (c.texels.length + c.radiance.length), 0);
    assert.ok(expected > 0 && checked === expected, `checked ${checked} of ${expected} values`);
    assert.deepEqual(failures.slice(0, 20), [], `${failures.length} values out of tolerance`);
    assert.deepEqual(errors, []);
  } finally {
    await context.close();
  }
});
