// sky.mjs — the skysvd-web package on the CPU (Node >= 18 or a browser):
//   node packages/skysvd-web/examples/sky.mjs MODEL.skysvd
import { readFileSync } from 'node:fs';
import { loadModel, sh9Irradiance, ModelError } from '../src/index.js';

const path = process.argv[2];
if (!path) {
  console.error('usage: node sky.mjs MODEL.skysvd');
  process.exit(2);
}
let model;
try {
  model = loadModel(readFileSync(path));
} catch (e) {
  if (!(e instanceof ModelError)) throw e;
  console.error(`${path}: ${e.message}`);
  process.exit(1);
}
const altitude_m = 1000;
const sun_elevation_deg = 20;
const sun_azimuth_deg = 135; // a compass bearing: south-east
const { terms, sky_map } = model.info;
console.log(`model: ${terms} terms, sky map ${sky_map.rows} x ${sky_map.cols}`);

// One sky map per frame, then any number of lookups (view azimuth relative to the sun).
const map = model.skyMap(altitude_m, sun_elevation_deg);
const zenith = map.radiance(0, 90);
const away = map.radiance(180, 10);
console.log('zenith radiance  W m^-2 sr^-1', zenith.map((v) => v.toFixed(4)).join(' '));
console.log('10 deg up, away from the sun', away.map((v) => v.toFixed(4)).join(' '));
console.log('sun disc centre ', model.sunRadiance(altitude_m, sun_elevation_deg).map((v) => v.toExponential(3)).join(' '));

// Exposure and display: auto exposure = 1 / L98; display code = round(255 sRGB(1 - e^-x)).
const exposure = 1 / map.l98();
console.log('L98', map.l98().toExponential(3), '-> zenith codes', zenith.map((v) => model.displayCode(exposure * v)).join(' '));

// Ambient light for a scene: SH9 of the sky, then irradiance for any normal.
const sh = map.sh9(sun_azimuth_deg);
const up = sh9Irradiance(sh, [0, 0, 1]);
const exact = map.irradiance([0, 0, 1], sun_azimuth_deg);
console.log('sky irradiance on the ground, W m^-2: SH', up.map((v) => v.toFixed(3)).join(' '), '| exact', exact.map((v) => v.toFixed(3)).join(' '));
