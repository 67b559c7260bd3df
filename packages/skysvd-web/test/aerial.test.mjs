// aerial.test.mjs — the package's aerial perspective (src/aerial.js) on the analytic fixture:
// the blocks land where the analytic values were put (layout), the runtime's rules hold (node
// 0, the whole ray, monotone in distance, NaN inputs), the per-row sky SH turn with the sun.
// The Rust runtime's answers are checked in conformance.test.mjs ('aerial' records).
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { loadModel, ModelError, rotateSh9AboutUp, viewRayLength_m, sh9Irradiance } from '../src/index.js';
import { Axes } from '../src/axes.js';
import { AerialAxes, rowGeometry } from '../src/aerial.js';
import { makeFixtureModel, analyticFraction, analyticOpticalDepth, FIXTURE_TRANSMITTANCE } from './fixture.mjs';

const DEG = Math.PI / 180;
const GRID = { A: 4, S: 12, E: 16, Z: 12, terms: 8 };
const AERIAL = { azimuth: 8, elevation: 16, distance: 8, terms: 12 };
const model = loadModel(makeFixtureModel({ ...GRID, aerial: AERIAL }));
const R = 6360e3;
const TOP = 6420e3;
const sky = new Axes({
  altitudeCount: GRID.A, altitudeMin_m: 0, altitudeMax_m: 20000, sunCount: GRID.S, sunMin_rad: -12 * DEG, sunMax_rad: 90 * DEG,
  azimuthCount: GRID.Z, elevationCount: GRID.E, bottomRadius_m: R,
});
const ap = new AerialAxes({ azimuthCount: AERIAL.azimuth, elevationCount: AERIAL.elevation, distanceCount: AERIAL.distance });
const directions = ap.directions(sky);

test('models without an aerial perspective still load and say so', () => {
  const plain = loadModel(makeFixtureModel({ ...GRID, aerial: null }));
  assert.equal(plain.info.aerial, null);
  assert.equal(plain.aerialVolume(1000, 10), null);
  assert.throws(() => plain.aerialPerspective(1000, 10, 0, -1, 1000), ModelError);
  assert.throws(() => plain.surfaceLight(1000, 10), /no aerial perspective/);
  assert.deepEqual(model.info.aerial, { azimuth_count: 8, elevation_count: 16, distance_count: 8, terms: 12, transform: 'linear', transmittance_altitude_count: 6, transmittance_row_count: 16, transmittance_distance_count: 8 });
});

test('axes: nodes invert, rows below the middle meet the ground', () => {
  assert.equal(ap.validate(), null);
  for (let j = 0; j < ap.distanceCount; j++) assert.ok(Math.abs(ap.nodeCoord(ap.nodeFraction(j)) - j) < 1e-12);
  assert.equal(ap.nodeCoord(NaN), 0);
  assert.equal(ap.nodeCoord(7), ap.distanceCount - 1);
  for (const h of [50, 2000, 20e3]) {
    for (let j = 0; j < ap.elevationCount; j++) {
      const [, ground] = viewRayLength_m(R, TOP, R + h, Math.sin(directions.elevation_rad(j, h)));
      assert.equal(ground, ap.meetsGround(j), `h ${h} row ${j}`);
    }
  }
  assert.match(new AerialAxes({ azimuthCount: 16, elevationCount: 31, distanceCount: 16 }).validate(), /must be even/);
});

test('the volume at a grid row holds the analytic fraction and optical depth at every node', () => {
  let worstF = 0;
  let worstTau = 0;
  const ta = FIXTURE_TRANSMITTANCE;
  for (const a of [0, 2, 5]) {
    const h = ta.altitudes(sky).altitude_m(a);
    const t = model.aerialVolume(h, 5).transmittance;
    const g = rowGeometry(R, TOP, h);
    for (let j = 0; j < ta.rowCount; j++) {
      const mu = ta.rowMu(j, g);
      const [D] = viewRayLength_m(R, TOP, R + h, mu);
      assert.ok(Math.abs(t.rowLength_m[j] - D) < 1e-6);
      for (let k = 1; k < ta.distanceCount; k++) {
        const tau = analyticOpticalDepth(h, Math.asin(mu), D * ta.nodeFraction(ta.meetsGround(j), k));
        for (let c = 0; c < 3; c++) worstTau = Math.max(worstTau, Math.abs(t.depth[(j * ta.distanceCount + k) * 3 + c] - tau[c]) / (tau[c] + 1e-3));
      }
    }
  }
  for (const [a, s] of [[1, 3], [2, 8], [3, 11]]) {
    const h = sky.altitude_m(a);
    const sunDeg = sky.sun_rad(s) / DEG;
    const v = model.aerialVolume(h, sunDeg);
    const nd = ap.distanceCount;
    for (let j = 0; j < ap.elevationCount; j++) {
      const el = directions.elevation_rad(j, h);
      const D = v.rowLength_m[j];
      assert.ok(Math.abs(D - viewRayLength_m(R, TOP, R + h, Math.sin(el))[0]) < 1e-6);
      for (let k = 1; k < nd; k++) {
        for (let i = 0; i < ap.azimuthCount; i++) {
          const want = analyticFraction(h, sunDeg, directions.azimuth_rad(i), el, D * ap.nodeFraction(k));
          for (let c = 0; c < 3; c++) {
            const got = v.fraction[((j * ap.azimuthCount + i) * nd + k) * 3 + c];
            // the sky rows' last node is 1 by rule (the analytic value is 1 there too)
            worstF = Math.max(worstF, Math.abs(got - want[c]));
          }
        }
      }
    }
  }
  assert.ok(worstTau < 2e-3, `optical depth within f16 rounding: worst relative ${worstTau}`);
  assert.ok(worstF < 0.02, `fraction within the fixture's SVD error: worst ${worstF}`);
});

