// main.js — the skysvd viewer: state, controls, render loop, test API (window.skysvd).
// The model, its sky and the display rules come from the skysvd-web package (served at
// /skysvd-web/); viewer.js adds the terrain, the comparison renderer and the benchmark floor.
import { loadModel, shaders } from './skysvd-web/src/index.js';
import { ViewerRenderer } from './viewer.js';

const $ = (id) => document.getElementById(id);
const canvas = $('view');
const statusEl = $('status');
const params = new URLSearchParams(location.search);

// Altitude and sun elevation: the reference's domain until a model is loaded, then the
// model's own axes (adoptAxes).
const RANGES = {
  altitude_m: [0, 1e6],
  sun_elevation_deg: [-20, 90],
  sun_azimuth_deg: [0, 360],
  yaw_deg: [-1e9, 1e9],
  pitch_deg: [-89.9, 89.9],
  fov_deg: [10, 120],
  exposure_ev: [-4, 18],
  split: [0.05, 0.95],
  cam_x: [-1e12, 1e12],
  cam_y: [-1e12, 1e12],
};

const state = {
  altitude_m: 1000,
  sun_elevation_deg: 25,
  sun_azimuth_deg: 180,
  yaw_deg: 180,
  pitch_deg: 8,
  fov_deg: 60,
  exposure_mode: 'auto', // 'auto' | 'manual'
  exposure_ev: 13,       // EV100 (manual)
  mode: 'svd',           // 'svd' | 'raymarch' | 'split'
  terrain: true,         // false: the SVD sky only (the model's own flat ground below the horizon)
  aerial: 'cache',       // the terrain's aerial perspective: per vertex from the viewpoint's cache ('cache'),
                         // exactly per 'vertex' | 'pixel', or 'off'
  albedo: 'cover',       // the terrain's albedo: 'cover' (meadow, forest, rock, snow) or linear [r, g, b]
  split: 0.5,
  animate_day: false,
  animate_climb: false,
  cam_x: 0,
  cam_y: 0,
  // A model family's conditions (visibility_km, ozone_du, ground_albedo): those asked for;
  // the family clamps them to its axes (docs/atmosphere.md "Model families").
  conditions: {},
};

/** The readout's words for each `aerial` setting. */
const AERIAL_LABELS = { cache: 'cached, per vertex', vertex: 'per vertex', pixel: 'per pixel', off: 'off' };
const CONDITIONS = {
  visibility_km: { label: 'Visibility', unit: 'km', log: true, digits: 0 },
  ozone_du: { label: 'Ozone', unit: 'DU', log: false, digits: 0 },
  ground_albedo: { label: 'Ground albedo', unit: '', log: false, digits: 2 },
};

let renderer = null;
let model = null;        // what is drawn: the loaded model, or a family at state.conditions
let family = null;       // the loaded model when it is a family (condition axes), else null
let adaptLog = null;     // smoothed log(L98) for auto exposure
let lastExposure = { scale: 1, key: null };
let adapting = false;
let forcedSize = null;
let error = null;
let frameMs = null;      // smoothed frame time
let frameSource = '';
let dayPhase = 0;
let climbPhase = 0;
let readyResolve;
const ready = new Promise((res) => (readyResolve = res));

// ---------------------------------------------------------------------------
// Status and errors

function setStatus(text, isError = false) {
  statusEl.textContent = text;
  statusEl.classList.toggle('error', isError);
}

function showError(title, detail) {
  error = `${title}: ${detail}`;
  $('message-title').textContent = title;
  $('message-text').textContent = detail;
  $('message').hidden = false;
  setStatus(error, true);
  readyResolve({ ok: false, error });
}

// ---------------------------------------------------------------------------
// State handling

function clampNum(key, v) {
  const r = RANGES[key];
  return r ? Math.min(r[1], Math.max(r[0], v)) : v;
}

let conditionsChanged = false;

