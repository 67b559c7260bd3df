// shaders.js — GLSL ES 3.00 sources for the viewer.
//
// World frame: x = east, y = north, z = up. Azimuths are measured clockwise from north
// (toward east); a direction of azimuth a and elevation e is
// (cos e sin a, cos e cos a, sin e).

export const FULLSCREEN_VS = `#version 300 es
const vec2 P[3] = vec2[3](vec2(-1.0, -1.0), vec2(3.0, -1.0), vec2(-1.0, 3.0));
void main() { gl_Position = vec4(P[gl_VertexID], 0.0, 1.0); }
`;

// Pass 1: reconstruct the sky map  column_scale[e][z] * sum_k s_k t_k[e][z]  into a float
// target of azimuth_count x elevation_count texels (row_scale is applied in pass 2, together
// with the exposure: mathematically identical, and it keeps the stored values O(1), which
// matters when the target falls back to half floats).
export function skyMapFS(terms) {
  const nv = Math.ceil(terms / 4);
  return `#version 300 es
precision highp float;
precision highp int;
precision highp sampler2D;
precision highp sampler2DArray;
#define NV ${nv}
uniform sampler2DArray u_t;        // layer k = t_k, width Z (azimuth), height E (elevation)
uniform sampler2D u_columnScale;   // Z x E
uniform vec4 u_s[NV];              // s_k, zero padded to a multiple of 4
out vec4 o_color;
void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  vec3 acc = vec3(0.0);
  for (int j = 0; j < NV; ++j) {
    vec4 w = u_s[j];
    acc += w.x * texelFetch(u_t, ivec3(p, 4 * j + 0), 0).rgb;
    acc += w.y * texelFetch(u_t, ivec3(p, 4 * j + 1), 0).rgb;
    acc += w.z * texelFetch(u_t, ivec3(p, 4 * j + 2), 0).rgb;
    acc += w.w * texelFetch(u_t, ivec3(p, 4 * j + 3), 0).rgb;
  }
  o_color = vec4(max(acc * texelFetch(u_columnScale, p, 0).rgb, vec3(0.0)), 1.0);
}
`;
}

// Shared: camera ray, tone mapping, procedural ground modulation.
const COMMON = `
#ifndef PI
#define PI 3.14159265358979
#endif
uniform vec4 u_viewport;      // x0, y0, width, height (pixels) of the full camera image
uniform vec3 u_fwd;
uniform vec3 u_right;
uniform vec3 u_up;
uniform vec2 u_tanHalf;       // tan(fov/2) * aspect, tan(fov/2)
uniform vec3 u_sunDir;
uniform float u_sunAzimuth;   // radians
uniform float u_horizon;      // horizon elevation delta (radians, <= 0)
uniform float u_altitude;     // metres
uniform float u_bottomRadius; // metres
uniform vec2 u_camPos;        // horizontal camera position (metres), for the terrain texture
uniform float u_exposure;     // multiplies the radiance before the tone curve
uniform float u_terrain;      // 0 = off, else strength
uniform sampler2D u_terrainTex;

vec3 cameraRay() {
  vec2 ndc = ((gl_FragCoord.xy - u_viewport.xy) / u_viewport.zw) * 2.0 - 1.0;
  return normalize(u_fwd + ndc.x * u_tanHalf.x * u_right + ndc.y * u_tanHalf.y * u_up);
}

vec3 srgbEncode(vec3 c) {
  c = clamp(c, 0.0, 1.0);
  vec3 lo = 12.92 * c;
  vec3 hi = 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055;
  return mix(lo, hi, step(vec3(0.0031308), c));
}

vec4 toneMap(vec3 radiance) {
  vec3 y = 1.0 - exp(-radiance * u_exposure);
  return vec4(srgbEncode(y), 1.0);
}

// Gentle procedural terrain: the model's ground radiance (which already contains the aerial
// perspective) is multiplied by a tiling field texture projected on the ground at the current
// altitude; the modulation fades with distance so the horizon is the model's own.
vec3 terrainFactor(vec3 d) {
  if (u_terrain <= 0.0) return vec3(1.0);
  float h = max(u_altitude, 0.5);
  float r0 = u_bottomRadius + h;
  float b = r0 * d.z;
  float disc = b * b - h * (2.0 * u_bottomRadius + h);
  if (disc < 0.0) return vec3(1.0);
  float t = -b - sqrt(disc);
  if (t <= 0.0) return vec3(1.0);
  vec2 p = u_camPos + t * d.xy;
  vec3 fine = texture(u_terrainTex, p / 2400.0).rgb * 2.0;
  vec2 q = mat2(0.8, -0.6, 0.6, 0.8) * p;
  vec3 coarse = texture(u_terrainTex, q / 21000.0 + 0.37).rgb * 2.0;
  vec3 m = mix(fine, vec3(1.0), 0.35) * mix(coarse, vec3(1.0), 0.6);
  float fade = u_terrain * exp(-t / (12000.0 + 4.0 * h));
  return mix(vec3(1.0), m, fade);
}

float relativeAzimuth(vec3 d) {
  if (dot(d.xy, d.xy) < 1e-12) return 0.0;
  float a = atan(d.x, d.y) - u_sunAzimuth;
  return abs(mod(a + PI, 2.0 * PI) - PI);
}
`;

