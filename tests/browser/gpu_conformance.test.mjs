// gpu_conformance.test.mjs — the package's shaders on the GPU (headless Chromium, SwiftShader)
// against the Rust runtime's conformance vectors:
//   * reconstruct.frag.glsl for every `case`, the float texture read back (RGBA32F with
//     EXT_color_buffer_float), times row_scale, against its `texel` records;
//   * the lookup of skysvd_lookup.glsl (probe.frag.glsl) at every `radiance` direction;
//   * the aerial perspective of skysvd_aerial.glsl (aerial_probe.frag.glsl) at every `aerial`
//     segment (a model with an aerial perspective);
//   * all of it again on a version-2 model (column groups of different terms cut from the test
//     model, fixture.mjs groupedTestModel) and on a model baked to 100 km, above the
//     atmosphere (fixture.mjs reachTestModel), against the vectors SKYSVD_BIN writes for them, and
//     the renderer's error when the GPU has too few texture layers for its largest group.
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
import { readFileSync, writeFileSync, mkdtempSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { spawnSync } from 'node:child_process';
import { launchBrowser, startServer, modelPath } from './helpers.mjs';
import { parseConformance } from '../../packages/skysvd-web/test/conformance_file.mjs';
import { groupedTestModel, reachTestModel } from '../../packages/skysvd-web/test/fixture.mjs';

const VECTORS = process.env.SKYSVD_TEST_VECTORS;
const GPU_RELATIVE = 2e-4;
// The aerial transmittance of grazing rays is looked up through the ray's length to the ground
// or the top, whose f32 discriminant (r mu)^2 - (r^2 - R^2) loses digits within a degree of
// the horizon (measured on SwiftShader: up to 4.6e-4 relative, in the blue channel of rays
// just below the horizon; 1.8e-5 absolute where T is 0.003): 1e-3 relative plus 1e-4, still ten
// and twenty times below the model's own accuracy (1 % or 0.002, docs/aerial-perspective.md)
// and far below any layout or formula mistake.
const GPU_TRANSMITTANCE_RELATIVE = 1e-3;
// The in-scatter of a segment that ends before the ground reads the ground rows at d / D of
// the pixel's own ray (its ground end aligned with theirs), D from the ray's direction cosine
// mu = sin(elevation) (measured on SwiftShader: up to 8.6e-4 relative in the in-scatter of
// ground rays from 12 and 20 km; the shader's f32 arithmetic emulated in Node with exact sines
// agrees with the CPU to 1e-7, and a 2e-4 relative error in mu reproduces the differences: the
// GPU's sin() is not exact), and from 100 km up to 1.2e-3 (the reach test below): 2e-3, still
// five times below the model's own accuracy and far below a layout or formula mistake
// (percents).
const GPU_INSCATTER_RELATIVE = 2e-3;
const GPU_TRANSMITTANCE_ABSOLUTE = 1e-4;
/** Linear sRGB -> CIE XYZ (IEC 61966-2-1, D65; colour.rs). */
const toXyz = ([r, g, b]) => [
  0.4124564 * r + 0.3575761 * g + 0.1804375 * b,
  0.2126729 * r + 0.7151522 * g + 0.0721750 * b,
  0.0193339 * r + 0.1191920 * g + 0.9503041 * b,
];
// The aerial-perspective cache against the uncached lookup (trilinear between its texels), the
// in-scatter's error as a share of the sky's radiance in its direction: measured on SwiftShader
// p99 1.7e-2, max 0.195 with the test model (its sky map's 32 rows bend between the cache's 64:
// a twilight anti-sun sky from 12 km), 1.2e-2 / 3.2e-2 with the default model; transmittance
// 7.2e-3 with either. A layout or mapping mistake costs tens of percents.
const CACHE_P99 = 0.03;
const CACHE_MAX = 0.3;
const CACHE_TRANSMITTANCE = 0.015;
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
  await checkGpu(readFileSync(modelPath()), readFileSync(VECTORS, 'utf8'));
});

