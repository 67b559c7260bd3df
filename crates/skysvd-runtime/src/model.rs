//! The compressed sky model (`.skysvd`) and its runtime: the paper's display step.
//!
//! ```no_run
//! use skysvd_runtime::model::SkyModel;
//! let model = SkyModel::load(std::path::Path::new("earth.skysvd"))?;
//! // Per frame: reconstruct the sky map at the current viewpoint and sun (≈ 0.1 ms) …
//! let map = model.sky_map(7000.0, 20f64.to_radians());
//! // … and look up any direction (azimuth relative to the sun, elevation), linear sRGB.
//! let rgb = map.radiance(0.3, 0.1);
//! let sun = model.sun_radiance(7000.0, 20f64.to_radians());
//! # Ok::<(), skysvd_runtime::Error>(())
//! ```
//!
//! Queries outside the axes clamp to the nearest end (altitude to [min, max], sun elevation
//! to [min, max]); a NaN altitude or sun elevation is treated as the axis minimum, a NaN view
//! azimuth or elevation as 0 (toward the sun, on the horizontal). Nothing panics or returns NaN.

use crate::aerial::AerialModel;
use crate::axes::clamp_altitude;
use crate::axes::{cell, TableAxes};
use crate::conditions::{Blending, ConditionGrid, Conditions};
use crate::container::{self, Block, Container};
use crate::error::{Error, Result};
use crate::header::{read_axes, write_axes};
use crate::sun::SunDisc;
use serde_json::{json, Map, Value};
use std::path::Path;

pub const MODEL_MAGIC: &[u8; 8] = b"SKYSVDMD";
/// The newest format version this build reads and writes: 2 adds column groups, 3 condition
/// axes, 4 deflated 8-bit codes (with version 2's groups, condition axes optional). Each model
/// is written as the oldest version that holds it, so that older readers keep reading it.
pub const MODEL_VERSION: u32 = 4;

/// The version of a model whose 8-bit codes are deflated ([`Codec::Deflate`]).
pub const CODED_VERSION: u32 = 4;

/// The version of a model family (condition axes; docs/formats.md): older readers refuse it
/// by its version number.
pub const FAMILY_VERSION: u32 = 3;

/// Storage precision of the factors.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Precision {
    F16,
    F32,
    /// The first [`Q8_LEAD_TERMS`] terms in f16, every later term as 8-bit codes with its own
    /// offset and step (s and t each); scales and transmittance in f16. Twice the terms of f16
    /// in the same bytes, at the same error (docs/error.md).
    Q8,
}

/// How a q8 model file stores its blocks (docs/formats.md "Coded blocks").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Codec {
    /// As they are: file versions 1 to 3, which every reader reads.
    None,
    /// Every block deflated, each term's chunks on their own (version 4): about a third of
    /// their bytes, so about three times the terms in the same file (docs/error.md).
    #[default]
    Deflate,
}

impl Codec {
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "none" => Ok(Codec::None),
            "deflate" => Ok(Codec::Deflate),
            _ => Err(Error::invalid(
                "codec",
                format!("'{s}' (expected deflate or none)"),
            )),
        }
    }
    pub fn name(&self) -> &'static str {
        match self {
            Codec::None => "none",
            Codec::Deflate => "deflate",
        }
    }
    /// The codec a file of precision `p` applies: none but for a q8 model (f16 and f32 models
    /// are stored as they are).
    pub fn for_precision(self, p: Precision) -> Codec {
        match p {
            Precision::Q8 => self,
            Precision::F16 | Precision::F32 => Codec::None,
        }
    }

    /// How a block of a q8 model is stored: split along `chunk_axis` (a term axis: one chunk
    /// per term, so a term's bytes are its own), with differences along `delta_axes`, the
    /// axes along which neighbouring values are close (measured per block in docs/error.md).
    pub fn coding(
        &self,
        chunk_axis: Option<usize>,
        delta_axes: &[usize],
    ) -> Option<container::Deflate> {
        match self {
            Codec::None => None,
            Codec::Deflate => Some(container::Deflate {
                chunk_axis,
                delta_axes: delta_axes.to_vec(),
            }),
        }
    }
}

/// Terms a q8 model keeps in f16: the leading terms carry most of every sky, and 8 bits of
/// them would show (a code's worth of noise over much of the table); later terms are small
/// corrections whose 8-bit rounding stays far below their own truncation error.
pub const Q8_LEAD_TERMS: usize = 4;

/// An affine 8-bit code: value = offset + step · code, code in 0..=255.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quantiser {
    pub offset: f32,
    pub step: f32,
}

impl Quantiser {
    /// The code spanning `values` from their minimum to their maximum.
    pub fn fit(values: impl Iterator<Item = f32>) -> Self {
        let (lo, hi) = values.fold((f32::MAX, f32::MIN), |(lo, hi), v| (lo.min(v), hi.max(v)));
        if lo > hi {
            return Quantiser {
                offset: 0.0,
                step: 1.0,
            };
        }
        let step = (hi - lo) / 255.0;
        Quantiser {
            offset: lo,
            step: if step > 0.0 { step } else { 1.0 },
        }
    }
    #[inline]
    pub fn code(&self, v: f32) -> u8 {
        ((v - self.offset) / self.step).round().clamp(0.0, 255.0) as u8
    }
    #[inline]
    pub fn value(&self, code: u8) -> f32 {
        self.offset + self.step * code as f32
    }
}

/// The two codes of one q8 term.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TermQuantisers {
    pub s: Quantiser,
    pub t: Quantiser,
}

impl Precision {
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "f16" => Ok(Precision::F16),
            "f32" => Ok(Precision::F32),
            "q8" => Ok(Precision::Q8),
            _ => Err(Error::invalid(
                "precision",
                format!("'{s}' (expected q8, f16 or f32)"),
            )),
        }
    }
    pub fn name(&self) -> &'static str {
        match self {
            Precision::F16 => "f16",
            Precision::F32 => "f32",
            Precision::Q8 => "q8",
        }
    }
    /// The float type of the blocks stored as floats (all but a q8 model's 8-bit terms).
    pub(crate) fn float_dtype(&self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F16 | Precision::Q8 => "f16",
        }
    }
    /// Rounds a value of a float block to what the file will hold.
    #[inline]
    pub fn round(&self, v: f32) -> f32 {
        match self {
            Precision::F16 | Precision::Q8 => half::f16::from_f32(v).to_f32(),
            Precision::F32 => v,
        }
    }
    pub(crate) fn bytes(&self, v: &[f32]) -> Vec<u8> {
        match self {
            Precision::F16 | Precision::Q8 => container::f16_bytes(v),
            Precision::F32 => container::f32_bytes(v),
        }
    }
    /// Terms stored as floats out of `terms`.
    pub fn float_terms(&self, terms: usize) -> usize {
        match self {
            Precision::Q8 => terms.min(Q8_LEAD_TERMS),
            Precision::F16 | Precision::F32 => terms,
        }
    }
    /// Rounds factors s (`[row][term]`, `terms` wide) and t (`[term][column]`) to what the file
    /// will hold; returns the codes of a q8 model's 8-bit terms (empty otherwise).
    pub fn round_factors(&self, s: &mut [f32], t: &mut [f32], terms: usize) -> Vec<TermQuantisers> {
        let lead = self.float_terms(terms);
        let cols = t.len() / terms.max(1);
        for row in s.chunks_exact_mut(terms) {
            for v in &mut row[..lead] {
                *v = self.round(*v);
            }
        }
        for v in &mut t[..lead * cols] {
            *v = self.round(*v);
        }
        (lead..terms)
            .map(|k| {
                let q = TermQuantisers {
                    s: Quantiser::fit(s.chunks_exact(terms).map(|row| row[k])),
                    t: Quantiser::fit(t[k * cols..(k + 1) * cols].iter().copied()),
                };
                for row in s.chunks_exact_mut(terms) {
                    row[k] = q.s.value(q.s.code(row[k]));
                }
                for v in &mut t[k * cols..(k + 1) * cols] {
                    *v = q.t.value(q.t.code(*v));
                }
                q
            })
            .collect()
    }
}

