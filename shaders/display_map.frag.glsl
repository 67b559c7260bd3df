#version 300 es
// display_map.frag.glsl — pass 1b of the fast sky: one fragment per display-map texel
// (skysvd_display_map.glsl) into an 8-bit (or half-float) target of W x H: the exact lookup of
// the sky map (skysvd_lookup.glsl) at the texel's direction, exposure, 1 - e^-x, sRGB.
precision highp float;
precision highp int;
#include "skysvd_common.glsl"
#include "skysvd_lookup.glsl"
#include "skysvd_display_map.glsl"
uniform float u_exposure;  // linear multiplier: x = exposure * radiance
out vec4 o_color;
void main() {
  vec2 angles = skysvd_display_map_angles(floor(gl_FragCoord.xy), u_horizon);
  o_color = vec4(skysvd_display(u_exposure * skysvd_sky_radiance(angles.x, angles.y)), 1.0);
}
