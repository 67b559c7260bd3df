// The model's transforms in f32 (model.rs `Transform`, `pow_2_4`), shared by the sky's
// reconstruction (model.js) and the aerial perspective's (aerial.js).

const f32 = Math.fround;
const F32_0_4 = f32(0.4);
const F32_0_8 = f32(0.8);
const F32_0_2 = f32(0.2);
const F32_ONE_BITS = 0x3f800000;
const bitsF32 = new Float32Array(1);
const bitsU32 = new Uint32Array(bitsF32.buffer);

const F32_1E_18 = f32(1e-18);

/**
 * max(x, 0)^2.4 as model.rs `pow_2_4`: x^2 y with y = x^0.4 solving y^5 = x^2, from a
 * bit-level first guess refined by three Newton steps (all in f32); 0 for x <= 1e-18 and NaN.
 */
export function pow24(x) {
  if (!(x > F32_1E_18)) return 0;
  const x2 = f32(x * x);
  bitsF32[0] = x;
  const guess = f32(f32(F32_0_4 * f32(f32(bitsU32[0]) - F32_ONE_BITS)) + F32_ONE_BITS);
  bitsU32[0] = guess > 0 ? Math.min(Math.trunc(guess), 0xffffffff) : 0;
  let y = bitsF32[0];
  for (let i = 0; i < 3; i++) {
    const y2 = f32(y * y);
    y = f32(f32(F32_0_8 * y) + f32(f32(F32_0_2 * x2) / f32(y2 * y2)));
  }
  return f32(x2 * y);
}

/**
 * f = scale · g(sum) for the aerial perspective's transforms (model.rs `Transform::apply`, f32):
 * 'gamma' max(sum, 0)^2.4, 'linear' sum.
 */
export function applyTransform(transform, sum, scale) {
  return transform === 'gamma' ? f32(pow24(sum) * scale) : f32(sum * scale);
}

/**
 * sums[j] += Σ_k coefficients[k] t[k stride + j] for j in [from, to), term after term in f32
 * (model.rs `add_terms_strided`; the sky map's and the aerial volume's one loop), two terms per
 * pass over the columns. (f32(a + b) of two f32 values is the f32 sum: the f64 sum rounded
 * once, as storing it into a Float32Array does.)
 */
export function addTerms(sums, from, to, coefficients, t, stride) {
  const L = coefficients.length;
  let k = 0;
  for (; k + 1 < L; k += 2) {
    const [c0, c1, b0, b1] = [coefficients[k], coefficients[k + 1], k * stride, (k + 1) * stride];
    for (let j = from; j < to; j++) sums[j] = f32(sums[j] + f32(c0 * t[b0 + j])) + f32(c1 * t[b1 + j]);
  }
  if (k < L) {
    const [c, b] = [coefficients[k], k * stride];
    for (let j = from; j < to; j++) sums[j] += f32(c * t[b + j]);
  }
}
