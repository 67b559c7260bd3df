//! The transmittance of a view segment on its own grid (docs/aerial-perspective.md,
//! "The transmittance"): optical depths τ_k = −ln T_k per CIE XYZ channel k over
//! (altitude, view row, distance node), no sun dependence, read with a monotone cubic between
//! the nodes; the linear-sRGB transmittance is T_rgb = clamp(A T_xyz, 0, 1).
//!
//! XYZ weights are never negative, so each T_k is a true average of exponentials: in (0, 1],
//! non-increasing with distance, and −ln T_k is well conditioned. The linear-sRGB channel
//! transmittance of the reference (the solar spectrum seen through the channel's weights, which
//! have negative lobes) is exactly linear in them: T_c = Σ_k A_ck T_k with
//! A_ck = M_ck E_k / Σ_j M_cj E_j (M the XYZ → linear-sRGB matrix, E_k the sun's XYZ at the top
//! of the atmosphere), so each row of A sums to 1.
//!
//! Rows, "ray-length-1.5" (the transmittance texture's parameterisation of Bruneton 2017 in
//! (r, μ)): with ρ = √(r² − R_b²), H = √(R_t² − R_b²), a row at f = j / (n − 1) has the ray
//! length d = d_max − x (d_max − d_min), x = |2f − 1|^1.5; rows f ≥ ½ miss the ground
//! (d_min = R_t − r, d_max = ρ + H: zenith to horizon), rows f < ½ meet it (d_min = r − R_b,
//! d_max = ρ: nadir to horizon).
//! Nodes, "power-1.5": node q of n at the fraction x_q of the row's ray, x_q = u^1.5 above the
//! horizon and 1 − (1 − u)^1.5 below it (dense where a ground ray meets dense air), u = q / (n − 1).

use super::axes::MAX_COUNT;
use super::cubic::{butland_slope, hermite, node_slopes_into};
use crate::axes::{cell, clamp_altitude, TableAxes};
use crate::error::{Error, Result};
use crate::geometry::view_ray_length_m;
use std::f64::consts::FRAC_PI_2;

/// The one row mapping a file may name.
pub const ROW_MAPPING: &str = "ray-length-1.5";
/// The one distance-node mapping a file may name.
pub const NODE_MAPPING: &str = "power-1.5";
/// The power of both mappings (measured: 1.5 beats 1, 2 and 2.5; docs/aerial-perspective.md).
const POWER: f64 = 1.5;
/// Largest optical depth a file may hold: e^−50 is far below any f32 display value.
pub const MAX_OPTICAL_DEPTH: f32 = 50.0;
/// Largest |A_ck| a file may hold, and how far a row of A may sum from 1.
const MAX_MATRIX_ENTRY: f64 = 16.0;
const ROW_SUM_TOLERANCE: f64 = 1e-6;

/// Counts of the transmittance grid (its altitudes use the sky's altitude mapping and range).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TransmittanceAxes {
    pub altitude_count: usize,
    /// View rows, even: rows below `row_count / 2` meet the ground.
    pub row_count: usize,
    /// Distance nodes along each row's ray, the eye and the ray's end included.
    pub distance_count: usize,
}

impl TransmittanceAxes {
    /// The default grid: 16 altitudes × 72 rows × 16 nodes (103 680 bytes of f16). 72 rows, not
    /// 64: the worst segments at 64 were mid-elevation sky rays (40–47°) whose segment ends in
    /// the ozone layer, 1.04× the tolerance (1 % or 0.002) in the red channel at 6144 segments;
    /// 72 rows 0.86×, 96 rows 0.79×; 32 altitudes or 24 nodes changed nothing
    /// (docs/aerial-perspective.md).
    pub fn earth() -> Self {
        TransmittanceAxes {
            altitude_count: 16,
            row_count: 72,
            distance_count: 16,
        }
    }

