// terrain.test.mjs — the viewer's terrain (a heightfield mesh lit and seen through the air by
// the model; crates/skysvd-cli/web/viewer.js, shaders/viewer/terrain.*.glsl) in headless
// Chromium + SwiftShader, by pixel statistics at 320 x 180. Which pixels are terrain, and how
// far they are, comes from window.skysvd.readTerrainDistance() (the same terrain pass writing
// distances into a float target).
//
//   node --test tests/browser/terrain.test.mjs
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { launchBrowser, startServer, openViewer, luma } from './helpers.mjs';
import { makeFixtureModel } from '../../packages/skysvd-web/test/fixture.mjs';

let server;
let browser;
const W = 320;
const H = 180;

before(async () => {
  server = await startServer();
  browser = await launchBrowser();
});

after(async () => {
  if (browser) await browser.close();
  if (server) await server.close();
});

async function viewer(opts = {}) {
  const v = await openViewer(browser, server.url, opts);
  if (v.status === 'ready') await v.page.evaluate(([w, h]) => window.skysvd.setCanvasSize(w, h), [W, H]);
  return v;
}

/** Pixels and terrain distances of one frame: {rgb: [[r, g, b]...], distance: [m or 0]...}. */
async function frame(page, state) {
  return page.evaluate((s) => {
    window.skysvd.setState(s);
    const px = window.skysvd.readPixels();
    const d = window.skysvd.readTerrainDistance();
    const rgb = [];
    for (let i = 0; i < px.width * px.height; i++) rgb.push([px.data[4 * i], px.data[4 * i + 1], px.data[4 * i + 2]]);
    return { rgb, distance: d.data, width: px.width, height: px.height, exposure: window.skysvd.info.exposure.scale, aerial: window.skysvd.info.aerial };
  }, state);
}

/** Mean colour of the pixels i where keep(i) holds, and their count. */
function mean(f, keep) {
  const m = { r: 0, g: 0, b: 0, n: 0 };
  f.rgb.forEach(([r, g, b], i) => {
    if (!keep(i)) return;
    m.r += r;
    m.g += g;
    m.b += b;
    m.n++;
  });
  return m.n ? { r: m.r / m.n, g: m.g / m.n, b: m.b / m.n, n: m.n } : m;
}

const gap = (a, b) => Math.hypot(a.r - b.r, a.g - b.g, a.b - b.b);
const ratioBR = (c) => (c.b + 1) / (c.r + 1);
const isTerrain = (f) => (i) => f.distance[i] > 0;

test('the model has an aerial perspective (else the terrain is drawn unfogged, and these tests say little)', async () => {
  const { page, context, errors } = await viewer();
  try {
    const f = await frame(page, { altitude_m: 2000, sun_elevation_deg: 5, sun_azimuth_deg: 180, yaw_deg: 180, pitch_deg: -3, fov_deg: 60, exposure: 'auto' });
    assert.ok(f.aerial, 'the test model carries aerial blocks');
    assert.ok(mean(f, isTerrain(f)).n > 0.3 * W * H, 'terrain covers the lower part of the picture');
    assert.match(await page.textContent('#ro-terrain'), /aerial perspective cached, per vertex/);
    assert.deepEqual(errors, []);
  } finally {
    await context.close();
  }
});

test('2000 m toward a sun at 5 deg: a distant ridge is closer in colour to the horizon sky than a near one', async () => {
  const { page, context } = await viewer();
  try {
    // From 30 km east of the terrain's centre looking west across it, where ridges 15-45 km
    // away show over the nearer hills.
    const view = { altitude_m: 2000, cam_x: 30000, cam_y: 0, sun_elevation_deg: 5, sun_azimuth_deg: 270, yaw_deg: 270, pitch_deg: -3, fov_deg: 60, exposure: 'auto' };
    const f = await frame(page, view);
    const near = mean(f, (i) => f.distance[i] > 0 && f.distance[i] < 5e3);
    const far = mean(f, (i) => f.distance[i] > 15e3);
    // The horizon sky: the sky pixels of the lowest rows where sky shows, left and right of the sun.
    const rows = [];
    for (let y = 0; y < f.height; y++) {
      let n = 0;
      for (let x = 0; x < f.width; x++) if (f.distance[y * f.width + x] === 0) n++;
      if (n > 0.5 * f.width) rows.push(y);
    }
    const low = rows.slice(-6);
    const sky = mean(f, (i) => low.includes(Math.floor(i / f.width)) && f.distance[i] === 0 && Math.abs((i % f.width) - f.width / 2) > 20);
    assert.ok(near.n > 200 && far.n > 200 && sky.n > 100, `near ${near.n}, far ${far.n}, sky ${sky.n} pixels`);
    console.log(`# near ${JSON.stringify(near)} far ${JSON.stringify(far)} sky ${JSON.stringify(sky)}`);
    assert.ok(gap(far, sky) < 0.6 * gap(near, sky), `colour distance to the horizon sky: far ${gap(far, sky).toFixed(1)}, near ${gap(near, sky).toFixed(1)}`);
    // Without aerial perspective the far ridges are not like the sky.
    const off = await frame(page, { ...view, aerial: 'off', exposure: Math.log2(683 / (1.2 * f.exposure)) });
    const farOff = mean(off, (i) => off.distance[i] > 15e3);
    assert.ok(gap(farOff, sky) > 2 * gap(far, sky), `without aerial perspective far ridges ${gap(farOff, sky).toFixed(1)} from the sky`);
  } finally {
    await context.close();
  }
});