function applyState(p) {
  conditionsChanged = false;
  for (const [k, v] of Object.entries(p || {})) {
    if (k === 'exposure') {
      if (v === 'auto') state.exposure_mode = 'auto';
      else if (typeof v === 'number' && Number.isFinite(v)) {
        state.exposure_mode = 'manual';
        state.exposure_ev = clampNum('exposure_ev', v);
      } else throw new Error(`exposure must be 'auto' or an EV100 number, got ${JSON.stringify(v)}`);
    } else if (k === 'exposure_mode') {
      if (v !== 'auto' && v !== 'manual') throw new Error(`exposure_mode must be 'auto' or 'manual'`);
      state.exposure_mode = v;
    } else if (k === 'mode') {
      if (!['svd', 'raymarch', 'split'].includes(v)) throw new Error(`mode must be svd, raymarch or split`);
      state.mode = v;
    } else if (k === 'albedo') {
      const grey = typeof v === 'number' ? [v, v, v] : v;
      if (!(grey === 'cover' || (Array.isArray(grey) && grey.length === 3 && grey.every((x) => typeof x === 'number' && x >= 0 && x <= 1)))) {
        throw new Error(`albedo must be 'cover', a number or [r, g, b] in 0..1`);
      }
      state.albedo = grey;
    } else if (k === 'aerial') {
      if (!['cache', 'vertex', 'pixel', 'off'].includes(v)) throw new Error(`aerial must be cache, vertex, pixel or off`);
      state.aerial = v;
    } else if (k === 'terrain' || k === 'animate_day' || k === 'animate_climb') {
      state[k] = !!v;
    } else if (k in CONDITIONS) {
      if (typeof v !== 'number' || !Number.isFinite(v)) throw new Error(`${k} must be a finite number`);
      state.conditions = { ...state.conditions, [k]: v };
      conditionsChanged = true;
    } else if (k in RANGES) {
      if (typeof v !== 'number' || !Number.isFinite(v)) throw new Error(`${k} must be a finite number`);
      state[k] = clampNum(k, v);
    } else {
      throw new Error(`unknown state key ${JSON.stringify(k)}`);
    }
  }
  if (conditionsChanged && model && !family) {
    throw new Error('this model holds one atmosphere: conditions need a model family (skysvd compress SHARD1 SHARD2 … -o family.skysvd)');
  }
  if (conditionsChanged && family) selectConditions();
  if (state.animate_day) dayPhase = Math.min(1.1, Math.max(-0.1, (state.sun_azimuth_deg - 90) / 180));
  if (state.animate_climb) climbPhase = Math.acos(Math.min(1, Math.max(-1, 1 - state.altitude_m / 10000))) / (2 * Math.PI);
  syncControls();
  requestFrame();
}

function syncControls() {
  $('altitude').value = state.altitude_m;
  $('altitude-out').textContent = `${Math.round(state.altitude_m)} m`;
  $('sun-elevation').value = state.sun_elevation_deg;
  $('sun-elevation-out').textContent = `${state.sun_elevation_deg.toFixed(1)}°`;
  $('sun-azimuth').value = state.sun_azimuth_deg;
  $('sun-azimuth-out').textContent = `${Math.round(state.sun_azimuth_deg)}°`;
  $('fov').value = state.fov_deg;
  $('fov-out').textContent = `${Math.round(state.fov_deg)}°`;
  $('exposure-mode').value = state.exposure_mode;
  $('exposure-ev').value = state.exposure_ev;
  $('exposure-ev').disabled = state.exposure_mode !== 'manual';
  $('exposure-ev-out').textContent = state.exposure_ev.toFixed(1);
  $('mode').value = state.mode;
  $('terrain').checked = state.terrain;
  $('aerial').value = state.aerial;
  $('aerial').disabled = !state.terrain;
  $('albedo').value = state.albedo === 'cover' ? 'cover' : 'grey';
  $('albedo').disabled = !state.terrain;
  $('anim-day').checked = state.animate_day;
  $('anim-climb').checked = state.animate_climb;
  if (model) {
    for (const a of model.info.condition_axes.length ? model.info.condition_axes : []) {
      const input = $(`condition-${a.name}`);
      if (!input) continue;
      const v = model.info.conditions[a.name];
      const c = CONDITIONS[a.name];
      input.value = c.log ? Math.log(v) : v;
      $(`condition-${a.name}-out`).textContent = `${v.toFixed(c.digits)} ${c.unit}`.trim();
    }
  }
}

/** The altitude and sun sliders span the model's axes (what it was baked for); the state is clamped to them. */
function adoptAxes(info) {
  RANGES.altitude_m = [info.altitude.min_m, info.altitude.max_m];
  RANGES.sun_elevation_deg = [info.sun_elevation.min_deg, info.sun_elevation.max_deg];
  for (const [key, id] of [['altitude_m', 'altitude'], ['sun_elevation_deg', 'sun-elevation']]) {
    Object.assign($(id), { min: RANGES[key][0], max: RANGES[key][1] });
    state[key] = clampNum(key, state[key]);
  }
}

