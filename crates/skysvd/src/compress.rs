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
use faer::{Mat, MatRef};
use rayon::prelude::*;

/// Normalised matrix and its scales.
pub struct Normalised {
    pub rows: usize,
    pub cols: usize,
    /// Row-major, as the table (the band matrices read it by rows).
    pub matrix: Vec<f64>,
    pub row_scale: Vec<f64>,
    pub column_scale: Vec<f64>,
}

impl Normalised {
    pub fn row(&self, row: usize) -> &[f64] {
        &self.matrix[row * self.cols..(row + 1) * self.cols]
    }
    pub fn at(&self, row: usize, column: usize) -> f64 {
        self.row(row)[column]
    }
}

/// The row-major `rows` × `cols` values of `f(row, column)`, rows filled in parallel.
fn par_rows(rows: usize, cols: usize, f: impl Fn(usize, usize) -> f64 + Sync) -> Vec<f64> {
    let mut m = vec![0.0; rows * cols];
    m.par_chunks_mut(cols.max(1))
        .enumerate()
        .for_each(|(r, row)| row.iter_mut().enumerate().for_each(|(c, v)| *v = f(r, c)));
    m
}

/// Radiance below this fraction of its sky's RMS is raised to it before taking logarithms
/// (out-of-gamut negatives included): 1e-5 of a sky's scale is < 0.05 of an 8-bit code even
/// under adaptive exposure, and such values display as black either way.
pub const LOG_FLOOR: f64 = 1e-5;

/// The transpose of a row-major `rows` × `cols` matrix, filled in parallel: column r of the
/// result (`cols` long) is `row(r, column)`, one of the source's rows. faer's matrices are
/// column-major, so writing a row-major source's transpose is contiguous on both sides, where
/// the matrix itself would be written with a stride (0.1–0.2 s per band of the default table
/// that way, blocked); [`randomized_svd`] factors its `.transpose()` view.
pub(crate) fn par_transposed<T: Scalar>(
    rows: usize,
    cols: usize,
    row: impl Fn(usize, &mut [T]) + Sync,
) -> ColMajor<T> {
    // (Zeroed by the allocator, so the pages are first touched by the parallel fill: faer's
    // `Mat::zeros` writes every entry on one thread, 1.0 s of the aerial matrix's 1.3 s.)
    let mut data = vec![T::of(0.0); rows * cols];
    data.par_chunks_mut(cols.max(1))
        .enumerate()
        .for_each(|(r, column)| row(r, column));
    ColMajor {
        data,
        nrows: cols,
        ncols: rows,
    }
}

/// A column-major matrix in a vector of its own ([`par_transposed`]), viewed as faer's.
pub(crate) struct ColMajor<T> {
    data: Vec<T>,
    nrows: usize,
    ncols: usize,
}

