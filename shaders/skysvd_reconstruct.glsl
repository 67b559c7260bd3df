// skysvd_reconstruct.glsl — the reconstruction of a sky map on the GPU (GLSL ES 3.00 and 3.30;
// needs skysvd_common.glsl before it). One fragment per sky-map texel (column x, row y):
//   value = column_scale * f(sum_k s_k t_k),  f the model's transform,
// the runtime's SkyModel::sky_map without row_scale (a uniform of the lookup: it keeps the
// stored values O(1), which matters if the target is a half-float texture).
//
// SKYSVD_TERM_VECTORS: ceil(terms / 4), defined by the host before this file (default 1).

#ifndef SKYSVD_TERM_VECTORS
#define SKYSVD_TERM_VECTORS 1
#endif

uniform highp sampler2DArray u_terms;      // layer k = t_k: width = columns, height = rows, rgb
uniform highp sampler2D u_columnScale;     // columns x rows, rgb
uniform vec4 u_s[SKYSVD_TERM_VECTORS];     // s_k at the viewpoint, zero padded to 4 per vector
uniform int u_transform;                   // SKYSVD_TRANSFORM_*

vec3 skysvd_reconstruct(ivec2 texel) {
  vec3 acc = vec3(0.0);
  for (int j = 0; j < SKYSVD_TERM_VECTORS; ++j) {
    vec4 w = u_s[j];
    acc += w.x * texelFetch(u_terms, ivec3(texel, 4 * j), 0).rgb;
    acc += w.y * texelFetch(u_terms, ivec3(texel, 4 * j + 1), 0).rgb;
    acc += w.z * texelFetch(u_terms, ivec3(texel, 4 * j + 2), 0).rgb;
    acc += w.w * texelFetch(u_terms, ivec3(texel, 4 * j + 3), 0).rgb;
  }
  return skysvd_apply_transform(acc, u_transform) * texelFetch(u_columnScale, texel, 0).rgb;
}
