//! Radiance along one view ray: the light scattered toward the viewer by every point of the ray,
//! attenuated on the way, plus the light the ground reflects where the ray ends on it.
//!
//! For a ray from x in direction ω (looking along ω), of length d, ending on the ground or not:
//!
//!   L(x, ω) = ∫₀ᵈ T(x, x_t) [ E_sun T_sun(x_t) V(x_t) Σ_i β_i(x_t) p_i(ν)          (single, eq. 1)
//!                             + Σ_i β_i(x_t) K_i(x_t, ω) ] dt                        (orders ≥ 2)
//!             + [ground] T(x, x_d) (α/π) (E_sun μ_s,g T_sun(x_d) + E_diffuse(μ_s,g))  (Lambert)
//!
//! with β_i = ρ_i(r) β_i^s(λ) the scattering coefficient (m⁻¹), p_i the phase function (sr⁻¹),
//! V the visible fraction of the sun's disc (planet shadow, see
//! `geometry::sun_visible_fraction`), E_sun in W·m⁻²·nm⁻¹ and
//! K_i(y, ω) = ∫_{4π} p_i(ω·ω') L(y, ω') dω' the phase-weighted sky radiance at y
//! (so that Σ_i β_i K_i is the scattering density J of Bruneton & Neyret 2008, eq. 7), all
//! radiances in W·m⁻²·sr⁻¹·nm⁻¹.

use crate::atmosphere::Medium;
use crate::atmosphere::SUN_ANGULAR_RADIUS_RAD;
use crate::geometry::{
    distance_to_ground, distance_to_top, radius_at, shadow_crossings, sun_visible_fraction,
};
use crate::ray::{RaySamples, Rules};
use crate::transmittance::TransmittanceTable;
use std::f64::consts::PI;

/// Lowest cosine of the sun's zenith angle at which the multiple-scattering source is kept;
/// below it (sun more than ~20° under the local horizon) it is taken as zero.
pub const SOURCE_MIN_SUN_COSINE: f64 = -0.35;

/// Axes of the multiple-scattering source table: radius through Bruneton's ρ/H mapping, then
/// uniform in cos sun zenith over [SOURCE_MIN_SUN_COSINE, 1], cos view zenith over [−1, 1]
/// and view azimuth relative to the sun over [0, π].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SourceGrid {
    pub radii: usize,
    pub sun_cosines: usize,
    pub view_cosines: usize,
    pub azimuths: usize,
    pub bottom_radius_m: f64,
    pub top_radius_m: f64,
}

impl SourceGrid {
    pub fn radius(&self, i: usize) -> f64 {
        let h = (self.top_radius_m.powi(2) - self.bottom_radius_m.powi(2)).sqrt();
        let rho = h * i as f64 / (self.radii - 1) as f64;
        (rho * rho + self.bottom_radius_m.powi(2)).sqrt()
    }
    pub fn sun_cosine(&self, j: usize) -> f64 {
        SOURCE_MIN_SUN_COSINE
            + (1.0 - SOURCE_MIN_SUN_COSINE) * j as f64 / (self.sun_cosines - 1) as f64
    }
    pub fn view_cosine(&self, k: usize) -> f64 {
        -1.0 + 2.0 * k as f64 / (self.view_cosines - 1) as f64
    }
    pub fn azimuth(&self, l: usize) -> f64 {
        PI * l as f64 / (self.azimuths - 1) as f64
    }
    pub fn directions(&self) -> usize {
        self.view_cosines * self.azimuths
    }
    pub fn nodes(&self) -> usize {
        self.radii * self.sun_cosines
    }
    /// Fractional radius index.
    #[inline]
    fn radius_coord(&self, r: f64) -> f64 {
        let h = (self.top_radius_m.powi(2) - self.bottom_radius_m.powi(2)).sqrt();
        let rho = (r * r - self.bottom_radius_m.powi(2)).max(0.0).sqrt();
        (rho / h).clamp(0.0, 1.0) * (self.radii - 1) as f64
    }
    /// Fractional sun-cosine index, `None` below the table (no source there).
    #[inline]
    fn sun_coord(&self, mu_s: f64) -> Option<f64> {
        let f = (mu_s - SOURCE_MIN_SUN_COSINE) / (1.0 - SOURCE_MIN_SUN_COSINE);
        (f >= 0.0).then(|| f.min(1.0) * (self.sun_cosines - 1) as f64)
    }
}