    /// Checks counts (user input and file headers).
    pub fn validate(&self) -> Result<()> {
        for (name, n) in [
            ("transmittance altitude count", self.altitude_count),
            ("transmittance row count", self.row_count),
            ("transmittance distance count", self.distance_count),
        ] {
            if !(2..=MAX_COUNT).contains(&n) {
                return Err(Error::invalid(
                    name,
                    format!("{n} is outside 2..={MAX_COUNT}"),
                ));
            }
        }
        if self.row_count % 2 != 0 {
            return Err(Error::invalid(
                "transmittance row count",
                format!(
                    "{} must be even (the horizon lies between the two middle rows)",
                    self.row_count
                ),
            ));
        }
        Ok(())
    }

    /// The sky's axes with this grid's altitude count ([`TableAxes::altitude_m`] and
    /// [`TableAxes::altitude_coord`] are the grid's altitudes).
    pub fn altitudes(&self, sky: &TableAxes) -> TableAxes {
        TableAxes {
            altitude_count: self.altitude_count,
            ..*sky
        }
    }

    /// Whether row `j` looks below the horizon (its ray ends on the ground).
    pub fn meets_ground(&self, j: usize) -> bool {
        j < self.row_count / 2
    }

    /// Stored nodes per row and channel: 1 … n − 1 (node 0, the eye, is τ = 0).
    pub fn stored_nodes(&self) -> usize {
        self.distance_count - 1
    }

    /// Shape of the stored optical depths: `[altitude][row][node 1..n−1][channel]`.
    pub fn shape(&self) -> [usize; 4] {
        [self.altitude_count, self.row_count, self.stored_nodes(), 3]
    }

    /// Fraction x_q of the row's ray at node q: u^1.5 (sky rows), 1 − (1 − u)^1.5 (ground
    /// rows), u = q / (n − 1).
    pub fn node_fraction(&self, ground: bool, q: usize) -> f64 {
        let u = q as f64 / (self.distance_count - 1) as f64;
        if ground {
            1.0 - (1.0 - u).powf(POWER)
        } else {
            u.powf(POWER)
        }
    }

    /// Fractional node coordinate of the fraction x of the row's ray (the inverse of
    /// [`Self::node_fraction`]; x clamped to [0, 1], NaN → 0).
    pub fn node_coord(&self, ground: bool, x: f64) -> f64 {
        let x = if x.is_nan() { 0.0 } else { x.clamp(0.0, 1.0) };
        let u = if ground {
            1.0 - (1.0 - x).powf(1.0 / POWER)
        } else {
            x.powf(1.0 / POWER)
        };
        u * (self.distance_count - 1) as f64
    }

    /// Direction cosine μ of row `j` seen from radius r (m): the row's ray length d on the
    /// ray-length mapping, then μ from the triangle (eye, planet centre, ray end):
    /// μ = (H² − ρ² − d²) / (2 r d) to the top, μ = −(ρ² + d²) / (2 r d) to the ground. A ground
    /// range under 1 m (the eye on the ground) falls back to angles, e = δ − (δ + π/2) x with δ
    /// the horizon's elevation.
    pub fn row_mu(&self, j: usize, g: &RowGeometry) -> f64 {
        let f = j as f64 / (self.row_count - 1) as f64;
        let ground = f < 0.5;
        let x = (2.0 * f - 1.0).abs().powf(POWER);
        let (d_min, d_max) = g.range(ground);
        if ground && d_max - d_min < 1.0 {
            return (g.horizon_rad - (g.horizon_rad + FRAC_PI_2) * x).sin();
        }
        let d = d_max - x * (d_max - d_min);
        if d <= 0.0 {
            return if ground { -1.0 } else { 1.0 };
        }
        let mu = if ground {
            -(g.rho * g.rho + d * d) / (2.0 * g.r * d)
        } else {
            (g.big_h * g.big_h - g.rho * g.rho - d * d) / (2.0 * g.r * d)
        };
        mu.clamp(-1.0, 1.0)
    }

