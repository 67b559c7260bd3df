#version 300 es
// terrain.frag.glsl — the viewer's terrain, lit and seen through the air by the model:
//   L_surface = albedo / pi (E_sun max(0, n.s) + E_sky),
// E_sun the sun's irradiance at the point's altitude (the model's sun transmittance times its
// TOA irradiance) and E_sky the sky's irradiance from the model's SH at that altitude (both,
// times albedo / pi, per vertex: terrain.vert.glsl), n the surface's normal (per vertex,
// renormalised); then
//   L = L_surface T + L_in
// with the model's aerial perspective (skysvd_aerial.glsl): per vertex (terrain.vert.glsl; 10
// times fewer lookups than pixels at 1280 x 720) from the viewpoint's cache with TERRAIN_AERIAL 3
// (the viewer's default), by the whole lookup with 1; 2 per pixel, 0 none; then exposure, 1 - e^-x and sRGB as the sky. TERRAIN_DISTANCE 1 writes
// (distance m, height m) instead, for tests.
precision highp float;
precision highp int;
#ifndef TERRAIN_AERIAL
#define TERRAIN_AERIAL 1
#endif
#ifndef TERRAIN_DISTANCE
#define TERRAIN_DISTANCE 0
#endif
#include "../skysvd_common.glsl"
#include "../skysvd_lookup.glsl"
#include "../skysvd_aerial.glsl"
uniform vec3 u_sunDirection;  // unit vector toward the sun (world frame)
uniform vec2 u_sunBearing;    // (sin, cos) of the sun's bearing
uniform float u_exposure;     // x = exposure * radiance
in vec3 v_normal;
in vec3 v_sunLight;
in vec3 v_skyLight;
in vec3 v_inscatter;
in vec3 v_transmittance;
#if TERRAIN_AERIAL == 2 || TERRAIN_DISTANCE
in vec3 v_rel;
in float v_height;
#endif
out vec4 o_color;

void main() {
#if TERRAIN_DISTANCE
  o_color = vec4(length(v_rel), v_height, 0.0, 1.0);
#else
  // albedo (E_sun max(0, n.s) + E_sky) / pi (terrain.rs `surface_radiance`), the albedo / pi
  // factors per vertex.
  vec3 radiance = v_sunLight * max(dot(normalize(v_normal), u_sunDirection), 0.0) + v_skyLight;
#if TERRAIN_AERIAL == 2
  radiance = skysvd_aerial_apply(radiance, v_rel, u_sunBearing);
#else
  radiance = radiance * v_transmittance + v_inscatter;
#endif
  o_color = vec4(skysvd_display(u_exposure * radiance), 1.0);
#endif
}
