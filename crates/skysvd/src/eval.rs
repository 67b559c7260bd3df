//! Error metrics of a model against its table and against the physical reference
//! (docs/error.md):
//! - fixed exposure (the paper's): one exposure for the whole table, 1/L98 of the sea-level,
//!   highest-sun sky, then 8-bit sRGB codes; max |before − after| in codes (continuous, not
//!   rounded);
//! - adaptive exposure: every (altitude, sun) sky exposed by its own 1/L98; max and 99.9th
//!   percentile of the code error;
//! - relative RMS error in linear radiance: per sky ‖before − after‖ / ‖before‖, RMS over skies;
//! - off-grid: random (altitude, sun) between grid samples and random directions, the model
//!   against the reference path (`skysvd query`), adaptive codes and relative RMS.
//!
//! L98 is the solid-angle-weighted 98th percentile of luminance above the horizon.

use crate::display::{sky_percentile, SrgbCodes, EXPOSURE_PERCENTILE};
use crate::model::SkyModel;
use crate::scattering::Scratch;
use crate::sky::{SkyEngine, View};
use crate::table::SkyTable;
use rayon::prelude::*;
use serde::Serialize;

/// The exposures of a table's rows.
pub struct Exposures {
    pub fixed: f64,
    pub adaptive: Vec<f64>,
}

pub fn exposures(table: &SkyTable) -> Exposures {
    let a = &table.axes;
    let nc = table.channel_count();
    let adaptive: Vec<f64> = (0..a.rows())
        .into_par_iter()
        .map(|row| {
            let (ai, si) = (row / a.sun_elevation_count, row % a.sun_elevation_count);
            1.0 / sky_percentile(
                a,
                a.altitude_m(ai),
                table.sky_map(ai, si),
                nc,
                EXPOSURE_PERCENTILE,
            )
        })
        .collect();
    Exposures {
        fixed: adaptive[a.sun_elevation_count - 1],
        adaptive,
    }
}

/// Errors of a model (docs/error.md's grid metrics; `crate::curve` measures them).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TermErrors {
    /// Terms over all groups.
    pub terms: usize,
    /// Terms of each column group.
    pub group_terms: Vec<usize>,
    pub model_bytes: usize,
    pub fixed_max_code_error: f64,
    pub adaptive_max_code_error: f64,
    pub adaptive_p999_code_error: f64,
    pub relative_rms_error: f64,
}

/// A model's grid errors against its table (each group at its own terms), per group the errors
/// with that group at each measured count ([`crate::curve::measured_counts`]) and the others at
/// theirs, and the term map for `threshold_codes` (fixed exposure).
pub fn model_errors(
    table: &SkyTable,
    model: &SkyModel,
    exposures: &Exposures,
    threshold_codes: f64,
) -> (TermErrors, Vec<Vec<TermErrors>>, Vec<Option<usize>>) {
    let curves: Vec<crate::curve::GroupCurve> = model
        .groups
        .iter()
        .map(|g| {
            let counts = crate::curve::measured_counts(g.terms);
            crate::curve::group_curve(table, model, g, exposures, &counts)
        })
        .collect();
    let chosen: Vec<usize> = curves.iter().map(|c| c.points.len() - 1).collect();
    let bands: Vec<(usize, usize)> = model.groups.iter().map(|g| (g.first_row, g.rows)).collect();
    let shared = crate::compress::shared_bytes(model, &bands);
    let bytes = |terms: &[usize]| crate::compress::model_bytes(model, shared, terms);
    let (errors, per_group) = crate::curve::report(table, &curves, &chosen, &bytes);
    let term_map = crate::curve::term_map(&model.axes, &model.groups, &curves, threshold_codes);
    (errors, per_group, term_map)
}