test('the ground seen from 12 km is bluer than from sea level', async () => {
  const { page, context } = await viewer();
  try {
    const look = { sun_elevation_deg: 30, sun_azimuth_deg: 180, yaw_deg: 90, fov_deg: 60, exposure: 'auto' };
    const sea = await frame(page, { ...look, altitude_m: 0, pitch_deg: -25 });
    const high = await frame(page, { ...look, altitude_m: 12000, pitch_deg: -25 });
    const g0 = mean(sea, isTerrain(sea));
    const g12 = mean(high, isTerrain(high));
    assert.ok(g0.n > 0.4 * W * H && g12.n > 0.4 * W * H, 'ground fills the lower picture');
    console.log(`# ground b/r at sea level ${ratioBR(g0).toFixed(3)}, at 12 km ${ratioBR(g12).toFixed(3)}`);
    assert.ok(ratioBR(g12) > 1.15 * ratioBR(g0), `b/r 12 km ${ratioBR(g12).toFixed(3)} vs sea level ${ratioBR(g0).toFixed(3)}`);
  } finally {
    await context.close();
  }
});

test('at night (sun -10 deg) the terrain is dark', async () => {
  const { page, context } = await viewer();
  try {
    const view = { altitude_m: 1500, sun_azimuth_deg: 180, yaw_deg: 160, pitch_deg: -4, fov_deg: 60 };
    const day = await frame(page, { ...view, sun_elevation_deg: 20, exposure: 'auto' });
    const ev = Math.log2(683 / (1.2 * day.exposure));
    const night = await frame(page, { ...view, sun_elevation_deg: -10, exposure: ev });
    const tDay = mean(day, isTerrain(day));
    const tNight = mean(night, isTerrain(night));
    console.log(`# terrain luma: day ${luma(tDay).toFixed(1)}, night ${luma(tNight).toFixed(2)} at the day's EV100 ${ev.toFixed(2)}`);
    assert.ok(luma(tNight) < 5 && luma(tNight) < 0.05 * luma(tDay), `night terrain luma ${luma(tNight).toFixed(2)} vs day ${luma(tDay).toFixed(1)}`);
    // With the eye adapted to the night sky the terrain stays darker than the sky above it.
    const adapted = await frame(page, { ...view, sun_elevation_deg: -10, exposure: 'auto' });
    const terrain = mean(adapted, isTerrain(adapted));
    const sky = mean(adapted, (i) => adapted.distance[i] === 0);
    assert.ok(luma(terrain) < luma(sky), `adapted: terrain ${luma(terrain).toFixed(1)} vs sky ${luma(sky).toFixed(1)}`);
  } finally {
    await context.close();
  }
});

