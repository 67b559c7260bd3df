#version 300 es
// terrain.vert.glsl — the viewer's terrain mesh (CDLOD, Strugar 2009): each instance is one
// square node of the quadtree over the terrain's disc, a grid of G x G cells plus a skirt; the
// CPU picks the nodes (viewer.js). Odd grid vertices slide onto the even ones as the distance
// grows through the node's morph range, so at its far end a node has its parent's grid and
// nothing pops; the skirt (one ring pushed down) hides cracks. Each vertex carries the
// surface's normal and albedo at its node's level of detail (the heightfield's mip level whose
// texels are the node's cells: the fragments need no texture, which a software rasteriser
// filters slowly), and is lit at its own altitude and local sun elevation from the model's
// tables (u_light): the sun's irradiance and the sky's SH; and the aerial perspective of the
// segment from the eye to the vertex, interpolated over the triangles: with TERRAIN_AERIAL 3
// (the viewer's default) from the viewpoint's cache (skysvd_aerial_cache.glsl: two filtered
// fetches), with 1 by skysvd_aerial.glsl's whole lookup.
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
#include "../skysvd_aerial_cache.glsl"
#include "terrain_surface.glsl"
layout(location = 0) in vec2 a_grid;   // grid index 0..G (-1 and G + 1: the skirt)
layout(location = 1) in vec4 a_node;   // per node: origin relative to the eye (x, y) m, size m, texture LOD
layout(location = 2) in vec4 a_morph;  // per node: origin in terrain coordinates (x, y) m, morph start m, 1 / morph length
uniform float u_grid;        // G
uniform vec3 u_forward;
uniform vec3 u_right;
uniform vec3 u_up;
uniform vec2 u_tanHalf;
uniform vec2 u_depth;        // near, far (m)
uniform vec3 u_sunDirection; // unit vector toward the sun (world frame)
uniform vec2 u_sunBearing;   // (sin, cos) of the sun's bearing
// The model's light at a point, per frame: 10 blocks of N columns (SH coefficients 0..8 of
// the sky in the world frame, the sun's irradiance) x the model's altitude rows; within a
// block, column j is the local sun elevation lo + j (hi - lo) / (N - 1).
uniform highp sampler2D u_light;
uniform vec4 u_lightAxis;    // altitude min, max (m), local sun elevation lo, hi (rad)
uniform vec4 u_albedo;        // linear rgb of a uniform ground; w = 1: the ground cover's instead
out vec3 v_normal;            // world frame, with the planet's curvature
out vec3 v_sunLight;          // albedo E_sun / pi
out vec3 v_skyLight;          // albedo E_sky / pi
out vec3 v_inscatter;
out vec3 v_transmittance;
#if TERRAIN_AERIAL == 2 || TERRAIN_DISTANCE
out vec3 v_rel;
out float v_height;
#endif

vec4 heightfield(vec2 xy) {
  return textureLod(u_heightfield, terrain_uv(xy), a_node.w);
}

// Block k of u_light at a light coordinate: bilinear in (local sun elevation, the model's
// altitude coordinate sqrt((h - min) / (max - min))), the model's own rule along the rows.
vec3 light(float k, vec2 coord) {
  vec2 size = vec2(textureSize(u_light, 0));
  float n = size.x / 10.0;
  return textureLod(u_light, vec2(k * n + coord.x * (n - 1.0) + 0.5, coord.y * (size.y - 1.0) + 0.5) / size, 0.0).rgb;
}

// Sky irradiance on a normal n of the point's own frame from the SH: E(n) = sum A_l L_lm
// Y_lm(n), A = pi, 2 pi / 3, pi / 4 (Ramamoorthi & Hanrahan 2001; the package's sh9Irradiance).
vec3 sky_irradiance(vec3 n, vec2 coord) {
  vec3 e = 0.8862269 * light(0.0, coord)
         + 1.0233267 * (n.y * light(1.0, coord) + n.z * light(2.0, coord) + n.x * light(3.0, coord))
         + 0.8580855 * (n.x * n.y * light(4.0, coord) + n.y * n.z * light(5.0, coord) + n.x * n.z * light(7.0, coord))
         + 0.2477079 * (3.0 * n.z * n.z - 1.0) * light(6.0, coord)
         + 0.4290428 * (n.x * n.x - n.y * n.y) * light(8.0, coord);
  return max(e, vec3(0.0));
}