test('segment rules: the eye, the whole ray, monotone in distance, bounded, NaN-safe', () => {
  for (const [h, sunDeg] of [[0, 30], [2000, 5], [12000, -4], [20000, 60]]) {
    const v = model.aerialVolume(h, sunDeg);
    const map = model.skyMap(h, sunDeg);
    for (const [az, el] of [[0, -0.3], [0.7, -0.02], [2, 0.05], [3.1, 1.2], [1.5, -1.5]]) {
      const [D] = viewRayLength_m(R, TOP, R + map.altitude_m, Math.sin(el));
      const eye = v.aerialPerspective(map, az, el, 0);
      // (even on the ground, where a downward ray has no length)
      assert.deepEqual(eye.inscatter, [0, 0, 0]);
      assert.deepEqual(eye.transmittance, [1, 1, 1]);
      for (const d of [D, 2 * D, Infinity].filter((x) => x > 0)) {
        assert.deepEqual(v.aerialPerspective(map, az, el, d).inscatter, map._radiance(az, el), `whole ray h ${h} el ${el}`);
      }
      let prevF = [0, 0, 0];
      let prevT = [1, 1, 1];
      let prevXyz = [0, 0, 0];
      for (let i = 1; i <= 60; i++) {
        const d = D * (i / 61) ** 2;
        const [f, t] = v.segment(az, el, d);
        const tau = v.transmittance.depthXyz(el, d);
        for (let c = 0; c < 3; c++) {
          assert.ok(f[c] >= 0 && f[c] <= 1 && t[c] >= 0 && t[c] <= 1, `bounds at ${d} m`);
          assert.ok(f[c] >= prevF[c] - 1e-6, `fraction never decreases (h ${h} el ${el} d ${d})`);
          // τ_xyz never decreases (to the cubic's rounding); T_rgb = A T_xyz only within 1e-4
          // (A has negative entries; docs/aerial-perspective.md).
          assert.ok(tau[c] >= prevXyz[c] - 1e-12 * (1 + tau[c]), `optical depth never decreases (h ${h} el ${el} d ${d})`);
          assert.ok(t[c] <= prevT[c] + 1e-4, 'transmittance never increases (1e-4)');
        }
        prevF = f;
        prevT = t;
        prevXyz = tau;
      }
    }
    assert.deepEqual(v.segment(NaN, NaN, NaN), v.segment(0, 0, 0));
    assert.deepEqual(v.segment(0.5, -0.1, -5), v.segment(0.5, -0.1, 0));
  }
  // Out-of-range viewpoints clamp as the sky does.
  assert.deepEqual(model.aerialVolume(-100, 5).fraction, model.aerialVolume(0, 5).fraction);
  assert.equal(model.aerialVolume(NaN, NaN).sun_rad, sky.sunMin_rad);
  // The degree-named one-shot query is the volume's.
  const v = model.aerialVolume(2000, 5);
  assert.deepEqual(model.aerialPerspective(2000, 5, 30, -2, 8000), v.aerialPerspective(model.skyMap(2000, 5), 30 * DEG, -2 * DEG, 8000));
});

test('surface light: the per-row SH are the sky map\'s, turned with the sun', () => {
  for (const [a, s] of [[0, 6], [2, 10]]) {
    const h = sky.altitude_m(a);
    const sunDeg = sky.sun_rad(s) / DEG;
    const light = model.surfaceLight(h, sunDeg);
    assert.deepEqual(light.sun_irradiance, model.sunIrradiance(h, sunDeg));
    for (const sunAzDeg of [0, 37, 200]) {
      const want = model.sh9(h, sunDeg, sunAzDeg);
      const got = light.skySh9(sunAzDeg * DEG);
      const scale = Math.abs(want[0][2]);
      for (let k = 0; k < 9; k++) for (let c = 0; c < 3; c++) assert.ok(Math.abs(got[k][c] - want[k][c]) <= 2e-3 * scale, `sh ${k} ${c} at bearing ${sunAzDeg}`);
      for (const n of [[0, 0, 1], [1, 0, 0.2], [-0.3, 0.8, 0.5], [0, 0, -3]]) {
        const e = light.skyIrradiance(n, sunAzDeg * DEG);
        const world = sh9Irradiance(want, n);
        for (let c = 0; c < 3; c++) assert.ok(Math.abs(e[c] - world[c]) <= 2e-3 * scale, `irradiance ${n} ${c}: ${e[c]} vs ${world[c]}`);
      }
    }
  }
  // Rotation: a full turn is the identity, two half turns compose.
  const sh = model.surfaceLight(500, 20).sky_sh9_sun_frame;
  const full = rotateSh9AboutUp(sh, 2 * Math.PI);
  for (let k = 0; k < 9; k++) for (let c = 0; c < 3; c++) assert.ok(Math.abs(full[k][c] - sh[k][c]) < 1e-4 * Math.abs(sh[0][c]));
  assert.deepEqual(rotateSh9AboutUp(sh, NaN), rotateSh9AboutUp(sh, 0));
});