/** Draws the family at state.conditions (its rows blended once, then uploaded as any model). */
function selectConditions() {
  const m = family.withConditions(state.conditions);
  renderer.setModel(m);
  model = m;
  adaptLog = null;
}

/** One slider per condition axis of a family (none for one atmosphere); visibility on a log scale. */
function buildConditionControls() {
  const row = $('conditions');
  row.replaceChildren();
  row.hidden = !family;
  if (!family) return;
  for (const a of family.info.condition_axes) {
    const c = CONDITIONS[a.name];
    const [lo, hi] = [a.values[0], a.values[a.values.length - 1]];
    const label = document.createElement('label');
    const out = document.createElement('output');
    out.id = `condition-${a.name}-out`;
    const input = document.createElement('input');
    Object.assign(input, { id: `condition-${a.name}`, type: 'range' });
    input.min = c.log ? Math.log(lo) : lo;
    input.max = c.log ? Math.log(hi) : hi;
    input.step = (input.max - input.min) / 200;
    input.addEventListener('input', (e) => {
      const x = parseFloat(e.target.value);
      applyState({ [a.name]: c.log ? Math.exp(x) : x });
    });
    label.append(`${c.label} `, out, input);
    row.append(label);
  }
}

function bindControls() {
  const num = (id, key) => $(id).addEventListener('input', (e) => applyState({ [key]: parseFloat(e.target.value) }));
  num('altitude', 'altitude_m');
  num('sun-elevation', 'sun_elevation_deg');
  num('sun-azimuth', 'sun_azimuth_deg');
  num('fov', 'fov_deg');
  num('exposure-ev', 'exposure_ev');
  $('exposure-mode').addEventListener('change', (e) => applyState({ exposure_mode: e.target.value }));
  $('mode').addEventListener('change', (e) => applyState({ mode: e.target.value }));
  $('terrain').addEventListener('change', (e) => applyState({ terrain: e.target.checked }));
  $('aerial').addEventListener('change', (e) => applyState({ aerial: e.target.value }));
  $('albedo').addEventListener('change', (e) => applyState({ albedo: e.target.value === 'cover' ? 'cover' : 0.1 }));
  $('anim-day').addEventListener('change', (e) => applyState({ animate_day: e.target.checked }));
  $('anim-climb').addEventListener('change', (e) => applyState({ animate_climb: e.target.checked }));
  // The cockpit views: toward the sun, from 30 km before the terrain's centre (so the
  // mountains lie ahead, as in docs/rendering.md's terrain views).
  const preset = (h, el) => {
    const yaw = state.sun_azimuth_deg * Math.PI / 180;
    applyState({
      altitude_m: h, sun_elevation_deg: el, yaw_deg: state.sun_azimuth_deg, pitch_deg: -3, fov_deg: 60,
      cam_x: -30000 * Math.sin(yaw), cam_y: -30000 * Math.cos(yaw), animate_day: false, animate_climb: false,
    });
  };
  $('preset-7000').addEventListener('click', () => preset(7000, 20));
  $('preset-2000').addEventListener('click', () => preset(2000, 5));
  $('model-file').addEventListener('change', async (e) => {
    const file = e.target.files && e.target.files[0];
    if (!file) return;
    loadBytes(await file.arrayBuffer(), file.name);
  });

  // drag to look around (grab semantics), wheel to zoom
  let drag = null;
  canvas.addEventListener('pointerdown', (e) => {
    drag = { x: e.clientX, y: e.clientY, id: e.pointerId };
    canvas.setPointerCapture(e.pointerId);
  });
  canvas.addEventListener('pointermove', (e) => {
    if (!drag || e.pointerId !== drag.id) return;
    const degPerPx = state.fov_deg / Math.max(1, canvas.clientWidth);
    const dx = e.clientX - drag.x;
    const dy = e.clientY - drag.y;
    drag.x = e.clientX;
    drag.y = e.clientY;
    applyState({ yaw_deg: (((state.yaw_deg - dx * degPerPx) % 360) + 360) % 360, pitch_deg: state.pitch_deg + dy * degPerPx });
  });
  const end = (e) => {
    if (drag && e.pointerId === drag.id) drag = null;
  };
  canvas.addEventListener('pointerup', end);
  canvas.addEventListener('pointercancel', end);
  canvas.addEventListener('wheel', (e) => {
    e.preventDefault();
    applyState({ fov_deg: state.fov_deg * Math.exp(e.deltaY * 0.001) });
  }, { passive: false });

  window.addEventListener('resize', requestFrame);
  if (typeof ResizeObserver !== 'undefined') new ResizeObserver(requestFrame).observe(canvas);
}

