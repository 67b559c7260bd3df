// skysvd_aerial.glsl — the aerial perspective of a view segment (GLSL ES 3.00 and 3.30; needs
// skysvd_common.glsl and skysvd_lookup.glsl before it): the runtime's AerialVolume::segment and
// aerial_perspective (crates/skysvd-runtime/src/aerial/model.rs), exact texel fetches mixed in
// f32. A surface at distance d along a view ray is seen as
//   L_seen = L_surface T + L_in,  L_in = M (f * M^-1 L_sky(theta, e)),  T = clamp(A exp(-tau), 0, 1),
// f the fraction (per CIE XYZ channel) of the sky's radiance in that direction scattered
// toward the eye over the first d metres (reconstructed once per frame, like the sky map), M
// the XYZ -> linear sRGB matrix, tau the optical depth per CIE XYZ channel at the viewpoint's
// altitude on its own grid (aerial/transmittance.rs), A its fixed XYZ -> rgb transmittance
// matrix (rows sum to 1).
//
// Layouts (texel centres at integers; the renderer uploads both once per viewpoint):
//   u_aerialFraction: 2 (azimuth column i * distance_count + node k) x elevation row j, XYZ f
//     in [0, 1], non-decreasing along k, node 0 = 0; alpha = the length D_j (m) of row j's
//     view ray through the air (from the viewpoint, or from above the atmosphere from where
//     it enters); (2 (i * distance_count + k) + 1) x j: the monotone cubic's slopes df / dx
//     at the node; u_aerialFractionNodes = distance_count;
//   u_aerialDepth: (2 node q) x transmittance row j: XYZ tau, alpha = the length D_j (m) of
//     row j's view ray from the viewpoint (to the ground or the top of the atmosphere);
//     (2 q + 1) x j: the monotone cubic's slopes d tau / dx at the node.
// The fraction's directions are the sky map's mappings with the aerial grid's counts; within
// row j is read at the fraction x_j of its ray, d_a the distance past the pixel's ray's entry
// into the air: a ground row seen from a ground pixel at d_a / D of the pixel's own air path
// (their ground ends aligned), any other row at d_a / D_j; its distance coordinate is
// u_j = sqrt(x_j) (distance_count - 1) (nodes at D_j (k / (n - 1))^2 past the row's entry),
// read with the cubic Hermite between the cell's two nodes; bilinear over (column, row). The transmittance's rows are on Bruneton's ray-length
// mapping, f = 1/2 +- x^(1/1.5) / 2 with x = (d_max - D) / (d_max - d_min) (u_aerialRows), its
// nodes at the fractions x_q = u^1.5 (sky rows), 1 - (1 - u)^1.5 (ground rows) of the row's
// ray, read with the cubic Hermite between nodes; a ground row seen from a ground pixel at the
// fraction d / D of the pixel's ray, any other row at d / D_j; linear over the two rows.

// CIE 1931 XYZ <-> linear sRGB (IEC 61966-2-1, D65; colour.rs), column-major.
const mat3 SKYSVD_XYZ_TO_LINEAR_SRGB = mat3(3.2404542, -0.9692660, 0.0556434,
                                            -1.5371385, 1.8760108, -0.2040259,
                                            -0.4985314, 0.0415560, 1.0572252);
const mat3 SKYSVD_LINEAR_SRGB_TO_XYZ = mat3(0.4124564, 0.2126729, 0.0193339,
                                            0.3575761, 0.7151522, 0.1191920,
                                            0.1804375, 0.0721750, 0.9503041);

uniform highp sampler2D u_aerialFraction;
uniform highp sampler2D u_aerialDepth;
uniform float u_aerialFractionNodes;
uniform vec3 u_aerialGeometry;  // r = bottom + h (m), r^2 - bottom^2 = h (2 bottom + h), top^2 - r^2 (m^2)
uniform vec4 u_aerialRows;      // rho = sqrt(r^2 - bottom^2), H = sqrt(top^2 - bottom^2), top - r, r - bottom (m)
uniform mat3 u_aerialXyzToRgb;  // A: T_rgb = clamp(A T_xyz, 0, 1)

// Both roots below in the form that does not cancel in f32: the near root of
// t^2 + 2 r mu t + (r^2 - R^2) = 0 is c / (-r mu + sqrt(disc)) (product of the roots).
// Distance (m) to the ground along the view ray with direction cosine mu, or -1 if the ray
// misses it (geometry.rs distance_to_ground).
float skysvd_aerial_ground_distance(float mu) {
  float rmu = u_aerialGeometry.x * mu;
  float disc = rmu * rmu - u_aerialGeometry.y;
  return mu < 0.0 && disc >= 0.0 ? u_aerialGeometry.y / (sqrt(disc) - rmu) : -1.0;
}

