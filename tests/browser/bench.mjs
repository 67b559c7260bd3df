// bench.mjs — frame-time benchmark of the viewer in headless Chromium (SwiftShader).
//
//   node tests/browser/bench.mjs [--frames N] [--width W] [--height H] [--json OUT]
//                                [--modes svd,static,terrain,raymarch] [--state JSON] [--bench-opts JSON]
//
// Measures, in one page, at 1280x720 by default:
//   (a) svd      — the SVD sky (no terrain), with the viewer's default sky path
//                  ('display-map'): CPU bilinear interpolation of s_k / row_scale + the
//                  auto-exposure key (L98), pass 1 (sky-map reconstruction), pass 1b (the
//                  display map: exact lookup, exposure, tone curve and sRGB at each of its
//                  texels) and pass 2 (per pixel: ray, mapping, one filtered fetch), then the
//                  exact pass over a small rectangle around the sun's disc; the sun moves by
//                  0.001 deg a frame, so passes 1 and 1b run every frame.
//                  --bench-opts '{"path":"exact"}' times the exact path instead;
//   (b) static   — the floor: the same camera and one texture lookup per pixel;
//   (t) terrain  — (a) plus the terrain (heightfield mesh, lit by the model) seen through the
//                  model's aerial perspective, per vertex from the viewpoint's cache (the
//                  viewer's default: the CPU reconstruction of the aerial volume and its upload,
//                  then the cache's fill on the GPU, every frame), against the same terrain
//                  without aerial perspective (t0), and, for information, the uncached lookup
//                  per vertex (tv) and per pixel (tp);
//   (c) raymarch — the per-pixel ray-marched comparison shader (LUTs built beforehand).
// (a) and (b) are interleaved frame by frame in one run, (t), (t0) and (tp) in another, (a)
// and (c) in a third. Each frame is synchronised with a 1-pixel readPixels (which waits for
// the GPU). The view: 2000 m, sun 20 deg at bearing 180, yaw 150, pitch -2 (terrain in the
// lower part of the picture). Uses the same server/model selection as the tests (SKYSVD_BIN,
// SKYSVD_TEST_MODEL, SKYSVD_SERVER).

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
const modes = opt('--modes', 'svd,static,terrain,raymarch').split(',');
const extraState = JSON.parse(opt('--state', '{}'));
const benchOpts = JSON.parse(opt('--bench-opts', '{}'));

