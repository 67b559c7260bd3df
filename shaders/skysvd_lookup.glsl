// skysvd_lookup.glsl — radiance of a reconstructed sky map in a direction (GLSL ES 3.00 and
// 3.30; needs skysvd_common.glsl before it): the runtime's SkyMap::radiance, bilinear between
// exact texel fetches.

uniform highp sampler2D u_skyMap;  // the reconstruction: columns (relative azimuth) x rows (elevation)
uniform float u_rowScale;          // row_scale at the viewpoint: radiance = u_rowScale * texel
uniform float u_horizon;           // elevation of the geometric horizon at the viewpoint, rad (<= 0)
uniform float u_space;             // from above the atmosphere: the elevation (rad, < 0) above which
                                   // the view is space (radiance 0); 0 inside it (no such elevation)

vec3 skysvd_sky_texel(ivec2 p) {
  return texelFetch(u_skyMap, p, 0).rgb;
}

// Radiance (W m^-2 sr^-1, linear sRGB) at a relative azimuth and an elevation (rad); 0 above
// u_space (SkyMap::radiance: the texels' interpolant would carry the limb's light into space).
vec3 skysvd_sky_radiance(float relative_azimuth_rad, float elevation_rad) {
  if (u_space < 0.0 && elevation_rad > u_space) return vec3(0.0);
  vec2 size = vec2(textureSize(u_skyMap, 0));
  vec2 coord = vec2(skysvd_azimuth_coord(relative_azimuth_rad, size.x),
                    skysvd_elevation_coord(elevation_rad, u_horizon, size.y));
  vec4 c = skysvd_bilinear_cell(coord, size);
  ivec2 p = ivec2(c.xy);
  vec3 top = mix(skysvd_sky_texel(p), skysvd_sky_texel(p + ivec2(1, 0)), c.z);
  vec3 bottom = mix(skysvd_sky_texel(p + ivec2(0, 1)), skysvd_sky_texel(p + ivec2(1, 1)), c.z);
  return u_rowScale * mix(top, bottom, c.w);
}
