#version 300 es
// raymarch.frag.glsl — the per-pixel ray-marched comparison sky (32 samples, quadratic
// spacing; single scattering + Psi_ms multiple scattering; sunlit ground; sun disc).
precision highp float;
#include "../skysvd_common.glsl"
#include "camera.glsl"
#include "atmosphere.glsl"
#include "transmittance_lookup.glsl"
uniform highp sampler2D u_msLUT;
uniform vec3 u_toa;           // top-of-atmosphere solar irradiance (rgb), the model's
uniform float u_sunRadius;
uniform float u_limbU;
out vec4 o_color;

vec3 multiScatter(float r, float mus) {
  vec2 uv = vec2(mus * 0.5 + 0.5, clamp((r - RB) / (RT - RB), 0.0, 1.0));
  uv = (uv * (MSLUT - 1.0) + 0.5) / MSLUT;
  return texture(u_msLUT, uv).rgb;
}

float phaseRayleigh(float c) { return 3.0 / (16.0 * SKYSVD_PI) * (1.0 + c * c); }
float phaseMie(float c) {
  const float g = 0.8;
  float k = 3.0 / (8.0 * SKYSVD_PI) * (1.0 - g * g) / (2.0 + g * g);
  return k * (1.0 + c * c) / pow(max(1.0 + g * g - 2.0 * g * c, 1e-6), 1.5);
}

void main() {
  vec3 d = viewer_ray();
  float hr = max(u_altitude, 0.5) * 1e-3;
  float r0 = RB + hr;
  float mu = d.z;
  float tg = distanceToGround(r0, hr, mu);
  float tmax = tg >= 0.0 ? tg : distanceToTop(r0, mu);
  // From above the top the air begins where the ray enters it (none: t0 = tmax, no samples).
  float t0 = distanceIntoTop(r0, mu, tmax);
  float c = dot(d, u_sunDirection);
  float pR = phaseRayleigh(c);
  float pM = phaseMie(c);
  const int N = 32;
  vec3 L = vec3(0.0);
  vec3 thr = vec3(1.0);
  float tPrev = t0;
  for (int i = 0; i < N; ++i) {
    float f1 = float(i + 1) / float(N);
    float t1 = t0 + (tmax - t0) * f1 * f1;
    float dt = t1 - tPrev;
    float t = tPrev + 0.3 * dt;
    tPrev = t1;
    vec3 P = vec3(0.0, 0.0, r0) + t * d;
    float r = length(P);
    float mus = dot(P, u_sunDirection) / r;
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
    float mus = dot(normalize(P), u_sunDirection);
    L += thr * u_toa * transmittance(RB, mus) * max(mus, 0.0) * ALBEDO / SKYSVD_PI;
  } else {
    float limb = skysvd_sun_limb(d, u_sunDirection, u_sunRadius, u_limbU);
    if (limb > 0.0) {
      float k = 1.0 / (SKYSVD_PI * u_sunRadius * u_sunRadius * (1.0 - u_limbU / 3.0));
      L += earthShadow(r0, u_sunDirection.z) * transmittance(r0, u_sunDirection.z) * u_toa * k * limb;
    }
  }
  o_color = viewer_display(L);
}
