//! AVX2 kernel of the display path: eight pixels of a block row at a time (one block row is
//! exactly eight pixels). It computes what `Lookup::coords`, `lookup` and `DisplayCurve::code`
//! compute per pixel: the map coordinates eight lanes wide, then per pixel two 8-wide texel
//! loads and the bilinear blend on all channels at once. The scalar path is its reference
//! (test `simd_display_matches_scalar`).

use super::{DisplayCurve, Lookup, BLOCK};
use std::arch::x86_64::*;
use std::f32::consts::{FRAC_PI_2, PI};

/// Whether this CPU runs the kernel.
pub fn available() -> bool {
    is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")
}

/// Display codes of a block, BLOCK pixels wide and `rows` high, whose angles (θ, elevation)
/// are bilinear between its corners (top left, top right, bottom left, bottom right; the right
/// and bottom ones one block further on). Row `dy` of the block is `out[dy * stride..][..BLOCK]`.
///
/// # Safety
/// The CPU must support AVX2 and FMA ([`available`]).
#[target_feature(enable = "avx2,fma")]
pub unsafe fn display_block(
    lk: &Lookup,
    curve: &DisplayCurve,
    corners: [(f32, f32); 4],
    rows: usize,
    out: &mut [[u8; 3]],
    stride: usize,
) {
    for dy in 0..rows {
        let fy = dy as f32 / BLOCK as f32;
        let lerp = |a: (f32, f32), b: (f32, f32)| (a.0 + (b.0 - a.0) * fy, a.1 + (b.1 - a.1) * fy);
        let (from, to) = (lerp(corners[0], corners[2]), lerp(corners[1], corners[3]));
        let row: &mut [[u8; 3]; BLOCK] = (&mut out[dy * stride..dy * stride + BLOCK])
            .try_into()
            .expect("a block row is BLOCK pixels");
        row8(lk, curve, from, to, row);
    }
}