/// The table itself as a model, f32, nothing truncated: one group per sky-map elevation row
/// whose s holds the table's normalised rows and whose t is the identity, so the runtime
/// interpolates it exactly as it interpolates any model of the table. Its off-grid error
/// against the reference is the floor every model of the table shares: what the grid's
/// sampling of altitude, sun elevation and direction costs (docs/error.md).
pub fn table_as_model(table: &SkyTable) -> SkyModel {
    let settings = crate::compress::CompressSettings {
        precision: crate::model::Precision::F32,
        ..Default::default()
    };
    let normalised = crate::compress::normalise(table, settings.transform, &exposures(table));
    let mut model = crate::compress::model_shell(table, &normalised, &settings);
    let a = table.axes;
    let per_row = a.azimuth_count * 3;
    model.groups = (0..a.elevation_count)
        .map(|y| crate::model::FactorGroup {
            first_row: y,
            rows: 1,
            terms: per_row,
            s: (0..a.rows() * per_row)
                .map(|i| normalised.matrix[(i / per_row, y * per_row + i % per_row)] as f32)
                .collect(),
            t: (0..per_row * per_row)
                .map(|i| if i / per_row == i % per_row { 1.0 } else { 0.0 })
                .collect(),
            quantisers: vec![],
        })
        .collect();
    model
}

/// A deterministic uniform generator on [0, 1) (xorshift64, 53-bit mantissa): the same random
/// checks on every machine.
fn xorshift_uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed;
    move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The 99.9th percentile and the maximum of a sample (0 for an empty one).
fn p999_and_max(mut all: Vec<f32>) -> (f32, f32) {
    all.sort_by(f32::total_cmp);
    let p999 = all
        .get(((all.len() as f64 * 0.999) as usize).min(all.len().saturating_sub(1)))
        .copied()
        .unwrap_or(0.0);
    (p999, all.last().copied().unwrap_or(0.0))
}

/// Off-grid errors against the physical reference.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct OffGridErrors {
    pub skies: usize,
    pub directions_per_sky: usize,
    pub offgrid_adaptive_max_code_error: f64,
    pub offgrid_adaptive_p999_code_error: f64,
    pub offgrid_relative_rms_error: f64,
}

/// Samples `skies` random (altitude, sun) points uniformly in index coordinates (so almost
/// surely between grid samples) and
/// `directions` random directions each (deterministic seed), comparing model and reference.
pub fn offgrid_errors(
    model: &SkyModel,
    engine: &SkyEngine,
    skies: usize,
    directions: usize,
) -> crate::Result<OffGridErrors> {
    let a = model.axes;
    crate::budget::check_offgrid(skies, directions)?;
    crate::budget::check(
        &format!("an off-grid check of {skies} skies x {directions} directions"),
        crate::budget::offgrid_bytes(skies, directions),
    )?;
    let mut uniform = xorshift_uniform(0x0FF6_81D5);
    let mut cases = vec![];
    for _ in 0..skies {
        // Uniform in index coordinates, so every cell is sampled alike.
        let fa = uniform() * (a.altitude_count - 1) as f64;
        let fs = uniform() * (a.sun_elevation_count - 1) as f64;
        let h = a.altitude_min_m
            + (a.altitude_max_m - a.altitude_min_m) * (fa / (a.altitude_count - 1) as f64).powi(2);
        let sun = a.sun_elevation_at_coord(fs);
        let dirs: Vec<(f64, f64)> = (0..directions)
            .map(|_| {
                (
                    std::f64::consts::PI * uniform(),
                    (2.0 * uniform() - 1.0).asin(),
                )
            })
            .collect();
        cases.push((h, sun, dirs));
    }
    let codes = SrgbCodes::new();
    let results: Vec<(Vec<f32>, f64)> = cases
        .par_iter()
        .map_init(
            Scratch::default,
            |scratch, (h, sun, dirs)| -> crate::Result<(Vec<f32>, f64)> {
                let map = model.sky_map(*h, *sun);
                let k = 1.0 / sky_percentile(&a, *h, &map.values, 3, EXPOSURE_PERCENTILE);
                let (mut errors, mut num, mut den) = (vec![], 0.0, 0.0);
                for &(az, el) in dirs {
                    let spectrum = engine.spectral_radiance(
                        &View {
                            altitude_m: *h,
                            sun_elevation_rad: *sun,
                            view_azimuth_rad: az,
                            view_elevation_rad: el,
                        },
                        scratch,
                    )?;
                    let reference = engine.colour(&spectrum).linear_srgb;
                    let got = map.radiance(az, el);
                    for c in 0..3 {
                        let (r, g) = (reference[c] as f32, got[c]);
                        errors.push((codes.code(k as f32 * r) - codes.code(k as f32 * g)).abs());
                        num += ((r - g) as f64).powi(2);
                        den += (r as f64).powi(2);
                    }
                }
                Ok((errors, num / den.max(1e-300)))
            },
        )
        .collect::<crate::Result<_>>()?;
    let all: Vec<f32> = results.iter().flat_map(|r| r.0.iter().copied()).collect();
    let (p999, max) = p999_and_max(all);
    Ok(OffGridErrors {
        skies,
        directions_per_sky: directions,
        offgrid_adaptive_max_code_error: max as f64,
        offgrid_adaptive_p999_code_error: p999 as f64,
        offgrid_relative_rms_error: (results.iter().map(|r| r.1).sum::<f64>()
            / results.len().max(1) as f64)
            .sqrt(),
    })
}

