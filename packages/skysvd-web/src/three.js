// three.js — skysvd's sky as a three.js object (`skysvd-web/three`; three is a peer dependency).
//
//   import { loadModel } from 'skysvd-web';
//   import { SkySVD, installToneCurve } from 'skysvd-web/three';
//   const sky = new SkySVD(loadModel(bytes), { renderer });
//   scene.add(sky);
//   sky.update({ altitude_m: 0, sun_elevation_deg: 30, sun_azimuth_deg: 135 });
//   sky.sunLight(directionalLight);             // colour and intensity: the sun's irradiance
//   probe.sh.copy(sky.ambientSH());              // a THREE.LightProbe: the sky's irradiance
//   renderer.toneMappingExposure = sky.autoExposure();   // 1 / L98 for the whole scene
//   sky.fog(mesh.material, { metresPerUnit: 1 });         // the mesh seen through the air
//
// The sky is a Mesh (unit box, BackSide, depthWrite false, frustumCulled false) drawn on the far
// plane around the camera; its ShaderMaterial is the package's GLSL (shaders.generated.js:
// skysvd_common, skysvd_lookup, skysvd_sky): direction -> sky-map coordinates, bilinear lookup by
// exact texel fetches, the limb-darkened sun disc. It writes LINEAR radiance (W m^-2 sr^-1,
// linear sRGB) times `sky.exposure` (default 1), then three's tone mapping and output colour
// space apply (`toneMapped: true`), as for every other material of the scene: lights set from
// the model (sunLight, ambientSH) give surfaces radiance in the same unit, so one exposure
// (renderer.toneMappingExposure) serves sky and objects. installToneCurve(renderer) makes three's
// tone mapping skysvd's own curve 1 - e^-x (then sRGB by three's output colour space): with
// toneMappingExposure = autoExposure() the sky's pixels are then the runtime's display codes.
//
// Axes: three.js is y-up. A skysvd direction (x east, y north, z up) is the three.js vector
// (x, z, -y): east +X, up +Y, north -Z (docs/conventions.md). The sky is world-fixed: the mesh's
// own transform is ignored.
//
// Reconstruction of the sky map at a viewpoint (when altitude or sun elevation change): on the
// CPU by default (model.skyMap(), ~3 ms for a 64 x 64 map of 40 terms, uploaded as a float
// DataTexture; the same map gives L98 and the SH), or on the GPU (reconstruction: 'gpu', the
// package's reconstruct pass into a float WebGLRenderTarget; needs a renderer and float render
// targets). docs/embedding.md "three.js" has the measurements behind the default.
//
// GLSL: three compiles a ShaderMaterial as GLSL ES 3.00 with its own prefix (matrices,
// cameraPosition, gl_FragColor -> an `out` variable, tone mapping and colour-space functions),
// so the package's libraries (texelFetch, textureSize) are used as they are.

import * as THREE from 'three';
import {
  SKYSVD_COMMON, SKYSVD_LOOKUP, SKYSVD_SKY, SKYSVD_RECONSTRUCT, SKYSVD_AERIAL, SKYSVD_AERIAL_CACHE,
  FULLSCREEN_VERT, AERIAL_CACHE_FRAG,
} from './shaders.generated.js';
import { RendererError, aerialTexels, checkReconstructionLimits, aerialCacheSize, aerialCacheScale } from './renderer.js';
import { spaceUniform } from './aerial.js';

const DEG = Math.PI / 180;

/** A skysvd direction [east, north, up] as a three.js vector (x, z, -y). */
export function enuToThree(enu, target = new THREE.Vector3()) {
  return target.set(enu[0], enu[2], -enu[1]);
}

/** A three.js vector as a skysvd direction [east, north, up] = [x, -z, y]. */
export function threeToEnu(v) {
  return [v.x, -v.z, v.y];
}

const SQRT3_2 = Math.sqrt(3) / 2;

