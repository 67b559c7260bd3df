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

/// Errors of the model truncated to `terms` terms.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TermErrors {
    pub terms: usize,
    pub model_bytes: usize,
    pub fixed_max_code_error: f64,
    pub adaptive_max_code_error: f64,
    pub adaptive_p999_code_error: f64,
    pub relative_rms_error: f64,
}

/// Histogram resolution of code errors: 1/50 code over the full 0–255 range.
const BINS: usize = 12750;
const BIN_WIDTH: f64 = 0.02;

struct Accum {
    fixed: Vec<f64>,
    adaptive: Vec<f64>,
    histogram: Vec<u32>,
    relative_sq: Vec<f64>,
    direction_fixed: Vec<f32>,
}

impl Accum {
    fn new(terms: usize, directions: usize) -> Self {
        Accum {
            fixed: vec![0.0; terms],
            adaptive: vec![0.0; terms],
            histogram: vec![0; terms * BINS],
            relative_sq: vec![0.0; terms],
            direction_fixed: vec![0.0; terms * directions],
        }
    }
    fn merge(mut self, o: Accum) -> Accum {
        for (a, b) in self.fixed.iter_mut().zip(&o.fixed) {
            *a = a.max(*b);
        }
        for (a, b) in self.adaptive.iter_mut().zip(&o.adaptive) {
            *a = a.max(*b);
        }
        for (a, b) in self.histogram.iter_mut().zip(&o.histogram) {
            *a += *b;
        }
        for (a, b) in self.relative_sq.iter_mut().zip(&o.relative_sq) {
            *a += b;
        }
        for (a, b) in self.direction_fixed.iter_mut().zip(&o.direction_fixed) {
            *a = a.max(*b);
        }
        self
    }
}

/// Table-vs-model errors for every prefix 1..=model.terms of the model's terms, and per
/// sky-map direction the smallest term count whose fixed-exposure error stays below
/// `threshold_codes` over all rows (`None` if even all terms do not).
pub fn errors_by_terms(
    table: &SkyTable,
    model: &SkyModel,
    exposures: &Exposures,
    threshold_codes: f64,
) -> (Vec<TermErrors>, Vec<Option<usize>>) {
    let a = &table.axes;
    let l = model.terms;
    let cols = a.directions() * 3;
    let dirs = a.directions();
    let codes = SrgbCodes::new();
    let acc = (0..a.rows())
        .into_par_iter()
        // Few, long jobs: each accumulator holds a histogram per term count.
        .with_min_len(a.rows().div_ceil(4 * rayon::current_num_threads()).max(1))
        .fold(
            || Accum::new(l, dirs),
            |mut acc, row| {
                let original = &table.radiance[row * cols..(row + 1) * cols];
                let scale = model.row_scale[row];
                let (kf, ka) = (exposures.fixed as f32, exposures.adaptive[row] as f32);
                let norm: f64 = original
                    .iter()
                    .map(|v| (*v as f64).powi(2))
                    .sum::<f64>()
                    .max(1e-300);
                let mut sum = vec![0.0f32; cols];
                let s = &model.s[row * l..(row + 1) * l];
                for k in 0..l {
                    let t = &model.t[k * cols..(k + 1) * cols];
                    let (mut fixed, mut adaptive, mut sq) = (0.0f32, 0.0f32, 0.0f64);
                    for c in 0..cols {
                        sum[c] += s[k] * t[c];
                        let v = model.transform.apply(sum[c], scale * model.column_scale[c]);
                        let o = original[c];
                        let fe = (codes.code(kf * o) - codes.code(kf * v)).abs();
                        let ae = (codes.code(ka * o) - codes.code(ka * v)).abs();
                        fixed = fixed.max(fe);
                        adaptive = adaptive.max(ae);
                        let d = &mut acc.direction_fixed[k * dirs + c / 3];
                        *d = d.max(fe);
                        acc.histogram
                            [k * BINS + ((ae as f64 / BIN_WIDTH) as usize).min(BINS - 1)] += 1;
                        sq += ((o - v) as f64).powi(2);
                    }
                    acc.fixed[k] = acc.fixed[k].max(fixed as f64);
                    acc.adaptive[k] = acc.adaptive[k].max(adaptive as f64);
                    acc.relative_sq[k] += sq / norm;
                }
                acc
            },
        )
        .reduce(|| Accum::new(l, dirs), Accum::merge);
    let total = (a.rows() * cols) as u64;
    let curve = (0..l)
        .map(|k| {
            let hist = &acc.histogram[k * BINS..(k + 1) * BINS];
            let mut seen = 0u64;
            let target = (total as f64 * 0.999).ceil() as u64;
            let p999 = hist
                .iter()
                .position(|n| {
                    seen += *n as u64;
                    seen >= target
                })
                .map_or(BINS as f64 * BIN_WIDTH, |b| (b + 1) as f64 * BIN_WIDTH);
            TermErrors {
                terms: k + 1,
                model_bytes: truncated(model, k + 1).to_bytes().len(),
                fixed_max_code_error: acc.fixed[k],
                adaptive_max_code_error: acc.adaptive[k],
                adaptive_p999_code_error: p999,
                relative_rms_error: (acc.relative_sq[k] / a.rows() as f64).sqrt(),
            }
        })
        .collect();
    let term_map = (0..dirs)
        .map(|d| {
            (0..l)
                .find(|k| acc.direction_fixed[k * dirs + d] < threshold_codes as f32)
                .map(|k| k + 1)
        })
        .collect();
    (curve, term_map)
}

