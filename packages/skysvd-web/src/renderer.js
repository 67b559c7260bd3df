// renderer.js — a WebGL2 sky renderer on the shaders of shaders/ (shaders.generated.js).
//
//   const sky = new SkyRenderer(gl);       // any WebGL2 context
//   sky.setModel(model);                   // a SkyModel from loadModel()
//   sky.render({ altitude_m: 1000, sun_elevation_deg: 20, sun_azimuth_deg: 135,
//                yaw_deg: 150, pitch_deg: 5, fov_deg: 70, exposure: 'auto' });
//
// Pass 1 (reconstruct.frag.glsl) writes the sky map at the viewpoint into a float texture of
// columns x rows (relative azimuth x elevation): column_scale * f(sum_k s_g,k t_g,k) over the
// terms of the row's factor group g, t_g,k in layer k of an RGBA32F TEXTURE_2D_ARRAY (each
// group in its own rows), s_g,k interpolated on the CPU into a small RGBA32F texture, one row
// per sky-map row (layouts: shaders/README.md). Pass 2
// (sky.frag.glsl) draws the sky through a camera: direction -> sky-map coordinates (the
// model's inverse mappings), bilinear lookup by exact texel fetches, x row_scale, the
// limb-darkened sun disc above the horizon, exposure, 1 - e^-x, sRGB. Pass 1 runs only when
// the altitude or sun elevation changes. The reconstructed texture, its uniforms and the GLSL
// libraries are public so another renderer (a three.js ShaderMaterial, say) can draw with them.
//
// Two ways to draw pass 2 (option `path`, default 'exact'):
//   'exact'       — the above for every pixel (what the conformance tests check);
//   'display-map' — pass 1b (display_map.frag.glsl) draws the displayed sky (exposure, tone
//                   curve, sRGB: the exact pass's values) into a small 8-bit map over (relative
//                   azimuth, elevation) when the viewpoint or the exposure changes; pass 2
//                   (sky_fast.frag.glsl) is then a ray and one filtered fetch per pixel, and the
//                   exact pass redraws only a small rectangle around the sun's disc
//                   (sun_quad.vert.glsl). Perspective only: equirectangular frames take 'exact'.
//                   The cost of a plain texture sky; within a code or two of 'exact'
//                   (tests/browser/display_map.test.mjs).

import * as SH from './shaders.generated.js';
import { exposureFromEv100 } from './display.js';
import { spaceUniform } from './aerial.js';

const DEG = Math.PI / 180;

/** A WebGL problem the renderer cannot work around (the message says what is missing). */
export class RendererError extends Error {
  constructor(message) {
    super(message);
    this.name = 'RendererError';
  }
}

/** `source` with `#define NAME VALUE` lines after its #version line. */
export function withDefines(source, defines) {
  const lines = Object.entries(defines).map(([k, v]) => `#define ${k} ${v}\n`).join('');
  const end = source.indexOf('\n') + 1;
  return source.slice(0, end) + lines + source.slice(end);
}

/**
 * Camera axes in the world frame (render/mod.rs `basis`): forward at (yaw, pitch), right at
 * bearing yaw + 90 deg on the horizon, up = right x forward.
 */
export function cameraBasis(yaw_deg, pitch_deg) {
  const y = yaw_deg * DEG;
  const p = pitch_deg * DEG;
  const [sy, cy, sp, cp] = [Math.sin(y), Math.cos(y), Math.sin(p), Math.cos(p)];
  return { forward: [cp * sy, cp * cy, sp], right: [cy, -sy, 0], up: [-sp * sy, -sp * cy, cp] };
}

function compile(gl, type, source, label) {
  const shader = gl.createShader(type);
  gl.shaderSource(shader, source);
  gl.compileShader(shader);
  if (!gl.getShaderParameter(shader, gl.COMPILE_STATUS) && !gl.isContextLost()) {
    const log = gl.getShaderInfoLog(shader);
    gl.deleteShader(shader);
    throw new RendererError(`shader "${label}" failed to compile: ${log}`);
  }
  return shader;
}

/** A linked program with cached uniform locations; set(name, value) infers the type. */
export class Program {
  constructor(gl, vertex, fragment, label) {
    this.gl = gl;
    const vs = compile(gl, gl.VERTEX_SHADER, vertex, `${label} (vertex)`);
    const fs = compile(gl, gl.FRAGMENT_SHADER, fragment, label);
    const p = gl.createProgram();
    gl.attachShader(p, vs);
    gl.attachShader(p, fs);
    gl.linkProgram(p);
    if (!gl.getProgramParameter(p, gl.LINK_STATUS) && !gl.isContextLost()) {
      throw new RendererError(`program "${label}" failed to link: ${gl.getProgramInfoLog(p)}`);
    }
    gl.deleteShader(vs);
    gl.deleteShader(fs);
    this.program = p;
    this.locations = new Map();
    this.types = new Map();
    const n = gl.getProgramParameter(p, gl.ACTIVE_UNIFORMS) || 0;
    for (let i = 0; i < n; i++) {
      const info = gl.getActiveUniform(p, i);
      this.types.set(info.name.replace(/\[0\]$/, ''), info.type);
    }
  }
  use() {
    this.gl.useProgram(this.program);
    return this;
  }
  location(name) {
    if (!this.locations.has(name)) this.locations.set(name, this.gl.getUniformLocation(this.program, name));
    return this.locations.get(name);
  }
  /** Sets a uniform by its declared type (numbers, arrays, or {texture, target, unit} for samplers). */
  set(name, value) {
    const gl = this.gl;
    const loc = this.location(name);
    const type = this.types.get(name);
    if (loc === null || type === undefined) return this;
    switch (type) {
      case gl.FLOAT: gl.uniform1f(loc, value); break;
      case gl.FLOAT_VEC2: gl.uniform2fv(loc, value); break;
      case gl.FLOAT_VEC3: gl.uniform3fv(loc, value); break;
      case gl.FLOAT_VEC4: gl.uniform4fv(loc, value); break;
      case gl.FLOAT_MAT3: gl.uniformMatrix3fv(loc, false, value); break;
      case gl.INT: gl.uniform1i(loc, value); break;
      case gl.UNSIGNED_INT: gl.uniform1ui(loc, value); break;
      case gl.UNSIGNED_INT_VEC2: gl.uniform2uiv(loc, value); break;
      default:
        // samplers
        gl.activeTexture(gl.TEXTURE0 + value.unit);
        gl.bindTexture(value.target, value.texture);
        gl.uniform1i(loc, value.unit);
    }
    return this;
  }
  setAll(uniforms) {
    for (const [k, v] of Object.entries(uniforms)) this.set(k, v);
    return this;
  }
}

