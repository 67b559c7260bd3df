//! Error curves of factor groups: for one group of a model (a band of the sky map's elevation
//! rows, `model::FactorGroup`) and a list of term counts, the errors of the group's columns
//! against the table at each count (docs/error.md's metrics restricted to the group). The
//! errors of a whole model whose groups keep any counts from those lists then follow exactly:
//! maxima are maxima over groups, histograms and squared errors add
//! ([`GroupCurve`], [`combine`]).
//!
//! One pass over the table per group: per sky, the partial sums Σ_{k≤L} s_k t_k grow term by
//! term and are measured at the listed counts only, so measuring fewer counts costs fewer
//! error evaluations, not fewer multiply-adds.

use crate::display::SrgbCodes;
use crate::eval::{Exposures, TermErrors};
use crate::model::{pow_2_4, FactorGroup, SkyModel, Transform};
use crate::table::SkyTable;
use rayon::prelude::*;

/// Histogram of code errors: bins of [`BIN_WIDTH`] up to [`FINE_LIMIT_CODES`] (every target and
/// every 99.9th percentile of a usable model lies there), then of one code up to 255. Small, so
/// that counting stays in the L1 cache.
pub const BIN_WIDTH: f64 = 0.02;
pub const FINE_LIMIT_CODES: f64 = 25.6;
const FINE_BINS: usize = 1280;
pub const BINS: usize = FINE_BINS + 230;

/// The histogram bin of a code error (≥ 0).
#[inline(always)]
pub fn bin(error_codes: f32) -> usize {
    // One select of f32 values (exact: both are small integers plus a fraction), then one
    // conversion, so that loops over entries vectorise.
    let e = error_codes;
    let at = if e < FINE_LIMIT_CODES as f32 {
        e * (1.0 / BIN_WIDTH as f32)
    } else {
        FINE_BINS as f32 + (e - FINE_LIMIT_CODES as f32).min(BINS as f32)
    };
    crate::display::table_index(at, BINS - 1)
}

/// The upper edge of bin `b`, codes.
pub fn bin_upper_edge(b: usize) -> f64 {
    if b < FINE_BINS {
        (b + 1) as f64 * BIN_WIDTH
    } else {
        FINE_LIMIT_CODES + (b + 1 - FINE_BINS) as f64
    }
}

/// Copies of a point's histogram while counting, entry c into copy c mod 4: consecutive entries
/// often fall in one bin, and four copies keep the increments from waiting on each other.
const COPIES: usize = 4;

/// A histogram of [`COPIES`] copies for [`count_errors`].
pub fn histogram_copies() -> Vec<u32> {
    vec![0; COPIES * BINS]
}

/// Counts code errors into a histogram of [`COPIES`] copies ([`histogram_copies`]): their bins
/// first, into `bins` (a loop that vectorises), then the counts.
pub fn count_errors(errors: &[f32], bins: &mut Vec<u32>, histogram: &mut [u32]) {
    bins.clear();
    bins.extend(errors.iter().map(|e| bin(*e) as u32));
    let mut entries = bins.chunks_exact(COPIES);
    for b in &mut entries {
        for (copy, b) in b.iter().enumerate() {
            histogram[copy * BINS + *b as usize] += 1;
        }
    }
    for b in entries.remainder() {
        histogram[*b as usize] += 1;
    }
}

/// The histogram of [`count_errors`]' copies summed, [`BINS`] long.
pub fn fold_copies(histogram: &mut Vec<u32>) {
    let (first, rest) = histogram.split_at_mut(BINS);
    for copy in rest.chunks_exact(BINS) {
        first.iter_mut().zip(copy).for_each(|(x, y)| *x += y);
    }
    histogram.truncate(BINS);
}

/// The errors of a group's columns with its first `terms` terms.
#[derive(Debug, Clone)]
pub struct GroupPoint {
    pub terms: usize,
    pub fixed_max: f64,
    pub adaptive_max: f64,
    /// Adaptive code errors of every entry (sky × column), [`BINS`] bins of [`BIN_WIDTH`].
    pub histogram: Vec<u32>,
    /// Per sky, Σ (table − model)² over the group's columns (linear radiance).
    pub row_squared_error: Vec<f64>,
    /// Per direction of the group (its rows × azimuths), the worst fixed-exposure code error.
    pub direction_fixed: Vec<f32>,
    /// Per sky, the worst (fixed, adaptive) code error over the group's columns.
    pub row_max: Vec<(f32, f32)>,
}

