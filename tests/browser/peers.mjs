// peers.mjs — skysvd's three.js sky against its peers, in one headless-Chromium run (not a
// test: prints figures for docs/benchmarks.md).
//
//   node tests/browser/peers.mjs [--model target/earth.skysvd] [--frames 20] [--width 1280]
//                                [--height 720] [--takram-format exr|binary] [--json OUT]
//                                [--screenshots DIR] [--node-modules DIR] [--takram-generate]
//
// One page, one WebGLRenderer, one camera: the three.js example's default view (examples/three:
// sea level, sun 30 deg at bearing 135, view bearing 160 pitch 8, horizontal fov 70), sky only:
//   skysvd       SkySVD (skysvd-web/three), three's CustomToneMapping = skysvd's 1 - e^-x;
//   three Sky    three's Preetham `Sky` (three/addons/objects/Sky.js; the canonical example's
//                turbidity 10, rayleigh 3, mie 0.005 / 0.7, clouds off), ACES;
//   takram       @takram/three-atmosphere's SkyMaterial (Bruneton's precomputed textures from
//                its own package's assets/, served locally) through postprocessing's
//                half-float EffectComposer + AgX ToneMappingEffect, as its README sets it up;
//   takram (raw) the same SkyMaterial drawn straight to the canvas (no composer; not a finished
//                picture: the cost of the sky pass alone).
// Frames are interleaved (one of each in turn) and each is closed by a 1-pixel readPixels,
// which waits for the GPU; the machine's load varies, so the ratios are the robust figures.
// Under SwiftShader (a CPU rasteriser) the times are SwiftShader's, not a GPU's.
// Bytes: every response of the page, from playwright's network events, grouped by peer (three.js
// itself is common to all), uncompressed as served, with their gzip size alongside.

import { createServer } from 'node:http';
import { existsSync, readFileSync, statSync, writeFileSync, mkdirSync } from 'node:fs';
import { gzipSync } from 'node:zlib';
import { join, resolve, extname } from 'node:path';
import { REPO, launchBrowser } from './helpers.mjs';

const args = process.argv.slice(2);
const opt = (name, def) => {
  const i = args.indexOf(name);
  return i >= 0 ? args[i + 1] : def;
};
const MODEL = resolve(opt('--model', join(REPO, 'target/earth.skysvd')));
const FRAMES = parseInt(opt('--frames', '20'), 10);
const WIDTH = parseInt(opt('--width', '1280'), 10);
const HEIGHT = parseInt(opt('--height', '720'), 10);
const TAKRAM_FORMAT = opt('--takram-format', 'exr');
const JSON_OUT = opt('--json', null);
const SHOTS = opt('--screenshots', null);
const GENERATE = args.includes('--takram-generate');
const NM = resolve(opt('--node-modules', join(REPO, 'node_modules')));
const VIEW = { altitude_m: 0, sun_elevation_deg: 30, sun_azimuth_deg: 135, yaw_deg: 160, pitch_deg: 8, fov_deg: 70 };

for (const need of ['three/package.json', 'postprocessing/package.json', '@takram/three-atmosphere/package.json']) {
  if (!existsSync(join(NM, need))) throw new Error(`${join(NM, need)} missing: run npm ci`);
}
if (!existsSync(MODEL)) throw new Error(`model ${MODEL} not found (--model)`);

const PAGE = `<!doctype html><meta charset="utf-8"><title>sky peers</title>
<script type="importmap">{"imports": {
  "three": "/vendor/three/build/three.module.js",
  "three/addons/": "/vendor/three/examples/jsm/",
  "postprocessing": "/node_modules/postprocessing/build/index.js",
  "@takram/three-atmosphere": "/node_modules/@takram/three-atmosphere/build/index.js",
  "@takram/three-geospatial": "/node_modules/@takram/three-geospatial/build/index.js",
  "@takram/three-geospatial/shaders": "/node_modules/@takram/three-geospatial/build/shaders.js",
  "skysvd-web": "/skysvd-web/src/index.js",
  "skysvd-web/three": "/skysvd-web/src/three.js"
}}</script>
<link rel="icon" href="data:,"><style>body{margin:0}canvas{display:block}</style>
<canvas id="c" width="${WIDTH}" height="${HEIGHT}"></canvas>`;

const MIME = { '.js': 'text/javascript; charset=utf-8', '.html': 'text/html; charset=utf-8' };
// Plain relative paths only (no '..', no hidden names).
const SAFE = /^([A-Za-z0-9_@-][A-Za-z0-9._@-]*\/)*[A-Za-z0-9_-][A-Za-z0-9._-]*$/;