// ---------------------------------------------------------------------------
// Frame

function resizeCanvas() {
  let w, h;
  if (forcedSize) [w, h] = forcedSize;
  else {
    const dpr = window.devicePixelRatio || 1;
    w = Math.max(1, Math.round(canvas.clientWidth * dpr));
    h = Math.max(1, Math.round(canvas.clientHeight * dpr));
  }
  if (canvas.width !== w || canvas.height !== h) {
    canvas.width = w;
    canvas.height = h;
  }
}

const AUTO_MIN_KEY = 5e-5;   // floor of the auto-exposure key (luminance weight, ~0.03 cd/m^2)
const ADAPT_TAU_S = 0.35;    // eye-adaptation time constant

function exposureScale(dt, snap) {
  if (state.exposure_mode === 'manual') {
    adapting = false;
    lastExposure = { scale: model.exposureFromEv100(state.exposure_ev), key: null };
    return lastExposure.scale;
  }
  // The runtime's L98 (solid-angle-weighted, above the horizon) of the map at the viewpoint.
  const key = Math.max(model.l98(state.altitude_m, state.sun_elevation_deg), AUTO_MIN_KEY);
  const target = Math.log(key);
  if (adaptLog === null || snap) adaptLog = target;
  else adaptLog += (target - adaptLog) * (1 - Math.exp(-Math.max(dt, 0) / ADAPT_TAU_S));
  adapting = Math.abs(target - adaptLog) > 0.005;
  lastExposure = { scale: 1 / Math.exp(adaptLog), key: Math.exp(adaptLog) };
  return lastExposure.scale;
}

function frameParams(dt, snap) {
  const exposure = exposureScale(dt, snap);
  return {
    ...state,
    width: canvas.width,
    height: canvas.height,
    exposureScale: exposure,
  };
}

function drawFrame(dt, snap) {
  if (!renderer || !model || error) return null;
  resizeCanvas();
  const t0 = performance.now();
  const f = frameParams(dt, snap);
  renderer.render(f);
  let ms;
  if (renderer.timerExt) {
    ms = renderer.gpuMs;
    frameSource = 'GPU timer';
  } else {
    renderer.gl.finish();
    ms = performance.now() - t0;
    frameSource = 'CPU + finish';
  }
  if (ms != null) frameMs = frameMs == null ? ms : 0.8 * frameMs + 0.2 * ms;
  updateReadout();
  return f;
}

function updateReadout() {
  $('ro-altitude').textContent = `${Math.round(state.altitude_m)} m`;
  $('ro-sun').textContent = `${state.sun_elevation_deg.toFixed(1)}°`;
  $('ro-terms').textContent = model ? String(model.info.terms) : '–';
  $('ro-size').textContent = model ? `${model.info.bytes.toLocaleString('en-US')} bytes` : '–';
  $('ro-exposure').textContent = state.exposure_mode === 'manual'
    ? `EV100 ${state.exposure_ev.toFixed(1)}`
    : `auto, L98 ${(683 * (lastExposure.key || 0)).toPrecision(3)} cd/m²`;
  $('ro-frame').textContent = frameMs == null ? '…' : `${frameMs.toFixed(2)} ms (${frameSource})`;
  // Shown for a family only (a single model's conditions are in its header).
  $('ro-conditions').hidden = $('ro-conditions-label').hidden = !family;
  $('ro-conditions').textContent = !model ? '–' : Object.entries(model.info.conditions)
    .filter(([, v]) => v !== null).map(([k, v]) => `${CONDITIONS[k].label.toLowerCase()} ${v.toFixed(CONDITIONS[k].digits)} ${CONDITIONS[k].unit}`.trim())
    .join(', ') + (family ? ' (family)' : '');
  $('ro-terrain').textContent = !state.terrain || state.mode === 'raymarch' ? 'off (SVD sky only)'
    : model && !model.info.aerial ? 'unfogged: this model has no aerial perspective'
      : state.aerial === 'cache' && renderer && renderer.terrain && renderer.terrain.cacheError ? 'aerial perspective per vertex (no cache on this GPU)'
        : `aerial perspective ${AERIAL_LABELS[state.aerial]}`;
}

