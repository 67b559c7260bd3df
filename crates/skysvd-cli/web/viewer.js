// viewer.js — the viewer's frame: the skysvd-web package's SkyRenderer (the model's sky, sun
// disc, exposure and display: shaders/*.glsl) plus what only the viewer draws — the ray-marched
// comparison sky (after Hillaire 2020), the procedural ground texture, the static-texture
// benchmark floor and the split-screen divider (shaders/viewer/*.glsl) — GPU timer queries and
// read-back for the test API.
import { SkyRenderer, RendererError } from './skysvd-web/src/index.js';
import { Program, cameraBasis } from './skysvd-web/src/renderer.js';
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
      depth: false,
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

/** Deterministic RGBA8 field texture (values / 2 so that 128 = factor 1). */
function terrainPixels(size = 256) {
  let seed = 0x2f6b1d;
  const rnd = () => {
    seed ^= seed << 13; seed >>>= 0;
    seed ^= seed >>> 17;
    seed ^= seed << 5; seed >>>= 0;
    return seed / 4294967296;
  };
  const palette = [
    [0.78, 1.08, 0.70], // green crop
    [0.70, 0.98, 0.62], // darker meadow
    [1.12, 1.06, 0.78], // wheat
    [1.02, 0.92, 0.80], // bare soil
    [0.90, 0.95, 0.80], // pasture
    [0.62, 0.80, 0.58], // woodland
  ];
  const cell = 16;
  const n = size / cell;
  const cells = [];
  for (let i = 0; i < n * n; i++) {
    const c = palette[Math.floor(rnd() * palette.length)];
    const b = 0.85 + 0.3 * rnd();
    cells.push([c[0] * b, c[1] * b, c[2] * b, rnd() < 0.5]);
  }
  // smooth value noise (tileable)
  const g = 32;
  const grid = new Float32Array(g * g).map(() => rnd());
  const noise = (x, y) => {
    const fx = (x / size) * g, fy = (y / size) * g;
    const x0 = Math.floor(fx), y0 = Math.floor(fy);
    const tx = fx - x0, ty = fy - y0;
    const sx = tx * tx * (3 - 2 * tx), sy = ty * ty * (3 - 2 * ty);
    const v = (i, j) => grid[((j % g) * g + (i % g)) % (g * g)];
    const a = v(x0, y0) + (v(x0 + 1, y0) - v(x0, y0)) * sx;
    const b = v(x0, y0 + 1) + (v(x0 + 1, y0 + 1) - v(x0, y0 + 1)) * sx;
    return a + (b - a) * sy;
  };
  const px = new Uint8Array(size * size * 4);
  for (let y = 0; y < size; y++) {
    for (let x = 0; x < size; x++) {
      const cx = Math.floor(x / cell), cy = Math.floor(y / cell);
      const c = cells[cy * n + cx];
      const lx = x % cell, ly = y % cell;
      const edge = lx === 0 || ly === 0 ? 0.82 : 1.0; // hedgerows / tracks
      const stripe = c[3] ? 1 + 0.04 * Math.sin((c[3] ? lx : ly) * 1.7) : 1;
      const nv = 0.88 + 0.24 * noise(x, y);
      const k = edge * stripe * nv;
      const o = (y * size + x) * 4;
      for (let ch = 0; ch < 3; ch++) px[o + ch] = Math.max(0, Math.min(255, Math.round(c[ch] * k * 127.5)));
      px[o + 3] = 255;
    }
  }
  return px;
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
    this.groundProg = new Program(gl, VS.GROUND_VERT, VS.GROUND_FRAG, 'ground');
    this.staticProg = new Program(gl, FULLSCREEN_VERT, VS.STATIC_FRAG, 'static');
    this.dividerProg = new Program(gl, FULLSCREEN_VERT, VS.DIVIDER_FRAG, 'divider');
    this.rayProg = null;
    this.staticMap = null;
    this._buildGroundMesh(48, 96);
    this.terrainTex = texture(gl, gl.RGBA8, 256, 256, gl.RGBA, gl.UNSIGNED_BYTE, terrainPixels(256), gl.LINEAR, gl.REPEAT);
    gl.generateMipmap(gl.TEXTURE_2D);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.LINEAR_MIPMAP_NEAREST);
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
  }

  _buildGroundMesh(rings, sectors) {
    const gl = this.gl;
    const verts = new Float32Array((rings + 1) * (sectors + 1) * 2);
    let k = 0;
    for (let i = 0; i <= rings; i++) {
      for (let j = 0; j <= sectors; j++) {
        verts[k++] = i / rings;
        verts[k++] = (2 * Math.PI * j) / sectors;
      }
    }
    const idx = new Uint16Array(rings * sectors * 6);
    k = 0;
    for (let i = 0; i < rings; i++) {
      for (let j = 0; j < sectors; j++) {
        const a = i * (sectors + 1) + j;
        const b = a + sectors + 1;
        idx.set([a, b, a + 1, a + 1, b, b + 1], k);
        k += 6;
      }
    }
    this.groundVao = gl.createVertexArray();
    gl.bindVertexArray(this.groundVao);
    gl.bindBuffer(gl.ARRAY_BUFFER, gl.createBuffer());
    gl.bufferData(gl.ARRAY_BUFFER, verts, gl.STATIC_DRAW);
    const loc = gl.getAttribLocation(this.groundProg.program, 'a_grid');
    gl.enableVertexAttribArray(loc);
    gl.vertexAttribPointer(loc, 2, gl.FLOAT, false, 0, 0);
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, gl.createBuffer());
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, idx, gl.STATIC_DRAW);
    gl.bindVertexArray(null);
    this.groundCount = idx.length;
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

  /** Ground texture: multiplicative blend of the polar ground mesh. */
  _ground(f) {
    const gl = this.gl;
    const R = this.model ? this.model.info.bottom_radius_m : 6360000;
    const h = Math.max(f.altitude_m, 0.5);
    const fadeDist = 12000 + 4 * h;
    const horizonArc = R * Math.acos(R / (R + h));
    const cam = this._camera(f);
    this.groundProg.use().setAll({
      u_forward: cam.u_forward,
      u_right: cam.u_right,
      u_up: cam.u_up,
      u_tanHalf: cam.u_tanHalf,
      u_altitude: f.altitude_m,
      u_bottomRadius: R,
      u_groundMax: Math.min(horizonArc, 4.7 * fadeDist),
      u_camPos: [f.cam_x || 0, f.cam_y || 0],
      u_terrain: 0.9,
      u_terrainFadeK: Math.LOG2E / fadeDist,
      u_terrainTex: sampler(gl, this.terrainTex, 3),
    });
    gl.enable(gl.BLEND);
    gl.blendFunc(gl.DST_COLOR, gl.ZERO);
    gl.bindVertexArray(this.groundVao);
    gl.drawElements(gl.TRIANGLES, this.groundCount, gl.UNSIGNED_SHORT, 0);
    gl.bindVertexArray(this.vao);
    gl.disable(gl.BLEND);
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

  _svd(f) {
    this.sky.render(this._skyFrame(f, { sun: true }));
  }

  /**
   * Draw one frame into the canvas. f: {width, height, mode ('svd'|'raymarch'|'split'|'static'),
   * split, camera and sun state (degrees, horizontal fov), exposureScale, terrain}.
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
      gl.disable(gl.SCISSOR_TEST);
      if (f.terrain) this._ground(f);
      gl.enable(gl.SCISSOR_TEST);
      gl.scissor(Math.max(0, xs - 1), 0, 2, f.height);
      gl.bindVertexArray(this.vao);
      this.dividerProg.use();
      gl.drawArrays(gl.TRIANGLES, 0, 3);
      gl.disable(gl.SCISSOR_TEST);
    } else if (f.mode === 'raymarch') {
      this._raymarch(f);
      if (f.terrain) this._ground(f);
    } else if (f.mode === 'static') {
      this._static(f);
    } else {
      this._svd(f);
      if (f.terrain) this._ground(f);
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
