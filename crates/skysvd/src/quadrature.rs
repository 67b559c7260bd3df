//! Gauss–Legendre quadrature rules.

/// Nodes and weights of the n-point Gauss–Legendre rule on [−1, 1] (Newton iteration on P_n).
pub fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut nodes = vec![0.0; n];
    let mut weights = vec![0.0; n];
    for i in 0..n.div_ceil(2) {
        let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            let pn = if n == 0 {
                1.0
            } else if n == 1 {
                x
            } else {
                p1
            };
            let pn1 = if n == 1 { 1.0 } else { p0 };
            dp = n as f64 * (x * pn - pn1) / (x * x - 1.0);
            let dx = pn / dp;
            x -= dx;
            if dx.abs() < 1e-15 {
                break;
            }
        }
        nodes[i] = -x;
        nodes[n - 1 - i] = x;
        let w = 2.0 / ((1.0 - x * x) * dp * dp);
        weights[i] = w;
        weights[n - 1 - i] = w;
    }
    (nodes, weights)
}

/// The rule mapped to [a, b]: (nodes, weights).
pub fn gauss_legendre_on(n: usize, a: f64, b: f64) -> (Vec<f64>, Vec<f64>) {
    let (x, w) = gauss_legendre(n);
    let half = 0.5 * (b - a);
    (
        x.iter().map(|x| a + half * (x + 1.0)).collect(),
        w.iter().map(|w| w * half).collect(),
    )
}

/// The rule on [a, b] with its nodes crowded toward b by the substitution x = b − (b − a) u²,
/// u ∈ [0, 1]: ∫_a^b f dx = ∫₀¹ f(b − (b − a) u²) 2 (b − a) u du. A function that behaves like
/// g(√(b − x)) near b (a square-root cusp) becomes smooth in u, so the rule converges fast.
pub fn gauss_legendre_toward_end(n: usize, a: f64, b: f64) -> (Vec<f64>, Vec<f64>) {
    let (u, w) = gauss_legendre_on(n, 0.0, 1.0);
    let span = b - a;
    (
        u.iter().map(|u| b - span * u * u).collect(),
        u.iter().zip(&w).map(|(u, w)| 2.0 * span * u * w).collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integrates_polynomials_exactly() {
        for n in 1..12 {
            let (x, w) = gauss_legendre(n);
            for degree in 0..(2 * n) {
                let integral: f64 = x
                    .iter()
                    .zip(&w)
                    .map(|(x, w)| w * x.powi(degree as i32))
                    .sum();
                let exact = if degree % 2 == 1 {
                    0.0
                } else {
                    2.0 / (degree as f64 + 1.0)
                };
                assert!((integral - exact).abs() < 1e-12, "n={n} degree={degree}");
            }
        }
    }

    #[test]
    fn crowded_rule_resolves_a_square_root_cusp() {
        // Polynomials of degree < n are exact (they become degree < 2n in u), and so is
        // ∫_a^b √(b − x) dx = (2/3)(b − a)^{3/2}, which the plain rule only approaches.
        let (a, b) = (-1.5, 0.25);
        for n in 2..10 {
            let (x, w) = gauss_legendre_toward_end(n, a, b);
            for degree in 0..n {
                let integral: f64 = x
                    .iter()
                    .zip(&w)
                    .map(|(x, w)| w * x.powi(degree as i32))
                    .sum();
                let d = degree as i32 + 1;
                let exact = (b.powi(d) - a.powi(d)) / d as f64;
                assert!((integral - exact).abs() < 1e-12, "n={n} degree={degree}");
            }
            let cusp = |x: &[f64], w: &[f64]| -> f64 {
                x.iter()
                    .zip(w)
                    .map(|(x, w)| w * (b - x).max(0.0).sqrt())
                    .sum()
            };
            let exact = 2.0 / 3.0 * (b - a).powf(1.5);
            let (xp, wp) = gauss_legendre_on(n, a, b);
            assert!((cusp(&x, &w) - exact).abs() < 1e-12, "n={n}");
            assert!((cusp(&xp, &wp) - exact).abs() > 1e-5, "n={n}");
        }
    }
}
