// skysvd_display_map.glsl — the display map of the fast sky pass (GLSL ES 3.00 and 3.30; needs
// skysvd_common.glsl before it): the displayed sky, sRGB(1 - e^-(exposure radiance)), resampled
// once per frame into a small texture over (relative azimuth, elevation), so that drawing a
// pixel is a ray, an arctangent, four square roots and one hardware-filtered fetch.
//
// Layout of a map of W columns x H rows (H even, n = H / 2), texel centres at integers:
//   column x = F(theta) (W - 1), F the sky map's "quadratic" azimuth mapping
//     (f = (sqrt(1 + 8 theta / pi) - 1) / 2, finest toward the sun);
//   row y from t = tan(elevation / 2) = d_z / (1 + |d_xy|) (no trigonometry per pixel; even
//     steps in elevation at the zenith), the horizon t_h = tan(horizon / 2) at the seam between
//     rows n - 1 and n: above, y = n + (n - 1) ((t - t_h) / (1 - t_h))^(1/4); below,
//     y = n - 1 - (n - 1) ((t_h - t) / (1 + t_h))^(1/4). The fourth root crowds the rows at
//     the horizon, where the sky map's first cell on each side blends ground and sky (a
//     radiance ratio of 100 or more within a fraction of a degree) and the tone curve is far
//     from linear across it.
// Rows n - 1 and n both hold the horizon, one seen from each side, so a lookup never filters
// across it.

uniform highp sampler2D u_displayMap;  // W x H display values (sRGB, RGBA8), linear filtering
uniform vec4 u_displayMapSize;         // W, H, 1 / W, 1 / H
uniform vec3 u_horizonT;               // t_h = tan(horizon / 2), 1 / (1 - t_h), 1 / (1 + t_h)

// Texture coordinate (s, t) of the display map in the direction d (unit, world frame) for a sun
// at the bearing whose (sin, cos) is sun_bearing_sincos: theta = atan(|d x s|, d . s) on the
// horizontal plane (the sky's mirror symmetry).
vec2 skysvd_display_map_coord(vec3 d, vec2 sun_bearing_sincos) {
  float rx = d.y * sun_bearing_sincos.y + d.x * sun_bearing_sincos.x;
  float ry = d.x * sun_bearing_sincos.y - d.y * sun_bearing_sincos.x;
  float theta = atan(abs(ry), rx);  // the zenith and nadir (rx = ry = 0): any column is right
  float f = 0.5 * sqrt(1.0 + (8.0 / SKYSVD_PI) * theta) - 0.5;
  float n = 0.5 * u_displayMapSize.y;
  float w = d.z / (1.0 + length(d.xy)) - u_horizonT.x;
  float a = sqrt(sqrt(abs(w) * (w >= 0.0 ? u_horizonT.y : u_horizonT.z))) * (n - 1.0);
  float row = w >= 0.0 ? n + a : n - 1.0 - a;
  return (vec2(f * (u_displayMapSize.x - 1.0), row) + 0.5) * u_displayMapSize.zw;
}

// (relative azimuth, elevation) in rad of the display-map texel (column, row) (integers), the
// inverse of skysvd_display_map_coord; horizon_rad: the horizon's elevation (<= 0). The horizon
// rows give the horizon itself, each on its own side.
vec2 skysvd_display_map_angles(vec2 texel, float horizon_rad) {
  float f = texel.x / (u_displayMapSize.x - 1.0);
  float theta = 0.5 * SKYSVD_PI * (f + f * f);
  float n = 0.5 * u_displayMapSize.y;
  bool above = texel.y >= n;
  float a = above ? (texel.y - n) / (n - 1.0) : (n - 1.0 - texel.y) / (n - 1.0);
  float a4 = (a * a) * (a * a);
  float t = above ? u_horizonT.x + a4 * (1.0 - u_horizonT.x) : u_horizonT.x - a4 * (1.0 + u_horizonT.x);
  float e = 2.0 * atan(t);
  // 2 atan(tan(horizon / 2)) may round to the other side of the horizon: keep each row on its own.
  return vec2(theta, above ? max(e, horizon_rad) : min(e, horizon_rad));
}

// The display value (sRGB in [0, 1], before the 8-bit rounding) in direction d from the map.
vec3 skysvd_display_map_lookup(vec3 d, vec2 sun_bearing_sincos) {
  return texture(u_displayMap, skysvd_display_map_coord(d, sun_bearing_sincos)).rgb;
}
