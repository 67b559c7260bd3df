#version 300 es
// divider.frag.glsl — the split screen's divider line.
precision mediump float;
out vec4 o_color;
void main() { o_color = vec4(1.0, 1.0, 1.0, 0.85); }
