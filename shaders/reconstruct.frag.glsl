#version 300 es
// reconstruct.frag.glsl — pass 1: one fragment per sky-map texel into a float target of
// columns x rows (skysvd_reconstruct.glsl).
precision highp float;
precision highp int;
#include "skysvd_common.glsl"
#include "skysvd_reconstruct.glsl"
out vec4 o_color;
void main() {
  o_color = vec4(skysvd_reconstruct(ivec2(gl_FragCoord.xy)), 1.0);
}
