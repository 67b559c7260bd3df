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
            crate::curve::group_curve(
                table,
                model,
                g,
                exposures,
                &counts,
                crate::curve::Skies::All,
            )
        })
        .collect();
    let chosen: Vec<usize> = curves.iter().map(|c| c.points.len() - 1).collect();
    let bands: Vec<(usize, usize)> = model.groups.iter().map(|g| (g.first_row, g.rows)).collect();
    let shared = crate::compress::shared_bytes(model, &bands);
    let codes = crate::compress::model_code_bytes(model);
    let bytes = |terms: &[usize]| crate::compress::model_bytes(model, shared, &codes, terms);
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
                .map(|i| normalised.at(i / per_row, y * per_row + i % per_row) as f32)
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

/// The off-grid checks' default sample counts: skies, and directions (or segments) per sky.
pub const DEFAULT_OFFGRID_SKIES: usize = 48;
pub const DEFAULT_OFFGRID_DIRECTIONS: usize = 128;

/// Off-grid errors against the physical reference.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct OffGridErrors {
    pub skies: usize,
    pub directions_per_sky: usize,
    pub offgrid_adaptive_max_code_error: f64,
    pub offgrid_adaptive_p999_code_error: f64,
    pub offgrid_relative_rms_error: f64,
}

/// The reference path's radiance where the off-grid check samples a model: `skies` random
/// (altitude, sun) points uniform in index coordinates (so almost surely between grid samples),
/// `directions` random directions each (deterministic seed). Solving them is the check's cost
/// (an atmosphere solve); a bake stores them with its table (docs/formats.md), so a
/// compression of it need not solve again.
#[derive(Debug, Clone, PartialEq)]
pub struct SkySamples {
    pub skies: usize,
    pub directions: usize,
    /// Sky after sky, `directions` each: [`SkySample::VALUES`] numbers per sample.
    pub samples: Vec<SkySample>,
}

/// One off-grid sample of [`SkySamples`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SkySample {
    pub altitude_m: f64,
    pub sun_elevation_rad: f64,
    /// Relative to the sun's bearing, as the model's [`crate::model::SkyMap::radiance`].
    pub azimuth_rad: f64,
    pub elevation_rad: f64,
    /// The reference's linear-sRGB radiance.
    pub radiance: [f64; 3],
}

impl SkySample {
    /// Numbers per sample in a table's block: the fields in order.
    pub const VALUES: usize = 7;

    pub fn to_values(&self) -> [f64; Self::VALUES] {
        let [r, g, b] = self.radiance;
        let s = self;
        [
            s.altitude_m,
            s.sun_elevation_rad,
            s.azimuth_rad,
            s.elevation_rad,
            r,
            g,
            b,
        ]
    }

    pub fn from_values(v: &[f64]) -> Self {
        SkySample {
            altitude_m: v[0],
            sun_elevation_rad: v[1],
            azimuth_rad: v[2],
            elevation_rad: v[3],
            radiance: [v[4], v[5], v[6]],
        }
    }
}

/// A random (altitude m, sun elevation rad) point of `a`, uniform in index coordinates (so
/// every cell is sampled alike), from `uniform`.
fn random_sky(a: &crate::axes::TableAxes, uniform: &mut impl FnMut() -> f64) -> (f64, f64) {
    let fa = uniform() * (a.altitude_count - 1) as f64;
    let fs = uniform() * (a.sun_elevation_count - 1) as f64;
    let h = a.altitude_min_m
        + (a.altitude_max_m - a.altitude_min_m) * (fa / (a.altitude_count - 1) as f64).powi(2);
    (h, a.sun_elevation_at_coord(fs))
}