/// The aerial perspective of a model against the reference path at random segments.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct AerialErrors {
    pub segments: usize,
    /// In-scattered radiance, adaptive exposure of each sky (the model's own L98), codes.
    pub inscatter_max_code_error: f64,
    pub inscatter_p999_code_error: f64,
    /// The same with the reference's own whole-ray radiance in place of the model's sky map
    /// (L_in = M (f ⊙ M⁻¹ L_ref)): the error of the aerial data alone, without the sky
    /// model's (the whole ray is then exact).
    pub fraction_max_code_error: f64,
    pub fraction_p999_code_error: f64,
    /// Largest |T_model − T_reference| over channels, the reference clamped to [0, 1] (the
    /// model's T is: a renderer needs T ≥ 0, and the reference's linear-sRGB T dips below 0 on
    /// long grazing rays, docs/aerial-perspective.md).
    pub transmittance_max_abs_error: f64,
    /// Largest |ΔT| / max(0.01 · T_reference, 0.002), the reference clamped: ≤ 1 meets "1 % or
    /// 0.002 absolute".
    pub transmittance_max_tolerance_ratio: f64,
    /// Share of channel values whose ratio exceeds 1 (reference clamped).
    pub transmittance_outside_fraction: f64,
    /// The same two maxima against the reference as it is (negative values included).
    pub transmittance_raw_max_abs_error: f64,
    pub transmittance_raw_max_tolerance_ratio: f64,
}