/// How the factors combine into radiance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transform {
    /// radiance = row_scale · column_scale · Σ_k s_k t_k (the paper's eq. 4, with scales).
    Linear,
    /// radiance = row_scale · column_scale · exp(Σ_k s_k t_k): the SVD of log radiance, where
    /// the sky's multiplicative structure (attenuation along airmass) is of low rank.
    Log,
    /// radiance = row_scale · column_scale · max(Σ_k s_k t_k, 0)^2.4: the SVD of radiance
    /// raised to 1/2.4, where (as for sRGB codes) equal errors are equally visible.
    Gamma,
}

/// Exponent of the gamma transform (that of the sRGB curve).
pub const GAMMA: f32 = 2.4;

/// max(x, 0)^2.4, ~10× faster than `powf` and within 2e-6 relative: x² · y with y = x^0.4
/// solving y⁵ = a = x², from a bit-level first guess (a few per cent off) refined by one Halley
/// step, y (2y⁵ + 3a) / (3y⁵ + 2a) (error e → 2e³), and one Newton step, 0.8 y + 0.2 a / y⁴
/// (e → 2e²): two divisions, where three Newton steps took three. Branch-free
/// (selects), so loops over it vectorise. Below 1e-18 the result (< 1e-43) is not an f32 worth
/// keeping and the iteration would divide 0 by 0: it gives 0, as do x ≤ 0 and NaN.
#[inline]
pub fn pow_2_4(x: f32) -> f32 {
    let ok = x > 1e-18;
    let x = if ok { x } else { 1.0 };
    let x2 = x * x;
    let mut y = power_guess(x, 0.4);
    let y5 = {
        let y2 = y * y;
        y2 * y2 * y
    };
    y = y * (2.0 * y5 + 3.0 * x2) / (3.0 * y5 + 2.0 * x2);
    let y2 = y * y;
    y = 0.8 * y + 0.2 * x2 / (y2 * y2);
    if ok {
        x2 * y
    } else {
        0.0
    }
}

/// A first guess of x^p (a few per cent off) for 0 < p ≤ 1/2 and x without its sign bit: a
/// float's bits are nearly affine in log2 x, so p (bits(x) − bits(1)) + bits(1) are nearly
/// the bits of x^p.
#[inline(always)]
fn power_guess(x: f32, p: f32) -> f32 {
    debug_assert!(
        p > 0.0 && p <= 0.5,
        "power_guess's range argument needs 0 < p <= 1/2"
    );
    let one = 0x3f80_0000u32 as f32;
    // (The bits of a float without its sign fit an i32: converting through i32, not u32,
    // vectorises on SSE2, which has no unsigned conversion.)
    let bits = (x.to_bits() & 0x7fff_ffff) as i32 as f32;
    let guess = p * (bits - one) + one;
    // SAFETY: 0 ≤ bits ≤ 2^31 (the conversion may round up to it) and 0 < p ≤ 1/2, so guess
    // lies in [bits(1) / 2, (2^31 + bits(1)) / 2] ⊂ (0, 1.61·10⁹]: finite and within i32.
    // (`as i32` would be the same value, but its saturation for out-of-range floats is
    // converted one lane at a time: the loops over sums did not vectorise.)
    f32::from_bits(unsafe { guess.to_int_unchecked::<i32>() } as u32)
}

/// max(x, 0)^(1/2.4) (the gamma transform's inverse), within 3e-15 relative and ~5× faster
/// than `powf`: x^(5/12) = c · c^(1/4) with c = x^(1/3), from a bit-level first guess of c
/// (a few per cent off) refined by three Halley steps c (c³ + 2x) / (2c³ + x) (error
/// e → e³); the fourth root is two square roots. Outside [1e-30, 1e30] (where the f32 guess
/// would not hold) `powf`; NaN gives 0.
#[inline]
pub fn root_2_4(x: f64) -> f64 {
    if !(1e-30..=1e30).contains(&x) {
        return if x > 0.0 { x.powf(1.0 / 2.4) } else { 0.0 };
    }
    let one = 0x3f80_0000u32 as f32;
    let bits = (x as f32).to_bits() as i32 as f32;
    let mut c = f32::from_bits(((bits - one) / 3.0 + one) as i32 as u32) as f64;
    for _ in 0..3 {
        let c3 = c * c * c;
        c *= (c3 + 2.0 * x) / (2.0 * c3 + x);
    }
    c * c.sqrt().sqrt()
}

/// max(x, 0)^(1/2.4) in f32 for a loop over many values (the aerial matrix's 189 M entries):
/// [`root_2_4`]'s method in f32 with two Halley steps (the guess's few per cent → ~10⁻⁴ →
/// f32's rounding), within 5·10⁻⁷ relative of the exact root (2.8·10⁻⁷ measured), and
/// without branches, so the loop vectorises: values outside [10⁻³⁰, 10³⁰] (where c³ would
/// leave f32's range, or the bit guess fails on subnormals) are scaled by 2^∓96 first and the
/// root by 2^±40 after (exact: (2^96)^(5/12) = 2^40). +∞ gives +∞; 0, negative values and NaN
/// give 0.
#[inline]
pub fn root_2_4_f32(x: f32) -> f32 {
    let (positive, finite) = (x > 0.0, x < f32::INFINITY);
    let (big, small) = (x > 1e30, x < 1e-30);
    let scale = if big {
        2f32.powi(-96)
    } else if small {
        2f32.powi(96)
    } else {
        1.0
    };
    let back = if big {
        2f32.powi(40)
    } else if small {
        2f32.powi(-40)
    } else {
        1.0
    };
    let v = if positive && finite { x * scale } else { 1.0 };
    let mut c = power_guess(v, 1.0 / 3.0);
    for _ in 0..2 {
        let c3 = c * c * c;
        c *= (c3 + 2.0 * v) / (2.0 * c3 + v);
    }
    let root = c * c.sqrt().sqrt() * back;
    if !positive {
        0.0
    } else if finite {
        root
    } else {
        f32::INFINITY
    }
}

/// sums[c] += Σ_k coefficients[k] · t[k · n + c] (n = sums.len()), term by term over all
/// columns (the paper's eq. 4 before the transform). With AVX2 where the CPU has it: the same
/// multiplies and adds (not fused), so the same sums on every CPU, eight lanes instead of
/// SSE2's four.
pub fn add_terms(sums: &mut [f32], coefficients: &[f32], t: &[f32]) {
    add_terms_strided(sums, coefficients, t, sums.len())
}

/// [`add_terms`] for the leading columns of terms `stride` ≥ sums.len() long:
/// sums[c] += Σ_k coefficients[k] · t[k · stride + c] (t may end after its last term's
/// sums.len() columns, so a block of columns is `t[first..]`).
pub fn add_terms_strided(sums: &mut [f32], coefficients: &[f32], t: &[f32], stride: usize) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2.
        return unsafe { add_terms_avx2(sums, coefficients, t, stride) };
    }
    add_terms_here(sums, coefficients, t, stride)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn add_terms_avx2(sums: &mut [f32], coefficients: &[f32], t: &[f32], stride: usize) {
    add_terms_here(sums, coefficients, t, stride)
}

#[inline(always)]
fn add_terms_here(sums: &mut [f32], coefficients: &[f32], t: &[f32], stride: usize) {
    for (c, t) in coefficients.iter().zip(t.chunks(stride.max(1))) {
        for (v, t) in sums.iter_mut().zip(t) {
            *v += c * t;
        }
    }
}

