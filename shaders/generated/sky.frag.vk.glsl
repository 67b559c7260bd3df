#version 450 core
// Vulkan-style GLSL: shaders/sky.frag.glsl translated from GLSL ES 3.00 by skysvd-shaders; do not edit.
// sky.frag.glsl — pass 2: the sky through a camera into an 8-bit target (skysvd_sky.glsl).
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
// skysvd_sky.glsl — the sky seen through a camera (GLSL ES 3.00 and 3.30; needs
// skysvd_common.glsl and skysvd_lookup.glsl before it): sky-map lookup, sun disc above the
// horizon, exposure, tone curve and sRGB (the runtime's render_display_into per pixel).

layout(std140, set = 0, binding = 3) uniform skysvd_sky_uniforms {
  vec4 u_viewport;       // x0, y0, width, height of the image in window pixels
  int u_projection;      // 0 perspective, 1 equirectangular
  vec3 u_forward;        // camera basis (world frame): view centre at (yaw, pitch)
  vec3 u_right;          // bearing yaw + 90 deg, on the horizon
  vec3 u_up;
  vec2 u_tanHalf;        // tan(fov/2), tan(fov/2) height / width (horizontal fov)
  float u_yaw;           // rad, for the equirectangular projection
  vec2 u_sunBearing;     // (sin, cos) of the sun's bearing
  vec3 u_sunDirection;   // unit vector toward the sun
  vec3 u_sunRadiance;    // disc-centre radiance, W m^-2 sr^-1 (zeros: no disc)
  float u_sunAngularRadius;
  float u_sunLimbU;
  float u_exposure;      // linear multiplier: x = exposure * radiance
};

// Linear radiance of the sky and sun disc along world direction d (unit).
vec3 skysvd_sky_and_sun(vec3 d) {
  vec2 angles = skysvd_relative_angles(d, u_sunBearing);
  vec3 radiance = skysvd_sky_radiance(angles.x, angles.y);
  if (angles.y > u_horizon) radiance += u_sunRadiance * skysvd_sun_limb(d, u_sunDirection, u_sunAngularRadius, u_sunLimbU);
  return radiance;
}

// World direction of the window pixel at frag (gl_FragCoord.xy).
vec3 skysvd_camera_ray(vec2 frag) {
  vec2 uv = (frag - u_viewport.xy) / u_viewport.zw;
  if (u_projection == 1) return skysvd_equirect_ray(uv, u_yaw);
  return skysvd_perspective_ray(uv * 2.0 - 1.0, u_forward, u_right, u_up, u_tanHalf);
}
layout(location = 0) out vec4 o_color;
void main() {
  vec3 d = skysvd_camera_ray(gl_FragCoord.xy);
  o_color = vec4(skysvd_display(u_exposure * skysvd_sky_and_sun(d)), 1.0);
}
