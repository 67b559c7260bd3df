//! Compression of the baked aerial perspective (docs/aerial-perspective.md): the fraction
//! table f(row; θ, e, d_j, c) factored like the sky's gamma radiance,
//! f ≈ column_scale · max(Σ_k s'_k t'_k, 0)^2.4, with the sky's rows; the per-row sky SH stored
//! as it is; and the transmittance on its own grid, computed here from the table's atmosphere
//! (columns only, no scattering: [`transmittance_grid`]).
//!
//! The in-scatter a pixel shows is f · L_sky, and its display code is ≈ 255 (f · L_sky ·
//! k_row)^(1/2.4) (k_row its sky's adaptive exposure), so an error δG of G = f^(1/2.4) costs
//! 255 · δG · (L_sky · k_row)^(1/2.4) codes, the same at a short segment's small fraction as at
//! a long one's. The SVD factors G with each column multiplied by w_c = RMS over rows of
//! (L_sky · k_row)^(1/2.4) at its direction and channel, so it spends its terms where they
//! show; column_scale = w_c^−2.4 undoes it. (Factoring f itself: 15.6 codes at the grid's
//! 99.9th percentile and 236 at its maximum for the default table's 19 terms; G: 8.7 and 62.)

use crate::atmosphere::Medium;
use crate::axes::TableAxes;
use crate::colour::linear_srgb_to_xyz;
use crate::compress::randomized_svd;
use crate::display::SrgbCodes;
use crate::error::{Error, Result};
use crate::eval::Exposures;
use crate::geometry::view_ray_length_m;
use crate::model::{
    root_2_4, root_2_4_f32, truncated_factors, Codec, Precision, SkyMap, Transform, GAMMA,
};
use crate::ray::{RaySamples, Rules};
use crate::table::SkyTable;

use rayon::prelude::*;
use serde::Serialize;
use skysvd_runtime::aerial::{
    xyz_to_rgb_transmittance, AerialAxes, AerialModel, RowGeometry, TransmittanceAxes,
    TransmittanceModel,
};
use skysvd_runtime::conditions::ConditionGrid;

/// Default budget of the aerial perspective's share of a model file, bytes (issue #11: ≤ 1 MB).
pub const AERIAL_MODEL_BYTES: usize = 1_000_000;

/// How to compress the aerial perspective.
#[derive(Debug, Clone, Copy)]
pub struct AerialSettings {
    /// Exactly this many terms (else the most that fit `max_bytes`, up to `max_terms`).
    pub terms: Option<usize>,
    pub max_terms: usize,
    /// Largest size of the aerial blocks, bytes.
    pub max_bytes: usize,
}

impl Default for AerialSettings {
    fn default() -> Self {
        AerialSettings {
            terms: None,
            max_terms: 64,
            max_bytes: AERIAL_MODEL_BYTES,
        }
    }
}

/// What the aerial compression made.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct AerialReport {
    pub terms: usize,
    pub bytes: usize,
    /// In-scatter f · L_sky of the model against the table at the grid, every sky at its own
    /// adaptive exposure, 8-bit codes.
    pub grid_max_code_error: f64,
    pub grid_p999_code_error: f64,
}

/// The sky's radiance times its row's adaptive exposure (`adaptive`, the table's rows') at
/// every aerial direction, in XYZ (the fraction's channels): `[row][elevation][azimuth][channel]`.
fn exposed_sky(table: &SkyTable, axes: &AerialAxes, adaptive: &[f64]) -> Vec<f32> {
    let a = &table.axes;
    let dirs = axes.directions(a);
    let per_row = axes.elevation_count * axes.azimuth_count * 3;
    let mut out = vec![0.0f32; a.rows() * per_row];
    out.par_chunks_mut(per_row)
        .enumerate()
        .for_each(|(row, dst)| {
            let (ai, si) = (row / a.sun_elevation_count, row % a.sun_elevation_count);
            let h = a.altitude_m(ai);
            let map = SkyMap::new(
                *a,
                table.top_radius_m,
                h,
                a.sun_elevation_rad(si),
                table.sky_map(ai, si).to_vec(),
            );
            let k = adaptive[row] as f32;
            for j in 0..axes.elevation_count {
                for i in 0..axes.azimuth_count {
                    let l = map.radiance(dirs.azimuth_rad(i), dirs.elevation_rad(j, h));
                    let xyz = linear_srgb_to_xyz(l.map(f64::from));
                    let at = (j * axes.azimuth_count + i) * 3;
                    for c in 0..3 {
                        dst[at + c] = k * xyz[c] as f32;
                    }
                }
            }
        });
    out
}

