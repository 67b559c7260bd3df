// skysvd-web — read `.skysvd` sky models, evaluate them on the CPU and draw them with WebGL2.
//
//   import { loadModel, SkyRenderer } from 'skysvd-web';
//   const model = loadModel(await (await fetch('earth.skysvd')).arrayBuffer());
//   model.radiance(1000, 20, 90, 10); // [r, g, b] W m^-2 sr^-1, linear sRGB
//
// Angles at this surface are degrees (names end in _deg); world frame x east, y north, z up;
// azimuths are compass bearings; a view azimuth given to a model is relative to the sun.

export { loadModel, SkyModel, SkyMap, ModelError, MAGIC, FORMAT_VERSION, crc32 } from './model.js';
export {
  displayCode, exposureFromEv100, srgbEncode, toneMap, skyPercentile, luminanceWeight,
  SRGB_LUMINANCE_WEIGHTS, EXPOSURE_PERCENTILE, LUMINOUS_EFFICACY_LM_PER_W,
} from './display.js';
export { sh9Irradiance, sh9Basis } from './lighting.js';
export { SkyRenderer, RendererError, AERIAL_CACHE_LAYERS } from './renderer.js';
export * as shaders from './shaders.generated.js';
export { rotateSh9AboutUp, viewRayLength_m, DISTANCE_MAPPING, MAX_OPTICAL_DEPTH } from './aerial.js';