/// K_i on the [`SourceGrid`] for every scatterer i and wavelength:
/// `values[(((r·S + s)·M + m)·A + a)·(n_scat·n_λ) + i·n_λ + λ]`, W·m⁻²·sr⁻¹·nm⁻¹.
#[derive(Debug, Clone)]
pub struct SourceTable {
    pub grid: SourceGrid,
    pub scatterers: usize,
    pub wavelengths: usize,
    pub values: Vec<f64>,
}

#[inline]
fn split(coord: f64, count: usize) -> (usize, f64) {
    let i = (coord as usize).min(count - 2);
    (i, coord - i as f64)
}

impl SourceTable {
    pub fn zeros(grid: SourceGrid, scatterers: usize, wavelengths: usize) -> Self {
        let len = grid.nodes() * grid.directions() * scatterers * wavelengths;
        SourceTable {
            grid,
            scatterers,
            wavelengths,
            values: vec![0.0; len],
        }
    }

    /// Entries per solver node (r, μ_s).
    pub fn node_len(&self) -> usize {
        self.grid.directions() * self.scatterers * self.wavelengths
    }

    /// Adds w · K(r, μ_s, μ, φ) (quadrilinear) to `out` (length n_scat·n_λ) for a direction
    /// of view–sun cosine ν, whose azimuth from the sun is cos φ = (ν − μ μ_s)/(sin θ sin θ_s).
    /// Returns false where the sun is too far below the horizon for any source.
    #[inline]
    pub fn accumulate(
        &self,
        r: f64,
        mu_s: f64,
        mu: f64,
        nu: f64,
        weight: f64,
        out: &mut [f64],
    ) -> bool {
        let g = &self.grid;
        let Some(sc) = g.sun_coord(mu_s) else {
            return false;
        };
        let sin_view = (1.0 - mu * mu).max(0.0).sqrt();
        let sin_sun = (1.0 - mu_s * mu_s).max(0.0).sqrt();
        let cos_phi = if sin_view * sin_sun > 1e-9 {
            (nu - mu * mu_s) / (sin_view * sin_sun)
        } else {
            1.0
        };
        let (ir, fr) = split(g.radius_coord(r), g.radii);
        let (is, fs) = split(sc, g.sun_cosines);
        let (im, fm) = split(
            (mu.clamp(-1.0, 1.0) + 1.0) * 0.5 * (g.view_cosines - 1) as f64,
            g.view_cosines,
        );
        let (ia, fa) = split(
            cos_phi.clamp(-1.0, 1.0).acos() / PI * (g.azimuths - 1) as f64,
            g.azimuths,
        );
        let stride = self.scatterers * self.wavelengths;
        for (dr, wr) in [(0, 1.0 - fr), (1, fr)] {
            for (ds, ws) in [(0, 1.0 - fs), (1, fs)] {
                let node = (ir + dr) * g.sun_cosines + is + ds;
                for (dm, wm) in [(0, 1.0 - fm), (1, fm)] {
                    for (da, wa) in [(0, 1.0 - fa), (1, fa)] {
                        let w = weight * wr * ws * wm * wa;
                        if w == 0.0 {
                            continue;
                        }
                        let dir = (im + dm) * g.azimuths + ia + da;
                        let base = (node * g.directions() + dir) * stride;
                        for (o, v) in out.iter_mut().zip(&self.values[base..base + stride]) {
                            *o += w * v;
                        }
                    }
                }
            }
        }
        true
    }
}

/// Diffuse (sky) irradiance on the ground per wavelength, tabulated over the sun cosine axis of
/// the [`SourceGrid`] (W·m⁻²·nm⁻¹): `values[s·n_λ + λ]`.
#[derive(Debug, Clone)]
pub struct GroundIrradiance {
    pub grid: SourceGrid,
    pub wavelengths: usize,
    pub values: Vec<f64>,
}

impl GroundIrradiance {
    pub fn zeros(grid: SourceGrid, wavelengths: usize) -> Self {
        GroundIrradiance {
            grid,
            wavelengths,
            values: vec![0.0; grid.sun_cosines * wavelengths],
        }
    }