test('GPU reconstruction and lookup of a version-2 model (column groups) match its conformance vectors', { skip: !(VECTORS && process.env.SKYSVD_BIN) && 'set SKYSVD_TEST_VECTORS and SKYSVD_BIN (scripts/test.sh does)' }, async () => {
  const dir = mkdtempSync(join(tmpdir(), 'skysvd-gpu-v2-'));
  const bytes = groupedTestModel(new Uint8Array(readFileSync(modelPath())));
  writeFileSync(join(dir, 'v2.skysvd'), bytes);
  const r = spawnSync(process.env.SKYSVD_BIN, ['conformance', join(dir, 'v2.skysvd'), '-o', join(dir, 'v2.conformance')], { encoding: 'utf8' });
  assert.equal(r.status, 0, `skysvd conformance refused the version-2 model: ${r.stderr}`);
  const groups = await checkGpu(bytes, readFileSync(join(dir, 'v2.conformance'), 'utf8'));
  assert.ok(groups > 1, `${groups} group(s)`);
});

test('GPU lookup of a model reaching above the atmosphere (u_space: space above the limb) matches its conformance vectors', { skip: !(VECTORS && process.env.SKYSVD_BIN) && 'set SKYSVD_TEST_VECTORS and SKYSVD_BIN (scripts/test.sh does)' }, async () => {
  const dir = mkdtempSync(join(tmpdir(), 'skysvd-gpu-reach-'));
  const bytes = reachTestModel(process.env.SKYSVD_BIN, dir);
  const r = spawnSync(process.env.SKYSVD_BIN, ['conformance', join(dir, 'reach.skysvd'), '-o', join(dir, 'reach.conformance')], { encoding: 'utf8' });
  assert.equal(r.status, 0, r.stderr);
  // From 100 km the in-scatter fraction of a ray just inside the air's top grows by 2e-4
  // (relative) per metre of distance (measured: f = 0.0026 at 17 km into the air looking down
  // 71 deg), and SwiftShader's in-scatter differs from the runtime's by up to 1.2e-3 relative
  // at 15 of the 480 aerial records (all from 100 km), while an f32 emulation of the shader's
  // fraction, operation by operation, is within 1e-6 of the runtime: the GPU's own arithmetic,
  // not isolated (open, docs/aerial-perspective.md; the GPU's sin(), as for ground rays, is the
  // likely cause). GPU_INSCATTER_RELATIVE covers it.
  await checkGpu(bytes, readFileSync(join(dir, 'reach.conformance'), 'utf8'));
});

test('a model whose largest group needs more texture layers than the GPU has: a RendererError naming it', { skip: !VECTORS && 'set SKYSVD_TEST_VECTORS (scripts/test.sh does)' }, async () => {
  const bytes = groupedTestModel(new Uint8Array(readFileSync(modelPath())));
  const context = await browser.newContext();
  const page = await context.newPage();
  try {
    await page.route('**/model-v2.skysvd', (route) => route.fulfill({ body: Buffer.from(bytes), contentType: 'application/octet-stream' }));
    await page.goto(server.url + '?nowebgl2');
    const result = await page.evaluate(async () => {
      const pkg = await import('/skysvd-web/src/index.js');
      const model = pkg.loadModel(await (await fetch('/model-v2.skysvd')).arrayBuffer());
      const gl = document.createElement('canvas').getContext('webgl2');
      const sky = new pkg.SkyRenderer(gl);
      // A GPU of 8 array layers (WebGL2 guarantees 256): the model's largest group is larger.
      const getParameter = gl.getParameter.bind(gl);
      gl.getParameter = (p) => (p === gl.MAX_ARRAY_TEXTURE_LAYERS ? 8 : getParameter(p));
      try {
        sky.setModel(model);
        return { thrown: null };
      } catch (e) {
        return { thrown: { name: e.name, message: e.message }, largest: Math.max(...model.info.groups.map((g) => g.terms)) };
      }
    });
    assert.ok(result.thrown, 'setModel accepted a model beyond the GPU\'s layers');
    assert.equal(result.thrown.name, 'RendererError');
    assert.match(result.thrown.message, new RegExp(`largest factor group has ${result.largest} terms, ${4 * Math.ceil(result.largest / 4)} texture layers .* allows only 8`));
  } finally {
    await context.close();
  }
});