/**
 * skysvd's order-2 SH coefficients (9 x [r, g, b], basis in the world frame x east, y north,
 * z up; lighting.js sh9Basis) as a THREE.SphericalHarmonics3 of the same function in three's
 * frame (X east, Y up, Z south). Both use the same real basis in the same order and
 * normalisation (Y00; Y1-1 ~ y, Y10 ~ z, Y11 ~ x; Y2-2 ~ xy, Y2-1 ~ yz, Y20 ~ 3z^2 - 1,
 * Y21 ~ xz, Y22 ~ x^2 - y^2) and the same meaning (radiance coefficients L_lm; irradiance
 * E(n) = sum A_l L_lm Y_lm(n), three's getIrradianceAt and LightProbe shader), so only the
 * axes change: with (e, n, u) = (X, -Z, Y),
 *   band 1: c'(Y) = c(z), c'(Z) = -c(y), c'(X) = c(x);
 *   band 2: c'(XY) = c(xz), c'(YZ) = -c(yz), c'(XZ) = -c(xy),
 *           3u^2 - 1 = -(3Z^2 - 1)/2 - 3/2 (X^2 - Y^2) and e^2 - n^2 = -(3Z^2 - 1)/2 + (X^2 - Y^2)/2
 *           on the unit sphere, so with the basis constants (0.315392 / 0.546274 = 1/sqrt 3)
 *           c'(3Z^2-1) = -c(3z^2-1)/2 - sqrt(3)/2 c(x^2-y^2),
 *           c'(X^2-Y^2) = -sqrt(3)/2 c(3z^2-1) + c(x^2-y^2)/2.
 * (tests: packages/skysvd-web/test/three.test.mjs compares values and irradiance.)
 */
export function shToThree(sh9, target = new THREE.SphericalHarmonics3()) {
  if (!Array.isArray(sh9) || sh9.length !== 9) throw new TypeError('shToThree needs 9 [r, g, b] coefficients');
  const c = (k) => new THREE.Vector3(sh9[k][0], sh9[k][1], sh9[k][2]);
  const t = target.coefficients;
  t[0].copy(c(0));
  t[1].copy(c(2));
  t[2].copy(c(1)).negate();
  t[3].copy(c(3));
  t[4].copy(c(7));
  t[5].copy(c(5)).negate();
  t[6].copy(c(6)).multiplyScalar(-0.5).addScaledVector(c(8), -SQRT3_2);
  t[7].copy(c(4)).negate();
  t[8].copy(c(6)).multiplyScalar(-SQRT3_2).addScaledVector(c(8), 0.5);
  return target;
}

const TONE_CURVE_DEFAULT = 'vec3 CustomToneMapping( vec3 color ) { return color; }';
const TONE_CURVE_SKYSVD = 'vec3 CustomToneMapping( vec3 color ) { return vec3( 1.0 ) - exp( - max( toneMappingExposure * color, vec3( 0.0 ) ) ); }';

/**
 * Makes `renderer`'s tone mapping skysvd's curve y = 1 - e^-(exposure x) (display.rs
 * `tone_map`; three's output colour space then applies sRGB, so an 8-bit sRGB canvas holds the
 * runtime's display codes round(255 sRGB(1 - e^-x))). Uses three's CustomToneMapping slot: it
 * redefines CustomToneMapping in THREE.ShaderChunk, which is global to the page (every renderer
 * that selects CustomToneMapping gets this curve). Call before the first render.
 */
export function installToneCurve(renderer) {
  const chunk = THREE.ShaderChunk.tonemapping_pars_fragment;
  if (!chunk.includes(TONE_CURVE_SKYSVD)) {
    if (!chunk.includes(TONE_CURVE_DEFAULT)) {
      throw new RendererError('installToneCurve: this three.js has no default CustomToneMapping to replace (tonemapping_pars_fragment changed)');
    }
    THREE.ShaderChunk.tonemapping_pars_fragment = chunk.replace(TONE_CURVE_DEFAULT, TONE_CURVE_SKYSVD);
  }
  if (renderer) {
    renderer.toneMapping = THREE.CustomToneMapping;
    renderer.outputColorSpace = THREE.SRGBColorSpace;
  }
  return renderer;
}

const SKY_VERTEX = /* glsl */ `
varying vec3 vSkyDirection;
void main() {
  // The sky is world-fixed and infinitely far: the direction is the box's object-space
  // position, seen from the camera with the view's rotation only, drawn on the far plane (z = w).
  vSkyDirection = position;
  vec4 clip = projectionMatrix * vec4(mat3(viewMatrix) * position, 1.0);
  gl_Position = clip.xyww;
}
`;

