//! The physical sky: a medium with its transmittance table and solved multiple scattering,
//! answering radiance queries for any viewpoint, sun and view direction. This is the reference
//! path that `skysvd query` exposes and the bake is checked against.

use crate::atmosphere::{AtmosphereConfig, Medium};
use crate::error::{Error, Result};
use crate::geometry::{enter_atmosphere, sun_visible};
use crate::multiple::{self, MultipleScattering};
use crate::progress::Progress;
use crate::scattering::{Integrator, Scratch, Terms};
use crate::spectrum::{xyz_to_linear_srgb, LUMINOUS_EFFICACY_LM_PER_W};
use crate::transmittance::{transmittance_from_columns, TransmittanceTable};

/// Sun elevations the model is specified for, rad (−20° to 90°).
pub const SUN_ELEVATION_RANGE_RAD: (f64, f64) = (
    -20.0 * std::f64::consts::PI / 180.0,
    std::f64::consts::FRAC_PI_2,
);

/// Highest viewpoint the reference answers for (and a table may hold), m.
pub use skysvd_runtime::geometry::VIEWPOINT_ALTITUDE_MAX_M;

/// A viewpoint, sun and view direction. Angles in radians; azimuth relative to the sun's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    pub altitude_m: f64,
    pub sun_elevation_rad: f64,
    /// View azimuth measured from the sun's azimuth (0 = looking toward the sun's azimuth).
    pub view_azimuth_rad: f64,
    /// View elevation above the local horizontal plane.
    pub view_elevation_rad: f64,
}

/// The (r, μ, μ_s, ν) form of a [`View`].
#[derive(Debug, Clone, Copy)]
pub struct RadialView {
    pub radius_m: f64,
    pub mu: f64,
    pub mu_s: f64,
    pub nu: f64,
}

impl View {
    /// Checks the view lies in the reference's domain (altitude 0 … [`VIEWPOINT_ALTITUDE_MAX_M`],
    /// sun [`SUN_ELEVATION_RANGE_RAD`]); errors name the offending value.
    pub fn validate(&self) -> Result<()> {
        use crate::numbers::{num, num_converted};
        let deg = |x: f64| num_converted(x.to_degrees());
        if !(self.altitude_m.is_finite()
            && self.altitude_m >= 0.0
            && self.altitude_m <= VIEWPOINT_ALTITUDE_MAX_M)
        {
            return Err(Error::invalid(
                "altitude",
                format!(
                    "{} m is outside 0..={} m",
                    num(self.altitude_m),
                    num(VIEWPOINT_ALTITUDE_MAX_M)
                ),
            ));
        }
        let (lo, hi) = SUN_ELEVATION_RANGE_RAD;
        if !(self.sun_elevation_rad.is_finite()
            && self.sun_elevation_rad >= lo - 1e-12
            && self.sun_elevation_rad <= hi + 1e-12)
        {
            return Err(Error::invalid(
                "sun elevation",
                format!(
                    "{}° is outside {}°..={}°",
                    deg(self.sun_elevation_rad),
                    deg(lo),
                    deg(hi)
                ),
            ));
        }
        if !self.view_azimuth_rad.is_finite() {
            return Err(Error::invalid(
                "view azimuth",
                format!("{} is not a finite angle", num(self.view_azimuth_rad)),
            ));
        }
        if !(self.view_elevation_rad.is_finite()
            && self.view_elevation_rad.abs() <= std::f64::consts::FRAC_PI_2 + 1e-12)
        {
            return Err(Error::invalid(
                "view elevation",
                format!("{}° is outside -90°..=90°", deg(self.view_elevation_rad)),
            ));
        }
        Ok(())
    }

    pub fn radial(&self, bottom_radius_m: f64) -> RadialView {
        let (se, ce) = self.view_elevation_rad.sin_cos();
        let (ss, cs) = self.sun_elevation_rad.sin_cos();
        RadialView {
            radius_m: bottom_radius_m + self.altitude_m,
            mu: se,
            mu_s: ss,
            nu: (ce * cs * self.view_azimuth_rad.cos() + se * ss).clamp(-1.0, 1.0),
        }
    }
}