/// Column weights w_c = RMS over rows of the exposed sky's gamma value (L_sky · k_row)^(1/2.4)
/// at the column's direction and channel, floored at (10⁻³)^(1/2.4) of the largest (10⁻³ of it
/// in radiance: a direction no sky lights still keeps its terms finite, and w_c^−2.4 within f16).
fn column_weights(exposed: &[f32], axes: &AerialAxes, rows: usize) -> Vec<f64> {
    let per_row = exposed.len() / rows;
    let mut sq = vec![0.0f64; per_row];
    for row in exposed.chunks_exact(per_row) {
        for (s, v) in sq.iter_mut().zip(row) {
            *s += root_2_4(*v as f64).powi(2);
        }
    }
    let rms: Vec<f64> = sq.iter().map(|s| (s / rows as f64).sqrt()).collect();
    let floor =
        1e-3f64.powf(1.0 / GAMMA as f64) * rms.iter().fold(0f64, |m, v| m.max(*v)).max(1e-30);
    // Expand over the nodes: columns are [elevation][azimuth][node][channel].
    let nodes = axes.stored_nodes();
    let mut w = Vec::with_capacity(axes.columns());
    for d in rms.chunks_exact(3) {
        for _ in 0..nodes {
            w.extend(d.iter().map(|v| v.max(floor)));
        }
    }
    w
}

/// The aerial model of the first `terms` terms of a fuller one.
pub fn truncated_aerial(model: &AerialModel, terms: usize) -> AerialModel {
    let (s, t, quantisers) =
        truncated_factors(&model.s, &model.t, &model.quantisers, model.terms, terms);
    // (Field by field: `..model.clone()` would copy the full factors only to drop them.)
    AerialModel {
        axes: model.axes,
        terms: terms.clamp(1, model.terms),
        s,
        t,
        quantisers,
        column_scale: model.column_scale.clone(),
        transform: model.transform,
        transmittance: model.transmittance.clone(),
        sky_sh: model.sky_sh.clone(),
    }
}

/// Bytes the aerial blocks take in a file (of a family with `grid`), their coded chunks'
/// lists and the `aerial` header included.
pub fn aerial_bytes(
    model: &AerialModel,
    sky: &crate::axes::TableAxes,
    grid: &ConditionGrid,
    p: Precision,
    codec: Codec,
) -> usize {
    aerial_bytes_by_terms(model, sky, grid, p, codec)(model.terms)
}

/// [`aerial_bytes`] of `model` cut to each term count l in 1..=`model.terms`, from one coding
/// of its blocks: a coded factor block holds one chunk per term, each its own bytes, so at l
/// terms it stores its first chunks (a block stored as it is: its bytes in proportion).
fn aerial_bytes_by_terms<'a>(
    model: &'a AerialModel,
    sky: &crate::axes::TableAxes,
    grid: &ConditionGrid,
    p: Precision,
    codec: Codec,
) -> impl Fn(usize) -> usize + 'a {
    // A block's bytes: its data 16-byte aligned, and its chunk list in the header if coded.
    let block_bytes = |sizes: &[usize], coded: bool| {
        let list = sizes.iter().map(|n| n.to_string().len() + 1).sum::<usize>()
            + crate::compress::CODEC_HEADER_BYTES;
        sizes.iter().sum::<usize>().div_ceil(16) * 16 + if coded { list } else { 0 }
    };
    let lead = p.float_terms(model.terms);
    let (mut fixed, mut factors) = (0, vec![]);
    for b in model.blocks(sky, grid, p, codec) {
        let sizes = b.stored_sizes();
        // The terms the block holds: the float ones, or the 8-bit ones (with their codes).
        let floats = match b.name.as_str() {
            "aerial_s" | "aerial_t" => true,
            "aerial_s_q8" | "aerial_t_q8" | "aerial_q8_codes" => false,
            _ => {
                fixed += block_bytes(&sizes, b.coding.is_some());
                continue;
            }
        };
        factors.push((sizes, b.coding.is_some(), floats));
    }
    move |l: usize| {
        let f = p.float_terms(l);
        let terms = factors.iter().map(|(sizes, coded, floats)| {
            let (held, kept) = if *floats {
                (lead, f)
            } else {
                (model.terms - lead, l - f)
            };
            match (kept, coded) {
                (0, _) => 0,
                (_, true) => block_bytes(&sizes[..kept], true),
                (_, false) => block_bytes(&[sizes[0] / held * kept], false),
            }
        });
        let mut header = model.header(p);
        header["terms"] = l.into();
        header["float_terms"] = f.into();
        fixed + terms.sum::<usize>() + serde_json::to_string(&header).map_or(0, |s| s.len())
    }
}