impl Transform {
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "linear" => Ok(Transform::Linear),
            "log" => Ok(Transform::Log),
            "gamma" => Ok(Transform::Gamma),
            _ => Err(Error::invalid(
                "transform",
                format!("'{s}' (expected gamma, log or linear)"),
            )),
        }
    }
    pub fn name(&self) -> &'static str {
        match self {
            Transform::Linear => "linear",
            Transform::Log => "log",
            Transform::Gamma => "gamma",
        }
    }
    /// Radiance from the term sum and the two scales.
    #[inline]
    pub fn apply(&self, sum: f32, scale: f32) -> f32 {
        match self {
            Transform::Linear => sum * scale,
            Transform::Log => sum.exp() * scale,
            Transform::Gamma => pow_2_4(sum) * scale,
        }
    }

    /// [`Self::apply`] over a slice of sums, in place, with per-value column scales times one
    /// row scale: the same arithmetic per value, one loop per transform (so it vectorises;
    /// with AVX2 where the CPU has it, as [`add_terms`]).
    pub fn apply_in_place(&self, sums: &mut [f32], column_scale: &[f32], row_scale: f32) {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2.
            return unsafe { self.apply_avx2(sums, column_scale, row_scale) };
        }
        self.apply_here(sums, column_scale, row_scale)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn apply_avx2(&self, sums: &mut [f32], column_scale: &[f32], row_scale: f32) {
        self.apply_here(sums, column_scale, row_scale)
    }

    #[inline(always)]
    fn apply_here(&self, sums: &mut [f32], column_scale: &[f32], row_scale: f32) {
        let pairs = sums.iter_mut().zip(column_scale);
        match self {
            Transform::Linear => pairs.for_each(|(v, cs)| *v *= row_scale * cs),
            Transform::Log => pairs.for_each(|(v, cs)| *v = v.exp() * (row_scale * cs)),
            Transform::Gamma => pairs.for_each(|(v, cs)| *v = pow_2_4(*v) * (row_scale * cs)),
        }
    }
}

/// The truncated SVD of one band of the sky map's elevation rows (a "column group", format
/// version 2; docs/formats.md): for a sky row r and a column (y, x, c) of the band,
///   I[r, (y, x, c)] = row_scale[r] · column_scale[y, x, c] · f(Σ_{k<terms} s[r, k] t[k, (y − first_row, x, c)]).
/// The sky map's rows near the horizon need many terms and the rest few: bands let each have
/// its own count (docs/error.md). A version-1 model is one group of every row.
#[derive(Debug, Clone, PartialEq)]
pub struct FactorGroup {
    /// The band's first sky-map elevation row.
    pub first_row: usize,
    /// Elevation rows in the band.
    pub rows: usize,
    pub terms: usize,
    /// `[altitude][sun][term]`.
    pub s: Vec<f32>,
    /// `[term][elevation row − first_row][azimuth column][channel]`.
    pub t: Vec<f32>,
    /// A q8 model's codes of terms `Q8_LEAD_TERMS..terms` (s and t hold their decoded values).
    pub quantisers: Vec<TermQuantisers>,
}

impl FactorGroup {
    /// The band's columns in the sky matrix (rows × azimuths × 3, from `first_row`'s).
    pub fn columns(&self, axes: &TableAxes) -> std::ops::Range<usize> {
        let per_row = axes.azimuth_count * 3;
        self.first_row * per_row..(self.first_row + self.rows) * per_row
    }

    /// One group of every row of `axes`' sky map, from unrounded factors.
    pub fn whole_map(axes: &TableAxes, terms: usize, s: Vec<f32>, t: Vec<f32>) -> FactorGroup {
        FactorGroup {
            first_row: 0,
            rows: axes.elevation_count,
            terms,
            s,
            t,
            quantisers: vec![],
        }
    }

    /// Rounds the factors to what a file of `precision` holds (q8: codes the later terms).
    pub fn round(&mut self, precision: Precision) {
        self.quantisers = precision.round_factors(&mut self.s, &mut self.t, self.terms);
    }

    /// The group with its first `keep` terms (clamped to 1..=terms).
    pub fn truncated(&self, keep: usize) -> FactorGroup {
        let (s, t, quantisers) =
            truncated_factors(&self.s, &self.t, &self.quantisers, self.terms, keep);
        FactorGroup {
            first_row: self.first_row,
            rows: self.rows,
            terms: keep.clamp(1, self.terms),
            s,
            t,
            quantisers,
        }
    }
}

/// A loaded model. Channels are linear sRGB (W·m⁻²·sr⁻¹).
#[derive(Debug, Clone, PartialEq)]
pub struct SkyModel {
    pub axes: TableAxes,
    pub top_radius_m: f64,
    pub precision: Precision,
    pub transform: Transform,
    pub atmosphere_name: String,
    pub atmosphere_hash: u64,
    /// The conditions the model shows: for one atmosphere those it was compressed from
    /// (header `atmosphere.conditions`; unset in older files and for atmospheres that do not
    /// define them); for a family the selected point of its grid ([`SkyModel::set_conditions`];
    /// on loading, the header's defaults).
    pub conditions: Conditions,
    /// A family's condition axes (none for one atmosphere): every per-sky block then has the
    /// conditions' dimensions first.
    pub condition_grid: ConditionGrid,
    /// Per (altitude, sun) row: `[altitude][sun]`.
    pub row_scale: Vec<f32>,
    /// The factors, one group per band of elevation rows, in row order, covering every row.
    pub groups: Vec<FactorGroup>,
    /// `[elevation row][azimuth column][channel]`.
    pub column_scale: Vec<f32>,
    /// `[altitude][sun][channel]`.
    pub sun_transmittance: Vec<f32>,
    /// Solar irradiance at the top of the atmosphere per channel, W·m⁻².
    pub toa_irradiance_rgb: [f64; 3],
    /// The sun's disc as the header describes it.
    pub sun: SunDisc,
    /// The aerial perspective, if the model carries one (docs/aerial-perspective.md).
    pub aerial: Option<AerialModel>,
    /// How the file stores a q8 model's blocks (f16 and f32 models are stored as they are).
    pub codec: Codec,
}

/// One reconstructed sky map: linear sRGB `[row][column][channel]` for a viewpoint and sun.
#[derive(Debug, Clone)]
pub struct SkyMap {
    pub axes: TableAxes,
    pub altitude_m: f64,
    pub sun_elevation_rad: f64,
    /// Above this elevation the viewpoint sees space: radiance 0, whatever the texels
    /// interpolate to ([`crate::geometry::space_elevation_rad`]; +∞ inside the atmosphere).
    pub space_elevation_rad: f64,
    pub values: Vec<f32>,
}

impl SkyModel {
    pub fn channels(&self) -> usize {
        3
    }
    fn columns(&self) -> usize {
        self.axes.directions() * 3
    }

    /// Weights of the per-sky rows for a viewpoint and sun at the selected conditions:
    /// bilinear over (altitude, sun) ([`TableAxes::row_weights`]) times multilinear over a
    /// family's condition grid; rows index `[condition][altitude][sun]`.
    pub fn row_weights(&self, altitude_m: f64, sun_elevation_rad: f64) -> Vec<(usize, f64)> {
        self.over_conditions(&self.axes.row_weights(altitude_m, sun_elevation_rad))
    }

    /// The aerial fraction's row weights ([`TableAxes::fraction_row_weights`]) over a family's
    /// conditions, as [`Self::row_weights`].
    pub fn fraction_row_weights(
        &self,
        altitude_m: f64,
        sun_elevation_rad: f64,
    ) -> Vec<(usize, f64)> {
        self.over_conditions(
            &self
                .axes
                .fraction_row_weights(altitude_m, sun_elevation_rad),
        )
    }

    /// The aerial fraction's weights for its ground rows where they differ from
    /// [`Self::fraction_row_weights`] ([`TableAxes::ground_fraction_row_weights`]: an eye
    /// below the first altitude row of a ground-level axis), over a family's conditions.
    pub fn ground_fraction_row_weights(
        &self,
        altitude_m: f64,
        sun_elevation_rad: f64,
    ) -> Option<Vec<(usize, f64)>> {
        let power = self.aerial.as_ref()?.ground_row_power();
        self.axes
            .ground_fraction_row_weights(altitude_m, sun_elevation_rad, power)
            .map(|w| self.over_conditions(&w))
    }

    /// Per-sky row weights of one atmosphere times the condition weights.
    fn over_conditions(&self, sky: &[(usize, f64)]) -> Vec<(usize, f64)> {
        let rows = self.axes.rows();
        self.condition_weights()
            .iter()
            .flat_map(|&(c, wc)| sky.iter().map(move |&(r, w)| (c * rows + r, wc * w)))
            .collect()
    }

    /// Weights of a family's baked conditions at the selected ones for radiance-like rows
    /// ([(0, 1)] for one atmosphere).
    pub fn condition_weights(&self) -> Vec<(usize, f64)> {
        self.condition_grid
            .weights(&self.conditions, &self.conditions, Blending::Radiance)
    }