/**
 * The GPU's reconstruction, lookup and aerial perspective of the model `bytes` against the
 * conformance vectors `text` made from it (see the top of the file); returns the model's
 * number of factor groups.
 */
async function checkGpu(bytes, text) {
  const file = parseConformance(text);
  assert.equal(file.model.bytes, bytes.length, 'the vectors were made from another model');
  const DEG = 180 / Math.PI;
  const cases = file.cases.map((c) => ({
    altitude_m: c.altitude_m,
    sun_elevation_deg: c.sun_elevation_rad * DEG,
    texels: c.records.filter((r) => r.kind === 'texel').map((r) => r.numbers),
    radiance: c.records.filter((r) => r.kind === 'radiance').map((r) => r.numbers),
    aerial: c.records.filter((r) => r.kind === 'aerial').map((r) => r.numbers),
  }));
  const context = await browser.newContext();
  const page = await context.newPage();
  const errors = [];
  page.on('pageerror', (e) => errors.push(String(e)));
  try {
    // The model under test, whatever the server serves as /model.skysvd.
    await page.route('**/model-under-test.skysvd', (route) => route.fulfill({ body: Buffer.from(bytes), contentType: 'application/octet-stream' }));
    // Any page of the server's origin can import the package; ?nowebgl2 keeps the viewer idle.
    await page.goto(server.url + '?nowebgl2');
    const results = await page.evaluate(async (cases) => {
      const pkg = await import('/skysvd-web/src/index.js');
      const model = pkg.loadModel(await (await fetch('/model-under-test.skysvd')).arrayBuffer());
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
        const ap = c.aerial.length ? sky.probeAerial(c.altitude_m, c.sun_elevation_deg, c.aerial.flatMap((r) => r.slice(0, 3))) : null;
        const bottom = model.info.bottom_radius_m;
        const r = bottom + sky.view.altitude_m;
        out.push({
          texels,
          radiance: Array.from(radiance),
          aerial: ap && c.aerial.map((rec, i) => [...ap.inscatter.slice(3 * i, 3 * i + 3), ...ap.transmittance.slice(3 * i, 3 * i + 3)]),
          // Segments that end within 1 mm of their ray's end: f32 and f64 ray lengths may
          // decide the whole-ray rule (the sky's radiance) differently there.
          edge: c.aerial.map((rec) => rec[2] > 0 && Math.abs(rec[2] - pkg.viewRayLength_m(bottom, model.info.top_radius_m, r, Math.sin(rec[1]))[0]) <= 1e-3 + 1e-5 * rec[2]),
        });
      }
      const info = gl.getExtension('WEBGL_debug_renderer_info');
      return { format: sky.targetFormat, renderer: gl.getParameter(info ? info.UNMASKED_RENDERER_WEBGL : gl.RENDERER), groups: model.info.groups.length, out };
    }, cases);
    assert.equal(results.format, 'RGBA32F', 'the test needs float32 render targets');
    const { absolute } = file.tolerance;
    const failures = [];
    let worst = 0;
    let checked = 0;
    let skipped = 0;
    const check = (got, want, what, [relative, floor] = [GPU_RELATIVE, absolute]) => {
      const err = Math.abs(got - want);
      worst = Math.max(worst, err / (Math.abs(want) + floor));
      checked++;
      if (!(err <= relative * Math.abs(want) + floor)) failures.push(`${what}: GPU ${got}, runtime ${want}`);
    };
    cases.forEach((c, i) => {
      const r = results.out[i];
      c.texels.forEach((t, j) => t.slice(2).forEach((want, ch) => check(r.texels[j][ch], want, `case ${i} texel ${t[0]},${t[1]} channel ${ch}`)));
      c.radiance.forEach((t, j) => t.slice(2).forEach((want, ch) => check(r.radiance[3 * j + ch], want, `case ${i} radiance ${t[0]},${t[1]} channel ${ch}`)));
      c.aerial.forEach((t, j) => {
        if (r.edge[j]) skipped++;
        else t.slice(3).forEach((want, k) => check(r.aerial[j][k], want, `case ${i} aerial ${t.slice(0, 3)} value ${k}`, k < 3 ? [GPU_INSCATTER_RELATIVE, absolute] : [GPU_TRANSMITTANCE_RELATIVE, GPU_TRANSMITTANCE_ABSOLUTE]));
      });
    });
    console.log(`# GPU (${results.renderer}, ${results.format}), ${results.groups} factor group(s): ${checked} values, worst |diff| / (|expected| + ${absolute}) = ${worst.toExponential(2)}; ${skipped} aerial records at their ray's end left out`);
    const expected = cases.reduce((n, c) => n + 3 * (c.texels.length + c.radiance.length) + 6 * c.aerial.length, 0) - 6 * skipped;
    assert.ok(skipped <= 2, `${skipped} aerial records at their ray's end left out`);
    assert.ok(expected > 0 && checked === expected, `checked ${checked} of ${expected} values`);
    assert.deepEqual(failures.slice(0, 20), [], `${failures.length} values out of tolerance`);
    assert.deepEqual(errors, []);
    return results.groups;
  } finally {
    await context.close();
  }
}