    /// Fractional row coordinate of a view direction of cosine μ (the inverse of
    /// [`Self::row_mu`]): f = ½ ± ½ x^(1/1.5), x = (d_max − D) / (d_max − d_min) with D the ray's
    /// length, clamped to the grid.
    pub fn row_coord(&self, mu: f64, g: &RowGeometry) -> f64 {
        let (length, ground) = view_ray_length_m(g.bottom_m, g.top_m, g.r, mu);
        let (d_min, d_max) = g.range(ground);
        let x = if ground && d_max - d_min < 1.0 {
            (g.horizon_rad - mu.clamp(-1.0, 1.0).asin()) / (g.horizon_rad + FRAC_PI_2)
        } else {
            (d_max - length) / (d_max - d_min)
        };
        let s = 0.5 * x.clamp(0.0, 1.0).powf(1.0 / POWER);
        let f = if ground { 0.5 - s } else { 0.5 + s };
        f.clamp(0.0, 1.0) * (self.row_count - 1) as f64
    }
}

/// The viewpoint's geometry for the row mapping: radii (m), ρ = √(r² − R_b²) (distance to the
/// horizon), H = √(R_t² − R_b²) and the horizon's elevation (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowGeometry {
    pub bottom_m: f64,
    pub top_m: f64,
    pub r: f64,
    pub rho: f64,
    pub big_h: f64,
    pub horizon_rad: f64,
}

impl RowGeometry {
    pub fn new(bottom_m: f64, top_m: f64, altitude_m: f64) -> Self {
        let r = bottom_m + altitude_m.max(0.0);
        RowGeometry {
            bottom_m,
            top_m,
            r,
            rho: (r * r - bottom_m * bottom_m).max(0.0).sqrt(),
            big_h: (top_m * top_m - bottom_m * bottom_m).max(0.0).sqrt(),
            horizon_rad: -(bottom_m / r).min(1.0).acos(),
        }
    }

    /// (d_min, d_max) of the ray lengths of ground rows or sky rows.
    fn range(&self, ground: bool) -> (f64, f64) {
        if ground {
            (self.r - self.bottom_m, self.rho)
        } else {
            (self.top_m - self.r, self.rho + self.big_h)
        }
    }
}

/// A, the matrix of T_rgb = A T_xyz from the sun's XYZ at the top of the atmosphere,
/// A_ck = M_ck E_k / Σ_j M_cj E_j (rows sum to 1; M = XYZ → linear sRGB).
pub fn xyz_to_rgb_transmittance(sun_xyz: [f64; 3]) -> [[f64; 3]; 3] {
    crate::colour::XYZ_TO_LINEAR_SRGB.map(|m| {
        let weights = [0, 1, 2].map(|k| m[k] * sun_xyz[k]);
        let sum: f64 = weights.iter().sum();
        weights.map(|w| w / sum)
    })
}

/// The stored transmittance of a model.
#[derive(Debug, Clone, PartialEq)]
pub struct TransmittanceModel {
    pub axes: TransmittanceAxes,
    /// A of T_rgb = clamp(A T_xyz, 0, 1), rows.
    pub xyz_to_rgb: [[f64; 3]; 3],
    /// τ_k ≥ 0 per XYZ channel, `[condition][altitude][row][node 1..n−1][channel]` (one
    /// condition but in a model family), non-decreasing along the nodes.
    pub depth: Vec<f32>,
}

/// One frame's transmittance at a viewpoint: per row the optical depths at the viewpoint's
/// altitude, their monotone-cubic slopes and the row's ray length.
#[derive(Debug, Clone, Default)]
pub struct TransmittanceVolume {
    pub axes: Option<TransmittanceAxes>,
    pub xyz_to_rgb: [[f64; 3]; 3],
    pub geometry: Option<RowGeometry>,
    /// `[row][node 0..n−1][channel]`, τ ≥ 0, non-decreasing along the nodes, node 0 = 0.
    pub depth: Vec<f32>,
    /// `[row][node][channel]`: dτ/dx at the node (x the fraction of the row's ray).
    pub slope: Vec<f32>,
    /// Length of each row's view ray from the viewpoint, m.
    pub row_length_m: Vec<f64>,
}

/// T_rgb = clamp(A T_xyz, 0, 1).
fn rgb_of(a: &[[f64; 3]; 3], t_xyz: [f64; 3]) -> [f32; 3] {
    a.map(|row| {
        let v: f64 = (0..3).map(|k| row[k] * t_xyz[k]).sum();
        v.clamp(0.0, 1.0) as f32
    })
}