    /// The same for optical depths (the aerial transmittance grid: 1/V for visibility).
    pub fn depth_weights(&self) -> Vec<(usize, f64)> {
        self.condition_grid
            .weights(&self.conditions, &self.conditions, Blending::OpticalDepth)
    }

    /// The shape of the per-sky dimensions of its blocks: a family's condition counts, then
    /// altitudes and sun elevations.
    pub fn row_shape(&self) -> Vec<usize> {
        row_shape(&self.condition_grid, &self.axes)
    }

    /// Selects the conditions the model shows. A family interpolates between its baked
    /// conditions (multilinear; each value clamped to its axis, unset or NaN keeps the current
    /// one); a condition it does not vary, and every condition of a one-atmosphere model, must
    /// be the model's own (within 1e-6) or unset — otherwise an error naming both.
    pub fn set_conditions(&mut self, request: &Conditions) -> Result<()> {
        self.conditions = self.resolve_conditions(request)?;
        Ok(())
    }

    /// The conditions [`SkyModel::set_conditions`] would select for `request`, or its error.
    pub fn resolve_conditions(&self, request: &Conditions) -> Result<Conditions> {
        let mut values = self.conditions.values();
        let want = request.values();
        let varied = |i: usize| self.condition_grid.axes.iter().find(|a| a.condition == i);
        let mut fixed = [None; 3];
        for i in 0..3 {
            match (varied(i), want[i]) {
                (Some(a), Some(v)) if !v.is_nan() => {
                    values[i] = Some(v.clamp(a.values[0], a.values[a.values.len() - 1]))
                }
                (None, v) => fixed[i] = v,
                _ => {}
            }
        }
        let fixed = Conditions::from_values(fixed);
        if !self.conditions.satisfies(&fixed, 1e-6) {
            let holds = if self.condition_grid.axes.is_empty() {
                "one atmosphere".to_string()
            } else {
                let varied: Vec<&str> = self.condition_grid.axes.iter().map(|a| a.name()).collect();
                format!("a family varying only {}", varied.join(", "))
            };
            return Err(Error::invalid(
                "conditions",
                format!(
                    "{} was asked for, but the model holds {holds} ({})",
                    fixed.describe(),
                    self.conditions.describe()
                ),
            ));
        }
        Ok(Conditions::from_values(values))
    }

    /// The number of terms over all groups (the terms of a one-group model).
    pub fn terms(&self) -> usize {
        self.groups.iter().map(|g| g.terms).sum()
    }

    /// The terms as people read them: "40", or per group "10+16+32+28".
    pub fn terms_label(&self) -> String {
        let per_group: Vec<String> = self.groups.iter().map(|g| g.terms.to_string()).collect();
        per_group.join("+")
    }

    /// The model with each group cut to its first `terms[g]` terms (clamped to 1..=its terms;
    /// groups past the slice's end keep all theirs).
    pub fn truncated(&self, terms: &[usize]) -> SkyModel {
        let groups = self
            .groups
            .iter()
            .enumerate()
            .map(|(g, group)| group.truncated(terms.get(g).copied().unwrap_or(group.terms)))
            .collect();
        self.with_groups(groups)
    }

    /// This model with other factor groups: everything else cloned, not the present factors
    /// (most of a model's memory).
    pub fn with_groups(&self, groups: Vec<FactorGroup>) -> SkyModel {
        SkyModel {
            axes: self.axes,
            top_radius_m: self.top_radius_m,
            precision: self.precision,
            transform: self.transform,
            atmosphere_name: self.atmosphere_name.clone(),
            atmosphere_hash: self.atmosphere_hash,
            conditions: self.conditions,
            condition_grid: self.condition_grid.clone(),
            row_scale: self.row_scale.clone(),
            groups,
            column_scale: self.column_scale.clone(),
            sun_transmittance: self.sun_transmittance.clone(),
            toa_irradiance_rgb: self.toa_irradiance_rgb,
            sun: self.sun,
            aerial: self.aerial.clone(),
            codec: self.codec,
        }
    }

    /// Reconstructs the sky map: s_k and log(row scale) interpolated bilinearly in the axes'
    /// index coordinates, then row_scale · column_scale · Σ_k s_k t_k (or its exponential for
    /// the log transform).
    pub fn sky_map(&self, altitude_m: f64, sun_elevation_rad: f64) -> SkyMap {
        let mut map = SkyMap {
            axes: self.axes,
            altitude_m: 0.0,
            sun_elevation_rad: 0.0,
            space_elevation_rad: f64::INFINITY,
            values: vec![0.0; self.columns()],
        };
        self.sky_map_into(altitude_m, sun_elevation_rad, &mut map);
        map
    }

    /// The interpolated coefficients s_k of every group (in group order, each group's terms in
    /// turn) and the row scale of a viewpoint and sun: s_k and log(row scale) bilinear over the
    /// axes' index coordinates, the same weights for every group.
    pub fn coefficients(&self, altitude_m: f64, sun_elevation_rad: f64) -> (Vec<f32>, f32) {
        let weights = self.row_weights(altitude_m, sun_elevation_rad);
        let mut coefficients = Vec::with_capacity(self.terms());
        for g in &self.groups {
            let l = g.terms;
            let start = coefficients.len();
            coefficients.resize(start + l, 0.0);
            for &(row, w) in &weights {
                for (c, s) in coefficients[start..]
                    .iter_mut()
                    .zip(&g.s[row * l..(row + 1) * l])
                {
                    *c += (w as f32) * s;
                }
            }
        }
        let log_scale: f64 = weights
            .iter()
            .map(|(row, w)| w * (self.row_scale[*row] as f64).max(1e-30).ln())
            .sum();
        (coefficients, log_scale.exp() as f32)
    }

    fn set_viewpoint(&self, altitude_m: f64, sun_elevation_rad: f64, map: &mut SkyMap) {
        map.axes = self.axes;
        map.altitude_m = clamp_altitude(&self.axes, altitude_m);
        map.space_elevation_rad = crate::geometry::space_elevation_rad(
            self.axes.bottom_radius_m,
            self.top_radius_m,
            map.altitude_m,
        );
        map.sun_elevation_rad = if sun_elevation_rad.is_nan() {
            self.axes.sun_elevation_min_rad
        } else {
            sun_elevation_rad.clamp(
                self.axes.sun_elevation_min_rad,
                self.axes.sun_elevation_max_rad,
            )
        };
    }

    /// As [`Self::sky_map`], reusing `map`'s storage (no allocation per frame): the paper's
    /// eq. 4, radiance = transform(Σ_k s_k t_k, row scale · column scale), term by term over all
    /// columns. (Column blocks that stay in L1, serial or parallel, measured no faster: the loop
    /// streams the 2 MB of f32 factors from L3 either way; `skysvd bench`.)
    pub fn sky_map_into(&self, altitude_m: f64, sun_elevation_rad: f64, map: &mut SkyMap) {
        let (coefficients, scale) = self.coefficients(altitude_m, sun_elevation_rad);
        map.values.resize(self.columns(), 0.0);
        map.values.iter_mut().for_each(|v| *v = 0.0);
        let mut first_term = 0;
        for g in &self.groups {
            let columns = g.columns(&self.axes);
            let (values, cols) = (&mut map.values[columns.clone()], columns.len());
            add_terms(
                values,
                &coefficients[first_term..first_term + g.terms],
                &g.t[..g.terms * cols],
            );
            first_term += g.terms;
        }
        self.transform
            .apply_in_place(&mut map.values, &self.column_scale, scale);
        self.set_viewpoint(altitude_m, sun_elevation_rad, map);
    }

    /// Linear sRGB radiance for one direction (reconstructs a map: use [`Self::sky_map`] for many).
    pub fn radiance(
        &self,
        altitude_m: f64,
        sun_elevation_rad: f64,
        azimuth_rad: f64,
        elevation_rad: f64,
    ) -> [f32; 3] {
        self.sky_map(altitude_m, sun_elevation_rad)
            .radiance(azimuth_rad, elevation_rad)
    }

