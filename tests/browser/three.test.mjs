// three.test.mjs — the three.js example (examples/three/, served by `skysvd view` at /three/
// with three.js from node_modules/three under /vendor/three/) in headless Chromium +
// SwiftShader: it loads without console errors, draws a picture, the noon sky is bluer at the
// zenith than at the horizon, the sun lights the side of an object facing it, and its sky
// (SkySVD, a ShaderMaterial on the package's GLSL, three's tone mapping set to skysvd's curve)
// is the SkyRenderer's picture for the same camera — a mirrored sky fails the same bounds —
// for the test model and for a version-2 model (column groups) cut from it.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { launchBrowser, startServer, openViewer, modelPath } from './helpers.mjs';
import { groupedTestModel } from '../../packages/skysvd-web/test/fixture.mjs';

let server;
let browser;
const W = 320;
const H = 180;

before(async () => {
  server = await startServer();
  browser = await launchBrowser();
  console.log(`# three.js example served by ${server.kind} at ${server.url}three/, model ${modelPath()}`);
});

after(async () => {
  if (browser) await browser.close();
  if (server) await server.close();
});

/** The example page; `model` (bytes) replaces the served model when given. */
const example = (query, model = null) => openViewer(browser, `${server.url}three/`, {
  width: W,
  height: H,
  query: `?aa=0&shadows=0&${query}`,
  route: model && ((route) => route.fulfill({ body: Buffer.from(model), contentType: 'application/octet-stream' })),
});

/** Mean sRGB code of a region [x0, y0, x1, y1] in canvas fractions from the top left, after setState. */
function region(page, state, box) {
  return page.evaluate(([s, b]) => {
    const t = window.skysvdThree;
    t.setState(s);
    const { width, height, pixels } = t.read();
    const [x0, x1] = [Math.floor(b[0] * width), Math.ceil(b[2] * width)];
    // rows from the bottom in WebGL
    const [y0, y1] = [Math.floor((1 - b[3]) * height), Math.ceil((1 - b[1]) * height)];
    const sum = [0, 0, 0];
    for (let y = y0; y < y1; y++) for (let x = x0; x < x1; x++) for (let c = 0; c < 3; c++) sum[c] += pixels[4 * (y * width + x) + c];
    const n = (x1 - x0) * (y1 - y0);
    return { r: sum[0] / n, g: sum[1] / n, b: sum[2] / n };
  }, [state, box]);
}
const ratioBR = (c) => (c.b + 1) / (c.r + 1);
const luma = (c) => 0.2126 * c.r + 0.7152 * c.g + 0.0722 * c.b;

test('the example loads without console errors and draws a picture that is not blank', async () => {
  const { page, context, errors } = await example('altitude_m=0&sun_elevation_deg=30&sun_azimuth_deg=135&yaw_deg=160&pitch_deg=8&fov_deg=70');
  try {
    const stats = await page.evaluate(() => {
      const { width, height, pixels } = window.skysvdThree.read();
      let sum = 0;
      let sum2 = 0;
      for (let i = 0; i < width * height; i++) {
        const y = 0.2126 * pixels[4 * i] + 0.7152 * pixels[4 * i + 1] + 0.0722 * pixels[4 * i + 2];
        sum += y;
        sum2 += y * y;
      }
      const n = width * height;
      return { width, height, mean: sum / n, sd: Math.sqrt(Math.max(sum2 / n - (sum / n) ** 2, 0)) };
    });
    assert.deepEqual([stats.width, stats.height], [W, H]);
    assert.ok(stats.mean > 30 && stats.mean < 250, `mean luma ${stats.mean}`);
    // sky above, dark ground and lit objects below: far from uniform
    assert.ok(stats.sd > 20, `luma spread ${stats.sd}`);
    assert.deepEqual(errors, []);
  } finally {
    await context.close();
  }
});