// A view ray's geometry, computed once per lookup and shared by the fraction and the
// transmittance (per vertex, the lookups would otherwise repeat it four times): its direction
// cosine mu, the distance to the ground (-1 if it misses it) and its length (to the ground or
// the top of the atmosphere; geometry.rs view_ray_length_m), mu the cosine of its angle to
// the viewpoint's zenith.
struct SkysvdAerialRay {
  float mu;
  float ground;
  float length;
  float entry;  // where it enters the air: 0 inside the atmosphere (geometry.rs distance_into_top)
};

SkysvdAerialRay skysvd_aerial_ray(float elevation_rad) {
  SkysvdAerialRay ray;
  ray.mu = sin(elevation_rad);
  ray.ground = skysvd_aerial_ground_distance(ray.mu);
  float rmu = u_aerialGeometry.x * ray.mu;
  float disc = rmu * rmu + u_aerialGeometry.z;
  float q = sqrt(max(disc, 0.0));
  // disc < 0 only from above the atmosphere, for a ray that passes it: length 0 (as
  // geometry.rs distance_to_top).
  ray.length = ray.ground >= 0.0 ? ray.ground
             : disc < 0.0 ? 0.0
             : (ray.mu > 0.0 ? u_aerialGeometry.z / (q + rmu) : q - rmu);
  // From above the top (top^2 - r^2 < 0) the near root, -(top^2 - r^2) / (q - r mu).
  ray.entry = (u_aerialGeometry.z < 0.0 && ray.mu < 0.0 && disc >= 0.0)
            ? -u_aerialGeometry.z / (q - rmu) : 0.0;
  return ray;
}

// Fraction of the ray at transmittance node q of n: u^1.5 (sky rows), 1 - (1 - u)^1.5 (ground).
float skysvd_aerial_node_fraction(bool ground, float q, float n) {
  float u = q / (n - 1.0);
  // v^1.5 as v sqrt(v): a square root costs far less than pow on many GPUs (per vertex).
  float v = ground ? 1.0 - u : u;
  float p = v * sqrt(v);
  return ground ? 1.0 - p : p;
}

// The fraction of a row's ray at which a segment of length d (at most the pixel's ray, pixel_m)
// is read (aerial/transmittance.rs row_fraction): a ground row seen from a ground pixel at
// d / pixel_m, their ground ends aligned; any other row at the same physical distance.
float skysvd_aerial_row_fraction(bool groundRow, bool groundPixel, float d, float pixel_m, float row_m) {
  return (groundRow && groundPixel) ? (pixel_m > 0.0 ? min(d / pixel_m, 1.0) : 1.0)
                                    : (row_m > 0.0 ? min(d / row_m, 1.0) : 1.0);
}

// The cubic Hermite on [x0, x0 + h] at t in [0, 1] (aerial/cubic.rs hermite).
vec3 skysvd_aerial_hermite(vec3 y0, vec3 y1, vec3 m0, vec3 m1, float h, float t) {
  float t2 = t * t;
  float t3 = t2 * t;
  return (2.0 * t3 - 3.0 * t2 + 1.0) * y0 + (t3 - 2.0 * t2 + t) * h * m0
       + (-2.0 * t3 + 3.0 * t2) * y1 + (t3 - t2) * h * m1;
}