function fileFor(path) {
  const take = (prefix, dir) => {
    if (!path.startsWith(prefix)) return null;
    const rest = path.slice(prefix.length);
    return SAFE.test(rest) ? join(dir, rest) : undefined;
  };
  if (path === '/model.skysvd') return MODEL;
  for (const [prefix, dir] of [
    ['/vendor/three/', join(NM, 'three')],
    ['/node_modules/postprocessing/', join(NM, 'postprocessing')],
    ['/node_modules/@takram/', join(NM, '@takram')],
    ['/takram-assets/', join(NM, '@takram/three-atmosphere/assets')],
    ['/skysvd-web/src/', join(REPO, 'packages/skysvd-web/src')],
  ]) {
    const f = take(prefix, dir);
    if (f !== null) return f;
  }
  return undefined;
}

// What the server sent: [path, status, body]; the byte counts come from here (Chromium's
// DevTools buffer drops large bodies, so playwright's response.body() cannot be relied on).
const served = [];
const server = createServer((req, res) => {
  const path = decodeURIComponent((req.url || '/').split('?')[0]);
  const send = (status, type, body) => {
    res.writeHead(status, { 'Content-Type': type, 'Content-Length': body.length, 'Cache-Control': 'no-store' });
    res.end(body);
    served.push([path, status, body]);
  };
  if (path === '/' || path === '/bench.html') return send(200, MIME['.html'], Buffer.from(PAGE));
  const file = fileFor(path);
  if (file && existsSync(file) && statSync(file).isFile()) return send(200, MIME[extname(file)] || 'application/octet-stream', readFileSync(file));
  return send(404, 'text/plain', Buffer.from('404\n'));
});
await new Promise((r) => server.listen(0, '127.0.0.1', r));
const base = `http://127.0.0.1:${server.address().port}`;