// Pass 2: per pixel, camera ray -> (relative azimuth, elevation) -> sky-map coordinates ->
// bilinear sample -> + sun disc -> exposure -> tone map -> sRGB.
export const DISPLAY_FS = `#version 300 es
precision highp float;
precision highp sampler2D;
${COMMON}
uniform sampler2D u_skyMap;   // Z x E, linear filtering
uniform vec2 u_mapSize;       // (Z, E)
uniform float u_rowScale;
uniform vec3 u_sunCentre;     // sun disc centre radiance
uniform float u_sunRadius;    // angular radius (radians)
uniform float u_limbU;
out vec4 o_color;

void main() {
  vec3 d = cameraRay();
  float el = asin(clamp(d.z, -1.0, 1.0));
  float theta = relativeAzimuth(d);
  float fz = (sqrt(1.0 + 8.0 * theta / PI) - 1.0) * 0.5;
  bool above = el >= u_horizon;
  float fe = above ? 0.5 + 0.5 * sqrt((el - u_horizon) / (0.5 * PI - u_horizon))
                   : 0.5 - 0.5 * sqrt(max(u_horizon - el, 0.0) / (u_horizon + 0.5 * PI));
  // Index coordinates; keep the bilinear footprint on the same side of the horizon so the
  // horizon stays exactly at delta.
  float mid = 0.5 * (u_mapSize.y - 1.0);
  float xe = fe * (u_mapSize.y - 1.0);
  xe = above ? max(xe, ceil(mid)) : min(xe, floor(mid));
  vec2 uv = (vec2(fz * (u_mapSize.x - 1.0), xe) + 0.5) / u_mapSize;
  vec3 L = texture(u_skyMap, uv).rgb * u_rowScale;
  if (above) {
    float rho = length(d - u_sunDir); // chord ~ angle for tiny angles
    if (rho < u_sunRadius) {
      float q = rho / u_sunRadius;
      L += u_sunCentre * (1.0 - u_limbU * (1.0 - sqrt(1.0 - q * q)));
    }
  } else {
    L *= terrainFactor(d);
  }
  o_color = toneMap(L);
}
`;

// Benchmark floor: the same camera, a single texture lookup per pixel, nothing else.
export const STATIC_FS = `#version 300 es
precision highp float;
precision highp sampler2D;
${COMMON}
uniform sampler2D u_skyMap;
uniform float u_rowScale;
out vec4 o_color;
void main() {
  vec3 d = cameraRay();
  vec2 uv = vec2(atan(d.x, d.y) * (0.5 / PI) + 0.5, asin(clamp(d.z, -1.0, 1.0)) / PI + 0.5);
  o_color = vec4(texture(u_skyMap, uv).rgb * u_rowScale, 1.0);
}
`;

// ---------------------------------------------------------------------------
// Comparison renderer: per-pixel ray marching after Hillaire (2020), "A Scalable and
// Production Ready Sky and Atmosphere Rendering Technique". Units: kilometres.

const ATMOSPHERE = `
#ifndef PI
#define PI 3.14159265358979
#endif
const float RB = 6360.0;
const float RT = 6420.0;
const vec3 RAY_S = vec3(5.802, 13.558, 33.1) * 1e-3;   // km^-1
const float MIE_S = 3.996e-3;
const float MIE_E = 4.44e-3;
const vec3 OZONE_A = vec3(0.650, 1.881, 0.085) * 1e-3;
const float ALBEDO = 0.1;
const vec2 TLUT = vec2(256.0, 64.0);
const vec2 MSLUT = vec2(32.0, 32.0);

struct Medium { vec3 rayS; float mieS; vec3 scat; vec3 ext; };

Medium medium(float r) {
  float h = max(r - RB, 0.0);
  float dR = exp(-h / 8.0);
  float dM = exp(-h / 1.2);
  float dO = max(0.0, 1.0 - abs(h - 25.0) / 15.0);
  Medium m;
  m.rayS = RAY_S * dR;
  m.mieS = MIE_S * dM;
  m.scat = m.rayS + vec3(m.mieS);
  m.ext = m.rayS + vec3(MIE_E * dM) + OZONE_A * dO;
  return m;
}

// Distance along (r, mu) to the top of the atmosphere (r <= RT).
float distanceToTop(float r, float mu) {
  float disc = r * r * (mu * mu - 1.0) + RT * RT;
  return max(0.0, -r * mu + sqrt(max(disc, 0.0)));
}
// Distance to the ground, or -1 when the ray misses it. hr = r - RB (precise).
float distanceToGround(float r, float hr, float mu) {
  if (mu >= 0.0) return -1.0;
  float disc = r * r * mu * mu - hr * (2.0 * RB + hr);
  if (disc < 0.0) return -1.0;
  return max(0.0, -r * mu - sqrt(disc));
}
`;

