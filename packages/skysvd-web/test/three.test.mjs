// three.test.mjs — skysvd-web/three without a GPU: the SH conversion against three's own
// SphericalHarmonics3 (values and irradiance), the axis mapping, and SkySVD's CPU side (sky map
// upload, sun light, light probe) on a real model ($SKYSVD_TEST_MODEL, else the fixture).
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import * as THREE from 'three';
import { loadModel, sh9Basis, sh9Irradiance } from '../src/index.js';
import { SkySVD, shToThree, enuToThree, threeToEnu, installToneCurve } from '../src/three.js';
import { makeFixtureModel } from './fixture.mjs';

const model = loadModel(process.env.SKYSVD_TEST_MODEL ? readFileSync(process.env.SKYSVD_TEST_MODEL) : makeFixtureModel());

// A deterministic pseudo-random sequence (no hard-coded expectations: every check compares two
// computations of the same quantity).
let seed = 12345;
const rand = () => ((seed = (seed * 1103515245 + 12345) % 2147483648) / 2147483648) * 2 - 1;
const unitEnu = () => {
  for (;;) {
    const v = [rand(), rand(), rand()];
    const n = Math.hypot(...v);
    if (n > 0.1 && n <= 1) return v.map((x) => x / n);
  }
};
const close = (a, b, tol, what) => assert.ok(Math.abs(a - b) <= tol * (1 + Math.abs(b)), `${what}: ${a} vs ${b}`);

test('axes: east +X, up +Y, north -Z, and back', () => {
  // (+ 0 turns -0 into 0)
  const arr = (v) => v.toArray().map((x) => x + 0);
  assert.deepEqual(arr(enuToThree([1, 0, 0])), [1, 0, 0]);
  assert.deepEqual(arr(enuToThree([0, 0, 1])), [0, 1, 0]);
  assert.deepEqual(arr(enuToThree([0, 1, 0])), [0, 0, -1]);
  for (let i = 0; i < 20; i++) {
    const d = unitEnu();
    assert.deepEqual(threeToEnu(enuToThree(d)).map((v) => v + 0), d.map((v) => v + 0));
  }
});

test("shToThree: three's SphericalHarmonics3 evaluates the same function and irradiance", () => {
  for (let trial = 0; trial < 20; trial++) {
    const sh = Array.from({ length: 9 }, () => [rand(), rand(), rand()]);
    const three = shToThree(sh);
    for (let i = 0; i < 30; i++) {
      const d = unitEnu();
      const n3 = enuToThree(d);
      const y = sh9Basis(d);
      const value = [0, 1, 2].map((c) => sh.reduce((acc, coef, k) => acc + coef[c] * y[k], 0));
      const got = three.getAt(n3, new THREE.Vector3()).toArray();
      // three's constants have 6 digits
      for (let c = 0; c < 3; c++) close(got[c], value[c], 2e-5, `value, channel ${c}`);
      // skysvd's irradiance clamps at 0; three's does not: compare where it is positive.
      const e = sh9Irradiance(sh, d);
      const e3 = three.getIrradianceAt(n3, new THREE.Vector3()).toArray();
      for (let c = 0; c < 3; c++) if (e[c] > 1e-3) close(e3[c], e[c], 2e-5, `irradiance, channel ${c}`);
    }
  }
});

test('shToThree: an identity copy (no axis change) would fail this test', () => {
  // Guard against a test that cannot fail: the naive coefficient copy gives another function.
  const sh = Array.from({ length: 9 }, () => [rand(), rand(), rand()]);
  const naive = new THREE.SphericalHarmonics3();
  sh.forEach((c, k) => naive.coefficients[k].set(c[0], c[1], c[2]));
  const d = [0.3, 0.8, Math.sqrt(1 - 0.73)];
  const y = sh9Basis(d);
  const value = sh.reduce((acc, coef, k) => acc + coef[0] * y[k], 0);
  assert.ok(Math.abs(naive.getAt(enuToThree(d), new THREE.Vector3()).x - value) > 1e-3);
  assert.ok(Math.abs(shToThree(sh).getAt(enuToThree(d), new THREE.Vector3()).x - value) < 1e-4);
});