/// A group's points, in ascending term counts.
#[derive(Debug, Clone)]
pub struct GroupCurve {
    pub points: Vec<GroupPoint>,
}

/// Term counts at which compression measures a group of up to `max_terms` terms: every count
/// to 16, then every 2nd to 32, every 4th to 64, every 8th beyond, and `max_terms` itself.
/// Errors change slowly with the count past the first terms, so the steps lose little of the
/// choice and cut the error evaluations of a 64-term group from 64 to 40.
pub fn measured_counts(max_terms: usize) -> Vec<usize> {
    let mut counts: Vec<usize> = (1..=max_terms)
        .filter(|&l| l <= 16 || (l <= 32 && l % 2 == 0) || (l <= 64 && l % 4 == 0) || l % 8 == 0)
        .collect();
    if counts.last() != Some(&max_terms) {
        counts.push(max_terms);
    }
    counts
}

/// Fewer counts for a first survey (the row weights' allocation, docs/error.md): 1, 2, 3, 4, then
/// steps of about 1.5× (6, 8, 12, 16, 24, 32, 48, 64, 96, …), and `max_terms` itself.
pub fn survey_counts(max_terms: usize) -> Vec<usize> {
    let mut counts = vec![];
    let mut l = 1;
    while l < max_terms {
        counts.push(l);
        l = if l < 4 {
            l + 1
        } else if l.is_power_of_two() {
            l / 2 * 3
        } else {
            l / 3 * 4
        };
    }
    counts.push(max_terms);
    counts
}

/// The code of an exposed gamma-space value: 255 · sRGB(clamp((m x)^2.4, 0, 1)) for a sum x of a
/// gamma model's terms, m = (exposure · row scale)^(1/2.4) (column scales are 1 for the gamma
/// transform). Above the sRGB curve's linear toe, sRGB((m x)^2.4) = 1.055 m x − 0.055 exactly, so
/// the power is only needed below it (x^2.4 ≤ 0.0031308); [`SrgbCodes::code`] of the linear
/// value is the reference (test `gamma_codes_match_the_table`).
#[cfg(test)]
fn gamma_code(mx: f32) -> f32 {
    gamma_code_of(mx, pow_2_4(mx))
}

/// [`gamma_code`] of y = m x given y^2.4 too (y24, for x ≥ 0; a caller computing x^2.4 anyway
/// gets (m x)^2.4 = m^2.4 x^2.4 for a multiply).
#[inline(always)]
fn gamma_code_of(y: f32, y24: f32) -> f32 {
    // 0.0031308^(1/2.4): where the sRGB curve's linear toe ends.
    const TOE: f32 = 0.090_289_6;
    let linear = 255.0 * (1.055 * y.min(1.0) - 0.055);
    let toe = 255.0 * 12.92 * y24;
    // Selects, not branches: the loops over entries vectorise.
    let code = if y > TOE { linear } else { toe };
    if y > 0.0 {
        code
    } else {
        0.0
    }
}

/// Lanes of the hand-split loops below: reductions in f32 only vectorise when split by hand
/// (floating-point sums and maxima are not reassociated by the compiler).
const LANES: usize = 8;

/// The largest of `values` (≥ 0), in [`LANES`] lanes.
#[inline(always)]
pub fn max_of(values: &[f32]) -> f32 {
    let mut lanes = [0.0f32; LANES];
    let mut chunks = values.chunks_exact(LANES);
    for chunk in &mut chunks {
        for (m, v) in lanes.iter_mut().zip(chunk) {
            *m = m.max(*v);
        }
    }
    let tail = chunks.remainder().iter().fold(0.0f32, |m, v| m.max(*v));
    lanes.iter().fold(tail, |m, v| m.max(*v))
}

