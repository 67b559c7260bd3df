//! Atmospheric conditions ([`Conditions`]: meteorological visibility at the ground, the total
//! ozone column, the ground albedo) measured from an atmosphere and applied to one. This is the
//! one place that turns those numbers into constituent coefficients (docs/atmosphere.md
//! "Conditions"); `skysvd bake`, `skysvd query`, `compress` and the Python package call it.
//!
//! - **Visibility** (Koschmieder 1924): V = −ln(0.02) / β_ext(550 nm, ground), β_ext the total
//!   extinction coefficient of every constituent at the ground, m⁻¹. It is set by scaling the
//!   *aerosols* — the constituents that scatter with a phase function other than Rayleigh's —
//!   by one factor k (their profile and spectral shape kept, as a turbidity does), so
//!   k = (β_target − β_other) / β_aerosol. An aerosol-free atmosphere bounds it from above
//!   (the earth preset's air alone: 288 km).
//! - **Ozone column** in Dobson units (1 DU = 2.6867·10²⁰ molecules m⁻²): the constituent named
//!   `ozone`, whose absorption must be the bundled cross-section dataset times its number density
//!   n₀ (m⁻³) where the profile is 1: Ω = n₀ ∫₀^top ρ(h) dh / 2.6867·10²⁰. Set by scaling n₀.
//! - **Ground albedo**: a spectrally flat Lambertian reflectance in [0, 1].

use crate::atmosphere::{sample, AtmosphereConfig, Constituent, DensityProfile, SpectralValue};
use crate::error::{Error, Result};
use crate::numbers::num;
use crate::phase::PhaseSpec;
pub use skysvd_runtime::conditions::{ConditionAxis, ConditionGrid, Conditions, NAMES};

/// Wavelength at which visibility is defined, nm (the eye's photopic peak region).
pub const VISIBILITY_WAVELENGTH_NM: f64 = 550.0;
/// −ln(0.02): Koschmieder's constant for a 2 % contrast threshold.
pub const KOSCHMIEDER_CONSTANT: f64 = 3.912;
/// Molecules per m² in one Dobson unit (a 10 µm layer of pure ozone at 0 °C and 1 atm).
pub const MOLECULES_PER_M2_PER_DU: f64 = 2.6867e20;
/// The name of the ozone constituent and the dataset its absorption must use.
pub const OZONE_CONSTITUENT: &str = "ozone";
pub const OZONE_CROSS_SECTION_DATASET: &str = "ozone-cross-section-m2";

/// Whether a constituent counts as aerosol for the visibility rule: it scatters, and not with
/// the molecules' phase function.
pub fn is_aerosol(c: &Constituent) -> bool {
    !matches!(c.phase, PhaseSpec::Rayleigh)
        && sample(&c.scattering_per_m, VISIBILITY_WAVELENGTH_NM) > 0.0
}

/// β_ext(550 nm) at the ground of the constituents `which` selects, m⁻¹:
/// Σ (β_scat + β_abs)(550 nm) · ρ(0).
fn ground_extinction_per_m(config: &AtmosphereConfig, which: impl Fn(&Constituent) -> bool) -> f64 {
    config
        .constituents
        .iter()
        .filter(|c| which(c))
        .map(|c| {
            let beta = sample(&c.scattering_per_m, VISIBILITY_WAVELENGTH_NM)
                + sample(&c.absorption_per_m, VISIBILITY_WAVELENGTH_NM);
            beta * c.density.at(0.0)
        })
        .sum()
}

/// ∫₀^thickness ρ(h) dh, m, exactly: H (1 − e^(−T/H)) for an exponential profile; trapezoids
/// between the breakpoints (constant beyond the first and last) for a piecewise-linear one.
pub fn column_m(profile: &DensityProfile, thickness_m: f64) -> f64 {
    match profile {
        DensityProfile::Exponential { scale_height_m } => {
            scale_height_m * (1.0 - (-thickness_m / scale_height_m).exp())
        }
        DensityProfile::PiecewiseLinear { altitudes_m, .. } => {
            // Knots: 0, every breakpoint inside (0, T), T; the profile is linear between them.
            let mut knots = vec![0.0];
            knots.extend(
                altitudes_m
                    .iter()
                    .copied()
                    .filter(|a| *a > 0.0 && *a < thickness_m),
            );
            knots.push(thickness_m);
            knots
                .windows(2)
                .map(|w| 0.5 * (w[1] - w[0]) * (profile.at(w[0]) + profile.at(w[1])))
                .sum()
        }
    }
}