let frameRequested = false;
let lastT = null;
function requestFrame() {
  if (frameRequested) return;
  frameRequested = true;
  requestAnimationFrame(tick);
}

function tick(now) {
  frameRequested = false;
  const dt = lastT == null ? 0 : Math.min(0.25, (now - lastT) / 1000);
  lastT = now;
  if (state.animate_day) {
    dayPhase += dt / 40;
    if (dayPhase > 1.1) dayPhase = -0.1;
    state.sun_azimuth_deg = ((90 + 180 * dayPhase) % 360 + 360) % 360;
    state.sun_elevation_deg = Math.max(-12, Math.min(90, 60 * Math.sin(Math.PI * dayPhase)));
  }
  if (state.animate_climb) {
    climbPhase = (climbPhase + dt / 60) % 1;
    state.altitude_m = 10000 * (1 - Math.cos(2 * Math.PI * climbPhase));
    const yaw = state.yaw_deg * Math.PI / 180;
    state.cam_x += Math.sin(yaw) * 250 * dt;
    state.cam_y += Math.cos(yaw) * 250 * dt;
  }
  if (state.animate_day || state.animate_climb) syncControls();
  drawFrame(dt, false);
  const timerPending = renderer && renderer.pendingQueries.length > 0;
  if (state.animate_day || state.animate_climb || adapting || timerPending) requestFrame();
  else lastT = null;
}

// ---------------------------------------------------------------------------
// Model loading

function loadBytes(buffer, name) {
  let m;
  try {
    m = loadModel(buffer);
  } catch (e) {
    showError('Could not read the sky model', `${name}: ${e.message}`);
    return false;
  }
  try {
    renderer.setModel(m);
  } catch (e) {
    showError('Could not upload the sky model to the GPU', e.message);
    return false;
  }
  model = m;
  family = m.info.condition_axes.length ? m : null;
  adaptLog = null;
  error = null;
  adoptAxes(m.info);
  buildConditionControls();
  if (!family && Object.keys(state.conditions).length) {
    showError('Bad page parameters', 'this model holds one atmosphere: visibility_km, ozone_du and ground_albedo need a model family');
    return false;
  }
  if (family && Object.keys(state.conditions).length) {
    try {
      selectConditions();
    } catch (e) {
      showError('Bad conditions for this model', e.message);
      return false;
    }
  }
  syncControls();
  $('message').hidden = true;
  drawFrame(0, true);
  if (error) return false;
  setStatus('ready');
  readyResolve({ ok: true });
  requestFrame();
  return true;
}

/**
 * The state given in the page's URL: ?altitude_m=…&sun_elevation_deg=…&sun_azimuth_deg=…&yaw_deg=…
 * &pitch_deg=…&fov_deg=…&exposure=auto|EV100&mode=…&terrain=0|1&aerial=cache|vertex|pixel|off
 * &albedo=cover|A|R,G,B&size=WxH (canvas pixels)&visibility_km=…&ozone_du=…&ground_albedo=… (a family's);
 * sky=exact draws every pixel with the exact lookup instead of the display map (start()).
 */
function urlState() {
  const out = {};
  for (const [k, v] of params) {
    if (k === 'model' || k === 'nowebgl2' || k === 'sky') continue;
    if (k === 'size') {
      const m = /^(\d+)x(\d+)$/.exec(v);
      if (!m) throw new Error(`size must be WIDTHxHEIGHT, got ${JSON.stringify(v)}`);
      forcedSize = [Math.max(1, +m[1]), Math.max(1, +m[2])];
    } else if (k === 'exposure') out.exposure = v === 'auto' ? 'auto' : Number(v);
    else if (k === 'terrain' || k === 'animate_day' || k === 'animate_climb') out[k] = !['0', 'false', 'no'].includes(v);
    else if (k === 'mode' || k === 'exposure_mode' || k === 'aerial') out[k] = v;
    else if (k === 'albedo') out[k] = v === 'cover' ? v : v.split(',').map(Number).concat(v.includes(',') ? [] : [Number(v), Number(v)]);
    else out[k] = Number(v);
  }
  return out;
}

