//! Truncated SVD of the sky table (the paper's eq. 4): I ≈ Σ_{k=1..L} s_k(h, φ_sun) t_k(θ, φ).
//!
//! The matrix has one row per (altitude, sun elevation) and one column per (direction,
//! channel): channels are stacked so that all three share the s_k. Before the SVD each row is
//! divided by its RMS (noon and twilight rows differ by 10⁴ and more, and the adaptive-exposure
//! metric cares about each row on its own scale) and each column by its RMS over the scaled
//! rows (so dim directions, where 8-bit sRGB codes are densest, weigh as much as the bright
//! aureole). The model stores both scales; reconstruction is
//!   I[row, col] = row_scale[row] · column_scale[col] · Σ_k s[row, k] t[k, col].
//! The factorisation is a randomized SVD (Halko, Martinsson & Tropp 2011, with power
//! iterations), checked against faer's dense thin SVD in the tests.

use crate::error::{Error, Result};
use crate::eval::Exposures;
use crate::model::Transform;
use crate::table::SkyTable;
use faer::Mat;

/// Normalised matrix and its scales.
pub struct Normalised {
    pub rows: usize,
    pub cols: usize,
    pub matrix: Mat<f64>,
    pub row_scale: Vec<f64>,
    pub column_scale: Vec<f64>,
}

/// Radiance below this fraction of its sky's RMS is raised to it before taking logarithms
/// (out-of-gamut negatives included): 1e-5 of a sky's scale is < 0.05 of an 8-bit code even
/// under adaptive exposure, and such values display as black either way.
pub const LOG_FLOOR: f64 = 1e-5;

/// Builds the normalised matrix of a table for a transform (`exposures` of the same table:
/// the gamma transform's row scales).
pub fn normalise(table: &SkyTable, transform: Transform, exposures: &Exposures) -> Normalised {
    let rows = table.axes.rows();
    let cols = table.axes.directions() * table.channel_count();
    let data = &table.radiance;
    let tiny = 1e-30;
    let rms: Vec<f64> = (0..rows)
        .map(|r| {
            let row = &data[r * cols..(r + 1) * cols];
            let ms = row.iter().map(|v| (*v as f64).powi(2)).sum::<f64>() / cols as f64;
            ms.sqrt().max(tiny)
        })
        .collect();
    match transform {
        Transform::Linear => {
            let row_scale = rms;
            let mut column_scale = vec![0.0; cols];
            for r in 0..rows {
                for (c, v) in data[r * cols..(r + 1) * cols].iter().enumerate() {
                    column_scale[c] += (*v as f64 / row_scale[r]).powi(2);
                }
            }
            for c in column_scale.iter_mut() {
                *c = (*c / rows as f64).sqrt().max(tiny);
            }
            let matrix = Mat::from_fn(rows, cols, |r, c| {
                data[r * cols + c] as f64 / (row_scale[r] * column_scale[c])
            });
            Normalised {
                rows,
                cols,
                matrix,
                row_scale,
                column_scale,
            }
        }
        Transform::Gamma => {
            // Rows in units of their sky's 98th-percentile luminance (what adaptive exposure maps
            // to white), so the SVD's squared error is the squared display error.
            let row_scale: Vec<f64> = exposures.adaptive.iter().map(|k| 1.0 / k).collect();
            let g = 1.0 / crate::model::GAMMA as f64;
            let matrix = Mat::from_fn(rows, cols, |r, c| {
                (data[r * cols + c] as f64 / row_scale[r]).max(0.0).powf(g)
            });
            Normalised {
                rows,
                cols,
                matrix,
                row_scale,
                column_scale: vec![1.0; cols],
            }
        }
        Transform::Log => {
            let log = |r: usize, c: usize| (data[r * cols + c] as f64).max(LOG_FLOOR * rms[r]).ln();
            let row_mean: Vec<f64> = (0..rows)
                .map(|r| (0..cols).map(|c| log(r, c)).sum::<f64>() / cols as f64)
                .collect();
            let mut col_mean = vec![0.0; cols];
            for r in 0..rows {
                for (c, m) in col_mean.iter_mut().enumerate() {
                    *m += (log(r, c) - row_mean[r]) / rows as f64;
                }
            }
            let matrix = Mat::from_fn(rows, cols, |r, c| log(r, c) - row_mean[r] - col_mean[c]);
            Normalised {
                rows,
                cols,
                matrix,
                row_scale: row_mean.iter().map(|m| m.exp()).collect(),
                column_scale: col_mean.iter().map(|m| m.exp()).collect(),
            }
        }
    }
}

/// The leading `k` singular triplets: s = U Σ (rows × k), t = Vᵀ (k × cols), σ.
pub struct Factors {
    pub s: Mat<f64>,
    pub t: Mat<f64>,
    pub singular_values: Vec<f64>,
}

