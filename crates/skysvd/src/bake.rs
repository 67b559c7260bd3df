//! The bake: tabulates the sky over [`TableAxes`] from a solved [`SkyEngine`], fast.
//!
//! It evaluates the same equation as [`crate::scattering::Integrator`] (the reference path,
//! see its module documentation) but shares work the way precomputed-scattering systems do:
//! - each view ray's geometry (points, view transmittance, densities) depends only on the
//!   altitude and the view elevation, so it is built once and reused for all 128 × 64 sun
//!   elevations and azimuths;
//! - sun transmittance comes from a per-wavelength table (no exponential per sample);
//! - orders ≥ 2 are smooth in sun elevation and direction: they are integrated (from the
//!   solver's source table) on every second sun elevation and column, and interpolated.
//!   Single scattering and the ground's reflection of the direct sun are evaluated at every
//!   entry, since they carry the sharp features (aureole, horizon, sunset colours).
//!
//! The result matches `skysvd query` to ≲ 1 % (tested in `tests/pipeline.rs`).

use crate::atmosphere::SUN_ANGULAR_RADIUS_RAD;
use crate::axes::TableAxes;
use crate::error::Result;
use crate::geometry::{distance_to_ground, distance_to_top, radius_at, sun_visible_fraction};
use crate::progress::Progress;
use crate::ray::{RaySamples, Rules};
use crate::sky::SkyEngine;
use crate::table::{ChannelSet, SkyTable};
use crate::transmittance::SpectralTransmittance;
use rayon::prelude::*;
use std::f64::consts::PI;

/// What to bake.
#[derive(Debug, Clone, Copy)]
pub struct BakeSettings {
    pub axes: TableAxes,
    pub channels: ChannelSet,
    /// Gauss–Legendre points per ray panel for single scattering.
    pub points_per_panel: usize,
    /// Gauss–Legendre points per ray panel for orders ≥ 2.
    pub multiple_points_per_panel: usize,
    /// Orders ≥ 2 are integrated on every `multiple_step`-th sun elevation and sky-map column
    /// (every row: near the horizon they change too fast in elevation to interpolate).
    pub multiple_step: usize,
}

impl BakeSettings {
    /// The paper's resolution: 32 altitudes (0–20 km) × 128 sun elevations (−12°–90°) × a
    /// 64 × 64 sky map, linear sRGB.
    pub fn paper(bottom_radius_m: f64) -> Self {
        BakeSettings {
            axes: TableAxes {
                altitude_count: 32,
                altitude_min_m: 0.0,
                altitude_max_m: 20e3,
                sun_elevation_count: 128,
                sun_elevation_min_rad: (-12.0f64).to_radians(),
                sun_elevation_max_rad: 90.0f64.to_radians(),
                azimuth_count: 64,
                elevation_count: 64,
                bottom_radius_m,
            },
            channels: ChannelSet::Rgb,
            points_per_panel: 3,
            multiple_points_per_panel: 2,
            multiple_step: 2,
        }
    }
}

/// Per-wavelength weights of each output channel.
pub fn channel_weights(engine: &SkyEngine, channels: ChannelSet) -> Vec<Vec<f64>> {
    let colour = &engine.medium.colour;
    match channels {
        ChannelSet::Rgb => colour.srgb_weights().to_vec(),
        ChannelSet::Xyz => colour.xyz_weights.to_vec(),
        ChannelSet::Luminance => vec![colour.xyz_weights[1]
            .iter()
            .map(|w| w * crate::spectrum::LUMINOUS_EFFICACY_LM_PER_W)
            .collect()],
    }
}

/// Sample indices 0, step, 2·step, … within `start..end`, always including `end − 1`.
fn subsample(start: usize, end: usize, step: usize) -> Vec<usize> {
    let mut v: Vec<usize> = (start..end).step_by(step.max(1)).collect();
    if *v.last().unwrap() != end - 1 {
        v.push(end - 1);
    }
    v
}

/// For each full index in `start..end`: (position of the sub-sample below, weight of the next).
fn interpolation_map(
    sub: &[usize],
    offset: usize,
    start: usize,
    end: usize,
) -> Vec<(usize, usize, f64)> {
    (start..end)
        .map(|i| {
            let k = sub
                .partition_point(|&s| s <= i)
                .clamp(1, sub.len().max(2) - 1);
            if sub.len() == 1 {
                return (offset, offset, 0.0);
            }
            let (a, b) = (sub[k - 1], sub[k]);
            (offset + k - 1, offset + k, (i - a) as f64 / (b - a) as f64)
        })
        .collect()
}