async function start() {
  bindControls();
  syncControls();
  try {
    applyState(urlState());
  } catch (e) {
    showError('Bad page parameters', e.message);
    return;
  }
  if (params.has('nowebgl2')) {
    showError('WebGL2 is not available', 'This viewer needs WebGL2 (forced off by the ?nowebgl2 flag). Try a current Chrome, Firefox or Safari with hardware acceleration enabled.');
    return;
  }
  try {
    renderer = new ViewerRenderer(canvas);
    // The package's fast path (a display map per frame, the exact pass around the sun) unless
    // ?sky=exact: the same picture within a code (tests/browser/display_map.test.mjs).
    renderer.sky.path = params.get('sky') || 'display-map';
  } catch (e) {
    showError(e.message.startsWith('WebGL2 is not available') ? 'WebGL2 is not available' : 'Could not initialise WebGL2', e.message);
    return;
  }
  canvas.addEventListener('webglcontextlost', (e) => {
    e.preventDefault();
    showError('The WebGL context was lost', 'The GPU reset or ran out of memory. Reload the page to continue.');
  });
  const url = params.get('model') || 'model.skysvd';
  setStatus(`loading ${url}…`);
  let buffer;
  try {
    const resp = await fetch(url, { cache: 'no-store' });
    if (!resp.ok) throw new Error(`HTTP ${resp.status} ${resp.statusText}`.trim());
    buffer = await resp.arrayBuffer();
  } catch (e) {
    showError('Could not load the sky model', `${url}: ${e.message}`);
    return;
  }
  loadBytes(buffer, url);
}

// ---------------------------------------------------------------------------
// Test / automation API

function meanRegion(px, w, h) {
  let r = 0, g = 0, b = 0;
  const n = w * h;
  for (let i = 0; i < n; i++) {
    r += px[4 * i];
    g += px[4 * i + 1];
    b += px[4 * i + 2];
  }
  return { r: r / n, g: g / n, b: b / n, n };
}

window.skysvd = {
  ready,
  shaders,
  get state() { return { ...state, albedo: Array.isArray(state.albedo) ? [...state.albedo] : state.albedo }; },
  get error() { return error; },
  get model() {
    return model && {
      terms: model.info.terms, bytes: model.info.bytes, header: model.info.header, altitudes: model.info.altitude.count, sun_elevations: model.info.sun_elevation.count,
      sky_map: [model.info.sky_map.cols, model.info.sky_map.rows], conditions: { ...model.info.conditions }, condition_axes: model.info.condition_axes.map((a) => ({ name: a.name, values: [...a.values] })),
    };
  },
  get info() {
    return renderer && {
      target_format: renderer.targetFormat.name, sky_path: renderer.sky.path, timer_query: !!renderer.timerExt, canvas: [canvas.width, canvas.height],
      exposure: { ...lastExposure }, frame_ms: frameMs, aerial: !!(model && model.info.aerial), terrain_nodes: renderer.terrain ? renderer.terrain.nodes : 0,
    };
  },
  setState(p) { applyState(p); return { ...state }; },
  /** Render synchronously (auto exposure snaps to its target). */
  renderOnce() {
    const f = drawFrame(0, true);
    if (!f) return null;
    renderer.gl.finish();
    return { width: f.width, height: f.height, exposure_scale: f.exposureScale, row_scale: renderer.sky.update(f.altitude_m, f.sun_elevation_deg).rowScale };
  },
  /** Render, then mean 8-bit sRGB over a region given in canvas fractions (y from the top). */
  readRegion(x0, y0, x1, y1) {
    if (!drawFrame(0, true)) return null;
    const W = canvas.width, H = canvas.height;
    const ax = Math.max(0, Math.min(W - 1, Math.floor(x0 * W)));
    const ay = Math.max(0, Math.min(H - 1, Math.floor(y0 * H)));
    const bx = Math.max(ax + 1, Math.min(W, Math.ceil(x1 * W)));
    const by = Math.max(ay + 1, Math.min(H, Math.ceil(y1 * H)));
    return meanRegion(renderer.readPixels(ax, ay, bx - ax, by - ay), bx - ax, by - ay);
  },
  /** Render and return the whole frame as 8-bit RGBA rows, top to bottom. */
  readPixels() {
    if (!drawFrame(0, true)) return null;
    return { width: canvas.width, height: canvas.height, data: Array.from(renderer.readPixels()) };
  },
  /**
   * Render, then the distance (m) from the eye to the terrain per pixel, rows top to bottom (0
   * where the sky shows): {width, height, data}.
   */
  readTerrainDistance() {
    const f = drawFrame(0, true);
    if (!f) return null;
    return { width: f.width, height: f.height, data: Array.from(renderer.readTerrainDistance(f)) };
  },
  /** Fix the drawing-buffer size (null: follow the layout and devicePixelRatio). */
  setCanvasSize(w, h) {
    forcedSize = w ? [Math.max(1, w | 0), Math.max(1, h | 0)] : null;
    requestFrame();
  },
  /** CPU model radiance (rgb) at the current state for a relative azimuth / elevation (deg). */
  radiance(relAzDeg, elDeg) {
    return model.radiance(state.altitude_m, state.sun_elevation_deg, relAzDeg, elDeg);
  },
  horizonDeg() { return model.skyMap(state.altitude_m, state.sun_elevation_deg).horizon_deg; },
  /**
   * Frame-time benchmark. modes: list of BENCH_MODES keys, interleaved frame by frame (so load
   * drift on a shared machine hits all alike); each frame is synchronised by a 1-pixel
   * readPixels. 'svd' (the sky alone) and the 'terrain*' modes (the sky and the terrain with
   * the aerial perspective per vertex from the viewpoint's cache — the viewer's default —,
   * exactly per vertex, per pixel or none) include the per-frame CPU work at a sun that moves
   * every frame (s_k / row_scale / sun interpolation, the auto-exposure key, the aerial volume
   * and its upload, the cache's fill, the terrain's light table) and every pass.
   * opts: {cpu: false} to leave the CPU work and pass 1 out (the sky pass alone), for a breakdown;
   * {path: 'exact' | 'display-map'} to time that sky path (default the page's).
   */
  bench(modes = ['svd'], frames = 30, warmup = 3, opts = {}) {
    if (typeof modes === 'string') modes = [modes];
    const cpu = opts.cpu !== false;
    const pagePath = renderer.sky.path;
    if (opts.path !== undefined) renderer.sky.path = opts.path;
    try {
      return benchFrames(modes, frames, warmup, cpu);
    } finally {
      renderer.sky.path = pagePath;
    }
  },
};

