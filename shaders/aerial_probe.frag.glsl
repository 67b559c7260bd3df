#version 300 es
// aerial_probe.frag.glsl — the aerial perspective at listed segments, for tests and CPU-side
// queries: fragment x reads (relative azimuth rad, elevation rad, distance m) from
// u_segments texel (x, y) and writes the in-scatter (W m^-2 sr^-1; u_output 0) or the
// transmittance (u_output 1) of skysvd_aerial.glsl into a float target of the same size; with
// SKYSVD_AERIAL_PROBE_CACHE defined, those in front of a surface read from the viewpoint's
// cache (skysvd_aerial_cache.glsl).
precision highp float;
precision highp int;
#include "skysvd_common.glsl"
#include "skysvd_lookup.glsl"
#include "skysvd_aerial.glsl"
#ifdef SKYSVD_AERIAL_PROBE_CACHE
#include "skysvd_aerial_cache.glsl"
#endif
uniform highp sampler2D u_segments;
uniform int u_output;
out vec4 o_color;
void main() {
  vec3 segment = texelFetch(u_segments, ivec2(gl_FragCoord.xy), 0).xyz;
  vec3 inscatter;
  vec3 transmittance;
#ifdef SKYSVD_AERIAL_PROBE_CACHE
  skysvd_aerial_cached(segment.x, segment.y, segment.z, inscatter, transmittance);
#else
  skysvd_aerial_perspective(segment.x, segment.y, segment.z, inscatter, transmittance);
#endif
  o_color = vec4(u_output == 0 ? inscatter : transmittance, 1.0);
}