    /// Sky irradiance (W·m⁻², sun disc excluded) on a surface of world normal `normal` at a
    /// viewpoint, for a sun at (`sun_elevation_rad`, bearing `sun_azimuth_rad`):
    /// [`SkyMap::irradiance`] of a reconstructed map (reuse one map for many normals).
    pub fn irradiance(
        &self,
        altitude_m: f64,
        sun_elevation_rad: f64,
        sun_azimuth_rad: f64,
        normal: [f64; 3],
    ) -> [f32; 3] {
        self.sky_map(altitude_m, sun_elevation_rad)
            .irradiance(normal, sun_azimuth_rad)
    }

    /// Order-2 SH coefficients of the sky at a viewpoint ([`SkyMap::sh9`], world frame).
    pub fn sh9(
        &self,
        altitude_m: f64,
        sun_elevation_rad: f64,
        sun_azimuth_rad: f64,
    ) -> [[f32; 3]; 9] {
        self.sky_map(altitude_m, sun_elevation_rad)
            .sh9(sun_azimuth_rad)
    }

    /// Transmittance to the sun per channel (bilinear over the axes).
    pub fn sun_transmittance(&self, altitude_m: f64, sun_elevation_rad: f64) -> [f32; 3] {
        let mut out = [0.0f32; 3];
        for (row, w) in self.row_weights(altitude_m, sun_elevation_rad) {
            for c in 0..3 {
                out[c] += w as f32 * self.sun_transmittance[row * 3 + c];
            }
        }
        out
    }

    /// Linear sRGB radiance at the centre of the sun's disc (W·m⁻²·sr⁻¹): transmitted
    /// irradiance / (π ρ² (1 − u/3)); multiply by 1 − u(1 − cos α') toward the limb.
    pub fn sun_radiance(&self, altitude_m: f64, sun_elevation_rad: f64) -> [f32; 3] {
        let e = self.sun_irradiance(altitude_m, sun_elevation_rad);
        let solid = self.sun.effective_solid_angle_sr();
        e.map(|v| (v as f64 / solid) as f32)
    }

    /// Linear sRGB solar irradiance at the viewpoint on a surface facing the sun, W·m⁻²:
    /// E = T(h, φ_sun) · E_toa (the disc's light; the sky's is [`SkyMap::irradiance`]).
    pub fn sun_irradiance(&self, altitude_m: f64, sun_elevation_rad: f64) -> [f32; 3] {
        let t = self.sun_transmittance(altitude_m, sun_elevation_rad);
        [0, 1, 2].map(|c| (t[c] as f64 * self.toa_irradiance_rgb[c]) as f32)
    }

    /// The codec the file applies ([`Codec::for_precision`]).
    pub fn file_codec(&self) -> Codec {
        self.codec.for_precision(self.precision)
    }

    /// The version this model is written as: 1 for one group, 2 for several, 3 for a family,
    /// 4 for deflated codes.
    fn version(&self) -> u32 {
        if self.file_codec() == Codec::Deflate {
            CODED_VERSION
        } else if !self.condition_grid.axes.is_empty() {
            FAMILY_VERSION
        } else if self.groups.len() == 1 {
            1
        } else {
            2
        }
    }

    /// Block names of group `g`: version 1's unprefixed, version 2's `g{g}_`.
    fn group_prefix(&self, g: usize) -> String {
        match self.version() {
            1 => String::new(),
            _ => format!("g{g}_"),
        }
    }

    fn header(&self) -> Map<String, Value> {
        let a = &self.axes;
        let mut h = Map::new();
        h.insert("format".into(), json!("skysvd-model"));
        h.insert("version".into(), json!(self.version()));
        h.insert(
            "atmosphere".into(),
            json!({"name": self.atmosphere_name, "hash": format!("{:016x}", self.atmosphere_hash), "conditions": self.conditions.to_header()}),
        );
        h.insert("channels".into(), json!(["r", "g", "b"]));
        h.insert(
            "radiance_unit".into(),
            json!("W m^-2 sr^-1 (CIE 1931-weighted linear sRGB; luminance cd/m^2 = 683 * (0.2126 r + 0.7152 g + 0.0722 b))"),
        );
        write_axes(&mut h, a, self.top_radius_m);
        h.insert(
            "sun".into(),
            json!({"angular_radius_rad": self.sun.angular_radius_rad, "limb_darkening_u": self.sun.limb_darkening_u, "toa_irradiance_rgb": self.toa_irradiance_rgb}),
        );
        h.insert("terms".into(), json!(self.terms()));
        h.insert("precision".into(), json!(self.precision.name()));
        match self.version() {
            1 => h.insert(
                "float_terms".into(),
                json!(self.precision.float_terms(self.terms())),
            ),
            _ => h.insert(
                "groups".into(),
                self.groups
                    .iter()
                    .map(|g| json!({"first_row": g.first_row, "rows": g.rows, "terms": g.terms}))
                    .collect(),
            ),
        };
        h.insert("transform".into(), json!(self.transform.name()));
        if !self.condition_grid.axes.is_empty() {
            h.insert("condition_axes".into(), self.condition_grid.to_header());
        }
        if let Some(aerial) = &self.aerial {
            h.insert("aerial".into(), aerial.header(self.precision));
        }
        h
    }