/**
 * fn(page) on a page of the test server (no viewer: '?nowebgl2'), the shared browser and server
 * when the suite has them (else its own), the page's context closed after.
 */
async function withPackagePage(fn) {
  const srv = server || await startServer();
  const br = browser || await launchBrowser();
  const context = await br.newContext();
  const page = await context.newPage();
  try {
    await page.goto(srv.url + '?nowebgl2');
    return await fn(page);
  } finally {
    await context.close();
    if (!server) await srv.close();
    if (!browser) await br.close();
  }
}

/**
 * Random view segments of a viewpoint: [relative azimuth rad, elevation rad, distance m], the
 * distances spread over the eye, short and long segments, the whole ray and beyond.
 */
function segments(seed, n) {
  let x = seed >>> 0;
  const rnd = () => {
    x ^= x << 13; x >>>= 0;
    x ^= x >>> 17;
    x ^= x << 5; x >>>= 0;
    return x / 4294967296;
  };
  const out = [];
  for (let i = 0; i < n; i++) {
    const az = (rnd() * 2 - 1) * Math.PI;
    const el = Math.asin(rnd() * 2 - 1);
    const d = [0, 50, 1e3 * rnd(), 3e4 * rnd(), 3e5 * rnd(), 5e6][i % 6];
    out.push(az, el, d);
  }
  return out;
}