/// For a gamma model's sums x of one sky: the fixed- and adaptive-exposure code errors
/// |code(table) − gamma_code(m x)| per entry (m = `m` (fixed, adaptive), table codes
/// `codes`), and Σ (table − scale · x^2.4)² (returned), in [`LANES`] lanes.
#[inline(always)]
fn gamma_errors(
    sum: &[f32],
    original: &[f32],
    codes: (&[f32], &[f32]),
    m: (f32, f32),
    scale: f32,
    errors: (&mut [f32], &mut [f32]),
    squares: &mut [f32],
) -> f64 {
    // One power per entry: (m x)^2.4 = m^2.4 x^2.4 below the toe. A loop without reductions
    // (the squared errors go to `squares`, summed after) is one the compiler vectorises.
    let m24 = (pow_2_4(m.0), pow_2_4(m.1));
    let n = sum.len();
    let (fixed, adaptive) = (&mut errors.0[..n], &mut errors.1[..n]);
    let (original, cf, ca, squares) = (
        &original[..n],
        &codes.0[..n],
        &codes.1[..n],
        &mut squares[..n],
    );
    for c in 0..n {
        let x = sum[c];
        let p = pow_2_4(x);
        fixed[c] = (cf[c] - gamma_code_of(m.0 * x, m24.0 * p)).abs();
        adaptive[c] = (ca[c] - gamma_code_of(m.1 * x, m24.1 * p)).abs();
        squares[c] = (original[c] - scale * p) * (original[c] - scale * p);
    }
    sum_of(squares)
}

/// Σ `values` in [`LANES`] lanes of f32, then f64.
#[inline(always)]
fn sum_of(values: &[f32]) -> f64 {
    let mut lanes = [0.0f32; LANES];
    let mut chunks = values.chunks_exact(LANES);
    for chunk in &mut chunks {
        for (s, v) in lanes.iter_mut().zip(chunk) {
            *s += v;
        }
    }
    let tail: f64 = chunks.remainder().iter().map(|v| *v as f64).sum();
    lanes.iter().map(|v| *v as f64).sum::<f64>() + tail
}

/// How a model's term sums become exposed codes and radiance for one sky.
enum Encoder<'a> {
    /// Gamma transform: codes straight from the sums ([`gamma_code`]).
    Gamma { m_fixed: f32, m_adaptive: f32 },
    /// Any transform: radiance first, then [`SrgbCodes::code`].
    General {
        codes: &'a SrgbCodes,
        k_fixed: f32,
        k_adaptive: f32,
    },
}

/// Which skies (table rows) a curve measures.
#[derive(Debug, Clone, Copy)]
pub enum Skies {
    All,
    /// A survey's sample: at every altitude, each sun within [`SURVEY_HORIZON_RAD`] of the
    /// horizon (where the worst errors lie, docs/error.md) and every `n`th sun elevation
    /// elsewhere. Its maxima and histogram are the sample's; its per-sky figures 0 elsewhere.
    Survey(usize),
    /// The skies `Survey(n)` leaves out.
    Unsurveyed(usize),
}

/// See [`Skies::Survey`]: 3°.
pub const SURVEY_HORIZON_RAD: f64 = 3.0 * std::f64::consts::PI / 180.0;

impl Skies {
    /// The table rows measured, ascending.
    fn rows(self, a: &crate::axes::TableAxes) -> Vec<usize> {
        let (n, surveyed) = match self {
            Skies::All => return (0..a.rows()).collect(),
            Skies::Survey(n) => (n.max(1), true),
            Skies::Unsurveyed(n) => (n.max(1), false),
        };
        let suns = a.sun_elevation_count;
        (0..a.rows())
            .filter(|r| {
                let si = r % suns;
                (si % n == 0 || a.sun_elevation_rad(si).abs() < SURVEY_HORIZON_RAD) == surveyed
            })
            .collect()
    }
}

/// The errors of `group` of `model` against `table` at each of `counts` (ascending, each in
/// 1..=group.terms), over `skies`.
pub fn group_curve(
    table: &SkyTable,
    model: &SkyModel,
    group: &FactorGroup,
    exposures: &Exposures,
    counts: &[usize],
    skies: Skies,
) -> GroupCurve {
    let a = &table.axes;
    let columns = group.columns(a);
    let cols = columns.len();
    let table_cols = a.directions() * 3;
    let codes = SrgbCodes::new();
    let gamma = model.transform == Transform::Gamma
        && model.column_scale[columns.clone()]
            .iter()
            .all(|c| *c == 1.0);
    let np = counts.len();
    let new_acc = || Accum::new(np, cols / 3, a.rows());
    let rows = Rows {
        table,
        model,
        group,
        exposures,
        counts,
        columns,
        table_cols,
        gamma,
        codes: &codes,
    };
    let measured = skies.rows(a);
    let acc = measured
        .par_iter()
        .with_min_len(
            measured
                .len()
                .div_ceil(4 * rayon::current_num_threads())
                .max(1),
        )
        .fold(new_acc, |mut acc, &row| {
            rows.measure(row, &mut acc);
            acc
        })
        .reduce(new_acc, Accum::merge);
    GroupCurve {
        points: acc
            .points
            .into_iter()
            .zip(counts)
            .map(|(mut p, &terms)| {
                p.terms = terms;
                fold_copies(&mut p.histogram);
                p
            })
            .collect(),
    }
}

