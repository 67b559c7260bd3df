#version 300 es
// multiscatter.frag.glsl — Hillaire's isotropic multiple-scattering LUT Psi_ms(height, cos sun
// zenith) for unit illuminance: second-order luminance L2 and transfer f_ms averaged over 64
// directions, Psi = L2 / (1 - f_ms).
precision highp float;
#include "../skysvd_common.glsl"
#include "atmosphere.glsl"
#include "transmittance_lookup.glsl"
out vec4 o_color;
void main() {
  vec2 uv = (gl_FragCoord.xy - 0.5) / (MSLUT - 1.0);
  float cs = uv.x * 2.0 - 1.0;
  float hr = max(uv.y, 1e-4) * (RT - RB);
  float r0 = RB + hr;
  vec3 sunDir = vec3(0.0, sqrt(max(0.0, 1.0 - cs * cs)), cs);
  const float ISO = 1.0 / (4.0 * SKYSVD_PI);
  vec3 L2 = vec3(0.0);
  vec3 fms = vec3(0.0);
  const int SQ = 8;
  const int N = 20;
  for (int i = 0; i < SQ; ++i) {
    for (int j = 0; j < SQ; ++j) {
      float phi = 2.0 * SKYSVD_PI * (float(i) + 0.5) / float(SQ);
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
        Ld += thr * transmittance(RB, mus) * max(mus, 0.0) * ALBEDO / SKYSVD_PI;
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
