// terrain_match.test.mjs — one camera over the terrain, two renderers: `skysvd render --terrain`
// (the CPU runtime: the heightfield ray-marched exactly per pixel, lit and fogged per pixel)
// and the viewer (a CDLOD mesh of the same heightfield, lit and fogged per vertex, in WebGL2;
// the aerial perspective from the viewpoint's cache, the default, and uncached)
// must draw about the same picture for the same camera, albedo and fixed EV100 — they differ
// on silhouettes (a mesh against the exact surface) and by the viewer's per-vertex light; a
// picture with the sun on the other side must fail the same bounds.
//
// Needs the binary (SKYSVD_BIN, or target/release/skysvd) for `render` and a model with an
// aerial perspective.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { existsSync, mkdtempSync, readFileSync } from 'node:fs';
import { execFileSync } from 'node:child_process';
import { tmpdir } from 'node:os';
import { join, resolve } from 'node:path';
import { REPO, launchBrowser, startServer, openViewer, modelPath } from './helpers.mjs';
import { decodePng } from './png.mjs';
import { loadModel } from '../../packages/skysvd-web/src/index.js';

const BIN = process.env.SKYSVD_BIN ? resolve(process.env.SKYSVD_BIN) : join(REPO, 'target/release/skysvd');
const W = 320;
const H = 180;
// Cameras over the terrain (above its hills), the sun in front, beside and behind.
const VIEWS = [
  { altitude_m: 2500, sun_elevation_deg: 25, sun_azimuth_deg: 135, yaw_deg: 100, pitch_deg: -4, fov_deg: 60, cam_x: 0, cam_y: 0 },
  { altitude_m: 6000, sun_elevation_deg: 8, sun_azimuth_deg: 250, yaw_deg: 230, pitch_deg: -8, fov_deg: 60, cam_x: -20000, cam_y: 15000 },
  { altitude_m: 12000, sun_elevation_deg: 45, sun_azimuth_deg: 20, yaw_deg: 200, pitch_deg: -25, fov_deg: 60, cam_x: 10000, cam_y: -30000 },
];
// Bounds on the per-pixel difference (worst channel) of display codes over the terrain's
// pixels. Measured at 320 x 180 under SwiftShader: with the 32 x 32 test model mean 1.4-2.6,
// median 1, p90 3-5; with the synthetic fixture (a coarse 8 x 16 x 8 aerial grid) mean up to
// 3.1; against the render with the sun turned 180 deg: mean 14-41, median 13-34.
const MEAN_BOUND = 4;
const MEDIAN_BOUND = 2;

let server;
let browser;
const skip = !existsSync(BIN) && `no skysvd binary at ${BIN}`;

before(async () => {
  if (skip) return;
  server = await startServer();
  browser = await launchBrowser();
});

after(async () => {
  if (browser) await browser.close();
  if (server) await server.close();
});

/** mean and median of |diff| (worst channel) over the pixels where terrain[i]. */
function compare(a, b, terrain) {
  const diffs = [];
  for (let i = 0; i < W * H; i++) {
    if (!terrain[i]) continue;
    let worst = 0;
    for (let c = 0; c < 3; c++) worst = Math.max(worst, Math.abs(a[4 * i + c] - b[3 * i + c]));
    diffs.push(worst);
  }
  diffs.sort((x, y) => x - y);
  return { mean: diffs.reduce((s, d) => s + d, 0) / diffs.length, median: diffs[diffs.length >> 1], p90: diffs[Math.floor(0.9 * diffs.length)], n: diffs.length };
}

test('skysvd render --terrain and the viewer draw about the same terrain for the same camera', { skip }, async (t) => {
  const model = loadModel(readFileSync(modelPath()));
  if (!model.info.aerial) {
    t.skip('the test model has no aerial perspective');
    return;
  }
  const dir = mkdtempSync(join(tmpdir(), 'skysvd-terrain-match-'));
  const { page, context, errors } = await openViewer(browser, server.url, { width: 640, height: 400 });
  try {
    for (const [k, view] of VIEWS.entries()) {
      const ev = Math.round(10 * Math.log2((683 * model.l98(view.altitude_m, view.sun_elevation_deg)) / 1.2)) / 10;
      const render = (sunAz, file) => {
        execFileSync(BIN, [
          'render', modelPath(), '-o', file, '-q', '--terrain', '--albedo', '0.1', '--no-shadows',
          '--altitude', String(view.altitude_m), '--sun-elevation', String(view.sun_elevation_deg),
          '--sun-azimuth', String(sunAz), '--yaw', String(view.yaw_deg), '--pitch', String(view.pitch_deg),
          '--fov', String(view.fov_deg), '--width', String(W), '--height', String(H), '--exposure', String(ev),
          '--camera-x', String(view.cam_x), '--camera-y', String(view.cam_y),
        ]);
        return decodePng(readFileSync(file));
      };
      const cpu = render(view.sun_azimuth_deg, join(dir, `cpu${k}.png`));
      const turned = render(view.sun_azimuth_deg + 180, join(dir, `turned${k}.png`));
      // The viewer's default (the aerial perspective from the viewpoint's cache) and the
      // uncached lookup per vertex.
      for (const aerial of ['cache', 'vertex']) {
        const gpu = await page.evaluate(([w, h, v, ev, a]) => {
          window.skysvd.setCanvasSize(w, h);
          window.skysvd.setState({ ...v, exposure: ev, terrain: true, albedo: 0.1, aerial: a, mode: 'svd' });
          const px = window.skysvd.readPixels();
          return { data: px.data, terrain: window.skysvd.readTerrainDistance().data.map((d) => d > 0) };
        }, [W, H, view, ev, aerial]);
        const same = compare(gpu.data, cpu.data, gpu.terrain);
        const other = compare(gpu.data, turned.data, gpu.terrain);
        console.log(`# view ${k} (EV100 ${ev}, aerial ${aerial}): viewer vs render over ${same.n} terrain pixels: mean |diff| ${same.mean.toFixed(2)}, median ${same.median}, p90 ${same.p90}; vs the sun turned 180 deg: mean ${other.mean.toFixed(2)}, median ${other.median}`);
        assert.ok(same.n > 0.25 * W * H, `view ${k}: terrain covers ${same.n} pixels`);
        assert.ok(same.mean < MEAN_BOUND && same.median <= MEDIAN_BOUND, `view ${k}, aerial ${aerial}: viewer and render differ: ${JSON.stringify(same)}`);
        assert.ok(!(other.mean < MEAN_BOUND && other.median <= MEDIAN_BOUND), `view ${k}, aerial ${aerial}: the sun on the other side passes the bounds: ${JSON.stringify(other)}`);
      }
    }
    assert.deepEqual(errors, []);
  } finally {
    await context.close();
  }
});