/// The ozone constituent's number density where its profile is 1, m⁻³, if it has the form the
/// ozone rule needs.
fn ozone_number_density(c: &Constituent) -> Option<f64> {
    match &c.absorption_per_m {
        SpectralValue::Dataset { dataset, scale } if dataset == OZONE_CROSS_SECTION_DATASET => {
            Some(*scale)
        }
        _ => None,
    }
}

/// The conditions an atmosphere has (see [`Conditions`] for `None`).
pub fn measure(config: &AtmosphereConfig) -> Conditions {
    let beta = ground_extinction_per_m(config, |_| true);
    let has_aerosol = config.constituents.iter().any(is_aerosol);
    let thickness = config.top_radius_m - config.bottom_radius_m;
    let ozone: Vec<_> = config
        .constituents
        .iter()
        .filter(|c| c.name == OZONE_CONSTITUENT)
        .collect();
    let ozone_du = match ozone[..] {
        [c] => ozone_number_density(c)
            .map(|n0| n0 * column_m(&c.density, thickness) / MOLECULES_PER_M2_PER_DU),
        _ => None,
    };
    Conditions {
        visibility_km: (has_aerosol && beta > 0.0).then(|| KOSCHMIEDER_CONSTANT / beta / 1000.0),
        ozone_du,
        ground_albedo: match config.ground_albedo {
            SpectralValue::Constant(a) => Some(a),
            _ => None,
        },
    }
}

/// The atmosphere `config` (named `src` in errors) under `conditions`; values left `None` keep
/// the atmosphere's own. The result is validated like a file.
pub fn apply(
    conditions: &Conditions,
    config: &AtmosphereConfig,
    src: &str,
) -> Result<AtmosphereConfig> {
    conditions.validate()?;
    let mut out = config.clone();
    if let Some(v) = conditions.visibility_km {
        set_visibility(&mut out, v, src)?;
    }
    if let Some(du) = conditions.ozone_du {
        set_ozone(&mut out, du, src)?;
    }
    if let Some(a) = conditions.ground_albedo {
        out.ground_albedo = SpectralValue::Constant(a);
    }
    out.validate(src)?;
    Ok(out)
}

/// Scales the aerosols so that KOSCHMIEDER_CONSTANT / β_ext(550 nm, ground) = `visibility_km`.
fn set_visibility(config: &mut AtmosphereConfig, visibility_km: f64, src: &str) -> Result<()> {
    let err = |reason: String| Err(Error::config(src, "visibility_km", reason));
    let aerosol = ground_extinction_per_m(config, is_aerosol);
    if aerosol <= 0.0 || !aerosol.is_finite() {
        return err(format!(
            "'{}' has no aerosol at the ground to scale (a constituent that scatters with a non-Rayleigh phase function)",
            config.name
        ));
    }
    let other = ground_extinction_per_m(config, |c| !is_aerosol(c));
    let target = KOSCHMIEDER_CONSTANT / (visibility_km * 1000.0);
    if target <= other {
        return err(format!(
            "{} km is beyond what '{}' allows: its air without aerosols already limits the visibility to {:.1} km",
            num(visibility_km),
            config.name,
            KOSCHMIEDER_CONSTANT / other / 1000.0
        ));
    }
    let k = (target - other) / aerosol;
    for c in config.constituents.iter_mut().filter(|c| is_aerosol(c)) {
        c.scattering_per_m = c.scattering_per_m.scaled(k);
        c.absorption_per_m = c.absorption_per_m.scaled(k);
    }
    Ok(())
}