/// The fraction of each of a pixel's two rows' rays at which a segment of length d is read:
/// a ground row seen from a pixel that meets the ground at the same fraction d / D of the
/// pixel's ray (their ends aligned: the ground is where τ grows fastest), any other row at the
/// same physical distance d / D_row. d is at most the pixel's own ray length D.
pub(crate) fn row_fraction(
    ground_row: bool,
    ground_pixel: bool,
    d: f64,
    pixel_m: f64,
    row_m: f64,
) -> f64 {
    if ground_row && ground_pixel {
        if pixel_m > 0.0 {
            (d / pixel_m).min(1.0)
        } else {
            1.0
        }
    } else if row_m > 0.0 {
        (d / row_m).min(1.0)
    } else {
        1.0
    }
}

impl TransmittanceModel {
    /// Checks what a reader must refuse: the axes, the block's length, optical depths in
    /// 0..=[`MAX_OPTICAL_DEPTH`] and A finite, bounded, its rows summing to 1. The message says
    /// what is wrong.
    pub fn check(&self) -> std::result::Result<(), String> {
        self.axes.validate().map_err(|e| e.to_string())?;
        let len: usize = self.axes.shape().iter().product();
        if self.depth.is_empty() || self.depth.len() % len != 0 {
            return Err(format!(
                "aerial_transmittance_depth holds {} values, not a multiple of its shape {:?}'s {len}",
                self.depth.len(),
                self.axes.shape()
            ));
        }
        if let Some(i) = self
            .depth
            .iter()
            .position(|v| !(0.0..=MAX_OPTICAL_DEPTH).contains(v))
        {
            return Err(format!(
                "aerial_transmittance_depth entry {i} is {} (outside 0..={MAX_OPTICAL_DEPTH})",
                self.depth[i]
            ));
        }
        for (c, row) in self.xyz_to_rgb.iter().enumerate() {
            if row
                .iter()
                .any(|v| !v.is_finite() || v.abs() > MAX_MATRIX_ENTRY)
            {
                return Err(format!(
                    "aerial.transmittance.xyz_to_rgb row {c} {row:?} holds a value that is not finite or beyond ±{MAX_MATRIX_ENTRY}"
                ));
            }
            let sum: f64 = row.iter().sum();
            if (sum - 1.0).abs() > ROW_SUM_TOLERANCE {
                return Err(format!(
                    "aerial.transmittance.xyz_to_rgb row {c} sums to {sum}, not 1 (a clear segment must transmit everything)"
                ));
            }
        }
        Ok(())
    }

    /// τ at stored node `q` (1-based) of row `j`, channel `c`: linear in the altitude
    /// coordinate between slabs `ia` and `ia + 1` (weight `fa`), summed over a family's
    /// `conditions` (grid index, weight).
    fn blended(
        &self,
        conditions: &[(usize, f64)],
        ia: usize,
        fa: f64,
        j: usize,
        q: usize,
        c: usize,
    ) -> f32 {
        let a = &self.axes;
        let per_condition: usize = a.shape().iter().product();
        let at = |cond: usize, alt: usize| {
            self.depth[cond * per_condition
                + ((alt * a.row_count + j) * a.stored_nodes() + q - 1) * 3
                + c]
        };
        conditions
            .iter()
            .map(|&(k, w)| w as f32 * (at(k, ia) + fa as f32 * (at(k, ia + 1) - at(k, ia))))
            .sum()
    }