const server = await startServer();
const browser = await launchBrowser();
try {
  const { page } = await openViewer(browser, server.url, { width, height });
  const info = await page.evaluate(([w, h, extra]) => {
    window.skysvd.setCanvasSize(w, h);
    window.skysvd.setState({ altitude_m: 2000, sun_elevation_deg: 20, sun_azimuth_deg: 180, yaw_deg: 150, pitch_deg: -2, fov_deg: 60, exposure: 'auto', mode: 'svd', ...extra });
    window.skysvd.renderOnce();
    return { model: window.skysvd.model, info: window.skysvd.info, ua: navigator.userAgent };
  }, [width, height, extraState]);
  const renderer = await page.evaluate(() => {
    const gl = document.getElementById('view').getContext('webgl2');
    const ext = gl.getExtension('WEBGL_debug_renderer_info');
    return ext ? gl.getParameter(ext.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER);
  });
  const median = (xs) => { const s = [...xs].sort((x, y) => x - y); return s[s.length >> 1]; };
  const stats = (r) => r && { median_ms: r.median_ms, mean_ms: r.mean_ms, min_ms: r.min_ms, frames: r.frames };
  const none = { median_ms: NaN, mean_ms: NaN, min_ms: NaN, frames: 0 };
  // Run 1: (a) and (b) interleaved frame by frame; run 2: the terrain with and without aerial
  // perspective; run 3: (a) and (c) (fewer frames).
  const run = (list, n, warm) => page.evaluate(([l, n, w, o]) => window.skysvd.bench(l, n, w, o), [list, n, warm, benchOpts]);
  const ab = modes.includes('static') || modes.includes('svd') ? await run(['svd', 'static'], frames, 3) : null;
  const tt = modes.includes('terrain') ? await run(['terrain', 'terrain-off', 'terrain-vertex', 'terrain-pixel'], frames, 3) : null;
  const ac = modes.includes('raymarch') ? await run(['svd', 'raymarch'], Math.max(5, Math.ceil(frames / 4)), 1) : null;
  const summary = {
    svd: stats(ab && ab.results.svd) || none,
    static: stats(ab && ab.results.static) || none,
    terrain: stats(tt && tt.results.terrain) || none,
    terrain_off: stats(tt && tt.results['terrain-off']) || none,
    terrain_pixel: stats(tt && tt.results['terrain-pixel']) || none,
    terrain_vertex: stats(tt && tt.results['terrain-vertex']) || none,
    raymarch: stats(ac && ac.results.raymarch) || none,
  };
  const a = summary.svd.median_ms;
  const b = summary.static.median_ms;
  const pairAB = ab ? median(ab.results.svd.times_ms.map((t, i) => t / ab.results.static.times_ms[i])) : NaN;
  const aForC = ac ? ac.results.svd.median_ms : NaN;
  const c = summary.raymarch.median_ms;
  const pairCA = ac ? median(ac.results.raymarch.times_ms.map((t, i) => t / ac.results.svd.times_ms[i])) : NaN;
  const pairT = tt ? median(tt.results.terrain.times_ms.map((t, i) => t / tt.results['terrain-off'].times_ms[i])) : NaN;
  const pairTV = tt ? median(tt.results['terrain-vertex'].times_ms.map((t, i) => t / tt.results['terrain-off'].times_ms[i])) : NaN;
  const pairTP = tt ? median(tt.results['terrain-pixel'].times_ms.map((t, i) => t / tt.results['terrain-off'].times_ms[i])) : NaN;
  const row = (name, st) => `| ${name.padEnd(46)} | ${st.median_ms.toFixed(2).padStart(9)} | ${st.mean_ms.toFixed(2).padStart(9)} | ${st.min_ms.toFixed(2).padStart(9)} | ${String(st.frames).padStart(6)} |`;
  console.log(`skysvd viewer benchmark — ${width}x${height}, ${renderer}`);
  const skyPath = benchOpts.path || info.info.sky_path;
  console.log(`model: L=${info.model.terms}, ${info.model.bytes} bytes, sky map ${info.model.sky_map.join('x')}, aerial perspective ${info.info.aerial ? 'yes' : 'NO (the terrain is unfogged)'}; server: ${server.kind}; float target ${info.info.target_format}; sky path ${skyPath}`);
  console.log('');
  console.log('| renderer                                       | median ms |   mean ms |    min ms | frames |');
  console.log('|------------------------------------------------|-----------|-----------|-----------|--------|');
  console.log(row(`(a) SVD sky, ${skyPath}`, summary.svd));
  console.log(row('(b) static texture sky (floor)', summary.static));
  console.log(row('(t) (a) + terrain, aerial persp. cached', summary.terrain));
  console.log(row('(t0) (a) + terrain, no aerial perspective', summary.terrain_off));
  console.log(row('(tv) (a) + terrain, aerial persp. per vertex', summary.terrain_vertex));
  console.log(row('(tp) (a) + terrain, aerial persp. per pixel', summary.terrain_pixel));

  console.log(row('(c) ray-marched (Hillaire-style)', summary.raymarch));
  console.log('');
  console.log(`(a)/(b) = ${(a / b).toFixed(3)} (ratio of medians), ${pairAB.toFixed(3)} (median of per-frame ratios)   target <= 1.25`);
  console.log(`(t)/(t0) = ${(summary.terrain.median_ms / summary.terrain_off.median_ms).toFixed(3)} (ratio of medians), ${pairT.toFixed(3)} (median of per-frame ratios)   target <= 1.25`);
  console.log(`(tv)/(t0) = ${(summary.terrain_vertex.median_ms / summary.terrain_off.median_ms).toFixed(3)} (ratio of medians), ${pairTV.toFixed(3)} (median of per-frame ratios)`);
  console.log(`(tp)/(t0) = ${(summary.terrain_pixel.median_ms / summary.terrain_off.median_ms).toFixed(3)} (ratio of medians), ${pairTP.toFixed(3)} (median of per-frame ratios)`);
  console.log(`(c)/(a) = ${(c / aForC).toFixed(2)} (ratio of medians, (a) from the same run), ${pairCA.toFixed(2)} (median of per-frame ratios)   target >= 10`);
  const ratiosExtra = {
    terrain_over_terrain_off: summary.terrain.median_ms / summary.terrain_off.median_ms,
    terrain_over_terrain_off_paired: pairT,
    terrain_vertex_over_terrain_off_paired: pairTV,
    terrain_pixel_over_terrain_off_paired: pairTP,
  };
  const ratios = { a_over_b: a / b, a_over_b_paired: pairAB, c_over_a: c / aForC, c_over_a_paired: pairCA, ...ratiosExtra };
  if (jsonOut) {
    writeFileSync(jsonOut, JSON.stringify({ width, height, renderer, sky_path: skyPath, model: info.model && { terms: info.model.terms, bytes: info.model.bytes }, summary, ratios }, null, 2));
  }
} finally {
  await browser.close();
  await server.close();
}
