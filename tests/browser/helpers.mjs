// helpers.mjs — shared setup for the browser tests and the benchmark.
//
// Server: the real `skysvd view MODEL --port 0` (binary from $SKYSVD_BIN, else
// target/release/skysvd). When $SKYSVD_BIN is not set and the default binary is missing or
// cannot serve (e.g. a CLI without the `view` subcommand yet), a tiny Node static server
// that mimics it (web/ assets, the skysvd-web package under /skysvd-web/, /model.skysvd) is
// used instead, with a warning.
// Setting $SKYSVD_BIN makes the real binary mandatory; $SKYSVD_SERVER=node always uses the
// stand-in (the package's modules as they are in the tree, whatever a binary embeds).
//
// Model: $SKYSVD_TEST_MODEL, else a synthetic fixture (packages/skysvd-web/test/fixture.mjs)
// in a temp dir.
// Browser: $CHROMIUM or /usr/bin/chromium (Debian's package), through playwright-core.

import { spawn } from 'node:child_process';
import { createServer } from 'node:http';
import { existsSync, mkdtempSync, readFileSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { dirname, join, resolve, extname } from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';
import { makeFixtureModel } from '../../packages/skysvd-web/test/fixture.mjs';

const HERE = dirname(fileURLToPath(import.meta.url));
export const REPO = resolve(HERE, '../..');
export const WEB_DIR = join(REPO, 'crates/skysvd-cli/web');
export const PACKAGE_DIR = join(REPO, 'packages/skysvd-web');

export const CHROMIUM_ARGS = [
  '--no-sandbox',
  '--disable-background-networking',
  '--disable-component-update',
  '--disable-sync',
  '--no-first-run',
  '--enable-unsafe-swiftshader',
  '--use-angle=swiftshader',
];

export async function launchBrowser() {
  const executablePath = process.env.CHROMIUM || '/usr/bin/chromium';
  if (!existsSync(executablePath)) {
    throw new Error(`Chromium not found at ${executablePath} (apt-get install -y chromium, or set CHROMIUM)`);
  }
  return chromium.launch({ executablePath, args: CHROMIUM_ARGS, headless: true });
}

let fixturePath = null;
/** Path of the model the tests use. */
export function modelPath() {
  if (process.env.SKYSVD_TEST_MODEL) return resolve(process.env.SKYSVD_TEST_MODEL);
  if (!fixturePath) {
    const dir = mkdtempSync(join(tmpdir(), 'skysvd-fixture-'));
    fixturePath = join(dir, 'fixture.skysvd');
    writeFileSync(fixturePath, makeFixtureModel());
  }
  return fixturePath;
}

const MIME = {
  '.html': 'text/html; charset=utf-8',
  '.js': 'text/javascript; charset=utf-8',
  '.css': 'text/css; charset=utf-8',
};

/** Node stand-in for `skysvd view` (same routes). */
function startNodeServer(model) {
  const bytes = readFileSync(model);
  const server = createServer((req, res) => {
    const path = decodeURIComponent((req.url || '/').split('?')[0]);
    const name = path === '/' ? 'index.html' : path.slice(1);
    if (name === 'model.skysvd') {
      res.writeHead(200, { 'Content-Type': 'application/octet-stream', 'Content-Length': bytes.length, 'Cache-Control': 'no-store' });
      res.end(bytes);
      return;
    }
    // The viewer's own files, and the package's modules under skysvd-web/src/ (as view.rs);
    // the three.js example at three/ and three.js's modules under vendor/three/.
    const pkg = /^skysvd-web\/src\/[a-z.]+\.js$/.test(name);
    const ex = /^three\/([a-z]+\.(js|html))?$/.exec(name);
    const vendor = /^vendor\/three\/((?:[A-Za-z0-9_-][A-Za-z0-9._-]*\/)*[A-Za-z0-9_-][A-Za-z0-9._-]*\.js)$/.exec(name);
    const file = pkg ? join(PACKAGE_DIR, name.slice('skysvd-web/'.length))
      : ex ? join(REPO, 'examples/three', ex[1] || 'index.html')
        : vendor ? join(REPO, 'node_modules/three', vendor[1]) : join(WEB_DIR, name);
    if ((pkg || ex || vendor || (!name.includes('/') && !name.startsWith('.'))) && MIME[extname(file)] && existsSync(file)) {
      res.writeHead(200, { 'Content-Type': MIME[extname(file)], 'Cache-Control': 'no-store' });
      res.end(readFileSync(file));
      return;
    }
    res.writeHead(404, { 'Content-Type': 'text/plain' });
    res.end('404 not found\n');
  });
  return new Promise((res, rej) => {
    server.on('error', rej);
    server.listen(0, '127.0.0.1', () => {
      const { port } = server.address();
      res({ url: `http://127.0.0.1:${port}/`, kind: 'node', close: () => new Promise((r) => server.close(r)) });
    });
  });
}

/** Spawn `BIN view MODEL --port 0` and wait for its `skysvd viewer: URL` line. */
function startBinary(bin, model, timeoutMs = 30000) {
  return new Promise((res, rej) => {
    const child = spawn(bin, ['view', model, '--port', '0'], { stdio: ['ignore', 'pipe', 'pipe'] });
    let out = '';
    let err = '';
    let done = false;
    const finish = (fn, v) => {
      if (done) return;
      done = true;
      clearTimeout(timer);
      fn(v);
    };
    const timer = setTimeout(() => {
      child.kill('SIGKILL');
      finish(rej, new Error(`${bin} view did not print its URL within ${timeoutMs} ms; stdout: ${out} stderr: ${err}`));
    }, timeoutMs);
    child.stdout.on('data', (d) => {
      out += d;
      const m = out.match(/skysvd viewer: (http:\/\/\S+)/);
      if (m) {
        const url = m[1].endsWith('/') ? m[1] : m[1] + '/';
        finish(res, {
          url,
          kind: 'binary',
          close: () => new Promise((r) => {
            if (child.exitCode !== null) return r();
            child.once('exit', () => r());
            child.kill('SIGTERM');
          }),
        });
      }
    });
    child.stderr.on('data', (d) => (err += d));
    child.on('error', (e) => finish(rej, e));
    child.on('exit', (code) => finish(rej, new Error(`${bin} view exited with code ${code} before printing its URL; stderr: ${err.trim()}`)));
  });
}

/** Start the viewer server for the test model. Returns {url, kind, close()}. */
export async function startServer() {
  const model = modelPath();
  const explicit = process.env.SKYSVD_BIN;
  if (process.env.SKYSVD_SERVER === 'node') {
    if (explicit) throw new Error('SKYSVD_SERVER=node and SKYSVD_BIN contradict each other');
    return startNodeServer(model);
  }
  const bin = explicit ? resolve(explicit) : join(REPO, 'target/release/skysvd');
  if (explicit) return startBinary(bin, model);
  if (existsSync(bin)) {
    try {
      return await startBinary(bin, model, 15000);
    } catch (e) {
      console.warn(`# warning: ${bin} could not serve (${e.message.split('\n')[0]}); using the Node stand-in server`);
    }
  }
  return startNodeServer(model);
}

/** Open the viewer in a new page; resolves once #status is 'ready' (or an error is shown). */
export async function openViewer(browser, url, { width = 640, height = 400, query = '', init, route, expectReady = true } = {}) {
  const context = await browser.newContext({ viewport: { width, height }, deviceScaleFactor: 1 });
  const page = await context.newPage();
  const errors = [];
  page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  page.on('pageerror', (e) => errors.push(String(e)));
  if (init) await page.addInitScript(init);
  if (route) await page.route('**/model.skysvd*', route);
  await page.goto(url + query);
  await page.waitForFunction(() => {
    const s = document.getElementById('status');
    return s && !/^loading/.test(s.textContent);
  }, null, { timeout: 60000 });
  const status = await page.textContent('#status');
  if (expectReady && status !== 'ready') throw new Error(`viewer not ready: ${status}; console errors: ${errors.join(' | ')}`);
  return { page, context, errors, status };
}

/** Mean sRGB (0..255) of a region given in canvas fractions, after setting state. */
export async function region(page, state, box) {
  return page.evaluate(([s, b]) => {
    if (s) window.skysvd.setState(s);
    return window.skysvd.readRegion(b[0], b[1], b[2], b[3]);
  }, [state, box]);
}

export const luma = (c) => 0.2126 * c.r + 0.7152 * c.g + 0.0722 * c.b;