impl SkySamples {
    /// Solves the reference at the samples of axes `a`.
    pub fn solve(
        engine: &SkyEngine,
        a: &crate::axes::TableAxes,
        skies: usize,
        directions: usize,
    ) -> crate::Result<Self> {
        crate::budget::check_offgrid(skies, directions)?;
        crate::budget::check(
            &format!("an off-grid check of {skies} skies x {directions} directions"),
            crate::budget::offgrid_bytes(skies, directions),
        )?;
        let mut uniform = xorshift_uniform(0x0FF6_81D5);
        let mut cases = vec![];
        for _ in 0..skies {
            let (h, sun) = random_sky(a, &mut uniform);
            for _ in 0..directions {
                let az = std::f64::consts::PI * uniform();
                cases.push((h, sun, az, (2.0 * uniform() - 1.0).asin()));
            }
        }
        let samples = cases
            .par_iter()
            .map_init(Scratch::default, |scratch, &(h, sun, az, el)| {
                let view = View {
                    altitude_m: h,
                    sun_elevation_rad: sun,
                    view_azimuth_rad: az,
                    view_elevation_rad: el,
                };
                let spectrum = engine.spectral_radiance(&view, scratch)?;
                Ok(SkySample {
                    altitude_m: h,
                    sun_elevation_rad: sun,
                    azimuth_rad: az,
                    elevation_rad: el,
                    radiance: engine.colour(&spectrum).linear_srgb,
                })
            })
            .collect::<crate::Result<_>>()?;
        Ok(SkySamples {
            skies,
            directions,
            samples,
        })
    }
}

/// Off-grid errors of `model` against the reference at `engine`'s samples
/// ([`SkySamples::solve`] then [`sky_sample_errors`]).
pub fn offgrid_errors(
    model: &SkyModel,
    engine: &SkyEngine,
    skies: usize,
    directions: usize,
) -> crate::Result<OffGridErrors> {
    Ok(sky_sample_errors(
        model,
        &SkySamples::solve(engine, &model.axes, skies, directions)?,
    ))
}

/// Off-grid errors of `model` at reference samples: per sky, every sample's code error at the
/// model's adaptive exposure of that sky, and ‖reference − model‖² / ‖reference‖².
pub fn sky_sample_errors(model: &SkyModel, reference: &SkySamples) -> OffGridErrors {
    let a = model.axes;
    let codes = SrgbCodes::new();
    let results: Vec<(Vec<f32>, f64)> = reference
        .samples
        .par_chunks(reference.directions.max(1))
        .map(|sky| {
            let (h, sun) = (sky[0].altitude_m, sky[0].sun_elevation_rad);
            let map = model.sky_map(h, sun);
            let k = 1.0 / sky_percentile(&a, h, &map.values, 3, EXPOSURE_PERCENTILE);
            let (mut errors, mut num, mut den) = (vec![], 0.0, 0.0);
            for s in sky {
                let got = map.radiance(s.azimuth_rad, s.elevation_rad);
                for c in 0..3 {
                    let (r, g) = (s.radiance[c] as f32, got[c]);
                    errors.push((codes.code(k as f32 * r) - codes.code(k as f32 * g)).abs());
                    num += ((r - g) as f64).powi(2);
                    den += (r as f64).powi(2);
                }
            }
            (errors, num / den.max(1e-300))
        })
        .collect();
    let all: Vec<f32> = results.iter().flat_map(|r| r.0.iter().copied()).collect();
    let (p999, max) = p999_and_max(all);
    OffGridErrors {
        skies: reference.skies,
        directions_per_sky: reference.directions,
        offgrid_adaptive_max_code_error: max as f64,
        offgrid_adaptive_p999_code_error: p999 as f64,
        offgrid_relative_rms_error: (results.iter().map(|r| r.1).sum::<f64>()
            / results.len().max(1) as f64)
            .sqrt(),
    }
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

/// The reference path at a table's off-grid checks (the sky's and, with an aerial
/// perspective, its segments), stored with the table (docs/formats.md).
#[derive(Debug, Clone, PartialEq)]
pub struct OffGridReference {
    pub sky: SkySamples,
    pub segments: Option<SegmentSamples>,
}

impl OffGridReference {
    /// Solves both checks at `skies` × `directions` samples of axes `a` (segments only if
    /// `aerial`).
    pub fn solve(
        engine: &SkyEngine,
        a: &crate::axes::TableAxes,
        skies: usize,
        directions: usize,
        aerial: bool,
    ) -> crate::Result<Self> {
        Ok(OffGridReference {
            sky: SkySamples::solve(engine, a, skies, directions)?,
            segments: match aerial {
                true => Some(SegmentSamples::solve(engine, a, skies, directions)?),
                false => None,
            },
        })
    }

    /// Whether these are the samples of a check at `skies` × `directions` (its segments too
    /// if `aerial`): then they serve it with no solve.
    pub fn covers(&self, skies: usize, directions: usize, aerial: bool) -> bool {
        let counts = (skies, directions);
        let segments = self
            .segments
            .as_ref()
            .is_some_and(|s| (s.skies, s.segments_per_sky) == counts);
        (self.sky.skies, self.sky.directions) == counts && (!aerial || segments)
    }
}

/// The reference path's segments where the aerial check samples a model: `skies` random
/// (altitude, sun) points (uniform in index coordinates, as [`SkySamples`]), `segments_per_sky`
/// random directions each (uniform over the sphere), each with a distance log-uniform from
/// 100 m to the ray's length, one segment in ten the whole ray. Stored with a table as
/// [`SkySamples`] are.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentSamples {
    pub skies: usize,
    pub segments_per_sky: usize,
    pub samples: Vec<SegmentSample>,
}