    /// Reconstructs one frame's volume into `v` (no allocation once sized): per row the stored
    /// nodes linear in the altitude coordinate at the viewpoint (clamped to the sky's axes) and
    /// over a family's `conditions`, node 0 = 0, clamped to [0, MAX_OPTICAL_DEPTH] with a
    /// running maximum along the nodes (τ never decreases with distance), their Fritsch–Butland
    /// slopes, and the rows' lengths.
    pub fn volume_into(
        &self,
        sky: &TableAxes,
        conditions: &[(usize, f64)],
        top_m: f64,
        altitude_m: f64,
        v: &mut TransmittanceVolume,
    ) {
        let a = self.axes;
        let bottom_m = sky.bottom_radius_m;
        let nd = a.distance_count;
        let h = clamp_altitude(sky, altitude_m);
        let (ia, fa) = cell(a.altitudes(sky).altitude_coord(h), a.altitude_count);
        let g = RowGeometry::new(bottom_m, top_m, h);
        v.depth.clear();
        v.depth.resize(a.row_count * nd * 3, 0.0);
        v.slope.clear();
        v.slope.resize(a.row_count * nd * 3, 0.0);
        v.row_length_m.clear();
        let mut x = vec![0.0f64; nd];
        for j in 0..a.row_count {
            let ground = a.meets_ground(j);
            for (q, xq) in x.iter_mut().enumerate() {
                *xq = a.node_fraction(ground, q);
            }
            for c in 0..3 {
                let mut running = 0.0f32;
                for q in 1..nd {
                    let blended = self.blended(conditions, ia, fa, j, q, c);
                    // NaN-safe: max/min return the number.
                    running = running.max(blended.min(MAX_OPTICAL_DEPTH));
                    v.depth[(j * nd + q) * 3 + c] = running;
                }
            }
            let row = j * nd * 3..(j + 1) * nd * 3;
            node_slopes_into(&x, &v.depth[row.clone()], &mut v.slope[row]);
            let mu = a.row_mu(j, &g);
            v.row_length_m
                .push(view_ray_length_m(bottom_m, top_m, g.r, mu).0);
        }
        v.axes = Some(a);
        v.xyz_to_rgb = self.xyz_to_rgb;
        v.geometry = Some(g);
    }

    /// The obviously-correct τ_xyz of a segment, straight from the stored grid with no volume:
    /// the distance clamped to the pixel's ray, the two rows around the pixel's row coordinate,
    /// each row's nodes blended over the two altitudes around the viewpoint, its cell found by
    /// scanning the nodes, the slopes from their definition, the Hermite cubic, the rows
    /// blended. [`TransmittanceVolume::depth_xyz`] is the fast path; the tests compare them.
    pub fn reference_depth_xyz(
        &self,
        sky: &TableAxes,
        conditions: &[(usize, f64)],
        top_m: f64,
        altitude_m: f64,
        elevation_rad: f64,
        distance_m: f64,
    ) -> [f64; 3] {
        let a = self.axes;
        let bottom_m = sky.bottom_radius_m;
        let h = clamp_altitude(sky, altitude_m);
        let g = RowGeometry::new(bottom_m, top_m, h);
        let mu = elevation_rad.sin();
        let (pixel_m, ground_pixel) = view_ray_length_m(bottom_m, top_m, g.r, mu);
        let d = segment_length_m(distance_m, pixel_m);
        let mut out = [0.0; 3];
        if d <= 0.0 {
            return out;
        }
        let (ia, fa) = cell(a.altitudes(sky).altitude_coord(h), a.altitude_count);
        let (j, fj) = cell(a.row_coord(mu, &g), a.row_count);
        for (row, wr) in [(j, 1.0 - fj), (j + 1, fj)] {
            let ground = a.meets_ground(row);
            let row_m = view_ray_length_m(bottom_m, top_m, g.r, a.row_mu(row, &g)).0;
            let x = row_fraction(ground, ground_pixel, d, pixel_m, row_m);
            let nodes: Vec<f64> = (0..a.distance_count)
                .map(|q| a.node_fraction(ground, q))
                .collect();
            let k = (1..a.distance_count)
                .find(|q| nodes[*q] >= x)
                .unwrap_or(a.distance_count - 1)
                - 1;
            for (c, o) in out.iter_mut().enumerate() {
                let mut tau = vec![0.0f64];
                for q in 1..a.distance_count {
                    let blended = self.blended(conditions, ia, fa, row, q, c);
                    let previous = *tau.last().unwrap() as f32;
                    tau.push(previous.max(blended.min(MAX_OPTICAL_DEPTH)) as f64);
                }
                let slope = |q: usize| butland_slope(&nodes, &tau, q) as f32 as f64;
                let width = nodes[k + 1] - nodes[k];
                let t = ((x - nodes[k]) / width).clamp(0.0, 1.0);
                *o += wr * hermite(tau[k], tau[k + 1], slope(k), slope(k + 1), width, t);
            }
        }
        out
    }
}