    /// Adds w · E(μ_s) (linear in μ_s) to `out`.
    #[inline]
    pub fn accumulate(&self, mu_s: f64, weight: f64, out: &mut [f64]) {
        let Some(c) = self.grid.sun_coord(mu_s) else {
            return;
        };
        let (i, f) = split(c, self.grid.sun_cosines);
        let n = self.wavelengths;
        for l in 0..n {
            out[l] +=
                weight * ((1.0 - f) * self.values[i * n + l] + f * self.values[(i + 1) * n + l]);
        }
    }
}

/// Which terms of the radiance a ray integration includes.
#[derive(Clone, Copy, Default)]
pub struct Terms<'a> {
    /// Single scattering of sunlight by the air (eq. 1).
    pub single: bool,
    /// Reflection of the direct sun by the ground.
    pub ground_direct: bool,
    /// Light scattered from the sky radiance summarised by K (orders ≥ 2).
    pub sources: Option<&'a SourceTable>,
    /// Reflection of the diffuse sky irradiance by the ground.
    pub ground_diffuse: Option<&'a GroundIrradiance>,
}

/// Per-thread working memory of an [`Integrator`].
#[derive(Default)]
pub struct Scratch {
    samples: RaySamples,
    breaks: Vec<f64>,
    density: Vec<f64>,
    columns: Vec<f64>,
    optical_depth: Vec<f64>,
    sources: Vec<f64>,
}

/// Integrates radiance along rays (see the module documentation for the equation).
pub struct Integrator<'a> {
    pub medium: &'a Medium,
    pub transmittance: &'a TransmittanceTable,
    rules: Rules,
    pub points_per_panel: usize,
}

impl Scratch {
    /// Transmittance per wavelength over the segment of the last [`Integrator::segment`] (or
    /// whole ray of [`Integrator::radiance`]): T = exp(−Σ_i β_i^e C_i), C_i the segment's
    /// column of constituent i (m).
    pub fn segment_transmittance(&self, medium: &Medium, out: &mut [f64]) {
        for (l, t) in out.iter_mut().enumerate() {
            *t = (-medium.optical_depth(&self.samples.total_columns_m, l)).exp();
        }
    }
}

impl<'a> Integrator<'a> {
    pub fn new(
        medium: &'a Medium,
        transmittance: &'a TransmittanceTable,
        points_per_panel: usize,
    ) -> Self {
        Integrator {
            medium,
            transmittance,
            rules: Rules::new(points_per_panel.max(1)),
            points_per_panel: points_per_panel.max(1),
        }
    }

    /// Spectral radiance (W·m⁻²·sr⁻¹·nm⁻¹) seen from radius r looking along a direction with
    /// zenith cosine μ, for a sun of zenith cosine μ_s, ν the cosine between view and sun.
    /// `out` has one entry per wavelength and is overwritten.
    pub fn radiance(
        &self,
        r: f64,
        mu: f64,
        mu_s: f64,
        nu: f64,
        terms: Terms,
        scratch: &mut Scratch,
        out: &mut [f64],
    ) {
        self.segment(r, mu, mu_s, nu, f64::INFINITY, terms, scratch, out);
    }

