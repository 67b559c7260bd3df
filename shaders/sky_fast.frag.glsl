#version 300 es
// sky_fast.frag.glsl — pass 2 of the fast sky (perspective cameras): the perspective ray of
// the pixel and one filtered fetch of the display map (skysvd_display_map.glsl). The sun disc
// is not in the map: the renderer draws it afterwards over a small quad with the exact pass
// (sun_quad.vert.glsl + sky.frag.glsl).
precision highp float;
precision highp int;
#include "skysvd_common.glsl"
#include "skysvd_lookup.glsl"
#include "skysvd_sky.glsl"
#include "skysvd_display_map.glsl"
out vec4 o_color;
void main() {
  // No projection switch here: under software rasterisers both sides of a branch cost.
  vec2 uv = (gl_FragCoord.xy - u_viewport.xy) / u_viewport.zw;
  vec3 d = skysvd_perspective_ray(uv * 2.0 - 1.0, u_forward, u_right, u_up, u_tanHalf);
  o_color = vec4(skysvd_display_map_lookup(d, u_sunBearing), 1.0);
}