/// What a solve is, for budget messages: the atmosphere and its largest sampling counts.
pub fn solve_description(config: &AtmosphereConfig) -> String {
    let s = &config.sampling;
    format!(
        "solving the atmosphere '{}' ({} wavelengths, source table {}x{}x{}x{}, sphere {}+{}x{})",
        config.name,
        s.wavelengths_nm.len(),
        s.source_radii,
        s.source_sun_cosines,
        s.source_view_cosines,
        s.source_azimuths,
        s.sphere_sky_elevations,
        s.sphere_ground_elevations,
        s.sphere_azimuths
    )
}

/// Colour of a spectral radiance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Colour {
    /// CIE 1931 XYZ, W·m⁻²·sr⁻¹ (∫ L x̄ dλ, …).
    pub xyz: [f64; 3],
    /// Linear sRGB in the same units (XYZ through the IEC 61966-2-1 matrix).
    pub linear_srgb: [f64; 3],
    /// Luminance, cd/m² (683 lm/W · Y).
    pub luminance_cd_m2: f64,
}

/// A solved atmosphere.
pub struct SkyEngine {
    pub medium: Medium,
    pub transmittance: TransmittanceTable,
    pub multiple: MultipleScattering,
}

impl SkyEngine {
    /// Samples the atmosphere, tabulates transmittance and solves multiple scattering; refuses
    /// (before allocating) a solve whose memory estimate exceeds the budget
    /// ([`crate::budget::solve_bytes`]).
    pub fn new(config: AtmosphereConfig, progress: &dyn Progress) -> Result<Self> {
        config.validate(&config.name)?;
        crate::budget::check(
            &solve_description(&config),
            crate::budget::solve_bytes(&config),
        )?;
        let medium = Medium::new(config)?;
        progress.phase("transmittance", 1);
        let transmittance = TransmittanceTable::new(
            &medium,
            TransmittanceTable::DEFAULT_RADII,
            TransmittanceTable::DEFAULT_COSINES,
        );
        progress.advance(1);
        let multiple = multiple::solve(&medium, &transmittance, progress);
        Ok(SkyEngine {
            medium,
            transmittance,
            multiple,
        })
    }

    pub fn top_altitude_m(&self) -> f64 {
        self.medium.top_radius_m - self.medium.bottom_radius_m
    }