/// Deterministic standard normal numbers (SplitMix64 + Box–Muller).
struct Gaussian(u64);

impl Gaussian {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^= z >> 31;
        ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn next(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
}

/// faer's SIMD kernels can return with the upper halves of the vector registers dirty, and on
/// x86-64 the crate's SSE code then runs several times slower on those threads (measured: the
/// atmosphere solve after a compression 7× slower). `vzeroupper` on every rayon worker and on
/// this thread after each factorisation restores full speed.
fn clear_upper_vector_state() {
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx") {
        // SAFETY: the CPU has AVX; vzeroupper only zeroes the registers' upper halves, which
        // no live value occupies between Rust statements.
        let clear = || unsafe { std::arch::x86_64::_mm256_zeroupper() };
        rayon::broadcast(|_| clear());
        clear();
    }
}

fn orthonormal_columns(m: &Mat<f64>) -> Mat<f64> {
    m.qr().compute_thin_Q()
}

/// Randomized SVD: range finder with `oversample` extra columns and `power` iterations.
pub fn randomized_svd(a: &Mat<f64>, k: usize, oversample: usize, power: usize) -> Result<Factors> {
    let (m, n) = (a.nrows(), a.ncols());
    let width = (k + oversample).min(m.min(n));
    let mut rng = Gaussian(0x5EED_5EED);
    let omega = Mat::from_fn(n, width, |_, _| rng.next());
    let mut q = orthonormal_columns(&(a * &omega));
    for _ in 0..power {
        let z = orthonormal_columns(&(a.transpose() * &q));
        q = orthonormal_columns(&(a * &z));
    }
    let b = q.transpose() * a; // width × n
    let svd = b
        .thin_svd()
        .map_err(|e| Error::Other(format!("SVD failed to converge: {e:?}")))?;
    let k = k.min(width);
    let u = &q * svd.U();
    let sigma: Vec<f64> = (0..k).map(|i| svd.S().column_vector()[i]).collect();
    let s = Mat::from_fn(m, k, |r, c| u[(r, c)] * sigma[c]);
    let v = svd.V();
    let t = Mat::from_fn(k, n, |r, c| v[(c, r)]);
    clear_upper_vector_state();
    Ok(Factors {
        s,
        t,
        singular_values: sigma,
    })
}