impl<T: Scalar> ColMajor<T> {
    pub(crate) fn as_ref(&self) -> MatRef<'_, T> {
        MatRef::from_column_major_slice(&self.data, self.nrows, self.ncols)
    }
    pub(crate) fn transpose(&self) -> MatRef<'_, T> {
        self.as_ref().transpose()
    }
}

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
            let matrix = par_rows(rows, cols, |r, c| {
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
            let matrix = par_rows(rows, cols, |r, c| {
                crate::model::root_2_4(data[r * cols + c] as f64 / row_scale[r])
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
            let matrix = par_rows(rows, cols, |r, c| log(r, c) - row_mean[r] - col_mean[c]);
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

fn orthonormal_columns<T: Scalar>(m: &Mat<T>) -> Mat<T> {
    m.qr().compute_thin_Q()
}

/// The element types a randomized SVD runs in: f64, or f32 for large matrices (half the
/// memory and twice the products' speed; the factors are rounded to 8 or 16 bits anyway).
pub trait Scalar: faer::traits::RealField + Copy {
    fn of(x: f64) -> Self;
    fn to_f64(self) -> f64;
}

impl Scalar for f64 {
    fn of(x: f64) -> Self {
        x
    }
    fn to_f64(self) -> f64 {
        self
    }
}

impl Scalar for f32 {
    fn of(x: f64) -> Self {
        x as f32
    }
    fn to_f64(self) -> f64 {
        self as f64
    }
}

/// Randomized SVD: range finder with `oversample` extra columns and `power` iterations. `a`
/// may be a transposed view ([`par_transposed`]'s matrix's `.transpose()`).
pub fn randomized_svd<T: Scalar>(
    a: MatRef<'_, T>,
    k: usize,
    oversample: usize,
    power: usize,
) -> Result<Factors> {
    let (m, n) = (a.nrows(), a.ncols());
    let width = (k + oversample).min(m.min(n));
    let mut rng = Gaussian(0x5EED_5EED);
    let omega = Mat::from_fn(n, width, |_, _| T::of(rng.next()));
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
    let sigma: Vec<f64> = (0..k)
        .map(|i| svd.S().column_vector()[i].to_f64())
        .collect();
    let s = Mat::from_fn(m, k, |r, c| u[(r, c)].to_f64() * sigma[c]);
    let v = svd.V();
    let t = Mat::from_fn(k, n, |r, c| v[(c, r)].to_f64());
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
    fn default_column_groups_cover_every_row_with_nonempty_bands() {
        let mut axes = crate::axes::TableAxes {
            altitude_count: 32,
            altitude_min_m: 0.0,
            altitude_max_m: 20_000.0,
            sun_elevation_count: 128,
            sun_elevation_min_rad: -0.2,
            sun_elevation_max_rad: 1.5,
            azimuth_count: 64,
            elevation_count: 64,
            bottom_radius_m: 6.36e6,
        };
        for rows in [2, 8, 16, 30, 32, 34, 48, 64, 256] {
            axes.elevation_count = rows;
            for budget in [None, Some(100_000), Some(800_000), Some(3_000_000)] {
                let bands = default_column_groups(&axes, budget, budget.is_some());
                let mut next = 0;
                for (first, n) in &bands {
                    assert!(
                        *first == next && *n > 0,
                        "{rows} rows, {budget:?}: {bands:?}"
                    );
                    next += n;
                }
                assert_eq!(next, rows, "{bands:?}");
            }
        }
        axes.elevation_count = 64;
        assert_eq!(default_column_groups(&axes, Some(600_000), false).len(), 1);
        assert_eq!(default_column_groups(&axes, Some(800_000), false).len(), 6);
        assert_eq!(
            default_column_groups(&axes, Some(3_000_000), false).len(),
            8
        );
        assert_eq!(default_column_groups(&axes, None, false).len(), 8);
        // Coded terms cost about a third: the paper's 800 KB holds the eight bands.
        assert_eq!(default_column_groups(&axes, Some(200_000), true).len(), 1);
        assert_eq!(default_column_groups(&axes, Some(600_000), true).len(), 6);
        assert_eq!(default_column_groups(&axes, Some(800_000), true).len(), 8);
    }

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
        let fast = randomized_svd(a.as_ref(), 10, 10, 2).unwrap();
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
        // In f32 (what compress runs): to f32's precision.
        let single = Mat::from_fn(m, n, |r, c| a[(r, c)] as f32);
        let fast = randomized_svd(single.as_ref(), 10, 10, 2).unwrap();
        for i in 0..10 {
            let (f, s) = (fast.singular_values[i], slow.singular_values[i]);
            assert!((f / s - 1.0).abs() < 1e-5, "f32 {i}: {f} vs {s}");
        }
        let diff = (&(&fast.s * &fast.t) - &rs).norm_l2();
        assert!(diff < 1e-5 * rs.norm_l2(), "f32: {diff}");
        // The same from the transpose built by rows (what compress factors), viewed back.
        let at = par_transposed(m, n, |r, out: &mut [f32]| {
            out.iter_mut()
                .enumerate()
                .for_each(|(c, v)| *v = single[(r, c)]);
        });
        assert_eq!((at.as_ref().nrows(), at.as_ref().ncols()), (n, m));
        let viewed = randomized_svd(at.transpose(), 10, 10, 2).unwrap();
        for i in 0..10 {
            let (f, s) = (viewed.singular_values[i], fast.singular_values[i]);
            assert!((f / s - 1.0).abs() < 1e-5, "transposed {i}: {f} vs {s}");
        }
        let diff = (&(&viewed.s * &viewed.t) - &rs).norm_l2();
        assert!(diff < 1e-5 * rs.norm_l2(), "transposed: {diff}");
    }
}

/// The paper's model size, bytes (~800 KB): the default budget of a model file.
pub const PAPER_MODEL_BYTES: usize = 800_000;

/// The error targets of a visually lossless model (docs/error.md): under one code with the
/// fixed exposure, two with each sky's own, and half a code for 99.9 % of the entries.
pub const LOSSLESS_TARGETS: crate::allocate::Targets = crate::allocate::Targets {
    fixed_max: 1.0,
    adaptive_max: 2.0,
    adaptive_p999: 0.5,
};

/// Bands of sky-map elevation rows, (first row, rows), each factored on its own.
pub type RowBands = Vec<(usize, usize)>;

/// A coded q8 term's stored share of its raw bytes, about (the default model's 8-bit terms
/// 0.31, its f16 ones 0.45 of two bytes a value: docs/error.md "Entropy coding").
const CODED_TERM_SHARE: f64 = 0.33;

/// The default column groups of a table for a budget of `budget` bytes (`None`: no limit),
/// in units of what one single-basis term costs (q8: one byte per sky row and per column;
/// `coded`: [`CODED_TERM_SHARE`] of it):
/// - under 40 terms' worth, one group (a single basis: each group's s costs as much as a
///   single-basis term's s, and small budgets cannot pay for several);
/// - under 120, six bands: the rows below the horizon but its last 4, the 4 rows on each side
///   of the horizon in bands of 2, the rows above;
/// - from 120 (and unlimited), eight: the upper band split again at 4 and 12 rows above those.
///
/// Measured on the default table (docs/error.md, "Column groups": the error-versus-bytes
/// curves of the three); a map of fewer than 16 rows is one group, of fewer than 48 at most six.
pub fn default_column_groups(
    axes: &crate::axes::TableAxes,
    budget: Option<usize>,
    coded: bool,
) -> RowBands {
    let rows = axes.elevation_count;
    let share = if coded { CODED_TERM_SHARE } else { 1.0 };
    let term_bytes = (axes.rows() + axes.directions() * 3) as f64 * share;
    let terms_worth = budget.map_or(f64::INFINITY, |b| b as f64 / term_bytes);
    if rows < 16 || terms_worth < 40.0 {
        return vec![(0, rows)];
    }
    let h = rows / 2;
    let mut bands = vec![(0, h - 4)];
    bands.extend((0..4).map(|i| (h - 4 + 2 * i, 2)));
    if rows < 48 || terms_worth < 120.0 {
        bands.push((h + 4, rows - h - 4));
    } else {
        bands.extend([(h + 4, 4), (h + 8, 8), (h + 16, rows - h - 16)]);
    }
    bands
}

/// Parses `--column-groups`: "one" (a single basis, format version 1), "default" (`None`:
/// [`default_column_groups`] for the budget), or bands of elevation rows "0-27,28-31,32-63"
/// covering 0..rows in order.
pub fn parse_column_groups(text: &str, rows: usize) -> Result<Option<RowBands>> {
    let bad = |why: String| Error::invalid("column groups", format!("'{text}': {why}"));
    match text.trim() {
        "one" => return Ok(Some(vec![(0, rows)])),
        "default" => return Ok(None),
        _ => {}
    }
    let mut bands = vec![];
    let mut next = 0;
    for part in text.split(',') {
        let (a, b) = part
            .trim()
            .split_once('-')
            .ok_or_else(|| bad(format!("'{part}' is not FIRST-LAST")))?;
        let parse = |v: &str| {
            v.trim()
                .parse::<usize>()
                .map_err(|_| bad(format!("'{v}' is not a row number")))
        };
        let (first, last) = (parse(a)?, parse(b)?);
        if first != next || last < first || last >= rows {
            return Err(bad(format!(
                "band {first}-{last} must start at row {next} and end at or after it, below row {rows}"
            )));
        }
        bands.push((first, last - first + 1));
        next = last + 1;
    }
    if next != rows {
        return Err(bad(format!(
            "the bands end at row {}, not at the last row {}",
            next - 1,
            rows - 1
        )));
    }
    Ok(Some(bands))
}

/// How to compress.
#[derive(Debug, Clone)]
pub struct CompressSettings {
    /// Target fixed-exposure error, 8-bit codes (the paper's 1/255 is 1.0).
    pub max_code_error: f64,
    /// Target adaptive-exposure maximum and 99.9th percentile, codes.
    pub max_adaptive_code_error: f64,
    pub max_adaptive_p999_code_error: f64,
    /// Use exactly this many terms in every group instead of choosing.
    pub terms: Option<usize>,
    pub precision: crate::model::Precision,
    pub transform: Transform,
    /// Most terms a group may keep.
    pub max_terms: usize,
    /// Largest model file considered when choosing, bytes, without the aerial perspective (its
    /// budget is [`crate::aerial_compress::AerialSettings::max_bytes`]); `None`: no limit.
    pub max_bytes: Option<usize>,
    /// The column groups (`None`: [`default_column_groups`]).
    pub column_groups: Option<RowBands>,
    /// Reweight the rows once per group toward even worst-case errors at its chosen terms.
    pub equalise_rows: bool,
    /// How to compress the table's aerial perspective (`None`: leave it out of the model).
    pub aerial: Option<crate::aerial_compress::AerialSettings>,
    /// How the file stores a q8 model's blocks.
    pub codec: crate::model::Codec,
}

impl Default for CompressSettings {
    fn default() -> Self {
        CompressSettings {
            max_code_error: LOSSLESS_TARGETS.fixed_max,
            max_adaptive_code_error: LOSSLESS_TARGETS.adaptive_max,
            max_adaptive_p999_code_error: LOSSLESS_TARGETS.adaptive_p999,
            terms: None,
            precision: crate::model::Precision::Q8,
            transform: Transform::Gamma,
            max_terms: 96,
            max_bytes: Some(PAPER_MODEL_BYTES),
            column_groups: None,
            equalise_rows: true,
            aerial: Some(crate::aerial_compress::AerialSettings::default()),
            codec: crate::model::Codec::Deflate,
        }
    }
}

impl CompressSettings {
    /// Whether the model's blocks will be coded (a q8 model with a codec).
    pub fn coded(&self) -> bool {
        self.codec.for_precision(self.precision) == crate::model::Codec::Deflate
    }

    pub fn targets(&self) -> crate::allocate::Targets {
        crate::allocate::Targets {
            fixed_max: self.max_code_error,
            adaptive_max: self.max_adaptive_code_error,
            adaptive_p999: self.max_adaptive_p999_code_error,
        }
    }
}

/// What `compress` found.
#[derive(Debug, Clone)]
pub struct CompressReport {
    /// The chosen model's errors against the table.
    pub errors: crate::eval::TermErrors,
    /// Per group, the model's errors with that group at each term count compression measured
    /// and the others at their chosen counts (a one-group model: its error curve). With row
    /// weights, the counts start at half the survey's choice (`skysvd eval` measures a
    /// model's curves from one term).
    pub curves: Vec<Vec<crate::eval::TermErrors>>,
    /// Whether the chosen model meets every target.
    pub met_target: bool,
    /// Whether the byte budget (not the term limit) capped the terms.
    pub capped_by_bytes: bool,
    /// The aerial perspective's compression, if the model carries one.
    pub aerial: Option<crate::aerial_compress::AerialReport>,
}

/// The factor group of a band from its factorisation (of the normalised columns, rows
/// multiplied by `weights`, which the s factors divide out), rounded to its storage precision.
fn group_from_factors(
    band: (usize, usize),
    factors: &Factors,
    weights: Option<&[f64]>,
    precision: crate::model::Precision,
) -> crate::model::FactorGroup {
    let (rows, cols) = (factors.s.nrows(), factors.t.ncols());
    // Scale the factors so t ~ O(1) and both sit well inside f16's range.
    let balance = (cols as f64).sqrt();
    let k = factors.singular_values.len();
    let s = (0..rows * k)
        .map(|i| (factors.s[(i / k, i % k)] / (balance * weights.map_or(1.0, |w| w[i / k]))) as f32)
        .collect();
    let t = (0..k * cols)
        .map(|i| (factors.t[(i / cols, i % cols)] * balance) as f32)
        .collect();
    let mut group = crate::model::FactorGroup {
        first_row: band.0,
        rows: band.1,
        terms: k,
        s,
        t,
        quantisers: vec![],
    };
    group.round(precision);
    group
}

/// A model of the table with no factor groups yet: scales, transmittance, sun.
pub(crate) fn model_shell(
    table: &SkyTable,
    normalised: &Normalised,
    settings: &CompressSettings,
) -> crate::model::SkyModel {
    let p = settings.precision;
    crate::model::SkyModel {
        axes: table.axes,
        top_radius_m: table.top_radius_m,
        precision: p,
        transform: settings.transform,
        atmosphere_name: table.atmosphere_name.clone(),
        atmosphere_hash: table.atmosphere_hash,
        conditions: table
            .atmosphere()
            .map(|c| crate::conditions::measure(&c))
            .unwrap_or_default(),
        condition_grid: Default::default(),
        row_scale: normalised.row_scale.iter().map(|v| *v as f32).collect(),
        groups: vec![],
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
        codec: settings.codec,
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
    let (model, report) = compress_sky(table, settings, &exposures, progress)?;
    with_aerial(
        model,
        report,
        std::slice::from_ref(table),
        &Default::default(),
        &exposures,
        settings,
        progress,
    )
}

/// Compresses a family (docs/formats.md "Model families"): one SVD over the rows of every
/// shard, so they share t_k and each condition has its own s_k; the same for the aerial
/// perspective. The choice of terms and the reported errors are over all the shards' rows.
pub fn compress_family(
    family: &crate::family::Family,
    settings: &CompressSettings,
    progress: &dyn crate::progress::Progress,
) -> Result<(crate::model::SkyModel, CompressReport)> {
    let stacked = family.stacked();
    check_table(&stacked, settings)?;
    // Each shard's exposures from its own axes (a sky's exposure depends on its altitude).
    let per_shard: Vec<crate::eval::Exposures> =
        family.shards.iter().map(crate::eval::exposures).collect();
    let exposures = crate::eval::Exposures {
        fixed: per_shard[0].fixed,
        adaptive: per_shard
            .iter()
            .flat_map(|e| e.adaptive.iter().copied())
            .collect(),
    };
    let (mut model, report) = compress_sky(&stacked, settings, &exposures, progress)?;
    drop(stacked);
    let d = family.default_shard();
    model.axes = d.axes;
    model.atmosphere_name = d.atmosphere_name.clone();
    model.atmosphere_hash = d.atmosphere_hash;
    model.condition_grid = family.grid.clone();
    model.conditions = family.defaults;
    with_aerial(
        model,
        report,
        &family.shards,
        &family.grid,
        &exposures,
        settings,
        progress,
    )
}

/// Adds the shards' aerial perspective if they have one and `settings.aerial` asks for it.
fn with_aerial(
    mut model: crate::model::SkyModel,
    mut report: CompressReport,
    shards: &[SkyTable],
    grid: &skysvd_runtime::conditions::ConditionGrid,
    exposures: &crate::eval::Exposures,
    settings: &CompressSettings,
    progress: &dyn crate::progress::Progress,
) -> Result<(crate::model::SkyModel, CompressReport)> {
    if let Some(aerial) = &settings.aerial {
        if let Some((m, r)) = crate::aerial_compress::compress_aerial(
            shards,
            grid,
            exposures,
            settings.precision,
            settings.codec,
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
    for (what, v) in [
        ("max error", settings.max_code_error),
        ("max adaptive error", settings.max_adaptive_code_error),
        (
            "max adaptive p99.9 error",
            settings.max_adaptive_p999_code_error,
        ),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::invalid(what, format!("{v} codes must be positive")));
        }
    }
    // The bands asked for, or the default ones (checked alike).
    let bands = settings.column_groups.clone().unwrap_or_else(|| {
        default_column_groups(&table.axes, settings.max_bytes, settings.coded())
    });
    {
        let rows = table.axes.elevation_count;
        let mut next = 0;
        for &(first, n) in &bands {
            if first != next || n == 0 {
                return Err(Error::invalid(
                    "column groups",
                    format!("band ({first}, {n}) does not follow row {next}"),
                ));
            }
            next += n;
        }
        if next != rows {
            return Err(Error::invalid(
                "column groups",
                format!("the bands cover {next} of {rows} rows"),
            ));
        }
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

/// The transpose of the normalised matrix's columns of a band, rows multiplied by `weights`,
/// in f32 for the SVD ([`Scalar`]).
fn band_matrix_transposed(
    normalised: &Normalised,
    columns: std::ops::Range<usize>,
    weights: Option<&[f64]>,
) -> ColMajor<f32> {
    par_transposed(normalised.rows, columns.len(), |r, out| {
        let w = weights.map_or(1.0, |w| w[r]);
        let row = &normalised.row(r)[columns.clone()];
        out.iter_mut()
            .zip(row)
            .for_each(|(o, v)| *o = (v * w) as f32);
    })
}

/// Row weights toward even worst-case errors across skies (docs/error.md): √(score / median
/// score), score = fixed + ½ adaptive of each sky's worst code errors, clamped to [0.05, 20].
fn row_weights(row_max: &[(f32, f32)]) -> Vec<f64> {
    let score: Vec<f64> = row_max
        .iter()
        .map(|(f, a)| *f as f64 + 0.5 * *a as f64)
        .collect();
    let mut sorted = score.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2].max(1e-6);
    score
        .iter()
        .map(|e| (e / median).sqrt().clamp(0.05, 20.0))
        .collect()
}

/// How [`group_bytes`] counts a group's terms: stored as they are, estimated for a coded
/// model before the factors exist, or measured: each term's coded s and t chunks
/// ([`coded_term_bytes`]).
#[derive(Clone, Copy)]
pub enum CodeBytes<'a> {
    Raw,
    Estimated,
    Measured(&'a [usize]),
}

/// The coded size of a term over its raw size, before the factors exist: the default model's
/// 8-bit terms take 0.31 of their bytes, its f16 terms 0.45 (docs/error.md), the test
/// table's (32 × 32 maps) 0.19. It sizes the first factorisation only (an even share of the
/// budget); the factors' measured bytes then choose.
pub(crate) const CODED_RATIO_ESTIMATE: f64 = 0.3;

/// Header characters a coded term adds: its two chunk sizes in the blocks' `chunks` lists.
const CODED_TERM_HEADER_BYTES: usize = 12;

/// Header characters of a coded block's `codec` object besides its chunk sizes.
pub(crate) const CODEC_HEADER_BYTES: usize = 70;

/// Bytes of a group's factor blocks in a file, data plus each block's alignment and header
/// entry (an estimate within a few bytes; the chosen model's exact size is checked).
pub fn group_bytes(
    axes: &crate::axes::TableAxes,
    p: crate::model::Precision,
    rows: usize,
    terms: usize,
    codes: CodeBytes,
) -> usize {
    let float_bytes = if p == crate::model::Precision::F32 {
        4
    } else {
        2
    };
    let (f, q) = (p.float_terms(terms), terms - p.float_terms(terms));
    let per_term = axes.rows() + rows * axes.azimuth_count * 3;
    let raw = per_term * (f * float_bytes + q);
    let blocks = if q > 0 { 5 } else { 2 };
    let data = match codes {
        CodeBytes::Raw => raw,
        CodeBytes::Estimated => {
            (raw as f64 * CODED_RATIO_ESTIMATE) as usize
                + terms * CODED_TERM_HEADER_BYTES
                + blocks * CODEC_HEADER_BYTES
        }
        CodeBytes::Measured(m) => {
            m.iter().take(terms).sum::<usize>()
                + terms * CODED_TERM_HEADER_BYTES
                + blocks * CODEC_HEADER_BYTES
        }
    };
    data + q * 16 + blocks * (16 + 110)
}

/// The stored bytes of each term of `group` (its s and t chunks together, in term order) as
/// `model`'s file codes them.
pub fn coded_term_bytes(
    model: &crate::model::SkyModel,
    group: &crate::model::FactorGroup,
) -> Vec<usize> {
    let blocks = crate::model::factor_blocks(
        "",
        model.precision,
        &group.s,
        &group.t,
        &group.quantisers,
        &model.row_shape(),
        &[group.rows, model.axes.azimuth_count, 3],
        &[0, 1],
        group.terms,
        model.file_codec(),
    );
    let sizes = |name: &str| {
        blocks
            .iter()
            .find(|b| b.name == name)
            .map(|b| b.stored_sizes())
            .unwrap_or_default()
    };
    let pairs = |s: Vec<usize>, t: Vec<usize>| s.into_iter().zip(t).map(|(a, b)| a + b);
    pairs(sizes("s"), sizes("t"))
        .chain(pairs(sizes("s_q8"), sizes("t_q8")))
        .collect()
}

/// How `groups`, factors of a model like `model`, count their terms: stored as they are
/// (`None`), or each group's measured coded bytes (indexed by group).
pub fn group_code_bytes(
    model: &crate::model::SkyModel,
    groups: &[crate::model::FactorGroup],
) -> Vec<Option<Vec<usize>>> {
    let coded = model.file_codec() == crate::model::Codec::Deflate;
    groups
        .iter()
        .map(|g| coded.then(|| coded_term_bytes(model, g)))
        .collect()
}

/// [`group_code_bytes`] of `model`'s own groups.
pub fn model_code_bytes(model: &crate::model::SkyModel) -> Vec<Option<Vec<usize>>> {
    group_code_bytes(model, &model.groups)
}

fn code_bytes(measured: &Option<Vec<usize>>) -> CodeBytes<'_> {
    measured
        .as_deref()
        .map_or(CodeBytes::Raw, CodeBytes::Measured)
}

/// The bytes of a model file besides its groups' factors (scales, transmittance, header), for
/// `model`'s settings and the bands `bands`.
pub fn shared_bytes(model: &crate::model::SkyModel, bands: &[(usize, usize)]) -> usize {
    let a = &model.axes;
    let mut one = model.with_groups(
        bands
            .iter()
            .map(|&(first, rows)| crate::model::FactorGroup {
                first_row: first,
                rows,
                terms: 1,
                s: vec![0.0; a.rows()],
                t: vec![0.0; rows * a.azimuth_count * 3],
                quantisers: vec![],
            })
            .collect(),
    );
    one.aerial = None;
    let codes = model_code_bytes(&one);
    let groups: usize = bands
        .iter()
        .zip(&codes)
        .map(|(b, c)| group_bytes(a, model.precision, b.1, 1, code_bytes(c)))
        .sum();
    one.to_bytes().len().saturating_sub(groups)
}

/// The file bytes of `model` with its groups cut to `terms` (without the aerial perspective),
/// `shared` = [`shared_bytes`] of its bands, `codes` = [`model_code_bytes`].
pub fn model_bytes(
    model: &crate::model::SkyModel,
    shared: usize,
    codes: &[Option<Vec<usize>>],
    terms: &[usize],
) -> usize {
    shared
        + model
            .groups
            .iter()
            .zip(terms)
            .zip(codes)
            .map(|((g, &l), c)| group_bytes(&model.axes, model.precision, g.rows, l, code_bytes(c)))
            .sum::<usize>()
}

/// Power iterations of the SVD whose factors a model keeps: at 3 the default table's 800 KB
/// and 3 MB models kept the same term counts and errors within 0.006 codes of these; at 1 the
/// 3 MB model chose 8 more terms (2 516 132 bytes).
const FINE_POWER: usize = 2;

/// A survey measures every this many sun elevations away from the horizon
/// ([`crate::curve::Skies::Survey`]).
const SURVEY_SUN_STRIDE: usize = 4;

/// The sky part of [`compress`].
fn compress_sky(
    table: &SkyTable,
    settings: &CompressSettings,
    exposures: &crate::eval::Exposures,
    progress: &dyn crate::progress::Progress,
) -> Result<(crate::model::SkyModel, CompressReport)> {
    let a = &table.axes;
    let normalised = normalise(table, settings.transform, exposures);
    let bands = settings
        .column_groups
        .clone()
        .unwrap_or_else(|| default_column_groups(a, settings.max_bytes, settings.coded()));
    let shell = model_shell(table, &normalised, settings);
    let p = settings.precision;
    let coded = settings.coded();
    let estimated = if coded {
        CodeBytes::Estimated
    } else {
        CodeBytes::Raw
    };
    let bytes = |g: usize, terms: usize| group_bytes(a, p, bands[g].1, terms, estimated);
    let shared = shared_bytes(&shell, &bands);
    let budget = settings.max_bytes.map(|b| b.saturating_sub(shared));
    // Each group's most terms: the setting, its rank, and what the whole budget could hold.
    let unlimited: Vec<usize> = bands
        .iter()
        .map(|&(_, rows)| {
            let rank = a.rows().min(rows * a.azimuth_count * 3);
            settings.terms.unwrap_or(settings.max_terms).clamp(1, rank)
        })
        .collect();
    // (Coded bytes follow from the factors only: the survey's measured choice bounds the
    // reweighted pass instead.)
    let caps: Vec<usize> = unlimited
        .iter()
        .enumerate()
        .map(|(g, &most)| match budget {
            Some(b) if !coded => (1..=most)
                .take_while(|&l| bytes(g, l) <= b)
                .last()
                .unwrap_or(1),
            _ => most,
        })
        .collect();
    // Each group factored to `most[g]` terms (rows of the normalised matrix times `weights[g]`)
    // by a randomized SVD with `power` iterations.
    let factor = |weights: &[Option<Vec<f64>>],
                  most: &[usize],
                  power: usize|
     -> Result<Vec<crate::model::FactorGroup>> {
        progress.phase("svd", bands.len() as u64);
        bands
            .iter()
            .enumerate()
            .map(|(g, &band)| {
                let columns =
                    (band.0 * a.azimuth_count * 3)..((band.0 + band.1) * a.azimuth_count * 3);
                let w = weights[g].as_deref();
                let at = band_matrix_transposed(&normalised, columns, w);
                let f = randomized_svd(at.transpose(), most[g], 16, power)?;
                progress.advance(1);
                Ok(group_from_factors(band, &f, w, p))
            })
            .collect()
    };
    // With row weights, the first pass is a survey that only sets them: one power iteration,
    // no group above twice an even share of the budget (plus 8), and curves on a sample of
    // the skies give the default models the same choices at about a quarter of its cost
    // (docs/benchmarks.md).
    let survey = settings.equalise_rows && settings.terms.is_none();
    let even_share = budget.map(|b| {
        (1..=caps.iter().copied().max().unwrap_or(1))
            .take_while(|&l| (0..bands.len()).map(|g| bytes(g, l)).sum::<usize>() <= b)
            .last()
            .unwrap_or(1)
    });
    let first: Vec<usize> = match (survey, even_share) {
        (true, Some(even)) => caps.iter().map(|&c| c.min(2 * even + 8)).collect(),
        _ => caps.clone(),
    };
    let mut groups = factor(
        &vec![None; bands.len()],
        &first,
        if survey { 1 } else { FINE_POWER },
    )?;
    let targets = settings.targets();
    // Each group's curve from `least[g]` to `most[g]` terms; a survey's at fewer counts and
    // on a sample of the skies.
    let measure =
        |groups: &[crate::model::FactorGroup], survey: bool, least: &[usize], most: &[usize]| {
            progress.phase("errors by terms", groups.len() as u64);
            let skies = if survey {
                crate::curve::Skies::Survey(SURVEY_SUN_STRIDE)
            } else {
                crate::curve::Skies::All
            };
            groups
                .iter()
                .zip(least.iter().zip(most))
                .map(|(g, (&least, &most))| {
                    let counts: Vec<usize> = match (settings.terms, survey) {
                        (Some(_), _) => vec![most],
                        (None, true) => crate::curve::survey_counts(most),
                        (None, false) => crate::curve::measured_counts(most)
                            .into_iter()
                            .filter(|&l| l >= least)
                            .collect(),
                    };
                    // (The shell's scales and transform are all a curve reads of the model.)
                    let c = crate::curve::group_curve(table, &shell, g, exposures, &counts, skies);
                    progress.advance(1);
                    c
                })
                .collect::<Vec<_>>()
        };
    // The factors' own coded bytes choose (the estimate only sized the factorisations).
    let choose = |curves: &[crate::curve::GroupCurve], codes: &[Option<Vec<usize>>]| {
        let bytes =
            |g: usize, terms: usize| group_bytes(a, p, bands[g].1, terms, code_bytes(&codes[g]));
        crate::allocate::allocate(curves, &bytes, &targets, budget).ok_or_else(|| {
            Error::invalid(
                "max bytes",
                format!(
                    "{} bytes cannot hold even one term per column group of this table",
                    settings.max_bytes.unwrap_or(0)
                ),
            )
        })
    };
    let ones = vec![1; bands.len()];
    let mut curves = measure(&groups, survey, &ones, &first);
    let mut codes = group_code_bytes(&shell, &groups);
    let mut allocation = choose(&curves, &codes)?;
    if settings.equalise_rows {
        if survey {
            progress.phase("errors at the survey's choice", groups.len() as u64);
        }
        let surveyed: Vec<usize> = curves
            .iter()
            .zip(&allocation.choice)
            .map(|(c, &i)| c.points[i].terms)
            .collect();
        // One reweighted SVD per group toward even worst-case errors across skies at its
        // chosen terms (docs/error.md): rows above the median weigh more. Every sky's worst
        // errors, so a survey measures its choice once more on the skies it left out.
        let weights: Vec<Option<Vec<f64>>> = curves
            .iter()
            .zip(&allocation.choice)
            .zip(groups.iter().zip(&surveyed))
            .map(|((c, &i), (g, &terms))| {
                let mut row_max = c.points[i].row_max.clone();
                if survey {
                    let skies = crate::curve::Skies::Unsurveyed(SURVEY_SUN_STRIDE);
                    let rest =
                        crate::curve::group_curve(table, &shell, g, exposures, &[terms], skies);
                    // (Each sky is measured by one of the two: the other's entry is 0.)
                    for (m, r) in row_max.iter_mut().zip(&rest.points[0].row_max) {
                        *m = (m.0.max(r.0), m.1.max(r.1));
                    }
                    progress.advance(1);
                }
                Some(row_weights(&row_max))
            })
            .collect();
        // The reweighted pass factors each group up to 1.5 times its surveyed choice (plus 8)
        // and measures it from half that choice: the weights move the choice a little, not by
        // factors (the default models' largest moves: 16 to 20 at 800 KB, 96 to 60 at 3 MB),
        // and the SVD's and the curve's cost grow with the terms and the counts measured.
        let window: Vec<usize> = surveyed
            .iter()
            .zip(&caps)
            .map(|(&l, &cap)| cap.min(3 * l / 2 + 8))
            .collect();
        let least: Vec<usize> = surveyed.iter().map(|&l| (l / 2).max(1)).collect();
        groups = factor(&weights, &window, FINE_POWER)?;
        curves = measure(&groups, false, &least, &window);
        codes = group_code_bytes(&shell, &groups);
        allocation = choose(&curves, &codes)?;
    }
    let chosen_terms: Vec<usize> = curves
        .iter()
        .zip(&allocation.choice)
        .map(|(c, &i)| c.points[i].terms)
        .collect();
    let mut model = shell;
    model.groups = groups;
    let file_bytes = |terms: &[usize]| model_bytes(&model, shared, &codes, terms);
    let (errors, report_curves) =
        crate::curve::report(table, &curves, &allocation.choice, &file_bytes);
    let model = model.truncated(&chosen_terms);
    Ok((
        model,
        CompressReport {
            errors,
            curves: report_curves,
            met_target: allocation.met_targets,
            capped_by_bytes: !allocation.met_targets
                && (allocation.capped_by_bytes || caps != unlimited),
            aerial: None,
        },
    ))
}
