#version 450 core
// Vulkan-style GLSL: shaders/aerial_probe.frag.glsl translated from GLSL ES 3.00 by skysvd-shaders; do not edit.
// aerial_probe.frag.glsl — the aerial perspective at listed segments, for tests and CPU-side
// queries: fragment x reads (relative azimuth rad, elevation rad, distance m) from
// u_segments texel (x, y) and writes the in-scatter (W m^-2 sr^-1; u_output 0) or the
// transmittance (u_output 1) of skysvd_aerial.glsl into a float target of the same size; with
// SKYSVD_AERIAL_PROBE_CACHE defined, those in front of a surface read from the viewpoint's
// cache (skysvd_aerial_cache.glsl).
precision highp float;
precision highp int;
// skysvd_common.glsl — the pure functions of every skysvd shader: valid GLSL ES 3.00, GLSL 3.30
// and GLSL 4.50 (no #version, precision statement, uniform, sampler or texture here; entry
// shaders include it after their #version line). Each function is the GPU copy of a rule of
// the Rust runtime (crates/skysvd-runtime), checked against its conformance vectors.
//
// Conventions (docs/conventions.md): world frame x east, y north, z up; bearings clockwise
// from north; a direction of bearing a and elevation e is (cos e sin a, cos e cos a, sin e).
// Sky maps are [row = elevation][column = relative azimuth], texels at integer coordinates.

const float SKYSVD_PI = 3.14159265358979;
const float SKYSVD_HALF_PI = 1.5707963267948966;

// Transform codes of a model (model.rs `Transform`).
const int SKYSVD_TRANSFORM_LINEAR = 0;
const int SKYSVD_TRANSFORM_LOG = 1;
const int SKYSVD_TRANSFORM_GAMMA = 2;

// The model's transform of a term sum x = sum_k s_k t_k: linear x, log e^x, gamma max(x, 0)^2.4
// (radiance = row_scale * column_scale * f(x)). The floor 1e-30 keeps pow's argument positive;
// (1e-30)^2.4 underflows to 0.
vec3 skysvd_apply_transform(vec3 sum, int transform) {
  if (transform == SKYSVD_TRANSFORM_LOG) return exp(sum);
  if (transform == SKYSVD_TRANSFORM_GAMMA) return pow(max(sum, vec3(1e-30)), vec3(2.4));
  return sum;
}

// Fractional sky-map column of a relative azimuth (any angle, folded into [0, pi] by the sky's
// mirror symmetry): the inverse of the "quadratic" mapping theta = pi (f + f^2) / 2,
// f = (sqrt(1 + 8 theta / pi) - 1) / 2, times (azimuth_count - 1) (axes.rs `azimuth_coord`).
float skysvd_azimuth_coord(float relative_azimuth_rad, float azimuth_count) {
  float a = mod(relative_azimuth_rad, 2.0 * SKYSVD_PI);
  float theta = clamp(a > SKYSVD_PI ? 2.0 * SKYSVD_PI - a : a, 0.0, SKYSVD_PI);
  float f = 0.5 * (sqrt(1.0 + 8.0 * theta / SKYSVD_PI) - 1.0);
  return clamp(f, 0.0, 1.0) * (azimuth_count - 1.0);
}

// Fractional sky-map row of an elevation seen from a viewpoint whose geometric horizon lies at
// horizon_rad (<= 0): the inverse of the "horizon-sqrt" mapping, f = 1/2 + sqrt((e - d) /
// (pi/2 - d)) / 2 above the horizon d, f = 1/2 - sqrt((d - e) / (d + pi/2)) / 2 below it,
// times (elevation_count - 1) (axes.rs `elevation_coord`).
float skysvd_elevation_coord(float elevation_rad, float horizon_rad, float elevation_count) {
  float e = clamp(elevation_rad, -SKYSVD_HALF_PI, SKYSVD_HALF_PI);
  float f = e >= horizon_rad
      ? 0.5 + 0.5 * sqrt((e - horizon_rad) / (SKYSVD_HALF_PI - horizon_rad))
      : 0.5 - 0.5 * sqrt((horizon_rad - e) / (horizon_rad + SKYSVD_HALF_PI));
  return clamp(f, 0.0, 1.0) * (elevation_count - 1.0);
}

