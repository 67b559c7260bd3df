#version 300 es
// ground.vert.glsl — a polar mesh of the visible spherical cap around the nadir, drawn with
// multiplicative blending over the sky: every vertex lies on the planet, so nothing is drawn
// above the model's horizon; the modulation fades out with distance. A decoration.
in vec2 a_grid;               // (ring fraction 0..1, azimuth radians)
uniform vec3 u_forward;
uniform vec3 u_right;
uniform vec3 u_up;
uniform vec2 u_tanHalf;
uniform float u_altitude;
uniform float u_bottomRadius;
uniform float u_groundMax;    // arc distance of the outermost ring (m)
uniform vec2 u_camPos;
uniform float u_terrain;      // modulation strength
uniform float u_terrainFadeK; // log2(e) / fade distance (1/m)
out vec2 v_tex;
out float v_fade;
void main() {
  float h = max(u_altitude, 0.5);
  float s = h * (pow(1.0 + u_groundMax / h, a_grid.x) - 1.0);
  float g = s / u_bottomRadius;
  vec2 dir = vec2(sin(a_grid.y), cos(a_grid.y));
  // position relative to the camera (x east, y north, z up); 1 - cos g written stably
  float sg = sin(g);
  float omc = 2.0 * sin(0.5 * g) * sin(0.5 * g);
  vec3 p = vec3(u_bottomRadius * sg * dir, -h - u_bottomRadius * omc);
  v_tex = u_camPos + s * dir;
  // distance fade (and a slow large-scale undulation of the modulation strength), per vertex
  float undulate = 1.0 + 0.25 * sin(v_tex.x * 1.9e-4 + 1.3 * sin(v_tex.y * 1.3e-4));
  v_fade = u_terrain * undulate * exp2(-length(p) * u_terrainFadeK);
  float w = dot(p, u_forward);
  gl_Position = vec4(dot(p, u_right) / u_tanHalf.x, dot(p, u_up) / u_tanHalf.y, w - 2.0, w);
}
