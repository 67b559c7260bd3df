#version 330 core
// desktop/probe.frag.glsl (GLSL 3.30) — the sky-map lookup at listed directions, for tests and CPU-side queries:
// fragment x reads (relative azimuth, elevation) in rad from u_directions texel (x, y) and
// writes the radiance (W m^-2 sr^-1) into a float target of the same size.
#include "../skysvd_common.glsl"
#include "../skysvd_lookup.glsl"
uniform highp sampler2D u_directions;
layout(location = 0) out vec4 o_color;
void main() {
  vec2 angles = texelFetch(u_directions, ivec2(gl_FragCoord.xy), 0).xy;
  o_color = vec4(skysvd_sky_radiance(angles.x, angles.y), 1.0);
}