test('SVD sky only (terrain off, also ?terrain=0) renders the model as before', async () => {
  const { page, context } = await viewer({ query: '?terrain=0' });
  try {
    assert.equal(await page.evaluate(() => window.skysvd.state.terrain), false);
    assert.equal(await page.isChecked('#terrain'), false);
    assert.match(await page.textContent('#ro-terrain'), /SVD sky only/);
    // Below the horizon the model's own ground, as the CPU runtime gives it.
    for (const [relAz, el] of [[30, -8], [120, -20], [5, -3]]) {
      const res = await page.evaluate(([relAz, el]) => {
        const s = window.skysvd;
        s.setState({ altitude_m: 2000, sun_elevation_deg: 15, sun_azimuth_deg: 100, yaw_deg: 100 + relAz, pitch_deg: el, fov_deg: 20, exposure: 'auto', terrain: false });
        const got = s.readRegion(0.49, 0.48, 0.51, 0.52);
        const d = s.readTerrainDistance();
        const key = s.info.exposure.key;
        const enc = (c) => (c <= 0.0031308 ? 12.92 * c : 1.055 * Math.pow(c, 1 / 2.4) - 0.055) * 255;
        return { got: [got.r, got.g, got.b], want: s.radiance(relAz, el).map((v) => enc(1 - Math.exp(-v / key))), terrain: s.info.terrain_nodes, distances: d.data.some((v) => v > 0) };
      }, [relAz, el]);
      for (let c = 0; c < 3; c++) assert.ok(Math.abs(res.got[c] - res.want[c]) <= 3, `relAz ${relAz} el ${el}: ${res.got} vs ${res.want}`);
    }
    // Turning the terrain on changes the ground, off again restores it exactly.
    const state = { altitude_m: 2000, sun_elevation_deg: 15, sun_azimuth_deg: 100, yaw_deg: 100, pitch_deg: -8, fov_deg: 60, exposure: 'auto' };
    const before = await page.evaluate((s) => { window.skysvd.setState({ ...s, terrain: false }); return window.skysvd.readPixels().data; }, state);
    const withTerrain = await page.evaluate((s) => { window.skysvd.setState({ ...s, terrain: true }); return window.skysvd.readPixels().data; }, state);
    const after2 = await page.evaluate((s) => { window.skysvd.setState({ ...s, terrain: false }); return window.skysvd.readPixels().data; }, state);
    assert.deepEqual(after2, before);
    assert.notDeepEqual(withTerrain, before);
  } finally {
    await context.close();
  }
});

test('the terrain does not pop: flying, climbing and turning change the picture a little each frame', async () => {
  const { page, context } = await viewer();
  try {
    const diffs = await page.evaluate(() => {
      const s = window.skysvd;
      const steps = [];
      // 250 m/s at 30 frames a second forward, climbing at 60 m/s, through the LOD ranges.
      for (let i = 0; i < 24; i++) steps.push({ altitude_m: 1800 + 2 * i, cam_x: 0, cam_y: 9000 + 8.3 * i, sun_elevation_deg: 25, sun_azimuth_deg: 200, yaw_deg: 0, pitch_deg: -6, fov_deg: 60, exposure: 12 });
      const out = [];
      let prev = null;
      for (const st of steps) {
        s.setState(st);
        const px = s.readPixels().data;
        if (prev) {
          let d = 0;
          for (let i = 0; i < px.length; i += 4) d += Math.abs(px[i] - prev[i]) + Math.abs(px[i + 1] - prev[i + 1]) + Math.abs(px[i + 2] - prev[i + 2]);
          out.push(d / (px.length / 4) / 3);
        }
        prev = px;
      }
      return out;
    });
    const sorted = [...diffs].sort((a, b) => a - b);
    const median = sorted[sorted.length >> 1];
    console.log(`# mean |change| per frame: median ${median.toFixed(3)}, max ${sorted[sorted.length - 1].toFixed(3)} codes`);
    assert.ok(sorted[sorted.length - 1] < 1.5, `largest frame-to-frame change ${sorted[sorted.length - 1].toFixed(3)} codes`);
    assert.ok(sorted[sorted.length - 1] < 4 * median + 0.2, `a frame changes much more than the others (max ${sorted[sorted.length - 1].toFixed(3)}, median ${median.toFixed(3)})`);
  } finally {
    await context.close();
  }
});

test('the eye is never inside the terrain, from 0 to 20 km', async () => {
  const { page, context } = await viewer();
  try {
    for (const altitude_m of [0, 300, 1500, 3000, 8000, 20000]) {
      for (const [cam_x, cam_y] of [[0, 0], [20500, -7300], [-41000, 33000], [1e7, 3e6]]) {
        const r = await page.evaluate((s) => {
          window.skysvd.setState(s);
          const down = window.skysvd.readTerrainDistance();
          window.skysvd.setState({ ...s, pitch_deg: 25 });
          const level = window.skysvd.readTerrainDistance();
          const at = (d, x, y) => d.data[Math.floor(y * d.height) * d.width + Math.floor(x * d.width)];
          let sky = 0;
          for (let i = 0; i < level.width * level.height / 2; i++) if (level.data[i] === 0) sky++;
          return { below: at(down, 0.5, 0.5), skyAbove: sky / (level.width * level.height / 2) };
        }, { altitude_m, cam_x, cam_y, sun_elevation_deg: 30, sun_azimuth_deg: 180, yaw_deg: 45, pitch_deg: -89, fov_deg: 60, exposure: 'auto' });
        const where = `altitude ${altitude_m} m at (${cam_x}, ${cam_y})`;
        if (Math.hypot(cam_x, cam_y) > 70e3) {
          // Far from the terrain's disc: the model's own flat ground, no mesh.
          assert.equal(r.below, 0, `${where}: no terrain below`);
          continue;
        }
        assert.ok(r.below >= Math.min(altitude_m, 30) && r.below <= altitude_m + 10, `${where}: ground straight below at ${r.below} m`);
        // The terrain stays below a cone of slope 0.35 (19 deg) under the eye: above 25 deg, sky.
        assert.ok(r.skyAbove > 0.95, `${where}: the sky shows in the upper half looking 25 deg up (${r.skyAbove})`);
      }
    }
  } finally {
    await context.close();
  }
});

