// display_map.test.mjs — the package's fast sky ('display-map' path: the displayed sky
// resampled into a small map once per frame, one filtered fetch per pixel, the exact pass
// around the sun) draws the picture of the exact path ('exact': the conformance-tested lookup
// per pixel) within a code or two, at cameras that stress it: toward the sun, the horizon from
// the ground and from altitude (where it dips), the zenith, twilight, a wide field of view,
// and a picture with the sun's disc in it; a picture with the sun on the other side must fail
// the same bounds.
//
//   SKYSVD_BIN=target/release/skysvd SKYSVD_TEST_MODEL=target/earth.skysvd \
//   node --test tests/browser/display_map.test.mjs
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { launchBrowser, startServer } from './helpers.mjs';

const W = 480;
const H = 270;
// Bounds on |fast - exact| in display codes (0..255), every channel of every pixel: mean, the
// 99th percentile of each pixel's worst channel, and the worst. Measured (SwiftShader,
// 480 x 270): mean 0.10-0.15, p99 1, max 1 on the 64 x 64 default model; mean 0.12-0.16,
// p99 1, max 4 (the one-pixel horizon line at twilight) on the 32 x 32 test model. The display
// map stores 8-bit codes (up to 1/2 code of rounding, then filtered) and interpolates display
// values where the exact pass interpolates radiance; a missing sun disc would be ~100 codes.
const MEAN_BOUND = 0.5;
const P99_BOUND = 2;
const MAX_BOUND = 6;

const CAMERAS = [
  { name: 'viewer default', altitude_m: 1000, sun_elevation_deg: 25, sun_azimuth_deg: 180, yaw_deg: 180, pitch_deg: 8, fov_deg: 60 },
  { name: 'toward the sun, disc in view', altitude_m: 2000, sun_elevation_deg: 20, sun_azimuth_deg: 180, yaw_deg: 170, pitch_deg: 15, fov_deg: 60 },
  { name: 'low sun at the horizon', altitude_m: 10, sun_elevation_deg: 2, sun_azimuth_deg: 270, yaw_deg: 260, pitch_deg: 0, fov_deg: 50 },
  { name: 'away from the sun', altitude_m: 500, sun_elevation_deg: 35, sun_azimuth_deg: 90, yaw_deg: 270, pitch_deg: 10, fov_deg: 70 },
  { name: 'from 15 km, horizon dip', altitude_m: 15000, sun_elevation_deg: 10, sun_azimuth_deg: 0, yaw_deg: 40, pitch_deg: -8, fov_deg: 80 },
  { name: 'zenith', altitude_m: 1000, sun_elevation_deg: 50, sun_azimuth_deg: 135, yaw_deg: 0, pitch_deg: 89, fov_deg: 90 },
  { name: 'twilight', altitude_m: 0, sun_elevation_deg: -5, sun_azimuth_deg: 250, yaw_deg: 240, pitch_deg: 5, fov_deg: 70 },
  { name: 'wide field', altitude_m: 3000, sun_elevation_deg: 8, sun_azimuth_deg: 120, yaw_deg: 150, pitch_deg: 0, fov_deg: 115 },
];

let server;
let browser;

before(async () => {
  server = await startServer();
  browser = await launchBrowser();
});

after(async () => {
  if (browser) await browser.close();
  if (server) await server.close();
});