// The bilinear cell of fractional (column, row) coordinates on a map of size (columns, rows),
// both >= 2: xy = the lower texel, zw = the weights of the next column and row (axes.rs `cell`).
// Fetch the four texels exactly (texelFetch) and mix: hardware filtering would round the
// weights to 8 bits on most GPUs.
vec4 skysvd_bilinear_cell(vec2 coord, vec2 size) {
  vec2 c = clamp(coord, vec2(0.0), size - 1.0);
  vec2 i = min(floor(c), size - 2.0);
  return vec4(i, c - i);
}

// Unit world direction of a bearing and an elevation (convention.rs `direction`).
vec3 skysvd_direction(float bearing_rad, float elevation_rad) {
  return vec3(cos(elevation_rad) * sin(bearing_rad), cos(elevation_rad) * cos(bearing_rad), sin(elevation_rad));
}

// (relative azimuth |theta| in [0, pi], elevation) of a world direction d for a sun at the
// bearing whose (sin, cos) is sun_bearing_sincos: cos theta ~ d_y cos a + d_x sin a,
// sin theta ~ d_x cos a - d_y sin a; elevation = atan(d_z, |d_xy|) (any length of d).
vec2 skysvd_relative_angles(vec3 d, vec2 sun_bearing_sincos) {
  float rx = d.y * sun_bearing_sincos.y + d.x * sun_bearing_sincos.x;
  float ry = d.x * sun_bearing_sincos.y - d.y * sun_bearing_sincos.x;
  float theta = (rx == 0.0 && ry == 0.0) ? 0.0 : atan(abs(ry), rx);
  float horizontal = length(d.xy);
  float elevation = (horizontal == 0.0 && d.z == 0.0) ? 0.0 : atan(d.z, horizontal);
  return vec2(theta, elevation);
}

// Ray of a perspective camera through ndc in [-1, 1]^2 (x right, y up): normalize(forward +
// ndc.x tan_half.x right + ndc.y tan_half.y up), tan_half = (tan(fov/2), tan(fov/2) h / w) for
// a horizontal field of view fov (render/mod.rs `Camera::direction`).
vec3 skysvd_perspective_ray(vec2 ndc, vec3 forward, vec3 right, vec3 up, vec2 tan_half) {
  return normalize(forward + ndc.x * tan_half.x * right + ndc.y * tan_half.y * up);
}

// Ray of an equirectangular image at uv in [0, 1]^2 (v up): bearing yaw + (u - 1/2) 2 pi,
// elevation (v - 1/2) pi (render/mod.rs, Projection::Equirect).
vec3 skysvd_equirect_ray(vec2 uv, float yaw_rad) {
  return skysvd_direction(yaw_rad + (uv.x - 0.5) * 2.0 * SKYSVD_PI, (uv.y - 0.5) * SKYSVD_PI);
}

// Radiance of the limb-darkened sun disc relative to its centre at direction d (unit):
// 1 - u (1 - sqrt(1 - (a / rho)^2)) for an angle a < rho from the centre, 0 outside
// (sun.rs `limb_factor`); a = 2 asin(|d - s| / 2) from the chord, exact near the centre.
float skysvd_sun_limb(vec3 d, vec3 sun_dir, float angular_radius_rad, float limb_u) {
  float angle = 2.0 * asin(min(0.5 * length(d - sun_dir), 1.0));
  float r = angle / angular_radius_rad;
  if (!(r < 1.0)) return 0.0;
  return 1.0 - limb_u * (1.0 - sqrt(1.0 - r * r));
}

// Tone curve of the renderers: y = 1 - exp(-max(x, 0)) per channel (display.rs `tone_map`).
vec3 skysvd_tone_map(vec3 x) {
  return vec3(1.0) - exp(-max(x, vec3(0.0)));
}

// sRGB transfer function of a linear value clamped to [0, 1] (display.rs `srgb_encode`).
vec3 skysvd_srgb_encode(vec3 linear) {
  vec3 x = clamp(linear, vec3(0.0), vec3(1.0));
  vec3 hi = 1.055 * pow(max(x, vec3(1e-10)), vec3(1.0 / 2.4)) - 0.055;
  return mix(hi, 12.92 * x, lessThanEqual(x, vec3(0.0031308)));
}

