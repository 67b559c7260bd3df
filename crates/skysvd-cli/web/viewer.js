// viewer.js — the viewer's frame: the skysvd-web package's SkyRenderer (the model's sky, sun
// disc, exposure and display; its aerial perspective: shaders/*.glsl) plus what only the viewer
// draws — the terrain (a procedural heightfield lit and seen through the air by the model), the
// ray-marched comparison sky (after Hillaire 2020), the static-texture benchmark floor and the
// split-screen divider (shaders/viewer/*.glsl) — GPU timer queries and read-back for the test API.
import { SkyRenderer, RendererError } from './skysvd-web/src/index.js';
import { Program, cameraBasis, withDefines } from './skysvd-web/src/renderer.js';
import { FULLSCREEN_VERT } from './skysvd-web/src/shaders.generated.js';
import * as VS from './viewer-shaders.generated.js';

const DEG = Math.PI / 180;

export { RendererError };

/** A WebGL2 context for the viewer's canvas, or null. */
export function createContext(canvas) {
  try {
    return canvas.getContext('webgl2', {
      alpha: false,
      antialias: false,
      depth: true,
      stencil: false,
      premultipliedAlpha: false,
      preserveDrawingBuffer: false,
      powerPreference: 'high-performance',
    });
  } catch (e) {
    return null;
  }
}

function texture(gl, internal, w, h, format, type, data, filter, wrap) {
  const t = gl.createTexture();
  gl.bindTexture(gl.TEXTURE_2D, t);
  gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
  gl.texImage2D(gl.TEXTURE_2D, 0, internal, w, h, 0, format, type, data);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, filter);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, filter);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, wrap);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, wrap);
  return t;
}

function target(gl, w, h, internal, type, filter) {
  const tex = texture(gl, internal, w, h, gl.RGBA, type, null, filter, gl.CLAMP_TO_EDGE);
  const fb = gl.createFramebuffer();
  gl.bindFramebuffer(gl.FRAMEBUFFER, fb);
  gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, tex, 0);
  const st = gl.checkFramebufferStatus(gl.FRAMEBUFFER);
  gl.bindFramebuffer(gl.FRAMEBUFFER, null);
  if (st !== gl.FRAMEBUFFER_COMPLETE) throw new RendererError(`render target ${w}x${h} is incomplete (0x${st.toString(16)})`);
  return { tex, fb, w, h };
}

const sampler = (gl, tex, unit) => ({ texture: tex, target: gl.TEXTURE_2D, unit });

export class ViewerRenderer {
  constructor(canvas) {
    const gl = createContext(canvas);
    if (!gl) throw new RendererError('WebGL2 is not available in this browser, so the sky cannot be drawn. Try a current Chrome, Firefox or Safari with hardware acceleration enabled.');
    this.canvas = canvas;
    this.gl = gl;
    this.sky = new SkyRenderer(gl);
    this.vao = gl.createVertexArray();
    this.timerExt = gl.getExtension('EXT_disjoint_timer_query_webgl2');
    this.staticProg = new Program(gl, FULLSCREEN_VERT, VS.STATIC_FRAG, 'static');
    this.dividerProg = new Program(gl, FULLSCREEN_VERT, VS.DIVIDER_FRAG, 'divider');
    this.rayProg = null;
    this.staticMap = null;
    this.terrain = null; // built on first use (the heightfield takes a pass over 1024 x 1024 texels)
    this.pendingQueries = [];
    this.gpuMs = null;
    this.model = null;
  }

  /** Format of the reconstructed sky map. */
  get targetFormat() {
    return { name: this.sky.targetFormat };
  }

  setModel(model) {
    this.sky.setModel(model);
    this.model = model;
    this.staticMap = null;
    if (this.terrain) this.terrain.lightKey = null;
  }

  /** The terrain (heightfield, mesh, programs), built on first use. */
  ensureTerrain() {
    if (!this.terrain) this.terrain = new Terrain(this.gl, this.vao, this.sky);
    return this.terrain;
  }