test('noon at sea level: the zenith is bluer than the horizon; the sun lights the sphere\'s sunny side', async () => {
  const { page, context, errors } = await example('altitude_m=0&sun_elevation_deg=60&sun_azimuth_deg=180');
  try {
    const base = { altitude_m: 0, sun_elevation_deg: 60, sun_azimuth_deg: 180, fov_deg: 60 };
    const zenith = await region(page, { ...base, yaw_deg: 0, pitch_deg: 89.9 }, [0.42, 0.42, 0.58, 0.58]);
    // 2..6 deg above the horizon, looking north (no objects there), 120 deg from the sun
    const horizon = await region(page, { ...base, yaw_deg: 0, pitch_deg: 0 }, [0.3, 0.34, 0.7, 0.44]);
    assert.ok(ratioBR(zenith) > ratioBR(horizon), `b/r zenith ${ratioBR(zenith).toFixed(3)} vs horizon ${ratioBR(horizon).toFixed(3)}`);
    assert.ok(zenith.b > zenith.r, `zenith is blue ${JSON.stringify(zenith)}`);
    // The grey sphere (bearing 150, 12 m) with the sun low at bearing 60, 90 deg left of the
    // view: its left (north-east) half is brighter than its right half.
    const sides = await page.evaluate(() => {
      const t = window.skysvdThree;
      t.setState({ sun_azimuth_deg: 60, sun_elevation_deg: 10, yaw_deg: 150, pitch_deg: -5, fov_deg: 20 });
      const { width, height, pixels } = t.read();
      const THREE = t.THREE;
      const sphere = t.scene.children.find((o) => o.isMesh && o.geometry.type === 'SphereGeometry');
      const c = sphere.position.clone().project(t.camera);
      const px = (x, y) => {
        const i = 4 * (Math.round(y) * width + Math.round(x));
        return 0.2126 * pixels[i] + 0.7152 * pixels[i + 1] + 0.0722 * pixels[i + 2];
      };
      // the sphere's radius in pixels: 1.2 m at the sphere's distance
      const edge = sphere.position.clone().add(new THREE.Vector3().crossVectors(t.camera.up, sphere.position.clone().sub(t.camera.position)).normalize().multiplyScalar(1.2)).project(t.camera);
      const r = Math.abs(edge.x - c.x) * width / 2;
      const cx = (c.x + 1) * width / 2;
      const cy = (c.y + 1) * height / 2;
      return { left: px(cx - 0.6 * r, cy), right: px(cx + 0.6 * r, cy), r };
    });
    console.log(`# zenith ${JSON.stringify(zenith)}, horizon ${JSON.stringify(horizon)}, sphere ${JSON.stringify(sides)}`);
    assert.ok(sides.r > 5, `sphere radius ${sides.r} px`);
    assert.ok(sides.left > sides.right + 10, `sunny side ${sides.left} vs shaded side ${sides.right}`);
    assert.deepEqual(errors, []);
  } finally {
    await context.close();
  }
});

// The sun 25 deg right of the view centre, in the picture: a mirrored sky differs.
const VIEW = { altitude_m: 1000, sun_elevation_deg: 15, sun_azimuth_deg: 65, yaw_deg: 40, pitch_deg: 10, fov_deg: 70 };
// Bounds on the per-pixel difference of display codes between SkySVD in three.js and
// SkyRenderer (same GLSL, same exposure 1 / L98, skysvd's tone curve in both; three applies
// sRGB in its colour-space chunk, SkyRenderer in skysvd_srgb_encode). Measured at 320 x 180
// with the 32 x 32 test model under SwiftShader: mean |diff| 0.015, 99th percentile of the
// worst channel 1, max 3; CPU vs GPU reconstruction 0; against the mirrored picture: mean 23,
// p99 67.
const MEAN_BOUND = 0.5;
const P99_BOUND = 2;