/// The sky's order-2 SH with the sun at bearing 0, per row of the table:
/// `[altitude][sun][coefficient][channel]`.
fn sky_sh(table: &SkyTable) -> Vec<f32> {
    let a = &table.axes;
    // SkyMap::sh9's quadrature, weighed once per altitude (it depends on the altitude's
    // elevation rows and space cut, not on the sun).
    let weights: Vec<_> = (0..a.altitude_count)
        .into_par_iter()
        .map(|ai| {
            let map = SkyMap::new(*a, table.top_radius_m, a.altitude_m(ai), 0.0, vec![]);
            map.sh9_weights(0.0)
        })
        .collect();
    (0..a.rows())
        .into_par_iter()
        .flat_map_iter(|row| {
            let (ai, si) = (row / a.sun_elevation_count, row % a.sun_elevation_count);
            weights[ai]
                .apply(table.sky_map(ai, si))
                .into_iter()
                .flatten()
        })
        .collect()
}

/// The transmittance grid of `axes` over the sky's altitude range: at each altitude h, row j
/// (μ_j = [`TransmittanceAxes::row_mu`]) and node q the segment [0, d_q] of the view ray,
/// d_q = x_q D_j (D_j the row's ray length), gives per CIE XYZ channel k
/// T_k = Σ_λ w_k E T / Σ_λ w_k E with T(λ) = exp(−Σ_i β_i^e(λ) C_i), C_i the segment's column
/// of constituent i (m; the same quadrature as the reference path's
/// `Scratch::segment_transmittance`), w_k the CIE weights and E the solar spectrum;
/// τ_k = ln(1 / T_k), T_k clamped to [10⁻⁶, 1], made non-decreasing along the nodes and
/// rounded to the model's precision. A = [`xyz_to_rgb_transmittance`] of E's XYZ.
pub fn transmittance_grid(
    medium: &Medium,
    sky: &TableAxes,
    axes: TransmittanceAxes,
    p: Precision,
) -> TransmittanceModel {
    let m = medium;
    let points = m.config.sampling.ray_points_per_panel;
    let rules = Rules::new(points);
    let altitudes = axes.altitudes(sky);
    let (nd, stored) = (axes.distance_count, axes.stored_nodes());
    let slab = axes.row_count * stored * 3;
    let weights = &m.colour.xyz_weights;
    let mut depth = vec![0.0f32; axes.altitude_count * slab];
    depth.par_chunks_mut(slab).enumerate().for_each_init(
        RaySamples::default,
        |samples, (ia, out)| {
            let h = altitudes.altitude_m(ia);
            let g = RowGeometry::new(m.bottom_radius_m, m.top_radius_m, h);
            for (j, row) in out.chunks_exact_mut(stored * 3).enumerate() {
                let mu = axes.row_mu(j, &g);
                let (length, _) = view_ray_length_m(m.bottom_radius_m, m.top_radius_m, g.r, mu);
                let mut previous = [0.0f32; 3];
                for (q, tau) in (1..nd).zip(row.chunks_exact_mut(3)) {
                    let d = axes.node_fraction(axes.meets_ground(j), q) * length;
                    samples.fill(m, &rules, g.r, mu, d, &[], points);
                    let t: Vec<f64> = (0..m.wavelength_count())
                        .map(|l| (-m.optical_depth(&samples.total_columns_m, l)).exp())
                        .collect();
                    let tk =
                        crate::spectrum::channel_transmittance(weights, &m.solar_irradiance, &t);
                    for c in 0..3 {
                        // ln(1 / T) rather than −ln T: +0 (not −0) for a clear segment.
                        let v = (tk[c].clamp(1e-6, 1.0).recip().ln() as f32).max(previous[c]);
                        tau[c] = p.round(v).max(previous[c]);
                    }
                    previous.copy_from_slice(tau);
                }
            }
        },
    );
    let sun_xyz = [0, 1, 2].map(|k| {
        weights[k]
            .iter()
            .zip(&m.solar_irradiance)
            .map(|(w, e)| w * e)
            .sum::<f64>()
    });
    TransmittanceModel {
        axes,
        xyz_to_rgb: xyz_to_rgb_transmittance(sun_xyz),
        depth,
    }
}