  /** The package's frame description of a viewer frame f. */
  _skyFrame(f, extra = {}) {
    return {
      altitude_m: f.altitude_m,
      sun_elevation_deg: f.sun_elevation_deg,
      sun_azimuth_deg: f.sun_azimuth_deg,
      yaw_deg: f.yaw_deg,
      pitch_deg: f.pitch_deg,
      fov_deg: f.fov_deg,
      exposure: { scale: f.exposureScale },
      viewport: [0, 0, f.width, f.height],
      ...extra,
    };
  }

  /** Camera and display uniforms of the comparison passes (shaders/viewer/camera.glsl). */
  _camera(f) {
    const { forward, right, up } = cameraBasis(f.yaw_deg, f.pitch_deg);
    const th = Math.tan((f.fov_deg * DEG) / 2);
    const se = f.sun_elevation_deg * DEG;
    const sa = f.sun_azimuth_deg * DEG;
    return {
      u_viewport: [0, 0, f.width, f.height],
      u_forward: forward,
      u_right: right,
      u_up: up,
      u_tanHalf: [th, (th * f.height) / f.width],
      u_sunDirection: [Math.cos(se) * Math.sin(sa), Math.cos(se) * Math.cos(sa), Math.sin(se)],
      u_altitude: f.altitude_m,
      u_exposure: f.exposureScale,
    };
  }

  /** Build the ray-marching LUTs and program on first use. */
  ensureRaymarch() {
    if (this.rayProg) return;
    const gl = this.gl;
    gl.bindVertexArray(this.vao);
    gl.disable(gl.SCISSOR_TEST);
    const fl = gl.getExtension('OES_texture_float_linear');
    const fmt = this.sky.targetFormat === 'RGBA32F' && fl ? [gl.RGBA32F, gl.FLOAT] : [gl.RGBA16F, gl.HALF_FLOAT];
    const trans = target(gl, 256, 64, fmt[0], fmt[1], gl.LINEAR);
    new Program(gl, FULLSCREEN_VERT, VS.TRANSMITTANCE_FRAG, 'transmittance LUT').use();
    gl.bindFramebuffer(gl.FRAMEBUFFER, trans.fb);
    gl.viewport(0, 0, 256, 64);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
    const ms = target(gl, 32, 32, fmt[0], fmt[1], gl.LINEAR);
    new Program(gl, FULLSCREEN_VERT, VS.MULTISCATTER_FRAG, 'multiple-scattering LUT').use().set('u_transLUT', sampler(gl, trans.tex, 0));
    gl.bindFramebuffer(gl.FRAMEBUFFER, ms.fb);
    gl.viewport(0, 0, 32, 32);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    this.transLUT = trans;
    this.msLUT = ms;
    this.rayProg = new Program(gl, FULLSCREEN_VERT, VS.RAYMARCH_FRAG, 'ray march');
  }

  _raymarch(f) {
    const gl = this.gl;
    this.ensureRaymarch();
    const info = this.model ? this.model.info.sun : null;
    gl.bindVertexArray(this.vao);
    this.rayProg.use().setAll({
      ...this._camera(f),
      u_transLUT: sampler(gl, this.transLUT.tex, 0),
      u_msLUT: sampler(gl, this.msLUT.tex, 1),
      u_toa: info ? [...info.toa_irradiance_rgb] : [190, 190, 190],
      u_sunRadius: info ? info.angular_radius_rad : 0.004675,
      u_limbU: info ? info.limb_darkening_u : 0.6,
    });
    gl.drawArrays(gl.TRIANGLES, 0, 3);
  }

  /** Benchmark floor: one lookup per pixel into a static RGBA8 equirectangular sky. */
  _static(f) {
    const gl = this.gl;
    if (!this.staticMap) {
      this.staticMap = target(gl, 512, 256, gl.RGBA8, gl.UNSIGNED_BYTE, gl.LINEAR);
      const scissor = gl.isEnabled(gl.SCISSOR_TEST);
      gl.disable(gl.SCISSOR_TEST);
      this.sky.render(this._skyFrame(f, { projection: 'equirect', yaw_deg: 0, viewport: [0, 0, 512, 256], framebuffer: this.staticMap.fb }));
      gl.bindFramebuffer(gl.FRAMEBUFFER, null);
      gl.viewport(0, 0, f.width, f.height);
      if (scissor) gl.enable(gl.SCISSOR_TEST);
    }
    gl.bindVertexArray(this.vao);
    this.staticProg.use().setAll({ ...this._camera(f), u_staticTex: sampler(gl, this.staticMap.tex, 0) });
    gl.drawArrays(gl.TRIANGLES, 0, 3);
  }