test('SkySVD (CPU reconstruction): the uploaded map, sun direction, light and probe', () => {
  const sky = new SkySVD(model);
  assert.ok(sky.isMesh && sky.material.side === THREE.BackSide && sky.material.depthWrite === false && sky.frustumCulled === false);
  assert.throws(() => sky.autoExposure(), /call update/);
  const view = { altitude_m: 1500, sun_elevation_deg: 25, sun_azimuth_deg: 120 };
  sky.update(view);
  const map = model.skyMap(view.altitude_m, view.sun_elevation_deg);
  const data = sky.skyMapTexture.image.data;
  assert.equal(sky.skyMapTexture.image.width, map.cols);
  assert.equal(sky.skyMapTexture.image.height, map.rows);
  for (let i = 0; i < map.rows * map.cols; i++) {
    for (let c = 0; c < 3; c++) assert.equal(data[4 * i + c], map.values[3 * i + c]);
  }
  assert.equal(sky.material.uniforms.u_rowScale.value, 1);
  close(sky.material.uniforms.u_horizon.value, (map.horizon_deg * Math.PI) / 180, 1e-12, 'horizon');
  close(sky.autoExposure(), 1 / model.l98(view.altitude_m, view.sun_elevation_deg), 1e-12, 'auto exposure');
  // sun: bearing 120 deg (east-south-east), elevation 25 deg, in three's frame
  const e = (25 * Math.PI) / 180;
  const a = (120 * Math.PI) / 180;
  const want = enuToThree([Math.cos(e) * Math.sin(a), Math.cos(e) * Math.cos(a), Math.sin(e)]);
  assert.ok(sky.sunDirection.distanceTo(want) < 1e-12, `sun ${sky.sunDirection.toArray()}`);
  assert.ok(sky.sunDirection.x > 0 && sky.sunDirection.z > 0 && sky.sunDirection.y > 0, 'east, south, up');
  const light = sky.sunLight(new THREE.DirectionalLight());
  const irr = model.sunIrradiance(view.altitude_m, view.sun_elevation_deg);
  const color = light.color.clone().multiplyScalar(light.intensity).toArray();
  for (let c = 0; c < 3; c++) close(color[c], irr[c], 1e-6, `sun light channel ${c}`);
  const dir = light.position.clone().sub(light.target.position).normalize();
  assert.ok(dir.distanceTo(sky.sunDirection) < 1e-9);
  // The probe's irradiance (three's formula) on a few normals = the package's sh9Irradiance of
  // the model's SH, and close to the model's integrated irradiance (an order-2 approximation).
  const probe = new THREE.LightProbe(sky.ambientSH());
  const sh = model.sh9(view.altitude_m, view.sun_elevation_deg, view.sun_azimuth_deg);
  for (const n of [[0, 0, 1], [1, 0, 0], [0, -1, 0], [Math.SQRT1_2, 0, Math.SQRT1_2]]) {
    const e3 = probe.sh.getIrradianceAt(enuToThree(n), new THREE.Vector3()).toArray();
    const e0 = sh9Irradiance(sh, n);
    for (let c = 0; c < 3; c++) close(e3[c], e0[c], 2e-5, `probe irradiance ${n} channel ${c}`);
  }
  // the sky brighter toward the sun (east-south-east) than away from it
  const toward = probe.sh.getIrradianceAt(new THREE.Vector3(Math.sin(a), 0, -Math.cos(a)), new THREE.Vector3());
  const away = probe.sh.getIrradianceAt(new THREE.Vector3(-Math.sin(a), 0, Math.cos(a)), new THREE.Vector3());
  assert.ok(toward.y > away.y, `toward ${toward.y} away ${away.y}`);
  // a turn of the sun only: the map stays, the SH follow
  const before = sky.sh9();
  sky.update({ sun_azimuth_deg: 300 });
  assert.notDeepEqual(sky.sh9(), before);
  sky.dispose();
});

test('SkySVD rejects bad input with clear errors', () => {
  assert.throws(() => new SkySVD(null), /SkyModel/);
  assert.throws(() => new SkySVD(model, { reconstruction: 'fast' }), /reconstruction/);
  assert.throws(() => new SkySVD(model, { reconstruction: 'gpu' }), /renderer/);
  const sky = new SkySVD(model);
  assert.throws(() => sky.update({ altitude: 3 }), /unknown key 'altitude'/);
  assert.throws(() => sky.update({ altitude_m: NaN }), /altitude_m must be a finite number/);
  assert.throws(() => sky.sunLight({}), /DirectionalLight/);
  assert.throws(() => shToThree([[1, 2, 3]]), /9/);
});