/// Dense thin SVD (faer), the reference for the randomized path.
pub fn exact_svd(a: &Mat<f64>, k: usize) -> Result<Factors> {
    let svd = a
        .thin_svd()
        .map_err(|e| Error::Other(format!("SVD failed to converge: {e:?}")))?;
    let k = k.min(a.nrows().min(a.ncols()));
    let sigma: Vec<f64> = (0..k).map(|i| svd.S().column_vector()[i]).collect();
    let (u, v) = (svd.U(), svd.V());
    clear_upper_vector_state();
    Ok(Factors {
        s: Mat::from_fn(a.nrows(), k, |r, c| u[(r, c)] * sigma[c]),
        t: Mat::from_fn(k, a.ncols(), |r, c| v[(c, r)]),
        singular_values: sigma,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn randomized_matches_exact_on_a_decaying_spectrum() {
        // A 120 × 300 matrix with singular values 2^-i: the top 10 agree to 1e-8 relative.
        let (m, n) = (120, 300);
        let mut rng = Gaussian(7);
        let u = orthonormal_columns(&Mat::from_fn(m, 40, |_, _| rng.next()));
        let v = orthonormal_columns(&Mat::from_fn(n, 40, |_, _| rng.next()));
        let a = Mat::from_fn(m, n, |r, c| {
            (0..40)
                .map(|i| u[(r, i)] * 0.5f64.powi(i as i32) * v[(c, i)])
                .sum()
        });
        let fast = randomized_svd(&a, 10, 10, 2).unwrap();
        let slow = exact_svd(&a, 10).unwrap();
        for i in 0..10 {
            let (f, s) = (fast.singular_values[i], slow.singular_values[i]);
            assert!((f / s - 1.0).abs() < 1e-8, "{i}: {f} vs {s}");
        }
        // Reconstructions agree too.
        let rf = &fast.s * &fast.t;
        let rs = &slow.s * &slow.t;
        let diff = (&rf - &rs).norm_l2();
        assert!(diff < 1e-8 * rs.norm_l2(), "{diff}");
    }
}

/// The paper's model size, bytes (~800 KB): the default budget of a model file.
pub const PAPER_MODEL_BYTES: usize = 800_000;

/// How to compress.
#[derive(Debug, Clone, Copy)]
pub struct CompressSettings {
    /// Target fixed-exposure error, 8-bit codes (the paper's 1/255 is 1.0).
    pub max_code_error: f64,
    /// Use exactly this many terms instead of choosing.
    pub terms: Option<usize>,
    pub precision: crate::model::Precision,
    pub transform: Transform,
    /// Most terms considered when choosing.
    pub max_terms: usize,
    /// Largest model file considered when choosing, bytes, without the aerial perspective (its
    /// budget is [`crate::aerial_compress::AerialSettings::max_bytes`]); `None`: no limit.
    pub max_bytes: Option<usize>,
    /// Measure the error of every term count (the slow part). Off, the report's curve and
    /// term map are empty and L is `terms`, else the most that fit `max_bytes`.
    pub measure_errors: bool,
    /// Reweight the rows once toward even worst-case errors at the target L (`terms`, else the
    /// most that fit `max_bytes`).
    pub equalise_rows: bool,
    /// How to compress the table's aerial perspective (`None`: leave it out of the model).
    pub aerial: Option<crate::aerial_compress::AerialSettings>,
}

impl Default for CompressSettings {
    fn default() -> Self {
        CompressSettings {
            max_code_error: 1.0,
            terms: None,
            precision: crate::model::Precision::Q8,
            transform: Transform::Gamma,
            max_terms: 64,
            max_bytes: Some(PAPER_MODEL_BYTES),
            measure_errors: true,
            equalise_rows: true,
            aerial: Some(crate::aerial_compress::AerialSettings::default()),
        }
    }
}

/// What `compress` found.
#[derive(Debug, Clone)]
pub struct CompressReport {
    /// Errors for every term count tried (1..=max).
    pub curve: Vec<crate::eval::TermErrors>,
    /// Per sky-map direction, the smallest term count meeting the target (fixed exposure).
    pub term_map: Vec<Option<usize>>,
    /// Whether the chosen model meets `max_code_error`.
    pub met_target: bool,
    /// Whether the byte budget (not the term limit) capped the terms tried.
    pub capped_by_bytes: bool,
    /// The aerial perspective's compression, if the model carries one.
    pub aerial: Option<crate::aerial_compress::AerialReport>,
}

/// The model of a factorisation (of the normalised matrix with rows multiplied by `weights`,
/// which the s factors divide out), rounded to its storage precision.
fn model_from_factors(
    table: &SkyTable,
    normalised: &Normalised,
    factors: &Factors,
    weights: Option<&[f64]>,
    settings: &CompressSettings,
) -> crate::model::SkyModel {
    // Scale the factors so t ~ O(1) and both sit well inside f16's range.
    let balance = (normalised.cols as f64).sqrt();
    let p = settings.precision;
    let cols = normalised.cols;
    let k = factors.singular_values.len();
    let mut s = vec![0.0f32; normalised.rows * k];
    for r in 0..normalised.rows {
        let w = weights.map_or(1.0, |w| w[r]);
        for j in 0..k {
            s[r * k + j] = (factors.s[(r, j)] / (balance * w)) as f32;
        }
    }
    let mut t = vec![0.0f32; k * cols];
    for j in 0..k {
        for c in 0..cols {
            t[j * cols + c] = (factors.t[(j, c)] * balance) as f32;
        }
    }
    let quantisers = p.round_factors(&mut s, &mut t, k);
    crate::model::SkyModel {
        axes: table.axes,
        top_radius_m: table.top_radius_m,
        terms: k,
        precision: p,
        transform: settings.transform,
        atmosphere_name: table.atmosphere_name.clone(),
        atmosphere_hash: table.atmosphere_hash,
        row_scale: normalised.row_scale.iter().map(|v| *v as f32).collect(),
        s,
        t,
        quantisers,
        column_scale: normalised
            .column_scale
            .iter()
            .map(|v| p.round(*v as f32))
            .collect(),
        sun_transmittance: table
            .sun_transmittance
            .iter()
            .map(|v| p.round(*v))
            .collect(),
        toa_irradiance_rgb: [
            table.toa_irradiance[0],
            table.toa_irradiance[1],
            table.toa_irradiance[2],
        ],
        sun: crate::sun::SunDisc::default(),
        aerial: None,
    }
}

/// Compresses an RGB table into a model: SVD, then the smallest L meeting the target; and the
/// table's aerial perspective, if it has one and `settings.aerial` asks for it.
pub fn compress(
    table: &SkyTable,
    settings: &CompressSettings,
    progress: &dyn crate::progress::Progress,
) -> Result<(crate::model::SkyModel, CompressReport)> {
    check_table(table, settings)?;
    // Every sky's exposure: the gamma transform's row scales, the row weights', the error
    // curve's and the aerial perspective's code errors.
    let exposures = crate::eval::exposures(table);
    let (mut model, mut report) = compress_sky(table, settings, &exposures, progress)?;
    if let Some(aerial) = &settings.aerial {
        if let Some((m, r)) = crate::aerial_compress::compress_aerial(
            table,
            &exposures,
            settings.precision,
            aerial,
            progress,
        )? {
            model.aerial = Some(m);
            report.aerial = Some(r);
        }
    }
    Ok((model, report))
}

/// What `compress` refuses before any work.
fn check_table(table: &SkyTable, settings: &CompressSettings) -> Result<()> {
    if table.channels != crate::table::ChannelSet::Rgb {
        return Err(Error::invalid(
            "table",
            "compress needs an rgb table (bake with --channels rgb)",
        ));
    }
    if !(settings.max_code_error.is_finite() && settings.max_code_error > 0.0) {
        return Err(Error::invalid(
            "max error",
            format!("{} codes must be positive", settings.max_code_error),
        ));
    }
    let wanted_terms = settings.terms.unwrap_or(settings.max_terms).max(1);
    crate::budget::check(
        &format!(
            "compressing a table of {:.3e} entries with up to {wanted_terms} terms",
            crate::budget::table_entries(&table.axes, 3)
        ),
        crate::budget::compress_bytes(&table.axes, wanted_terms),
    )
}

/// The sky part of [`compress`].
fn compress_sky(
    table: &SkyTable,
    settings: &CompressSettings,
    exposures: &crate::eval::Exposures,
    progress: &dyn crate::progress::Progress,
) -> Result<(crate::model::SkyModel, CompressReport)> {
    let mut normalised = normalise(table, settings.transform, exposures);
    let rank = normalised.rows.min(normalised.cols);
    let max_terms = settings
        .terms
        .unwrap_or(settings.max_terms)
        .max(1)
        .min(rank);
    progress.phase("svd", 1);
    let factors = randomized_svd(&normalised.matrix, max_terms, 16, 3)?;
    progress.advance(1);
    let full = model_from_factors(table, &normalised, &factors, None, settings);
    let k = full.terms;
    // Without --terms, only term counts whose file fits the budget are candidates (sizes
    // follow from the shapes alone, before any error is measured).
    let fitting = match (settings.terms, settings.max_bytes) {
        (None, Some(budget)) => (1..=k)
            .take_while(|l| crate::eval::truncated(&full, *l).to_bytes().len() <= budget)
            .last()
            .ok_or_else(|| {
                Error::invalid(
                    "max bytes",
                    format!("{budget} bytes cannot hold even a 1-term model of this table"),
                )
            })?,
        _ => k,
    };
    let target = settings.terms.map_or(fitting, |l| l.min(fitting));
    let full = if settings.equalise_rows && target < rank {
        // One reweighted SVD toward even worst-case errors across skies (docs/error.md): rows
        // whose worst code error at the target L is above the median weigh more.
        progress.phase("row weights", 1);
        let errors =
            crate::eval::row_max_errors(table, &crate::eval::truncated(&full, target), exposures);
        let score: Vec<f64> = errors.iter().map(|(f, a)| f + 0.5 * a).collect();
        let mut sorted = score.clone();
        sorted.sort_by(f64::total_cmp);
        let median = sorted[sorted.len() / 2].max(1e-6);
        let weights: Vec<f64> = score
            .iter()
            .map(|e| (e / median).sqrt().clamp(0.05, 20.0))
            .collect();
        // In place: the unweighted matrix is not needed again (saves a 400 MB copy).
        for c in 0..normalised.cols {
            for (r, w) in weights.iter().enumerate() {
                normalised.matrix[(r, c)] *= w;
            }
        }
        let factors = randomized_svd(&normalised.matrix, max_terms, 16, 3)?;
        progress.advance(1);
        model_from_factors(table, &normalised, &factors, Some(&weights), settings)
    } else {
        full
    };
    let full = crate::eval::truncated(&full, fitting);
    if !settings.measure_errors {
        return Ok((
            crate::eval::truncated(&full, target),
            CompressReport {
                curve: vec![],
                term_map: vec![],
                met_target: false,
                capped_by_bytes: fitting < k,
                aerial: None,
            },
        ));
    }
    progress.phase("errors by terms", 1);
    let (curve, term_map) =
        crate::eval::errors_by_terms(table, &full, exposures, settings.max_code_error);
    progress.advance(1);
    let chosen = match settings.terms {
        Some(l) => l.min(fitting),
        None => curve
            .iter()
            .find(|e| e.fixed_max_code_error < settings.max_code_error)
            .map_or(fitting, |e| e.terms),
    };
    let met_target = curve[chosen - 1].fixed_max_code_error < settings.max_code_error;
    let model = crate::eval::truncated(&full, chosen);
    Ok((
        model,
        CompressReport {
            curve,
            term_map,
            met_target,
            capped_by_bytes: fitting < k,
            aerial: None,
        },
    ))
}
