#version 330 core
// desktop/sky.frag.glsl (GLSL 3.30) — pass 2: the sky through a camera into an 8-bit target (skysvd_sky.glsl).
#include "../skysvd_common.glsl"
#include "../skysvd_lookup.glsl"
#include "../skysvd_sky.glsl"
layout(location = 0) out vec4 o_color;
void main() {
  vec3 d = skysvd_camera_ray(gl_FragCoord.xy);
  o_color = vec4(skysvd_display(u_exposure * skysvd_sky_and_sun(d)), 1.0);
}
