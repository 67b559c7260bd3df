// skysvd_reconstruct.glsl — the reconstruction of a sky map on the GPU (GLSL ES 3.00 and 3.30;
// needs skysvd_common.glsl before it). One fragment per sky-map texel (column x, row y), y in
// the rows of factor group g (a version-1 model is one group of every row):
//   value = column_scale * f(sum_{k < L_g} s_g,k t_g,k),  f the model's transform,
// the runtime's SkyModel::sky_map without row_scale (a uniform of the lookup: it keeps the
// stored values O(1), which matters if the target is a half-float texture). The group of a
// row needs no lookup here: the host writes row y's own s_g,k into row y of u_s and zeros past
// L_g (and zeros in u_terms where k >= L_g), so every row sums the same layers.
//
// SKYSVD_TERM_VECTORS: ceil(max_g L_g / 4), defined by the host before this file (default 1).

#ifndef SKYSVD_TERM_VECTORS
#define SKYSVD_TERM_VECTORS 1
#endif

uniform highp sampler2DArray u_terms;      // layer k: t_g,k in each group g's rows, width = columns, height = rows, rgb
uniform highp sampler2D u_columnScale;     // columns x rows, rgb
uniform highp sampler2D u_s;               // SKYSVD_TERM_VECTORS x rows: texel (j, y) = s_g,4j..4j+3 of row y's group at the viewpoint
uniform int u_transform;                   // SKYSVD_TRANSFORM_*

vec3 skysvd_reconstruct(ivec2 texel) {
  vec3 acc = vec3(0.0);
  for (int j = 0; j < SKYSVD_TERM_VECTORS; ++j) {
    vec4 w = texelFetch(u_s, ivec2(j, texel.y), 0);
    acc += w.x * texelFetch(u_terms, ivec3(texel, 4 * j), 0).rgb;
    acc += w.y * texelFetch(u_terms, ivec3(texel, 4 * j + 1), 0).rgb;
    acc += w.z * texelFetch(u_terms, ivec3(texel, 4 * j + 2), 0).rgb;
    acc += w.w * texelFetch(u_terms, ivec3(texel, 4 * j + 3), 0).rgb;
  }
  return skysvd_apply_transform(acc, u_transform) * texelFetch(u_columnScale, texel, 0).rgb;
}
