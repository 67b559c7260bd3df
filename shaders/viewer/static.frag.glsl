#version 300 es
// static.frag.glsl — the benchmark floor: the same camera and one lookup per pixel into a
// static RGBA8 equirectangular sky texture (u = bearing / 2 pi + 1/2, v = elevation / pi + 1/2).
precision highp float;
#include "../skysvd_common.glsl"
#include "camera.glsl"
uniform highp sampler2D u_staticTex;
out vec4 o_color;
void main() {
  vec3 d = viewer_ray();
  vec2 uv = vec2(atan(d.x, d.y) * (0.5 / SKYSVD_PI) + 0.5, asin(clamp(d.z, -1.0, 1.0)) / SKYSVD_PI + 0.5);
  o_color = texture(u_staticTex, uv);
}
