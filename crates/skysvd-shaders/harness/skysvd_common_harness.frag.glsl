#version 450 core
// skysvd_common_harness.frag.glsl — a Vulkan-style GLSL 4.50 probe of every function of
// shaders/skysvd_common.glsl (part of crates/skysvd-shaders: naga validates the library through
// it, and its HLSL/MSL/WGSL translations in shaders/generated/ carry the whole library).
//
// Fragment (x, y) evaluates the function numbered u_function (the cases below) at the
// arguments in texels (4x + k, y), k = 0..3, of u_arguments (a = k 0, b = 1, c = 2, d = 3) and
// writes its result, zero padded, to o_result: a GPU run can compare each function with the
// Rust runtime's rule at many arguments in one draw. Drawn with shaders/fullscreen.vert.glsl
// over a target of (cases, rows) texels.
#include "../../../shaders/skysvd_common.glsl"

layout(set = 0, binding = 0, std140) uniform HarnessParams {
  int u_function;  // which case below
};
layout(set = 0, binding = 1) uniform texture2D u_arguments;  // RGBA32F, 4 texels per case
layout(set = 0, binding = 2) uniform sampler u_argumentsSampler;
layout(location = 0) out vec4 o_result;

vec4 harness_argument(ivec2 fragment, int k) {
  return texelFetch(sampler2D(u_arguments, u_argumentsSampler), ivec2(4 * fragment.x + k, fragment.y), 0);
}

void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  vec4 a = harness_argument(p, 0);
  vec4 b = harness_argument(p, 1);
  vec4 c = harness_argument(p, 2);
  vec4 d = harness_argument(p, 3);
  vec4 r = vec4(0.0);
  switch (u_function) {
    case 0: r.xyz = skysvd_apply_transform(a.xyz, int(a.w)); break;  // sum, transform code
    case 1: r.x = skysvd_azimuth_coord(a.x, a.y); break;             // rad, columns
    case 2: r.x = skysvd_elevation_coord(a.x, a.y, a.z); break;      // rad, horizon rad, rows
    case 3: r = skysvd_bilinear_cell(a.xy, a.zw); break;             // coord, size
    case 4: r.xyz = skysvd_direction(a.x, a.y); break;               // bearing, elevation rad
    case 5: r.xy = skysvd_relative_angles(a.xyz, b.xy); break;       // d, sun (sin, cos)
    case 6: r.xyz = skysvd_perspective_ray(a.xy, b.xyz, c.xyz, d.xyz, a.zw); break;  // ndc, basis, tan_half
    case 7: r.xyz = skysvd_equirect_ray(a.xy, a.z); break;           // uv, yaw rad
    case 8: r.x = skysvd_sun_limb(a.xyz, b.xyz, c.x, c.y); break;    // d, sun, radius rad, u
    case 9: r.xyz = skysvd_tone_map(a.xyz); break;
    case 10: r.xyz = skysvd_srgb_encode(a.xyz); break;
    case 11: r.xyz = skysvd_display(a.xyz); break;                   // exposed radiance
    default: r = vec4(-1.0); break;
  }
  o_result = r;
}
