// examples/three/main.js — a three.js scene under skysvd's sky: a ground plane and a few
// objects lit by the model's sun (DirectionalLight) and sky (LightProbe from its SH), one
// exposure for sky and objects. Served by `skysvd view MODEL` at /three/.
//
// URL parameters (degrees, metres): altitude_m, sun_elevation_deg, sun_azimuth_deg (compass
// bearing), yaw_deg (bearing of the view centre), pitch_deg, fov_deg (horizontal field of view),
// ev100 (manual exposure; default auto = 1 / L98), tone (skysvd: 1 - e^-x, the project's curve,
// default; agx, aces, neutral: three's), shadows (0/1), aa (antialias 0/1), model (URL).
// Test hook: window.skysvdThree.

const $ = (id) => document.getElementById(id);
const status = (text) => { $('status').textContent = text; };

function fail(title, error) {
  $('message-title').textContent = title;
  $('message-text').textContent = String(error && error.message ? error.message : error);
  $('message').hidden = false;
  status('error');
  console.error(title, error);
}

const params = new URLSearchParams(location.search);
function number(name, fallback) {
  const v = params.get(name);
  if (v === null || v === '') return fallback;
  const x = Number(v);
  if (!Number.isFinite(x)) throw new Error(`URL parameter ${name}=${v} is not a number`);
  return x;
}

