// render_match.test.mjs — one camera, two renderers: `skysvd render` (the CPU runtime) and
// the viewer (the package's shaders in WebGL2) must draw the same picture, pixel by pixel,
// for the same yaw, pitch, field of view, sun bearing and a fixed EV100 exposure; a mirrored
// picture (the sun on the other side) must fail the same bounds.
//
// Needs the binary (SKYSVD_BIN, or target/release/skysvd) for `render`.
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
// The scene: the sun 20 deg right of the view centre, in the picture, so that a mirrored or
// rotated picture differs.
const VIEW = { altitude_m: 1000, sun_elevation_deg: 15, sun_azimuth_deg: 60, yaw_deg: 40, pitch_deg: 10, fov_deg: 70 };
// Bounds on the per-pixel difference of display codes (0..255). Measured at 320 x 180 with
// the 32 x 32 test model under SwiftShader, the viewer's default display-map path: mean |diff|
// 0.162, 99th percentile of the worst channel 1, max 4 (the exact path, ?sky=exact: 0.015 / 1 /
// 4; the CPU interpolates angles over 8 x 8 blocks, computes the sun disc's angle by acos and
// encodes through a code table; the GPU computes each pixel); against the mirrored render:
// mean 21, p99 59.
const MEAN_BOUND = 1;
const P99_BOUND = 4;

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

/** mean |diff| over all channels and the 99th percentile of each pixel's worst channel. */
function compare(a, b, { mirrorB = false } = {}) {
  const diffs = new Float64Array(W * H);
  let sum = 0;
  for (let y = 0; y < H; y++) {
    for (let x = 0; x < W; x++) {
      const i = y * W + x;
      const j = y * W + (mirrorB ? W - 1 - x : x);
      let worst = 0;
      for (let c = 0; c < 3; c++) {
        const d = Math.abs(a[4 * i + c] - b[3 * j + c]);
        sum += d;
        worst = Math.max(worst, d);
      }
      diffs[i] = worst;
    }
  }
  diffs.sort();
  return { mean: sum / (3 * W * H), p99: diffs[Math.floor(0.99 * (W * H - 1))], max: diffs[W * H - 1] };
}

test('skysvd render and the viewer draw the same picture for the same camera', { skip }, async () => {
  // A fixed exposure that puts the model's L98 at x = 1 (EV100 = log2(683 L98 / 1.2)).
  const model = loadModel(readFileSync(modelPath()));
  const ev = Math.round(10 * Math.log2((683 * model.l98(VIEW.altitude_m, VIEW.sun_elevation_deg)) / 1.2)) / 10;
  const dir = mkdtempSync(join(tmpdir(), 'skysvd-match-'));
  const png = join(dir, 'cpu.png');
  execFileSync(BIN, [
    'render', modelPath(), '-o', png, '-q',
    '--altitude', String(VIEW.altitude_m), '--sun-elevation', String(VIEW.sun_elevation_deg),
    '--sun-azimuth', String(VIEW.sun_azimuth_deg), '--yaw', String(VIEW.yaw_deg), '--pitch', String(VIEW.pitch_deg),
    '--fov', String(VIEW.fov_deg), '--width', String(W), '--height', String(H), '--exposure', String(ev),
  ]);
  const cpu = decodePng(readFileSync(png));
  assert.deepEqual([cpu.width, cpu.height, cpu.channels], [W, H, 3]);
  const { page, context, errors } = await openViewer(browser, server.url, { width: 640, height: 400 });
  try {
    const gpu = await page.evaluate(([w, h, view, ev]) => {
      window.skysvd.setCanvasSize(w, h);
      window.skysvd.setState({ ...view, exposure: ev, terrain: false, mode: 'svd' });
      return window.skysvd.readPixels();
    }, [W, H, VIEW, ev]);
    assert.deepEqual([gpu.width, gpu.height], [W, H]);
    const same = compare(gpu.data, cpu.data);
    const mirrored = compare(gpu.data, cpu.data, { mirrorB: true });
    console.log(`# EV100 ${ev}: viewer vs render mean |diff| ${same.mean.toFixed(3)}, p99 ${same.p99}, max ${same.max}; vs the mirrored render mean ${mirrored.mean.toFixed(2)}, p99 ${mirrored.p99}`);
    assert.ok(same.mean < MEAN_BOUND && same.p99 < P99_BOUND, `viewer and render differ: ${JSON.stringify(same)}`);
    assert.ok(!(mirrored.mean < MEAN_BOUND && mirrored.p99 < P99_BOUND), `a mirrored picture passes the bounds: ${JSON.stringify(mirrored)}`);
    assert.ok(mirrored.mean > 3 * MEAN_BOUND, 'the scene is not asymmetric enough to tell a mirror image');
    assert.deepEqual(errors, []);
  } finally {
    await context.close();
  }
});