test('GPU aerial perspective (skysvd_aerial.glsl) matches the package\'s CPU runtime', async () => withPackagePage(async (page) => {
  const viewpoints = [[0, 30], [2000, 5], [12000, -4], [20000, 60], [350, 0.5]];
  const result = await page.evaluate(async ([viewpoints, lists]) => {
    const pkg = await import('/skysvd-web/src/index.js');
    const model = pkg.loadModel(await (await fetch('/model.skysvd')).arrayBuffer());
    if (!model.info.aerial) return { skip: 'the test model has no aerial perspective' };
    const canvas = document.createElement('canvas');
    const gl = canvas.getContext('webgl2');
    const sky = new pkg.SkyRenderer(gl);
    sky.setModel(model);
    return {
      out: viewpoints.map(([h, sun], i) => {
        const gpu = sky.probeAerial(h, sun, lists[i]);
        const volume = model.aerialVolume(h, sun);
        const map = model.skyMap(h, sun);
        const cpu = [];
        const edge = [];
        const r = model.info.bottom_radius_m + volume.altitude_m;
        for (let k = 0; k < lists[i].length; k += 3) {
          const [az, el, d] = [lists[i][k], lists[i][k + 1], lists[i][k + 2]];
          const ap = volume.aerialPerspective(map, az, el, d);
          cpu.push(...ap.inscatter, ...ap.transmittance);
          const [D] = pkg.viewRayLength_m(model.info.bottom_radius_m, model.info.top_radius_m, r, Math.sin(el));
          edge.push(d > 0 && Math.abs(d - D) <= 1e-3 + 1e-5 * D);
        }
        return { gpu: [Array.from(gpu.inscatter), Array.from(gpu.transmittance)], cpu, edge, list: lists[i] };
      }),
    };
  }, [viewpoints, viewpoints.map((_, i) => segments(17 + i, 240))]);
  if (result.skip) {
    console.log(`# skipped: ${result.skip}`);
    return;
  }
  let worst = 0;
  let skipped = 0;
  const failures = [];
  result.out.forEach(({ gpu, cpu, edge, list }, v) => {
    for (let i = 0; i < cpu.length / 6; i++) {
      // At d = D (the ray's end, e.g. d = 0 looking down from the ground) the whole-ray rule
      // switches to the sky's radiance: ray lengths in f32 and f64 decide it differently there.
      if (edge[i]) {
        skipped++;
        continue;
      }
      for (let c = 0; c < 6; c++) {
        const got = c < 3 ? gpu[0][3 * i + c] : gpu[1][3 * i + c - 3];
        const want = cpu[6 * i + c];
        const [relative, floor] = c < 3 ? [GPU_INSCATTER_RELATIVE, 1e-6] : [GPU_TRANSMITTANCE_RELATIVE, GPU_TRANSMITTANCE_ABSOLUTE];
        const err = Math.abs(got - want) / (relative * Math.abs(want) + floor);
        worst = Math.max(worst, err);
        const at = `(azimuth ${list[3 * i]} rad, elevation ${list[3 * i + 1]} rad, ${list[3 * i + 2]} m)`;
        if (!(err <= 1)) failures.push(`viewpoint ${v} segment ${i} ${at} value ${c}: GPU ${got}, CPU ${want}`);
      }
    }
  });
  console.log(`# GPU aerial perspective vs CPU: worst |diff| / tolerance = ${worst.toExponential(2)} (${skipped} segments ending within 1 mm of their ray's end left out)`);
  assert.ok(skipped <= 2, `${skipped} of 1200 segments left out`);
  assert.deepEqual(failures.slice(0, 20), [], `${failures.length} values out of tolerance`);
}));