const SKY_FRAGMENT = `${SKYSVD_COMMON}
${SKYSVD_LOOKUP}
${SKYSVD_SKY}
varying vec3 vSkyDirection;
void main() {
  vec3 d = normalize(vSkyDirection);
  // three.js (x east, y up, z south) -> skysvd (x east, y north, z up).
  vec3 world = vec3(d.x, -d.z, d.y);
  gl_FragColor = vec4(u_exposure * skysvd_sky_and_sun(world), 1.0);
  #include <tonemapping_fragment>
  #include <colorspace_fragment>
}
`;

const QUAD_VERTEX = /* glsl */ `
void main() {
  gl_Position = vec4(position.xy, 0.0, 1.0);
}
`;

const RECONSTRUCT_FRAGMENT = `${SKYSVD_COMMON}
${SKYSVD_RECONSTRUCT}
void main() {
  gl_FragColor = vec4(skysvd_reconstruct(ivec2(gl_FragCoord.xy)), 1.0);
}
`;

const UPDATE_KEYS = new Set(['altitude_m', 'sun_elevation_deg', 'sun_azimuth_deg']);

// The aerial perspective a fogged material adds (SkySVD.fog): the world position of each
// fragment, then surface T + L_in of skysvd_aerial.glsl over the segment from the camera
// (three's cameraPosition) to it, after the material's lighting and before three's tone mapping
// (the same linear radiance as the sky's).
const FOG_VERTEX_DECLARE = 'varying vec3 vSkysvdWorld;\n';
const FOG_VERTEX = `
  {
    vec4 skysvdLocal = vec4(transformed, 1.0);
    #ifdef USE_INSTANCING
      skysvdLocal = instanceMatrix * skysvdLocal;
    #endif
    vSkysvdWorld = (modelMatrix * skysvdLocal).xyz;
  }
`;
const FOG_FRAGMENT_DECLARE = `varying vec3 vSkysvdWorld;
uniform vec2 u_sunBearing;
uniform float u_skysvdMetresPerUnit;
${SKYSVD_COMMON}
${SKYSVD_LOOKUP}
${SKYSVD_AERIAL}
`;
const FOG_FRAGMENT = `
  {
    // three.js (x east, y up, z south) -> skysvd (x east, y north, z up), in metres.
    vec3 skysvdD = (vSkysvdWorld - cameraPosition) * u_skysvdMetresPerUnit;
    gl_FragColor.rgb = skysvd_aerial_apply(gl_FragColor.rgb, vec3(skysvdD.x, -skysvdD.z, skysvdD.y), u_sunBearing);
  }
`;
// The same from the sky's aerial-perspective cache (skysvd_aerial_cache.glsl): two fetches.
const FOG_CACHE_FRAGMENT_DECLARE = `${FOG_FRAGMENT_DECLARE}${SKYSVD_AERIAL_CACHE}
`;
const FOG_CACHE_FRAGMENT = FOG_FRAGMENT.replace('skysvd_aerial_apply(', 'skysvd_aerial_cached_apply(');