/// A view ray's quantities that do not depend on the sun.
struct ViewRay {
    radius: Vec<f64>,
    distance: Vec<f64>,
    mu: Vec<f64>,
    /// w_k T_view(λ) ρ_i β_i(λ) per point, per scatterer, per wavelength: [k][scat][λ].
    weights: Vec<f64>,
    /// Ground: (distance, T(x, ground) α/π per wavelength).
    ground: Option<(f64, Vec<f64>)>,
}

struct Baker<'a> {
    engine: &'a SkyEngine,
    settings: BakeSettings,
    sun_table: SpectralTransmittance,
    rules: Rules,
    weights: Vec<Vec<f64>>,
}

impl Baker<'_> {
    fn view_ray(
        &self,
        r: f64,
        mu: f64,
        points_per_panel: usize,
        samples: &mut RaySamples,
    ) -> ViewRay {
        let m = &self.engine.medium;
        let nl = m.wavelength_count();
        let nc = m.constituents.len();
        let ns = m.scatterers.len();
        let ground = distance_to_ground(m.bottom_radius_m, r, mu);
        let length = ground.unwrap_or_else(|| distance_to_top(m.top_radius_m, r, mu));
        samples.fill(m, &self.rules, r, mu, length, &[], points_per_panel);
        let n = samples.len();
        let mut ray = ViewRay {
            radius: vec![0.0; n],
            distance: vec![0.0; n],
            mu: vec![0.0; n],
            weights: vec![0.0; n * ns * nl],
            ground: None,
        };
        let mut density = vec![0.0; nc];
        for k in 0..n {
            let t = samples.distance_m[k];
            let rt = radius_at(r, mu, t);
            ray.radius[k] = rt;
            ray.distance[k] = t;
            ray.mu[k] = ((r * mu + t) / rt).clamp(-1.0, 1.0);
            m.densities(rt, &mut density);
            let cols = &samples.columns_m[k * nc..(k + 1) * nc];
            for l in 0..nl {
                let tau: f64 = m.optical_depth(cols, l);
                let tw = samples.weight_m[k] * (-tau).exp();
                for (s, &ci) in m.scatterers.iter().enumerate() {
                    ray.weights[(k * ns + s) * nl + l] =
                        tw * density[ci] * m.constituents[ci].scattering_per_m[l];
                }
            }
        }
        if let Some(d) = ground {
            let t: Vec<f64> = (0..nl)
                .map(|l| {
                    let tau: f64 = m.optical_depth(&samples.total_columns_m, l);
                    (-tau).exp() * m.ground_albedo[l] / PI
                })
                .collect();
            ray.ground = Some((d, t));
        }
        ray
    }

    /// Single scattering + ground-reflected direct sun, spectral, for one sun and azimuth.
    fn single(
        &self,
        ray: &ViewRay,
        r: f64,
        mu_s: f64,
        nu: f64,
        sun_t: &mut [f64],
        out: &mut [f64],
    ) {
        let m = &self.engine.medium;
        let nl = m.wavelength_count();
        let ns = m.scatterers.len();
        out.iter_mut().for_each(|o| *o = 0.0);
        let phase: Vec<f64> = m
            .scatterers
            .iter()
            .map(|&ci| m.constituents[ci].phase.eval(nu))
            .collect();
        for k in 0..ray.radius.len() {
            let rt = ray.radius[k];
            let mu_s_t = ((r * mu_s + ray.distance[k] * nu) / rt).clamp(-1.0, 1.0);
            let visible =
                sun_visible_fraction(m.bottom_radius_m, rt, mu_s_t, SUN_ANGULAR_RADIUS_RAD);
            if visible == 0.0 {
                continue;
            }
            self.sun_table.to_top(rt, mu_s_t, sun_t);
            let w = &ray.weights[k * ns * nl..(k + 1) * ns * nl];
            for l in 0..nl {
                let mut s = 0.0;
                for (si, p) in phase.iter().enumerate() {
                    s += p * w[si * nl + l];
                }
                out[l] += visible * sun_t[l] * s;
            }
        }
        for l in 0..nl {
            out[l] *= m.solar_irradiance[l];
        }
        if let Some((d, t)) = &ray.ground {
            let mu_s_g = ((r * mu_s + d * nu) / m.bottom_radius_m).clamp(-1.0, 1.0);
            if mu_s_g > 0.0 {
                self.sun_table.to_top(m.bottom_radius_m, mu_s_g, sun_t);
                for l in 0..nl {
                    out[l] += t[l] * m.solar_irradiance[l] * mu_s_g * sun_t[l];
                }
            }
        }
    }

    /// Orders ≥ 2 (air and ground), spectral, for one sun and azimuth.
    fn multiple(
        &self,
        ray: &ViewRay,
        r: f64,
        mu_s: f64,
        nu: f64,
        k_buf: &mut [f64],
        out: &mut [f64],
    ) {
        let e = self.engine;
        let m = &e.medium;
        let nl = m.wavelength_count();
        let ns = m.scatterers.len();
        out.iter_mut().for_each(|o| *o = 0.0);
        if e.multiple.orders < 2 {
            return;
        }
        for k in 0..ray.radius.len() {
            let rt = ray.radius[k];
            let mu_t = ray.mu[k];
            let mu_s_t = ((r * mu_s + ray.distance[k] * nu) / rt).clamp(-1.0, 1.0);
            k_buf.iter_mut().for_each(|x| *x = 0.0);
            if !e
                .multiple
                .sources
                .accumulate(rt, mu_s_t, mu_t, nu, 1.0, k_buf)
            {
                continue;
            }
            let w = &ray.weights[k * ns * nl..(k + 1) * ns * nl];
            for (o, (wv, kv)) in (0..ns * nl).map(|i| (i % nl, (w[i], k_buf[i]))) {
                out[o] += wv * kv;
            }
        }
        if let Some((d, t)) = &ray.ground {
            let mu_s_g = ((r * mu_s + d * nu) / m.bottom_radius_m).clamp(-1.0, 1.0);
            let mut irradiance = vec![0.0; nl];
            e.multiple.ground.accumulate(mu_s_g, 1.0, &mut irradiance);
            for l in 0..nl {
                out[l] += t[l] * irradiance[l];
            }
        }
    }

    fn project(&self, spectrum: &[f64], out: &mut [f32]) {
        for (o, w) in out.iter_mut().zip(&self.weights) {
            *o = w.iter().zip(spectrum).map(|(a, b)| a * b).sum::<f64>() as f32;
        }
    }

    /// One altitude's slab: [sun][row][column][channel].
    fn slab(&self, altitude_index: usize, slab: &mut [f32], progress: &dyn Progress) {
        let a = &self.settings.axes;
        let m = &self.engine.medium;
        let nl = m.wavelength_count();
        let nch = self.weights.len();
        let h = a.altitude_m(altitude_index);
        let r = m.bottom_radius_m + h;
        let step = self.settings.multiple_step;
        let sub_sun = subsample(0, a.sun_elevation_count, step);
        let sub_col = subsample(0, a.azimuth_count, step);
        let mut samples = RaySamples::default();
        let (mut spectrum, mut sun_t, mut k_buf) = (
            vec![0.0; nl],
            vec![0.0; nl],
            vec![0.0; m.scatterers.len() * nl],
        );
        let mut pixel = vec![0.0f32; nch];
        let sun: Vec<(f64, f64)> = (0..a.sun_elevation_count)
            .map(|s| a.sun_elevation_rad(s).sin_cos())
            .collect();
        let cos_az: Vec<f64> = (0..a.azimuth_count)
            .map(|i| a.azimuth_rad(i).cos())
            .collect();
        // Orders ≥ 2 on every row (near the horizon they change too fast in elevation to
        // interpolate), every `step`-th sun elevation and column: [sun'][row][column'][channel].
        let mut multiple = vec![0.0f32; sub_sun.len() * a.elevation_count * sub_col.len() * nch];
        for row in 0..a.elevation_count {
            let (se, ce) = a.elevation_rad(row, h).sin_cos();
            let ray = self.view_ray(r, se, self.settings.points_per_panel, &mut samples);
            // Orders ≥ 2 vary slowly along the ray: fewer points suffice.
            let ms_ray =
                self.view_ray(r, se, self.settings.multiple_points_per_panel, &mut samples);
            for (s, &(ss, cs)) in sun.iter().enumerate() {
                let sub_sun_pos = sub_sun.iter().position(|&x| x == s);
                for (i, &ca) in cos_az.iter().enumerate() {
                    let nu = (ce * cs * ca + se * ss).clamp(-1.0, 1.0);
                    self.single(&ray, r, ss, nu, &mut sun_t, &mut spectrum);
                    self.project(&spectrum, &mut pixel);
                    let at = ((s * a.elevation_count + row) * a.azimuth_count + i) * nch;
                    slab[at..at + nch].copy_from_slice(&pixel);
                    if let Some(sp) = sub_sun_pos {
                        if let Some(cp) = sub_col.iter().position(|&x| x == i) {
                            self.multiple(&ms_ray, r, ss, nu, &mut k_buf, &mut spectrum);
                            self.project(&spectrum, &mut pixel);
                            let at = ((sp * a.elevation_count + row) * sub_col.len() + cp) * nch;
                            multiple[at..at + nch].copy_from_slice(&pixel);
                        }
                    }
                }
            }
            progress.advance(1);
        }
        // Add the interpolated orders ≥ 2.
        let sun_map = interpolation_map(&sub_sun, 0, 0, a.sun_elevation_count);
        let col_map = interpolation_map(&sub_col, 0, 0, a.azimuth_count);
        let nq = sub_col.len();
        let at = |s: usize, r: usize, c: usize| ((s * a.elevation_count + r) * nq + c) * nch;
        for (s, &(s0, s1, ws)) in sun_map.iter().enumerate() {
            for row in 0..a.elevation_count {
                for (i, &(c0, c1, wc)) in col_map.iter().enumerate() {
                    let dst = ((s * a.elevation_count + row) * a.azimuth_count + i) * nch;
                    for ch in 0..nch {
                        let v = |s, c| multiple[at(s, row, c) + ch] as f64;
                        let lerp_c = |s| (1.0 - wc) * v(s, c0) + wc * v(s, c1);
                        // Across sun elevations twilight light falls off exponentially:
                        // interpolate geometrically where both neighbours are positive.
                        let (v0, v1) = (lerp_c(s0), lerp_c(s1));
                        let v = if v0 > 0.0 && v1 > 0.0 {
                            v0.powf(1.0 - ws) * v1.powf(ws)
                        } else {
                            (1.0 - ws) * v0 + ws * v1
                        };
                        slab[dst + ch] += v as f32;
                    }
                }
            }
        }
    }
}

