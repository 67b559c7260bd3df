#version 300 es
// transmittance.frag.glsl — the comparison renderer's transmittance LUT (256 x 64, 40 steps).
precision highp float;
#include "../skysvd_common.glsl"
#include "atmosphere.glsl"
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