const TRANSMITTANCE_LOOKUP = `
uniform sampler2D u_transLUT;
vec3 transmittance(float r, float mu) {
  float H = sqrt(RT * RT - RB * RB);
  float rho = sqrt(max(0.0, (r - RB) * (r + RB)));
  float d = distanceToTop(r, mu);
  float dmin = RT - r;
  float dmax = rho + H;
  float xmu = (d - dmin) / max(dmax - dmin, 1e-6);
  float xr = rho / H;
  vec2 uv = (vec2(xmu, xr) * (TLUT - 1.0) + 0.5) / TLUT;
  return texture(u_transLUT, uv).rgb;
}
float earthShadow(float r, float mu) {
  return distanceToGround(r, r - RB, mu) >= 0.0 ? 0.0 : 1.0;
}
`;

export const TRANSMITTANCE_FS = `#version 300 es
precision highp float;
${ATMOSPHERE}
out vec4 o_color;
void main() {
  vec2 uv = (gl_FragCoord.xy - 0.5) / (TLUT - 1.0);
  float H = sqrt(RT * RT - RB * RB);
  float rho = H * uv.y;
  float r = sqrt(rho * rho + RB * RB);
  float dmin = RT - r;
  float dmax = rho + H;
  float d = dmin + uv.x * (dmax - dmin);
  float mu = d <= 0.0 ? 1.0 : clamp((H * H - rho * rho - d * d) / (2.0 * r * d), -1.0, 1.0);
  const int N = 40;
  float dt = d / float(N);
  vec3 od = vec3(0.0);
  for (int i = 0; i < N; ++i) {
    float t = (float(i) + 0.5) * dt;
    float ri = sqrt(t * t + 2.0 * r * mu * t + r * r);
    od += medium(ri).ext * dt;
  }
  o_color = vec4(exp(-od), 1.0);
}
`;

// Hillaire's isotropic multiple-scattering LUT Psi_ms(height, cos sun zenith) for unit
// illuminance: second-order luminance L2 and transfer f_ms averaged over 64 directions,
// Psi = L2 / (1 - f_ms).
export const MULTISCATTER_FS = `#version 300 es
precision highp float;
precision highp sampler2D;
${ATMOSPHERE}
${TRANSMITTANCE_LOOKUP}
out vec4 o_color;
void main() {
  vec2 uv = (gl_FragCoord.xy - 0.5) / (MSLUT - 1.0);
  float cs = uv.x * 2.0 - 1.0;
  float hr = max(uv.y, 1e-4) * (RT - RB);
  float r0 = RB + hr;
  vec3 sunDir = vec3(0.0, sqrt(max(0.0, 1.0 - cs * cs)), cs);
  const float ISO = 1.0 / (4.0 * PI);
  vec3 L2 = vec3(0.0);
  vec3 fms = vec3(0.0);
  const int SQ = 8;
  const int N = 20;
  for (int i = 0; i < SQ; ++i) {
    for (int j = 0; j < SQ; ++j) {
      float phi = 2.0 * PI * (float(i) + 0.5) / float(SQ);
      float cz = 1.0 - 2.0 * (float(j) + 0.5) / float(SQ);
      float sz = sqrt(max(0.0, 1.0 - cz * cz));
      vec3 d = vec3(cos(phi) * sz, sin(phi) * sz, cz);
      float tg = distanceToGround(r0, hr, cz);
      float tmax = tg >= 0.0 ? tg : distanceToTop(r0, cz);
      float dt = tmax / float(N);
      vec3 thr = vec3(1.0);
      vec3 Ld = vec3(0.0);
      vec3 Fd = vec3(0.0);
      for (int k = 0; k < N; ++k) {
        float t = (float(k) + 0.5) * dt;
        vec3 P = vec3(0.0, 0.0, r0) + t * d;
        float r = length(P);
        vec3 up = P / r;
        float mus = dot(up, sunDir);
        Medium m = medium(r);
        vec3 segT = exp(-m.ext * dt);
        vec3 ext = max(m.ext, vec3(1e-9));
        vec3 S = earthShadow(r, mus) * transmittance(r, mus) * m.scat * ISO;
        Ld += thr * (S - S * segT) / ext;
        Fd += thr * (m.scat - m.scat * segT) / ext;
        thr *= segT;
      }
      if (tg >= 0.0) {
        vec3 P = vec3(0.0, 0.0, r0) + tg * d;
        vec3 n = normalize(P);
        float mus = dot(n, sunDir);
        Ld += thr * transmittance(RB, mus) * max(mus, 0.0) * ALBEDO / PI;
      }
      L2 += Ld;
      fms += Fd;
    }
  }
  // each direction: solid angle 4 pi / 64 times the isotropic phase 1 / (4 pi)
  float w = 1.0 / float(SQ * SQ);
  L2 *= w;
  fms *= w;
  o_color = vec4(L2 / max(vec3(1.0) - fms, vec3(1e-3)), 1.0);
}
`;