/** What each bench() mode draws: the viewer's mode and its terrain settings. */
const BENCH_MODES = {
  svd: { mode: 'svd', terrain: false },
  terrain: { mode: 'svd', terrain: true, aerial: 'cache' },
  'terrain-vertex': { mode: 'svd', terrain: true, aerial: 'vertex' },
  'terrain-pixel': { mode: 'svd', terrain: true, aerial: 'pixel' },
  'terrain-off': { mode: 'svd', terrain: true, aerial: 'off' },
  static: { mode: 'static', terrain: false },
  raymarch: { mode: 'raymarch', terrain: false },
};

function benchFrames(modes, frames, warmup, cpu) {
  // Frame loop of bench() (same page state), timings per mode.
  const unknown = modes.filter((m) => !(m in BENCH_MODES));
  if (unknown.length) throw new Error(`unknown bench mode ${JSON.stringify(unknown[0])} (${Object.keys(BENCH_MODES).join(', ')})`);
  resizeCanvas();
  if (modes.includes('raymarch')) renderer.ensureRaymarch();
  if (modes.some((m) => BENCH_MODES[m].terrain)) renderer.ensureTerrain();
  const base = state.sun_elevation_deg;
  const times = Object.fromEntries(modes.map((m) => [m, []]));
  let f = frameParams(0, true);
  let step = 0;
  for (let i = 0; i < warmup + frames; i++) {
    for (const mode of modes) {
      const t0 = performance.now();
      if (BENCH_MODES[mode].mode === 'svd' && cpu) {
        state.sun_elevation_deg = base + 0.001 * (step++ % 10);
        f = frameParams(0, false);
      }
      renderer.render({ ...f, ...BENCH_MODES[mode], timing: false });
      renderer.sync();
      const dt = performance.now() - t0;
      if (i >= warmup) times[mode].push(dt);
    }
  }
  state.sun_elevation_deg = base;
  const out = {};
  for (const [mode, t] of Object.entries(times)) {
    const sorted = [...t].sort((a, b) => a - b);
    out[mode] = {
      frames: t.length,
      mean_ms: t.reduce((a, b) => a + b, 0) / t.length,
      median_ms: sorted[sorted.length >> 1],
      min_ms: sorted[0],
      times_ms: t,
    };
  }
  return { width: canvas.width, height: canvas.height, results: out };
}

start().catch((e) => showError('Unexpected error', e && e.stack ? e.stack : String(e)));