  /** The SVD sky, then the terrain over it (f.terrain) with the model's aerial perspective. */
  _svd(f) {
    this.sky.render(this._skyFrame(f, { sun: true }));
    if (f.terrain) this.ensureTerrain().draw(f, this._skyFrame(f), this.model);
  }

  /**
   * Distance (m) from the eye to the terrain per pixel (0 where the sky shows), rows top to
   * bottom: the terrain pass of frame f with TERRAIN_DISTANCE into a float target.
   */
  readTerrainDistance(f) {
    const gl = this.gl;
    if (this.sky.targetFormat !== 'RGBA32F') throw new RendererError('reading distances needs RGBA32F render targets (EXT_color_buffer_float)');
    const { width: w, height: h } = f;
    const t = target(gl, w, h, gl.RGBA32F, gl.FLOAT, gl.NEAREST);
    const depth = gl.createRenderbuffer();
    gl.bindRenderbuffer(gl.RENDERBUFFER, depth);
    gl.renderbufferStorage(gl.RENDERBUFFER, gl.DEPTH_COMPONENT24, w, h);
    gl.bindFramebuffer(gl.FRAMEBUFFER, t.fb);
    gl.framebufferRenderbuffer(gl.FRAMEBUFFER, gl.DEPTH_ATTACHMENT, gl.RENDERBUFFER, depth);
    gl.viewport(0, 0, w, h);
    gl.clearColor(0, 0, 0, 0);
    gl.clear(gl.COLOR_BUFFER_BIT);
    this.sky.update(f.altitude_m, f.sun_elevation_deg);
    this.ensureTerrain().draw(f, this._skyFrame(f), this.model, { distance: true, framebuffer: t.fb });
    const px = new Float32Array(w * h * 4);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.FLOAT, px);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.deleteTexture(t.tex);
    gl.deleteFramebuffer(t.fb);
    gl.deleteRenderbuffer(depth);
    const out = new Float32Array(w * h);
    for (let r = 0; r < h; r++) for (let x = 0; x < w; x++) out[r * w + x] = px[4 * ((h - 1 - r) * w + x)];
    return out;
  }

  /**
   * Draw one frame into the canvas. f: {width, height, mode ('svd'|'raymarch'|'split'|'static'),
   * split, camera and sun state (degrees, horizontal fov), exposureScale, terrain, aerial
   * ('cache' | 'vertex' | 'pixel' | 'off'), cam_x, cam_y}. The terrain is drawn over the SVD sky only.
   */
  render(f) {
    const gl = this.gl;
    // LUTs first (before the timer query): building them changes framebuffer/viewport/scissor.
    if (f.mode === 'raymarch' || f.mode === 'split') this.ensureRaymarch();
    if (this.model) this.sky.update(f.altitude_m, f.sun_elevation_deg);
    let query = null;
    if (this.timerExt && f.timing !== false && this.pendingQueries.length < 4) {
      query = gl.createQuery();
      gl.beginQuery(this.timerExt.TIME_ELAPSED_EXT, query);
    }
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.viewport(0, 0, f.width, f.height);
    if (f.mode === 'split') {
      const xs = Math.round(f.width * f.split);
      gl.enable(gl.SCISSOR_TEST);
      gl.scissor(0, 0, xs, f.height);
      this._svd(f);
      gl.scissor(xs, 0, f.width - xs, f.height);
      this._raymarch(f);
      gl.scissor(Math.max(0, xs - 1), 0, 2, f.height);
      gl.bindVertexArray(this.vao);
      this.dividerProg.use();
      gl.drawArrays(gl.TRIANGLES, 0, 3);
      gl.disable(gl.SCISSOR_TEST);
    } else if (f.mode === 'raymarch') {
      this._raymarch(f);
    } else if (f.mode === 'static') {
      this._static(f);
    } else {
      this._svd(f);
    }
    if (query) {
      gl.endQuery(this.timerExt.TIME_ELAPSED_EXT);
      this.pendingQueries.push(query);
    }
    this._pollQueries();
  }

  _pollQueries() {
    const gl = this.gl;
    const ext = this.timerExt;
    if (!ext) return;
    const disjoint = gl.getParameter(ext.GPU_DISJOINT_EXT);
    while (this.pendingQueries.length) {
      const q = this.pendingQueries[0];
      if (!gl.getQueryParameter(q, gl.QUERY_RESULT_AVAILABLE)) break;
      const ns = gl.getQueryParameter(q, gl.QUERY_RESULT);
      if (!disjoint) this.gpuMs = ns / 1e6;
      gl.deleteQuery(q);
      this.pendingQueries.shift();
    }
  }

  /** Block until the GPU is done by reading back one pixel. */
  sync() {
    const gl = this.gl;
    const px = new Uint8Array(4);
    gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
    return px;
  }

  /** Read the default framebuffer (call right after render()). Rows top to bottom. */
  readPixels(x = 0, y = 0, w = this.canvas.width, h = this.canvas.height) {
    const gl = this.gl;
    const px = new Uint8Array(w * h * 4);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.readPixels(x, this.canvas.height - y - h, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
    const out = new Uint8Array(w * h * 4);
    for (let r = 0; r < h; r++) out.set(px.subarray((h - 1 - r) * w * 4, (h - r) * w * 4), r * w * 4);
    return out;
  }
}

