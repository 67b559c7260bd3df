// bench.mjs — frame-time benchmark of the viewer in headless Chromium (SwiftShader).
//
//   node tests/browser/bench.mjs [--frames N] [--width W] [--height H] [--json OUT]
//
// Measures, in one page and one run, at 1280x720 by default:
//   (a) svd      — the SVD sky: CPU bilinear interpolation of s_k / row_scale / sun
//                  transmittance + auto-exposure estimate, pass 1 (sky-map reconstruction)
//                  and pass 2 (per-pixel lookup, sun disc, terrain, tone map);
//   (b) static   — the floor: the same camera and one texture lookup per pixel;
//   (c) raymarch — the per-pixel ray-marched comparison shader (LUTs built beforehand).
// Each frame is synchronised with a 1-pixel readPixels (which waits for the GPU).
// Uses the same server/model selection as the tests (SKYSVD_BIN, SKYSVD_TEST_MODEL).

import { writeFileSync } from 'node:fs';
import { launchBrowser, startServer, openViewer } from './helpers.mjs';

const args = process.argv.slice(2);
const opt = (name, def) => {
  const i = args.indexOf(name);
  return i >= 0 ? args[i + 1] : def;
};
const frames = parseInt(opt('--frames', '40'), 10);
const width = parseInt(opt('--width', '1280'), 10);
const height = parseInt(opt('--height', '720'), 10);
const jsonOut = opt('--json', null);

const server = await startServer();
const browser = await launchBrowser();
try {
  const { page } = await openViewer(browser, server.url, { width, height });
  const info = await page.evaluate(([w, h]) => {
    window.skysvd.setCanvasSize(w, h);
    window.skysvd.setState({ altitude_m: 2000, sun_elevation_deg: 20, sun_azimuth_deg: 180, yaw_deg: 150, pitch_deg: 5, fov_deg: 60, exposure: 'auto', mode: 'svd' });
    window.skysvd.renderOnce();
    return { model: window.skysvd.model, info: window.skysvd.info, ua: navigator.userAgent };
  }, [width, height]);
  const renderer = await page.evaluate(() => {
    const gl = document.getElementById('view').getContext('webgl2');
    const ext = gl.getExtension('WEBGL_debug_renderer_info');
    return ext ? gl.getParameter(ext.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER);
  });
  const results = {};
  // interleave the modes over a few rounds so that slow drifts affect all of them alike
  const rounds = 3;
  const per = Math.max(1, Math.ceil(frames / rounds));
  for (let r = 0; r < rounds; r++) {
    for (const mode of ['svd', 'static', 'raymarch']) {
      const res = await page.evaluate(([m, n]) => window.skysvd.bench(m, n, 3), [mode, per]);
      (results[mode] ||= []).push(res);
    }
  }
  const summary = {};
  for (const [mode, list] of Object.entries(results)) {
    const medians = list.map((x) => x.median_ms).sort((a, b) => a - b);
    summary[mode] = {
      median_ms: medians[medians.length >> 1],
      mean_ms: list.reduce((a, x) => a + x.mean_ms, 0) / list.length,
      min_ms: Math.min(...list.map((x) => x.min_ms)),
      frames: list.reduce((a, x) => a + x.frames, 0),
    };
  }
  const a = summary.svd.median_ms;
  const b = summary.static.median_ms;
  const c = summary.raymarch.median_ms;
  const row = (name, s) => `| ${name.padEnd(34)} | ${s.median_ms.toFixed(2).padStart(9)} | ${s.mean_ms.toFixed(2).padStart(9)} | ${s.min_ms.toFixed(2).padStart(9)} | ${String(s.frames).padStart(6)} |`;
  console.log(`skysvd viewer benchmark — ${width}x${height}, ${renderer}`);
  console.log(`model: L=${info.model.terms}, ${info.model.bytes} bytes, sky map ${info.model.sky_map.join('x')}; server: ${server.kind}; target ${info.info.target_format}`);
  console.log('');
  console.log('| renderer                           | median ms |   mean ms |    min ms | frames |');
  console.log('|------------------------------------|-----------|-----------|-----------|--------|');
  console.log(row('(a) SVD sky (2 passes + CPU interp)', summary.svd));
  console.log(row('(b) static texture sky (floor)', summary.static));
  console.log(row('(c) ray-marched (Hillaire-style)', summary.raymarch));
  console.log('');
  console.log(`(a)/(b) = ${(a / b).toFixed(3)}   (target <= 1.25)`);
  console.log(`(c)/(a) = ${(c / a).toFixed(2)}   (target >= 10)`);
  if (jsonOut) {
    writeFileSync(jsonOut, JSON.stringify({ width, height, renderer, model: info.model && { terms: info.model.terms, bytes: info.model.bytes }, summary, ratios: { a_over_b: a / b, c_over_a: c / a } }, null, 2));
  }
} finally {
  await browser.close();
  await server.close();
}
