#version 300 es
// heightfield.frag.glsl — the viewer's heightfield, pass 1 (once): texel (i, j) of an
// N x N float target holds (altitude m, ground cover, 0, 0) at the terrain point
// start + (i, j) spacing (terrain_noise.glsl): the CPU renderer's sampling grid, so that the
// texture's bilinear interpolant is its surface.
precision highp float;
precision highp int;
#include "../skysvd_common.glsl"
#include "terrain_noise.glsl"
uniform vec2 u_gridStart;  // start (m), spacing (m)
out vec4 o_color;
void main() {
  vec2 xy = u_gridStart.x + floor(gl_FragCoord.xy) * u_gridStart.y;
  o_color = vec4(terrain_altitude(xy), terrain_cover(xy), 0.0, 0.0);
}