/// What a bake is, for budget messages.
pub fn bake_description(a: &TableAxes, channels: usize) -> String {
    format!(
        "a bake of {} altitudes x {} sun elevations x {}x{} directions x {channels} channels ({:.3e} entries)",
        a.altitude_count,
        a.sun_elevation_count,
        a.azimuth_count,
        a.elevation_count,
        crate::budget::table_entries(a, channels)
    )
}

/// Bakes the table. Progress phase: "sky table" (one item per altitude and sky-map row).
pub fn bake(
    engine: &SkyEngine,
    settings: &BakeSettings,
    progress: &dyn Progress,
) -> Result<SkyTable> {
    let mut settings = *settings;
    settings.axes.bottom_radius_m = engine.medium.bottom_radius_m;
    settings.axes.validate()?;
    let top = engine.top_altitude_m();
    if settings.axes.altitude_max_m > top {
        return Err(crate::Error::invalid(
            "altitude range",
            format!(
                "{} m exceeds the atmosphere's top ({top} m)",
                settings.axes.altitude_max_m
            ),
        ));
    }
    let a = settings.axes;
    crate::budget::check(
        &bake_description(&a, settings.channels.count()),
        crate::budget::bake_bytes(&a, settings.channels.count()),
    )?;
    let weights = channel_weights(engine, settings.channels);
    let nch = weights.len();
    let baker = Baker {
        engine,
        sun_table: engine.transmittance.spectral(&engine.medium),
        rules: Rules::new(
            settings
                .points_per_panel
                .max(settings.multiple_points_per_panel),
        ),
        weights,
        settings,
    };
    progress.phase("sky table", (a.altitude_count * a.elevation_count) as u64);
    let slab_len = a.sun_elevation_count * a.directions() * nch;
    let mut radiance = vec![0.0f32; a.altitude_count * slab_len];
    radiance
        .par_chunks_mut(slab_len)
        .enumerate()
        .for_each(|(i, slab)| baker.slab(i, slab, progress));
    // Sun transmittance per channel, weighted by the solar spectrum.
    let solar = &engine.medium.solar_irradiance;
    let toa_irradiance: Vec<f64> = baker
        .weights
        .iter()
        .map(|w| w.iter().zip(solar).map(|(a, b)| a * b).sum())
        .collect();
    let mut sun_transmittance = Vec::with_capacity(a.rows() * nch);
    for ai in 0..a.altitude_count {
        for s in 0..a.sun_elevation_count {
            let t = engine.sun_transmittance(a.altitude_m(ai), a.sun_elevation_rad(s));
            sun_transmittance.extend(
                crate::spectrum::channel_transmittance(&baker.weights, solar, &t)
                    .iter()
                    .map(|v| *v as f32),
            );
        }
    }
    let config = &engine.medium.config;
    Ok(SkyTable {
        axes: a,
        channels: settings.channels,
        atmosphere_name: config.name.clone(),
        atmosphere_hash: config.hash(),
        atmosphere_toml: config.to_toml(),
        top_radius_m: engine.medium.top_radius_m,
        radiance,
        sun_transmittance,
        toa_irradiance,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subsampling_keeps_ends_and_interpolates() {
        assert_eq!(subsample(0, 7, 2), vec![0, 2, 4, 6]);
        assert_eq!(subsample(0, 8, 2), vec![0, 2, 4, 6, 7]);
        let sub = subsample(4, 8, 2);
        let map = interpolation_map(&sub, 10, 4, 8);
        assert_eq!(map[0], (10, 11, 0.0));
        assert_eq!(map[1], (10, 11, 0.5));
        assert_eq!(map[3], (11, 12, 1.0));
    }
}