test("the 'display-map' path draws the 'exact' path's picture within a code or two", async () => {
  const context = await browser.newContext();
  const page = await context.newPage();
  const errors = [];
  page.on('pageerror', (e) => errors.push(String(e)));
  page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  try {
    await page.goto(server.url + '?nowebgl2');
    const results = await page.evaluate(async ([w, h, cameras]) => {
      const pkg = await import('/skysvd-web/src/index.js');
      const model = pkg.loadModel(await (await fetch('/model.skysvd')).arrayBuffer());
      const canvas = document.createElement('canvas');
      canvas.width = w;
      canvas.height = h;
      const gl = canvas.getContext('webgl2', { antialias: false, preserveDrawingBuffer: true });
      const sky = new pkg.SkyRenderer(gl, { path: 'display-map' });
      sky.setModel(model);
      const read = () => {
        const px = new Uint8Array(w * h * 4);
        gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
        return px;
      };
      const compare = (a, b) => {
        const worst = new Float64Array(w * h);
        let sum = 0;
        for (let i = 0; i < w * h; i++) {
          let m = 0;
          for (let c = 0; c < 3; c++) {
            const d = Math.abs(a[4 * i + c] - b[4 * i + c]);
            sum += d;
            m = Math.max(m, d);
          }
          worst[i] = m;
        }
        worst.sort();
        return { mean: sum / (3 * w * h), p99: worst[Math.floor(0.99 * (w * h - 1))], max: worst[w * h - 1] };
      };
      const out = [];
      for (const cam of cameras) {
        const frame = { ...cam, exposure: 'auto' };
        sky.render({ ...frame, path: 'exact' });
        const exact = read();
        const r = sky.render(frame);
        const fast = read();
        sky.render({ ...frame, path: 'exact', sun_azimuth_deg: cam.sun_azimuth_deg + 180 });
        const mirrored = read();
        const quad = sky.sunQuad(sky.frameUniforms(frame));
        out.push({ name: cam.name, exposure: r.exposure, sunInView: !!quad, same: compare(fast, exact), mirrored: compare(fast, mirrored) });
      }
      const size = sky.displayMap ? [sky.displayMap.w, sky.displayMap.h] : null;
      return { out, size, sky_map: [model.info.sky_map.cols, model.info.sky_map.rows], path: sky.path };
    }, [W, H, CAMERAS]);
    assert.equal(results.path, 'display-map');
    assert.ok(results.size, 'no display map was drawn');
    console.log(`# sky map ${results.sky_map.join('x')}, display map ${results.size.join('x')}, ${W}x${H}`);
    for (const r of results.out) {
      console.log(`# ${r.name.padEnd(30)} fast vs exact: mean ${r.same.mean.toFixed(3)}, p99 ${r.same.p99}, max ${r.same.max}; vs the sun mirrored: mean ${r.mirrored.mean.toFixed(2)}, p99 ${r.mirrored.p99}${r.sunInView ? '; sun quad drawn' : ''}`);
      assert.ok(Number.isFinite(r.exposure) && r.exposure > 0, `${r.name}: exposure ${r.exposure}`);
      assert.ok(r.same.mean < MEAN_BOUND && r.same.p99 <= P99_BOUND && r.same.max <= MAX_BOUND, `${r.name}: fast and exact differ: ${JSON.stringify(r.same)}`);
    }
    // The bounds can fail: at the asymmetric cameras a mirrored sun breaks them.
    for (const name of ['viewer default', 'toward the sun, disc in view', 'low sun at the horizon']) {
      const r = results.out.find((x) => x.name === name);
      assert.ok(!(r.mirrored.mean < MEAN_BOUND && r.mirrored.p99 <= P99_BOUND), `${name}: the mirrored sky passes the bounds: ${JSON.stringify(r.mirrored)}`);
    }
    assert.ok(results.out.find((x) => x.name === 'toward the sun, disc in view').sunInView, 'the sun should be in the picture');
    assert.deepEqual(errors, []);
  } finally {
    await context.close();
  }
});

test('SkyRenderer refuses an unknown path or display-map size', async () => {
  const context = await browser.newContext();
  const page = await context.newPage();
  try {
    await page.goto(server.url + '?nowebgl2');
    const messages = await page.evaluate(async () => {
      const pkg = await import('/skysvd-web/src/index.js');
      const gl = document.createElement('canvas').getContext('webgl2');
      const out = [];
      for (const make of [
        () => new pkg.SkyRenderer(gl, { path: 'fast' }),
        () => new pkg.SkyRenderer(gl, { displayMapSize: [64, 63] }),
        () => { new pkg.SkyRenderer(gl).path = 'nope'; },
      ]) {
        try {
          make();
          out.push(null);
        } catch (e) {
          out.push(`${e.name}: ${e.message}`);
        }
      }
      return out;
    });
    assert.match(messages[0], /RendererError: path must be one of 'exact', 'display-map', got "fast"/);
    assert.match(messages[1], /RendererError: displayMapSize must be/);
    assert.match(messages[2], /RendererError: path must be one of/);
  } finally {
    await context.close();
  }
});