/// Compresses the aerial perspective of a table, or of a family's shards (`grid` their
/// conditions, the shards in its order: one SVD over all their rows, so they share t_k), for a
/// model of precision `p`; `None` if the tables have none. `exposures` are the tables' rows'
/// (`eval::exposures`, shard after shard).
pub fn compress_aerial(
    shards: &[SkyTable],
    grid: &ConditionGrid,
    exposures: &Exposures,
    p: Precision,
    codec: Codec,
    settings: &AerialSettings,
    progress: &dyn crate::progress::Progress,
) -> Result<Option<(AerialModel, AerialReport)>> {
    let table = &shards[0];
    let Some(ap) = &table.aerial else {
        return Ok(None);
    };
    let a = &table.axes;
    let per_shard = a.rows();
    let (rows, cols) = (per_shard * shards.len(), ap.axes.columns());
    crate::budget::check(
        &format!("compressing an aerial perspective of {rows} x {cols} entries"),
        // The f64 matrix, the range finder's copies and the f32 factors.
        rows as f64 * cols as f64 * 16.0,
    )?;
    progress.phase("aerial perspective", 4);
    // Each shard's transmittance from its own atmosphere, one grid after another.
    let mut transmittance: Option<TransmittanceModel> = None;
    for shard in shards {
        let t = transmittance_grid(
            &Medium::new(shard.atmosphere()?)?,
            a,
            TransmittanceAxes::earth(),
            p,
        );
        match &mut transmittance {
            None => transmittance = Some(t),
            Some(all) => all.depth.extend(t.depth),
        }
    }
    let transmittance = transmittance.expect("at least one shard");
    progress.advance(1);
    let exposed: Vec<f32> = shards
        .iter()
        .enumerate()
        .flat_map(|(k, shard)| {
            let adaptive = &exposures.adaptive[k * per_shard..(k + 1) * per_shard];
            exposed_sky(shard, &ap.axes, adaptive)
        })
        .collect();
    let w = column_weights(&exposed, &ap.axes, rows);
    // G = f^(1/2.4) times the column weights (the shards' rows in order).
    let fractions: Vec<&[f32]> = shards
        .iter()
        .flat_map(|shard| {
            let f = &shard
                .aerial
                .as_ref()
                .expect("a family's shards all have one")
                .fraction;
            f.chunks_exact(cols)
        })
        .collect();
    // (f32, and the f32 root in a loop that vectorises: the matrix is 189 M entries for the
    // default grid; the f64 root took 1.5 s of the phase's 5.6.)
    let w32: Vec<f32> = w.iter().map(|v| *v as f32).collect();
    let matrix_t = crate::compress::par_transposed(rows, cols, |r, out| {
        for ((o, f), w) in out.iter_mut().zip(fractions[r]).zip(&w32) {
            *o = root_2_4_f32(*f) * w;
        }
    });
    let max_terms = settings
        .terms
        .unwrap_or(settings.max_terms)
        .clamp(1, rows.min(cols));
    let sky_sh = AerialModel::round_sky_sh(p, &shards.iter().flat_map(sky_sh).collect::<Vec<_>>());
    let too_small = || {
        Error::invalid(
            "aerial max bytes",
            format!(
                "{} bytes cannot hold even a 1-term aerial perspective",
                settings.max_bytes
            ),
        )
    };
    // Stored as they are, the terms that fit the budget follow from the shapes alone (zero
    // factors of the same shapes), so the SVD computes only those (the range finder's cost
    // grows with them); coded, their bytes follow from the factors: the SVD computes the most
    // terms, and those that fit are kept below.
    let coded = codec.for_precision(p) == Codec::Deflate;
    let terms = match settings.terms {
        Some(l) => l.min(max_terms),
        None if coded => max_terms,
        None => {
            let shapes = AerialModel {
                axes: ap.axes,
                terms: max_terms,
                s: vec![0.0; rows * max_terms],
                t: vec![0.0; max_terms * cols],
                quantisers: vec![
                    crate::model::TermQuantisers {
                        s: crate::model::Quantiser {
                            offset: 0.0,
                            step: 1.0
                        },
                        t: crate::model::Quantiser {
                            offset: 0.0,
                            step: 1.0
                        },
                    };
                    max_terms - p.float_terms(max_terms)
                ],
                column_scale: vec![1.0; cols],
                transform: Transform::Gamma,
                transmittance: transmittance.clone(),
                sky_sh: sky_sh.clone(),
            };
            let bytes_at = aerial_bytes_by_terms(&shapes, a, grid, p, codec);
            (1..=max_terms)
                .take_while(|&l| bytes_at(l) <= settings.max_bytes)
                .last()
                .ok_or_else(too_small)?
        }
    };
    // One power iteration: at three the default model's in-scatter was within 0.2 codes of
    // this (grid max 62.1 vs 62.3, p99.9 7.36 both; off-grid 25.4 / 8.56 vs 25.3 / 8.45), for
    // four more products of the 4096 × 23 040 matrix.
    let factors = randomized_svd(matrix_t.transpose(), terms, 16, 1)?;
    drop(matrix_t);
    progress.advance(1);
    let k = factors.singular_values.len();
    // t ~ O(1) and s within f16's range, as for the sky.
    let balance = (cols as f64).sqrt();
    let mut s: Vec<f32> = (0..rows * k)
        .map(|i| (factors.s[(i / k, i % k)] / balance) as f32)
        .collect();
    let mut t: Vec<f32> = (0..k * cols)
        .map(|i| (factors.t[(i / cols, i % cols)] * balance) as f32)
        .collect();
    let quantisers = p.round_factors(&mut s, &mut t, k);
    let full = AerialModel {
        axes: ap.axes,
        terms: k,
        s,
        t,
        quantisers,
        column_scale: w
            .iter()
            .map(|v| p.round(v.powf(-GAMMA as f64) as f32))
            .collect(),
        transform: Transform::Gamma,
        transmittance,
        sky_sh,
    };
    progress.advance(1);
    // The most terms whose blocks fit (coded, fewer than were factored).
    let bytes_at = aerial_bytes_by_terms(&full, a, grid, p, codec);
    let terms = match settings.terms {
        None => (1..=full.terms)
            .take_while(|&l| bytes_at(l) <= settings.max_bytes)
            .last()
            .ok_or_else(too_small)?,
        Some(_) => full.terms,
    };
    let bytes = bytes_at(terms);
    drop(bytes_at);
    let model = truncated_aerial(&full, terms);
    drop(full);
    let (grid_max, grid_p999) = grid_errors(shards, &model, &exposed);
    progress.advance(1);
    Ok(Some((
        model,
        AerialReport {
            terms,
            bytes,
            grid_max_code_error: grid_max,
            grid_p999_code_error: grid_p999,
        },
    )))
}

