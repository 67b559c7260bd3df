#version 300 es
// sky.frag.glsl — pass 2: the sky through a camera into an 8-bit target (skysvd_sky.glsl).
precision highp float;
precision highp int;
#include "skysvd_common.glsl"
#include "skysvd_lookup.glsl"
#include "skysvd_sky.glsl"
out vec4 o_color;
void main() {
  vec3 d = skysvd_camera_ray(gl_FragCoord.xy);
  o_color = vec4(skysvd_display(u_exposure * skysvd_sky_and_sun(d)), 1.0);
}