#[target_feature(enable = "avx2,fma")]
#[inline]
fn row8(
    lk: &Lookup,
    curve: &DisplayCurve,
    from: (f32, f32),
    to: (f32, f32),
    out: &mut [[u8; 3]; BLOCK],
) {
    let lane = _mm256_setr_ps(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0);
    let step = _mm256_mul_ps(lane, _mm256_set1_ps(1.0 / BLOCK as f32));
    let theta = _mm256_fmadd_ps(step, _mm256_set1_ps(to.0 - from.0), _mm256_set1_ps(from.0));
    let elevation = _mm256_fmadd_ps(step, _mm256_set1_ps(to.1 - from.1), _mm256_set1_ps(from.1));
    let (nz, ne) = (lk.azimuth_count as f32, lk.elevation_count as f32);

    // Column: θ = π (f + f²)/2 inverted, f = (√(1 + 8θ/π) − 1)/2.
    let one = _mm256_set1_ps(1.0);
    let t = _mm256_andnot_ps(_mm256_set1_ps(-0.0), theta); // |θ|: the map is mirror-symmetric
    let f = _mm256_sqrt_ps(_mm256_fmadd_ps(t, _mm256_set1_ps(8.0 / PI), one));
    let column = _mm256_mul_ps(_mm256_sub_ps(f, one), _mm256_set1_ps(0.5 * (nz - 1.0)));

    // Row: f = 1/2 ± √(|e − δ| / span)/2 above / below the horizon δ.
    let delta = _mm256_set1_ps(lk.delta);
    let above = _mm256_cmp_ps::<_CMP_GE_OQ>(elevation, delta);
    let inv_span = _mm256_blendv_ps(
        _mm256_set1_ps(1.0 / (lk.delta + FRAC_PI_2)),
        _mm256_set1_ps(1.0 / (FRAC_PI_2 - lk.delta)),
        above,
    );
    let distance = _mm256_andnot_ps(_mm256_set1_ps(-0.0), _mm256_sub_ps(elevation, delta));
    let offset = _mm256_sqrt_ps(_mm256_min_ps(_mm256_mul_ps(distance, inv_span), one));
    let half = _mm256_blendv_ps(_mm256_set1_ps(-0.5), _mm256_set1_ps(0.5), above);
    let row = _mm256_mul_ps(
        _mm256_fmadd_ps(half, offset, _mm256_set1_ps(0.5)),
        _mm256_set1_ps(ne - 1.0),
    );

    // Bilinear weights and the top-left texel of each pixel's cell.
    let clamp = |x: __m256, max: f32| {
        _mm256_min_ps(_mm256_max_ps(x, _mm256_setzero_ps()), _mm256_set1_ps(max))
    };
    let (c, r) = (clamp(column, nz - 1.0), clamp(row, ne - 1.0));
    let i = _mm256_min_epi32(
        _mm256_cvttps_epi32(c),
        _mm256_set1_epi32(lk.azimuth_count as i32 - 2),
    );
    let j = _mm256_min_epi32(
        _mm256_cvttps_epi32(r),
        _mm256_set1_epi32(lk.elevation_count as i32 - 2),
    );
    let fi = _mm256_sub_ps(c, _mm256_cvtepi32_ps(i));
    let fj = _mm256_sub_ps(r, _mm256_cvtepi32_ps(j));
    let p = _mm256_add_epi32(
        _mm256_mullo_epi32(j, _mm256_set1_epi32(lk.azimuth_count as i32)),
        i,
    );

    let mut cell = [0i32; BLOCK];
    let (mut wi, mut wj) = ([0.0f32; BLOCK], [0.0f32; BLOCK]);
    // SAFETY: each array holds eight lanes.
    unsafe {
        _mm256_storeu_si256(cell.as_mut_ptr() as *mut __m256i, p);
        _mm256_storeu_ps(wi.as_mut_ptr(), fi);
        _mm256_storeu_ps(wj.as_mut_ptr(), fj);
    }

    // Per pixel: texels (i, j), (i + 1, j) are adjacent RGB0 quads, one 8-wide load, as are
    // those of row j + 1; lerp across rows in both halves, then across the halves.
    let texels = lk.texels.as_ptr() as *const f32;
    let row_floats = lk.azimuth_count * 4;
    let (min_bits, saturated) = (
        _mm256_set1_epi32(DisplayCurve::MIN_BITS as i32),
        _mm256_set1_epi32(curve.saturated_index() as i32),
    );
    // Two pixels per step: each 8-wide register holds one pixel's (left, right) texel pair
    // after the lerp across rows, then both pixels' left quads and right quads are regrouped
    // and blended across columns together.
    for k in (0..BLOCK).step_by(2) {
        let across_rows = |k: usize| {
            // SAFETY: p = j·columns + i with i ≤ columns − 2 and j ≤ rows − 2, so the eight
            // floats from p and from p + columns lie inside the texels.
            let (top, bottom) = unsafe {
                let p = texels.add(cell[k] as usize * 4);
                (_mm256_loadu_ps(p), _mm256_loadu_ps(p.add(row_floats)))
            };
            _mm256_fmadd_ps(_mm256_sub_ps(bottom, top), _mm256_set1_ps(wj[k]), top)
        };
        let (v0, v1) = (across_rows(k), across_rows(k + 1));
        let left = _mm256_permute2f128_ps::<0x20>(v0, v1);
        let right = _mm256_permute2f128_ps::<0x31>(v0, v1);
        let w = _mm256_set_m128(_mm_set1_ps(wi[k + 1]), _mm_set1_ps(wi[k]));
        let rgb = _mm256_fmadd_ps(_mm256_sub_ps(right, left), w, left);
        // The display table's index from the float's bits, as in `DisplayCurve::code`.
        let bits = _mm256_castps_si256(_mm256_max_ps(rgb, _mm256_setzero_ps()));
        let index =
            _mm256_srai_epi32::<{ DisplayCurve::SHIFT as i32 }>(_mm256_sub_epi32(bits, min_bits));
        let index = _mm256_min_epi32(_mm256_max_epi32(index, _mm256_setzero_si256()), saturated);
        // SAFETY: indices lie in 0..=saturated_index and the table holds three bytes past it,
        // so every 4-byte read stays inside; the low byte is the code.
        let codes = _mm256_and_si256(
            unsafe { _mm256_i32gather_epi32::<1>(curve.table.as_ptr() as *const i32, index) },
            _mm256_set1_epi32(0xff),
        );
        // Narrow to bytes: (r, g, b, pad) of pixel k in the low half's first 32 bits, of
        // pixel k + 1 in the high half's.
        let words = _mm256_packus_epi32(codes, codes);
        let bytes = _mm256_packus_epi16(words, words);
        let first = _mm_cvtsi128_si32(_mm256_castsi256_si128(bytes)) as u32;
        let second = _mm_cvtsi128_si32(_mm256_extracti128_si256::<1>(bytes)) as u32;
        out[k] = [first as u8, (first >> 8) as u8, (first >> 16) as u8];
        out[k + 1] = [second as u8, (second >> 8) as u8, (second >> 16) as u8];
    }
}
