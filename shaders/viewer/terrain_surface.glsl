// terrain_surface.glsl — the terrain as both stages of terrain.{vert,frag}.glsl see it (GLSL
// ES 3.00; after skysvd_common.glsl): the stored heightfield (heightfield*.frag.glsl, the CPU
// renderer's grid over the terrain's disc; the flat ground beyond it), kept below a ceiling
// under the eye, on the curved planet. Terrain coordinates (m) are east and north of the
// terrain's centre; positions relative to the eye, world frame (x east, y north, z up), m.

uniform highp sampler2D u_heightfield;  // (altitude m, da/dx, da/dy, ground cover), clamp to edge
uniform vec4 u_heightfieldGrid;  // start (m), spacing (m), samples per side, 0
uniform vec4 u_terrain;  // eye altitude (m), disc radius (m), planet radius (m), clearance slope

// Texture coordinate of terrain point xy: the samples at start + i spacing are texel centres.
vec2 terrain_uv(vec2 xy) {
  return ((xy - u_heightfieldGrid.x) / u_heightfieldGrid.y + 0.5) / u_heightfieldGrid.z;
}

// Radius of the flat top of the ceiling: three of the finest mesh cells. The ceiling holds at
// the vertices; the mesh's triangles between them must pass below the eye too.
float terrain_ceiling_flat_m() {
  return 3.0 * u_heightfieldGrid.y;
}

// The ceiling the terrain keeps under the eye at horizontal distance rho from it: 30 m below
// the eye (never below sea level) out to terrain_ceiling_flat_m, then rising with the
// clearance slope: the eye is never inside a hill (the CPU renderer has no ceiling).
float terrain_ceiling(float rho) {
  return max(u_terrain.x - 30.0, 0.0) + u_terrain.w * max(rho - terrain_ceiling_flat_m(), 0.0);
}

// The ceiling's horizontal gradient at rel (where it cuts a hill, the surface's).
vec2 terrain_ceiling_gradient(vec2 rel) {
  float rho = length(rel);
  return rho > terrain_ceiling_flat_m() ? u_terrain.w * rel / rho : vec2(0.0);
}

// Altitude (m) and its horizontal gradient at a stored texel value t and a horizontal offset
// rel from the eye (the ceiling's where it cuts a hill).
vec3 terrain_height_gradient(vec4 t, vec2 rel) {
  float ceiling = terrain_ceiling(length(rel));
  return t.x <= ceiling ? t.xyz : vec3(ceiling, terrain_ceiling_gradient(rel));
}

// The surface point relative to the eye: the planet's surface drops by rho^2 / (2 R) below
// the eye's tangent plane (terrain.rs: the same quadratic).
vec3 terrain_position(vec2 rel, float altitude_m) {
  return vec3(rel, altitude_m - u_terrain.x - dot(rel, rel) / (2.0 * u_terrain.z));
}

// Unit normal (world frame) of the curved surface with the horizontal gradient g at rel:
// normalize(-(g - rel / R), 1).
vec3 terrain_normal(vec2 gradient, vec2 rel) {
  return normalize(vec3(rel / u_terrain.z - gradient, 1.0));
}