/// The length of a segment of `distance_m` along a ray of `ray_m`: the distance clamped to the
/// ray (a longer segment is the whole ray); NaN or ≤ 0 is 0 (f64::min would give NaN the ray's
/// length).
fn segment_length_m(distance_m: f64, ray_m: f64) -> f64 {
    if distance_m > 0.0 {
        distance_m.min(ray_m)
    } else {
        0.0
    }
}

impl TransmittanceVolume {
    /// τ_k per XYZ channel of the first `distance_m` of the view ray at `elevation_rad`: the
    /// distance clamped to the pixel's own ray length D (a longer segment is the whole ray),
    /// linear over the two rows around the pixel's row coordinate, each read at its
    /// [`row_fraction`] with the monotone cubic between its two nodes. Distance NaN or ≤ 0 → 0;
    /// an empty volume → 0.
    pub fn depth_xyz(&self, elevation_rad: f64, distance_m: f64) -> [f64; 3] {
        let (Some(a), Some(g)) = (self.axes, self.geometry) else {
            return [0.0; 3];
        };
        let mu = elevation_rad.sin();
        let (pixel_m, ground_pixel) = view_ray_length_m(g.bottom_m, g.top_m, g.r, mu);
        let d = segment_length_m(distance_m, pixel_m);
        let mut out = [0.0; 3];
        if d <= 0.0 {
            return out;
        }
        let nd = a.distance_count;
        let (j, fj) = cell(a.row_coord(mu, &g), a.row_count);
        for (row, wr) in [(j, 1.0 - fj), (j + 1, fj)] {
            let ground = a.meets_ground(row);
            let x = row_fraction(ground, ground_pixel, d, pixel_m, self.row_length_m[row]);
            let (k, _) = cell(a.node_coord(ground, x), nd);
            let (x0, x1) = (a.node_fraction(ground, k), a.node_fraction(ground, k + 1));
            let t = ((x - x0) / (x1 - x0)).clamp(0.0, 1.0);
            for (c, o) in out.iter_mut().enumerate() {
                let (i0, i1) = ((row * nd + k) * 3 + c, (row * nd + k + 1) * 3 + c);
                *o += wr
                    * hermite(
                        self.depth[i0] as f64,
                        self.depth[i1] as f64,
                        self.slope[i0] as f64,
                        self.slope[i1] as f64,
                        x1 - x0,
                        t,
                    );
            }
        }
        out
    }

    /// Transmittance per XYZ channel, T_k = exp(−τ_k) ∈ (0, 1], non-increasing with distance;
    /// exactly 1 at d = 0.
    pub fn transmittance_xyz(&self, elevation_rad: f64, distance_m: f64) -> [f64; 3] {
        self.depth_xyz(elevation_rad, distance_m)
            .map(|t| (-t).exp())
    }

    /// Transmittance per linear-sRGB channel, T_rgb = clamp(A T_xyz, 0, 1); exactly 1 where
    /// the segment is empty (d ≤ 0 or NaN, a zero-length ray, an empty volume). Non-increasing
    /// with distance only as the reference is: A has negative entries, and where T ≈ 0 a
    /// channel may rise by ≲ 10⁻⁴ as the reference's does (docs/aerial-perspective.md).
    pub fn transmittance(&self, elevation_rad: f64, distance_m: f64) -> [f32; 3] {
        let tau = self.depth_xyz(elevation_rad, distance_m);
        if tau == [0.0; 3] {
            return [1.0; 3];
        }
        rgb_of(&self.xyz_to_rgb, tau.map(|t| (-t).exp()))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) fn sky_axes() -> TableAxes {
        TableAxes {
            altitude_count: 4,
            altitude_min_m: 0.0,
            altitude_max_m: 20e3,
            sun_elevation_count: 5,
            sun_elevation_min_rad: -0.2,
            sun_elevation_max_rad: FRAC_PI_2,
            azimuth_count: 8,
            elevation_count: 8,
            bottom_radius_m: 6360e3,
        }
    }
    const BOTTOM_M: f64 = 6360e3;
    const TOP_M: f64 = 6460e3;