/// One segment of [`SegmentSamples`]: the reference's in-scatter over it, its whole ray's
/// radiance and its transmittance (linear sRGB; the transmittance as
/// `SkyEngine::rgb_transmittance`, unclamped).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentSample {
    pub altitude_m: f64,
    pub sun_elevation_rad: f64,
    pub azimuth_rad: f64,
    pub elevation_rad: f64,
    pub distance_m: f64,
    pub inscatter: [f64; 3],
    pub whole_ray: [f64; 3],
    pub transmittance: [f64; 3],
}

impl SegmentSample {
    /// Numbers per sample in a table's block: the fields in order.
    pub const VALUES: usize = 14;

    pub fn to_values(&self) -> [f64; Self::VALUES] {
        let s = self;
        let mut v = [0.0; Self::VALUES];
        v[..5].copy_from_slice(&[
            s.altitude_m,
            s.sun_elevation_rad,
            s.azimuth_rad,
            s.elevation_rad,
            s.distance_m,
        ]);
        v[5..8].copy_from_slice(&s.inscatter);
        v[8..11].copy_from_slice(&s.whole_ray);
        v[11..].copy_from_slice(&s.transmittance);
        v
    }

    pub fn from_values(v: &[f64]) -> Self {
        let three = |i: usize| [v[i], v[i + 1], v[i + 2]];
        SegmentSample {
            altitude_m: v[0],
            sun_elevation_rad: v[1],
            azimuth_rad: v[2],
            elevation_rad: v[3],
            distance_m: v[4],
            inscatter: three(5),
            whole_ray: three(8),
            transmittance: three(11),
        }
    }
}

impl SegmentSamples {
    /// Solves the reference at the segments of axes `a`.
    pub fn solve(
        engine: &SkyEngine,
        a: &crate::axes::TableAxes,
        skies: usize,
        segments_per_sky: usize,
    ) -> crate::Result<Self> {
        crate::budget::check_offgrid(skies, segments_per_sky)?;
        let mut uniform = xorshift_uniform(0x00AE_21A1);
        let m = &engine.medium;
        let mut cases = vec![];
        for _ in 0..skies {
            let (h, sun) = random_sky(a, &mut uniform);
            for i in 0..segments_per_sky {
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
                cases.push((h, sun, az, el, d));
            }
        }
        let samples = cases
            .par_iter()
            .map_init(Scratch::default, |scratch, &(h, sun, az, el, d)| {
                let view = View {
                    altitude_m: h,
                    sun_elevation_rad: sun,
                    view_azimuth_rad: az,
                    view_elevation_rad: el,
                };
                let (inscatter, transmittance) = engine.spectral_segment(&view, d, scratch)?;
                let (whole, _) = engine.spectral_segment(&view, f64::INFINITY, scratch)?;
                Ok(SegmentSample {
                    altitude_m: h,
                    sun_elevation_rad: sun,
                    azimuth_rad: az,
                    elevation_rad: el,
                    distance_m: d,
                    inscatter: engine.colour(&inscatter).linear_srgb,
                    whole_ray: engine.colour(&whole).linear_srgb,
                    transmittance: engine.rgb_transmittance(&transmittance),
                })
            })
            .collect::<crate::Result<_>>()?;
        Ok(SegmentSamples {
            skies,
            segments_per_sky,
            samples,
        })
    }
}

