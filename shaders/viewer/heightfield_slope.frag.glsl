#version 300 es
// heightfield_slope.frag.glsl — the viewer's heightfield, pass 2 (once): (altitude m,
// da/dx, da/dy, ground cover) per texel, the slopes by central differences one sample either
// side (clamped at the grid's edge, where the ground is flat): their bilinear interpolant is
// the CPU renderer's gradient (central differences of the surface one spacing either side),
// and the normal is normalize(-da/dx, -da/dy, 1).
precision highp float;
precision highp int;
uniform highp sampler2D u_heights;  // pass 1: N x N, (altitude, cover)
uniform float u_spacing_m;
out vec4 o_color;
void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  ivec2 last = textureSize(u_heights, 0) - 1;
  vec2 here = texelFetch(u_heights, p, 0).xy;
  float east = texelFetch(u_heights, ivec2(min(p.x + 1, last.x), p.y), 0).x;
  float west = texelFetch(u_heights, ivec2(max(p.x - 1, 0), p.y), 0).x;
  float north = texelFetch(u_heights, ivec2(p.x, min(p.y + 1, last.y)), 0).x;
  float south = texelFetch(u_heights, ivec2(p.x, max(p.y - 1, 0)), 0).x;
  o_color = vec4(here.x, vec2(east - west, north - south) / (2.0 * u_spacing_m), here.y);
}