for (const [label, model] of [['the test model', null], ['a version-2 model (column groups)', 'grouped']]) test(`SkySVD in three.js draws the SkyRenderer's picture for the same camera; a mirrored sky fails (${label})`, async () => {
  const { page, context, errors } = await example('tone=skysvd', model && groupedTestModel(new Uint8Array(readFileSync(modelPath()))));
  try {
    const result = await page.evaluate(async (v) => {
      const t = window.skysvdThree;
      t.skyOnly(true);
      t.setState(v);
      const three = t.read();
      // the GPU reconstruction path, same picture
      const { SkySVD } = await import('skysvd-web/three');
      const gpuSky = new SkySVD(t.model, { renderer: t.renderer, reconstruction: 'gpu' });
      t.scene.remove(t.sky);
      t.scene.add(gpuSky);
      gpuSky.update({ altitude_m: v.altitude_m, sun_elevation_deg: v.sun_elevation_deg, sun_azimuth_deg: v.sun_azimuth_deg });
      t.renderer.render(t.scene, t.camera);
      const gl3 = t.renderer.getContext();
      const gpu = new Uint8Array(three.pixels.length);
      gl3.readPixels(0, 0, three.width, three.height, gl3.RGBA, gl3.UNSIGNED_BYTE, gpu);
      t.scene.remove(gpuSky);
      t.scene.add(t.sky);
      gpuSky.dispose();
      // SkyRenderer on its own canvas
      const { SkyRenderer } = await import('skysvd-web');
      const canvas = document.createElement('canvas');
      canvas.width = three.width;
      canvas.height = three.height;
      const gl = canvas.getContext('webgl2', { antialias: false });
      const sr = new SkyRenderer(gl);
      sr.setModel(t.model);
      sr.render({ ...v, exposure: 'auto' });
      const ref = new Uint8Array(three.pixels.length);
      gl.readPixels(0, 0, three.width, three.height, gl.RGBA, gl.UNSIGNED_BYTE, ref);
      sr.dispose();
      const compare = (a, b, mirror) => {
        const { width: w, height: h } = three;
        const worst = new Float64Array(w * h);
        let sum = 0;
        for (let y = 0; y < h; y++) {
          for (let x = 0; x < w; x++) {
            const i = y * w + x;
            const j = y * w + (mirror ? w - 1 - x : x);
            let m = 0;
            for (let c = 0; c < 3; c++) {
              const d = Math.abs(a[4 * i + c] - b[4 * j + c]);
              sum += d;
              m = Math.max(m, d);
            }
            worst[i] = m;
          }
        }
        worst.sort();
        return { mean: sum / (3 * w * h), p99: worst[Math.floor(0.99 * (w * h - 1))], max: worst[w * h - 1] };
      };
      return {
        direct: compare(three.pixels, ref, false),
        mirrored: compare(three.pixels, ref, true),
        gpu: compare(gpu, three.pixels, false),
        exposure: t.renderer.toneMappingExposure,
        groups: t.model.info.groups.length,
      };
    }, VIEW);
    if (model) assert.ok(result.groups > 1, `${result.groups} group(s)`);
    console.log(`# three.js vs SkyRenderer: ${JSON.stringify(result)}`);
    assert.ok(result.direct.mean <= MEAN_BOUND && result.direct.p99 <= P99_BOUND, `three.js vs SkyRenderer ${JSON.stringify(result.direct)}`);
    assert.ok(result.gpu.mean <= MEAN_BOUND && result.gpu.p99 <= P99_BOUND, `GPU vs CPU reconstruction ${JSON.stringify(result.gpu)}`);
    // the same bounds reject a mirrored sky (the test can fail)
    assert.ok(result.mirrored.mean > 4 * MEAN_BOUND && result.mirrored.p99 > 4 * P99_BOUND, `mirrored ${JSON.stringify(result.mirrored)}`);
    assert.deepEqual(errors, []);
  } finally {
    await context.close();
  }
});