    /// As [`Self::radiance`] for the first `max_distance_m` metres of the ray only (aerial
    /// perspective): the light scattered toward the viewer between x and x_d, d = min(max
    /// distance, ray length), plus the ground's reflection only if the ray reaches the ground
    /// within it. The transmittance T(x, x_d) over the same segment is then
    /// [`Scratch::segment_transmittance`]. A max distance of ∞ (or beyond the ray) is the whole
    /// ray, so the sky map's radiance is the limit of the segment's.
    pub fn segment(
        &self,
        r: f64,
        mu: f64,
        mu_s: f64,
        nu: f64,
        max_distance_m: f64,
        terms: Terms,
        scratch: &mut Scratch,
        out: &mut [f64],
    ) {
        let m = self.medium;
        let nl = m.wavelength_count();
        let nc = m.constituents.len();
        out.iter_mut().for_each(|o| *o = 0.0);
        scratch.samples.clear_columns(nc);
        // A viewpoint above the top is fine: the samples begin where the ray enters the air
        // (`RaySamples::fill`), and a ray that misses it has length 0.
        let r = r.max(m.bottom_radius_m);
        let to_ground = distance_to_ground(m.bottom_radius_m, r, mu);
        let full = to_ground.unwrap_or_else(|| distance_to_top(m.top_radius_m, r, mu));
        let limit = if max_distance_m.is_nan() {
            0.0
        } else {
            max_distance_m.max(0.0)
        };
        let length = full.min(limit);
        // The ground term belongs to the segment only if the segment ends on the ground.
        let ground = to_ground.filter(|d| *d <= limit);
        if length <= 0.0 && ground.is_none() {
            return;
        }
        scratch.breaks.clear();
        if terms.single {
            shadow_crossings(
                m.bottom_radius_m,
                r,
                mu,
                mu_s,
                nu,
                length,
                &mut scratch.breaks,
            );
        }
        scratch.samples.fill(
            m,
            &self.rules,
            r,
            mu,
            length,
            &scratch.breaks,
            self.points_per_panel,
        );
        scratch.density.resize(nc, 0.0);
        scratch.columns.resize(nc, 0.0);
        scratch.optical_depth.resize(nl, 0.0);
        let n_scat = m.scatterers.len();
        scratch.sources.resize(n_scat * nl, 0.0);
        let phase: Vec<f64> = m.constituents.iter().map(|c| c.phase.eval(nu)).collect();
        let samples = &scratch.samples;
        for k in 0..samples.len() {
            let t = samples.distance_m[k];
            let w = samples.weight_m[k];
            let rt = radius_at(r, mu, t);
            let mu_t = ((r * mu + t) / rt).clamp(-1.0, 1.0);
            let mu_s_t = ((r * mu_s + t * nu) / rt).clamp(-1.0, 1.0);
            m.densities(rt, &mut scratch.density);
            let view_columns = &samples.columns_m[k * nc..(k + 1) * nc];
            for (l, tau) in scratch.optical_depth.iter_mut().enumerate() {
                *tau = m.optical_depth(view_columns, l);
            }
            let visible = if terms.single {
                sun_visible_fraction(m.bottom_radius_m, rt, mu_s_t, SUN_ANGULAR_RADIUS_RAD)
            } else {
                0.0
            };
            if visible > 0.0 {
                self.transmittance
                    .columns_to_top(rt, mu_s_t, &mut scratch.columns);
                for l in 0..nl {
                    let mut tau = scratch.optical_depth[l];
                    let mut scattering = 0.0;
                    for (i, c) in m.constituents.iter().enumerate() {
                        tau += c.extinction_per_m[l] * scratch.columns[i];
                        scattering += scratch.density[i] * c.scattering_per_m[l] * phase[i];
                    }
                    out[l] += w * visible * m.solar_irradiance[l] * (-tau).exp() * scattering;
                }
            }
            if let Some(sources) = terms.sources {
                scratch.sources.iter_mut().for_each(|s| *s = 0.0);
                if sources.accumulate(rt, mu_s_t, mu_t, nu, 1.0, &mut scratch.sources) {
                    for l in 0..nl {
                        let mut j = 0.0;
                        for (s, &ci) in m.scatterers.iter().enumerate() {
                            j += scratch.density[ci]
                                * m.constituents[ci].scattering_per_m[l]
                                * scratch.sources[s * nl + l];
                        }
                        out[l] += w * (-scratch.optical_depth[l]).exp() * j;
                    }
                }
            }
        }
        if ground.is_some() && (terms.ground_direct || terms.ground_diffuse.is_some()) {
            let rg = m.bottom_radius_m;
            let mu_s_g = ((r * mu_s + length * nu) / rg).clamp(-1.0, 1.0);
            let irradiance = &mut scratch.sources[..nl];
            irradiance.iter_mut().for_each(|e| *e = 0.0);
            if terms.ground_direct && mu_s_g > 0.0 {
                self.transmittance
                    .columns_to_top(rg, mu_s_g, &mut scratch.columns);
                for l in 0..nl {
                    let tau: f64 = m.optical_depth(&scratch.columns, l);
                    irradiance[l] += m.solar_irradiance[l] * mu_s_g * (-tau).exp();
                }
            }
            if let Some(diffuse) = terms.ground_diffuse {
                diffuse.accumulate(mu_s_g, 1.0, irradiance);
            }
            for l in 0..nl {
                let tau: f64 = m.optical_depth(&samples.total_columns_m, l);
                out[l] += (-tau).exp() * m.ground_albedo[l] / PI * irradiance[l];
            }
        }
    }
}
