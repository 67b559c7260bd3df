#version 450 core
// Vulkan-style GLSL: shaders/sun_quad.vert.glsl translated from GLSL ES 3.00 by skysvd-shaders; do not edit.
// sun_quad.vert.glsl — a screen-space rectangle (two triangles, draw 6 vertices, no buffers)
// around the sun's disc, for the exact sky pass (sky.frag.glsl) over the fast one.
layout(std140, set = 0, binding = 0) uniform sun_quad_vert_uniforms {
  vec4 u_sunQuad;  // centre x, y and half width, half height, in normalised device coordinates
};
const vec2 SKYSVD_QUAD[6] = vec2[6](vec2(-1.0, -1.0), vec2(1.0, -1.0), vec2(1.0, 1.0),
                                    vec2(-1.0, -1.0), vec2(1.0, 1.0), vec2(-1.0, 1.0));
void main() {
  gl_Position = vec4(u_sunQuad.xy + SKYSVD_QUAD[gl_VertexIndex] * u_sunQuad.zw, 0.0, 1.0);
}