/** Which peer a URL belongs to, and whether it is code or data. */
function classify(url) {
  const p = new URL(url).pathname;
  if (p === '/' || p === '/bench.html') return ['page', 'html'];
  if (/^\/vendor\/three\/build\//.test(p)) return ['three.js', 'js'];
  if (p === '/model.skysvd') return ['skysvd', 'data'];
  if (p.startsWith('/skysvd-web/')) return ['skysvd', 'js'];
  if (p === '/vendor/three/examples/jsm/objects/Sky.js') return ['three Sky', 'js'];
  if (p.startsWith('/takram-assets/')) return ['takram', 'data'];
  // EXRLoader (and its fflate) is loaded by three-geospatial for takram's textures.
  if (p.startsWith('/node_modules/') || p.startsWith('/vendor/three/examples/jsm/')) return ['takram', 'js'];
  return ['other', 'other'];
}

const browser = await launchBrowser();
const out = { view: VIEW, width: WIDTH, height: HEIGHT, frames: FRAMES, model: MODEL, takram_format: TAKRAM_FORMAT };
try {
  const context = await browser.newContext({ viewport: { width: WIDTH, height: HEIGHT }, deviceScaleFactor: 1 });
  const page = await context.newPage();
  const errors = [];
  page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  page.on('pageerror', (e) => errors.push(String(e)));
  const statuses = [];
  page.on('response', (r) => statuses.push([new URL(r.url()).pathname, r.status()]));
  await page.goto(`${base}/bench.html`);

  // Set-up, one peer after the other (so that each one's loading time is its own).
  out.setup = await page.evaluate(async ([v, takramFormat]) => {
    const t0 = performance.now();
    const THREE = await import('three');
    const canvas = document.getElementById('c');
    const renderer = new THREE.WebGLRenderer({ canvas, antialias: false });
    renderer.setPixelRatio(1);
    renderer.setSize(canvas.width, canvas.height, false);
    const gl = renderer.getContext();
    const debug = gl.getExtension('WEBGL_debug_renderer_info');
    const camera = new THREE.PerspectiveCamera(50, canvas.width / canvas.height, 0.1, 5000);
    camera.position.set(0, 1.7, 0);
    const DEG = Math.PI / 180;
    const [y, p] = [v.yaw_deg * DEG, v.pitch_deg * DEG];
    // skysvd's (east, north, up) -> three (x, z, -y)
    const enu3 = (e, n, u) => new THREE.Vector3(e, u, -n);
    camera.lookAt(camera.position.clone().add(enu3(Math.cos(p) * Math.sin(y), Math.cos(p) * Math.cos(y), Math.sin(p))));
    camera.fov = (2 * Math.atan(Math.tan((v.fov_deg * DEG) / 2) * (canvas.height / canvas.width))) / DEG;
    camera.updateProjectionMatrix();
    const [se, sa] = [v.sun_elevation_deg * DEG, v.sun_azimuth_deg * DEG];
    const sunEnu = [Math.cos(se) * Math.sin(sa), Math.cos(se) * Math.cos(sa), Math.sin(se)];
    const setup = { three_ms: performance.now() - t0, renderer: debug ? gl.getParameter(debug.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER) };
    const peers = {};

    // skysvd
    let t = performance.now();
    const [{ loadModel }, { SkySVD, installToneCurve }] = await Promise.all([import('skysvd-web'), import('skysvd-web/three')]);
    const model = loadModel(await (await fetch('/model.skysvd')).arrayBuffer());
    const skyA = new SkySVD(model, { renderer });
    skyA.update({ altitude_m: v.altitude_m, sun_elevation_deg: v.sun_elevation_deg, sun_azimuth_deg: v.sun_azimuth_deg });
    const exposureA = skyA.autoExposure();
    installToneCurve(null);
    const sceneA = new THREE.Scene().add(skyA);
    peers.skysvd = {
      render: () => { renderer.toneMapping = THREE.CustomToneMapping; renderer.toneMappingExposure = exposureA; renderer.render(sceneA, camera); },
    };
    setup.skysvd_ms = performance.now() - t;
    setup.skysvd_model = { terms: model.info.terms, precision: model.info.precision, sky_map: model.info.sky_map, bytes: model.info.bytes };

    // three.js's Sky (Preetham)
    t = performance.now();
    const { Sky } = await import('three/addons/objects/Sky.js');
    const skyB = new Sky();
    skyB.scale.setScalar(450000);
    const u = skyB.material.uniforms;
    u.turbidity.value = 10;
    u.rayleigh.value = 3;
    u.mieCoefficient.value = 0.005;
    u.mieDirectionalG.value = 0.7;
    u.cloudCoverage.value = 0;
    u.sunPosition.value.copy(enu3(...sunEnu));
    const sceneB = new THREE.Scene().add(skyB);
    peers['three Sky'] = {
      render: () => { renderer.toneMapping = THREE.ACESFilmicToneMapping; renderer.toneMappingExposure = 0.5; renderer.render(sceneB, camera); },
    };
    setup.three_sky_ms = performance.now() - t;

    // @takram/three-atmosphere
    t = performance.now();
    try {
      const [atm, geo, pp] = await Promise.all([import('@takram/three-atmosphere'), import('@takram/three-geospatial'), import('postprocessing')]);
      const material = new atm.SkyMaterial();
      const quad = new THREE.Mesh(new THREE.PlaneGeometry(2, 2), material);
      quad.frustumCulled = false;
      const sceneC = new THREE.Scene().add(quad);
      const textures = await new Promise((resolve, reject) => {
        const loader = new atm.PrecomputedTexturesLoader({ format: takramFormat }).setType(renderer);
        loader.load('/takram-assets/', resolve, undefined, reject);
      });
      Object.assign(material, textures);
      // The scene's frame (three: x east, y up, z south) placed on the WGS84 ellipsoid at
      // 35.7 N 139.7 E, sea level: world -> ECEF = ENU frame there x (x, y, z) -> (x, -z, y).
      const origin = new geo.Geodetic(geo.radians(139.7), geo.radians(35.7), v.altitude_m).toECEF();
      const enuFrame = geo.Ellipsoid.WGS84.getEastNorthUpFrame(origin, new THREE.Matrix4());
      const yUpToEnu = new THREE.Matrix4().set(1, 0, 0, 0, 0, 0, -1, 0, 0, 1, 0, 0, 0, 0, 0, 1);
      material.worldToECEFMatrix.copy(enuFrame).multiply(yUpToEnu);
      material.sunDirection.set(...sunEnu).transformDirection(enuFrame);
      const composer = new pp.EffectComposer(renderer, { frameBufferType: THREE.HalfFloatType });
      composer.addPass(new pp.RenderPass(sceneC, camera));
      composer.addPass(new pp.EffectPass(camera, new pp.ToneMappingEffect({ mode: pp.ToneMappingMode.AGX })));
      composer.setSize(canvas.width, canvas.height, false);
      peers.takram = {
        render: () => { renderer.toneMapping = THREE.NoToneMapping; renderer.toneMappingExposure = 1; composer.render(); },
      };
      peers['takram (raw)'] = {
        render: () => { renderer.toneMapping = THREE.NoToneMapping; renderer.toneMappingExposure = 1; renderer.setRenderTarget(null); renderer.render(sceneC, camera); },
      };
      setup.takram_ms = performance.now() - t;
    } catch (e) {
      setup.takram_error = String(e && e.stack ? e.stack : e);
    }

    const px = new Uint8Array(4);
    const sync = () => gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
    window.__peers = { peers, sync, renderer, THREE, skyA, model, v, gl, canvas };
    // first frames (shader compilation), timed apart
    setup.first_frame_ms = {};
    for (const [name, peer] of Object.entries(peers)) {
      const t1 = performance.now();
      peer.render();
      sync();
      setup.first_frame_ms[name] = performance.now() - t1;
    }
    return setup;
  }, [VIEW, TAKRAM_FORMAT]);

  if (SHOTS) {
    mkdirSync(SHOTS, { recursive: true });
    for (const name of await page.evaluate(() => Object.keys(window.__peers.peers))) {
      await page.evaluate((n) => { window.__peers.peers[n].render(); }, name);
      await page.screenshot({ path: join(SHOTS, `${name.replace(/[^a-z]+/gi, '_')}.png`) });
    }
  }

  // Frame times, interleaved.
  out.frames_ms = await page.evaluate(async (n) => {
    const { peers, sync } = window.__peers;
    const names = Object.keys(peers);
    const times = Object.fromEntries(names.map((k) => [k, []]));
    for (let w = 0; w < 3; w++) for (const k of names) { peers[k].render(); sync(); }
    for (let i = 0; i < n; i++) {
      for (const k of names) {
        const t = performance.now();
        peers[k].render();
        sync();
        times[k].push(performance.now() - t);
      }
      await new Promise((r) => setTimeout(r, 0));
    }
    return times;
  }, FRAMES);

  // skysvd's reconstruction when the viewpoint changes: CPU (default) vs GPU.
  out.update_ms = await page.evaluate(async () => {
    const { THREE, renderer, model, v } = window.__peers;
    const { SkySVD } = await import('skysvd-web/three');
    const result = {};
    // drawn into a 64 x 64 target: the figure is the update, not the sky pass
    const target = new THREE.WebGLRenderTarget(64, 64);
    const camera = new THREE.PerspectiveCamera();
    const draw = (scene) => {
      renderer.setRenderTarget(target);
      renderer.render(scene, camera);
      renderer.readRenderTargetPixels(target, 0, 0, 1, 1, new Uint8Array(4));
      renderer.setRenderTarget(null);
    };
    for (const mode of ['cpu', 'gpu']) {
      const sky = new SkySVD(model, { renderer, reconstruction: mode });
      const scene = new THREE.Scene().add(sky);
      sky.update({ altitude_m: v.altitude_m, sun_elevation_deg: 5, sun_azimuth_deg: v.sun_azimuth_deg });
      draw(scene); // compile, upload
      const times = [];
      for (let i = 0; i < 15; i++) {
        const t = performance.now();
        sky.update({ sun_elevation_deg: 10 + i * 3 });
        draw(scene); // uploads the CPU texture / samples the GPU target
        times.push(performance.now() - t);
      }
      const frameOnly = [];
      for (let i = 0; i < 5; i++) {
        const t = performance.now();
        draw(scene);
        frameOnly.push(performance.now() - t);
      }
      result[mode] = { update_and_frame: times, frame: frameOnly };
      sky.dispose();
    }
    target.dispose();
    // the CPU work alone: skyMap (reconstruction), L98, SH
    const cpu = { skyMap: [], l98: [], sh9: [] };
    for (let i = 0; i < 10; i++) {
      let t = performance.now();
      const map = model.skyMap(v.altitude_m, 10 + i * 3);
      cpu.skyMap.push(performance.now() - t);
      t = performance.now();
      map.l98();
      cpu.l98.push(performance.now() - t);
      if (i < 4) {
        t = performance.now();
        map.sh9(v.sun_azimuth_deg);
        cpu.sh9.push(performance.now() - t);
      }
    }
    result.cpu_work = cpu;
    return result;
  });

  // takram's alternative to downloading its textures: Bruneton's precomputation on the GPU.
  if (GENERATE) {
    out.takram_generate = await page.evaluate(async () => {
      const { renderer } = window.__peers;
      const atm = await import('@takram/three-atmosphere');
      const t = performance.now();
      try {
        const generator = new atm.PrecomputedTexturesGenerator(renderer);
        await generator.update();
        return { ms: performance.now() - t };
      } catch (e) {
        return { ms: performance.now() - t, error: String(e) };
      }
    });
  }

  // Bytes per peer, as served (each path once: the page caches nothing, but loads each once).
  const bytes = {};
  for (const [path, status, body] of served) {
    const [peer, kind] = classify(`${base}${path}`);
    bytes[peer] ??= { js: 0, data: 0, html: 0, other: 0, js_gzip: 0, data_gzip: 0, files: [] };
    bytes[peer][kind] += body.length;
    if (kind === 'js' || kind === 'data') bytes[peer][`${kind}_gzip`] += gzipSync(body, { level: 9 }).length;
    bytes[peer].files.push([path, body.length, status]);
  }
  out.bytes = bytes;
  out.page_responses = statuses;
  out.errors = errors;
  await context.close();
} finally {
  await browser.close();
  server.close();
}

// Report.
const stat = (xs) => {
  const s = [...xs].sort((a, b) => a - b);
  return { median: s[s.length >> 1], mean: xs.reduce((a, b) => a + b, 0) / xs.length, min: s[0] };
};
const f = (x, d = 2) => (Number.isFinite(x) ? x.toFixed(d) : '—');
console.log(`sky peers — ${WIDTH}x${HEIGHT}, ${out.setup.renderer}; ${FRAMES} interleaved frames each (1-pixel readPixels sync)`);
console.log(`skysvd model: ${MODEL} (${JSON.stringify(out.setup.skysvd_model)}); takram textures: ${TAKRAM_FORMAT}`);
if (out.setup.takram_error) console.log(`takram FAILED: ${out.setup.takram_error}`);
console.log('');
console.log('| sky | median ms | mean ms | min ms | median / skysvd | paired ratio | first frame ms |');
console.log('|---|---|---|---|---|---|---|');
const ref = stat(out.frames_ms.skysvd).median;
for (const [name, xs] of Object.entries(out.frames_ms)) {
  const s = stat(xs);
  // median over rounds of (this frame / skysvd's frame of the same round): robust to load drift
  const paired = stat(xs.map((x, i) => x / out.frames_ms.skysvd[i])).median;
  console.log(`| ${name} | ${f(s.median)} | ${f(s.mean)} | ${f(s.min)} | ${f(s.median / ref)} | ${f(paired)} | ${f(out.setup.first_frame_ms[name], 0)} |`);
}
console.log('');
console.log('| peer | JS bytes (gzip) | data bytes (gzip) | files |');
console.log('|---|---|---|---|');
for (const [name, b] of Object.entries(out.bytes)) {
  if (name === 'page') continue;
  console.log(`| ${name} | ${b.js} (${b.js_gzip}) | ${b.data} (${b.data_gzip}) | ${b.files.length} |`);
}
const sk = out.bytes.skysvd;
const tk = out.bytes.takram;
if (sk && tk) console.log(`\nskysvd data / takram data = ${f(sk.data / tk.data, 4)}; skysvd JS+data / takram JS+data = ${f((sk.js + sk.data) / (tk.js + tk.data), 4)}`);
console.log('');
for (const mode of ['cpu', 'gpu']) {
  const u = out.update_ms[mode];
  console.log(`skysvd update + frame (${mode} reconstruction, into a 64 x 64 target): median ${f(stat(u.update_and_frame).median)} ms; frame alone ${f(stat(u.frame).median)} ms`);
}
const c = out.update_ms.cpu_work;
console.log(`skysvd CPU work per viewpoint: skyMap ${f(stat(c.skyMap).median)} ms, L98 ${f(stat(c.l98).median)} ms, SH9 ${f(stat(c.sh9).median)} ms (medians)`);
console.log(`setup ms: ${JSON.stringify(Object.fromEntries(Object.entries(out.setup).filter(([k]) => k.endsWith('_ms'))), (k, v) => (typeof v === 'number' ? Math.round(v) : v))}`);
if (out.takram_generate) console.log(`takram PrecomputedTexturesGenerator.update(): ${f(out.takram_generate.ms, 0)} ms${out.takram_generate.error ? ` (${out.takram_generate.error})` : ''}`);
if (out.errors.length) console.log(`console errors: ${out.errors.join(' | ')}`);
if (JSON_OUT) writeFileSync(JSON_OUT, JSON.stringify(out, null, 1));
