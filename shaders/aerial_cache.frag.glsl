#version 300 es
// aerial_cache.frag.glsl — fills one distance layer of the aerial-perspective cache
// (skysvd_aerial_cache.glsl's layout): fragment (i, j) of layer u_cacheLayer writes
// skysvd_aerial_surface at the texel's segment (skysvd_aerial_cache_segment), the
// in-scatter divided by u_aerialCache.y to location 0, the transmittance to location 1.
precision highp float;
precision highp int;
#include "skysvd_common.glsl"
#include "skysvd_lookup.glsl"
#include "skysvd_aerial.glsl"
#include "skysvd_aerial_cache.glsl"
uniform vec3 u_cacheGrid;  // columns, rows, layers of the cache (u_aerialCache: D, the scale)
uniform float u_cacheLayer;
layout(location = 0) out vec4 o_inscatter;
layout(location = 1) out vec4 o_transmittance;

void main() {
  vec3 segment = skysvd_aerial_cache_segment(vec3(floor(gl_FragCoord.xy), u_cacheLayer), u_cacheGrid);
  vec3 inscatter;
  vec3 transmittance;
  skysvd_aerial_surface(segment.x, segment.y, segment.z, inscatter, transmittance);
  o_inscatter = vec4(inscatter / u_aerialCache.y, 1.0);
  o_transmittance = vec4(transmittance, 1.0);
}