// ---------------------------------------------------------------------------
// Terrain: a procedural heightfield as real geometry, drawn over the SVD sky with depth test.
//
// Heightfield: the CPU renderer's (crates/skysvd-runtime/src/render/terrain.rs, docs/
// rendering.md "Terrain"): ridged fractal value noise windowed to a disc around the terrain's
// centre, sampled on the same grid (four samples per wavelength of the finest octave over
// [-radius, radius]^2), generated once on the GPU (heightfield.frag.glsl, then the slopes by
// central differences: heightfield_slope.frag.glsl) into an RGBA16F texture with mipmaps;
// its bilinear interpolant is the surface. Beyond the grid the flat ground: the model's own.
//
// Mesh: CDLOD (Strugar 2009). A quadtree of square nodes over the grid, level L of size
// NODE_CELLS spacing 2^L (level 0: a vertex per sample), each drawn as one instance of a
// GRID x GRID grid (plus a skirt). The CPU picks, each frame, the nodes in the view frustum
// that hold some of the disc: a node of level L is refined into its four children while it
// comes closer than range(L - 1) = RANGE_FACTOR size(L - 1) to the eye (3-D distance to its
// box); within a node, the vertices morph onto the parent's grid over the last 35 % of
// range(L) (terrain.vert.glsl), so the mesh changes continuously as the eye moves. Nodes are
// fixed on the terrain (origins on multiples of their size): moving the eye never moves a
// vertex, except by the morph. Near the eye the terrain is kept below a ceiling (the eye is
// never inside a hill; terrain_surface.glsl).
//
// Lighting (per vertex; the light table u_light, per viewpoint): at the point's altitude and
// its own sun elevation (its zenith is the eye's tilted by its offset over R), the sun's
// irradiance from the model's sun transmittance rows and the sky's SH from the model's per-row
// table (aerial_sky_sh): SkyModel.surfaceLight, as the CPU renderer — or, for a model without
// an aerial perspective, the sky map's SH at the eye for every point, and no fog.

/** The CPU renderer's default terrain (terrain.rs `TerrainParams::default`, "the docs' terrain"). */
export const TERRAIN_PARAMS = Object.freeze({ seed: 7, octaves: 7, scale_m: 24e3, amplitude_m: 4000, base_altitude_m: 0, radius_m: 60e3 });
const GRID = 32;                  // cells per node side
const RANGE_FACTOR = 3;           // range(L) = 3 size(L): neighbouring nodes at most one level apart
const MORPH_START = 0.65;         // a node's vertices morph over [0.65, 1] range(L)
const CLEARANCE_SLOPE = 0.35;     // the terrain stays under a cone of this slope below the eye
const EYE_MIN_M = 2;              // the eye's height above a sea-level ground at altitude 0
const NEAR_M = 5;
const LIGHT_SUNS = 9;             // local sun elevations of the light table

