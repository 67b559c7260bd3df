// shaders.js — GLSL ES 3.00 sources for the viewer.
//
// World frame: x = east, y = north, z = up. Azimuths are measured clockwise from north
// (toward east); a direction of azimuth a and elevation e is
// (cos e sin a, cos e cos a, sin e).

export const FULLSCREEN_VS = `#version 300 es
const vec2 P[3] = vec2[3](vec2(-1.0, -1.0), vec2(3.0, -1.0), vec2(-1.0, 3.0));
void main() { gl_Position = vec4(P[gl_VertexID], 0.0, 1.0); }
`;

// Pass 1: reconstruct the sky map  column_scale[e][z] * f(sum_k s_k t_k[e][z])  into a float
// (f the model's transform: identity, exp or ^2.4)
// target of azimuth_count x elevation_count texels (row_scale is applied in pass 2, together
// with the exposure: mathematically identical, and it keeps the stored values O(1), which
// matters when the target falls back to half floats).
export function skyMapFS(terms, transform = 'linear') {
  const nv = Math.ceil(terms / 4);
  const apply = { linear: 'acc', log: 'exp(acc)', gamma: 'pow(max(acc, vec3(0.0)), vec3(2.4))' }[transform];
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
  o_color = vec4(max((${apply}) * texelFetch(u_columnScale, p, 0).rgb, vec3(0.0)), 1.0);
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
uniform vec2 u_sunH;          // horizontal unit vector toward the sun (sin az, cos az)
uniform float u_horizon;      // horizon elevation delta (radians, <= 0)
uniform float u_altitude;     // metres
uniform float u_bottomRadius; // metres
uniform float u_exposure;     // multiplies the radiance before the tone curve

vec3 cameraRay() {
  vec2 ndc = ((gl_FragCoord.xy - u_viewport.xy) / u_viewport.zw) * 2.0 - 1.0;
  return normalize(u_fwd + ndc.x * u_tanHalf.x * u_right + ndc.y * u_tanHalf.y * u_up);
}

// sRGB encoding: exact linear segment below 0.0031308, above it a sqrt-based fit of the
// 1/2.4 power segment (max error 0.4/255) -- three vector sqrts instead of three pows.
vec3 srgbEncode(vec3 c) {
  c = clamp(c, 0.0, 1.0);
  vec3 s1 = sqrt(c);
  vec3 s2 = sqrt(s1);
  vec3 s3 = sqrt(s2);
  vec3 hi = 0.585122381 * s1 + 0.783140355 * s2 - 0.368262736 * s3;
  return mix(12.92 * c, hi, step(vec3(0.0031308), c));
}

// Tone curve y = 1 - exp(-x) per channel, then sRGB.
vec4 toneMap(vec3 radiance) {
  vec3 y = 1.0 - exp2(-1.4426950409 * u_exposure * radiance);
  return vec4(srgbEncode(y), 1.0);
}

`;

// Exact lookup of the model's sky map (radiance, before row_scale) for a relative azimuth
// theta in [0, pi] and an elevation offset t = el - delta: the model's own axis mappings,
// bilinear with the texel-centre convention, and the index coordinate kept on the same side
// of the horizon so that the horizon stays exactly at delta.
const SKY_LOOKUP = `
uniform sampler2D u_skyMap;   // Z x E radiance / row_scale, linear filtering
uniform vec3 u_azK;           // 8/pi, 0.5 (Z-1)/Z, (1 - (Z-1)) / (2 Z): azimuth f -> texture u
uniform vec4 u_elK;           // 1/(pi/2 - delta), 1/(delta + pi/2), (E-1)/2, 1/E
uniform vec2 u_elClamp;       // first texel row above / last row below the horizon
uniform float u_rowScale;
vec3 skyLookup(float theta, float t) {
  float u = sqrt(1.0 + u_azK.x * theta) * u_azK.y + u_azK.z;
  float q = sqrt(abs(t) * (t >= 0.0 ? u_elK.x : u_elK.y));
  float xe = t >= 0.0 ? max(u_elK.z + u_elK.z * q, u_elClamp.x)
                      : min(u_elK.z - u_elK.z * q, u_elClamp.y);
  return texture(u_skyMap, vec2(u, (xe + 0.5) * u_elK.w)).rgb * u_rowScale;
}
`;

// Display-map parametrisation (shared by pass 1b and pass 2): u = theta / pi (relative
// azimuth, mirror-symmetric), v from z = sin(elevation) with a square-root concentration
// at the horizon z_h = sin(delta): v = 0.5 +- 0.5 sqrt(|z - z_h| / (1 -+ z_h)).
// Near the horizon a texel row spans ~0.004 deg, so the horizon is crisp.
const DISPLAY_PARAM = `
uniform vec3 u_zK;            // z_h, 1/(1 - z_h), 1/(1 + z_h)
`;

// Pass 1b: resample the radiance sky map into the display map (W x H, RGBA8), applying
// row_scale, exposure, the tone curve and the sRGB encoding per texel.
export const DISPLAYMAP_FS = `#version 300 es
precision highp float;
precision highp sampler2D;
${COMMON}
${SKY_LOOKUP}
${DISPLAY_PARAM}
uniform vec2 u_dmSize;        // display-map size (W, H)
out vec4 o_color;
void main() {
  vec2 uv = gl_FragCoord.xy / u_dmSize;
  float theta = PI * uv.x;
  float a = 2.0 * uv.y - 1.0;                  // -1..1, horizon at 0
  float w = a * a * (a >= 0.0 ? 1.0 - u_zK.x : 1.0 + u_zK.x);
  float z = clamp(u_zK.x + (a >= 0.0 ? w : -w), -1.0, 1.0);
  float t = asin(z) - u_horizon;
  t = a >= 0.0 ? max(t, 0.0) : min(t, -1e-9);
  o_color = toneMap(skyLookup(theta, t));
}
`;

// Pass 2: per pixel, camera ray -> display-map coordinates -> one bilinear lookup.
export const DISPLAY_FS = `#version 300 es
precision highp float;
precision highp sampler2D;
${COMMON}
${DISPLAY_PARAM}
uniform sampler2D u_displayMap;
out vec4 o_color;
void main() {
  vec3 d = cameraRay();
  vec2 hz = vec2(dot(d.xy, vec2(u_sunH.y, -u_sunH.x)), dot(d.xy, u_sunH));
  float u = atan(abs(hz.x) + 1e-20, hz.y) * (1.0 / PI);
  float w = d.z - u_zK.x;
  float v = 0.5 + 0.5 * sign(w) * sqrt(abs(w) * (w >= 0.0 ? u_zK.y : u_zK.z));
  o_color = texture(u_displayMap, vec2(u, v));
}
`;

// Sun disc: a small screen-space quad around the sun; its pixels are recomputed exactly
// (model sky radiance + limb-darkened disc -> exposure -> tone map -> sRGB).
export const SUN_VS = `#version 300 es
uniform vec4 u_sunQuad;       // centre (ndc), half size (ndc)
const vec2 C[6] = vec2[6](vec2(-1.0, -1.0), vec2(1.0, -1.0), vec2(1.0, 1.0),
                          vec2(-1.0, -1.0), vec2(1.0, 1.0), vec2(-1.0, 1.0));
void main() { gl_Position = vec4(u_sunQuad.xy + C[gl_VertexID] * u_sunQuad.zw, 0.0, 1.0); }
`;

export const SUN_FS = `#version 300 es
precision highp float;
precision highp sampler2D;
${COMMON}
${SKY_LOOKUP}
uniform vec3 u_sunCentre;     // sun disc centre radiance
uniform float u_sunRadius;    // angular radius (radians)
uniform float u_limbU;
out vec4 o_color;
void main() {
  vec3 d = cameraRay();
  float rho = length(d - u_sunDir); // chord ~ angle for tiny angles
  float t = asin(clamp(d.z, -1.0, 1.0)) - u_horizon;
  if (rho >= u_sunRadius || t < 0.0) discard;
  vec2 hz = vec2(dot(d.xy, vec2(u_sunH.y, -u_sunH.x)), dot(d.xy, u_sunH));
  float theta = atan(abs(hz.x) + 1e-20, hz.y);
  float q = rho / u_sunRadius;
  vec3 L = skyLookup(theta, t) + u_sunCentre * (1.0 - u_limbU * (1.0 - sqrt(1.0 - q * q)));
  o_color = toneMap(L);
}
`;

// Ground: a polar mesh of the visible spherical cap around the nadir, drawn with
// multiplicative blending over the sky. Every vertex lies on the planet, so nothing is drawn
// above the model's horizon; the modulation fades out with distance.
export const GROUND_VS = `#version 300 es
in vec2 a_grid;               // (ring fraction 0..1, azimuth radians)
uniform vec3 u_fwd;
uniform vec3 u_right;
uniform vec3 u_up;
uniform vec2 u_tanHalf;
uniform float u_altitude;
uniform float u_bottomRadius;
uniform float u_groundMax;    // arc distance of the outermost ring (m)
uniform vec2 u_camPos;
uniform float u_terrain;      // modulation strength
uniform float u_terrainFadeK; // log2(e) / fade distance (1/m)
out vec2 v_tex;
out float v_fade;
void main() {
  float h = max(u_altitude, 0.5);
  float s = h * (pow(1.0 + u_groundMax / h, a_grid.x) - 1.0);
  float g = s / u_bottomRadius;
  vec2 dir = vec2(sin(a_grid.y), cos(a_grid.y));
  // position relative to the camera (x east, y north, z up); 1 - cos g written stably
  float sg = sin(g);
  float omc = 2.0 * sin(0.5 * g) * sin(0.5 * g);
  vec3 p = vec3(u_bottomRadius * sg * dir, -h - u_bottomRadius * omc);
  v_tex = u_camPos + s * dir;
  // distance fade (and a slow large-scale undulation of the modulation strength), per vertex
  float undulate = 1.0 + 0.25 * sin(v_tex.x * 1.9e-4 + 1.3 * sin(v_tex.y * 1.3e-4));
  v_fade = u_terrain * undulate * exp2(-length(p) * u_terrainFadeK);
  float w = dot(p, u_fwd);
  gl_Position = vec4(dot(p, u_right) / u_tanHalf.x, dot(p, u_up) / u_tanHalf.y, w - 2.0, w);
}
`;

export const GROUND_FS = `#version 300 es
precision highp float;
precision highp sampler2D;
uniform sampler2D u_terrainTex;
in vec2 v_tex;
in float v_fade;
out vec4 o_color;
void main() {
  vec3 m = texture(u_terrainTex, v_tex * (1.0 / 2400.0)).rgb * 2.0 - 1.0;
  o_color = vec4(1.0 + v_fade * m, 1.0);
}
`;

// Benchmark floor: the same camera and a single lookup per pixel into a static RGBA8 sky
// texture (the last display map, equirectangular coordinates), nothing else.
export const STATIC_FS = `#version 300 es
precision highp float;
precision highp sampler2D;
${COMMON}
uniform sampler2D u_staticTex;
out vec4 o_color;
void main() {
  vec3 d = cameraRay();
  vec2 uv = vec2(atan(d.x, d.y) * (0.5 / PI) + 0.5, asin(clamp(d.z, -1.0, 1.0)) / PI + 0.5);
  o_color = texture(u_staticTex, uv);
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