    /// A grid of arbitrary optical depths (not monotone, some beyond the clamp): the runtime's
    /// rules, not the data, must give the limits.
    pub(crate) fn synthetic() -> TransmittanceModel {
        let axes = TransmittanceAxes {
            altitude_count: 3,
            row_count: 8,
            distance_count: 6,
        };
        let mut x = 0.41f32;
        let depth = (0..axes.shape().iter().product::<usize>())
            .map(|_| {
                x = (x * 7.31 + 0.17).fract();
                60.0 * x * x * x
            })
            .collect();
        TransmittanceModel {
            axes,
            xyz_to_rgb: xyz_to_rgb_transmittance([0.93, 1.0, 1.07]),
            depth,
        }
    }

    #[test]
    fn rows_and_nodes_invert_and_rows_below_the_middle_meet_the_ground() {
        let a = TransmittanceAxes::earth();
        a.validate().unwrap();
        for ground in [false, true] {
            for q in 0..a.distance_count {
                let x = a.node_fraction(ground, q);
                assert!((a.node_coord(ground, x) - q as f64).abs() < 1e-9);
            }
            assert_eq!(a.node_fraction(ground, 0), 0.0);
            assert_eq!(a.node_fraction(ground, a.distance_count - 1), 1.0);
            assert_eq!(a.node_coord(ground, f64::NAN), 0.0);
        }
        for h in [0.0, 0.5, 50.0, 2000.0, 20e3] {
            let g = RowGeometry::new(BOTTOM_M, TOP_M, h);
            let mut last_mu = -2.0;
            for j in 0..a.row_count {
                let mu = a.row_mu(j, &g);
                assert!(mu > last_mu, "h {h} row {j}: rows ascend");
                last_mu = mu;
                let (_, ground) = view_ray_length_m(BOTTOM_M, TOP_M, g.r, mu);
                assert_eq!(ground, a.meets_ground(j), "h {h} row {j}");
                let back = a.row_coord(mu, &g);
                // Near the horizon, centimetres above the ground, the inversion is
                // ill-conditioned in f64 (the coordinate's slope in mu grows without bound as
                // the ground range shrinks): 4.1e-5 of a row at 0.5 m, row 35 of 72; 1e-4 of a
                // row moves an interpolation weight by as much, far below the tolerance of T.
                assert!((back - j as f64).abs() < 1e-4, "h {h} row {j}: {back}");
            }
        }
        for bad in [
            TransmittanceAxes { row_count: 63, ..a },
            TransmittanceAxes {
                distance_count: 1,
                ..a
            },
            TransmittanceAxes {
                altitude_count: 1 << 20,
                ..a
            },
        ] {
            assert!(bad.validate().is_err());
        }
    }