/// What [`group_curve`] measures, one sky (table row) at a time.
struct Rows<'a> {
    table: &'a SkyTable,
    model: &'a SkyModel,
    group: &'a FactorGroup,
    exposures: &'a Exposures,
    counts: &'a [usize],
    columns: std::ops::Range<usize>,
    table_cols: usize,
    gamma: bool,
    codes: &'a SrgbCodes,
}

impl Rows<'_> {
    /// Adds sky `row`'s errors at every count to `acc`; with AVX2 and FMA where the CPU has
    /// them (the same operations, so the same results: Rust does not fuse or reassociate
    /// floating-point arithmetic; 8 lanes instead of SSE2's 4).
    fn measure(&self, row: usize, acc: &mut Accum) {
        #[cfg(target_arch = "x86_64")]
        if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has both features.
            return unsafe { self.measure_avx2(row, acc) };
        }
        self.measure_here(row, acc)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn measure_avx2(&self, row: usize, acc: &mut Accum) {
        self.measure_here(row, acc)
    }

    #[inline(always)]
    fn measure_here(&self, row: usize, acc: &mut Accum) {
        let (table, model, group) = (self.table, self.model, self.group);
        let (exposures, counts, codes) = (self.exposures, self.counts, self.codes);
        let (columns, table_cols, gamma) = (&self.columns, self.table_cols, self.gamma);
        let cols = columns.len();
        let l = group.terms;
        let np = counts.len();
        let original = &table.radiance[row * table_cols..(row + 1) * table_cols][columns.clone()];
        let scale = model.row_scale[row];
        let (kf, ka) = (exposures.fixed as f32, exposures.adaptive[row] as f32);
        let encoder = if gamma {
            Encoder::Gamma {
                m_fixed: (kf * scale).powf(1.0 / crate::model::GAMMA),
                m_adaptive: (ka * scale).powf(1.0 / crate::model::GAMMA),
            }
        } else {
            Encoder::General {
                codes,
                k_fixed: kf,
                k_adaptive: ka,
            }
        };
        let of: Vec<f32> = original.iter().map(|o| codes.code(kf * o)).collect();
        let oa: Vec<f32> = original.iter().map(|o| codes.code(ka * o)).collect();
        let column_scale = &model.column_scale[columns.clone()];
        let s = &group.s[row * l..(row + 1) * l];
        let mut sum = vec![0.0f32; cols];
        let (mut fixed_err, mut adaptive_err) = (vec![0.0f32; cols], vec![0.0f32; cols]);
        let mut squares = vec![0.0f32; cols];
        let mut bins = Vec::with_capacity(cols);
        let mut next = 0;
        for (k, s_k) in s.iter().enumerate().take(counts[np - 1]) {
            for (v, t) in sum.iter_mut().zip(&group.t[k * cols..(k + 1) * cols]) {
                *v += s_k * t;
            }
            if counts[next] != k + 1 {
                continue;
            }
            let p = &mut acc.points[next];
            // Per entry, in passes the compiler vectorises: codes and errors, then maxima,
            // directions and the histogram.
            let sq = match &encoder {
                Encoder::Gamma {
                    m_fixed,
                    m_adaptive,
                } => {
                    let codes = (&of[..], &oa[..]);
                    let errors = (&mut fixed_err[..], &mut adaptive_err[..]);
                    let m = (*m_fixed, *m_adaptive);
                    gamma_errors(&sum, original, codes, m, scale, errors, &mut squares)
                }
                Encoder::General {
                    codes,
                    k_fixed,
                    k_adaptive,
                } => {
                    let mut sq = 0.0f64;
                    for c in 0..cols {
                        let v = model.transform.apply(sum[c], scale * column_scale[c]);
                        fixed_err[c] = (of[c] - codes.code(k_fixed * v)).abs();
                        adaptive_err[c] = (oa[c] - codes.code(k_adaptive * v)).abs();
                        sq += ((original[c] - v) as f64).powi(2);
                    }
                    sq
                }
            };
            let (fixed, adaptive) = (max_of(&fixed_err), max_of(&adaptive_err));
            for (d, e) in p.direction_fixed.iter_mut().zip(fixed_err.chunks_exact(3)) {
                *d = d.max(e[0].max(e[1]).max(e[2]));
            }
            count_errors(&adaptive_err, &mut bins, &mut p.histogram);
            p.fixed_max = p.fixed_max.max(fixed as f64);
            p.adaptive_max = p.adaptive_max.max(adaptive as f64);
            p.row_squared_error[row] = sq;
            p.row_max[row] = (fixed, adaptive);
            next += 1;
        }
    }
}