// Linear albedo of the ground cover: meadow, forest and bare soil by the cover noise, rock on
// slopes steeper than about 30 deg, snow above about 2.4 km on gentler ones; toward the disc's
// edge the grey 0.1 of the model's own flat ground (the earth preset's), which lies beyond it.
vec3 terrain_cover_albedo(float height_m, float slope, float cover, float rho) {
  vec3 meadow = vec3(0.050, 0.080, 0.028);
  vec3 forest = vec3(0.028, 0.045, 0.020);
  vec3 soil = vec3(0.120, 0.090, 0.060);
  vec3 rock = vec3(0.160, 0.145, 0.125);
  vec3 snow = vec3(0.750, 0.770, 0.800);
  vec3 a = mix(mix(meadow, forest, smoothstep(0.35, 0.65, cover)), soil, smoothstep(0.75, 0.95, cover));
  a = mix(a, rock, smoothstep(0.4, 0.75, slope));
  float snowLine = 2400.0 + 500.0 * (cover - 0.5);
  a = mix(a, snow, smoothstep(snowLine, snowLine + 250.0, height_m) * (1.0 - smoothstep(0.55, 0.95, slope)));
  return mix(a, vec3(0.1), smoothstep(0.75 * u_terrain.y, u_terrain.y, rho));
}

void main() {
  float spacing = a_node.z / u_grid;
  vec2 grid = clamp(a_grid, 0.0, u_grid);
  float skirt = grid == a_grid ? 0.0 : 1.0;
  // Morph factor from the distance of the unmorphed vertex.
  vec2 rel0 = a_node.xy + grid * spacing;
  vec3 p0 = terrain_position(rel0, terrain_height_gradient(heightfield(a_morph.xy + grid * spacing), rel0).x);
  float morph = clamp((length(p0) - a_morph.z) * a_morph.w, 0.0, 1.0);
  grid -= fract(0.5 * grid) * 2.0 * morph;
  vec2 local = grid * spacing;
  vec2 rel = a_node.xy + local;
  vec4 t = heightfield(a_morph.xy + local);
  vec3 hg = terrain_height_gradient(t, rel);
  vec3 p = terrain_position(rel, hg.x) - vec3(0.0, 0.0, 2.0 * spacing * skirt);
  // The point's own zenith is the eye's tilted by rel / R: its local sun elevation.
  vec3 up = normalize(vec3(rel / u_terrain.z, 1.0));
  float sunElevation = asin(clamp(dot(u_sunDirection, up), -1.0, 1.0));
  vec2 coord = vec2(clamp((sunElevation - u_lightAxis.z) / (u_lightAxis.w - u_lightAxis.z), 0.0, 1.0),
                    sqrt(clamp((hg.x - u_lightAxis.x) / (u_lightAxis.y - u_lightAxis.x), 0.0, 1.0)));
  v_normal = terrain_normal(hg.yz, rel);
  vec3 albedo = mix(u_albedo.rgb, terrain_cover_albedo(hg.x, length(hg.yz), t.w, length(a_morph.xy + local)), u_albedo.w) / SKYSVD_PI;
  v_sunLight = albedo * light(9.0, coord);
  v_skyLight = albedo * sky_irradiance(normalize(vec3(-hg.yz, 1.0)), coord);
#if TERRAIN_AERIAL == 2 || TERRAIN_DISTANCE
  v_rel = p;
  v_height = hg.x;
#endif
#if TERRAIN_AERIAL == 1
  vec2 angles = skysvd_relative_angles(p, u_sunBearing);
  skysvd_aerial_surface(angles.x, angles.y, length(p), v_inscatter, v_transmittance);
#elif TERRAIN_AERIAL == 3
  vec2 angles = skysvd_relative_angles(p, u_sunBearing);
  skysvd_aerial_cached(angles.x, angles.y, length(p), v_inscatter, v_transmittance);
#else
  v_inscatter = vec3(0.0);
  v_transmittance = vec3(1.0);
#endif
  float w = dot(p, u_forward);
  float z = w * (u_depth.y + u_depth.x) / (u_depth.y - u_depth.x) - 2.0 * u_depth.y * u_depth.x / (u_depth.y - u_depth.x);
  gl_Position = vec4(dot(p, u_right) / u_tanHalf.x, dot(p, u_up) / u_tanHalf.y, z, w);
}