function texture2D(gl, internal, w, h, format, type, data) {
  const t = gl.createTexture();
  gl.bindTexture(gl.TEXTURE_2D, t);
  gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
  gl.texImage2D(gl.TEXTURE_2D, 0, internal, w, h, 0, format, type, data);
  for (const p of [gl.TEXTURE_MIN_FILTER, gl.TEXTURE_MAG_FILTER]) gl.texParameteri(gl.TEXTURE_2D, p, gl.NEAREST);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
  return t;
}

/** RGB [n][3] -> RGBA [n][4] with alpha 0 (RGB float textures are not renderable or usable everywhere). */
function rgba(rgb) {
  const n = rgb.length / 3;
  const out = new Float32Array(4 * n);
  for (let i = 0; i < n; i++) {
    out[4 * i] = rgb[3 * i];
    out[4 * i + 1] = rgb[3 * i + 1];
    out[4 * i + 2] = rgb[3 * i + 2];
  }
  return out;
}

/**
 * The texels of skysvd_aerial.glsl for a viewpoint (model.aerialVolume: the runtime's
 * reconstruction, on the CPU): {volume, fraction: RGBA [row][column][node][f, slope] (texel
 * x = 2 (column * nodes + node), y = row: the XYZ fractions, the row's view-ray length in m in
 * alpha; x + 1: their monotone-cubic slopes), fractionSize [w, h],
 * fractionNodes, depth: RGBA [transmittance row][node][τ, slope]
 * (texel x = 2 node: the XYZ optical depths, the row's view-ray length in m in alpha; x =
 * 2 node + 1: their monotone-cubic slopes), depthSize, geometry: u_aerialGeometry [r,
 * r^2 - bottom^2, top^2 - r^2] (m, m^2; the differences formed exactly, not by subtracting
 * squares), rows: u_aerialRows [ρ, H, top - r, r - bottom] (m), xyzToRgb: u_aerialXyzToRgb (A,
 * column-major)}.
 */
export function aerialTexels(model, altitude_m, sun_elevation_deg) {
  const volume = model.aerialVolume(altitude_m, sun_elevation_deg);
  const rows = volume.rowLength_m.length;
  const nodes = volume.axes.distanceCount;
  const tr = volume.transmittance;
  const [tRows, tNodes] = [tr.axes.rowCount, tr.axes.distanceCount];
  const depth = valueSlopeTexels(tr.depth, tr.slope, tr.rowLength_m, tNodes);
  const perRow = volume.axes.azimuthCount * nodes;
  const fraction = valueSlopeTexels(volume.fraction, volume.slope, volume.rowLength_m, perRow);
  const { bottom_radius_m: bottom, top_radius_m: top } = model.info;
  const h = volume.altitude_m;
  const r = bottom + h;
  return {
    volume,
    fraction,
    fractionSize: [2 * perRow, rows],
    fractionNodes: nodes,
    depth,
    depthSize: [2 * tNodes, tRows],
    geometry: [r, h * (2 * bottom + h), (top - r) * (top + r)],
    rows: [tr.geometry.rho, tr.geometry.bigH, top - r, h],
    xyzToRgb: [0, 1, 2].flatMap((k) => tr.xyzToRgb.map((row) => row[k])),
  };
}

/**
 * RGBA texel pairs of values and slopes ([row][i][3] each, perRow entries a row): texel 2 i of
 * row j holds entry i's value and the row's length (alpha), texel 2 i + 1 its slope.
 */
function valueSlopeTexels(values, slopes, rowLength_m, perRow) {
  const n = values.length / 3;
  const out = new Float32Array(8 * n);
  for (let e = 0; e < n; e++) {
    const [o, k] = [8 * e, 3 * e];
    out[o] = values[k];
    out[o + 1] = values[k + 1];
    out[o + 2] = values[k + 2];
    out[o + 3] = rowLength_m[Math.floor(e / perRow)];
    out[o + 4] = slopes[k];
    out[o + 5] = slopes[k + 1];
    out[o + 6] = slopes[k + 2];
  }
  return out;
}

/**
 * Whether a GPU can hold pass 1's textures of `data` (model.gpuData()): u_terms' layers (one a
 * term of the largest group; WebGL2 guarantees 256) and the sky map and u_s within the texture
 * size (2048 guaranteed). Returns the limits {layers, size}; a RendererError naming what is
 * too large otherwise.
 */
export function checkReconstructionLimits(gl, data) {
  const limits = { layers: gl.getParameter(gl.MAX_ARRAY_TEXTURE_LAYERS), size: gl.getParameter(gl.MAX_TEXTURE_SIZE) };
  const { groups, layers, termVectors, axes } = data;
  if (layers > limits.layers) {
    const largest = Math.max(...groups.map((g) => g.terms));
    const which = groups.length > 1 ? `its largest factor group has ${largest} terms` : `the model has ${largest} terms`;
    throw new RendererError(`${which}, ${layers} texture layers (one a term, 4 at a time), but this GPU allows only ${limits.layers}: compress with fewer terms per group`);
  }
  const [Z, E] = [axes.azimuthCount, axes.elevationCount];
  if (Math.max(Z, E, termVectors) > limits.size) throw new RendererError(`sky map ${Z}x${E} (${termVectors} term vectors) exceeds the GPU's texture size limit ${limits.size}`);
  return limits;
}

/** The ways of drawing pass 2 (see the top of this file). */
export const RENDER_PATHS = Object.freeze(['exact', 'display-map']);

/**
 * Distance layers of the aerial-perspective cache by default (its directions are the model's
 * aerial grid's: the cache's texels then lie on the fraction's own rows and columns).
 */
export const AERIAL_CACHE_LAYERS = 16;

/**
 * The cache's texels [azimuths, elevations, distance layers]: `size`, or by default (null) the
 * model's aerial directions and AERIAL_CACHE_LAYERS; a RendererError naming `what` when it is
 * not three integers 2..256 (the sides WebGL2 guarantees for 3-D textures).
 */
export function aerialCacheSize(model, size, what) {
  const a = model.info.aerial;
  const grid = size === null || size === undefined ? [a.azimuth_count, a.elevation_count, AERIAL_CACHE_LAYERS] : size;
  if (!(Array.isArray(grid) && grid.length === 3 && grid.every((n) => Number.isInteger(n) && n >= 2 && n <= 256))) {
    throw new RendererError(`${what}: size must be [azimuths, elevations, distances], integers 2..256, got ${JSON.stringify(size)}`);
  }
  return grid;
}