test('the aerial-perspective cache (skysvd_aerial_cache.glsl) holds the uncached lookup in front of surfaces: exact at the eye, monotone along a ray, close between texels', async () => withPackagePage(async (page) => {
  const viewpoints = [[0, 30], [2000, 5], [12000, -4], [20000, 60], [350, 0.5]];
  const D = 150e3;
  const result = await page.evaluate(async ([viewpoints, D]) => {
    const pkg = await import('/skysvd-web/src/index.js');
    const model = pkg.loadModel(await (await fetch('/model.skysvd')).arrayBuffer());
    if (!model.info.aerial) return { skip: 'the test model has no aerial perspective' };
    const sky = new pkg.SkyRenderer(document.createElement('canvas').getContext('webgl2'));
    sky.setModel(model);
    let x = 99;
    const rnd = () => { x ^= x << 13; x >>>= 0; x ^= x >>> 17; x ^= x << 5; x >>>= 0; return x / 4294967296; };
    return viewpoints.map(([h, sun]) => {
      const r = model.info.bottom_radius_m + Math.min(Math.max(h, model.info.altitude.min_m), model.info.altitude.max_m);
      // Directions at random; per direction 8 distances along its span S = min(ray length,
      // D), 0 first, the last 0.999 S (in front of the ground), so the uncached lookup is
      // the surface's there.
      const list = [];
      // (An eye on the ground has nothing in front of it below the horizon: no such rays.)
      for (let i = 0; i < 60; i++) {
        const az = (rnd() * 2 - 1) * Math.PI;
        const el = Math.asin(rnd() * 2 - 1);
        const [len, ground] = pkg.viewRayLength_m(model.info.bottom_radius_m, model.info.top_radius_m, r, Math.sin(el));
        if (ground && !(len > 1)) {
          i--;
          continue;
        }
        const span = len > 0 ? Math.min(len, D) : D;
        for (let k = 0; k < 8; k++) list.push(az, el, k === 0 ? 0 : span * 0.999 * (k / 7) ** 1.5);
      }
      const cached = sky.probeAerial(h, sun, list, { cache: { maxDistance_m: D } });
      const exact = sky.probeAerial(h, sun, list);
      const skyRadiance = sky.probe(h, sun, Array.from({ length: list.length / 3 }, (_, i) => [list[3 * i], list[3 * i + 1]]).flat());
      return { list, cached: [Array.from(cached.inscatter), Array.from(cached.transmittance)], exact: [Array.from(exact.inscatter), Array.from(exact.transmittance)], sky: Array.from(skyRadiance) };
    });
  }, [viewpoints, D]);
  if (result.skip) {
    console.log(`# skipped: ${result.skip}`);
    return;
  }
  const failures = [];
  const errors = [];
  let worstT = 0;
  result.forEach(({ list, cached, exact, sky }, v) => {
    const n = list.length / 3;
    for (let i = 0; i < n; i++) {
      const [ci, ct, ei, et] = [cached[0].slice(3 * i, 3 * i + 3), cached[1].slice(3 * i, 3 * i + 3), exact[0].slice(3 * i, 3 * i + 3), exact[1].slice(3 * i, 3 * i + 3)];
      const at = `viewpoint ${v} (azimuth ${list[3 * i].toFixed(3)}, elevation ${list[3 * i + 1].toFixed(4)} rad, ${list[3 * i + 2].toFixed(0)} m)`;
      if (i % 8 === 0) {
        // The eye: exactly nothing scattered in, nothing attenuated.
        if (!(ci.every((c) => c === 0) && ct.every((t) => t === 1))) failures.push(`${at}: at the eye ${ci} / ${ct}`);
        continue;
      }
      // Along the ray: the in-scatter never decreases per CIE XYZ channel (f times the sky's
      // XYZ; a linear-sRGB channel may, as the uncached lookup's does), the transmittance
      // never increases (the texels' own rounding aside).
      const [xyz, before] = [toXyz(ci), toXyz(cached[0].slice(3 * (i - 1), 3 * i))];
      for (let c = 0; c < 3; c++) {
        if (xyz[c] < before[c] * (1 - 1e-5) - 1e-12) failures.push(`${at}: in-scatter decreases along the ray, XYZ channel ${c}`);
        if (ct[c] > cached[1][3 * (i - 1) + c] + 1e-4) failures.push(`${at}: transmittance increases along the ray, channel ${c}`);
        // Between texels: the in-scatter's error as a share of the sky's radiance in that
        // direction, the transmittance's absolute.
        errors.push(Math.abs(ci[c] - ei[c]) / Math.max(sky[3 * i + c], 1e-6 * Math.max(...sky.slice(3 * i, 3 * i + 3)), 1e-30));
        worstT = Math.max(worstT, Math.abs(ct[c] - et[c]));
      }
    }
  });
  errors.sort((a, b) => a - b);
  const p99 = errors[Math.floor(0.99 * errors.length)];
  const max = errors[errors.length - 1];
  console.log(`# cache vs uncached, ${errors.length / 3} segments in front of surfaces: in-scatter error / sky radiance median ${errors[errors.length >> 1].toExponential(2)}, p99 ${p99.toExponential(2)}, max ${max.toExponential(2)}; transmittance max |diff| ${worstT.toExponential(2)}`);
  assert.deepEqual(failures.slice(0, 20), [], `${failures.length} failures`);
  assert.ok(p99 < CACHE_P99 && max < CACHE_MAX && worstT < CACHE_TRANSMITTANCE, `cache error: p99 ${p99}, max ${max}, transmittance ${worstT}`);
}));