    pub fn to_bytes(&self) -> Vec<u8> {
        let a = &self.axes;
        let p = self.precision;
        let (ne, nz) = (a.elevation_count, a.azimuth_count);
        let codec = self.file_codec();
        let rows = self.row_shape();
        // The per-sky blocks are smooth along altitude and sun elevation, the last two axes.
        let sky_axes = [rows.len() - 2, rows.len() - 1];
        let float = |name: &'static str, shape, values: &[f32], deltas: &[usize]| Block {
            name: name.into(),
            dtype: p.float_dtype(),
            shape,
            bytes: p.bytes(values),
            coding: codec.coding(None, deltas),
        };
        let mut blocks = vec![Block {
            name: "row_scale".into(),
            dtype: "f32",
            shape: rows.clone(),
            bytes: container::f32_bytes(&self.row_scale),
            coding: codec.coding(None, &sky_axes),
        }];
        for (i, g) in self.groups.iter().enumerate() {
            blocks.extend(factor_blocks(
                &self.group_prefix(i),
                p,
                &g.s,
                &g.t,
                &g.quantisers,
                &rows,
                &[g.rows, nz, 3],
                &[0, 1],
                g.terms,
                codec,
            ));
        }
        blocks.extend([
            float("column_scale", vec![ne, nz, 3], &self.column_scale, &[0, 1]),
            float(
                "sun_transmittance",
                [&rows[..], &[3]].concat(),
                &self.sun_transmittance,
                &sky_axes,
            ),
        ]);
        if let Some(aerial) = &self.aerial {
            blocks.extend(aerial.blocks(&self.axes, &self.condition_grid, p, codec));
        }
        container::encode(MODEL_MAGIC, self.version(), self.header(), &blocks)
    }

    /// Writes atomically (temp file, then rename).
    pub fn save(&self, path: &Path) -> Result<()> {
        container::write_atomic(path, &self.to_bytes())
    }

    pub fn load(path: &Path) -> Result<Self> {
        Self::from_container(&Container::read(path, MODEL_MAGIC, MODEL_VERSION)?)
    }

    pub fn from_bytes(name: &str, bytes: Vec<u8>) -> Result<Self> {
        Self::from_container(&Container::decode(name, bytes, MODEL_MAGIC, MODEL_VERSION)?)
    }

    fn from_container(c: &Container) -> Result<Self> {
        let (axes, top_radius_m) = read_axes(c)?;
        let channels = c.field("channels")?;
        if channels != &json!(["r", "g", "b"]) {
            return Err(c.error(format!("channels {channels} are not [\"r\",\"g\",\"b\"]")));
        }
        let layout = read_group_layout(c, &axes)?;
        let precision = Precision::parse(c.field("precision")?.as_str().unwrap_or(""))
            .map_err(|e| c.error(e.to_string()))?;
        let transform = Transform::parse(c.field("transform")?.as_str().unwrap_or(""))
            .map_err(|e| c.error(e.to_string()))?;
        let block = |name: &str, shape: &[usize]| read_float_block(c, precision, name, shape);
        let (ne, nz) = (axes.elevation_count, axes.azimuth_count);
        let condition_grid = match c.header.get("condition_axes") {
            None => ConditionGrid::default(),
            Some(v) => ConditionGrid::from_header(v, "condition_axes")
                .map_err(|e| c.error(e.to_string()))?,
        };
        if c.version != CODED_VERSION
            && (c.version == FAMILY_VERSION) == condition_grid.axes.is_empty()
        {
            return Err(c.error(if condition_grid.axes.is_empty() {
                format!("a version-{FAMILY_VERSION} file (a model family) needs condition_axes")
            } else {
                format!(
                    "condition_axes need a version-{FAMILY_VERSION} file, not version {}",
                    c.version
                )
            }));
        }
        let rows = row_shape(&condition_grid, &axes);
        let per_row = |n: usize| [&rows[..], &[n]].concat();
        let atmosphere = c.field("atmosphere")?;
        let hash_text = atmosphere.get("hash").and_then(Value::as_str).unwrap_or("");
        let atmosphere_hash = u64::from_str_radix(hash_text, 16)
            .map_err(|_| c.error(format!("atmosphere.hash '{hash_text}' is not hexadecimal")))?;
        let mut conditions = match atmosphere.get("conditions") {
            None => Conditions::default(),
            Some(v) => Conditions::from_header(v, "atmosphere.conditions")
                .map_err(|e| c.error(e.to_string()))?,
        };
        // A family shows its default conditions (the header's, else each axis's first value).
        let mut values = conditions.values();
        for a in &condition_grid.axes {
            let (lo, hi) = (a.values[0], a.values[a.values.len() - 1]);
            values[a.condition] = Some(values[a.condition].map_or(lo, |v| v.clamp(lo, hi)));
        }
        conditions = Conditions::from_values(values);
        let sun_header = c.field("sun")?;
        let sun_number = |key: &str| {
            sun_header
                .get(key)
                .and_then(Value::as_f64)
                .ok_or_else(|| c.error(format!("header lacks a number sun.{key}")))
        };
        let sun = SunDisc {
            angular_radius_rad: sun_number("angular_radius_rad")?,
            limb_darkening_u: sun_number("limb_darkening_u")?,
        };
        sun.validate().map_err(|e| c.error(e.to_string()))?;
        // A disc below 1e-5 rad would make the disc radiance E / (π ρ² (1 − u/3)) overflow.
        if sun.angular_radius_rad < MIN_SUN_ANGULAR_RADIUS_RAD {
            return Err(c.error(format!(
                "sun.angular_radius_rad {:e} is below {MIN_SUN_ANGULAR_RADIUS_RAD:e} rad",
                sun.angular_radius_rad
            )));
        }
        let toa: Vec<f64> = sun_header
            .get("toa_irradiance_rgb")
            .and_then(Value::as_array)
            .map(|a| a.iter().filter_map(Value::as_f64).collect())
            .unwrap_or_default();
        // Bounded so that radiance stays finite (the Sun gives ~1.4e3 W·m⁻² in total).
        if toa.len() != 3 || toa.iter().any(|v| !(0.0..=1e6).contains(v)) {
            return Err(c.error("sun.toa_irradiance_rgb must hold 3 numbers in 0..=1e6 W m^-2"));
        }
        let row_scale = c.f32_block("row_scale", &rows)?;
        if row_scale.iter().any(|v| *v < 0.0) {
            return Err(c.error("row_scale holds negative values"));
        }
        let column_scale = block("column_scale", &[ne, nz, 3])?;
        let sun_transmittance = block("sun_transmittance", &per_row(3))?;
        let mut groups = Vec::with_capacity(layout.len());
        for (i, (first_row, band_rows, terms)) in layout.into_iter().enumerate() {
            let prefix = match c.version {
                1 => String::new(),
                _ => format!("g{i}_"),
            };
            let (s, t, quantisers) =
                read_factors(c, &prefix, precision, terms, &rows, &[band_rows, nz, 3])?;
            let group = FactorGroup {
                first_row,
                rows: band_rows,
                terms,
                s,
                t,
                quantisers,
            };
            let scale = &column_scale[group.columns(&axes)];
            check_reconstruction_bound(terms, transform, &group.s, &group.t, &row_scale, scale)
                .map_err(|why| c.error(format!("group {i}: {why}")))?;
            groups.push(group);
        }
        // A transmittance is a fraction, but as a linear-sRGB channel sees it: the channels'
        // colour-matching weights are partly negative, so a channel's share of a reddened sun
        // can fall slightly below 0 (−0.003 in the default model at sunset) or rise above 1.
        if sun_transmittance
            .iter()
            .any(|v| !(-0.05..=1.05).contains(v))
        {
            return Err(c.error("sun_transmittance holds values outside -0.05..=1.05"));
        }
        let aerial = AerialModel::read(c, &axes, &condition_grid, precision)?;
        Ok(SkyModel {
            aerial,
            groups,
            column_scale,
            sun_transmittance,
            row_scale,
            axes,
            top_radius_m,
            precision,
            transform,
            atmosphere_name: atmosphere
                .get("name")
                .and_then(Value::as_str)
                .unwrap_or("")
                .to_string(),
            atmosphere_hash,
            conditions,
            condition_grid,
            toa_irradiance_rgb: [toa[0], toa[1], toa[2]],
            sun,
            // (f16 and f32 models have no codes to code: theirs stays the default, unused.)
            codec: match (c.version, precision) {
                (CODED_VERSION, _) => Codec::Deflate,
                (_, Precision::Q8) => Codec::None,
                _ => Codec::default(),
            },
        })
    }
}

/// The per-sky dimensions of a model's blocks: the condition counts, altitudes, sun elevations.
pub fn row_shape(grid: &ConditionGrid, axes: &TableAxes) -> Vec<usize> {
    [
        &grid.shape()[..],
        &[axes.altitude_count, axes.sun_elevation_count],
    ]
    .concat()
}

/// Largest term count of a group (and of a version-1 model).
pub const MAX_TERMS: usize = 4096;

/// The (first row, rows, terms) of each group a model header declares: version 1's `terms` as
/// one group of every row, version 2's `groups` checked to cover the rows in order.
fn read_group_layout(c: &Container, axes: &TableAxes) -> Result<Vec<(usize, usize, usize)>> {
    let count = |v: Option<&Value>, what: &str, range: std::ops::RangeInclusive<usize>| {
        v.and_then(Value::as_u64)
            .map(|n| n as usize)
            .filter(|n| range.contains(n))
            .ok_or_else(|| {
                c.error(format!(
                    "{what} must be a count in {}..={}",
                    range.start(),
                    range.end()
                ))
            })
    };
    let rows = axes.elevation_count;
    if c.version == 1 {
        let terms = count(Some(c.field("terms")?), "terms", 1..=MAX_TERMS)?;
        return Ok(vec![(0, rows, terms)]);
    }
    let list = c
        .field("groups")?
        .as_array()
        .filter(|l| !l.is_empty() && l.len() <= rows)
        .ok_or_else(|| c.error(format!("groups must be a list of 1..={rows} groups")))?;
    let mut layout = Vec::with_capacity(list.len());
    let mut next_row = 0;
    for (i, g) in list.iter().enumerate() {
        let first = count(
            g.get("first_row"),
            &format!("groups[{i}].first_row"),
            0..=rows,
        )?;
        if first != next_row {
            return Err(c.error(format!(
                "groups[{i}] starts at row {first}, not at row {next_row} where the previous group ends"
            )));
        }
        let n = count(
            g.get("rows"),
            &format!("groups[{i}].rows"),
            1..=rows - first,
        )?;
        let terms = count(g.get("terms"), &format!("groups[{i}].terms"), 1..=MAX_TERMS)?;
        layout.push((first, n, terms));
        next_row = first + n;
    }
    if next_row != rows {
        return Err(c.error(format!(
            "groups cover rows 0..{next_row} of the sky map's {rows}"
        )));
    }
    Ok(layout)
}