/// Scales the ozone's number density so that its column is `ozone_du`.
fn set_ozone(config: &mut AtmosphereConfig, ozone_du: f64, src: &str) -> Result<()> {
    let measured = measure(config).ozone_du;
    let Some(measured) = measured.filter(|m| *m > 0.0) else {
        return Err(Error::config(
            src,
            "ozone_du",
            format!(
                "'{}' needs one constituent named '{OZONE_CONSTITUENT}' with absorption_per_m = {{ dataset = \"{OZONE_CROSS_SECTION_DATASET}\", scale = <number density, m^-3> }} and a non-zero profile",
                config.name
            ),
        ));
    };
    let k = ozone_du / measured;
    for c in config
        .constituents
        .iter_mut()
        .filter(|c| c.name == OZONE_CONSTITUENT)
    {
        c.absorption_per_m = c.absorption_per_m.scaled(k);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs()
    }

    #[test]
    fn the_earth_preset_measures_as_documented() {
        let c = measure(&AtmosphereConfig::preset("earth").unwrap());
        // β = 1.24062e-6 · 0.55^-4 + 4.44e-6 = 1.8e-5 m⁻¹ → 217 km; 5.374e18 · 15 km / 2.6867e20.
        let beta = 1.24062e-6 * 0.55f64.powi(-4) + 4.44e-6;
        assert!(close(
            c.visibility_km.unwrap(),
            3.912 / beta / 1000.0,
            1e-12
        ));
        assert!(close(c.ozone_du.unwrap(), 300.03, 1e-4), "{:?}", c.ozone_du);
        assert_eq!(c.ground_albedo, Some(0.1));
        let r = measure(&AtmosphereConfig::preset("rayleigh").unwrap());
        assert_eq!((r.visibility_km, r.ozone_du), (None, None));
    }

    #[test]
    fn applied_conditions_measure_back() {
        let earth = AtmosphereConfig::preset("earth").unwrap();
        for (v, du, a) in [(5.0, 200.0, 0.0), (23.0, 450.0, 1.0), (150.0, 0.0, 0.3)] {
            let want = Conditions {
                visibility_km: Some(v),
                ozone_du: Some(du),
                ground_albedo: Some(a),
            };
            let got = measure(&apply(&want, &earth, "earth").unwrap());
            assert!(close(got.visibility_km.unwrap(), v, 1e-12), "{got:?}");
            if du > 0.0 {
                assert!(close(got.ozone_du.unwrap(), du, 1e-12), "{got:?}");
            } else {
                assert_eq!(got.ozone_du, Some(0.0));
            }
            assert_eq!(got.ground_albedo, Some(a));
        }
        // Nothing requested: the atmosphere itself.
        assert_eq!(
            apply(&Conditions::default(), &earth, "earth").unwrap(),
            earth
        );
    }

    #[test]
    fn columns_match_a_fine_quadrature() {
        let tent = DensityProfile::PiecewiseLinear {
            altitudes_m: vec![10e3, 25e3, 40e3],
            values: vec![0.0, 1.0, 0.0],
        };
        let step = DensityProfile::PiecewiseLinear {
            altitudes_m: vec![-5e3, 2e3, 70e3],
            values: vec![2.0, 1.0, 0.5],
        };
        let exp = DensityProfile::Exponential {
            scale_height_m: 8000.0,
        };
        for p in [tent, step, exp] {
            let t = 60e3;
            let n = 600_000;
            let brute: f64 = (0..n)
                .map(|i| p.at((i as f64 + 0.5) * t / n as f64) * t / n as f64)
                .sum();
            assert!(close(column_m(&p, t), brute, 1e-8), "{p:?}");
        }
    }

    #[test]
    fn impossible_conditions_say_why() {
        let earth = AtmosphereConfig::preset("earth").unwrap();
        let rayleigh = AtmosphereConfig::preset("rayleigh").unwrap();
        let v = |x| Conditions {
            visibility_km: Some(x),
            ..Default::default()
        };
        for (config, c, why) in [
            (
                &earth,
                v(300.0),
                "without aerosols already limits the visibility to 288",
            ),
            (&earth, v(f64::NAN), "visibility_km"),
            (&earth, v(0.5), "outside 1..=10000 km"),
            (&rayleigh, v(20.0), "no aerosol"),
            (
                &rayleigh,
                Conditions {
                    ozone_du: Some(300.0),
                    ..Default::default()
                },
                "named 'ozone'",
            ),
            (
                &earth,
                Conditions {
                    ground_albedo: Some(1.5),
                    ..Default::default()
                },
                "ground_albedo",
            ),
            (
                &earth,
                Conditions {
                    ozone_du: Some(-1.0),
                    ..Default::default()
                },
                "ozone_du",
            ),
        ] {
            let e = apply(&c, config, "test").unwrap_err().to_string();
            assert!(e.contains(why), "{c:?}: {e}");
        }
    }
}