/// The model's in-scatter f · L_sky against the table's at every grid entry (each row's own
/// reconstruction, the runtime's rules applied), per XYZ channel in adaptive-exposure codes
/// (the XYZ error bounds what linear sRGB shows, up to the matrix's gain): (max, 99.9th
/// percentile).
fn grid_errors(shards: &[SkyTable], model: &AerialModel, exposed: &[f32]) -> (f64, f64) {
    use crate::curve::{count_errors, fold_copies, histogram_copies, histogram_p999, max_of};
    let per_shard = shards[0].axes.rows();
    let x = &model.axes;
    let (nd, stored, cols) = (x.distance_count, x.stored_nodes(), x.columns());
    let per_row = x.elevation_count * x.azimuth_count * 3;
    let codes = SrgbCodes::new();
    // Per job: the histogram, the worst error, and the scratch (the blended factors, the
    // model's fraction volume, a row's errors and their bins).
    let start = || {
        let scratch = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        (histogram_copies(), 0f32, scratch)
    };
    let (mut histogram, worst, _) = (0..per_shard * shards.len())
        .into_par_iter()
        .fold(start, |(mut hist, worst, mut s), row| {
            let (scratch, volume, errors, bins) = &mut s;
            model.fraction_into(&[(row, 1.0)], None, scratch, volume);
            let (shard, own) = (row / per_shard, row % per_shard);
            let truth = &shards[shard].aerial.as_ref().expect("checked").fraction;
            let truth = &truth[own * cols..(own + 1) * cols];
            let light = &exposed[row * per_row..(row + 1) * per_row];
            errors.clear();
            for (d, l) in light.chunks_exact(3).enumerate() {
                let want = truth[d * stored * 3..(d + 1) * stored * 3].chunks_exact(3);
                // (Node 0, the eye, is not stored.)
                let got = volume[(d * nd + 1) * 3..(d + 1) * nd * 3].chunks_exact(3);
                for (w, g) in want.zip(got) {
                    errors.extend(
                        (0..3).map(|c| (codes.code(w[c] * l[c]) - codes.code(g[c] * l[c])).abs()),
                    );
                }
            }
            count_errors(errors, bins, &mut hist);
            (hist, worst.max(max_of(errors)), s)
        })
        .reduce(start, |(mut h, w, s), (h2, w2, _)| {
            h.iter_mut().zip(&h2).for_each(|(a, b)| *a += b);
            (h, w.max(w2), s)
        });
    fold_copies(&mut histogram);
    let worst = worst as f64;
    (worst, histogram_p999(&histogram).min(worst))
}