// Transmittance (linear sRGB) of the first distance_m of a view ray:
// aerial/transmittance.rs TransmittanceVolume::transmittance, 8 texel fetches.
vec3 skysvd_aerial_ray_transmittance(SkysvdAerialRay ray, float distance_m) {
  vec2 size = vec2(textureSize(u_aerialDepth, 0));
  float n = 0.5 * size.x;
  float rows = size.y;
  float mu = ray.mu;
  bool groundPixel = ray.ground >= 0.0;
  float pixel = ray.length;
  float d = distance_m > 0.0 ? min(distance_m, pixel) : 0.0;
  if (!(d > 0.0)) return vec3(1.0);
  // The pixel's row coordinate (TransmittanceAxes::row_coord).
  float dMin = groundPixel ? u_aerialRows.w : u_aerialRows.z;
  float dMax = groundPixel ? u_aerialRows.x : u_aerialRows.x + u_aerialRows.y;
  float x = (groundPixel && dMax - dMin < 1.0)
      ? (u_horizon - asin(clamp(mu, -1.0, 1.0))) / (u_horizon + 1.5707963)
      : (dMax - pixel) / (dMax - dMin);
  float s = 0.5 * pow(clamp(x, 0.0, 1.0), 1.0 / 1.5);
  float coord = clamp(groundPixel ? 0.5 - s : 0.5 + s, 0.0, 1.0) * (rows - 1.0);
  float j = min(floor(coord), rows - 2.0);
  vec3 tau = vec3(0.0);
  for (int side = 0; side < 2; ++side) {
    int row = int(j) + side;
    float weight = side == 0 ? 1.0 - (coord - j) : coord - j;
    bool groundRow = float(row) < 0.5 * rows;
    float rowLength = texelFetch(u_aerialDepth, ivec2(0, row), 0).a;
    float xr = skysvd_aerial_row_fraction(groundRow, groundPixel, d, pixel, rowLength);
    float u = groundRow ? 1.0 - pow(1.0 - xr, 1.0 / 1.5) : pow(xr, 1.0 / 1.5);
    float k = min(floor(u * (n - 1.0)), n - 2.0);
    float x0 = skysvd_aerial_node_fraction(groundRow, k, n);
    float x1 = skysvd_aerial_node_fraction(groundRow, k + 1.0, n);
    float h = x1 - x0;
    float t = clamp((xr - x0) / h, 0.0, 1.0);
    int q = 2 * int(k);
    vec3 y0 = texelFetch(u_aerialDepth, ivec2(q, row), 0).rgb;
    vec3 m0 = texelFetch(u_aerialDepth, ivec2(q + 1, row), 0).rgb;
    vec3 y1 = texelFetch(u_aerialDepth, ivec2(q + 2, row), 0).rgb;
    vec3 m1 = texelFetch(u_aerialDepth, ivec2(q + 3, row), 0).rgb;
    tau += weight * skysvd_aerial_hermite(y0, y1, m0, m1, h, t);
  }
  if (all(equal(tau, vec3(0.0)))) return vec3(1.0);
  return clamp(u_aerialXyzToRgb * exp(-tau), 0.0, 1.0);
}

// The same for the view ray at elevation_rad.
vec3 skysvd_aerial_transmittance(float elevation_rad, float distance_m) {
  return skysvd_aerial_ray_transmittance(skysvd_aerial_ray(elevation_rad), distance_m);
}

// The fraction of the sky's radiance scattered in (XYZ) and the transmittance (rgb) of the
// first distance_m of the view ray at a relative azimuth and an elevation (rad): the fraction
// is 1 (the whole ray) when a positive distance_m reaches the ray's own length; 0 m is the eye.
void skysvd_aerial_ray_segment(SkysvdAerialRay ray, float relative_azimuth_rad, float elevation_rad,
                               float distance_m, out vec3 fraction, out vec3 transmittance) {
  vec2 fractionSize = vec2(textureSize(u_aerialFraction, 0));
  float nodes = u_aerialFractionNodes;
  vec2 grid = vec2(0.5 * fractionSize.x / nodes, fractionSize.y);
  float d = distance_m > 0.0 ? distance_m : 0.0;
  // The distance into the air (d itself inside the atmosphere): the rows' nodes lie along
  // their rays' air parts, alpha their lengths.
  float da = d > ray.entry ? d - ray.entry : 0.0;
  bool groundPixel = ray.ground >= 0.0;
  float pixelAir = max(ray.length - ray.entry, 0.0);
  float dr = min(da, pixelAir);
  vec2 coord = vec2(skysvd_azimuth_coord(relative_azimuth_rad, grid.x),
                    skysvd_elevation_coord(elevation_rad, u_horizon, grid.y));
  vec4 c = skysvd_bilinear_cell(coord, grid);
  int n = int(nodes);
  fraction = vec3(0.0);
  for (int side = 0; side < 2; ++side) {
    int row = int(c.y) + side;
    float weight = side == 0 ? 1.0 - c.w : c.w;
    bool groundRow = float(row) < 0.5 * grid.y;
    float rowLength = texelFetch(u_aerialFraction, ivec2(0, row), 0).a;
    float x = da > 0.0 ? skysvd_aerial_row_fraction(groundRow, groundPixel, dr, pixelAir, rowLength) : 0.0;
    float k = min(floor(sqrt(x) * (nodes - 1.0)), nodes - 2.0);
    // The cubic Hermite between the cell's two nodes at d = D_j (k / (n - 1))^2, its values and
    // slopes mixed over the two columns first (the cubic is linear in them).
    float lo = k / (nodes - 1.0);
    float hi = (k + 1.0) / (nodes - 1.0);
    lo *= lo;
    hi *= hi;
    float t = clamp((x - lo) / (hi - lo), 0.0, 1.0);
    ivec2 p = ivec2(2 * (int(c.x) * n + int(k)), row);
    ivec2 next = ivec2(2 * n, 0);
    vec3 y0 = mix(texelFetch(u_aerialFraction, p, 0).rgb, texelFetch(u_aerialFraction, p + next, 0).rgb, c.z);
    vec3 m0 = mix(texelFetch(u_aerialFraction, p + ivec2(1, 0), 0).rgb,
                  texelFetch(u_aerialFraction, p + next + ivec2(1, 0), 0).rgb, c.z);
    vec3 y1 = mix(texelFetch(u_aerialFraction, p + ivec2(2, 0), 0).rgb,
                  texelFetch(u_aerialFraction, p + next + ivec2(2, 0), 0).rgb, c.z);
    vec3 m1 = mix(texelFetch(u_aerialFraction, p + ivec2(3, 0), 0).rgb,
                  texelFetch(u_aerialFraction, p + next + ivec2(3, 0), 0).rgb, c.z);
    fraction += weight * skysvd_aerial_hermite(y0, y1, m0, m1, hi - lo, t);
  }
  if (d > 0.0 && d >= ray.length) fraction = vec3(1.0);
  transmittance = skysvd_aerial_ray_transmittance(ray, d);
}

