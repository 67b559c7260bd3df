//! The monotone cubic both distance axes of the aerial perspective are read with (the
//! transmittance's optical depths and the in-scatter's fractions): Fritsch–Butland slopes at
//! the nodes, the cubic Hermite between them. Monotone data give a monotone interpolant that
//! never leaves its interval's range, so in-scatter never decreases and transmittance never
//! increases along a ray, and the interpolant follows the curvature that a straight line
//! between nodes misses (in-scatter saturating with the optical depth near the eye).

use super::axes::MAX_COUNT;

/// The monotone cubic's slope at each node (Fritsch & Butland 1984): the end intervals'
/// secants at the ends; inside, 0 where the secants δ₀, δ₁ of the two intervals differ in sign
/// or vanish, else m = 3 (h₀ + h₁) / ((2h₁ + h₀) / δ₀ + (h₁ + 2h₀) / δ₁), a weighted harmonic
/// mean ≤ 3 min(δ₀, δ₁): the Hermite cubic then never leaves its interval's range.
pub(crate) fn butland_slope(x: &[f64], y: &[f64], i: usize) -> f64 {
    let n = x.len();
    let secant = |k: usize| {
        let h = x[k + 1] - x[k];
        if h > 0.0 {
            (y[k + 1] - y[k]) / h
        } else {
            0.0
        }
    };
    if i == 0 {
        return secant(0);
    }
    if i == n - 1 {
        return secant(n - 2);
    }
    let (d0, d1) = (secant(i - 1), secant(i));
    if d0 * d1 <= 0.0 {
        return 0.0;
    }
    let (h0, h1) = (x[i] - x[i - 1], x[i + 1] - x[i]);
    3.0 * (h0 + h1) / ((2.0 * h1 + h0) / d0 + (h1 + 2.0 * h0) / d1)
}

/// The cubic Hermite interpolant on [x₀, x₀ + h] at t ∈ [0, 1]:
/// y = (2t³ − 3t² + 1) y₀ + (t³ − 2t² + t) h m₀ + (−2t³ + 3t²) y₁ + (t³ − t²) h m₁.
pub(crate) fn hermite(y0: f64, y1: f64, m0: f64, m1: f64, h: f64, t: f64) -> f64 {
    let (t2, t3) = (t * t, t * t * t);
    (2.0 * t3 - 3.0 * t2 + 1.0) * y0
        + (t3 - 2.0 * t2 + t) * h * m0
        + (-2.0 * t3 + 3.0 * t2) * y1
        + (t3 - t2) * h * m1
}

/// The slopes of `values` (`[node][3 channels]`, at the node positions `x`, at most
/// [`MAX_COUNT`]) into `out` (the same layout): [`butland_slope`] per channel. (No allocation:
/// it runs for every direction of every frame.)
pub(crate) fn node_slopes_into(x: &[f64], values: &[f32], out: &mut [f32]) {
    let n = x.len();
    let mut buffer = [0.0f64; MAX_COUNT];
    let y = &mut buffer[..n];
    for c in 0..3 {
        for (q, yq) in y.iter_mut().enumerate() {
            *yq = values[q * 3 + c] as f64;
        }
        for q in 0..n {
            out[q * 3 + c] = butland_slope(x, y, q) as f32;
        }
    }
}