test('SkySVD.fog: a black wall 20 km away shows the in-scatter of the CPU runtime, also from the cache; without the fog it stays black', async () => {
  const { page, context, errors } = await example('altitude_m=2000&sun_elevation_deg=10&sun_azimuth_deg=135');
  try {
    const r = await page.evaluate(async ([w, h]) => {
      const THREE = await import('three');
      const { loadModel } = await import('skysvd-web');
      const { SkySVD, installToneCurve } = await import('skysvd-web/three');
      const model = loadModel(await (await fetch('/model.skysvd')).arrayBuffer());
      if (!model.info.aerial) return { skip: 'the test model has no aerial perspective' };
      const canvas = document.createElement('canvas');
      canvas.width = w;
      canvas.height = h;
      const renderer = new THREE.WebGLRenderer({ canvas, antialias: false, preserveDrawingBuffer: true });
      installToneCurve(renderer);
      const view = { altitude_m: 2000, sun_elevation_deg: 10, sun_azimuth_deg: 135 };
      const sky = new SkySVD(model, { renderer }).update(view);
      renderer.toneMappingExposure = sky.autoExposure();
      // Camera at the origin looking north (three's -Z), 3 deg down; a wall 20 km north.
      const camera = new THREE.PerspectiveCamera(20, w / h, 1, 1e6);
      camera.rotation.x = -3 * Math.PI / 180;
      const wall = new THREE.Mesh(new THREE.PlaneGeometry(40000, 40000), new THREE.MeshBasicMaterial({ color: 0x000000 }));
      wall.position.set(0, 0, -20000);
      const scene = new THREE.Scene();
      scene.add(sky, wall);
      const centre = () => {
        renderer.render(scene, camera);
        const gl = renderer.getContext();
        const px = new Uint8Array(4);
        gl.readPixels(w / 2, h / 2, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
        return Array.from(px.slice(0, 3));
      };
      const bare = centre();
      sky.fog(wall.material);
      const fogged = centre();
      // The same from the sky's cache (out to 30 km), and with a cache that stops short of the
      // wall (5 km: the wall reads the first 5 km's in-scatter, so the cache is what is read).
      const cachedWall = new THREE.Mesh(wall.geometry, sky.fog(new THREE.MeshBasicMaterial({ color: 0x000000 }), { cache: { maxDistance_m: 30000 } }));
      cachedWall.position.copy(wall.position);
      scene.remove(wall);
      scene.add(cachedWall);
      const cached = centre();
      sky.fog(new THREE.MeshBasicMaterial(), { cache: { maxDistance_m: 5000 } });
      const short = centre();
      const glError = renderer.getContext().getError();
      // The CPU runtime at the centre pixel's ray: bearing 0 (relative azimuth -135 deg), -3 deg,
      // the wall's distance along it.
      const d = 20000 / Math.cos(3 * Math.PI / 180);
      const ap = model.aerialPerspective(view.altitude_m, view.sun_elevation_deg, -135, -3, d);
      const x = ap.inscatter.map((v) => renderer.toneMappingExposure * v);
      const enc = (c) => 255 * (c <= 0.0031308 ? 12.92 * c : 1.055 * Math.pow(c, 1 / 2.4) - 0.055);
      return { bare, fogged, cached, short, glError, want: x.map((v) => enc(1 - Math.exp(-v))) };
    }, [W, H]);
    if (r.skip) {
      console.log(`# skipped: ${r.skip}`);
      return;
    }
    console.log(`# wall: bare ${r.bare}, fogged ${r.fogged}, from the cache ${r.cached} (cache to 5 km: ${r.short}), CPU in-scatter ${r.want.map((v) => v.toFixed(1))}`);
    assert.deepEqual(r.bare, [0, 0, 0]);
    for (let c = 0; c < 3; c++) assert.ok(Math.abs(r.fogged[c] - r.want[c]) <= 2, `channel ${c}: ${r.fogged} vs ${r.want}`);
    for (let c = 0; c < 3; c++) assert.ok(Math.abs(r.cached[c] - r.want[c]) <= 2, `cached, channel ${c}: ${r.cached} vs ${r.want}`);
    assert.ok(r.short.every((v, c) => v < r.cached[c] - 5), `a cache to 5 km reads less in-scatter at 20 km: ${r.short} vs ${r.cached}`);
    assert.equal(r.glError, 0);
    assert.deepEqual(errors, []);
  } finally {
    await context.close();
  }
});