void skysvd_aerial_segment(float relative_azimuth_rad, float elevation_rad, float distance_m,
                           out vec3 fraction, out vec3 transmittance) {
  skysvd_aerial_ray_segment(skysvd_aerial_ray(elevation_rad), relative_azimuth_rad, elevation_rad,
                            distance_m, fraction, transmittance);
}

// In-scatter (W m^-2 sr^-1, linear sRGB) and transmittance of the first distance_m of the view
// ray: L_in = M (f * M^-1 L_sky(theta, e)), the sky map's radiance itself where f = 1 in every
// channel (the whole ray).
void skysvd_aerial_ray_perspective(SkysvdAerialRay ray, float relative_azimuth_rad, float elevation_rad,
                                   float distance_m, out vec3 inscatter, out vec3 transmittance) {
  vec3 f;
  skysvd_aerial_ray_segment(ray, relative_azimuth_rad, elevation_rad, distance_m, f, transmittance);
  vec3 sky = skysvd_sky_radiance(relative_azimuth_rad, elevation_rad);
  inscatter = all(greaterThanEqual(f, vec3(1.0))) ? sky : SKYSVD_XYZ_TO_LINEAR_SRGB * (f * (SKYSVD_LINEAR_SRGB_TO_XYZ * sky));
}

void skysvd_aerial_perspective(float relative_azimuth_rad, float elevation_rad, float distance_m,
                               out vec3 inscatter, out vec3 transmittance) {
  skysvd_aerial_ray_perspective(skysvd_aerial_ray(elevation_rad), relative_azimuth_rad, elevation_rad,
                                distance_m, inscatter, transmittance);
}

// In-scatter and transmittance in front of a surface at distance_m along the view ray: as
// skysvd_aerial_perspective, the distance kept just short (1e-6) of where the ray meets the
// ground, if it does (terrain.rs aerial_distance_m). A surface on the ground lies at d = D:
// in front of it is the air's in-scatter alone, not the whole ray, which holds the model's own
// ground as well.
void skysvd_aerial_surface(float relative_azimuth_rad, float elevation_rad, float distance_m,
                           out vec3 inscatter, out vec3 transmittance) {
  SkysvdAerialRay ray = skysvd_aerial_ray(elevation_rad);
  float d = ray.ground >= 0.0 ? min(distance_m, ray.ground * (1.0 - 1e-6)) : distance_m;
  skysvd_aerial_ray_perspective(ray, relative_azimuth_rad, elevation_rad, d, inscatter, transmittance);
}

// A surface of radiance `surface` at eye_to_point_m (the world vector from the eye to it, m;
// world frame x east, y north, z up) for a sun at the bearing whose (sin, cos) is
// sun_bearing_sincos, as the eye sees it through the air: surface T + L_in
// (skysvd_aerial_surface).
vec3 skysvd_aerial_apply(vec3 surface, vec3 eye_to_point_m, vec2 sun_bearing_sincos) {
  vec2 angles = skysvd_relative_angles(eye_to_point_m, sun_bearing_sincos);
  vec3 inscatter;
  vec3 transmittance;
  skysvd_aerial_surface(angles.x, angles.y, length(eye_to_point_m), inscatter, transmittance);
  return surface * transmittance + inscatter;
}