test('aerial perspective cached or exactly per vertex and per pixel give the same picture within a code or two', async () => {
  const { page, context } = await viewer();
  try {
    for (const view of [
      { altitude_m: 2000, sun_elevation_deg: 5, sun_azimuth_deg: 180, yaw_deg: 180, pitch_deg: -3 },
      { altitude_m: 12000, sun_elevation_deg: 40, sun_azimuth_deg: 90, yaw_deg: 200, pitch_deg: -25 },
    ]) {
      for (const aerial of ['cache', 'vertex']) {
        const r = await page.evaluate(([v, a]) => {
          const s = window.skysvd;
          s.setState({ ...v, fov_deg: 60, exposure: 'auto', aerial: a });
          const x = s.readPixels().data;
          s.setState({ aerial: 'pixel' });
          const y = s.readPixels().data;
          const d = s.readTerrainDistance().data;
          const diffs = [];
          for (let i = 0; i < d.length; i++) if (d[i] > 0) for (let c = 0; c < 3; c++) diffs.push(Math.abs(x[4 * i + c] - y[4 * i + c]));
          diffs.sort((p, q) => p - q);
          return { mean: diffs.reduce((p, q) => p + q, 0) / diffs.length, p99: diffs[Math.floor(0.99 * diffs.length)], n: diffs.length };
        }, [view, aerial]);
        console.log(`# ${aerial} vs per pixel at ${view.altitude_m} m: mean ${r.mean.toFixed(3)}, p99 ${r.p99} codes over ${r.n / 3} terrain pixels`);
        assert.ok(r.n > 3 * 0.2 * W * H && r.mean < 1 && r.p99 <= 4, `${aerial}: ${JSON.stringify(r)}`);
      }
    }
  } finally {
    await context.close();
  }
});

test('a GPU that cannot make the aerial-perspective cache gets the whole lookup per vertex, and the page says so', async () => {
  const { page, context, errors } = await viewer();
  try {
    const view = { altitude_m: 2000, sun_elevation_deg: 5, sun_azimuth_deg: 180, yaw_deg: 180, pitch_deg: -3, fov_deg: 60, exposure: 'auto' };
    const r = await page.evaluate(async (v) => {
      const s = window.skysvd;
      s.setState({ ...v, aerial: 'vertex' });
      const exact = s.readPixels().data;
      // The viewer's own module instance (same URL): its cache now fails as on such a GPU.
      const pkg = await import('/skysvd-web/src/index.js');
      pkg.SkyRenderer.prototype.aerialCacheUniforms = () => { throw new pkg.RendererError('3-D layers not renderable (simulated)'); };
      s.setState({ aerial: 'cache' });
      const fallback = s.readPixels().data;
      let differ = 0;
      for (let i = 0; i < exact.length; i++) differ += exact[i] !== fallback[i];
      return { differ };
    }, view);
    await page.evaluate(() => window.skysvd.renderOnce());
    assert.equal(r.differ, 0, 'the fallback draws the per-vertex picture');
    assert.match(await page.textContent('#ro-terrain'), /per vertex \(no cache on this GPU\)/);
    assert.deepEqual(errors, []);
  } finally {
    await context.close();
  }
});

test('a model without an aerial perspective: the terrain is drawn unfogged, the page says so', async () => {
  const plain = Buffer.from(makeFixtureModel({ A: 4, S: 12, E: 16, Z: 16, terms: 8, aerial: null }));
  const route = (r) => r.fulfill({ status: 200, contentType: 'application/octet-stream', body: plain });
  const { page, context, errors } = await viewer({ route });
  try {
    const f = await frame(page, { altitude_m: 2000, sun_elevation_deg: 20, sun_azimuth_deg: 180, yaw_deg: 150, pitch_deg: -3, fov_deg: 60, exposure: 'auto' });
    assert.equal(f.aerial, false);
    assert.ok(mean(f, isTerrain(f)).n > 0.3 * W * H, 'terrain drawn');
    await page.waitForTimeout(100);
    assert.match(await page.textContent('#ro-terrain'), /no aerial perspective/);
    assert.deepEqual(errors, []);
  } finally {
    await context.close();
  }
});