/// Samples `skies` random (altitude, sun) points (uniform in index coordinates, as
/// [`offgrid_errors`]), `segments_per_sky` random directions each (uniform over the sphere) and
/// for each a distance log-uniform from 100 m to the ray's length, one segment in ten the whole
/// ray; compares the model's aerial perspective with `SkyEngine::spectral_segment`.
pub fn aerial_errors(
    model: &SkyModel,
    engine: &SkyEngine,
    skies: usize,
    segments_per_sky: usize,
) -> crate::Result<AerialErrors> {
    let a = model.axes;
    if model.aerial.is_none() {
        return Err(crate::Error::invalid(
            "model",
            "it has no aerial perspective to evaluate",
        ));
    }
    crate::budget::check_offgrid(skies, segments_per_sky)?;
    let mut uniform = xorshift_uniform(0x00AE_21A1);
    let m = &engine.medium;
    let mut cases = vec![];
    for _ in 0..skies {
        let fa = uniform() * (a.altitude_count - 1) as f64;
        let fs = uniform() * (a.sun_elevation_count - 1) as f64;
        let h = a.altitude_min_m
            + (a.altitude_max_m - a.altitude_min_m) * (fa / (a.altitude_count - 1) as f64).powi(2);
        let sun = a.sun_elevation_at_coord(fs);
        let segments: Vec<(f64, f64, f64)> = (0..segments_per_sky)
            .map(|i| {
                let az = std::f64::consts::PI * uniform();
                let el = (2.0 * uniform() - 1.0).asin();
                let (length, _) = crate::geometry::view_ray_length_m(
                    m.bottom_radius_m,
                    m.top_radius_m,
                    m.bottom_radius_m + h,
                    el.sin(),
                );
                let u = uniform();
                let d = if i % 10 == 9 {
                    1.5 * length + 1.0
                } else {
                    (100f64.ln() + u * (length.max(101.0).ln() - 100f64.ln())).exp()
                };
                (az, el, d)
            })
            .collect();
        cases.push((h, sun, segments));
    }
    let codes = SrgbCodes::new();
    /// (code errors, the aerial data's alone, [clamped |ΔT|, ratio, values outside, raw |ΔT|,
    /// raw ratio]).
    type Sky = (Vec<f32>, Vec<f32>, [f64; 5]);
    let results: Vec<Sky> = cases
        .par_iter()
        .map_init(
            Scratch::default,
            |scratch, (h, sun, segments)| -> crate::Result<Sky> {
                let map = model.sky_map(*h, *sun);
                let volume = model.aerial_volume(*h, *sun).expect("checked above");
                let k = (1.0 / sky_percentile(&a, *h, &map.values, 3, EXPOSURE_PERCENTILE)) as f32;
                let (mut errors, mut alone, mut t) = (vec![], vec![], [0f64; 5]);
                for &(az, el, d) in segments {
                    let view = View {
                        altitude_m: *h,
                        sun_elevation_rad: *sun,
                        view_azimuth_rad: az,
                        view_elevation_rad: el,
                    };
                    let (inscatter, transmittance) = engine.spectral_segment(&view, d, scratch)?;
                    let reference = engine.colour(&inscatter).linear_srgb;
                    let t_ref = engine.rgb_transmittance(&transmittance);
                    let got = volume.aerial_perspective(&map, az, el, d);
                    let (whole, _) = engine.spectral_segment(&view, f64::INFINITY, scratch)?;
                    let whole = engine.colour(&whole).linear_srgb;
                    let (f, _) = volume.segment(az, el, d);
                    let own = skysvd_runtime::aerial::inscatter(f, whole.map(|v| v as f32));
                    for c in 0..3 {
                        let (r, g) = (reference[c] as f32, got.inscatter[c]);
                        errors.push((codes.code(k * r) - codes.code(k * g)).abs());
                        alone.push((codes.code(k * r) - codes.code(k * own[c])).abs());
                        let model_t = got.transmittance[c] as f64;
                        let error = |want: f64| {
                            let dt = (model_t - want).abs();
                            (dt, dt / (0.01 * want).max(0.002))
                        };
                        let (dt, ratio) = error(t_ref[c].clamp(0.0, 1.0));
                        let (raw_dt, raw_ratio) = error(t_ref[c]);
                        t[0] = t[0].max(dt);
                        t[1] = t[1].max(ratio);
                        t[2] += f64::from(u8::from(ratio > 1.0));
                        t[3] = t[3].max(raw_dt);
                        t[4] = t[4].max(raw_ratio);
                    }
                }
                Ok((errors, alone, t))
            },
        )
        .collect::<crate::Result<_>>()?;
    let all: Vec<f32> = results.iter().flat_map(|r| r.0.iter().copied()).collect();
    let (p999, max) = p999_and_max(all);
    let alone: Vec<f32> = results.iter().flat_map(|r| r.1.iter().copied()).collect();
    let (alone_p999, alone_max) = p999_and_max(alone);
    let worst = |i: usize| results.iter().fold(0.0, |m: f64, r| m.max(r.2[i]));
    let outside: f64 = results.iter().map(|r| r.2[2]).sum();
    let segments = skies * segments_per_sky;
    Ok(AerialErrors {
        segments,
        inscatter_max_code_error: max as f64,
        inscatter_p999_code_error: p999 as f64,
        fraction_max_code_error: alone_max as f64,
        fraction_p999_code_error: alone_p999 as f64,
        transmittance_max_abs_error: worst(0),
        transmittance_max_tolerance_ratio: worst(1),
        transmittance_outside_fraction: outside / (3 * segments).max(1) as f64,
        transmittance_raw_max_abs_error: worst(3),
        transmittance_raw_max_tolerance_ratio: worst(4),
    })
}