struct Accum {
    points: Vec<GroupPoint>,
}

impl Accum {
    fn new(points: usize, directions: usize, rows: usize) -> Self {
        Accum {
            points: (0..points)
                .map(|_| GroupPoint {
                    terms: 0,
                    fixed_max: 0.0,
                    adaptive_max: 0.0,
                    histogram: vec![0; COPIES * BINS],
                    row_squared_error: vec![0.0; rows],
                    direction_fixed: vec![0.0; directions],
                    row_max: vec![(0.0, 0.0); rows],
                })
                .collect(),
        }
    }
    fn merge(mut self, o: Accum) -> Accum {
        for (a, b) in self.points.iter_mut().zip(o.points) {
            a.fixed_max = a.fixed_max.max(b.fixed_max);
            a.adaptive_max = a.adaptive_max.max(b.adaptive_max);
            a.histogram
                .iter_mut()
                .zip(&b.histogram)
                .for_each(|(x, y)| *x += y);
            // Each sky is measured by one job: the other's entry is 0.
            a.row_squared_error
                .iter_mut()
                .zip(&b.row_squared_error)
                .for_each(|(x, y)| *x += y);
            a.direction_fixed
                .iter_mut()
                .zip(&b.direction_fixed)
                .for_each(|(x, y)| *x = x.max(*y));
            a.row_max.iter_mut().zip(&b.row_max).for_each(|(x, y)| {
                *x = (x.0.max(y.0), x.1.max(y.1));
            });
        }
        self
    }
}

/// The 99.9th percentile of a code-error histogram: the upper edge of the bin where the count
/// reaches 0.999 of all entries.
pub fn histogram_p999(histogram: &[u32]) -> f64 {
    let total: u64 = histogram.iter().map(|n| *n as u64).sum();
    let target = (total as f64 * 0.999).ceil() as u64;
    let mut seen = 0u64;
    histogram
        .iter()
        .position(|n| {
            seen += *n as u64;
            seen >= target
        })
        .map_or(255.0, bin_upper_edge)
}

/// The errors of a whole model made of one point per group (`points[g]` of group g): the
/// maxima over groups, the summed histogram's 99.9th percentile, and the relative RMS over
/// skies of Σ_g squared errors / ‖table row‖².
/// `norms[r]` = ‖table row r‖² ([`row_norms`]).
pub fn combine(norms: &[f64], points: &[&GroupPoint], model_bytes: usize) -> TermErrors {
    let group_terms: Vec<usize> = points.iter().map(|p| p.terms).collect();
    let rows = norms.len();
    let mut histogram = vec![0u32; BINS];
    for p in points {
        histogram
            .iter_mut()
            .zip(&p.histogram)
            .for_each(|(x, y)| *x += y);
    }
    let mean_relative_sq = (0..rows)
        .map(|r| points.iter().map(|p| p.row_squared_error[r]).sum::<f64>() / norms[r])
        .sum::<f64>()
        / rows as f64;
    TermErrors {
        terms: group_terms.iter().sum(),
        group_terms,
        model_bytes,
        fixed_max_code_error: points.iter().map(|p| p.fixed_max).fold(0.0, f64::max),
        adaptive_max_code_error: points.iter().map(|p| p.adaptive_max).fold(0.0, f64::max),
        adaptive_p999_code_error: histogram_p999(&histogram),
        relative_rms_error: mean_relative_sq.sqrt(),
    }
}

/// Per table row (sky), ‖row‖² over all its columns (linear radiance; floored at 1e-300).
pub fn row_norms(table: &SkyTable) -> Vec<f64> {
    let cols = table.axes.directions() * 3;
    table
        .radiance
        .par_chunks(cols)
        .map(|row| {
            row.iter()
                .map(|v| (*v as f64).powi(2))
                .sum::<f64>()
                .max(1e-300)
        })
        .collect()
}

