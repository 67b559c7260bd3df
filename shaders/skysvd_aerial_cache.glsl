// skysvd_aerial_cache.glsl — the aerial perspective of a viewpoint cached in two small 3-D
// textures (GLSL ES 3.00 and 3.30; needs skysvd_common.glsl, skysvd_lookup.glsl (u_horizon)
// and skysvd_aerial.glsl (u_aerialGeometry, the view ray) before it): a surface costs the view
// ray's geometry and two filtered fetches instead of skysvd_aerial_surface's whole chain (28
// texel fetches and three powers).
// aerial_cache.frag.glsl fills the cache once per viewpoint from skysvd_aerial_surface
// itself, so the cache holds the model's own values at its texels and the hardware's trilinear
// filter interpolates between them (the renderer's SkyRenderer.aerialCacheUniforms).
//
// Layout: texel (i, j, k), texel centres at integers, holds the surface's in-scatter divided by
// u_aerialCache.y (rgb; the viewpoint's row scale makes it O(1), safe in half floats) and its
// transmittance (rgb) at
//   relative azimuth  theta_i = pi (f + f^2) / 2, f = i / (size.x - 1) (the sky map's "quadratic"
//                     mapping: dense toward the sun, where the aerosol's forward peak lies),
//   elevation         e_j of the "horizon-sqrt" mapping with size.y rows at u_horizon (dense at
//                     the horizon, where the far terrain is; the horizon between the middle rows),
//   distance          d_k = (u_k + u_k^2) / 2 S(e_j), u_k = k / (size.z - 1), S(e) = min(the
//                     ray's length in the air, to the ground or the top of the atmosphere, D)
//                     (skysvd_aerial_cache_span), D = u_aerialCache.x the farthest distance
//                     cached (m): layers twice as dense at the eye as at the span's end.
// With the model's own aerial grid's counts (the renderer's default) the texels' directions are
// the fraction's rows and columns, so the cache holds its values where it has them. In front
// of a surface the air's values are continuous in direction and distance: a surface on the
// ground keeps its distance short of where its ray meets the ground, so no texel holds the
// ground's own reflection, and a direction's values stop changing there. Measured along each
// direction's own span, neighbouring directions meet the ground at the same layer (the
// runtime's rule for the fraction's ground rows), so trilinear interpolation never crosses that
// bend. Measured on the viewer's terrain against the uncached lookup (docs/aerial-perspective.md
// "The cache"): layers over 0..D for every direction 2.1-2.3 codes off on average where the
// terrain lies near its rays' ends; layers at u S, 6 % of the sky's radiance low 5 km up a
// 37 deg ray from the ground (the air thins along it, its in-scatter gathered near the eye);
// at u^2 S slightly worse on the terrain; u on ground rays and u^2 on sky rays up to 47 codes
// in the horizon's cell (one layer coordinate, two meanings). A distance beyond D reads D's
// values: choose D to cover the scene.

uniform highp sampler3D u_aerialCacheInscatter;
uniform highp sampler3D u_aerialCacheTransmittance;
uniform vec4 u_aerialCache;  // x: D, the farthest distance cached (m); y: the in-scatter's scale (the fill's divisor)

// The distance (m) a direction's layers span: the view ray's length in the air, to the ground or
// the top, but at most D.
float skysvd_aerial_cache_span(SkysvdAerialRay ray) {
  return ray.length > 0.0 ? min(ray.length, u_aerialCache.x) : u_aerialCache.x;
}

// The layer coordinate u in [0, 1] of a segment x in [0, 1] of the span, the inverse of
// x = (u + u^2) / 2: layers twice as dense at the eye as at the span's end.
float skysvd_aerial_cache_layer(float x) {
  return 0.5 * (sqrt(1.0 + 8.0 * x) - 1.0);
}

// The segment (relative azimuth rad, elevation rad, distance m) of texel (i, j) of layer k of a
// cache of grid = (azimuths, elevations, layers): the layout above, the inverses of
// skysvd_azimuth_coord, skysvd_elevation_coord (axes.rs azimuth_at_coord, elevation_at_coord)
// and skysvd_aerial_cache_layer. aerial_cache.frag.glsl fills texel ijk with
// skysvd_aerial_surface there.
vec3 skysvd_aerial_cache_segment(vec3 ijk, vec3 grid) {
  vec3 f = ijk / (grid - 1.0);
  float azimuth = 0.5 * SKYSVD_PI * (f.x + f.x * f.x);
  float a = 2.0 * f.y - 1.0;
  float elevation = a >= 0.0 ? u_horizon + (SKYSVD_HALF_PI - u_horizon) * a * a
                             : u_horizon - (u_horizon + SKYSVD_HALF_PI) * a * a;
  float d = 0.5 * (f.z + f.z * f.z) * skysvd_aerial_cache_span(skysvd_aerial_ray(elevation));
  return vec3(azimuth, elevation, d);
}

// The cache's texture coordinate of a segment (texel centres at (index + 0.5) / size).
vec3 skysvd_aerial_cache_coord(float relative_azimuth_rad, float elevation_rad, float distance_m) {
  vec3 size = vec3(textureSize(u_aerialCacheInscatter, 0));
  SkysvdAerialRay ray = skysvd_aerial_ray(elevation_rad);
  float x = skysvd_aerial_cache_layer(clamp(distance_m / skysvd_aerial_cache_span(ray), 0.0, 1.0));
  vec3 coord = vec3(skysvd_azimuth_coord(relative_azimuth_rad, size.x),
                    skysvd_elevation_coord(elevation_rad, u_horizon, size.y),
                    x * (size.z - 1.0));
  return (coord + 0.5) / size;
}

// In-scatter (W m^-2 sr^-1, linear sRGB) and transmittance in front of a surface at distance_m
// along the view ray at a relative azimuth and an elevation (rad): skysvd_aerial_surface
// interpolated from the cache.
void skysvd_aerial_cached(float relative_azimuth_rad, float elevation_rad, float distance_m,
                          out vec3 inscatter, out vec3 transmittance) {
  vec3 uvw = skysvd_aerial_cache_coord(relative_azimuth_rad, elevation_rad, distance_m);
  inscatter = u_aerialCache.y * texture(u_aerialCacheInscatter, uvw).rgb;
  transmittance = texture(u_aerialCacheTransmittance, uvw).rgb;
}

// A surface of radiance `surface` at eye_to_point_m (world frame, m) seen through the air
// from the cache: surface T + L_in (skysvd_aerial_apply's cached twin).
vec3 skysvd_aerial_cached_apply(vec3 surface, vec3 eye_to_point_m, vec2 sun_bearing_sincos) {
  vec2 angles = skysvd_relative_angles(eye_to_point_m, sun_bearing_sincos);
  vec3 inscatter;
  vec3 transmittance;
  skysvd_aerial_cached(angles.x, angles.y, length(eye_to_point_m), inscatter, transmittance);
  return surface * transmittance + inscatter;
}
