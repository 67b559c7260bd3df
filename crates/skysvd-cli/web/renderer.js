// renderer.js — WebGL2 implementation of the display pipeline.
import * as SH from './shaders.js';

const DEG = Math.PI / 180;

export class RendererError extends Error {
  constructor(message) {
    super(message);
    this.name = 'RendererError';
  }
}

/** Create a WebGL2 context or return null. */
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

function compile(gl, type, src, label) {
  const sh = gl.createShader(type);
  gl.shaderSource(sh, src);
  gl.compileShader(sh);
  if (!gl.getShaderParameter(sh, gl.COMPILE_STATUS) && !gl.isContextLost()) {
    const log = gl.getShaderInfoLog(sh);
    gl.deleteShader(sh);
    throw new RendererError(`shader "${label}" failed to compile: ${log}`);
  }
  return sh;
}

class Program {
  constructor(gl, fsSrc, label, vsSrc = SH.FULLSCREEN_VS) {
    this.gl = gl;
    const vs = compile(gl, gl.VERTEX_SHADER, vsSrc, label + ' (vertex)');
    const fs = compile(gl, gl.FRAGMENT_SHADER, fsSrc, label);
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
    this.locs = new Map();
    this.units = new Map();
  }
  use() {
    this.gl.useProgram(this.program);
    return this;
  }
  loc(name) {
    if (!this.locs.has(name)) this.locs.set(name, this.gl.getUniformLocation(this.program, name));
    return this.locs.get(name);
  }
  f1(n, v) { this.gl.uniform1f(this.loc(n), v); return this; }
  f2(n, a, b) { this.gl.uniform2f(this.loc(n), a, b); return this; }
  f3(n, v) { this.gl.uniform3f(this.loc(n), v[0], v[1], v[2]); return this; }
  f4(n, v) { this.gl.uniform4f(this.loc(n), v[0], v[1], v[2], v[3]); return this; }
  f4v(n, arr) { this.gl.uniform4fv(this.loc(n), arr); return this; }
  tex(n, unit, target, texture) {
    const gl = this.gl;
    gl.activeTexture(gl.TEXTURE0 + unit);
    gl.bindTexture(target, texture);
    gl.uniform1i(this.loc(n), unit);
    return this;
  }
}

