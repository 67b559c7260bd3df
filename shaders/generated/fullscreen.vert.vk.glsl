#version 450 core
// Vulkan-style GLSL: shaders/fullscreen.vert.glsl translated from GLSL ES 3.00 by skysvd-shaders; do not edit.
// fullscreen.vert.glsl — one triangle covering the viewport (draw 3 vertices, no buffers).
const vec2 SKYSVD_CORNERS[3] = vec2[3](vec2(-1.0, -1.0), vec2(3.0, -1.0), vec2(-1.0, 3.0));
void main() {
  gl_Position = vec4(SKYSVD_CORNERS[gl_VertexIndex], 0.0, 1.0);
}
