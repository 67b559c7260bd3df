//! The solar disc: its angular size and limb darkening, shared by the solver that writes a
//! model and the runtime that draws it. A model's header stores both; the runtime draws the
//! disc the header describes.

use crate::error::{Error, Result};
use crate::numbers::num;

/// Apparent angular radius of the sun, rad (mean Earth–Sun distance: 0.2678°).
pub const SUN_ANGULAR_RADIUS_RAD: f64 = 0.004675;

/// Limb-darkening coefficient u of the linear law I(μ)/I(1) = 1 − u(1 − μ) (visible band,
/// Allen's Astrophysical Quantities gives u ≈ 0.56–0.65 across 450–650 nm).
pub const SUN_LIMB_DARKENING_U: f64 = 0.6;

/// The disc of a model's sun.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SunDisc {
    pub angular_radius_rad: f64,
    pub limb_darkening_u: f64,
}

impl Default for SunDisc {
    fn default() -> Self {
        SunDisc {
            angular_radius_rad: SUN_ANGULAR_RADIUS_RAD,
            limb_darkening_u: SUN_LIMB_DARKENING_U,
        }
    }
}

impl SunDisc {
    /// Checks what a header may hold: a radius in (0, 0.1] rad, u in [0, 1].
    pub fn validate(&self) -> Result<()> {
        if !(self.angular_radius_rad > 0.0 && self.angular_radius_rad <= 0.1) {
            return Err(Error::invalid(
                "sun angular radius",
                format!("{} rad is outside (0, 0.1]", num(self.angular_radius_rad)),
            ));
        }
        if !(0.0..=1.0).contains(&self.limb_darkening_u) {
            return Err(Error::invalid(
                "sun limb darkening",
                format!("u = {} is outside [0, 1]", num(self.limb_darkening_u)),
            ));
        }
        Ok(())
    }

    /// π ρ² (1 − u/3), sr: the solid angle that turns transmitted solar irradiance E (W·m⁻²)
    /// into the radiance at the centre of the limb-darkened disc, L₀ = E / (π ρ² (1 − u/3)),
    /// so that ∫ L₀ (1 − u(1 − cos α')) dω over the disc gives back E (small-angle disc).
    pub fn effective_solid_angle_sr(&self) -> f64 {
        std::f64::consts::PI * self.angular_radius_rad.powi(2) * (1.0 - self.limb_darkening_u / 3.0)
    }

    /// Radiance relative to the centre at `angle_rad` from it: 1 − u(1 − cos α'), where
    /// cos α' = √(1 − (angle/ρ)²) is the emission angle on the solar surface; 0 off the disc.
    #[inline]
    pub fn limb_factor(&self, angle_rad: f64) -> f64 {
        let r = angle_rad / self.angular_radius_rad;
        if r.is_nan() || r >= 1.0 {
            return 0.0;
        }
        1.0 - self.limb_darkening_u * (1.0 - (1.0 - r * r).sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn disc_integrates_back_to_the_irradiance() {
        // ∫ limb(α) 2π sin α dα over the disc, by the midpoint rule, against π ρ² (1 − u/3).
        let sun = SunDisc::default();
        let n = 20000;
        let h = sun.angular_radius_rad / n as f64;
        let integral: f64 = (0..n)
            .map(|i| {
                let a = (i as f64 + 0.5) * h;
                sun.limb_factor(a) * 2.0 * std::f64::consts::PI * a.sin() * h
            })
            .sum();
        let want = sun.effective_solid_angle_sr();
        assert!((integral / want - 1.0).abs() < 1e-5, "{integral} vs {want}");
        assert_eq!(sun.limb_factor(sun.angular_radius_rad * 1.01), 0.0);
        assert_eq!(sun.limb_factor(f64::NAN), 0.0);
    }
}