// The display value of an exposed radiance x = exposure * radiance: sRGB(1 - e^-x); an 8-bit
// target stores round(255 this), the runtime's display code (display.rs `display_code`).
vec3 skysvd_display(vec3 exposed) {
  return skysvd_srgb_encode(skysvd_tone_map(exposed));
}
// skysvd_lookup.glsl — radiance of a reconstructed sky map in a direction (GLSL ES 3.00 and
// 3.30; needs skysvd_common.glsl before it): the runtime's SkyMap::radiance, bilinear between
// exact texel fetches.

layout(set = 0, binding = 0) uniform texture2D u_skyMap_texture; layout(set = 0, binding = 1) uniform sampler u_skyMap_sampler;  // the reconstruction: columns (relative azimuth) x rows (elevation)
#define u_skyMap sampler2D(u_skyMap_texture, u_skyMap_sampler)
layout(std140, set = 0, binding = 2) uniform skysvd_lookup_uniforms {
  float u_rowScale;          // row_scale at the viewpoint: radiance = u_rowScale * texel
  float u_horizon;           // elevation of the geometric horizon at the viewpoint, rad (<= 0)
  float u_space;             // from above the atmosphere: the elevation (rad, < 0) above which
};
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

layout(set = 0, binding = 3) uniform texture2D u_aerialFraction_texture; layout(set = 0, binding = 4) uniform sampler u_aerialFraction_sampler;
#define u_aerialFraction sampler2D(u_aerialFraction_texture, u_aerialFraction_sampler)
layout(set = 0, binding = 5) uniform texture2D u_aerialDepth_texture; layout(set = 0, binding = 6) uniform sampler u_aerialDepth_sampler;
#define u_aerialDepth sampler2D(u_aerialDepth_texture, u_aerialDepth_sampler)
layout(std140, set = 0, binding = 7) uniform skysvd_aerial_uniforms {
  float u_aerialFractionNodes;
  vec3 u_aerialGeometry;  // r = bottom + h (m), r^2 - bottom^2 = h (2 bottom + h), top^2 - r^2 (m^2)
  vec4 u_aerialRows;      // rho = sqrt(r^2 - bottom^2), H = sqrt(top^2 - bottom^2), top - r, r - bottom (m)
  mat3 u_aerialXyzToRgb;  // A: T_rgb = clamp(A T_xyz, 0, 1)
};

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
#ifdef SKYSVD_AERIAL_PROBE_CACHE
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

layout(set = 0, binding = 8) uniform texture3D u_aerialCacheInscatter_texture; layout(set = 0, binding = 9) uniform sampler u_aerialCacheInscatter_sampler;
#define u_aerialCacheInscatter sampler3D(u_aerialCacheInscatter_texture, u_aerialCacheInscatter_sampler)
layout(set = 0, binding = 10) uniform texture3D u_aerialCacheTransmittance_texture; layout(set = 0, binding = 11) uniform sampler u_aerialCacheTransmittance_sampler;
#define u_aerialCacheTransmittance sampler3D(u_aerialCacheTransmittance_texture, u_aerialCacheTransmittance_sampler)
layout(std140, set = 0, binding = 12) uniform skysvd_aerial_cache_uniforms {
  vec4 u_aerialCache;  // x: D, the farthest distance cached (m); y: the in-scatter's scale (the fill's divisor)
};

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
#endif
layout(set = 0, binding = 13) uniform texture2D u_segments_texture; layout(set = 0, binding = 14) uniform sampler u_segments_sampler;
#define u_segments sampler2D(u_segments_texture, u_segments_sampler)
layout(std140, set = 0, binding = 15) uniform aerial_probe_frag_uniforms {
  int u_output;
};
layout(location = 0) out vec4 o_color;
void main() {
  vec3 segment = texelFetch(u_segments, ivec2(gl_FragCoord.xy), 0).xyz;
  vec3 inscatter;
  vec3 transmittance;
#ifdef SKYSVD_AERIAL_PROBE_CACHE
  skysvd_aerial_cached(segment.x, segment.y, segment.z, inscatter, transmittance);
#else
  skysvd_aerial_perspective(segment.x, segment.y, segment.z, inscatter, transmittance);
#endif
  o_color = vec4(u_output == 0 ? inscatter : transmittance, 1.0);
}
