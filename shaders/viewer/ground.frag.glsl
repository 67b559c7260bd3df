#version 300 es
// ground.frag.glsl — the field texture's factor around 1 (multiplied into the displayed colour).
precision highp float;
uniform highp sampler2D u_terrainTex;
in vec2 v_tex;
in float v_fade;
out vec4 o_color;
void main() {
  vec3 m = texture(u_terrainTex, v_tex * (1.0 / 2400.0)).rgb * 2.0 - 1.0;
  o_color = vec4(1.0 + v_fade * m, 1.0);
}