    #[test]
    fn the_matrix_turns_xyz_into_the_channels_and_a_clear_segment_into_one() {
        let a = xyz_to_rgb_transmittance([0.9, 1.0, 1.1]);
        for row in &a {
            assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
        // T_c = Σ_k M_ck E_k T_k / Σ_k M_ck E_k for any T_xyz.
        let (e, t) = ([0.9, 1.0, 1.1], [0.3, 0.5, 0.7]);
        for (c, m) in crate::colour::XYZ_TO_LINEAR_SRGB.iter().enumerate() {
            let want = (0..3).map(|k| m[k] * e[k] * t[k]).sum::<f64>()
                / (0..3).map(|k| m[k] * e[k]).sum::<f64>();
            let got: f64 = (0..3).map(|k| a[c][k] * t[k]).sum();
            assert!((got - want).abs() < 1e-12);
        }
    }

    #[test]
    fn the_fast_path_matches_the_reference() {
        let (sky, model) = (sky_axes(), synthetic());
        let mut v = TransmittanceVolume::default();
        let mut x = 0.17f64;
        let mut next = move || {
            x = (x * 9.13 + 0.29).fract();
            x
        };
        let mut worst = 0f64;
        for _ in 0..40 {
            let h = 20e3 * next() * next();
            model.volume_into(&sky, &[(0, 1.0)], TOP_M, h, &mut v);
            for _ in 0..200 {
                let el = (2.0 * next() - 1.0).asin() * if next() < 0.3 { 0.05 } else { 1.0 };
                let (length, _) = view_ray_length_m(BOTTOM_M, TOP_M, BOTTOM_M + h, el.sin());
                let d = length * 1.3 * next().powi(2);
                let fast = v.depth_xyz(el, d);
                let slow = model.reference_depth_xyz(&sky, &[(0, 1.0)], TOP_M, h, el, d);
                for c in 0..3 {
                    worst = worst.max((fast[c] - slow[c]).abs() / (1.0 + slow[c]));
                }
            }
        }
        assert!(worst < 1e-6, "worst {worst}");
    }

    #[test]
    fn limits_hold_by_construction() {
        let (sky, model) = (sky_axes(), synthetic());
        let mut v = TransmittanceVolume::default();
        for h in [0.0, 0.3, 1500.0, 12e3, 20e3, f64::NAN, 1e9] {
            model.volume_into(&sky, &[(0, 1.0)], TOP_M, h, &mut v);
            let r = v.geometry.unwrap().r;
            for el in [-1.5, -0.2, -0.01, -1e-4, 0.0, 0.003, 0.3, 1.57, f64::NAN] {
                assert_eq!(v.transmittance(el, 0.0), [1.0; 3]);
                assert_eq!(v.transmittance(el, -5.0), [1.0; 3]);
                assert_eq!(v.transmittance(el, f64::NAN), [1.0; 3]);
                let (length, _) = view_ray_length_m(BOTTOM_M, TOP_M, r, el.sin());
                let mut last = [1.0f64; 3];
                for k in 0..300 {
                    let d = 1.0 * 1.06f64.powi(k);
                    let t = v.transmittance_xyz(el, d);
                    let rgb = v.transmittance(el, d);
                    for c in 0..3 {
                        // Non-increasing by construction, to the cubic's f64 rounding.
                        assert!(
                            t[c] > 0.0 && t[c] <= last[c] * (1.0 + 1e-12),
                            "h {h} el {el} d {d}: {t:?} after {last:?}"
                        );
                        assert!((0.0..=1.0).contains(&rgb[c]));
                    }
                    last = t;
                }
                // The whole ray: a longer segment is the same.
                if !el.is_nan() {
                    assert_eq!(
                        v.transmittance_xyz(el, 2.0 * length + 1.0),
                        v.transmittance_xyz(el, length)
                    );
                }
            }
        }
        let empty = TransmittanceVolume::default();
        assert_eq!(empty.transmittance(0.1, 1e4), [1.0; 3]);
    }

    #[test]
    fn bad_grids_are_refused() {
        let good = synthetic();
        let clamped = TransmittanceModel {
            depth: good
                .depth
                .iter()
                .map(|v| v.min(MAX_OPTICAL_DEPTH))
                .collect(),
            ..good.clone()
        };
        clamped.check().unwrap();
        let mut cases = vec![];
        for v in [-1.0, 51.0, f32::NAN] {
            let mut m = clamped.clone();
            m.depth[7] = v;
            cases.push((m, "entry 7"));
        }
        let mut short = clamped.clone();
        short.depth.pop();
        cases.push((short, "not a multiple of its shape"));
        let mut unbalanced = clamped.clone();
        unbalanced.xyz_to_rgb[1][0] += 0.01;
        cases.push((unbalanced, "sums to"));
        let mut infinite = clamped.clone();
        infinite.xyz_to_rgb[2][2] = f64::INFINITY;
        cases.push((infinite, "not finite"));
        let mut odd = clamped;
        odd.axes.row_count = 7;
        cases.push((odd, "even"));
        for (m, why) in cases {
            let e = m.check().unwrap_err();
            assert!(e.contains(why), "{e}");
        }
    }
}