function makeTexture2D(gl, internal, w, h, format, type, data, filter, wrap) {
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

/** Camera basis from yaw/pitch (degrees). */
export function cameraBasis(yawDeg, pitchDeg) {
  const y = yawDeg * DEG;
  const p = Math.max(-89.9, Math.min(89.9, pitchDeg)) * DEG;
  const fwd = [Math.cos(p) * Math.sin(y), Math.cos(p) * Math.cos(y), Math.sin(p)];
  const right = [Math.cos(y), -Math.sin(y), 0];
  const up = [
    right[1] * fwd[2] - right[2] * fwd[1],
    right[2] * fwd[0] - right[0] * fwd[2],
    right[0] * fwd[1] - right[1] * fwd[0],
  ];
  return { fwd, right, up };
}

export function direction(azDeg, elDeg) {
  const a = azDeg * DEG, e = elDeg * DEG;
  return [Math.cos(e) * Math.sin(a), Math.cos(e) * Math.cos(a), Math.sin(e)];
}

export class Renderer {
  constructor(canvas) {
    const gl = createContext(canvas);
    if (!gl) throw new RendererError('WebGL2 is not available in this browser, so the sky cannot be drawn. Try a current Chrome, Firefox or Safari with hardware acceleration enabled.');
    this.canvas = canvas;
    this.gl = gl;
    this.vao = gl.createVertexArray();
    this.timerExt = gl.getExtension('EXT_disjoint_timer_query_webgl2');
    const cbf = gl.getExtension('EXT_color_buffer_float');
    const chf = gl.getExtension('EXT_color_buffer_half_float');
    const fl = gl.getExtension('OES_texture_float_linear');
    const candidates = [];
    if (cbf && fl) candidates.push({ internal: gl.RGBA32F, type: gl.FLOAT, name: 'RGBA32F' });
    if (cbf || chf) candidates.push({ internal: gl.RGBA16F, type: gl.HALF_FLOAT, name: 'RGBA16F' });
    this.targetFormat = null;
    for (const c of candidates) {
      if (this._testTarget(c)) { this.targetFormat = c; break; }
    }
    if (!this.targetFormat) throw new RendererError('this WebGL2 implementation cannot render to floating-point textures (EXT_color_buffer_float / EXT_color_buffer_half_float missing), which the sky map needs.');

    this.displayProg = new Program(gl, SH.DISPLAY_FS, 'display');
    this.displayMapProg = new Program(gl, SH.DISPLAYMAP_FS, 'display map');
    this.sunProg = new Program(gl, SH.SUN_FS, 'sun disc', SH.SUN_VS);
    this.groundProg = new Program(gl, SH.GROUND_FS, 'ground', SH.GROUND_VS);
    this.staticProg = new Program(gl, SH.STATIC_FS, 'static');
    this.dividerProg = new Program(gl, SH.DIVIDER_FS, 'divider');
    this.rayProg = null;
    // display map: tone-mapped sRGB sky in (relative azimuth, sqrt-concentrated sin elevation)
    this.displayMapSize = [256, 256];
    this.displayMap = this._target(256, 256, { internal: gl.RGBA8, type: gl.UNSIGNED_BYTE });
    this._buildGroundMesh(48, 96);

    const tpx = terrainPixels(256);
    this.terrainTex = makeTexture2D(gl, gl.RGBA8, 256, 256, gl.RGBA, gl.UNSIGNED_BYTE, tpx, gl.LINEAR, gl.REPEAT);
    gl.generateMipmap(gl.TEXTURE_2D);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.LINEAR_MIPMAP_NEAREST);

    this.pendingQueries = [];
    this.gpuMs = null;
    this.model = null;
  }

  _testTarget(fmt) {
    const gl = this.gl;
    const t = makeTexture2D(gl, fmt.internal, 4, 4, gl.RGBA, fmt.type, null, gl.LINEAR, gl.CLAMP_TO_EDGE);
    const fb = gl.createFramebuffer();
    gl.bindFramebuffer(gl.FRAMEBUFFER, fb);
    gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, t, 0);
    const ok = gl.checkFramebufferStatus(gl.FRAMEBUFFER) === gl.FRAMEBUFFER_COMPLETE;
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.deleteFramebuffer(fb);
    gl.deleteTexture(t);
    return ok;
  }

  _target(w, h, fmt) {
    const gl = this.gl;
    const f = fmt || this.targetFormat;
    const tex = makeTexture2D(gl, f.internal, w, h, gl.RGBA, f.type, null, gl.LINEAR, gl.CLAMP_TO_EDGE);
    const fb = gl.createFramebuffer();
    gl.bindFramebuffer(gl.FRAMEBUFFER, fb);
    gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, tex, 0);
    const st = gl.checkFramebufferStatus(gl.FRAMEBUFFER);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    if (st !== gl.FRAMEBUFFER_COMPLETE) throw new RendererError(`float render target ${w}x${h} is incomplete (0x${st.toString(16)})`);
    return { tex, fb, w, h };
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
    const vb = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, vb);
    gl.bufferData(gl.ARRAY_BUFFER, verts, gl.STATIC_DRAW);
    const loc = gl.getAttribLocation(this.groundProg.program, 'a_grid');
    gl.enableVertexAttribArray(loc);
    gl.vertexAttribPointer(loc, 2, gl.FLOAT, false, 0, 0);
    const ib = gl.createBuffer();
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, ib);
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, idx, gl.STATIC_DRAW);
    gl.bindVertexArray(null);
    this.groundCount = idx.length;
  }

  /** Upload a parsed model: t_k as a TEXTURE_2D_ARRAY, column_scale as a texture. */
  setModel(model) {
    const gl = this.gl;
    const { L, E, Z } = model;
    const maxLayers = gl.getParameter(gl.MAX_ARRAY_TEXTURE_LAYERS);
    const depth = Math.ceil(L / 4) * 4;
    if (depth > maxLayers) throw new RendererError(`the model has ${L} terms but this GPU allows only ${maxLayers} texture layers`);
    const maxSize = gl.getParameter(gl.MAX_TEXTURE_SIZE);
    if (Z > maxSize || E > maxSize) throw new RendererError(`sky map ${Z}x${E} exceeds the GPU's texture size limit ${maxSize}`);
    this.disposeModel();
    const layer = E * Z * 3;
    const tex = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, tex);
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
    if (model.tHalf) {
      const data = new Uint16Array(depth * layer);
      data.set(model.tHalf);
      gl.texImage3D(gl.TEXTURE_2D_ARRAY, 0, gl.RGB16F, Z, E, depth, 0, gl.RGB, gl.HALF_FLOAT, data);
    } else {
      const data = new Float32Array(depth * layer);
      data.set(model.t);
      gl.texImage3D(gl.TEXTURE_2D_ARRAY, 0, gl.RGB32F, Z, E, depth, 0, gl.RGB, gl.FLOAT, data);
    }
    for (const p of [gl.TEXTURE_MIN_FILTER, gl.TEXTURE_MAG_FILTER]) gl.texParameteri(gl.TEXTURE_2D_ARRAY, p, gl.NEAREST);
    gl.texParameteri(gl.TEXTURE_2D_ARRAY, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
    gl.texParameteri(gl.TEXTURE_2D_ARRAY, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
    this.tTex = tex;
    this.colTex = makeTexture2D(gl, gl.RGB32F, Z, E, gl.RGB, gl.FLOAT, model.columnScale, gl.NEAREST, gl.CLAMP_TO_EDGE);
    this.skyMap = this._target(Z, E);
    this.skyMapProg = new Program(gl, SH.skyMapFS(L, model.transform), 'sky map');
    this.sUniform = new Float32Array(depth);
    this.model = model;
    const err = gl.getError();
    if (err !== gl.NO_ERROR && !gl.isContextLost()) throw new RendererError(`WebGL error 0x${err.toString(16)} while uploading the model`);
  }

  disposeModel() {
    const gl = this.gl;
    if (this.tTex) gl.deleteTexture(this.tTex);
    if (this.colTex) gl.deleteTexture(this.colTex);
    if (this.skyMap) { gl.deleteTexture(this.skyMap.tex); gl.deleteFramebuffer(this.skyMap.fb); }
    this.tTex = this.colTex = this.skyMap = null;
    this.model = null;
  }

  /** Debug / benchmarking: replace the pass-2 display shader (null restores the default). */
  setDisplaySource(src) {
    this.displayProg = new Program(this.gl, src || SH.DISPLAY_FS, 'display (override)');
  }

  /** Build the ray-marching programs and LUTs on first use. */
  ensureRaymarch() {
    if (this.rayProg) return;
    const gl = this.gl;
    gl.bindVertexArray(this.vao);
    const trans = this._target(256, 64);
    const tp = new Program(gl, SH.TRANSMITTANCE_FS, 'transmittance LUT').use();
    gl.bindFramebuffer(gl.FRAMEBUFFER, trans.fb);
    gl.viewport(0, 0, 256, 64);
    gl.disable(gl.SCISSOR_TEST);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
    const ms = this._target(32, 32);
    const mp = new Program(gl, SH.MULTISCATTER_FS, 'multiple-scattering LUT').use();
    mp.tex('u_transLUT', 0, gl.TEXTURE_2D, trans.tex);
    gl.bindFramebuffer(gl.FRAMEBUFFER, ms.fb);
    gl.viewport(0, 0, 32, 32);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    this.transLUT = trans;
    this.msLUT = ms;
    this.rayProg = new Program(gl, SH.RAYMARCH_FS, 'ray march');
  }

  _camera(prog, f) {
    const { fwd, right, up } = cameraBasis(f.yaw_deg, f.pitch_deg);
    const th = Math.tan((f.fov_deg * DEG) / 2);
    const sun = direction(f.sun_azimuth_deg, f.sun_elevation_deg);
    const R = this.model ? this.model.bottomRadius : 6360000;
    const delta = -Math.acos(R / (R + Math.max(f.altitude_m, 0)));
    prog.f4('u_viewport', [0, 0, f.width, f.height])
      .f3('u_fwd', fwd).f3('u_right', right).f3('u_up', up)
      .f2('u_tanHalf', th * (f.width / f.height), th)
      .f3('u_sunDir', sun)
      .f2('u_sunH', Math.sin(f.sun_azimuth_deg * DEG), Math.cos(f.sun_azimuth_deg * DEG))
      .f1('u_horizon', delta)
      .f1('u_altitude', f.altitude_m)
      .f1('u_bottomRadius', R)
      .f1('u_exposure', f.exposureScale);
    const zh = Math.sin(delta);
    prog.f3('u_zK', [zh, 1 / (1 - zh), 1 / (1 + zh)]);
  }

  _skyLookupUniforms(p, f) {
    const gl = this.gl;
    const m = this.model;
    const R = m.bottomRadius;
    const delta = -Math.acos(R / (R + Math.max(f.altitude_m, 0)));
    const mid = 0.5 * (m.E - 1);
    p.tex('u_skyMap', 0, gl.TEXTURE_2D, this.skyMap.tex)
      .f3('u_azK', [8 / Math.PI, (0.5 * (m.Z - 1)) / m.Z, (1 - (m.Z - 1)) / (2 * m.Z)])
      .f4('u_elK', [1 / (Math.PI / 2 - delta), 1 / (delta + Math.PI / 2), mid, 1 / m.E])
      .f2('u_elClamp', Math.ceil(mid), Math.floor(mid))
      .f1('u_rowScale', f.interp.rowScale);
  }

  /** Pass 1b: tone-mapped display map from the radiance sky map. */
  renderDisplayMap(f) {
    const gl = this.gl;
    const [w, h] = this.displayMapSize;
    gl.bindFramebuffer(gl.FRAMEBUFFER, this.displayMap.fb);
    gl.viewport(0, 0, w, h);
    gl.disable(gl.SCISSOR_TEST);
    const p = this.displayMapProg.use();
    this._camera(p, f);
    this._skyLookupUniforms(p, f);
    p.f2('u_dmSize', w, h);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
  }

  /** Sun disc: small quad around the sun, pixels recomputed exactly. */
  _sun(f) {
    const gl = this.gl;
    const m = this.model;
    const { fwd, right, up } = cameraBasis(f.yaw_deg, f.pitch_deg);
    const sun = direction(f.sun_azimuth_deg, f.sun_elevation_deg);
    const dz = sun[0] * fwd[0] + sun[1] * fwd[1] + sun[2] * fwd[2];
    if (dz <= 0.05) return;
    const th = Math.tan((f.fov_deg * DEG) / 2);
    const tx = th * (f.width / f.height);
    const x = (sun[0] * right[0] + sun[1] * right[1] + sun[2] * right[2]) / dz / tx;
    const y = (sun[0] * up[0] + sun[1] * up[1] + sun[2] * up[2]) / dz / th;
    const r = (1.5 * Math.tan(m.sun.angularRadius)) / (dz * dz);
    const hx = r / tx + 2 / f.width;
    const hy = r / th + 2 / f.height;
    if (Math.abs(x) > 1 + hx || Math.abs(y) > 1 + hy) return;
    const p = this.sunProg.use();
    this._camera(p, f);
    this._skyLookupUniforms(p, f);
    p.f4('u_sunQuad', [x, y, hx, hy])
      .f3('u_sunCentre', f.sunCentre)
      .f1('u_sunRadius', m.sun.angularRadius)
      .f1('u_limbU', m.sun.limbU);
    gl.drawArrays(gl.TRIANGLES, 0, 6);
  }

  /** Ground texture: multiplicative blend of the polar ground mesh. */
  _ground(f) {
    const gl = this.gl;
    const R = this.model ? this.model.bottomRadius : 6360000;
    const h = Math.max(f.altitude_m, 0.5);
    const fadeDist = 12000 + 4 * h;
    const horizonArc = R * Math.acos(R / (R + h));
    const groundMax = Math.min(horizonArc, 4.7 * fadeDist);
    const { fwd, right, up } = cameraBasis(f.yaw_deg, f.pitch_deg);
    const th = Math.tan((f.fov_deg * DEG) / 2);
    const p = this.groundProg.use();
    p.f3('u_fwd', fwd).f3('u_right', right).f3('u_up', up)
      .f2('u_tanHalf', th * (f.width / f.height), th)
      .f1('u_altitude', f.altitude_m)
      .f1('u_bottomRadius', R)
      .f1('u_groundMax', groundMax)
      .f2('u_camPos', f.cam_x || 0, f.cam_y || 0)
      .f1('u_terrain', 0.9)
      .f1('u_terrainFadeK', Math.LOG2E / fadeDist)
      .tex('u_terrainTex', 3, gl.TEXTURE_2D, this.terrainTex);
    gl.enable(gl.BLEND);
    gl.blendFunc(gl.DST_COLOR, gl.ZERO);
    gl.bindVertexArray(this.groundVao);
    gl.drawElements(gl.TRIANGLES, this.groundCount, gl.UNSIGNED_SHORT, 0);
    gl.bindVertexArray(this.vao);
    gl.disable(gl.BLEND);
  }

  /** Pass 1: reconstruct the sky map from the interpolated s_k. */
  renderSkyMap(interp) {
    const gl = this.gl;
    const m = this.model;
    this.sUniform.fill(0);
    this.sUniform.set(interp.s);
    gl.bindFramebuffer(gl.FRAMEBUFFER, this.skyMap.fb);
    gl.viewport(0, 0, m.Z, m.E);
    gl.disable(gl.SCISSOR_TEST);
    this.skyMapProg.use()
      .tex('u_t', 0, gl.TEXTURE_2D_ARRAY, this.tTex)
      .tex('u_columnScale', 1, gl.TEXTURE_2D, this.colTex)
      .f4v('u_s', this.sUniform);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
  }

  _display(f) {
    const gl = this.gl;
    const p = this.displayProg.use();
    this._camera(p, f);
    p.tex('u_displayMap', 0, gl.TEXTURE_2D, this.displayMap.tex);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
  }

  _raymarch(f) {
    const gl = this.gl;
    this.ensureRaymarch();
    const p = this.rayProg.use();
    this._camera(p, f);
    const m = this.model;
    p.tex('u_transLUT', 0, gl.TEXTURE_2D, this.transLUT.tex)
      .tex('u_msLUT', 1, gl.TEXTURE_2D, this.msLUT.tex)
      .f3('u_toa', m ? m.sun.toa : [190, 190, 190])
      .f1('u_sunRadius', m ? m.sun.angularRadius : 0.004675)
      .f1('u_limbU', m ? m.sun.limbU : 0.6);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
  }

  _static(f) {
    const gl = this.gl;
    const p = this.staticProg.use();
    this._camera(p, f);
    p.tex('u_staticTex', 0, gl.TEXTURE_2D, this.displayMap.tex);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
  }

  /**
   * Draw one frame into the canvas. f: {width, height, mode ('svd'|'raymarch'|'split'|'static'),
   * split, camera/sun state, exposureScale, terrain, interp, sunCentre, skipSkyMap}.
   */
  render(f) {
    const gl = this.gl;
    // LUTs first (before the timer query): building them changes framebuffer/viewport/scissor
    if (f.mode === 'raymarch' || f.mode === 'split') this.ensureRaymarch();
    gl.bindVertexArray(this.vao);
    let query = null;
    if (this.timerExt && f.timing !== false && this.pendingQueries.length < 4) {
      query = gl.createQuery();
      gl.beginQuery(this.timerExt.TIME_ELAPSED_EXT, query);
    }
    const svd = f.mode === 'svd' || f.mode === 'split';
    if (svd && !f.skipSkyMap) {
      this.renderSkyMap(f.interp);
      this.renderDisplayMap(f);
    }
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.viewport(0, 0, f.width, f.height);
    if (f.mode === 'split') {
      const xs = Math.round(f.width * f.split);
      gl.enable(gl.SCISSOR_TEST);
      gl.scissor(0, 0, xs, f.height);
      this._display(f);
      this._sun(f);
      gl.scissor(xs, 0, f.width - xs, f.height);
      this._raymarch(f);
      gl.disable(gl.SCISSOR_TEST);
      if (f.terrain) this._ground(f);
      gl.enable(gl.SCISSOR_TEST);
      gl.scissor(Math.max(0, xs - 1), 0, 2, f.height);
      this.dividerProg.use();
      gl.drawArrays(gl.TRIANGLES, 0, 3);
      gl.disable(gl.SCISSOR_TEST);
    } else if (f.mode === 'raymarch') {
      this._raymarch(f);
      if (f.terrain) this._ground(f);
    } else if (f.mode === 'static') {
      this._static(f);
    } else {
      this._display(f);
      this._sun(f);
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

  /** Read back the current float sky map (Z x E x rgba) for tests / debugging. */
  readSkyMap() {
    const gl = this.gl;
    const m = this.model;
    gl.bindFramebuffer(gl.FRAMEBUFFER, this.skyMap.fb);
    const out = new Float32Array(m.Z * m.E * 4);
    gl.readPixels(0, 0, m.Z, m.E, gl.RGBA, gl.FLOAT, out);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    return out;
  }
}