/** The divisor the cache stores the in-scatter with: the viewpoint's row scale, else 1. */
export function aerialCacheScale(rowScale) {
  return rowScale > 0 && Number.isFinite(rowScale) ? rowScale : 1;
}

function checkPath(path) {
  if (!RENDER_PATHS.includes(path)) throw new RendererError(`path must be one of ${RENDER_PATHS.map((p) => `'${p}'`).join(', ')}, got ${JSON.stringify(path)}`);
  return path;
}

/**
 * Display-map size [columns, rows] for a sky map of Z columns x E rows: 2 display columns per
 * sky-map column in the same azimuth mapping (the sky map's knots are display texels), and 4
 * rows per sky-map row on each side of the horizon, at least 128 a side (the rows crowd at the
 * horizon, where the sky changes fastest); within the texture size limit. 127 x 256 on the
 * 64 x 64 default model. Measured against the exact path (tests/browser/display_map.test.mjs,
 * 480 x 270): 1 column per sky-map column gives the same errors; 64 rows a side up to 6 codes
 * (128: 4) on the thin horizon line of the 32 x 32 test model at a low sun.
 */
export function displayMapSize(Z, E, maxSize = 4096) {
  const cols = Math.min(2 * (Z - 1) + 1, maxSize);
  const half = Math.min(Math.max(128, 4 * Math.ceil(E / 2)), Math.floor(maxSize / 2));
  return [cols, 2 * half];
}

export class SkyRenderer {
  /**
   * @param {WebGL2RenderingContext} gl any WebGL2 context (canvas or offscreen).
   * Needs float render targets: EXT_color_buffer_float (RGBA32F), else
   * EXT_color_buffer_half_float (RGBA16F).
   * @param {object} [options] {path: 'exact' (default) | 'display-map' (see the top of this
   *   file), displayMapSize: [columns, rows] (rows even; default displayMapSize() of the model)}.
   */
  constructor(gl, options = {}) {
    if (!gl || typeof gl.texImage3D !== 'function') throw new RendererError('SkyRenderer needs a WebGL2 context');
    this.gl = gl;
    this._path = checkPath(options.path === undefined ? 'exact' : options.path);
    if (options.displayMapSize !== undefined) {
      const [w, h] = options.displayMapSize;
      if (!(Number.isInteger(w) && Number.isInteger(h) && w >= 2 && h >= 4 && h % 2 === 0)) {
        throw new RendererError(`displayMapSize must be [columns >= 2, rows >= 4 and even], got ${JSON.stringify(options.displayMapSize)}`);
      }
    }
    this._displayMapOption = options.displayMapSize;
    this.fast = null;
    this.displayMap = null;
    const full = gl.getExtension('EXT_color_buffer_float');
    const half = gl.getExtension('EXT_color_buffer_half_float');
    const formats = [];
    if (full) formats.push({ internal: gl.RGBA32F, type: gl.FLOAT, name: 'RGBA32F' });
    if (full || half) formats.push({ internal: gl.RGBA16F, type: gl.HALF_FLOAT, name: 'RGBA16F' });
    this.target = formats.find((f) => this._renderable(f)) || null;
    if (!this.target) {
      throw new RendererError('this WebGL2 implementation cannot render to floating-point textures (EXT_color_buffer_float / EXT_color_buffer_half_float missing), which the sky map needs');
    }
    this.vao = gl.createVertexArray();
    this.skyProgram = new Program(gl, SH.FULLSCREEN_VERT, SH.SKY_FRAG, 'sky');
    this.probeProgram = null;
    this.aerialProbeProgram = null;
    this.aerialCacheProgram = null;
    this.aerialCacheProbeProgram = null;
    this.model = null;
    this.key = null;
    this.view = null;
  }

  /** How render() draws pass 2: 'exact' or 'display-map' (a frame's `path` overrides it). */
  get path() {
    return this._path;
  }

  set path(value) {
    this._path = checkPath(value);
  }

  /** 'RGBA32F' or 'RGBA16F': the format of the reconstructed sky map. */
  get targetFormat() {
    return this.target.name;
  }