/** An entry shader of the package without its #version line (three.js writes its own). */
const body = (entry) => entry.replace(/^#version[^\n]*\n/, '');

/** `text` with `addition` after `anchor` (a line of a three.js shader), or a RendererError. */
function insertAfter(text, anchor, addition, what) {
  if (!text.includes(anchor)) throw new RendererError(`SkySVD.fog: the material's ${what} shader has no ${anchor} (a built-in three.js material is needed)`);
  return text.replace(anchor, `${anchor}\n${addition}`);
}

function finite(name, v) {
  if (typeof v !== 'number' || !Number.isFinite(v)) throw new TypeError(`${name} must be a finite number, got ${v}`);
  return v;
}

/** RGB [n][3] -> RGBA [n][4] (alpha 0) into `out`, each value times `scale`. */
function toRgba(rgb, out, scale = 1) {
  const n = rgb.length / 3;
  for (let i = 0; i < n; i++) {
    out[4 * i] = rgb[3 * i] * scale;
    out[4 * i + 1] = rgb[3 * i + 1] * scale;
    out[4 * i + 2] = rgb[3 * i + 2] * scale;
    out[4 * i + 3] = 0;
  }
  return out;
}

function dataTexture(data, width, height) {
  const t = new THREE.DataTexture(data, width, height, THREE.RGBAFormat, THREE.FloatType);
  t.minFilter = THREE.NearestFilter;
  t.magFilter = THREE.NearestFilter;
  t.generateMipmaps = false;
  t.flipY = false;
  t.needsUpdate = true;
  return t;
}

/** skysvd's sky as a THREE.Mesh; see the file's header. */
export class SkySVD extends THREE.Mesh {
  /**
   * @param model a SkyModel (loadModel()).
   * @param options {renderer (needed for reconstruction 'gpu'), reconstruction: 'cpu' | 'gpu'
   *   (default 'cpu'), sunDisc (default true), exposure (linear multiplier in the sky's shader,
   *   default 1)}.
   */
  constructor(model, { renderer = null, reconstruction = 'cpu', sunDisc = true, exposure = 1 } = {}) {
    if (!model || typeof model.skyMap !== 'function' || typeof model.gpuData !== 'function') {
      throw new TypeError('SkySVD needs a SkyModel (from loadModel)');
    }
    if (reconstruction !== 'cpu' && reconstruction !== 'gpu') {
      throw new TypeError(`reconstruction must be 'cpu' or 'gpu', got ${JSON.stringify(reconstruction)}`);
    }
    if (reconstruction === 'gpu' && !renderer) throw new TypeError("reconstruction 'gpu' needs options.renderer");
    const rows = model.info.sky_map.rows;
    const cols = model.info.sky_map.cols;
    const material = new THREE.ShaderMaterial({
      name: 'SkySVD',
      uniforms: {
        u_skyMap: { value: null },
        u_rowScale: { value: 1 },
        u_horizon: { value: 0 },
        u_space: { value: 0 },
        u_sunBearing: { value: new THREE.Vector2(0, 1) },
        u_sunDirection: { value: new THREE.Vector3(0, 0, 1) },
        u_sunRadiance: { value: new THREE.Vector3() },
        u_sunAngularRadius: { value: model.info.sun.angular_radius_rad },
        u_sunLimbU: { value: model.info.sun.limb_darkening_u },
        u_exposure: { value: finite('exposure', exposure) },
      },
      vertexShader: SKY_VERTEX,
      fragmentShader: SKY_FRAGMENT,
      side: THREE.BackSide,
      depthWrite: false,
      toneMapped: true,
    });
    super(new THREE.BoxGeometry(1, 1, 1), material);
    this.name = 'SkySVD';
    this.frustumCulled = false;
    this.isSkySVD = true;
    this.model = model;
    this._axes = model.gpuData().axes;
    this.renderer = renderer;
    this.reconstruction = reconstruction;
    this.sunDisc = sunDisc !== false;
    /** Unit vector toward the sun's centre, three.js frame (for lights). */
    this.sunDirection = new THREE.Vector3(0, 1, 0);
    this._view = null;
    this._aerial = null;
    this._cache = null;
    this._map = null;
    this._l98 = null;
    this._sh = null;
    if (reconstruction === 'cpu') {
      this._texture = dataTexture(new Float32Array(rows * cols * 4), cols, rows);
      this._texture.name = 'SkySVD sky map';
      material.uniforms.u_skyMap.value = this._texture;
    } else {
      this._setupGpu(rows, cols);
    }
  }

  /** The textures and pass of skysvd_reconstruct.glsl (model.gpuData(); shaders/README.md). */
  _setupGpu(rows, cols) {
    const data = this.model.gpuData();
    checkReconstructionLimits(this.renderer.getContext(), data);
    const { layers, termVectors, t, columnScale, transformCode } = data;
    const termTexture = new THREE.DataArrayTexture(t, cols, rows, layers);
    termTexture.format = THREE.RGBAFormat;
    termTexture.type = THREE.FloatType;
    termTexture.minFilter = THREE.NearestFilter;
    termTexture.magFilter = THREE.NearestFilter;
    termTexture.generateMipmaps = false;
    termTexture.needsUpdate = true;
    const columnTexture = dataTexture(toRgba(columnScale, new Float32Array(rows * cols * 4)), cols, rows);
    const target = new THREE.WebGLRenderTarget(cols, rows, {
      type: THREE.FloatType,
      format: THREE.RGBAFormat,
      minFilter: THREE.NearestFilter,
      magFilter: THREE.NearestFilter,
      depthBuffer: false,
      generateMipmaps: false,
    });
    target.texture.name = 'SkySVD sky map';
    // u_s: row y's group's s_g,k, four a texel (termVectors x rows), refilled at each viewpoint.
    const weights = dataTexture(data.termWeights(new Float32Array(this.model.info.terms)), termVectors, rows);
    const quadMaterial = new THREE.ShaderMaterial({
      name: 'SkySVD reconstruct',
      defines: { SKYSVD_TERM_VECTORS: termVectors },
      uniforms: {
        u_terms: { value: termTexture },
        u_columnScale: { value: columnTexture },
        u_s: { value: weights },
        u_transform: { value: transformCode },
      },
      vertexShader: QUAD_VERTEX,
      fragmentShader: RECONSTRUCT_FRAGMENT,
      depthTest: false,
      depthWrite: false,
      toneMapped: false,
    });
    const quad = new THREE.Mesh(new THREE.PlaneGeometry(2, 2), quadMaterial);
    quad.frustumCulled = false;
    const scene = new THREE.Scene();
    scene.add(quad);
    this._gpu = { termTexture, columnTexture, weights, termWeights: data.termWeights, target, quad, scene, camera: new THREE.OrthographicCamera() };
    this.material.uniforms.u_skyMap.value = target.texture;
  }

  /**
   * Makes a three.js material (a built-in one: MeshStandardMaterial, MeshLambertMaterial, ...)
   * seen through the model's aerial perspective: after its lighting, each fragment's radiance
   * L becomes L T + L_in for the segment from the camera to it (skysvd_aerial.glsl, the
   * runtime's AerialVolume::aerial_perspective, the distance kept short of the ground), the
   * camera at this sky's altitude. Light the material with sunLight() and ambientSH() (the same
   * units). options: {metresPerUnit (default 1): the length of one world unit; cache: null
   * (default: the whole lookup per fragment) or {maxDistance_m, size?}: read it from the sky's
   * aerial-perspective cache instead (skysvd_aerial_cache.glsl, filled on the GPU at each
   * viewpoint: the view ray's geometry and two filtered fetches a fragment; surfaces beyond
   * maxDistance_m read its values; one cache per sky, the last maxDistance_m and size asked for
   * serving every material that uses it)}. Installs an onBeforeCompile hook (replacing any
   * other); returns the material. Needs a model with an aerial perspective.
   */
  fog(material, { metresPerUnit = 1, cache = null } = {}) {
    if (!this.model.info.aerial) throw new RendererError('SkySVD.fog: the model has no aerial perspective (bake without --no-aerial and compress again)');
    if (!material || !material.isMaterial) throw new TypeError('SkySVD.fog needs a THREE.Material');
    if (!(metresPerUnit > 0 && Number.isFinite(metresPerUnit))) throw new TypeError(`metresPerUnit must be a positive length, got ${metresPerUnit}`);
    const u = cache ? this._aerialCacheUniforms(cache) : this._aerialUniforms();
    const sky = this.material.uniforms;
    material.onBeforeCompile = (shader) => {
      Object.assign(shader.uniforms, {
        u_skyMap: sky.u_skyMap,
        u_rowScale: sky.u_rowScale,
        u_horizon: sky.u_horizon,
        u_space: sky.u_space,
        u_sunBearing: sky.u_sunBearing,
        ...u,
        u_skysvdMetresPerUnit: { value: metresPerUnit },
      });
      shader.vertexShader = insertAfter(FOG_VERTEX_DECLARE + shader.vertexShader, '#include <project_vertex>', FOG_VERTEX, 'vertex');
      shader.fragmentShader = cache
        ? insertAfter(FOG_CACHE_FRAGMENT_DECLARE + shader.fragmentShader, '#include <opaque_fragment>', FOG_CACHE_FRAGMENT, 'fragment')
        : insertAfter(FOG_FRAGMENT_DECLARE + shader.fragmentShader, '#include <opaque_fragment>', FOG_FRAGMENT, 'fragment');
    };
    material.customProgramCacheKey = () => (cache ? 'skysvd-aerial-fog-cache' : 'skysvd-aerial-fog');
    material.needsUpdate = true;
    return material;
  }

  /**
   * The uniforms of skysvd_aerial.glsl, made on first use and filled at each viewpoint:
   * the fraction and optical-depth textures (RGBA32F, exact fetches) and the ray geometry.
   */
  _aerialUniforms() {
    if (!this._aerial) {
      const { azimuth_count: nz, elevation_count: ne, distance_count: nd, transmittance_row_count: tr, transmittance_distance_count: tn } = this.model.info.aerial;
      this._aerial = {
        u_aerialFraction: { value: dataTexture(new Float32Array(2 * nz * nd * ne * 4), 2 * nz * nd, ne) },
        u_aerialDepth: { value: dataTexture(new Float32Array(2 * tn * tr * 4), 2 * tn, tr) },
        u_aerialFractionNodes: { value: nd },
        u_aerialGeometry: { value: new THREE.Vector3() },
        u_aerialRows: { value: new THREE.Vector4() },
        u_aerialXyzToRgb: { value: new THREE.Matrix3() },
      };
      if (this._view) this._updateAerial();
    }
    return this._aerial;
  }

  /**
   * The uniforms of skysvd_aerial_cache.glsl ({maxDistance_m, size?}; size default the model's
   * aerial directions x AERIAL_CACHE_LAYERS), its 3-D render target (two textures, trilinear:
   * float where the GPU filters it, else half float) and fill pass made on first use, the
   * distance and size updated in place, filled at each viewpoint.
   */
  _aerialCacheUniforms({ maxDistance_m, size = null } = {}) {
    if (!(Number.isFinite(maxDistance_m) && maxDistance_m > 0)) throw new TypeError(`SkySVD.fog: cache.maxDistance_m must be a positive number of metres, got ${maxDistance_m}`);
    const grid = aerialCacheSize(this.model, size, 'SkySVD.fog: cache');
    const aerial = this._aerialUniforms();
    let c = this._cache;
    if (!c) {
      const sky = this.material.uniforms;
      // (D, the scale): one uniform the fill and every fogged material share.
      const cacheUniform = { value: new THREE.Vector4() };
      const fill = new THREE.RawShaderMaterial({
        name: 'SkySVD aerial cache',
        glslVersion: THREE.GLSL3,
        uniforms: {
          u_skyMap: sky.u_skyMap, u_rowScale: sky.u_rowScale, u_horizon: sky.u_horizon, u_space: sky.u_space,
          ...aerial,
          u_cacheGrid: { value: new THREE.Vector3() },
          u_cacheLayer: { value: 0 },
          u_aerialCache: cacheUniform,
        },
        vertexShader: body(FULLSCREEN_VERT),
        fragmentShader: body(AERIAL_CACHE_FRAG),
        depthTest: false,
        depthWrite: false,
      });
      // Three vertices (the shader places them by gl_VertexID).
      const triangle = new THREE.BufferGeometry().setAttribute('position', new THREE.BufferAttribute(new Float32Array(9), 3));
      const mesh = new THREE.Mesh(triangle, fill);
      mesh.frustumCulled = false;
      const scene = new THREE.Scene();
      scene.add(mesh);
      c = this._cache = {
        target: null, size: null, fill, mesh, scene, camera: new THREE.OrthographicCamera(),
        uniforms: {
          u_aerialCacheInscatter: { value: null },
          u_aerialCacheTransmittance: { value: null },
          u_aerialCache: cacheUniform,
          u_aerialGeometry: aerial.u_aerialGeometry,
        },
      };
    }
    if (!c.size || c.size.join('x') !== grid.join('x')) {
      if (c.target) c.target.dispose();
      const linear = this.renderer.extensions.has('OES_texture_float_linear');
      c.target = new THREE.WebGL3DRenderTarget(grid[0], grid[1], grid[2], {
        count: 2,
        type: linear ? THREE.FloatType : THREE.HalfFloatType,
        format: THREE.RGBAFormat,
        minFilter: THREE.LinearFilter,
        magFilter: THREE.LinearFilter,
        depthBuffer: false,
        generateMipmaps: false,
      });
      for (const t of c.target.textures) t.wrapS = t.wrapT = t.wrapR = THREE.ClampToEdgeWrapping;
      c.size = [...grid];
      c.uniforms.u_aerialCacheInscatter.value = c.target.textures[0];
      c.uniforms.u_aerialCacheTransmittance.value = c.target.textures[1];
      c.fill.uniforms.u_cacheGrid.value.fromArray(grid);
    }
    c.uniforms.u_aerialCache.value.x = maxDistance_m;
    if (this._view) this._fillAerialCache();
    return c.uniforms;
  }

  /** Draws the cache's distance layers at the current viewpoint (aerial_cache.frag.glsl). */
  _fillAerialCache() {
    const c = this._cache;
    const r = this.renderer;
    c.uniforms.u_aerialCache.value.y = aerialCacheScale(this.material.uniforms.u_rowScale.value);
    const prevTarget = r.getRenderTarget();
    const prevXr = r.xr.enabled;
    r.xr.enabled = false;
    for (let k = 0; k < c.size[2]; k++) {
      c.fill.uniforms.u_cacheLayer.value = k;
      r.setRenderTarget(c.target, k);
      r.render(c.scene, c.camera);
    }
    r.setRenderTarget(prevTarget);
    r.xr.enabled = prevXr;
  }

  /** The aerial volume of the viewpoint into the fog's textures (renderer.js `aerialTexels`). */
  _updateAerial() {
    const a = this._aerial;
    const t = aerialTexels(this.model, this._view.altitude_m, this._view.sun_elevation_deg);
    a.u_aerialFraction.value.image.data.set(t.fraction);
    a.u_aerialDepth.value.image.data.set(t.depth);
    a.u_aerialFraction.value.needsUpdate = true;
    a.u_aerialDepth.value.needsUpdate = true;
    a.u_aerialGeometry.value.fromArray(t.geometry);
    a.u_aerialRows.value.fromArray(t.rows);
    // (Matrix3.fromArray reads column-major, as t.xyzToRgb is.)
    a.u_aerialXyzToRgb.value.fromArray(t.xyzToRgb);
  }

  /** The reconstructed sky map (a THREE.Texture, columns x rows, radiance / u_rowScale). */
  get skyMapTexture() {
    return this.material.uniforms.u_skyMap.value;
  }

  /** Linear multiplier of the sky's radiance in its shader (before three's tone mapping). */
  get exposure() {
    return this.material.uniforms.u_exposure.value;
  }

  set exposure(v) {
    this.material.uniforms.u_exposure.value = finite('exposure', v);
  }

  /**
   * Sets the viewpoint: {altitude_m, sun_elevation_deg, sun_azimuth_deg} (any subset after the
   * first call; the sun's azimuth is a compass bearing). Reconstructs the sky map when the
   * altitude or the sun's elevation changed. Returns this.
   */
  update(view = {}) {
    for (const k of Object.keys(view)) {
      if (!UPDATE_KEYS.has(k)) throw new TypeError(`SkySVD.update: unknown key '${k}' (expected altitude_m, sun_elevation_deg, sun_azimuth_deg)`);
    }
    const prev = this._view || { altitude_m: 0, sun_elevation_deg: 45, sun_azimuth_deg: 180 };
    const next = { ...prev };
    for (const k of UPDATE_KEYS) if (view[k] !== undefined) next[k] = finite(k, view[k]);
    const remap = !this._view || next.altitude_m !== prev.altitude_m || next.sun_elevation_deg !== prev.sun_elevation_deg;
    const turned = !this._view || next.sun_azimuth_deg !== prev.sun_azimuth_deg;
    this._view = next;
    const u = this.material.uniforms;
    if (remap) {
      this._l98 = null;
      this._sh = null;
      this._map = null;
      const model = this.model;
      if (this.reconstruction === 'cpu') {
        const map = this._skyMap();
        toRgba(map.values, this._texture.image.data);
        this._texture.needsUpdate = true;
        u.u_rowScale.value = 1;
        u.u_horizon.value = this._axes.horizon_rad(map.altitude_m);
        u.u_space.value = spaceUniform(this._axes.bottomRadius_m, model.info.top_radius_m, map.altitude_m);
      } else {
        const c = model.coefficients(next.altitude_m, next.sun_elevation_deg);
        this._reconstructGpu(c.s);
        u.u_rowScale.value = c.rowScale;
        u.u_horizon.value = this._axes.horizon_rad(c.altitude_m);
        u.u_space.value = spaceUniform(this._axes.bottomRadius_m, model.info.top_radius_m, c.altitude_m);
      }
      if (this._aerial) this._updateAerial();
      if (this._cache) this._fillAerialCache();
      const sun = model.sunRadiance(next.altitude_m, next.sun_elevation_deg);
      if (this.sunDisc) u.u_sunRadiance.value.set(sun[0], sun[1], sun[2]);
      else u.u_sunRadiance.value.set(0, 0, 0);
    }
    if (turned) this._sh = null;
    // The sun's direction uses the clamped elevation the map was made for (as SkyRenderer).
    const sunEl = this._axes.clampSun(next.sun_elevation_deg * DEG);
    const sunAz = next.sun_azimuth_deg * DEG;
    u.u_sunBearing.value.set(Math.sin(sunAz), Math.cos(sunAz));
    const enu = [Math.cos(sunEl) * Math.sin(sunAz), Math.cos(sunEl) * Math.cos(sunAz), Math.sin(sunEl)];
    u.u_sunDirection.value.set(enu[0], enu[1], enu[2]);
    enuToThree(enu, this.sunDirection);
    return this;
  }

  /** The current viewpoint {altitude_m, sun_elevation_deg, sun_azimuth_deg} (as given). */
  get view() {
    return this._view ? { ...this._view } : null;
  }

  _need() {
    if (!this._view) throw new RendererError('SkySVD: call update({altitude_m, sun_elevation_deg, sun_azimuth_deg}) first');
    return this._view;
  }

  /** The CPU sky map at the current viewpoint (made once per viewpoint). */
  _skyMap() {
    const v = this._need();
    if (!this._map) this._map = this.model.skyMap(v.altitude_m, v.sun_elevation_deg);
    return this._map;
  }

  _reconstructGpu(s) {
    const g = this._gpu;
    const r = this.renderer;
    g.termWeights(s, g.weights.image.data);
    g.weights.needsUpdate = true;
    const prevTarget = r.getRenderTarget();
    const prevXr = r.xr.enabled;
    r.xr.enabled = false;
    r.setRenderTarget(g.target);
    r.render(g.scene, g.camera);
    r.setRenderTarget(prevTarget);
    r.xr.enabled = prevXr;
  }

  /** Auto exposure 1 / L98 at the current viewpoint (the runtime's key; for toneMappingExposure). */
  autoExposure() {
    if (this._l98 === null) this._l98 = this._skyMap().l98();
    return 1 / this._l98;
  }

  /** Sun irradiance normal to the beam, W m^-2, [r, g, b] linear sRGB (0 below the horizon). */
  sunIrradiance() {
    const v = this._need();
    return this.model.sunIrradiance(v.altitude_m, v.sun_elevation_deg);
  }

  /**
   * Sets a THREE.DirectionalLight to the sun: colour (linear sRGB) x intensity = the sun's
   * irradiance normal to the beam in W m^-2 (three's physical lights: a white Lambertian
   * surface facing the sun then has radiance E / pi, the sky's unit), intensity = the largest
   * channel; position = target + distance x sunDirection. Returns the light.
   */
  sunLight(light, { distance = 100 } = {}) {
    if (!light || !light.color || !light.position) throw new TypeError('sunLight needs a THREE.DirectionalLight');
    const e = this.sunIrradiance();
    const peak = Math.max(e[0], e[1], e[2]);
    if (peak > 0) light.color.setRGB(e[0] / peak, e[1] / peak, e[2] / peak, THREE.LinearSRGBColorSpace);
    else light.color.setRGB(1, 1, 1, THREE.LinearSRGBColorSpace);
    light.intensity = Math.max(peak, 0);
    const origin = light.target ? light.target.position : new THREE.Vector3();
    light.position.copy(origin).addScaledVector(this.sunDirection, distance);
    return light;
  }

  /** skysvd's SH coefficients of the sky (world frame x east, y north, z up), 9 x [r, g, b]. */
  sh9() {
    const v = this._need();
    if (!this._sh) this._sh = this._skyMap().sh9(v.sun_azimuth_deg);
    return this._sh;
  }

  /**
   * The sky's light as a THREE.SphericalHarmonics3 in three's frame (shToThree of sh9()): for
   * a THREE.LightProbe of intensity 1 (probe.sh.copy(sky.ambientSH())), whose irradiance is then
   * the sky's in W m^-2 (sun disc excluded: the sun is sunLight's).
   */
  ambientSH(target = new THREE.SphericalHarmonics3()) {
    return shToThree(this.sh9(), target);
  }

  dispose() {
    this.geometry.dispose();
    this.material.dispose();
    if (this._texture) this._texture.dispose();
    if (this._aerial) {
      this._aerial.u_aerialFraction.value.dispose();
      this._aerial.u_aerialDepth.value.dispose();
    }
    if (this._cache) {
      if (this._cache.target) this._cache.target.dispose();
      this._cache.mesh.geometry.dispose();
      this._cache.fill.dispose();
    }
    if (this._gpu) {
      const g = this._gpu;
      g.termTexture.dispose();
      g.columnTexture.dispose();
      g.weights.dispose();
      g.target.dispose();
      g.quad.geometry.dispose();
      g.quad.material.dispose();
    }
  }
}
