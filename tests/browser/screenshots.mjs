// screenshots.mjs — regenerate the viewer screenshots in docs/images/ (a script, not a test).
//
//   SKYSVD_BIN=target/release/skysvd node tests/browser/screenshots.mjs [MODEL] [--out DIR]
//
// MODEL defaults to $SKYSVD_TEST_MODEL (else the synthetic fixture, which is not what the
// docs should show). Starts `skysvd view MODEL --port 0` (same server/browser selection as
// the tests, helpers.mjs), opens the page at 1280x720 and saves:
//   viewer-7000m-sun20.png — after a click on the "7000 m / sun 20°" preset;
//   viewer-2000m-sun5.png  — after a click on the "2000 m / sun 5°" preset;
//   viewer-split.png       — the 7000 m preset with Renderer = split screen (SVD | ray-marched).
// Everything else is the page's default (auto exposure, terrain on, panel shown).

import { mkdirSync } from 'node:fs';
import { join, resolve } from 'node:path';
import { REPO, launchBrowser, startServer, openViewer } from './helpers.mjs';

const args = process.argv.slice(2);
const outIdx = args.indexOf('--out');
const outDir = resolve(outIdx >= 0 ? args[outIdx + 1] : join(REPO, 'docs/images'));
const positional = args.filter((a, i) => !a.startsWith('--') && (outIdx < 0 || i !== outIdx + 1));
if (positional[0]) process.env.SKYSVD_TEST_MODEL = resolve(positional[0]);
if (!process.env.SKYSVD_TEST_MODEL) console.warn('# warning: no MODEL given; using the synthetic fixture');
mkdirSync(outDir, { recursive: true });

const server = await startServer();
const browser = await launchBrowser();
try {
  const { page, errors } = await openViewer(browser, server.url, { width: 1280, height: 720 });
  page.setDefaultTimeout(120000);

  // Render synchronously (auto exposure snaps to its target) and check the frame is not blank.
  const settle = async () => {
    await page.evaluate(() => window.skysvd.renderOnce());
    const c = await page.evaluate(() => window.skysvd.readRegion(0.3, 0.05, 0.7, 0.4));
    if (!c || c.r + c.g + c.b < 15) throw new Error(`sky looks blank: ${JSON.stringify(c)}`);
    const status = await page.textContent('#status');
    if (status !== 'ready') throw new Error(`viewer status: ${status}`);
    return c;
  };
  const shot = async (name) => {
    const c = await settle();
    const file = join(outDir, name);
    await page.screenshot({ path: file, type: 'png' });
    const s = await page.evaluate(() => window.skysvd.state);
    console.log(`${file}: ${s.altitude_m} m, sun ${s.sun_elevation_deg}°, mode ${s.mode}; upper sky mean sRGB ${c.r.toFixed(0)},${c.g.toFixed(0)},${c.b.toFixed(0)}`);
  };

  await page.click('#preset-7000');
  await shot('viewer-7000m-sun20.png');
  await page.click('#preset-2000');
  await shot('viewer-2000m-sun5.png');
  await page.click('#preset-7000');
  await page.selectOption('#mode', 'split');
  await shot('viewer-split.png');

  if (errors.length) console.warn(`# console errors: ${errors.join(' | ')}`);
} finally {
  await browser.close();
  await server.close();
}