/** The sampling grid of terrain.rs (`grid_spacing_m`, `grid_side`): {spacing_m, side, start_m}. */
function heightfieldGrid(p) {
  const spacing_m = p.scale_m / 2 ** (p.octaves - 1) / 4;
  return { spacing_m, side: Math.ceil((2 * p.radius_m) / spacing_m) + 1, start_m: -p.radius_m };
}

/** The uniforms of terrain_noise.glsl for terrain parameters p. */
const noiseUniforms = (p) => ({ u_terrainNoise: [p.scale_m, p.amplitude_m, p.base_altitude_m, p.radius_m], u_terrainSeed: [p.seed, p.octaves] });

/** Texture of the grid's (altitude m, da/dx, da/dy, ground cover): RGBA16F, mipmaps, clamped. */
function buildHeightfield(gl, vao, params, grid) {
  const n = grid.side;
  const limit = gl.getParameter(gl.MAX_TEXTURE_SIZE);
  if (n > limit) throw new RendererError(`the terrain's grid of ${n} x ${n} samples exceeds the GPU's texture size limit ${limit}`);
  const full = gl.getExtension('EXT_color_buffer_float');
  const heights = target(gl, n, n, full ? gl.RGBA32F : gl.RGBA16F, full ? gl.FLOAT : gl.HALF_FLOAT, gl.NEAREST);
  const out = target(gl, n, n, gl.RGBA16F, gl.HALF_FLOAT, gl.LINEAR);
  const prev = { viewport: gl.getParameter(gl.VIEWPORT), scissor: gl.isEnabled(gl.SCISSOR_TEST) };
  gl.disable(gl.SCISSOR_TEST);
  gl.viewport(0, 0, n, n);
  gl.bindVertexArray(vao);
  gl.bindFramebuffer(gl.FRAMEBUFFER, heights.fb);
  const pass1 = new Program(gl, FULLSCREEN_VERT, VS.HEIGHTFIELD_FRAG, 'heightfield').use().setAll({
    ...noiseUniforms(params),
    u_gridStart: [grid.start_m, grid.spacing_m],
  });
  gl.drawArrays(gl.TRIANGLES, 0, 3);
  gl.bindFramebuffer(gl.FRAMEBUFFER, out.fb);
  const pass2 = new Program(gl, FULLSCREEN_VERT, VS.HEIGHTFIELD_SLOPE_FRAG, 'heightfield slopes').use().setAll({
    u_heights: sampler(gl, heights.tex, 0),
    u_spacing_m: grid.spacing_m,
  });
  gl.drawArrays(gl.TRIANGLES, 0, 3);
  gl.bindFramebuffer(gl.FRAMEBUFFER, null);
  gl.viewport(prev.viewport[0], prev.viewport[1], prev.viewport[2], prev.viewport[3]);
  if (prev.scissor) gl.enable(gl.SCISSOR_TEST);
  gl.deleteProgram(pass1.program);
  gl.deleteProgram(pass2.program);
  gl.deleteTexture(heights.tex);
  gl.deleteFramebuffer(heights.fb);
  gl.deleteFramebuffer(out.fb);
  gl.bindTexture(gl.TEXTURE_2D, out.tex);
  gl.generateMipmap(gl.TEXTURE_2D);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.LINEAR_MIPMAP_LINEAR);
  return out.tex;
}

/** Grid vertices (i, j), i, j = -1 .. GRID + 1 (the outer ring is the skirt), and its triangles. */
function gridMesh() {
  const side = GRID + 3;
  const verts = new Float32Array(side * side * 2);
  for (let j = 0; j < side; j++) for (let i = 0; i < side; i++) verts.set([i - 1, j - 1], 2 * (j * side + i));
  const idx = new Uint16Array((side - 1) * (side - 1) * 6);
  let k = 0;
  for (let j = 0; j < side - 1; j++) {
    for (let i = 0; i < side - 1; i++) {
      const a = j * side + i;
      idx.set([a, a + 1, a + side, a + 1, a + side + 1, a + side], k);
      k += 6;
    }
  }
  return { verts, idx };
}

