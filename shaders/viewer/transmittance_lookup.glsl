// transmittance_lookup.glsl — the transmittance LUT of the comparison ray marcher (after atmosphere.glsl).
uniform highp sampler2D u_transLUT;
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