    /// The terms of the converged (or order-limited) solution.
    pub fn terms(&self) -> Terms<'_> {
        let ms = self.multiple.orders >= 2;
        Terms {
            single: true,
            ground_direct: true,
            sources: ms.then_some(&self.multiple.sources),
            ground_diffuse: ms.then_some(&self.multiple.ground),
        }
    }

    /// An integrator with the reference path's quadrature.
    pub fn integrator(&self) -> Integrator<'_> {
        Integrator::new(
            &self.medium,
            &self.transmittance,
            self.medium.config.sampling.ray_points_per_panel,
        )
    }

    /// Sky spectral radiance (W·m⁻²·sr⁻¹·nm⁻¹, direct sun excluded), one value per wavelength.
    pub fn spectral_radiance(&self, view: &View, scratch: &mut Scratch) -> Result<Vec<f64>> {
        view.validate()?;
        let v = view.radial(self.medium.bottom_radius_m);
        let mut out = vec![0.0; self.medium.wavelength_count()];
        self.integrator().radiance(
            v.radius_m,
            v.mu,
            v.mu_s,
            v.nu,
            self.terms(),
            scratch,
            &mut out,
        );
        Ok(out)
    }

    /// Aerial perspective of the first `distance_m` metres of a view ray (∞ = the whole ray):
    /// (in-scattered spectral radiance W·m⁻²·sr⁻¹·nm⁻¹, transmittance per wavelength), all
    /// orders as the sky. A surface at that distance is seen as L_surface · T + in-scatter. A
    /// segment that reaches the ground first stops there (and then includes the ground's
    /// reflection, as the sky does).
    pub fn spectral_segment(
        &self,
        view: &View,
        distance_m: f64,
        scratch: &mut Scratch,
    ) -> Result<(Vec<f64>, Vec<f64>)> {
        view.validate()?;
        if distance_m.is_nan() || distance_m < 0.0 {
            return Err(Error::invalid(
                "distance",
                format!("{distance_m} m must be a number >= 0"),
            ));
        }
        let v = view.radial(self.medium.bottom_radius_m);
        let n = self.medium.wavelength_count();
        let (mut inscatter, mut transmittance) = (vec![0.0; n], vec![0.0; n]);
        self.integrator().segment(
            v.radius_m,
            v.mu,
            v.mu_s,
            v.nu,
            distance_m,
            self.terms(),
            scratch,
            &mut inscatter,
        );
        scratch.segment_transmittance(&self.medium, &mut transmittance);
        Ok((inscatter, transmittance))
    }

    /// Linear sRGB transmittance of a spectral one, as the tables' sun transmittance
    /// ([`crate::spectrum::channel_transmittance`] with the sRGB colour-matching weights).
    pub fn rgb_transmittance(&self, transmittance: &[f64]) -> [f64; 3] {
        let weights = self.medium.colour.srgb_weights();
        let t = crate::spectrum::channel_transmittance(
            &weights,
            &self.medium.solar_irradiance,
            transmittance,
        );
        [t[0], t[1], t[2]]
    }

    /// XYZ, linear sRGB and luminance of a spectrum of this medium's wavelengths.
    pub fn colour(&self, spectrum: &[f64]) -> Colour {
        let xyz = self.medium.colour.xyz(spectrum);
        Colour {
            xyz,
            linear_srgb: xyz_to_linear_srgb(xyz),
            luminance_cd_m2: LUMINOUS_EFFICACY_LM_PER_W * xyz[1],
        }
    }

    /// Transmittance from the viewpoint to the sun per wavelength (0 when the planet hides it).
    /// Above the atmosphere the sun ray crosses it only if it dips into it: then the column is
    /// that from its entry (r = top, μ_s,0 = (rμ_s + t₀)/top, the ray's own ν = 1) onward;
    /// otherwise it is 1.
    pub fn sun_transmittance(&self, altitude_m: f64, sun_elevation_rad: f64) -> Vec<f64> {
        let m = &self.medium;
        let r = m.bottom_radius_m + altitude_m.clamp(0.0, VIEWPOINT_ALTITUDE_MAX_M);
        let mu_s = sun_elevation_rad.sin();
        let mut t = vec![0.0; m.wavelength_count()];
        if sun_visible(m.bottom_radius_m, r, mu_s) {
            match enter_atmosphere(m.top_radius_m, r, mu_s, mu_s, 1.0) {
                Some(entry) => {
                    let mut columns = vec![0.0; m.constituents.len()];
                    self.transmittance
                        .columns_to_top(entry.radius_m, entry.mu, &mut columns);
                    transmittance_from_columns(m, &columns, &mut t);
                }
                None => t.iter_mut().for_each(|x| *x = 1.0),
            }
        }
        t
    }

    /// Spectral radiance at the centre of the solar disc, W·m⁻²·sr⁻¹·nm⁻¹:
    /// T_sun · E_sun / (π ρ² (1 − u/3)), so that the limb-darkened disc 1 − u(1 − cos α')
    /// integrates to the transmitted irradiance (ρ the angular radius).
    pub fn sun_centre_radiance(&self, altitude_m: f64, sun_elevation_rad: f64) -> Vec<f64> {
        let solid = skysvd_runtime::sun::SunDisc::default().effective_solid_angle_sr();
        self.sun_transmittance(altitude_m, sun_elevation_rad)
            .iter()
            .zip(&self.medium.solar_irradiance)
            .map(|(t, e)| t * e / solid)
            .collect()
    }
}