/// Per table row (sky), the model's worst fixed- and adaptive-exposure code errors.
pub fn row_max_errors(
    table: &SkyTable,
    model: &SkyModel,
    exposures: &Exposures,
) -> Vec<(f64, f64)> {
    let a = &table.axes;
    let codes = SrgbCodes::new();
    (0..a.rows())
        .into_par_iter()
        .map(|row| {
            let (ai, si) = (row / a.sun_elevation_count, row % a.sun_elevation_count);
            let map = model.sky_map(a.altitude_m(ai), a.sun_elevation_rad(si));
            let (kf, ka) = (exposures.fixed as f32, exposures.adaptive[row] as f32);
            map.values.iter().zip(table.sky_map(ai, si)).fold(
                (0.0f64, 0.0f64),
                |(f, ad), (v, o)| {
                    let fe = (codes.code(kf * o) - codes.code(kf * v)).abs() as f64;
                    let ae = (codes.code(ka * o) - codes.code(ka * v)).abs() as f64;
                    (f.max(fe), ad.max(ae))
                },
            )
        })
        .collect()
}

/// The model keeping only its first `terms` terms.
pub fn truncated(model: &SkyModel, terms: usize) -> SkyModel {
    let (s, t, quantisers) =
        crate::model::truncated_factors(&model.s, &model.t, &model.quantisers, model.terms, terms);
    SkyModel {
        terms: terms.clamp(1, model.terms),
        s,
        t,
        quantisers,
        ..model.clone()
    }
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
        let (lo, hi) = (a.sun_elevation_min_rad.sin(), a.sun_elevation_max_rad.sin());
        let sun = (lo + (hi - lo) * fs / (a.sun_elevation_count - 1) as f64).asin();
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
    /// Largest |T_model − T_reference| over channels.
    pub transmittance_max_abs_error: f64,
    /// Largest |ΔT| / max(0.01 · T_reference, 0.002): ≤ 1 meets "1 % or 0.002 absolute".
    pub transmittance_max_tolerance_ratio: f64,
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
        let fs = uniform();
        let h = a.altitude_min_m
            + (a.altitude_max_m - a.altitude_min_m) * (fa / (a.altitude_count - 1) as f64).powi(2);
        let sun =
            a.sun_elevation_min_rad + (a.sun_elevation_max_rad - a.sun_elevation_min_rad) * fs;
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
    type Sky = (Vec<f32>, f64, f64);
    let results: Vec<Sky> = cases
        .par_iter()
        .map_init(
            Scratch::default,
            |scratch, (h, sun, segments)| -> crate::Result<Sky> {
                let map = model.sky_map(*h, *sun);
                let volume = model.aerial_volume(*h, *sun).expect("checked above");
                let k = (1.0 / sky_percentile(&a, *h, &map.values, 3, EXPOSURE_PERCENTILE)) as f32;
                let (mut errors, mut t_abs, mut t_ratio) = (vec![], 0f64, 0f64);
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
                    for c in 0..3 {
                        let (r, g) = (reference[c] as f32, got.inscatter[c]);
                        errors.push((codes.code(k * r) - codes.code(k * g)).abs());
                        let dt = (got.transmittance[c] as f64 - t_ref[c]).abs();
                        t_abs = t_abs.max(dt);
                        t_ratio = t_ratio.max(dt / (0.01 * t_ref[c]).max(0.002));
                    }
                }
                Ok((errors, t_abs, t_ratio))
            },
        )
        .collect::<crate::Result<_>>()?;
    let all: Vec<f32> = results.iter().flat_map(|r| r.0.iter().copied()).collect();
    let (p999, max) = p999_and_max(all);
    Ok(AerialErrors {
        segments: skies * segments_per_sky,
        inscatter_max_code_error: max as f64,
        inscatter_p999_code_error: p999 as f64,
        transmittance_max_abs_error: results.iter().fold(0.0, |m, r| m.max(r.1)),
        transmittance_max_tolerance_ratio: results.iter().fold(0.0, |m, r| m.max(r.2)),
    })
}
