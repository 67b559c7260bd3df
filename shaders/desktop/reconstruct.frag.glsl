#version 330 core
// desktop/reconstruct.frag.glsl (GLSL 3.30) — pass 1: one fragment per sky-map texel into a float target of
// columns x rows (skysvd_reconstruct.glsl).
#include "../skysvd_common.glsl"
#include "../skysvd_reconstruct.glsl"
layout(location = 0) out vec4 o_color;
void main() {
  o_color = vec4(skysvd_reconstruct(ivec2(gl_FragCoord.xy)), 1.0);
}