/// The blocks of truncated-SVD factors s `[rows…][term]` and t `[term][columns…]` (names
/// prefixed by `prefix`): `s` and `t` hold the float terms, and for a q8 model `s_q8`, `t_q8`
/// (the later terms' 8-bit codes) and `q8_codes` (each term's s and t offset and step).
/// Coded by `codec` one chunk per term, with differences along the rows' last two axes
/// (altitude, sun elevation) and along `column_deltas`, axes of `column_shape`.
#[allow(clippy::too_many_arguments)]
pub fn factor_blocks(
    prefix: &str,
    p: Precision,
    s: &[f32],
    t: &[f32],
    quantisers: &[TermQuantisers],
    row_shape: &[usize],
    column_shape: &[usize],
    column_deltas: &[usize],
    terms: usize,
    codec: Codec,
) -> Vec<Block<'static>> {
    let lead = p.float_terms(terms);
    let n = row_shape.len();
    let s_coding = codec.coding(Some(n), &[n - 2, n - 1]);
    let t_deltas: Vec<usize> = column_deltas.iter().map(|a| a + 1).collect();
    let t_coding = codec.coding(Some(0), &t_deltas);
    let cols: usize = column_shape.iter().product();
    let shape = |a: &[usize], b: &[usize]| [a, b].concat();
    let name = |n: &str| format!("{prefix}{n}");
    let lead_s: Vec<f32> = s
        .chunks_exact(terms)
        .flat_map(|row| row[..lead].iter().copied())
        .collect();
    let mut blocks = vec![
        Block {
            name: name("s"),
            dtype: p.float_dtype(),
            shape: shape(row_shape, &[lead]),
            bytes: p.bytes(&lead_s),
            coding: s_coding.clone(),
        },
        Block {
            name: name("t"),
            dtype: p.float_dtype(),
            shape: shape(&[lead], column_shape),
            bytes: p.bytes(&t[..lead * cols]),
            coding: t_coding.clone(),
        },
    ];
    let q = quantisers;
    if !q.is_empty() {
        let s_codes = s
            .chunks_exact(terms)
            .flat_map(|row| q.iter().zip(&row[lead..]).map(|(q, v)| q.s.code(*v)))
            .collect();
        let t_codes = q
            .iter()
            .enumerate()
            .flat_map(|(i, q)| {
                let k = lead + i;
                t[k * cols..(k + 1) * cols].iter().map(|v| q.t.code(*v))
            })
            .collect();
        let params: Vec<f32> = q
            .iter()
            .flat_map(|q| [q.s.offset, q.s.step, q.t.offset, q.t.step])
            .collect();
        blocks.extend([
            Block {
                name: name("s_q8"),
                dtype: "u8",
                shape: shape(row_shape, &[q.len()]),
                bytes: s_codes,
                coding: s_coding,
            },
            Block {
                name: name("t_q8"),
                dtype: "u8",
                shape: shape(&[q.len()], column_shape),
                bytes: t_codes,
                coding: t_coding,
            },
            Block {
                name: name("q8_codes"),
                dtype: "f32",
                shape: vec![q.len(), 4],
                bytes: container::f32_bytes(&params),
                coding: None,
            },
        ]);
    }
    blocks
}

/// The first `keep` (clamped to 1..=`terms`) of `terms` factors s `[row][term]` and t
/// `[term][column]`, with the q8 codes of the kept 8-bit terms (`quantisers` are those of the
/// terms after the float ones).
pub fn truncated_factors(
    s: &[f32],
    t: &[f32],
    quantisers: &[TermQuantisers],
    terms: usize,
    keep: usize,
) -> (Vec<f32>, Vec<f32>, Vec<TermQuantisers>) {
    let keep = keep.clamp(1, terms);
    let cols = t.len() / terms;
    let float_terms = terms - quantisers.len();
    (
        s.chunks_exact(terms)
            .flat_map(|row| row[..keep].iter().copied())
            .collect(),
        t[..keep * cols].to_vec(),
        quantisers[..keep.saturating_sub(float_terms)].to_vec(),
    )
}

/// Reads what [`factor_blocks`] wrote: (s `[row][term]`, t `[term][column]`, q8 codes), the
/// 8-bit terms decoded.
pub fn read_factors(
    c: &Container,
    prefix: &str,
    precision: Precision,
    terms: usize,
    row_shape: &[usize],
    column_shape: &[usize],
) -> Result<(Vec<f32>, Vec<f32>, Vec<TermQuantisers>)> {
    let name = |n: &str| format!("{prefix}{n}");
    let shape = |a: &[usize], b: &[usize]| [a, b].concat();
    let block = |name: &str, shape: &[usize]| read_float_block(c, precision, name, shape);
    let (lead, cols) = (precision.float_terms(terms), column_shape.iter().product());
    let mut s = block(&name("s"), &shape(row_shape, &[lead]))?;
    let mut t = block(&name("t"), &shape(&[lead], column_shape))?;
    let mut quantisers = vec![];
    if lead < terms {
        let q = terms - lead;
        let params = c.f32_block(&name("q8_codes"), &[q, 4])?;
        quantisers = params
            .chunks_exact(4)
            .map(|p| TermQuantisers {
                s: Quantiser {
                    offset: p[0],
                    step: p[1],
                },
                t: Quantiser {
                    offset: p[2],
                    step: p[3],
                },
            })
            .collect();
        let s_codes = c.block(&name("s_q8"), "u8", &shape(row_shape, &[q]))?;
        s = s
            .chunks_exact(lead)
            .zip(s_codes.chunks_exact(q))
            .flat_map(|(floats, codes)| {
                let decoded = quantisers.iter().zip(codes).map(|(q, c)| q.s.value(*c));
                floats.iter().copied().chain(decoded).collect::<Vec<_>>()
            })
            .collect();
        let t_codes = c.block(&name("t_q8"), "u8", &shape(&[q], column_shape))?;
        t.extend(
            t_codes
                .chunks_exact(cols)
                .zip(&quantisers)
                .flat_map(|(codes, q)| codes.iter().map(|c| q.t.value(*c))),
        );
    }
    Ok((s, t, quantisers))
}

/// A float block of a model (f16 for q8 and f16 models, f32 for f32).
pub fn read_float_block(
    c: &Container,
    precision: Precision,
    name: &str,
    shape: &[usize],
) -> Result<Vec<f32>> {
    match precision {
        Precision::F16 | Precision::Q8 => c.f16_block(name, shape),
        Precision::F32 => c.f32_block(name, shape),
    }
}

/// Smallest sun disc a model header may describe, rad (Pluto sees the Sun at 1.2e-4 rad).
pub const MIN_SUN_ANGULAR_RADIUS_RAD: f64 = 1e-5;

/// Largest radiance a model's reconstruction may reach, W·m⁻²·sr⁻¹: far above any sky (~1e4),
/// and low enough that integrals over the sphere, SH projections and exposed display values
/// stay finite in f32.
pub const MAX_RECONSTRUCTED_RADIANCE: f64 = 1e30;

/// Checks, from the factors alone, that no reconstruction can leave f32 range or exceed
/// [`MAX_RECONSTRUCTED_RADIANCE`]. Interpolated coefficients are convex combinations of grid
/// rows, so per column c the term sum is bounded by U_c = Σ_k max_r |s_rk| · |t_kc|, the row
/// scale by its maximum, and the radiance by max(rs) · cs_c · g(U_c) with g the transform
/// (U, e^U or U^2.4). Scales must not be negative.
fn check_reconstruction_bound(
    terms: usize,
    transform: Transform,
    s: &[f32],
    t: &[f32],
    row_scale: &[f32],
    column_scale: &[f32],
) -> std::result::Result<(), String> {
    if row_scale.iter().chain(column_scale).any(|v| *v < 0.0) {
        return Err("row_scale or column_scale holds negative values".into());
    }
    let cols = column_scale.len();
    let mut s_max = vec![0f64; terms];
    for row in s.chunks_exact(terms) {
        for (m, v) in s_max.iter_mut().zip(row) {
            *m = m.max(v.abs() as f64);
        }
    }
    let max_row_scale = row_scale.iter().fold(0f64, |m, v| m.max(*v as f64));
    // Largest term sum each transform may take before its own arithmetic leaves f32 range
    // (x² inside pow_2_4; e^x).
    let sum_limit = match transform {
        Transform::Linear => MAX_RECONSTRUCTED_RADIANCE,
        Transform::Gamma => 1e15,
        Transform::Log => 80.0,
    };
    let mut worst = 0f64;
    for c in 0..cols {
        let u: f64 = (0..terms)
            .map(|k| s_max[k] * (t[k * cols + c].abs() as f64))
            .sum();
        if u.is_nan() || u > sum_limit {
            return Err(format!(
                "its factors can sum to {u:e} in column {c}, beyond the {} transform's range {sum_limit:e}: reconstruction would overflow",
                transform.name()
            ));
        }
        let g = match transform {
            Transform::Linear => u,
            Transform::Log => u.exp(),
            Transform::Gamma => u.powf(2.4),
        };
        worst = worst.max(g * column_scale[c] as f64);
    }
    let bound = worst * max_row_scale;
    if bound.is_nan() || bound > MAX_RECONSTRUCTED_RADIANCE {
        return Err(format!(
            "its factors and scales can reconstruct radiance up to {bound:e} W m^-2 sr^-1, above the {MAX_RECONSTRUCTED_RADIANCE:e} a model may hold"
        ));
    }
    Ok(())
}

