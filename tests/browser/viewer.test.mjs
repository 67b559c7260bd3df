// viewer.test.mjs — browser tests of the skysvd viewer (headless Chromium + SwiftShader).
//
//   node --test tests/browser/
//
// Pixel statistics come from window.skysvd.readRegion (renders, then reads the WebGL
// framebuffer). The canvas is fixed at 320x180 to keep SwiftShader quick.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { launchBrowser, startServer, openViewer, region, luma, modelPath } from './helpers.mjs';

let server;
let browser;
const W = 320;
const H = 180;

before(async () => {
  server = await startServer();
  browser = await launchBrowser();
  console.log(`# viewer served by ${server.kind} at ${server.url}, model ${modelPath()}`);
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

const CENTRE = [0.42, 0.42, 0.58, 0.58];
const ratioBR = (c) => (c.b + 1) / (c.r + 1);
const ratioRB = (c) => (c.r + 1) / (c.b + 1);

/** Fixed manual EV100 that puts the auto-exposure key of `state` at x = 1. */
async function referenceEV(page, state) {
  return page.evaluate((s) => {
    window.skysvd.setState({ ...s, exposure: 'auto' });
    window.skysvd.renderOnce();
    const key = window.skysvd.info.exposure.key;
    return Math.log2((683 * key) / 1.2);
  }, state);
}

test('page loads without console errors and reports the model', async () => {
  const { page, context, errors } = await viewer();
  try {
    assert.equal(await page.textContent('#status'), 'ready');
    const model = await page.evaluate(() => window.skysvd.model);
    assert.ok(model.terms >= 1);
    assert.equal(model.bytes, readFileSync(modelPath()).length);
    await page.evaluate(() => window.skysvd.renderOnce());
    await page.waitForTimeout(200);
    assert.equal(await page.textContent('#ro-terms'), String(model.terms));
    assert.match(await page.textContent('#ro-size'), /bytes/);
    assert.match(await page.textContent('#ro-frame'), /ms|…/);
    assert.equal(await page.isVisible('#message'), false);
    const px = await region(page, { altitude_m: 1000, sun_elevation_deg: 30, pitch_deg: 10 }, [0, 0, 1, 1]);
    assert.ok(luma(px) > 20, `picture is not black (${JSON.stringify(px)})`);
    assert.deepEqual(errors, []);
  } finally {
    await context.close();
  }
});

test('noon at sea level: zenith bluer and darker than the horizon', async () => {
  const { page, context } = await viewer();
  try {
    const base = { altitude_m: 0, sun_elevation_deg: 60, sun_azimuth_deg: 180, fov_deg: 60, terrain: false };
    const ev = await referenceEV(page, { ...base, yaw_deg: 90, pitch_deg: 10 });
    const zenith = await region(page, { ...base, exposure: ev, yaw_deg: 0, pitch_deg: 89.9 }, CENTRE);
    // horizon band 2..6 deg above the horizon, 90 deg from the sun
    const horizon = await region(page, { ...base, exposure: ev, yaw_deg: 90, pitch_deg: 0 }, [0.3, 0.4, 0.7, 0.47]);
    assert.ok(ratioBR(zenith) > ratioBR(horizon), `b/r zenith ${ratioBR(zenith).toFixed(3)} vs horizon ${ratioBR(horizon).toFixed(3)}`);
    assert.ok(luma(horizon) > luma(zenith), `luma horizon ${luma(horizon).toFixed(1)} vs zenith ${luma(zenith).toFixed(1)}`);
    assert.ok(zenith.b > zenith.r, 'zenith is blue');
  } finally {
    await context.close();
  }
});

test('sun at 2 deg: the sky near the sun is warmer than the opposite side', async () => {
  const { page, context } = await viewer();
  try {
    const base = { altitude_m: 0, sun_elevation_deg: 2, sun_azimuth_deg: 250, fov_deg: 40, pitch_deg: 5, terrain: false };
    const ev = await referenceEV(page, { ...base, yaw_deg: 250 });
    // look 8 deg beside the sun so that the (tiny) disc is not in the sampled patch
    const near = await region(page, { ...base, exposure: ev, yaw_deg: 258 }, CENTRE);
    const far = await region(page, { ...base, exposure: ev, yaw_deg: 70 }, CENTRE);
    assert.ok(ratioRB(near) > ratioRB(far), `r/b near ${ratioRB(near).toFixed(3)} vs opposite ${ratioRB(far).toFixed(3)}`);
    assert.ok(luma(near) > luma(far), 'the sky near the sun is brighter');
  } finally {
    await context.close();
  }
});

test('at 20 km the zenith is darker than at sea level (fixed exposure)', async () => {
  const { page, context } = await viewer();
  try {
    const look = { sun_elevation_deg: 45, sun_azimuth_deg: 180, yaw_deg: 0, pitch_deg: 89.9, fov_deg: 60, terrain: false };
    const ev = await referenceEV(page, { ...look, altitude_m: 0 });
    const sea = await region(page, { ...look, altitude_m: 0, exposure: ev }, CENTRE);
    const high = await region(page, { ...look, altitude_m: 20000, exposure: ev }, CENTRE);
    assert.ok(luma(high) < 0.8 * luma(sea), `zenith luma 20 km ${luma(high).toFixed(1)} vs sea level ${luma(sea).toFixed(1)}`);
  } finally {
    await context.close();
  }
});

test('sun at -8 deg dims the sky compared with sun at 10 deg (fixed exposure)', async () => {
  const { page, context } = await viewer();
  try {
    const look = { altitude_m: 1000, sun_azimuth_deg: 180, yaw_deg: 180, pitch_deg: 15, fov_deg: 70, terrain: false };
    const ev = await referenceEV(page, { ...look, sun_elevation_deg: 10 });
    const day = await region(page, { ...look, sun_elevation_deg: 10, exposure: ev }, [0, 0, 1, 0.6]);
    const dusk = await region(page, { ...look, sun_elevation_deg: -8, exposure: ev }, [0, 0, 1, 0.6]);
    assert.ok(luma(dusk) < 0.6 * luma(day), `luma at -8 deg ${luma(dusk).toFixed(1)} vs 10 deg ${luma(day).toFixed(1)}`);
  } finally {
    await context.close();
  }
});

test('GPU pixels match the CPU reconstruction of the model', async () => {
  const { page, context } = await viewer();
  try {
    for (const [relAz, el, h, sun] of [[70, 20, 1000, 30], [150, 45, 7000, 20], [10, 8, 2000, 5]]) {
      const res = await page.evaluate(([relAz, el, h, sun]) => {
        const s = window.skysvd;
        s.setState({ altitude_m: h, sun_elevation_deg: sun, sun_azimuth_deg: 100, yaw_deg: 100 + relAz, pitch_deg: el, fov_deg: 20, exposure: 'auto', terrain: false });
        const got = s.readRegion(0.49, 0.48, 0.51, 0.52);
        const key = s.info.exposure.key;
        const L = s.radiance(relAz, el);
        const enc = (c) => (c <= 0.0031308 ? 12.92 * c : 1.055 * Math.pow(c, 1 / 2.4) - 0.055) * 255;
        const want = L.map((v) => enc(1 - Math.exp(-v / key)));
        return { got: [got.r, got.g, got.b], want };
      }, [relAz, el, h, sun]);
      for (let c = 0; c < 3; c++) {
        assert.ok(Math.abs(res.got[c] - res.want[c]) <= 6, `relAz ${relAz} el ${el}: got ${res.got.map((x) => x.toFixed(1))} want ${res.want.map((x) => x.toFixed(1))}`);
      }
    }
  } finally {
    await context.close();
  }
});

test('moving the altitude slider with real input events changes the picture', async () => {
  const { page, context } = await viewer();
  try {
    await page.evaluate(() => window.skysvd.setState({ altitude_m: 0, sun_elevation_deg: 20, yaw_deg: 180, pitch_deg: 0, exposure: 'auto' }));
    const before = await page.evaluate(() => window.skysvd.readPixels().data);
    const box = await page.locator('#altitude').boundingBox();
    await page.mouse.click(box.x + box.width * 0.9, box.y + box.height / 2);
    await page.waitForFunction(() => window.skysvd.state.altitude_m > 12000);
    await page.focus('#altitude');
    await page.keyboard.press('ArrowRight');
    const alt = await page.evaluate(() => window.skysvd.state.altitude_m);
    assert.ok(alt > 12000, `altitude after click ${alt}`);
    assert.match(await page.textContent('#altitude-out'), /\d+ m/);
    // The sliders span the model's axes, and the state is clamped to them.
    const axes = await page.evaluate((back) => {
      const h = window.skysvd.model.header;
      window.skysvd.setState({ altitude_m: 1e6 });
      const clamped = window.skysvd.state.altitude_m;
      window.skysvd.setState({ altitude_m: back });
      return { max: h.altitude.max_m, sunMin: h.sun_elevation.min_deg, slider: Number(document.getElementById('altitude').max), sunSlider: Number(document.getElementById('sun-elevation').min), clamped };
    }, alt);
    assert.equal(axes.slider, axes.max);
    assert.equal(axes.sunSlider, axes.sunMin);
    assert.equal(axes.clamped, axes.max);
    const after = await page.evaluate(() => window.skysvd.readPixels().data);
    let diff = 0;
    for (let i = 0; i < before.length; i += 4) diff += Math.abs(before[i] - after[i]) + Math.abs(before[i + 1] - after[i + 1]) + Math.abs(before[i + 2] - after[i + 2]);
    const mean = diff / (before.length / 4) / 3;
    assert.ok(mean > 2, `mean absolute pixel change ${mean.toFixed(2)}`);
    await page.waitForTimeout(300);
    assert.match(await page.textContent('#ro-altitude'), new RegExp(`${Math.round(alt)} m`));
  } finally {
    await context.close();
  }
});

test('presets, drag to look and the animations update the state', async () => {
  const { page, context } = await viewer();
  try {
    await page.click('#preset-7000');
    let s = await page.evaluate(() => window.skysvd.state);
    assert.equal(s.altitude_m, 7000);
    assert.equal(s.sun_elevation_deg, 20);
    assert.equal(s.yaw_deg, s.sun_azimuth_deg);
    assert.ok(s.pitch_deg < 0 && s.pitch_deg > -10);
    await page.click('#preset-2000');
    s = await page.evaluate(() => window.skysvd.state);
    assert.equal(s.altitude_m, 2000);
    assert.equal(s.sun_elevation_deg, 5);
    // drag on the canvas (right part of the window, away from the panel)
    await page.mouse.move(500, 200);
    await page.mouse.down();
    await page.mouse.move(560, 230, { steps: 4 });
    await page.mouse.up();
    const dragged = await page.evaluate(() => window.skysvd.state);
    assert.notEqual(dragged.yaw_deg, s.yaw_deg);
    assert.ok(dragged.pitch_deg > s.pitch_deg);
    await page.check('#anim-day');
    const sun0 = await page.evaluate(() => window.skysvd.state.sun_azimuth_deg);
    await page.waitForFunction((a) => window.skysvd.state.sun_azimuth_deg !== a, sun0, { timeout: 10000 });
    await page.uncheck('#anim-day');
    await page.check('#anim-climb');
    const alt0 = await page.evaluate(() => window.skysvd.state.altitude_m);
    await page.waitForFunction((a) => window.skysvd.state.altitude_m !== a, alt0, { timeout: 10000 });
    await page.uncheck('#anim-climb');
  } finally {
    await context.close();
  }
});

test('ray-marched comparison and split screen render', async () => {
  const { page, context, errors } = await viewer();
  try {
    await page.evaluate(() => window.skysvd.setCanvasSize(160, 90));
    const base = { altitude_m: 1000, sun_elevation_deg: 40, sun_azimuth_deg: 180, yaw_deg: 90, fov_deg: 60, exposure: 'auto', terrain: true };
    const zen = await region(page, { ...base, mode: 'raymarch', pitch_deg: 89.9 }, CENTRE);
    const hor = await region(page, { ...base, mode: 'raymarch', pitch_deg: 0 }, [0.3, 0.4, 0.7, 0.47]);
    assert.ok(zen.b > zen.r, `ray-marched zenith is blue (${JSON.stringify(zen)})`);
    assert.ok(ratioBR(zen) > ratioBR(hor), 'ray-marched zenith bluer than horizon');
    const split = await page.evaluate((b) => {
      window.skysvd.setState({ ...b, mode: 'split', split: 0.5, pitch_deg: 5 });
      return window.skysvd.readPixels();
    }, base);
    // the divider column is white
    const x = Math.round(split.width / 2) - 1;
    const y = Math.round(split.height * 0.2);
    const i = (y * split.width + x) * 4;
    assert.ok(split.data[i] > 200 && split.data[i + 1] > 200 && split.data[i + 2] > 200, 'divider drawn');
    assert.equal(await page.inputValue('#mode'), 'split');
    assert.deepEqual(errors, []);
  } finally {
    await context.close();
  }
});

test('canvas follows the window size and devicePixelRatio', async () => {
  const context = await browser.newContext({ viewport: { width: 400, height: 250 }, deviceScaleFactor: 2 });
  const page = await context.newPage();
  try {
    await page.goto(server.url);
    await page.waitForFunction(() => document.getElementById('status').textContent === 'ready', null, { timeout: 60000 });
    await page.evaluate(() => window.skysvd.renderOnce());
    assert.deepEqual(await page.evaluate(() => [window.skysvd.info.canvas[0], window.skysvd.info.canvas[1]]), [800, 500]);
    await page.setViewportSize({ width: 300, height: 200 });
    await page.waitForFunction(() => document.getElementById('view').width === 600, null, { timeout: 10000 });
    assert.equal(await page.evaluate(() => document.getElementById('view').height), 400);
  } finally {
    await context.close();
  }
});

async function expectModelError(route, pattern) {
  const { page, context, status } = await viewer({ route, expectReady: false });
  try {
    assert.notEqual(status, 'ready');
    assert.ok(await page.isVisible('#message'), 'error message box is visible');
    const text = await page.textContent('#message');
    assert.match(text, pattern);
    assert.match(status, pattern);
    assert.ok(text.length > 20 && text.length < 2000, 'the message is readable');
  } finally {
    await context.close();
  }
}

test('a corrupt model shows a readable error instead of a blank canvas', async () => {
  const good = readFileSync(modelPath());
  await expectModelError((r) => r.fulfill({ status: 200, contentType: 'application/octet-stream', body: Buffer.from('this is not a sky model at all, just some garbage bytes.........') }), /not a skysvd model|bad magic/);
  await expectModelError((r) => r.fulfill({ status: 200, contentType: 'application/octet-stream', body: good.subarray(0, Math.floor(good.length / 2)) }), /checksum|truncated/);
  const flipped = Buffer.from(good);
  flipped[flipped.length - 40] ^= 0x5a;
  await expectModelError((r) => r.fulfill({ status: 200, contentType: 'application/octet-stream', body: flipped }), /checksum mismatch/);
  await expectModelError((r) => r.fulfill({ status: 404, contentType: 'text/plain', body: 'nope' }), /HTTP 404/);
});

test('without WebGL2 the page says so', async () => {
  {
    const { page, context, status } = await viewer({ query: '?nowebgl2', expectReady: false });
    try {
      assert.match(status, /WebGL2/);
      assert.ok(await page.isVisible('#message'));
      assert.match(await page.textContent('#message'), /WebGL2 is not available/);
    } finally {
      await context.close();
    }
  }
  {
    const init = () => {
      const orig = HTMLCanvasElement.prototype.getContext;
      HTMLCanvasElement.prototype.getContext = function (kind, ...rest) {
        return kind === 'webgl2' ? null : orig.call(this, kind, ...rest);
      };
    };
    const { page, context, status } = await viewer({ init, expectReady: false });
    try {
      assert.match(status, /WebGL2 is not available/);
      assert.ok(await page.isVisible('#message'));
    } finally {
      await context.close();
    }
  }
});