/// The aerial perspective of `model` against the reference at `engine`'s segments
/// ([`SegmentSamples::solve`] then [`segment_sample_errors`]).
pub fn aerial_errors(
    model: &SkyModel,
    engine: &SkyEngine,
    skies: usize,
    segments_per_sky: usize,
) -> crate::Result<AerialErrors> {
    if model.aerial.is_none() {
        return Err(no_aerial());
    }
    let reference = SegmentSamples::solve(engine, &model.axes, skies, segments_per_sky)?;
    segment_sample_errors(model, &reference)
}

fn no_aerial() -> crate::Error {
    crate::Error::invalid("model", "it has no aerial perspective to evaluate")
}

/// The aerial perspective of `model` at reference segments: in-scatter code errors at the
/// model's adaptive exposure of each sky (with the model's sky map, and with the reference's
/// whole ray in its place), and the transmittance's errors.
pub fn segment_sample_errors(
    model: &SkyModel,
    reference: &SegmentSamples,
) -> crate::Result<AerialErrors> {
    let a = model.axes;
    if model.aerial.is_none() {
        return Err(no_aerial());
    }
    let codes = SrgbCodes::new();
    /// (code errors, the aerial data's alone, [clamped |ΔT|, ratio, values outside, raw |ΔT|,
    /// raw ratio]).
    type Sky = (Vec<f32>, Vec<f32>, [f64; 5]);
    let results: Vec<Sky> = reference
        .samples
        .par_chunks(reference.segments_per_sky.max(1))
        .map(|sky| {
            let (h, sun) = (sky[0].altitude_m, sky[0].sun_elevation_rad);
            let map = model.sky_map(h, sun);
            let volume = model.aerial_volume(h, sun).expect("checked above");
            let k = (1.0 / sky_percentile(&a, h, &map.values, 3, EXPOSURE_PERCENTILE)) as f32;
            let (mut errors, mut alone, mut t) = (vec![], vec![], [0f64; 5]);
            for s in sky {
                let (az, el, d) = (s.azimuth_rad, s.elevation_rad, s.distance_m);
                let got = volume.aerial_perspective(&map, az, el, d);
                let (f, _) = volume.segment(az, el, d);
                let own = skysvd_runtime::aerial::inscatter(f, s.whole_ray.map(|v| v as f32));
                for c in 0..3 {
                    let (r, g) = (s.inscatter[c] as f32, got.inscatter[c]);
                    errors.push((codes.code(k * r) - codes.code(k * g)).abs());
                    alone.push((codes.code(k * r) - codes.code(k * own[c])).abs());
                    let model_t = got.transmittance[c] as f64;
                    let error = |want: f64| {
                        let dt = (model_t - want).abs();
                        (dt, dt / (0.01 * want).max(0.002))
                    };
                    let t_ref = s.transmittance[c];
                    let (dt, ratio) = error(t_ref.clamp(0.0, 1.0));
                    let (raw_dt, raw_ratio) = error(t_ref);
                    t[0] = t[0].max(dt);
                    t[1] = t[1].max(ratio);
                    t[2] += f64::from(u8::from(ratio > 1.0));
                    t[3] = t[3].max(raw_dt);
                    t[4] = t[4].max(raw_ratio);
                }
            }
            (errors, alone, t)
        })
        .collect();
    let all: Vec<f32> = results.iter().flat_map(|r| r.0.iter().copied()).collect();
    let (p999, max) = p999_and_max(all);
    let alone: Vec<f32> = results.iter().flat_map(|r| r.1.iter().copied()).collect();
    let (alone_p999, alone_max) = p999_and_max(alone);
    let worst = |i: usize| results.iter().fold(0.0, |m: f64, r| m.max(r.2[i]));
    let outside: f64 = results.iter().map(|r| r.2[2]).sum();
    let segments = reference.samples.len();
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