/** TERRAIN_AERIAL of terrain.{vert,frag}.glsl for each `aerial` setting of a frame. */
const AERIAL_VARIANTS = { off: 0, vertex: 1, pixel: 2, cache: 3 };

class Terrain {
  constructor(gl, vao, sky, params = TERRAIN_PARAMS) {
    this.gl = gl;
    this.vao = vao;
    this.sky = sky;
    this.params = params;
    this.grid = heightfieldGrid(params);
    this.heightfield = buildHeightfield(gl, vao, params, this.grid);
    // Node sizes: level 0 is GRID samples across; the top level covers the grid in 2 x 2 nodes.
    this.node0_m = GRID * this.grid.spacing_m;
    this.topLevel = Math.max(0, Math.ceil(Math.log2(params.radius_m / this.node0_m)));
    this.programs = new Map();
    const { verts, idx } = gridMesh();
    this.indexCount = idx.length;
    this.meshVao = gl.createVertexArray();
    gl.bindVertexArray(this.meshVao);
    gl.bindBuffer(gl.ARRAY_BUFFER, gl.createBuffer());
    gl.bufferData(gl.ARRAY_BUFFER, verts, gl.STATIC_DRAW);
    gl.enableVertexAttribArray(0);
    gl.vertexAttribPointer(0, 2, gl.FLOAT, false, 0, 0);
    this.instanceBuffer = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, this.instanceBuffer);
    for (const loc of [1, 2]) {
      gl.enableVertexAttribArray(loc);
      gl.vertexAttribPointer(loc, 4, gl.FLOAT, false, 32, 16 * (loc - 1));
      gl.vertexAttribDivisor(loc, 1);
    }
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, gl.createBuffer());
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, idx, gl.STATIC_DRAW);
    gl.bindVertexArray(vao);
    this.lightTexture = null;
    this.lightKey = null;
    /** Nodes drawn by the last frame (for the readout and tests). */
    this.nodes = 0;
    /** Why the aerial-perspective cache could not be made here (then per vertex), else null. */
    this.cacheError = null;
  }

  /** Size of the nodes of a level, m. */
  nodeSize(level) {
    return this.node0_m * 2 ** level;
  }

  /**
   * The aerial-perspective cache's uniforms out to far_m, or null on a GPU that cannot render
   * its 3-D layers (said once in the console; the terrain then takes the whole lookup per
   * vertex).
   */
  cacheUniforms(far_m) {
    if (this.cacheError) return null;
    try {
      return this.sky.aerialCacheUniforms(far_m);
    } catch (e) {
      if (!(e instanceof RendererError)) throw e;
      this.cacheError = e.message;
      console.warn(`skysvd viewer: ${e.message}; the aerial perspective is looked up per vertex instead`);
      return null;
    }
  }

  /** The program of one variant: aerial perspective per vertex from the 'cache', exactly per 'vertex' | 'pixel', 'off', or the distance output. */
  program(aerial, distance) {
    const key = distance ? 'distance' : aerial;
    if (!this.programs.has(key)) {
      const defines = { TERRAIN_AERIAL: AERIAL_VARIANTS[aerial], TERRAIN_DISTANCE: distance ? 1 : 0 };
      this.programs.set(key, new Program(this.gl, withDefines(VS.TERRAIN_VERT, defines), withDefines(VS.TERRAIN_FRAG, defines), `terrain (${key})`));
    }
    return this.programs.get(key);
  }

  /**
   * The local sun elevations the visible terrain can have: the eye's, tilted by at most the
   * farthest visible terrain's offset over R (terrain.rs `SurfaceLightTable::new`: the eye's
   * horizon on the ground plus a peak's, here also bounded by the disc), rad.
   */
  sunRange(f, eye_m, radius_m) {
    const p = this.params;
    const reach = Math.sqrt(2 * radius_m * Math.max(eye_m - p.base_altitude_m, 0)) + Math.sqrt(2 * radius_m * p.amplitude_m);
    const tilt = Math.min(reach, Math.hypot(f.cam_x || 0, f.cam_y || 0) + p.radius_m) / radius_m;
    const sun = f.sun_elevation_deg * DEG;
    return [sun - tilt, sun + tilt];
  }

  /**
   * The light table of frame f: for each altitude row of the model (rows of the texture) and
   * LIGHT_SUNS local sun elevations over sunRange (columns within each of 10 blocks), the sky's
   * 9 SH coefficients in the world frame (the sun at its bearing) and the sun's irradiance
   * (W m^-2), RGBA16F: the GPU's bilinear filter is the model's rule along the rows.
   */
  updateLight(model, f, suns) {
    const key = `${f.altitude_m} ${f.sun_elevation_deg} ${f.sun_azimuth_deg} ${suns}`;
    if (this.lightKey === key) return;
    const gl = this.gl;
    const a = model.info.altitude;
    const axis = (i) => a.min_m + (a.max_m - a.min_m) * (i / (a.count - 1)) ** 2;
    const sunAz = f.sun_azimuth_deg * DEG;
    const eyeSh = model.info.aerial ? null : model.sh9(f.altitude_m, f.sun_elevation_deg, f.sun_azimuth_deg);
    const w = 10 * LIGHT_SUNS;
    const data = new Float32Array(w * a.count * 4);
    for (let row = 0; row < a.count; row++) {
      for (let j = 0; j < LIGHT_SUNS; j++) {
        const sunDeg = (suns[0] + ((suns[1] - suns[0]) * j) / (LIGHT_SUNS - 1)) / DEG;
        const sh = eyeSh || model.surfaceLight(axis(row), sunDeg).skySh9(sunAz);
        [...sh, model.sunIrradiance(axis(row), sunDeg)].forEach((rgb, k) => data.set(rgb, 4 * (row * w + k * LIGHT_SUNS + j)));
      }
    }
    if (!this.lightTexture) this.lightTexture = texture(gl, gl.RGBA16F, w, a.count, gl.RGBA, gl.FLOAT, data, gl.LINEAR, gl.CLAMP_TO_EDGE);
    else {
      gl.bindTexture(gl.TEXTURE_2D, this.lightTexture);
      gl.texSubImage2D(gl.TEXTURE_2D, 0, 0, 0, w, a.count, gl.RGBA, gl.FLOAT, data);
    }
    this.lightAxis = [a.min_m, a.max_m, suns[0], suns[1]];
    this.lightKey = key;
  }

  /**
   * The nodes of frame f, nearest first: [origin relative to the eye x, y (m), size, texture
   * LOD, origin in terrain coordinates x, y (m), morph start (m), 1 / morph length] per node,
   * as a Float32Array. cam: the camera basis and the eye's terrain position {x, y}.
   */
  select(f, eye_m, cam, radius_m) {
    const { forward, right, up } = cam;
    const tx = Math.tan((f.fov_deg * DEG) / 2);
    const ty = (tx * f.height) / f.width;
    // Side planes of the frustum and the near plane (outward normals): a box is out when its
    // corner deepest into the frustum lies outside one of them.
    const planes = [
      right.map((v, i) => v - tx * forward[i]), right.map((v, i) => -v - tx * forward[i]),
      up.map((v, i) => v - ty * forward[i]), up.map((v, i) => -v - ty * forward[i]),
      forward.map((v) => -v),
    ];
    const p = this.params;
    const reach = Math.hypot(cam.x, cam.y) + p.radius_m;
    const z0 = p.base_altitude_m - eye_m - (reach * reach) / (2 * radius_m) - 2 * this.nodeSize(this.topLevel) / GRID;
    const z1 = p.base_altitude_m + p.amplitude_m - eye_m;
    const out = [];
    const visit = (x0, y0, level) => {
      const size = this.nodeSize(level);
      // Only nodes that hold some of the disc (beyond it: the model's own flat ground).
      const cx = Math.max(x0, Math.min(0, x0 + size));
      const cy = Math.max(y0, Math.min(0, y0 + size));
      if (Math.hypot(cx, cy) >= p.radius_m) return;
      const [ax, ay] = [x0 - cam.x, y0 - cam.y];
      for (const n of planes) {
        const px = n[0] > 0 ? ax : ax + size;
        const py = n[1] > 0 ? ay : ay + size;
        const pz = n[2] > 0 ? z0 : z1;
        if (n[0] * px + n[1] * py + n[2] * pz > 0) return;
      }
      const dist = Math.hypot(Math.max(ax, 0, -(ax + size)), Math.max(ay, 0, -(ay + size)), Math.max(z0, 0, -z1));
      if (level > 0 && dist < RANGE_FACTOR * this.nodeSize(level - 1)) {
        const half = size / 2;
        for (const [i, j] of [[0, 0], [1, 0], [0, 1], [1, 1]]) visit(x0 + i * half, y0 + j * half, level - 1);
        return;
      }
      const range = RANGE_FACTOR * size;
      out.push([dist, ax, ay, size, level, x0, y0, MORPH_START * range, 1 / ((1 - MORPH_START) * range)]);
    };
    const top = this.nodeSize(this.topLevel);
    for (const [i, j] of [[-1, -1], [0, -1], [-1, 0], [0, 0]]) visit(i * top, j * top, this.topLevel);
    // Near nodes first: the depth test then rejects what they hide before it is shaded.
    out.sort((a, b) => a[0] - b[0]);
    const nodes = new Float32Array(8 * out.length);
    out.forEach((n, i) => nodes.set(n.slice(1), 8 * i));
    return nodes;
  }

  /**
   * Draws the terrain of frame f (the viewer's frame; skyFrame its package frame) with depth
   * test over what is in the target: opts {distance: the TERRAIN_DISTANCE variant, framebuffer}.
   * f.albedo: 'cover' (the ground cover's colours) or a linear [r, g, b] for the whole ground.
   */
  draw(f, skyFrame, model, { distance = false, framebuffer = null } = {}) {
    const gl = this.gl;
    let aerial = model.info.aerial ? f.aerial || 'cache' : 'off';
    const radius_m = model.info.bottom_radius_m;
    const eye_m = Math.max(f.altitude_m, EYE_MIN_M);
    const cam = { ...cameraBasis(f.yaw_deg, f.pitch_deg), x: f.cam_x || 0, y: f.cam_y || 0 };
    const nodes = this.select(f, eye_m, cam, radius_m);
    this.nodes = nodes.length / 8;
    if (!this.nodes) return;
    this.updateLight(model, f, this.sunRange(f, eye_m, radius_m));
    const sky = this.sky.frameUniforms(skyFrame);
    const p = this.params;
    const far_m = Math.hypot(Math.hypot(cam.x, cam.y) + p.radius_m, eye_m + p.amplitude_m) * 1.05;
    const albedo = f.albedo === undefined || f.albedo === 'cover' ? [0, 0, 0, 1] : [...f.albedo, 0];
    // The cache reaches the farthest terrain (the disc's far edge from the eye).
    const cached = aerial === 'cache' ? this.cacheUniforms(far_m) : null;
    if (aerial === 'cache' && !cached) aerial = 'vertex';
    const aerialUniforms = aerial === 'off' ? {} : cached || this.sky.aerialUniforms();
    const uniforms = {
      ...sky,
      ...aerialUniforms,
      u_grid: GRID,
      u_depth: [NEAR_M, far_m],
      u_terrain: [eye_m, p.radius_m, radius_m, CLEARANCE_SLOPE],
      u_heightfield: sampler(gl, this.heightfield, 6),
      u_heightfieldGrid: [this.grid.start_m, this.grid.spacing_m, this.grid.side, 0],
      u_light: sampler(gl, this.lightTexture, 7),
      u_lightAxis: this.lightAxis,
      u_albedo: albedo,
    };
    gl.bindFramebuffer(gl.FRAMEBUFFER, framebuffer);
    gl.viewport(0, 0, f.width, f.height);
    gl.bindVertexArray(this.meshVao);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.instanceBuffer);
    gl.bufferData(gl.ARRAY_BUFFER, nodes, gl.DYNAMIC_DRAW);
    gl.enable(gl.DEPTH_TEST);
    gl.depthFunc(gl.LESS);
    gl.depthMask(true);
    gl.clear(gl.DEPTH_BUFFER_BIT);
    this.program(aerial, distance).use().setAll(uniforms);
    gl.drawElementsInstanced(gl.TRIANGLES, this.indexCount, gl.UNSIGNED_SHORT, 0, this.nodes);
    gl.disable(gl.DEPTH_TEST);
    gl.bindVertexArray(this.vao);
  }
}
