// terrain_noise.glsl — the procedural heightfield shared with the CPU renderer
// (crates/skysvd-runtime/src/render/terrain.rs `TerrainParams`, formula in docs/rendering.md),
// in f32 (GLSL ES 3.00; after skysvd_common.glsl): ridged fractal value noise on an integer
// lattice hashed by lowbias32, windowed to a disc. A decoration of the viewer, not part of the
// package.

uniform vec4 u_terrainNoise;   // scale (m), amplitude (m), base altitude (m), disc radius (m)
uniform uvec2 u_terrainSeed;   // seed, octaves

// Chris Wellons' lowbias32 integer hash (terrain.rs `lowbias32`).
uint terrain_lowbias32(uint x) {
  x ^= x >> 16;
  x *= 0x7feb352du;
  x ^= x >> 15;
  x *= 0x846ca68bu;
  x ^= x >> 16;
  return x;
}

// Lattice value in [-1, 1) of octave key `key` at integer point p (the two's complement bits
// of p): (lowbias32(lowbias32(p.x ^ key) ^ p.y) >> 8) / 2^23 - 1.
float terrain_lattice(uint key, ivec2 p) {
  uint h = terrain_lowbias32(terrain_lowbias32(uint(p.x) ^ key) ^ uint(p.y));
  return float(h >> 8) / 8388608.0 - 1.0;
}

// Value noise in [-1, 1): the four lattice values around p blended by the quintic fade
// t^3 (t (6t - 15) + 10) of the fractional parts (terrain.rs `value_noise`).
float terrain_value_noise(uint key, vec2 p) {
  vec2 i = floor(p);
  vec2 t = p - i;
  vec2 s = t * t * t * (t * (t * 6.0 - 15.0) + 10.0);
  ivec2 c = ivec2(i);
  float l00 = terrain_lattice(key, c);
  float l10 = terrain_lattice(key, c + ivec2(1, 0));
  float l01 = terrain_lattice(key, c + ivec2(0, 1));
  float l11 = terrain_lattice(key, c + ivec2(1, 1));
  float bottom = l00 + s.x * (l10 - l00);
  float top = l01 + s.x * (l11 - l01);
  return bottom + s.y * (top - bottom);
}

// Ridged fractal noise in [0, 1] at terrain point xy (m; terrain.rs `ridged`):
//   p0 = xy / scale, p_{o+1} = (1.6 p_x - 1.2 p_y, 1.2 p_x + 1.6 p_y) (x2, turned 36.87 deg),
//   r_o = (1 - |noise_o(p_o)|)^2, key_o = lowbias32(seed ^ (o 0x9e3779b9)),
//   w_0 = 1, w_o = r_{o-1}, ridged = sum 2^-o w_o r_o / sum 2^-o.
float terrain_ridged(vec2 xy) {
  vec2 p = xy / u_terrainNoise.x;
  float sum = 0.0;
  float norm = 0.0;
  float amplitude = 1.0;
  float weight = 1.0;
  for (uint o = 0u; o < u_terrainSeed.y; ++o) {
    uint key = terrain_lowbias32(u_terrainSeed.x ^ (o * 0x9e3779b9u));
    float r = 1.0 - abs(terrain_value_noise(key, p));
    r *= r;
    sum += amplitude * weight * r;
    norm += amplitude;
    weight = r;
    amplitude *= 0.5;
    p = vec2(1.6 * p.x - 1.2 * p.y, 1.2 * p.x + 1.6 * p.y);
  }
  return sum / norm;
}

// Altitude (m) of terrain point xy: base + amplitude window(rho) ridged(xy), window(rho) =
// smoothstep((radius - rho) / (radius / 4)) (terrain.rs `height_m`).
float terrain_altitude(vec2 xy) {
  float radius = u_terrainNoise.w;
  float window = smoothstep(0.0, 1.0, (radius - length(xy)) / (0.25 * radius));
  return u_terrainNoise.z + u_terrainNoise.y * window * terrain_ridged(xy);
}

// Slow variation of the ground cover in [0, 1] (meadow, forest, soil): two octaves of the
// value noise, 3 km and 1.5 km.
float terrain_cover(vec2 xy) {
  uint key = terrain_lowbias32(u_terrainSeed.x ^ 0x51ed270bu);
  vec2 p = xy / 3000.0;
  return clamp(0.5 + 0.35 * terrain_value_noise(key, p) + 0.2 * terrain_value_noise(key + 1u, 2.0 * p), 0.0, 1.0);
}
