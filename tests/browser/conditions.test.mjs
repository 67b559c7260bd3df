// conditions.test.mjs — the viewer on a model family (docs/atmosphere.md "Model families"): one
// slider per condition axis, and the picture changing as the physics says when they move —
// haze brings the low sky on the sun's side toward the sun's colour, more ozone makes the
// twilight zenith bluer. The family (earth, visibility 10 / 150 km x ozone 200 / 450 DU, a
// small grid) is baked and compressed here by the CLI (SKYSVD_BIN), served in place of the
// test model; a model of one atmosphere shows no condition sliders.
//
//   SKYSVD_BIN=target/release/skysvd node --test tests/browser/conditions.test.mjs
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { mkdtempSync, readFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join, resolve } from 'node:path';
import { spawnSync } from 'node:child_process';
import { launchBrowser, startServer, openViewer, REPO } from './helpers.mjs';

const BIN = process.env.SKYSVD_BIN ? resolve(process.env.SKYSVD_BIN) : join(REPO, 'target/release/skysvd');
let server;
let browser;
let familyBytes;

function run(args) {
  const r = spawnSync(BIN, args, { encoding: 'utf8' });
  assert.equal(r.status, 0, `${args.join(' ')}: ${r.stderr}`);
}

before(async () => {
  const dir = mkdtempSync(join(tmpdir(), 'skysvd-conditions-'));
  const shards = [];
  for (const [v, o] of [[150, 200], [10, 200], [150, 450], [10, 450]]) {
    const out = join(dir, `v${v}-o${o}.skytable`);
    run(['bake', '-q', '--orders', '4', '--visibility-km', String(v), '--ozone-du', String(o), '--altitudes', '3',
      '--sun-elevations', '12', '--sky-map', '32x32', '--no-aerial', '-o', out]);
    shards.push(out);
  }
  const model = join(dir, 'family.skysvd');
  run(['compress', '-q', ...shards, '-o', model, '--offgrid-skies', '0', '--max-bytes', '0', '--terms', '24']);
  familyBytes = readFileSync(model);
  server = await startServer();
  browser = await launchBrowser();
});

after(async () => {
  if (browser) await browser.close();
  if (server) await server.close();
});

/** The viewer on the family (routed in place of model.skysvd), sky only, 320 x 180. */
async function familyViewer() {
  const v = await openViewer(browser, server.url, {
    query: '?terrain=0',
    route: (route) => route.fulfill({ status: 200, contentType: 'application/octet-stream', body: familyBytes }),
  });
  await v.page.evaluate(() => window.skysvd.setCanvasSize(320, 180));
  return v;
}

const region = (page, state, box) => page.evaluate(([s, b]) => {
  window.skysvd.setState(s);
  return window.skysvd.readRegion(...b);
}, [state, box]);

test('a family shows one slider per condition axis, and a single model none', async () => {
  const { page, context, errors } = await familyViewer();
  try {
    const info = await page.evaluate(() => window.skysvd.model);
    assert.deepEqual(info.condition_axes.map((a) => a.name), ['visibility_km', 'ozone_du']);
    assert.equal(info.conditions.visibility_km, 150); // the first table's
    assert.equal(await page.locator('#conditions input[type=range]').count(), 2);
    assert.equal(await page.isHidden('#conditions'), false);
    // Moving the visibility slider selects that visibility (log scale) and redraws.
    await page.evaluate(() => {
      const s = document.getElementById('condition-visibility_km');
      s.value = String(Math.log(30));
      s.dispatchEvent(new Event('input'));
    });
    const v = await page.evaluate(() => window.skysvd.model.conditions.visibility_km);
    assert.ok(Math.abs(v - 30) < 0.5, `visibility ${v}`);
    assert.match(await page.textContent('#ro-conditions'), /visibility 30 km, ozone 200 DU.*\(family\)/);
    assert.deepEqual(errors, []);
  } finally {
    await context.close();
  }
  const single = await openViewer(browser, server.url, { query: '?terrain=0' });
  try {
    assert.equal(await single.page.isHidden('#conditions'), true);
    const e = await single.page.evaluate(() => { try { window.skysvd.setState({ visibility_km: 20 }); return null; } catch (x) { return x.message; } });
    assert.match(e, /holds one atmosphere: conditions need a model family/);
  } finally {
    await single.context.close();
  }
});

test('haze whitens the low sky on the sun side; more ozone makes the twilight zenith bluer', async () => {
  const { page, context } = await familyViewer();
  try {
    // Sun at 30 deg, bearing 180; looking 45 deg to its side, 5 deg up: the band above the horizon.
    const low = { sun_elevation_deg: 30, sun_azimuth_deg: 180, yaw_deg: 135, pitch_deg: 6, fov_deg: 40, altitude_m: 0, exposure: 'auto', ozone_du: 300 };
    const box = [0.3, 0.45, 0.7, 0.55];
    const hazy = await region(page, { ...low, visibility_km: 10 }, box);
    const clear = await region(page, { ...low, visibility_km: 150 }, box);
    const rb = (c) => (c.r + 1) / (c.b + 1);
    console.log(`# low sky red/blue: hazy ${rb(hazy).toFixed(3)}, clear ${rb(clear).toFixed(3)}`);
    assert.ok(rb(hazy) > rb(clear) + 0.1, `hazy ${JSON.stringify(hazy)} clear ${JSON.stringify(clear)}`);
    // Sun 4 deg below the horizon; the zenith.
    const zenith = { sun_elevation_deg: -4, pitch_deg: 85, fov_deg: 30, visibility_km: 40, exposure: 'auto' };
    const centre = [0.4, 0.4, 0.6, 0.6];
    const thick = await region(page, { ...zenith, ozone_du: 450 }, centre);
    const thin = await region(page, { ...zenith, ozone_du: 200 }, centre);
    const br = (c) => (c.b + 1) / (c.r + 1);
    console.log(`# twilight zenith blue/red: 450 DU ${br(thick).toFixed(3)}, 200 DU ${br(thin).toFixed(3)}`);
    assert.ok(br(thick) > br(thin) + 0.05, `450 DU ${JSON.stringify(thick)} 200 DU ${JSON.stringify(thin)}`);
  } finally {
    await context.close();
  }
});
