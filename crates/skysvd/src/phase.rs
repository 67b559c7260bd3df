//! Phase functions p(cos Θ), normalised so that ∫_{4π} p dω = 1 (units sr⁻¹).

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A phase function as an atmosphere file names it (`phase = { type = "rayleigh" }`, …).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum PhaseSpec {
    Rayleigh,
    HenyeyGreenstein { g: f64 },
    CornetteShanks { g: f64 },
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PhaseFunction {
    /// p = 3/(16π) (1 + cos²Θ) (molecules, no depolarisation).
    Rayleigh,
    /// p = (1 − g²) / (4π (1 + g² − 2g cosΘ)^{3/2}) (Henyey & Greenstein 1941).
    HenyeyGreenstein { g: f64 },
    /// p = 3/(8π) (1 − g²)(1 + cos²Θ) / ((2 + g²)(1 + g² − 2g cosΘ)^{3/2})
    /// (Cornette & Shanks 1992, as used by Bruneton & Neyret 2008 eq. 4).
    CornetteShanks { g: f64 },
}

impl PhaseFunction {
    pub fn from_spec(spec: &PhaseSpec) -> Self {
        match *spec {
            PhaseSpec::Rayleigh => PhaseFunction::Rayleigh,
            PhaseSpec::HenyeyGreenstein { g } => PhaseFunction::HenyeyGreenstein { g },
            PhaseSpec::CornetteShanks { g } => PhaseFunction::CornetteShanks { g },
        }
    }

    /// Phase function value at the cosine of the scattering angle, sr⁻¹.
    #[inline]
    pub fn eval(&self, cos_theta: f64) -> f64 {
        let mu = cos_theta.clamp(-1.0, 1.0);
        match *self {
            PhaseFunction::Rayleigh => 3.0 / (16.0 * PI) * (1.0 + mu * mu),
            PhaseFunction::HenyeyGreenstein { g } => {
                (1.0 - g * g) / (4.0 * PI * (1.0 + g * g - 2.0 * g * mu).powf(1.5))
            }
            PhaseFunction::CornetteShanks { g } => {
                3.0 / (8.0 * PI) * (1.0 - g * g) * (1.0 + mu * mu)
                    / ((2.0 + g * g) * (1.0 + g * g - 2.0 * g * mu).powf(1.5))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quadrature::gauss_legendre;

    #[test]
    fn phase_functions_are_normalised() {
        // ∫ p dω = 2π ∫_{−1}^{1} p(μ) dμ = 1; 200 Gauss points resolve g = 0.8's forward peak.
        let (x, w) = gauss_legendre(200);
        for p in [
            PhaseFunction::Rayleigh,
            PhaseFunction::HenyeyGreenstein { g: 0.8 },
            PhaseFunction::HenyeyGreenstein { g: -0.3 },
            PhaseFunction::CornetteShanks { g: 0.8 },
        ] {
            let total: f64 = x
                .iter()
                .zip(&w)
                .map(|(x, w)| 2.0 * PI * w * p.eval(*x))
                .sum();
            assert!((total - 1.0).abs() < 1e-6, "{p:?}: {total}");
        }
    }
}