test('installToneCurve: three.js gets skysvd\'s 1 - e^-x as CustomToneMapping', () => {
  const renderer = { toneMapping: THREE.NoToneMapping, outputColorSpace: THREE.LinearSRGBColorSpace };
  installToneCurve(renderer);
  assert.equal(renderer.toneMapping, THREE.CustomToneMapping);
  assert.equal(renderer.outputColorSpace, THREE.SRGBColorSpace);
  assert.match(THREE.ShaderChunk.tonemapping_pars_fragment, /CustomToneMapping\( vec3 color \) \{ return vec3\( 1\.0 \) - exp\( - max\( toneMappingExposure \* color/);
  installToneCurve(renderer); // idempotent
});

test('SkySVD.fog: the aerial perspective hook on a built-in material (shaders, uniforms, textures)', () => {
  const sky = new SkySVD(loadModel(makeFixtureModel({ A: 4, S: 12, E: 16, Z: 16, terms: 8 })));
  sky.update({ altitude_m: 2000, sun_elevation_deg: 5, sun_azimuth_deg: 135 });
  const material = new THREE.MeshStandardMaterial();
  assert.equal(sky.fog(material, { metresPerUnit: 10 }), material);
  const shader = {
    uniforms: {},
    vertexShader: THREE.ShaderLib.standard.vertexShader,
    fragmentShader: THREE.ShaderLib.standard.fragmentShader,
  };
  material.onBeforeCompile(shader);
  assert.match(shader.vertexShader, /#include <project_vertex>\n[\s\S]*vSkysvdWorld = /);
  assert.match(shader.fragmentShader, /#include <opaque_fragment>\n[\s\S]*skysvd_aerial_apply\(gl_FragColor\.rgb/);
  assert.match(shader.fragmentShader, /vec3 skysvd_aerial_apply\(/);
  // The sky's own uniform objects (updates reach both) and the aerial textures of the viewpoint.
  assert.equal(shader.uniforms.u_skyMap, sky.material.uniforms.u_skyMap);
  assert.equal(shader.uniforms.u_sunBearing, sky.material.uniforms.u_sunBearing);
  assert.equal(shader.uniforms.u_skysvdMetresPerUnit.value, 10);
  const v = sky.model.aerialVolume(2000, 5);
  const fraction = shader.uniforms.u_aerialFraction.value.image;
  // Texel 2 n: node n's XYZ fraction; 2 n + 1: its slopes.
  assert.equal(fraction.data[8 * 7], v.fraction[3 * 7]);
  assert.equal(fraction.data[8 * 7 + 4], v.slope[3 * 7]);
  const depth = shader.uniforms.u_aerialDepth.value.image;
  assert.equal(depth.data[3], Math.fround(v.transmittance.rowLength_m[0]));
  assert.equal(depth.data[4], v.transmittance.slope[0]);
  assert.equal(shader.uniforms.u_aerialXyzToRgb.value.elements[1], v.transmittance.xyzToRgb[1][0]);
  // A new viewpoint refills them.
  sky.update({ altitude_m: 9000 });
  assert.equal(shader.uniforms.u_aerialDepth.value.image.data[3], Math.fround(sky.model.aerialVolume(9000, 5).transmittance.rowLength_m[0]));
  assert.equal(shader.uniforms.u_aerialGeometry.value.x, sky.model.info.bottom_radius_m + 9000);
  // Bad input.
  assert.throws(() => sky.fog({}), /needs a THREE.Material/);
  assert.throws(() => sky.fog(new THREE.MeshBasicMaterial(), { metresPerUnit: 0 }), /metresPerUnit/);
  const plain = new SkySVD(loadModel(makeFixtureModel({ A: 3, S: 5, E: 8, Z: 6, terms: 3, aerial: null })));
  assert.throws(() => plain.fog(new THREE.MeshStandardMaterial()), /no aerial perspective/);
  const custom = new THREE.MeshStandardMaterial();
  sky.fog(custom);
  assert.throws(() => custom.onBeforeCompile({ uniforms: {}, vertexShader: 'void main() {}', fragmentShader: 'void main() {}' }), /has no #include <project_vertex>/);
});
