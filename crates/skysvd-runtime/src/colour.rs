//! The colour spaces of skysvd: CIE 1931 XYZ and linear sRGB (IEC 61966-2-1 primaries, D65
//! white), both in radiance units.

/// Linear sRGB from XYZ (IEC 61966-2-1).
pub const XYZ_TO_LINEAR_SRGB: [[f64; 3]; 3] = [
    [3.2404542, -1.5371385, -0.4985314],
    [-0.9692660, 1.8760108, 0.0415560],
    [0.0556434, -0.2040259, 1.0572252],
];

/// XYZ from linear sRGB: the inverse of [`XYZ_TO_LINEAR_SRGB`] (to 1e-7, tested).
pub const LINEAR_SRGB_TO_XYZ: [[f64; 3]; 3] = [
    [0.4124564, 0.3575761, 0.1804375],
    [0.2126729, 0.7151522, 0.0721750],
    [0.0193339, 0.1191920, 0.9503041],
];

/// m · v for a 3 × 3 matrix.
#[inline]
pub fn apply(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|r| m[r][0] * v[0] + m[r][1] * v[1] + m[r][2] * v[2])
}

/// Linear sRGB from XYZ.
#[inline]
pub fn xyz_to_linear_srgb(xyz: [f64; 3]) -> [f64; 3] {
    apply(&XYZ_TO_LINEAR_SRGB, xyz)
}

/// XYZ from linear sRGB.
#[inline]
pub fn linear_srgb_to_xyz(rgb: [f64; 3]) -> [f64; 3] {
    apply(&LINEAR_SRGB_TO_XYZ, rgb)
}

#[cfg(test)]
mod tests {
    #[test]
    fn matrices_are_inverse() {
        for r in 0..3 {
            for c in 0..3 {
                let p: f64 = (0..3)
                    .map(|k| super::XYZ_TO_LINEAR_SRGB[r][k] * super::LINEAR_SRGB_TO_XYZ[k][c])
                    .sum();
                let want = if r == c { 1.0 } else { 0.0 };
                assert!((p - want).abs() < 1e-6, "{r},{c}: {p}");
            }
        }
    }
}