export const RAYMARCH_FS = `#version 300 es
precision highp float;
precision highp sampler2D;
${COMMON}
${ATMOSPHERE}
${TRANSMITTANCE_LOOKUP}
uniform sampler2D u_msLUT;
uniform vec3 u_toa;           // top-of-atmosphere solar irradiance (rgb)
uniform float u_sunRadius;
uniform float u_limbU;
out vec4 o_color;

vec3 multiScatter(float r, float mus) {
  vec2 uv = vec2(mus * 0.5 + 0.5, clamp((r - RB) / (RT - RB), 0.0, 1.0));
  uv = (uv * (MSLUT - 1.0) + 0.5) / MSLUT;
  return texture(u_msLUT, uv).rgb;
}

float phaseRayleigh(float c) { return 3.0 / (16.0 * PI) * (1.0 + c * c); }
float phaseMie(float c) {
  const float g = 0.8;
  float k = 3.0 / (8.0 * PI) * (1.0 - g * g) / (2.0 + g * g);
  return k * (1.0 + c * c) / pow(max(1.0 + g * g - 2.0 * g * c, 1e-6), 1.5);
}

void main() {
  vec3 d = cameraRay();
  float hr = max(u_altitude, 0.5) * 1e-3;
  float r0 = RB + hr;
  float mu = d.z;
  float tg = distanceToGround(r0, hr, mu);
  float tmax = tg >= 0.0 ? tg : distanceToTop(r0, mu);
  float c = dot(d, u_sunDir);
  float pR = phaseRayleigh(c);
  float pM = phaseMie(c);
  const int N = 32;
  vec3 L = vec3(0.0);
  vec3 thr = vec3(1.0);
  float tPrev = 0.0;
  for (int i = 0; i < N; ++i) {
    float f1 = float(i + 1) / float(N);
    float t1 = tmax * f1 * f1;
    float dt = t1 - tPrev;
    float t = tPrev + 0.3 * dt;
    tPrev = t1;
    vec3 P = vec3(0.0, 0.0, r0) + t * d;
    float r = length(P);
    float mus = dot(P, u_sunDir) / r;
    Medium m = medium(r);
    vec3 segT = exp(-m.ext * dt);
    vec3 S = earthShadow(r, mus) * transmittance(r, mus) * (m.rayS * pR + m.mieS * pM)
           + multiScatter(r, mus) * m.scat;
    L += thr * (S - S * segT) / max(m.ext, vec3(1e-9));
    thr *= segT;
  }
  L *= u_toa;
  if (tg >= 0.0) {
    vec3 P = vec3(0.0, 0.0, r0) + tg * d;
    float mus = dot(normalize(P), u_sunDir);
    L += thr * u_toa * transmittance(RB, mus) * max(mus, 0.0) * ALBEDO / PI;
    L *= terrainFactor(d);
  } else {
    float rho = length(d - u_sunDir);
    if (rho < u_sunRadius) {
      float q = rho / u_sunRadius;
      float k = 1.0 / (PI * u_sunRadius * u_sunRadius * (1.0 - u_limbU / 3.0));
      vec3 centre = earthShadow(r0, u_sunDir.z) * transmittance(r0, u_sunDir.z) * u_toa * k;
      L += centre * (1.0 - u_limbU * (1.0 - sqrt(1.0 - q * q)));
    }
  }
  o_color = toneMap(L);
}
`;

// Split-screen divider line.
export const DIVIDER_FS = `#version 300 es
precision mediump float;
out vec4 o_color;
void main() { o_color = vec4(1.0, 1.0, 1.0, 0.85); }
`;