async function main() {
  let THREE;
  let skysvd;
  let skyThree;
  try {
    [THREE, skysvd, skyThree] = await Promise.all([import('three'), import('skysvd-web'), import('skysvd-web/three')]);
  } catch (e) {
    fail('three.js could not be loaded', new Error(`${e.message} — \`skysvd view\` serves three.js from node_modules/three of the skysvd checkout (run \`npm ci\` there, then restart skysvd view from it).`));
    return;
  }
  const { SkySVD, installToneCurve, enuToThree } = skyThree;

  const state = {
    altitude_m: number('altitude_m', 0),
    sun_elevation_deg: number('sun_elevation_deg', 30),
    sun_azimuth_deg: number('sun_azimuth_deg', 135),
    yaw_deg: number('yaw_deg', 160),
    pitch_deg: number('pitch_deg', 8),
    fov_deg: number('fov_deg', 70),
    ev100: params.has('ev100') ? number('ev100', 15) : null,
  };
  const tone = params.get('tone') || 'skysvd';
  const TONES = { agx: THREE.AgXToneMapping, aces: THREE.ACESFilmicToneMapping, neutral: THREE.NeutralToneMapping };
  if (tone !== 'skysvd' && !(tone in TONES)) throw new Error(`URL parameter tone=${tone}: expected skysvd, agx, aces or neutral`);

  status('loading model…');
  const url = params.get('model') || '/model.skysvd';
  const response = await fetch(url);
  if (!response.ok) throw new Error(`${url}: HTTP ${response.status}`);
  const model = skysvd.loadModel(await response.arrayBuffer());

  const canvas = $('view');
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: params.get('aa') !== '0' });
  renderer.setPixelRatio(1);
  if (tone === 'skysvd') installToneCurve(renderer);
  else renderer.toneMapping = TONES[tone];
  const shadows = params.get('shadows') !== '0';
  renderer.shadowMap.enabled = shadows;

  const scene = new THREE.Scene();
  const camera = new THREE.PerspectiveCamera(50, 1, 0.1, 20000);
  camera.position.set(0, 1.7, 0);

  const sky = new SkySVD(model, { renderer });
  scene.add(sky);

  const sun = new THREE.DirectionalLight();
  sun.castShadow = shadows;
  sun.shadow.mapSize.set(1024, 1024);
  Object.assign(sun.shadow.camera, { left: -25, right: 25, top: 25, bottom: -25, near: 1, far: 200 });
  scene.add(sun, sun.target);
  const probe = new THREE.LightProbe();
  scene.add(probe);

  // Ground (a 4 km disc: its edge lies 0.02 deg below the horizon) and objects, placed by
  // compass bearing and distance from the camera (m).
  const ground = new THREE.Mesh(new THREE.CircleGeometry(4000, 128), new THREE.MeshStandardMaterial({ color: new THREE.Color(0.12, 0.14, 0.09), roughness: 1 }));
  ground.rotation.x = -Math.PI / 2;
  ground.receiveShadow = true;
  scene.add(ground);
  const at = (bearing_deg, distance_m, height_m) => {
    const a = (bearing_deg * Math.PI) / 180;
    return enuToThree([distance_m * Math.sin(a), distance_m * Math.cos(a), height_m]);
  };
  const objects = [
    [new THREE.SphereGeometry(1.2, 48, 24), { color: new THREE.Color(0.8, 0.8, 0.8), roughness: 0.6 }, at(150, 12, 1.2)],
    [new THREE.BoxGeometry(2, 2, 2), { color: new THREE.Color(0.6, 0.12, 0.08), roughness: 0.8 }, at(170, 10, 1)],
    [new THREE.TorusKnotGeometry(0.8, 0.28, 128, 16), { color: new THREE.Color(0.9, 0.7, 0.3), roughness: 0.4 }, at(185, 14, 1.6)],
    [new THREE.CylinderGeometry(0.4, 0.4, 5, 32), { color: new THREE.Color(0.2, 0.3, 0.6), roughness: 0.5 }, at(135, 16, 2.5)],
  ];
  for (const [geometry, material, position] of objects) {
    const mesh = new THREE.Mesh(geometry, new THREE.MeshStandardMaterial(material));
    mesh.position.copy(position);
    mesh.castShadow = true;
    mesh.receiveShadow = true;
    scene.add(mesh);
  }

  function apply() {
    sky.update({ altitude_m: state.altitude_m, sun_elevation_deg: state.sun_elevation_deg, sun_azimuth_deg: state.sun_azimuth_deg });
    sky.sunLight(sun, { distance: 100 });
    sky.ambientSH(probe.sh);
    renderer.toneMappingExposure = state.ev100 === null ? sky.autoExposure() : skysvd.exposureFromEv100(state.ev100);
    // Camera: yaw = bearing of the view centre, pitch = its elevation, no roll.
    const y = (state.yaw_deg * Math.PI) / 180;
    const p = (state.pitch_deg * Math.PI) / 180;
    const forward = enuToThree([Math.cos(p) * Math.sin(y), Math.cos(p) * Math.cos(y), Math.sin(p)]);
    camera.lookAt(camera.position.clone().add(forward));
    const { width, height } = renderer.getDrawingBufferSize(new THREE.Vector2());
    camera.aspect = width / height;
    // three's fov is vertical: tan(v/2) = tan(h/2) height / width.
    camera.fov = (2 * Math.atan(Math.tan((state.fov_deg * Math.PI) / 360) * (height / width)) * 180) / Math.PI;
    camera.updateProjectionMatrix();
    const e = renderer.toneMappingExposure;
    $('readout').textContent = `${state.altitude_m} m, sun ${state.sun_elevation_deg}° at ${state.sun_azimuth_deg}°, view ${state.yaw_deg.toFixed(0)}°/${state.pitch_deg.toFixed(0)}°, exposure ${e.toPrecision(3)} (${state.ev100 === null ? 'auto' : `EV100 ${state.ev100}`}), tone ${tone}`;
  }

  function resized() {
    const w = canvas.clientWidth;
    const h = canvas.clientHeight;
    if (canvas.width === w && canvas.height === h) return false;
    renderer.setSize(w, h, false);
    return true;
  }

  // The scene is static: a frame is drawn when something changed.
  let dirty = true;
  function frame() {
    resized();
    apply();
    renderer.render(scene, camera);
    dirty = false;
  }

  // Drag to look around, wheel for the field of view.
  let drag = null;
  canvas.addEventListener('pointerdown', (e) => { drag = { x: e.clientX, y: e.clientY, yaw: state.yaw_deg, pitch: state.pitch_deg }; canvas.setPointerCapture(e.pointerId); });
  canvas.addEventListener('pointermove', (e) => {
    if (!drag) return;
    const k = state.fov_deg / canvas.clientWidth;
    state.yaw_deg = (((drag.yaw - (e.clientX - drag.x) * k) % 360) + 360) % 360;
    state.pitch_deg = Math.max(-89, Math.min(89, drag.pitch + (e.clientY - drag.y) * k));
    dirty = true;
  });
  canvas.addEventListener('pointerup', () => { drag = null; });
  canvas.addEventListener('wheel', (e) => { e.preventDefault(); state.fov_deg = Math.max(10, Math.min(120, state.fov_deg * Math.exp(e.deltaY * 0.001))); dirty = true; }, { passive: false });
  window.addEventListener('resize', () => { dirty = true; });

  window.skysvdThree = {
    THREE, model, renderer, scene, camera, sky, state,
    /** Sets part of the state (same names as the URL parameters) and renders once. */
    setState(s) { Object.assign(state, s); dirty = true; frame(); },
    /** Renders and returns the canvas as RGBA bytes, rows from the bottom (WebGL order). */
    read() {
      frame();
      const gl = renderer.getContext();
      const px = new Uint8Array(gl.drawingBufferWidth * gl.drawingBufferHeight * 4);
      gl.readPixels(0, 0, gl.drawingBufferWidth, gl.drawingBufferHeight, gl.RGBA, gl.UNSIGNED_BYTE, px);
      return { width: gl.drawingBufferWidth, height: gl.drawingBufferHeight, pixels: px };
    },
    /** Hides everything but the sky (for comparisons with SkyRenderer). */
    skyOnly(on) { scene.traverse((o) => { if (o.isMesh && o !== sky) o.visible = !on; }); },
    frame,
  };
  renderer.setAnimationLoop(() => { if (resized() || dirty) frame(); });
  frame();
  status('ready');
}

main().catch((e) => fail('The three.js example failed', e));