  _renderable(format) {
    const gl = this.gl;
    const t = texture2D(gl, format.internal, 4, 4, gl.RGBA, format.type, null);
    const fb = gl.createFramebuffer();
    const prev = gl.getParameter(gl.FRAMEBUFFER_BINDING);
    gl.bindFramebuffer(gl.FRAMEBUFFER, fb);
    gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, t, 0);
    const ok = gl.checkFramebufferStatus(gl.FRAMEBUFFER) === gl.FRAMEBUFFER_COMPLETE;
    gl.bindFramebuffer(gl.FRAMEBUFFER, prev);
    gl.deleteFramebuffer(fb);
    gl.deleteTexture(t);
    return ok;
  }

  _targetTexture(w, h, format) {
    const gl = this.gl;
    const texture = texture2D(gl, format.internal, w, h, gl.RGBA, format.type, null);
    const framebuffer = gl.createFramebuffer();
    const prev = gl.getParameter(gl.FRAMEBUFFER_BINDING);
    gl.bindFramebuffer(gl.FRAMEBUFFER, framebuffer);
    gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, texture, 0);
    const status = gl.checkFramebufferStatus(gl.FRAMEBUFFER);
    gl.bindFramebuffer(gl.FRAMEBUFFER, prev);
    if (status !== gl.FRAMEBUFFER_COMPLETE) throw new RendererError(`${format.name} render target ${w}x${h} is incomplete (0x${status.toString(16)})`);
    return { texture, framebuffer, w, h };
  }

  /**
   * Uploads a SkyModel (model.gpuData()): u_terms, an RGBA32F TEXTURE_2D_ARRAY of max_g L_g
   * layers (rounded up to 4), the column scale as RGBA32F and u_s (termVectors x rows). A
   * RendererError when the GPU's limits are too small: the layers (WebGL2 guarantees 256, so
   * 256 terms in the largest group) or the texture size (2048: sky maps up to 2048 a side).
   */
  setModel(model) {
    const gl = this.gl;
    const data = model.gpuData();
    const { layers, termVectors, t, columnScale, transformCode, axes } = data;
    const Z = axes.azimuthCount;
    const E = axes.elevationCount;
    const limits = checkReconstructionLimits(gl, data);
    this.disposeModel();
    const program = new Program(gl, SH.FULLSCREEN_VERT, withDefines(SH.RECONSTRUCT_FRAG, { SKYSVD_TERM_VECTORS: termVectors }), 'reconstruct');
    const terms3d = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, terms3d);
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
    gl.texImage3D(gl.TEXTURE_2D_ARRAY, 0, gl.RGBA32F, Z, E, layers, 0, gl.RGBA, gl.FLOAT, t);
    for (const p of [gl.TEXTURE_MIN_FILTER, gl.TEXTURE_MAG_FILTER]) gl.texParameteri(gl.TEXTURE_2D_ARRAY, p, gl.NEAREST);
    const weights = data.termWeights(new Float32Array(model.info.terms));
    this.gpu = {
      program,
      transformCode,
      termWeights: data.termWeights,
      terms: terms3d,
      columnScale: texture2D(gl, gl.RGBA32F, Z, E, gl.RGBA, gl.FLOAT, rgba(columnScale)),
      skyMap: this._targetTexture(Z, E, this.target),
      s: { texture: texture2D(gl, gl.RGBA32F, termVectors, E, gl.RGBA, gl.FLOAT, weights), data: weights, w: termVectors, h: E },
      aerial: model.info.aerial && this._aerialTextures(model.info.aerial, limits.size),
    };
    this.model = model;
    this.axes = axes;
    this.key = null;
    const err = gl.getError();
    if (err !== gl.NO_ERROR && !gl.isContextLost()) throw new RendererError(`WebGL error 0x${err.toString(16)} while uploading the model`);
  }

  disposeModel() {
    const gl = this.gl;
    this._disposeDisplayMap();
    if (!this.gpu) return;
    gl.deleteProgram(this.gpu.program.program);
    gl.deleteTexture(this.gpu.terms);
    gl.deleteTexture(this.gpu.columnScale);
    gl.deleteTexture(this.gpu.s.texture);
    gl.deleteTexture(this.gpu.skyMap.texture);
    gl.deleteFramebuffer(this.gpu.skyMap.framebuffer);
    if (this.gpu.aerial) {
      gl.deleteTexture(this.gpu.aerial.fraction);
      gl.deleteTexture(this.gpu.aerial.depth);
    }
    this._disposeAerialCache();
    this.gpu = null;
    this.model = null;
    this.key = null;
  }

  dispose() {
    this.disposeModel();
    const gl = this.gl;
    gl.deleteProgram(this.skyProgram.program);
    if (this.probeProgram) gl.deleteProgram(this.probeProgram.program);
    if (this.aerialProbeProgram) gl.deleteProgram(this.aerialProbeProgram.program);
    if (this.aerialCacheProgram) gl.deleteProgram(this.aerialCacheProgram.program);
    if (this.aerialCacheProbeProgram) gl.deleteProgram(this.aerialCacheProbeProgram.program);
    if (this.fast) {
      gl.deleteProgram(this.fast.displayMapProgram.program);
      gl.deleteProgram(this.fast.skyProgram.program);
      gl.deleteProgram(this.fast.sunProgram.program);
      this.fast = null;
    }
    gl.deleteVertexArray(this.vao);
  }

  _disposeDisplayMap() {
    if (!this.displayMap) return;
    this.gl.deleteTexture(this.displayMap.texture);
    this.gl.deleteFramebuffer(this.displayMap.framebuffer);
    this.displayMap = null;
  }

  /**
   * The textures of skysvd_aerial.glsl for a model's aerial grid (RGBA32F, exact fetches):
   * fraction (2 x azimuth column x distance node: f and slope) x elevation row, optical depth
   * (2 x node: τ and slope) x transmittance row.
   */
  _aerialTextures(grid, maxSize) {
    const gl = this.gl;
    const { azimuth_count: nz, elevation_count: ne, distance_count: nd, transmittance_row_count: tr, transmittance_distance_count: tn } = grid;
    if (nz * nd > maxSize || ne > maxSize || 2 * tn > maxSize || tr > maxSize) throw new RendererError(`aerial grid ${nz}x${nd} x ${ne} (transmittance ${tn} x ${tr}) exceeds the GPU's texture size limit ${maxSize}`);
    return {
      fraction: texture2D(gl, gl.RGBA32F, 2 * nz * nd, ne, gl.RGBA, gl.FLOAT, null),
      depth: texture2D(gl, gl.RGBA32F, 2 * tn, tr, gl.RGBA, gl.FLOAT, null),
    };
  }

  /** The aerial volume of the viewpoint into the textures of skysvd_aerial.glsl (aerialTexels). */
  _updateAerial(altitude_m, sun_elevation_deg) {
    const gl = this.gl;
    const a = this.gpu.aerial;
    const t = aerialTexels(this.model, altitude_m, sun_elevation_deg);
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
    gl.bindTexture(gl.TEXTURE_2D, a.fraction);
    gl.texSubImage2D(gl.TEXTURE_2D, 0, 0, 0, t.fractionSize[0], t.fractionSize[1], gl.RGBA, gl.FLOAT, t.fraction);
    gl.bindTexture(gl.TEXTURE_2D, a.depth);
    gl.texSubImage2D(gl.TEXTURE_2D, 0, 0, 0, t.depthSize[0], t.depthSize[1], gl.RGBA, gl.FLOAT, t.depth);
    return { volume: t.volume, geometry: t.geometry, rows: t.rows, xyzToRgb: t.xyzToRgb, fractionNodes: t.fractionNodes };
  }

  /**
   * The uniforms of skysvd_aerial.glsl at the current viewpoint (after update() or render()),
   * samplers on texture units 2 and 3; null when the model has no aerial perspective. Use them
   * with frameUniforms()'s u_skyMap, u_rowScale and u_horizon (the in-scatter is a fraction of
   * the sky map's radiance).
   */
  aerialUniforms() {
    if (!this.view) throw new RendererError('no viewpoint yet: call update() or render() first');
    if (!this.gpu.aerial) return null;
    // Once per viewpoint, on first use (a sky without surfaces to fog needs none).
    if (!this.view.aerial) this.view.aerial = this._updateAerial(this.key.h, this.key.sun);
    const gl = this.gl;
    return {
      u_aerialFraction: { texture: this.gpu.aerial.fraction, target: gl.TEXTURE_2D, unit: 2 },
      u_aerialDepth: { texture: this.gpu.aerial.depth, target: gl.TEXTURE_2D, unit: 3 },
      u_aerialFractionNodes: this.view.aerial.fractionNodes,
      u_aerialGeometry: this.view.aerial.geometry,
      u_aerialRows: this.view.aerial.rows,
      u_aerialXyzToRgb: this.view.aerial.xyzToRgb,
    };
  }

  /**
   * The uniforms of skysvd_aerial_cache.glsl at the current viewpoint (after update() or
   * render()): the aerial perspective in front of a surface, skysvd_aerial_surface, cached in
   * two 3-D textures of `size` [relative azimuths, elevations, distance layers] texels (default
   * the model's aerial grid's directions and AERIAL_CACHE_LAYERS) out to `maxDistance_m` (the
   * scene's farthest surface; farther ones read its values), filled on the GPU once per
   * viewpoint, distance and size (aerial_cache.frag.glsl); samplers on texture units 4 and 5.
   * Needs frameUniforms()'s u_horizon beside them. A surface then costs two filtered fetches.
   * null when the model has no aerial perspective.
   */
  aerialCacheUniforms(maxDistance_m, size = null) {
    if (!(Number.isFinite(maxDistance_m) && maxDistance_m > 0)) throw new RendererError(`aerialCacheUniforms: maxDistance_m must be a positive number of metres, got ${maxDistance_m}`);
    const aerial = this.aerialUniforms();
    if (!aerial) return null;
    size = aerialCacheSize(this.model, size, 'aerialCacheUniforms');
    const gl = this.gl;
    const key = `${maxDistance_m} ${size.join('x')}`;
    let cache = this.gpu.aerialCache;
    if (!cache || cache.size.join('x') !== size.join('x')) {
      this._disposeAerialCache();
      cache = this.gpu.aerialCache = this._aerialCacheTextures(size);
    }
    const view = this.view;
    if (view.aerialCacheKey !== key || cache.view !== view) {
      const scale = aerialCacheScale(view.rowScale);
      this._fillAerialCache(cache, maxDistance_m, scale, aerial);
      cache.view = view;
      cache.scale = scale;
      view.aerialCacheKey = key;
    }
    return {
      u_aerialCacheInscatter: { texture: cache.inscatter, target: gl.TEXTURE_3D, unit: 4 },
      u_aerialCacheTransmittance: { texture: cache.transmittance, target: gl.TEXTURE_3D, unit: 5 },
      u_aerialCache: [maxDistance_m, cache.scale, 0, 0],
      u_aerialGeometry: aerial.u_aerialGeometry,
    };
  }

  /**
   * The cache's two 3-D textures (trilinear, clamped) and its framebuffer: RGBA32F where the
   * GPU filters it (OES_texture_float_linear, and the render targets are RGBA32F), else
   * RGBA16F (filterable everywhere; the in-scatter is stored divided by the row scale, O(1)).
   * A software rasteriser filters 32-bit texels faster than it converts half floats.
   */
  _aerialCacheTextures(size) {
    const gl = this.gl;
    const full = this.target.name === 'RGBA32F' && gl.getExtension('OES_texture_float_linear');
    const [internal, type] = full ? [gl.RGBA32F, gl.FLOAT] : [gl.RGBA16F, gl.HALF_FLOAT];
    const texture = () => {
      const t = gl.createTexture();
      gl.bindTexture(gl.TEXTURE_3D, t);
      gl.texImage3D(gl.TEXTURE_3D, 0, internal, size[0], size[1], size[2], 0, gl.RGBA, type, null);
      for (const p of [gl.TEXTURE_MIN_FILTER, gl.TEXTURE_MAG_FILTER]) gl.texParameteri(gl.TEXTURE_3D, p, gl.LINEAR);
      for (const p of [gl.TEXTURE_WRAP_S, gl.TEXTURE_WRAP_T, gl.TEXTURE_WRAP_R]) gl.texParameteri(gl.TEXTURE_3D, p, gl.CLAMP_TO_EDGE);
      return t;
    };
    if (!this.aerialCacheProgram) this.aerialCacheProgram = new Program(gl, SH.FULLSCREEN_VERT, SH.AERIAL_CACHE_FRAG, 'aerial cache');
    return { size: [...size], format: full ? 'RGBA32F' : 'RGBA16F', inscatter: texture(), transmittance: texture(), framebuffer: gl.createFramebuffer(), view: null, scale: 1 };
  }

  _disposeAerialCache() {
    const cache = this.gpu && this.gpu.aerialCache;
    if (!cache) return;
    this.gl.deleteTexture(cache.inscatter);
    this.gl.deleteTexture(cache.transmittance);
    this.gl.deleteFramebuffer(cache.framebuffer);
    this.gpu.aerialCache = null;
  }

  /** Draws every distance layer of the cache (aerial_cache.frag.glsl), the GL state restored. */
  _fillAerialCache(cache, maxDistance_m, scale, aerial) {
    const gl = this.gl;
    const [nz, ne, nd] = cache.size;
    const view = this.view;
    this._offscreenPass(cache.framebuffer, nz, ne, () => {
      gl.drawBuffers([gl.COLOR_ATTACHMENT0, gl.COLOR_ATTACHMENT1]);
      const program = this.aerialCacheProgram.use().setAll({
        u_skyMap: { texture: this.gpu.skyMap.texture, target: gl.TEXTURE_2D, unit: 0 },
        u_rowScale: view.rowScale,
        u_horizon: view.horizon_rad,
        u_space: view.space_rad,
        ...aerial,
        u_cacheGrid: [nz, ne, nd],
        u_aerialCache: [maxDistance_m, scale, 0, 0],
      });
      for (let k = 0; k < nd; k++) {
        gl.framebufferTextureLayer(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, cache.inscatter, 0, k);
        gl.framebufferTextureLayer(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT1, cache.transmittance, 0, k);
        if (k === 0) {
          const status = gl.checkFramebufferStatus(gl.FRAMEBUFFER);
          if (status !== gl.FRAMEBUFFER_COMPLETE) throw new RendererError(`the aerial-perspective cache (${cache.format} 3-D layers) is not renderable here (0x${status.toString(16)})`);
        }
        program.set('u_cacheLayer', k);
        gl.drawArrays(gl.TRIANGLES, 0, 3);
      }
    });
  }

  /**
   * Runs draw() into `framebuffer` (w x h) with scissor, blending and depth test off and the
   * full-screen triangle's vertex array bound, then restores the framebuffer, viewport and
   * those three states (also when draw() throws).
   */
  _offscreenPass(framebuffer, w, h, draw) {
    const gl = this.gl;
    const prev = {
      framebuffer: gl.getParameter(gl.FRAMEBUFFER_BINDING),
      viewport: gl.getParameter(gl.VIEWPORT),
      scissor: gl.isEnabled(gl.SCISSOR_TEST),
      blend: gl.isEnabled(gl.BLEND),
      depth: gl.isEnabled(gl.DEPTH_TEST),
    };
    gl.bindFramebuffer(gl.FRAMEBUFFER, framebuffer);
    gl.viewport(0, 0, w, h);
    gl.disable(gl.SCISSOR_TEST);
    gl.disable(gl.BLEND);
    gl.disable(gl.DEPTH_TEST);
    gl.bindVertexArray(this.vao);
    try {
      draw();
    } finally {
      gl.bindFramebuffer(gl.FRAMEBUFFER, prev.framebuffer);
      gl.viewport(prev.viewport[0], prev.viewport[1], prev.viewport[2], prev.viewport[3]);
      if (prev.scissor) gl.enable(gl.SCISSOR_TEST);
      if (prev.blend) gl.enable(gl.BLEND);
      if (prev.depth) gl.enable(gl.DEPTH_TEST);
    }
  }

  /** The reconstructed sky-map texture (columns x rows; radiance / rowScale), after update(). */
  get skyMapTexture() {
    return this.gpu ? this.gpu.skyMap.texture : null;
  }

  /** The display map of the 'display-map' path (columns x rows, sRGB, RGBA8), once drawn; else null. */
  get displayMapTexture() {
    return this.displayMap ? this.displayMap.texture : null;
  }

  /**
   * Pass 1 at a viewpoint, if it changed: interpolated s_g,k on the CPU (into u_s), the sum on the GPU.
   * Returns {altitude_m, sun_elevation_deg (both clamped to the model's axes), rowScale,
   * horizon_rad, l98()}: what the sky pass (or a ShaderMaterial) needs besides the texture.
   */
  update(altitude_m, sun_elevation_deg) {
    if (!this.model) throw new RendererError('no model: call setModel first');
    if (this.key && Object.is(this.key.h, altitude_m) && Object.is(this.key.sun, sun_elevation_deg)) return this.view;
    const gl = this.gl;
    const model = this.model;
    const c = model.coefficients(altitude_m, sun_elevation_deg);
    const g = this.gpu;
    g.termWeights(c.s, g.s.data);
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
    gl.bindTexture(gl.TEXTURE_2D, g.s.texture);
    gl.texSubImage2D(gl.TEXTURE_2D, 0, 0, 0, g.s.w, g.s.h, gl.RGBA, gl.FLOAT, g.s.data);
    this._offscreenPass(g.skyMap.framebuffer, g.skyMap.w, g.skyMap.h, () => {
      g.program.use().setAll({
        u_terms: { texture: g.terms, target: gl.TEXTURE_2D_ARRAY, unit: 0 },
        u_columnScale: { texture: g.columnScale, target: gl.TEXTURE_2D, unit: 1 },
        u_s: { texture: g.s.texture, target: gl.TEXTURE_2D, unit: 2 },
        u_transform: g.transformCode,
      });
      gl.drawArrays(gl.TRIANGLES, 0, 3);
    });
    let l98 = null;
    this.key = { h: altitude_m, sun: sun_elevation_deg };
    this.view = {
      altitude_m: c.altitude_m,
      sun_elevation_deg: c.sun_rad / DEG,
      rowScale: c.rowScale,
      horizon_rad: this.axes.horizon_rad(c.altitude_m),
      /** u_space: the elevation above which the view is space (rad, < 0), 0 inside the atmosphere. */
      space_rad: spaceUniform(this.axes.bottomRadius_m, model.info.top_radius_m, c.altitude_m),
      /** The aerial perspective of this viewpoint ({volume, geometry}), made by aerialUniforms(); else null. */
      aerial: null,
      /** The auto-exposure key of this map (CPU, the runtime's rule), computed once. */
      l98: () => (l98 === null ? (l98 = model.l98(altitude_m, sun_elevation_deg)) : l98),
    };
    return this.view;
  }

  /** The linear exposure multiplier of `exposure`: 'auto' (1 / L98), {ev100}, {scale} or a number. */
  exposureScale(exposure, view) {
    if (exposure === undefined || exposure === 'auto') return 1 / view.l98();
    if (typeof exposure === 'number') return exposure;
    if (exposure && Number.isFinite(exposure.ev100)) return exposureFromEv100(exposure.ev100);
    if (exposure && Number.isFinite(exposure.scale)) return exposure.scale;
    throw new RendererError(`exposure must be 'auto', {ev100}, {scale} or a number, got ${JSON.stringify(exposure)}`);
  }

  /**
   * The uniforms of the sky pass (sky.frag.glsl) for a frame, as {name: value}; samplers as
   * {texture, target, unit}. Runs pass 1 when needed. See render() for `frame`.
   */
  frameUniforms(frame) {
    const gl = this.gl;
    const view = this.update(frame.altitude_m, frame.sun_elevation_deg);
    const [x0, y0, w, h] = frame.viewport || [0, 0, gl.drawingBufferWidth, gl.drawingBufferHeight];
    const { forward, right, up } = cameraBasis(frame.yaw_deg || 0, frame.pitch_deg || 0);
    const tanHalf = Math.tan(((frame.fov_deg || 70) * DEG) / 2);
    const sunAz = (frame.sun_azimuth_deg || 0) * DEG;
    const sunEl = view.sun_elevation_deg * DEG;
    const info = this.model.info.sun;
    const sunRadiance = frame.sun === false ? [0, 0, 0] : this.model.sunRadiance(frame.altitude_m, frame.sun_elevation_deg);
    const exposure = this.exposureScale(frame.exposure, view);
    return {
      u_skyMap: { texture: this.gpu.skyMap.texture, target: gl.TEXTURE_2D, unit: 0 },
      u_rowScale: view.rowScale,
      u_horizon: view.horizon_rad,
      u_space: view.space_rad,
      u_viewport: [x0, y0, w, h],
      u_projection: frame.projection === 'equirect' ? 1 : 0,
      u_forward: forward,
      u_right: right,
      u_up: up,
      u_tanHalf: [tanHalf, (tanHalf * h) / w],
      u_yaw: (frame.yaw_deg || 0) * DEG,
      u_sunBearing: [Math.sin(sunAz), Math.cos(sunAz)],
      u_sunDirection: [Math.cos(sunEl) * Math.sin(sunAz), Math.cos(sunEl) * Math.cos(sunAz), Math.sin(sunEl)],
      u_sunRadiance: sunRadiance,
      u_sunAngularRadius: info.angular_radius_rad,
      u_sunLimbU: info.limb_darkening_u,
      u_exposure: exposure,
    };
  }

  /**
   * Draws the sky into `frame.framebuffer` (null: the canvas) over `frame.viewport`
   * ([x, y, w, h], default the drawing buffer). frame: {altitude_m, sun_elevation_deg,
   * sun_azimuth_deg, yaw_deg, pitch_deg, fov_deg (horizontal), projection ('perspective' |
   * 'equirect'), exposure ('auto' | {ev100} | {scale} | number), sun (false: no disc), path
   * ('exact' | 'display-map'; default this.path)}.
   * Returns {exposure (the multiplier used), rowScale, horizon_rad, l98()}.
   */
  render(frame) {
    const gl = this.gl;
    const path = frame.path === undefined ? this._path : checkPath(frame.path);
    const uniforms = this.frameUniforms(frame);
    if (path === 'display-map' && frame.projection !== 'equirect') {
      this._renderDisplayMapPath(frame, uniforms);
      return { ...this.view, exposure: uniforms.u_exposure };
    }
    const [x0, y0, w, h] = uniforms.u_viewport;
    gl.bindFramebuffer(gl.FRAMEBUFFER, frame.framebuffer || null);
    gl.viewport(x0, y0, w, h);
    gl.bindVertexArray(this.vao);
    this.skyProgram.use().setAll(uniforms);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
    return { ...this.view, exposure: uniforms.u_exposure };
  }

  /** The programs of the 'display-map' path, built on first use. */
  _fastPrograms() {
    if (!this.fast) {
      const gl = this.gl;
      this.fast = {
        displayMapProgram: new Program(gl, SH.FULLSCREEN_VERT, SH.DISPLAY_MAP_FRAG, 'display map'),
        skyProgram: new Program(gl, SH.FULLSCREEN_VERT, SH.SKY_FAST_FRAG, 'sky (display map)'),
        sunProgram: new Program(gl, SH.SUN_QUAD_VERT, SH.SKY_FRAG, 'sun disc (exact)'),
      };
    }
    return this.fast;
  }

  /** Uniforms of skysvd_display_map.glsl for the current map and viewpoint. */
  _displayMapUniforms() {
    const gl = this.gl;
    const { w, h } = this.displayMap;
    const th = Math.tan(this.view.horizon_rad / 2);
    return {
      u_displayMap: { texture: this.displayMap.texture, target: gl.TEXTURE_2D, unit: 1 },
      u_displayMapSize: [w, h, 1 / w, 1 / h],
      u_horizonT: [th, 1 / (1 - th), 1 / (1 + th)],
    };
  }

  /**
   * Pass 1b, when the viewpoint or the exposure changed: the displayed sky of the exact pass
   * (sRGB(1 - e^-(exposure radiance))) at each display-map texel's direction.
   */
  _updateDisplayMap(uniforms) {
    const gl = this.gl;
    if (!this.displayMap) {
      const [w, h] = this._displayMapOption || displayMapSize(this.axes.azimuthCount, this.axes.elevationCount, gl.getParameter(gl.MAX_TEXTURE_SIZE));
      this.displayMap = this._targetTexture(w, h, { internal: gl.RGBA8, type: gl.UNSIGNED_BYTE, name: 'RGBA8' });
      gl.bindTexture(gl.TEXTURE_2D, this.displayMap.texture);
      for (const p of [gl.TEXTURE_MIN_FILTER, gl.TEXTURE_MAG_FILTER]) gl.texParameteri(gl.TEXTURE_2D, p, gl.LINEAR);
      this.displayMap.key = null;
    }
    const dm = this.displayMap;
    if (dm.key && dm.key.view === this.view && Object.is(dm.key.exposure, uniforms.u_exposure)) return;
    const { u_displayMap, ...mapping } = this._displayMapUniforms();
    this._offscreenPass(dm.framebuffer, dm.w, dm.h, () => {
      this._fastPrograms().displayMapProgram.use().setAll({
        u_skyMap: uniforms.u_skyMap,
        u_rowScale: uniforms.u_rowScale,
        u_horizon: uniforms.u_horizon,
        u_space: uniforms.u_space,
        u_exposure: uniforms.u_exposure,
        ...mapping,
      });
      gl.drawArrays(gl.TRIANGLES, 0, 3);
    });
    dm.key = { view: this.view, exposure: uniforms.u_exposure };
  }

  /**
   * The rectangle [centre x, centre y, half width, half height] in normalised device
   * coordinates that holds every pixel within 1.25 disc radii of the sun's centre (2 pixels of
   * margin), or null when none of it is in the picture. A direction at angle b from the view
   * axis projects at tan b on the image plane, so a disc of angular radius r around a centre at
   * angle a spans at most tan(r) / cos^2(a + r) there.
   */
  sunQuad(uniforms) {
    const s = uniforms.u_sunDirection;
    if (!uniforms.u_sunRadiance.some((v) => v > 0)) return null;
    const dot = (a) => s[0] * a[0] + s[1] * a[1] + s[2] * a[2];
    const [cz, cx, cy] = [dot(uniforms.u_forward), dot(uniforms.u_right), dot(uniforms.u_up)];
    const [tx, ty] = uniforms.u_tanHalf;
    const [, , w, h] = uniforms.u_viewport;
    const r = 1.25 * uniforms.u_sunAngularRadius;
    const a = Math.acos(Math.max(-1, Math.min(1, cz)));
    if (a - r >= Math.PI / 2) return null; // behind the camera
    if (a + r >= 1.5) {
      // The disc reaches 86 deg off axis: in the picture only with an extreme field of view;
      // then the whole viewport.
      return Math.tan(Math.min(a - r, 1.5)) < Math.hypot(tx, ty) ? [0, 0, 1, 1] : null;
    }
    const extent = Math.tan(r) / Math.cos(a + r) ** 2;
    const quad = [cx / cz / tx, cy / cz / ty, extent / tx + 4 / w, extent / ty + 4 / h];
    if (Math.abs(quad[0]) - quad[2] > 1 || Math.abs(quad[1]) - quad[3] > 1) return null;
    return quad;
  }

  /** The 'display-map' path: pass 1b when needed, the fast pass, the exact pass at the sun. */
  _renderDisplayMapPath(frame, uniforms) {
    const gl = this.gl;
    const programs = this._fastPrograms();
    this._updateDisplayMap(uniforms);
    const [x0, y0, w, h] = uniforms.u_viewport;
    gl.bindFramebuffer(gl.FRAMEBUFFER, frame.framebuffer || null);
    gl.viewport(x0, y0, w, h);
    gl.bindVertexArray(this.vao);
    programs.skyProgram.use().setAll(uniforms).setAll(this._displayMapUniforms());
    gl.drawArrays(gl.TRIANGLES, 0, 3);
    const quad = this.sunQuad(uniforms);
    if (quad) {
      programs.sunProgram.use().setAll(uniforms).set('u_sunQuad', quad);
      gl.drawArrays(gl.TRIANGLES, 0, 6);
    }
  }

  /**
   * The GPU lookup (probe.frag.glsl) at directions [relative azimuth, elevation] in radians,
   * a flat array of pairs, at a viewpoint: Float32Array of [r, g, b] radiances. For tests and
   * queries; needs RGBA32F targets.
   */
  probe(altitude_m, sun_elevation_deg, directions_rad) {
    const gl = this.gl;
    if (this.target.name !== 'RGBA32F') throw new RendererError('probe needs RGBA32F render targets (EXT_color_buffer_float)');
    const view = this.update(altitude_m, sun_elevation_deg);
    if (!this.probeProgram) this.probeProgram = new Program(gl, SH.FULLSCREEN_VERT, SH.PROBE_FRAG, 'probe');
    const n = directions_rad.length / 2;
    const w = Math.min(n, 256);
    const h = Math.ceil(n / w);
    const input = new Float32Array(w * h * 4);
    for (let i = 0; i < n; i++) {
      input[4 * i] = directions_rad[2 * i];
      input[4 * i + 1] = directions_rad[2 * i + 1];
    }
    const dirs = texture2D(gl, gl.RGBA32F, w, h, gl.RGBA, gl.FLOAT, input);
    const out = this._targetTexture(w, h, this.target);
    gl.bindFramebuffer(gl.FRAMEBUFFER, out.framebuffer);
    gl.viewport(0, 0, w, h);
    gl.bindVertexArray(this.vao);
    this.probeProgram.use().setAll({
      u_skyMap: { texture: this.gpu.skyMap.texture, target: gl.TEXTURE_2D, unit: 0 },
      u_directions: { texture: dirs, target: gl.TEXTURE_2D, unit: 1 },
      u_rowScale: view.rowScale,
      u_horizon: view.horizon_rad,
      u_space: view.space_rad,
    });
    gl.drawArrays(gl.TRIANGLES, 0, 3);
    const px = new Float32Array(w * h * 4);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.FLOAT, px);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.deleteTexture(dirs);
    gl.deleteTexture(out.texture);
    gl.deleteFramebuffer(out.framebuffer);
    const rgb = new Float32Array(3 * n);
    for (let i = 0; i < n; i++) for (let c = 0; c < 3; c++) rgb[3 * i + c] = px[4 * i + c];
    return rgb;
  }

  /**
   * The GPU aerial perspective (aerial_probe.frag.glsl) at segments [relative azimuth rad,
   * elevation rad, distance m], a flat array of triples, at a viewpoint: {inscatter,
   * transmittance}, Float32Arrays of [r, g, b] per segment. With opts.cache {maxDistance_m,
   * size?}, read from the viewpoint's cache (aerialCacheUniforms: in front of a surface;
   * aerial_probe.frag.glsl with SKYSVD_AERIAL_PROBE_CACHE) instead. For tests and queries;
   * needs RGBA32F render targets and a model with an aerial perspective.
   */
  probeAerial(altitude_m, sun_elevation_deg, segments, opts = {}) {
    const gl = this.gl;
    if (this.target.name !== 'RGBA32F') throw new RendererError('probeAerial needs RGBA32F render targets (EXT_color_buffer_float)');
    const view = this.update(altitude_m, sun_elevation_deg);
    const aerial = this.aerialUniforms();
    if (!aerial) throw new RendererError('the model has no aerial perspective');
    const cache = opts.cache ? this.aerialCacheUniforms(opts.cache.maxDistance_m, opts.cache.size) : {};
    if (!this.aerialProbeProgram) this.aerialProbeProgram = new Program(gl, SH.FULLSCREEN_VERT, SH.AERIAL_PROBE_FRAG, 'aerial probe');
    if (opts.cache && !this.aerialCacheProbeProgram) this.aerialCacheProbeProgram = new Program(gl, SH.FULLSCREEN_VERT, withDefines(SH.AERIAL_PROBE_FRAG, { SKYSVD_AERIAL_PROBE_CACHE: 1 }), 'aerial cache probe');
    const n = segments.length / 3;
    const w = Math.min(n, 256);
    const h = Math.ceil(n / w);
    const input = new Float32Array(w * h * 4);
    for (let i = 0; i < n; i++) input.set([segments[3 * i], segments[3 * i + 1], segments[3 * i + 2]], 4 * i);
    const inputs = texture2D(gl, gl.RGBA32F, w, h, gl.RGBA, gl.FLOAT, input);
    const out = this._targetTexture(w, h, this.target);
    gl.bindFramebuffer(gl.FRAMEBUFFER, out.framebuffer);
    gl.viewport(0, 0, w, h);
    gl.bindVertexArray(this.vao);
    const program = (opts.cache ? this.aerialCacheProbeProgram : this.aerialProbeProgram).use().setAll({
      u_skyMap: { texture: this.gpu.skyMap.texture, target: gl.TEXTURE_2D, unit: 0 },
      u_segments: { texture: inputs, target: gl.TEXTURE_2D, unit: 1 },
      u_rowScale: view.rowScale,
      u_horizon: view.horizon_rad,
      u_space: view.space_rad,
      ...aerial,
      ...cache,
    });
    const read = (output) => {
      program.set('u_output', output);
      gl.drawArrays(gl.TRIANGLES, 0, 3);
      const px = new Float32Array(w * h * 4);
      gl.readPixels(0, 0, w, h, gl.RGBA, gl.FLOAT, px);
      const rgb = new Float32Array(3 * n);
      for (let i = 0; i < n; i++) for (let c = 0; c < 3; c++) rgb[3 * i + c] = px[4 * i + c];
      return rgb;
    };
    const result = { inscatter: read(0), transmittance: read(1) };
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.deleteTexture(inputs);
    gl.deleteTexture(out.texture);
    gl.deleteFramebuffer(out.framebuffer);
    return result;
  }

  /**
   * Reads the reconstructed map back: {rows, cols, rowScale, texels: Float32Array
   * [row][col][rgba] as stored (radiance / rowScale)}.
   */
  readSkyMap(altitude_m, sun_elevation_deg) {
    const gl = this.gl;
    const view = this.update(altitude_m, sun_elevation_deg);
    const { w, h, framebuffer } = this.gpu.skyMap;
    const prev = gl.getParameter(gl.FRAMEBUFFER_BINDING);
    gl.bindFramebuffer(gl.FRAMEBUFFER, framebuffer);
    const texels = new Float32Array(w * h * 4);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.FLOAT, texels);
    gl.bindFramebuffer(gl.FRAMEBUFFER, prev);
    return { rows: h, cols: w, rowScale: view.rowScale, texels };
  }
}