impl SkyMap {
    /// A map of `values` (`[row][column][channel]`) seen from `altitude_m` (not clamped), in an
    /// atmosphere whose top is at `top_radius_m`.
    pub fn new(
        axes: TableAxes,
        top_radius_m: f64,
        altitude_m: f64,
        sun_elevation_rad: f64,
        values: Vec<f32>,
    ) -> Self {
        SkyMap {
            axes,
            altitude_m,
            sun_elevation_rad,
            space_elevation_rad: crate::geometry::space_elevation_rad(
                axes.bottom_radius_m,
                top_radius_m,
                altitude_m,
            ),
            values,
        }
    }

    /// Linear sRGB radiance for a direction: azimuth relative to the sun (any angle, folded by
    /// the mirror symmetry) and elevation (rad), bilinear between texels; 0 above the map's
    /// [`Self::space_elevation_rad`] (from above the atmosphere, where the texels' bilinear
    /// interpolant would carry the limb's light into space).
    #[inline]
    pub fn radiance(&self, azimuth_rad: f64, elevation_rad: f64) -> [f32; 3] {
        let a = &self.axes;
        let az = if azimuth_rad.is_finite() {
            azimuth_rad
        } else {
            0.0
        };
        let el = if elevation_rad.is_finite() {
            elevation_rad
        } else {
            0.0
        };
        if el > self.space_elevation_rad {
            return [0.0; 3];
        }
        self.lookup(a.azimuth_coord(az), a.elevation_coord(el, self.altitude_m))
    }

    /// Bilinear lookup at fractional (column, row) coordinates.
    #[inline]
    pub fn lookup(&self, column: f64, row: f64) -> [f32; 3] {
        let a = &self.axes;
        let (i, fi) = cell(column, a.azimuth_count);
        let (j, fj) = cell(row, a.elevation_count);
        let (fi, fj) = (fi as f32, fj as f32);
        let z = a.azimuth_count;
        let at = |j: usize, i: usize| (j * z + i) * 3;
        let (p00, p01, p10, p11) = (at(j, i), at(j, i + 1), at(j + 1, i), at(j + 1, i + 1));
        let v = &self.values;
        [0, 1, 2].map(|c| {
            (1.0 - fj) * ((1.0 - fi) * v[p00 + c] + fi * v[p01 + c])
                + fj * ((1.0 - fi) * v[p10 + c] + fi * v[p11 + c])
        })
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn fast_gamma_matches_powf() {
        for i in 0..20000 {
            let x = 1e-6f32 * 1.0015f32.powi(i);
            let (got, want) = (super::pow_2_4(x), x.powf(2.4));
            assert!((got / want - 1.0).abs() < 2e-6, "{x}: {got} vs {want}");
        }
        assert_eq!(super::pow_2_4(-1.0), 0.0);
        assert_eq!(super::pow_2_4(f32::NAN), 0.0);
        for tiny in [0.0, 1e-30, 1e-20, f32::MIN_POSITIVE, -0.0] {
            assert_eq!(super::pow_2_4(tiny), 0.0, "{tiny}");
        }
        assert!((super::pow_2_4(1e-17) / 1e-17f32.powf(2.4) - 1.0).abs() < 1e-5);
    }

    #[test]
    fn the_avx2_term_sums_and_transforms_are_the_portable_ones_bit_for_bit() {
        let (n, terms) = (1003, 7);
        let t: Vec<f32> = (0..n * terms).map(|i| (i as f32 * 0.37).sin()).collect();
        let c: Vec<f32> = (0..terms).map(|k| 1.0 / (k as f32 + 1.5)).collect();
        let scale: Vec<f32> = (0..n).map(|i| 0.5 + (i % 13) as f32 * 0.1).collect();
        let mut dispatched = vec![0.25f32; n];
        let mut portable = dispatched.clone();
        super::add_terms(&mut dispatched, &c, &t);
        super::add_terms_here(&mut portable, &c, &t, n);
        assert_eq!(dispatched, portable);
        for g in [
            super::Transform::Linear,
            super::Transform::Log,
            super::Transform::Gamma,
        ] {
            let (mut a, mut b) = (dispatched.clone(), portable.clone());
            g.apply_in_place(&mut a, &scale, 1.7);
            g.apply_here(&mut b, &scale, 1.7);
            assert_eq!(a, b, "{g:?}");
        }
    }

    #[test]
    fn fast_gamma_root_matches_powf() {
        for i in -8000..8000 {
            let x = 1.01f64.powi(i) * 0.7;
            let (got, want) = (super::root_2_4(x), x.powf(1.0 / 2.4));
            assert!((got / want - 1.0).abs() < 3e-15, "{x}: {got} vs {want}");
        }
        for x in [1e-40, 1e40, f64::MAX] {
            assert_eq!(super::root_2_4(x), x.powf(1.0 / 2.4));
        }
        for x in [0.0, -0.0, -1.0, f64::NAN, f64::NEG_INFINITY] {
            assert_eq!(super::root_2_4(x), 0.0, "{x}");
        }
    }

    #[test]
    fn fast_f32_gamma_root_matches_powf() {
        let mut worst = 0f64;
        // Every binade from subnormals to f32::MAX, a few hundred values in each.
        for i in -15_000..13_000 {
            let x = 1.0061f64.powi(i) * 0.7;
            let x32 = x as f32;
            if x32 == 0.0 || !x32.is_finite() {
                continue;
            }
            let want = (x32 as f64).powf(1.0 / 2.4);
            let got = super::root_2_4_f32(x32) as f64;
            worst = worst.max((got / want - 1.0).abs());
        }
        assert!(worst < 5e-7, "worst relative error {worst}");
        for x in [f32::MIN_POSITIVE, 1e-45, f32::MAX, 1e30, 1e-30] {
            let want = (x as f64).powf(1.0 / 2.4);
            let got = super::root_2_4_f32(x) as f64;
            assert!((got / want - 1.0).abs() < 5e-7, "{x}: {got} vs {want}");
        }
        assert_eq!(super::root_2_4_f32(f32::INFINITY), f32::INFINITY);
        for x in [0.0, -0.0, -1.0, f32::NAN, f32::NEG_INFINITY] {
            assert_eq!(super::root_2_4_f32(x), 0.0, "{x}");
        }
    }

    #[test]
    fn quantiser_spans_its_values_to_half_a_step() {
        let values: Vec<f32> = (0..1000)
            .map(|i| (i as f32 * 0.37).sin() * 3.0 - 1.0)
            .collect();
        let q = super::Quantiser::fit(values.iter().copied());
        for v in &values {
            let decoded = q.value(q.code(*v));
            assert!(
                (decoded - v).abs() <= 0.5 * q.step * 1.0001,
                "{v} -> {decoded}"
            );
            // Decoded values are fixed points (the file round trip is exact).
            assert_eq!(q.value(q.code(decoded)), decoded);
        }
        // Constant or empty inputs still give a usable code.
        let flat = super::Quantiser::fit([2.5f32; 4].into_iter());
        assert_eq!(flat.value(flat.code(2.5)), 2.5);
        let empty = super::Quantiser::fit(std::iter::empty());
        assert!(empty.step > 0.0);
    }
}