/// The errors of the model whose group g keeps point `chosen[g]` of `curves[g]`, and per group
/// the errors with that group at each of its points and the others at their chosen ones (a
/// one-group model's error curve). `bytes(terms per group)` sizes the file.
pub fn report(
    table: &SkyTable,
    curves: &[GroupCurve],
    chosen: &[usize],
    bytes: &dyn Fn(&[usize]) -> usize,
) -> (TermErrors, Vec<Vec<TermErrors>>) {
    let points: Vec<&GroupPoint> = curves
        .iter()
        .zip(chosen)
        .map(|(c, &i)| &c.points[i])
        .collect();
    let norms = row_norms(table);
    let model = |points: &[&GroupPoint]| {
        let terms: Vec<usize> = points.iter().map(|p| p.terms).collect();
        combine(&norms, points, bytes(&terms))
    };
    let per_group = curves
        .iter()
        .enumerate()
        .map(|(g, c)| {
            c.points
                .iter()
                .map(|p| {
                    let mut varied = points.clone();
                    varied[g] = p;
                    model(&varied)
                })
                .collect()
        })
        .collect();
    (model(&points), per_group)
}

/// Per sky-map direction (row-major), the smallest measured term count of its group whose
/// fixed-exposure error there stays below `threshold_codes` over all skies (`None` if none).
pub fn term_map(
    axes: &crate::axes::TableAxes,
    groups: &[FactorGroup],
    curves: &[GroupCurve],
    threshold_codes: f64,
) -> Vec<Option<usize>> {
    let mut map = vec![None; axes.directions()];
    for (g, c) in groups.iter().zip(curves) {
        let first = g.first_row * axes.azimuth_count;
        for d in 0..g.rows * axes.azimuth_count {
            map[first + d] = c
                .points
                .iter()
                .find(|p| (p.direction_fixed[d] as f64) < threshold_codes)
                .map(|p| p.terms);
        }
    }
    map
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_codes_match_the_table() {
        let codes = SrgbCodes::new();
        for i in 0..=20_000 {
            let x = i as f32 / 16_000.0 - 0.1;
            let reference = codes.code(if x > 0.0 { pow_2_4(x) } else { 0.0 });
            let fast = gamma_code(x);
            assert!(
                (reference - fast).abs() < 0.01,
                "x {x}: {reference} vs {fast}"
            );
        }
    }

    #[test]
    fn a_survey_keeps_every_sun_near_the_horizon_and_every_nth_elsewhere() {
        let a = crate::axes::TableAxes {
            altitude_count: 3,
            altitude_min_m: 0.0,
            altitude_max_m: 20_000.0,
            sun_elevation_count: 128,
            sun_elevation_min_rad: (-12.0f64).to_radians(),
            sun_elevation_max_rad: (90.0f64).to_radians(),
            azimuth_count: 8,
            elevation_count: 8,
            bottom_radius_m: 6.36e6,
        };
        assert_eq!(Skies::All.rows(&a), (0..a.rows()).collect::<Vec<_>>());
        let rows = Skies::Survey(4).rows(&a);
        for r in 0..a.rows() {
            let si = r % a.sun_elevation_count;
            let near = a.sun_elevation_rad(si).abs() < SURVEY_HORIZON_RAD;
            assert_eq!(rows.contains(&r), near || si % 4 == 0, "row {r}");
        }
        // The default sun axis: 13 suns within 3°, 41 of 128 in all.
        assert_eq!(rows.len(), 3 * 41);
        assert_eq!(Skies::Survey(1).rows(&a), Skies::All.rows(&a));
        let rest = Skies::Unsurveyed(4).rows(&a);
        assert_eq!(rows.len() + rest.len(), a.rows());
        assert!(rest.iter().all(|r| !rows.contains(r)));
    }

    #[test]
    fn measured_counts_step_and_end_at_the_maximum() {
        assert_eq!(measured_counts(3), vec![1, 2, 3]);
        let c = measured_counts(70);
        assert_eq!(&c[..17], &[(1..=16).collect(), vec![18]].concat()[..]);
        assert!(c.contains(&64) && !c.contains(&66) && c.last() == Some(&70));
        assert!(c.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(
            survey_counts(100),
            vec![1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64, 96, 100]
        );
        assert_eq!(survey_counts(1), vec![1]);
    }
}
