//! The aerial perspective as a model file stores it, and its reconstruction per frame.
//!
//! Stored: the fraction f_c(h, φ_sun, θ, e, d_j) = L_in,c(0..d_j) / L_c(whole ray) of the sky's
//! radiance that the first d_j metres of the view ray scatter toward the eye, per CIE XYZ
//! channel c (X, Y, Z of a physical spectrum are never negative, so each partial sum grows
//! monotonically to the whole; linear-sRGB channels can be negative in a red sunset, where
//! their ratios are ill-conditioned), factored like the sky,
//! f ≈ column_scale · g(Σ_k s'_k(h, φ_sun) t'_k(θ, e, j, c)) with g the sky's transform (gamma
//! since the fraction's codes are what a display shows; linear in files written before it),
//! its own terms, the sky's rows;
//! the transmittance on its own grid (`super::transmittance`: optical depths per XYZ channel,
//! no sun dependence); and the sky's order-2 SH per row, for the sky light on a surface at its
//! own altitude.

use super::axes::{AerialAxes, DISTANCE_MAPPING};
use super::cubic::{butland_slope, hermite, node_slopes_into};
use super::transmittance::{
    row_fraction, TransmittanceAxes, TransmittanceModel, TransmittanceVolume, NODE_MAPPING,
    ROW_MAPPING,
};
use crate::axes::{cell, clamp_altitude, TableAxes};
use crate::colour::{linear_srgb_to_xyz, xyz_to_linear_srgb};
use crate::conditions::ConditionGrid;
use crate::container::{Block, Container};
use crate::error::Result;
use crate::geometry::{air_length_m, distance_into_top, view_ray_length_m};
use crate::model::{
    factor_blocks, read_factors, read_float_block, row_shape, Codec, Precision, TermQuantisers,
    Transform,
};
use serde_json::{json, Value};

/// The aerial perspective of a model.
#[derive(Debug, Clone, PartialEq)]
pub struct AerialModel {
    pub axes: AerialAxes,
    pub terms: usize,
    /// `[altitude][sun][term]` (the sky's rows).
    pub s: Vec<f32>,
    /// `[term][elevation][azimuth][node 1..n−1][channel]`.
    pub t: Vec<f32>,
    /// A q8 model's codes of terms `Q8_LEAD_TERMS..terms` (s and t hold their decoded values).
    pub quantisers: Vec<TermQuantisers>,
    /// `[elevation][azimuth][node 1..n−1][channel]`: f = column_scale · g(Σ_k s_k t_k).
    pub column_scale: Vec<f32>,
    /// g: [`Transform::Gamma`] (f^(1/2.4) factored, as the sky's radiance: equal errors of it
    /// are equal display codes of the in-scatter f · L_sky) or [`Transform::Linear`] (files
    /// without the header's "aerial.transform").
    pub transform: Transform,
    /// The transmittance on its own grid.
    pub transmittance: TransmittanceModel,
    /// The sky's order-2 SH per row with the sun at bearing 0 (`SkyMap::sh9(0.0)`),
    /// `[altitude][sun][coefficient][channel]`, W·m⁻²·sr⁻¹·sr.
    pub sky_sh: Vec<f32>,
}

/// One frame's aerial perspective: the fraction volume at a viewpoint and sun, and the
/// transmittance volume at the viewpoint's altitude. Reuse it for every pixel of the frame.
#[derive(Debug, Clone, Default)]
pub struct AerialVolume {
    pub axes: Option<AerialAxes>,
    /// The direction axes (the sky's with the aerial grid's counts).
    pub directions: Option<TableAxes>,
    pub altitude_m: f64,
    pub sun_elevation_rad: f64,
    pub bottom_radius_m: f64,
    pub top_radius_m: f64,
    /// `[elevation][azimuth][node 0..n−1][channel]`, in [0, 1], non-decreasing along nodes.
    pub fraction: Vec<f32>,
    /// The same layout: df/dx at each node (x the fraction of the row's ray), the monotone
    /// cubic's Fritsch–Butland slopes along the nodes.
    pub slope: Vec<f32>,
    /// The transmittance at the viewpoint altitude.
    pub transmittance: TransmittanceVolume,
    /// Length of each elevation row's view ray through the air, m: from the viewpoint (or, above
    /// the atmosphere, from where the ray enters it) to the ground or the top.
    pub row_length_m: Vec<f64>,
    /// [`AerialModel::fraction_into`]'s term sums.
    scratch: Vec<f32>,
}

/// The weights an aerial volume blends with: of the sky's rows (`[condition][altitude][sun]`,
/// [`crate::model::SkyModel::fraction_row_weights`]) and of a family's conditions (the transmittance's
/// grids, [`crate::model::SkyModel::depth_weights`]).
#[derive(Debug, Clone, Copy)]
pub struct Blend<'a> {
    pub rows: &'a [(usize, f64)],
    /// The rows' weights for the elevation rows that meet the ground where they differ
    /// ([`crate::model::SkyModel::ground_fraction_row_weights`]); `None`: `rows` for all.
    pub ground_rows: Option<&'a [(usize, f64)]>,
    pub conditions: &'a [(usize, f64)],
}

/// In-scattered radiance (W·m⁻²·sr⁻¹, linear sRGB) and transmittance of a view segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AerialPerspective {
    pub inscatter: [f32; 3],
    pub transmittance: [f32; 3],
}

impl AerialModel {
    /// The per-sky dimensions (a family's conditions, altitudes, suns) followed by `tail`.
    fn per_row(sky: &TableAxes, grid: &ConditionGrid, tail: &[usize]) -> Vec<usize> {
        [&row_shape(grid, sky)[..], tail].concat()
    }
    fn column_shape(&self) -> [usize; 4] {
        let a = &self.axes;
        [a.elevation_count, a.azimuth_count, a.stored_nodes(), 3]
    }
    /// The header's "aerial" field.
    pub fn header(&self, precision: Precision) -> Value {
        let (a, t) = (&self.axes, &self.transmittance);
        json!({
            "azimuth_count": a.azimuth_count,
            "elevation_count": a.elevation_count,
            "distance_count": a.distance_count,
            "distance_mapping": DISTANCE_MAPPING,
            "terms": self.terms,
            "float_terms": precision.float_terms(self.terms),
            "transform": self.transform.name(),
            "transmittance": {
                "altitude_count": t.axes.altitude_count,
                "row_count": t.axes.row_count,
                "distance_count": t.axes.distance_count,
                "row_mapping": ROW_MAPPING,
                "distance_mapping": NODE_MAPPING,
                "xyz_to_rgb": t.xyz_to_rgb,
            },
        })
    }

    /// The file's blocks (docs/formats.md).
    pub fn blocks(
        &self,
        sky: &TableAxes,
        grid: &ConditionGrid,
        p: Precision,
        codec: Codec,
    ) -> Vec<Block<'static>> {
        let float = |name: &str, shape: &[usize], values: &[f32], deltas: &[usize]| Block {
            name: name.into(),
            dtype: p.float_dtype(),
            shape: shape.to_vec(),
            bytes: p.bytes(values),
            coding: codec.coding(None, deltas),
        };
        let rows = row_shape(grid, sky);
        // The differences each block codes (docs/formats.md "Coded blocks"): the fraction's
        // columns along azimuth and distance, the column scales and the optical depths along
        // their first two axes, the SH along the sun (their scales along altitude and sun).
        let (n, g) = (rows.len(), grid.shape().len());
        let mut blocks = factor_blocks(
            "aerial_",
            p,
            &self.s,
            &self.t,
            &self.quantisers,
            &rows,
            &self.column_shape(),
            &[1, 2],
            self.terms,
            codec,
        );
        blocks.extend([
            float(
                "aerial_column_scale",
                &self.column_shape(),
                &self.column_scale,
                &[0, 1],
            ),
            float(
                "aerial_transmittance_depth",
                &[&grid.shape()[..], &self.transmittance.axes.shape()].concat(),
                &self.transmittance.depth,
                &[g, g + 1],
            ),
        ]);
        if p == Precision::Q8 {
            let (codes, scales) = sky_sh_q8(&self.sky_sh);
            blocks.push(Block {
                name: "aerial_sky_sh_q8".into(),
                dtype: "u8",
                shape: Self::per_row(sky, grid, &[9, 3]),
                bytes: codes,
                coding: codec.coding(None, &[n - 1]),
            });
            blocks.push(float(
                "aerial_sky_sh_scale",
                &Self::per_row(sky, grid, &[3]),
                &scales,
                &[n - 2, n - 1],
            ));
        } else {
            blocks.push(float(
                "aerial_sky_sh",
                &Self::per_row(sky, grid, &[9, 3]),
                &self.sky_sh,
                &[n - 2, n - 1],
            ));
        }
        blocks
    }

    /// The sky SH as a file of precision `p` holds them (q8: [`sky_sh_q8`]'s codes, decoded).
    pub fn round_sky_sh(p: Precision, sky_sh: &[f32]) -> Vec<f32> {
        match p {
            Precision::Q8 => {
                let (codes, scales) = sky_sh_q8(sky_sh);
                sky_sh_from_q8(&codes, &scales)
            }
            _ => sky_sh.iter().map(|v| p.round(*v)).collect(),
        }
    }

    /// Reads the aerial perspective of a model file: `None` if the header has no "aerial".
    pub fn read(
        c: &Container,
        sky: &TableAxes,
        grid: &ConditionGrid,
        precision: Precision,
    ) -> Result<Option<Self>> {
        let Some(h) = c.header.get("aerial") else {
            return Ok(None);
        };
        let count = |key: &str| {
            h.get(key)
                .and_then(Value::as_u64)
                .filter(|n| *n <= 4096)
                .map(|n| n as usize)
                .ok_or_else(|| c.error(format!("aerial.{key} must be a count in 0..=4096")))
        };
        let axes = AerialAxes {
            azimuth_count: count("azimuth_count")?,
            elevation_count: count("elevation_count")?,
            distance_count: count("distance_count")?,
        };
        axes.validate().map_err(|e| c.error(e.to_string()))?;
        let mapping = h.get("distance_mapping").and_then(Value::as_str);
        if mapping != Some(DISTANCE_MAPPING) {
            return Err(c.error(format!(
                "aerial.distance_mapping {mapping:?} is not \"{DISTANCE_MAPPING}\""
            )));
        }
        let terms = count("terms")?;
        if terms == 0 {
            return Err(c.error("aerial.terms must be a count in 1..=4096"));
        }
        let transform = read_transform(c, h)?;
        let transmittance_axes = read_transmittance_header(c, h)?;
        let mut model = AerialModel {
            axes,
            terms,
            s: vec![],
            t: vec![],
            quantisers: vec![],
            column_scale: vec![],
            transform,
            transmittance: transmittance_axes,
            sky_sh: vec![],
        };
        let rows = row_shape(grid, sky);
        (model.s, model.t, model.quantisers) =
            read_factors(c, "aerial_", precision, terms, &rows, &model.column_shape())?;
        let float = |name: &str, shape: &[usize]| read_float_block(c, precision, name, shape);
        model.column_scale = float("aerial_column_scale", &model.column_shape())?;
        model.transmittance.depth = float(
            "aerial_transmittance_depth",
            &[&grid.shape()[..], &model.transmittance.axes.shape()].concat(),
        )?;
        let has = |name: &str| c.header.get("blocks").and_then(|b| b.get(name)).is_some();
        // A q8 file written before the 8-bit SH holds them as floats.
        model.sky_sh = if precision == Precision::Q8 && has("aerial_sky_sh_q8") {
            let codes = c.block("aerial_sky_sh_q8", "u8", &Self::per_row(sky, grid, &[9, 3]))?;
            let scales = float("aerial_sky_sh_scale", &Self::per_row(sky, grid, &[3]))?;
            if scales.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
                return Err(
                    c.error("aerial_sky_sh_scale holds values that are not finite and >= 0")
                );
            }
            sky_sh_from_q8(&codes, &scales)
        } else {
            float("aerial_sky_sh", &Self::per_row(sky, grid, &[9, 3]))?
        };
        if model.column_scale.iter().any(|v| *v < 0.0) {
            return Err(c.error("aerial_column_scale holds negative values"));
        }
        model.transmittance.check().map_err(|e| c.error(e))?;
        // The SH feed irradiance sums and SH renderers: bounded as reconstructed radiance is.
        if model
            .sky_sh
            .iter()
            .any(|v| v.abs() as f64 > crate::model::MAX_RECONSTRUCTED_RADIANCE)
        {
            return Err(c.error("aerial_sky_sh holds values beyond the radiance bound"));
        }
        Ok(Some(model))
    }

    /// Reconstructs one frame's volume into `v` (no allocation once sized): the fraction
    /// volume ([`Self::fraction_into`]) and its slopes along the nodes, the transmittance over `blend.conditions` and each
    /// elevation row's ray length.
    pub fn volume_into(
        &self,
        sky: &TableAxes,
        blend: Blend,
        top_radius_m: f64,
        altitude_m: f64,
        sun_elevation_rad: f64,
        v: &mut AerialVolume,
    ) {
        let a = self.axes;
        let bottom_radius_m = sky.bottom_radius_m;
        self.fraction_into(
            blend.rows,
            blend.ground_rows,
            &mut v.scratch,
            &mut v.fraction,
        );
        let nd = a.distance_count;
        let x: Vec<f64> = (0..nd).map(|q| a.node_fraction(q)).collect();
        v.slope.clear();
        v.slope.resize(v.fraction.len(), 0.0);
        for (f, m) in v
            .fraction
            .chunks_exact(nd * 3)
            .zip(v.slope.chunks_exact_mut(nd * 3))
        {
            node_slopes_into(&x, f, m);
        }
        let h = clamp_altitude(sky, altitude_m);
        self.transmittance.volume_into(
            sky,
            blend.conditions,
            top_radius_m,
            h,
            &mut v.transmittance,
        );
        let directions = a.directions(sky);
        let r = bottom_radius_m + h;
        v.row_length_m.clear();
        v.row_length_m.extend((0..a.elevation_count).map(|j| {
            let mu = directions.elevation_rad(j, h).sin();
            air_length_m(bottom_radius_m, top_radius_m, r, mu)
        }));
        v.axes = Some(a);
        v.directions = Some(directions);
        v.altitude_m = h;
        v.sun_elevation_rad = if sun_elevation_rad.is_nan() {
            sky.sun_elevation_min_rad
        } else {
            sun_elevation_rad.clamp(sky.sun_elevation_min_rad, sky.sun_elevation_max_rad)
        };
        v.bottom_radius_m = bottom_radius_m;
        v.top_radius_m = top_radius_m;
    }

    /// The fraction volume alone (`[elevation][azimuth][node][channel]`, into `out`;
    /// `scratch` for the blended s_k and the term sums, no allocation once sized):
    /// f = clamp(column_scale · g(Σ_k s_k t_k), 0, 1) with s_k blended over the sky's `rows`
    /// ([`crate::model::SkyModel::fraction_row_weights`]; over `ground_rows` for the elevation
    /// rows that meet the ground where given, [`Blend::ground_rows`]), node 0 = 0, a running
    /// maximum along the nodes (in-scatter never decreases with distance) and 1 at the last
    /// node of rays that do not meet the ground (their whole ray is the sky).
    pub fn fraction_into(
        &self,
        rows: &[(usize, f64)],
        ground_rows: Option<&[(usize, f64)]>,
        scratch: &mut Vec<f32>,
        out: &mut Vec<f32>,
    ) {
        let (a, l, cols) = (self.axes, self.terms, self.axes.columns());
        scratch.clear();
        scratch.resize(2 * l + cols, 0.0);
        let (coefficients, sums) = scratch.split_at_mut(2 * l);
        let (sky, ground) = coefficients.split_at_mut(l);
        for (c, rows) in [
            (&mut *sky, rows),
            (&mut *ground, ground_rows.unwrap_or(rows)),
        ] {
            for &(row, w) in rows {
                for (c, s) in c.iter_mut().zip(&self.s[row * l..(row + 1) * l]) {
                    *c += (w as f32) * s;
                }
            }
        }
        // Columns [elevation] first: the rows that meet the ground are the first half.
        let half = a.elevation_count / 2 * a.azimuth_count * a.stored_nodes() * 3;
        let (low, high) = sums.split_at_mut(half);
        crate::model::add_terms_strided(low, ground, &self.t, cols);
        crate::model::add_terms_strided(high, sky, &self.t[half..], cols);
        // g and the column scales over the whole row first (a loop that vectorises), then
        // the running maxima.
        self.transform.apply_in_place(sums, &self.column_scale, 1.0);
        let (nd, stored) = (a.distance_count, a.stored_nodes());
        out.clear();
        out.resize(a.elevation_count * a.azimuth_count * nd * 3, 0.0);
        for (d, src) in out
            .chunks_exact_mut(nd * 3)
            .zip(sums.chunks_exact(stored * 3))
        {
            running_maxima(d, src);
        }
        for j in (0..a.elevation_count).filter(|j| !a.meets_ground(*j)) {
            for i in 0..a.azimuth_count {
                let end = ((j * a.azimuth_count + i) * nd + nd - 1) * 3;
                out[end..end + 3].fill(1.0);
            }
        }
    }
}

impl AerialModel {
    /// The power of the upper altitude row's weight for a low eye's ground rows
    /// ([`TableAxes::ground_fraction_row_weights`]): 1/γ of the transform g(x) = x^γ the rows
    /// blend the inverse of, so that the fraction grows in proportion to the eye's height.
    pub fn ground_row_power(&self) -> f64 {
        match self.transform {
            Transform::Gamma => 1.0 / crate::model::GAMMA as f64,
            Transform::Linear | Transform::Log => 1.0,
        }
    }

    /// The obviously-correct fraction of a segment, straight from the factors with no volume:
    /// each of the four grid directions around (azimuth, elevation) rebuilt node by node
    /// (f = clamp(c_col · g(Σ_k s_k t_k), 0, 1) with s_k blended over `blend`'s rows (its
    /// ground rows' for a direction that meets the ground), node 0
    /// = 0, a running maximum, 1 at the last node of a sky row), each row read at its
    /// [`row_fraction`], its cell found by scanning the nodes, the slopes from their definition,
    /// the Hermite cubic, the directions blended. [`AerialVolume::segment`] is the fast path;
    /// the tests compare them. Inside the atmosphere, below the whole ray (d < the ray's
    /// length); d ≤ 0 is the eye.
    #[allow(clippy::too_many_arguments)]
    pub fn reference_fraction(
        &self,
        sky: &TableAxes,
        blend: Blend,
        top_radius_m: f64,
        altitude_m: f64,
        azimuth_rad: f64,
        elevation_rad: f64,
        distance_m: f64,
    ) -> [f64; 3] {
        let a = self.axes;
        let dirs = a.directions(sky);
        let nd = a.distance_count;
        let h = clamp_altitude(sky, altitude_m);
        let (bottom, r) = (sky.bottom_radius_m, sky.bottom_radius_m + h);
        let (pixel_m, ground_pixel) =
            view_ray_length_m(bottom, top_radius_m, r, elevation_rad.sin());
        let d = if distance_m > 0.0 {
            distance_m.min(pixel_m)
        } else {
            0.0
        };
        if d <= 0.0 {
            return [0.0; 3];
        }
        let node_x: Vec<f64> = (0..nd).map(|q| a.node_fraction(q)).collect();
        let coefficients = |rows: &[(usize, f64)]| -> Vec<f32> {
            (0..self.terms)
                .map(|k| {
                    rows.iter()
                        .map(|&(row, w)| w as f32 * self.s[row * self.terms + k])
                        .sum()
                })
                .collect()
        };
        let (sky_rows, ground_rows) = (
            coefficients(blend.rows),
            coefficients(blend.ground_rows.unwrap_or(blend.rows)),
        );
        // One direction's nodes 0..n−1 of channel c.
        let nodes = |j: usize, i: usize, c: usize| -> Vec<f64> {
            let coefficients = if a.meets_ground(j) {
                &ground_rows
            } else {
                &sky_rows
            };
            let mut running = 0.0f32;
            let mut out = vec![0.0f64];
            for q in 1..nd {
                let col = ((j * a.azimuth_count + i) * (nd - 1) + q - 1) * 3 + c;
                let sum: f32 = (0..self.terms)
                    .map(|k| coefficients[k] * self.t[k * a.columns() + col])
                    .sum();
                let f = self.transform.apply(sum, self.column_scale[col]);
                running = running.max(f.min(1.0));
                out.push(running as f64);
            }
            if !a.meets_ground(j) {
                out[nd - 1] = 1.0;
            }
            out
        };
        let (i, fi) = cell(dirs.azimuth_coord(azimuth_rad), a.azimuth_count);
        let (j, fj) = cell(dirs.elevation_coord(elevation_rad, h), a.elevation_count);
        let mut fraction = [0.0; 3];
        for (row, wr) in [(j, 1.0 - fj), (j + 1, fj)] {
            let mu = dirs.elevation_rad(row, h).sin();
            let row_m = air_length_m(bottom, top_radius_m, r, mu);
            let x = row_fraction(a.meets_ground(row), ground_pixel, d, pixel_m, row_m);
            let k = (0..nd - 1)
                .rev()
                .find(|&k| node_x[k] <= x)
                .unwrap_or(0)
                .min(nd - 2);
            let (x0, x1) = (node_x[k], node_x[k + 1]);
            for (col, wc) in [(i, 1.0 - fi), (i + 1, fi)] {
                for (c, out) in fraction.iter_mut().enumerate() {
                    let y = nodes(row, col, c);
                    let slope = |q: usize| butland_slope(&node_x, &y, q) as f32 as f64;
                    let t = ((x - x0) / (x1 - x0)).clamp(0.0, 1.0);
                    *out += wr * wc * hermite(y[k], y[k + 1], slope(k), slope(k + 1), x1 - x0, t);
                }
            }
        }
        fraction
    }
}

/// Coefficients of the sky SH per row of a q8 model: each row's 9 values of a channel as 8-bit
/// codes of ± their largest magnitude, v = (code − 128) / 127 · scale (scale per row and
/// channel in f16, rounded up so no value clips): within scale / 254 of the value;
/// 4096 × (27 + 6) bytes for the default table instead of 4096 × 54 in f16 (docs/formats.md).
/// Returns (codes `[row][coefficient][channel]`, scales `[row][channel]`).
pub fn sky_sh_q8(sky_sh: &[f32]) -> (Vec<u8>, Vec<f32>) {
    let mut codes = vec![0u8; sky_sh.len()];
    let mut scales = Vec::with_capacity(sky_sh.len() / 9);
    for (row, out) in sky_sh.chunks_exact(27).zip(codes.chunks_exact_mut(27)) {
        for c in 0..3 {
            // (Beyond f16's range, as the float block would be, the values clip at its largest.)
            let largest = (0..9)
                .fold(0f32, |m, k| m.max(row[k * 3 + c].abs()))
                .min(half::f16::MAX.to_f32());
            let mut scale = half::f16::from_f32(largest);
            if scale.to_f32() < largest {
                scale = half::f16::from_bits(scale.to_bits() + 1);
            }
            let scale = scale.to_f32();
            let inverse = if scale > 0.0 { 127.0 / scale } else { 0.0 };
            for k in 0..9 {
                let v = row[k * 3 + c];
                out[k * 3 + c] = ((v * inverse).round() + 128.0).clamp(1.0, 255.0) as u8;
            }
            scales.push(scale);
        }
    }
    (codes, scales)
}

/// The values of [`sky_sh_q8`]'s codes.
pub fn sky_sh_from_q8(codes: &[u8], scales: &[f32]) -> Vec<f32> {
    codes
        .chunks_exact(27)
        .zip(scales.chunks_exact(3))
        .flat_map(|(row, scale)| {
            row.iter()
                .enumerate()
                .map(move |(i, code)| (*code as f32 - 128.0) / 127.0 * scale[i % 3])
        })
        .collect()
}

/// The header's "aerial.transform": "gamma" or "linear"; absent (files written before the
/// gamma fraction) is linear. The log transform has no zero, which node 0 needs.
fn read_transform(c: &Container, h: &Value) -> Result<Transform> {
    match h.get("transform") {
        None => Ok(Transform::Linear),
        Some(v) => match v.as_str() {
            Some("gamma") => Ok(Transform::Gamma),
            Some("linear") => Ok(Transform::Linear),
            _ => Err(c.error(format!(
                "aerial.transform {v} is not \"gamma\" or \"linear\""
            ))),
        },
    }
}

/// The header's "aerial.transmittance": the grid's counts and mappings and the matrix A (its
/// optical depths still to read). A model compressed before the grid existed has none.
fn read_transmittance_header(c: &Container, h: &Value) -> Result<TransmittanceModel> {
    let Some(t) = h.get("transmittance") else {
        return Err(c.error(
            "aerial.transmittance is missing: the model's aerial perspective predates the \
             transmittance grid (its aerial_optical_depth block is no longer read); compress \
             its table again",
        ));
    };
    let count = |key: &str| {
        t.get(key)
            .and_then(Value::as_u64)
            .filter(|n| *n <= 4096)
            .map(|n| n as usize)
            .ok_or_else(|| {
                c.error(format!(
                    "aerial.transmittance.{key} must be a count in 0..=4096"
                ))
            })
    };
    let axes = TransmittanceAxes {
        altitude_count: count("altitude_count")?,
        row_count: count("row_count")?,
        distance_count: count("distance_count")?,
    };
    axes.validate().map_err(|e| c.error(e.to_string()))?;
    for (key, want) in [
        ("row_mapping", ROW_MAPPING),
        ("distance_mapping", NODE_MAPPING),
    ] {
        let got = t.get(key).and_then(Value::as_str);
        if got != Some(want) {
            return Err(c.error(format!(
                "aerial.transmittance.{key} {got:?} is not \"{want}\""
            )));
        }
    }
    let bad = || c.error("aerial.transmittance.xyz_to_rgb must be 3 rows of 3 numbers");
    let rows = t
        .get("xyz_to_rgb")
        .and_then(Value::as_array)
        .ok_or_else(bad)?;
    if rows.len() != 3 {
        return Err(bad());
    }
    let mut xyz_to_rgb = [[0.0; 3]; 3];
    for (out, row) in xyz_to_rgb.iter_mut().zip(rows) {
        let row = row.as_array().filter(|r| r.len() == 3).ok_or_else(bad)?;
        for (o, v) in out.iter_mut().zip(row) {
            *o = v.as_f64().ok_or_else(bad)?;
        }
    }
    Ok(TransmittanceModel {
        axes,
        xyz_to_rgb,
        depth: vec![],
    })
}

/// One direction's nodes 0..n−1 per channel from its stored term sums at nodes 1..n−1,
/// f = scale · g(sum): node 0 is 0, values clamp to [0, 1] and never decrease along the nodes
/// (g is monotone, so the clamps hold whatever the factorisation's error).
fn running_maxima(out: &mut [f32], stored: &[f32]) {
    out[..3].fill(0.0);
    let mut running = [0.0f32; 3];
    for (o, x) in out.chunks_exact_mut(3).skip(1).zip(stored.chunks_exact(3)) {
        for c in 0..3 {
            // NaN-safe: max/min return the number.
            running[c] = running[c].max(x[c].min(1.0));
            o[c] = running[c];
        }
    }
}

impl AerialVolume {
    /// Fraction of the sky's radiance scattered in (per XYZ channel), and transmittance (per
    /// linear-sRGB channel), over the first `distance_m` of the view ray (relative azimuth and
    /// elevation, rad). Bilinear over the direction grid; each of the two elevation rows j is
    /// read at a fraction x of its ray ([`row_fraction`], the transmittance's rule: a ground
    /// row seen from a pixel that meets the ground at d / D of the pixel's own ray, their
    /// ground ends aligned; any other row at the same physical distance, d / D_j; D the ray's
    /// length through the air and d measured from where the pixel's ray enters it: the
    /// viewpoint, or from above the atmosphere the entry), in its node cell (node_coord(x)),
    /// with the monotone cubic between the cell's nodes ([`Self::slope`]); T from the transmittance grid ([`TransmittanceVolume::transmittance`]). A distance of at
    /// least the pixel's own ray length D(e) is the whole ray (fraction exactly 1); a zero
    /// distance is the eye. Distance NaN or ≤ 0 → 0; NaN angles → 0; an empty volume → the eye
    /// (fraction 0, T = 1).
    pub fn segment(
        &self,
        azimuth_rad: f64,
        elevation_rad: f64,
        distance_m: f64,
    ) -> ([f32; 3], [f32; 3]) {
        let (Some(a), Some(dirs)) = (self.axes, self.directions) else {
            return ([0.0; 3], [1.0; 3]);
        };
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
        let d = if distance_m > 0.0 { distance_m } else { 0.0 };
        let r = self.bottom_radius_m + self.altitude_m;
        // The distance into the air (the same as d inside the atmosphere).
        let entry = distance_into_top(self.top_radius_m, r, el.sin()).unwrap_or(0.0);
        let d_air = if d > entry { d - entry } else { 0.0 };
        let (whole, ground_pixel) =
            view_ray_length_m(self.bottom_radius_m, self.top_radius_m, r, el.sin());
        let pixel_air_m = (whole - entry).max(0.0);
        let (i, fi) = cell(dirs.azimuth_coord(az), a.azimuth_count);
        let (j, fj) = cell(dirs.elevation_coord(el, self.altitude_m), a.elevation_count);
        let nd = a.distance_count;
        let mut fraction = [0.0f32; 3];
        for (row, wr) in [(j, 1.0 - fj), (j + 1, fj)] {
            let x = if d_air > 0.0 {
                let ground_row = a.meets_ground(row);
                let length = self.row_length_m[row];
                row_fraction(
                    ground_row,
                    ground_pixel,
                    d_air.min(pixel_air_m),
                    pixel_air_m,
                    length,
                )
            } else {
                0.0
            };
            let (k, _) = cell(a.node_coord(x), nd);
            // The monotone cubic in distance between the cell's two nodes (in-scatter
            // saturates with the optical depth; a straight line between nodes misses that by
            // up to 3 codes near the eye at sea level, and linear in the node coordinate ∝ √d
            // would overestimate the first cell by up to 2×).
            let (lo, hi) = (a.node_fraction(k), a.node_fraction(k + 1));
            let t = ((x - lo) / (hi - lo)).clamp(0.0, 1.0);
            let at =
                |col: usize, k: usize, c: usize| ((row * a.azimuth_count + col) * nd + k) * 3 + c;
            for (c, out) in fraction.iter_mut().enumerate() {
                let along = |col: usize| {
                    let (i0, i1) = (at(col, k, c), at(col, k + 1, c));
                    let (y, m) = (&self.fraction, &self.slope);
                    hermite(
                        y[i0] as f64,
                        y[i1] as f64,
                        m[i0] as f64,
                        m[i1] as f64,
                        hi - lo,
                        t,
                    )
                };
                let f = (1.0 - fi) * along(i) + fi * along(i + 1);
                *out += (wr * f) as f32;
            }
        }
        // (A zero-length segment is the eye even on the ground, where the ray's length is 0.)
        if d > 0.0 && d >= whole {
            fraction = [1.0; 3];
        }
        (fraction, self.transmittance.transmittance(el, d))
    }

    /// The aerial perspective of a segment, with `map` the sky map of the same viewpoint and
    /// sun: L_in = M (f ⊙ M⁻¹ L_sky(θ, e)) with M the XYZ → linear sRGB matrix (the fraction is
    /// per XYZ channel), T as [`Self::segment`]. The whole ray gives exactly the sky map's
    /// radiance.
    pub fn aerial_perspective(
        &self,
        map: &crate::SkyMap,
        azimuth_rad: f64,
        elevation_rad: f64,
        distance_m: f64,
    ) -> AerialPerspective {
        let (f, transmittance) = self.segment(azimuth_rad, elevation_rad, distance_m);
        AerialPerspective {
            inscatter: inscatter(f, map.radiance(azimuth_rad, elevation_rad)),
            transmittance,
        }
    }
}

/// In-scattered radiance (linear sRGB) of a segment from its fraction `f` (per CIE XYZ
/// channel) of the whole ray's radiance `sky` (linear sRGB): L_in = M (f ⊙ M⁻¹ L_sky), M the
/// XYZ → linear-sRGB matrix; exactly `sky` where f = 1 in every channel (the whole ray).
pub fn inscatter(f: [f32; 3], sky: [f32; 3]) -> [f32; 3] {
    if f.iter().all(|v| *v >= 1.0) {
        return sky;
    }
    let xyz = linear_srgb_to_xyz(sky.map(f64::from));
    xyz_to_linear_srgb([0, 1, 2].map(|c| f[c] as f64 * xyz[c])).map(|v| v as f32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::SkyMap;

    fn sky_axes() -> TableAxes {
        TableAxes {
            altitude_count: 4,
            altitude_min_m: 0.0,
            altitude_max_m: 20e3,
            sun_elevation_count: 5,
            sun_elevation_min_rad: -0.2,
            sun_elevation_max_rad: std::f64::consts::FRAC_PI_2,
            azimuth_count: 8,
            elevation_count: 8,
            bottom_radius_m: 6360e3,
        }
    }

    /// A model whose factors are arbitrary (some negative, some above 1): the runtime's rules,
    /// not the data, must give the limits.
    fn synthetic(transform: Transform) -> AerialModel {
        let sky = sky_axes();
        let axes = AerialAxes {
            azimuth_count: 4,
            elevation_count: 6,
            distance_count: 5,
        };
        let mut x = 0.3f32;
        let mut next = move || {
            x = (x * 7.31 + 0.17).fract();
            x
        };
        let terms = 3;
        let cols = axes.columns();
        AerialModel {
            axes,
            terms,
            s: (0..sky.rows() * terms).map(|_| next() - 0.2).collect(),
            t: (0..terms * cols).map(|_| 1.5 * next() - 0.3).collect(),
            quantisers: vec![],
            column_scale: (0..cols).map(|_| next()).collect(),
            transform,
            transmittance: super::super::transmittance::tests::synthetic(),
            sky_sh: vec![0.0; sky.rows() * 27],
        }
    }

    fn map(sky: &TableAxes, h: f64) -> SkyMap {
        SkyMap {
            axes: *sky,
            altitude_m: h,
            sun_elevation_rad: 0.1,
            space_elevation_rad: f64::INFINITY,
            values: (0..sky.directions() * 3)
                .map(|i| 0.5 + (i as f32 * 0.37).sin().abs())
                .collect(),
        }
    }

    /// The runtime's row weights at a viewpoint (the sky's rows of one atmosphere): every
    /// row's, and a low eye's ground rows'.
    type Weights = ([(usize, f64); 8], Option<[(usize, f64); 8]>);

    fn weights(model: &AerialModel, h: f64, sun: f64) -> Weights {
        let sky = sky_axes();
        let power = model.ground_row_power();
        (
            sky.fraction_row_weights(h, sun),
            sky.ground_fraction_row_weights(h, sun, power),
        )
    }

    fn blend(w: &Weights) -> Blend<'_> {
        Blend {
            rows: &w.0,
            ground_rows: w.1.as_ref().map(|g| &g[..]),
            conditions: &[(0, 1.0)],
        }
    }

    #[test]
    fn limits_hold_by_construction() {
        let sky = sky_axes();
        let top = sky.bottom_radius_m + 100e3;
        let mut v = AerialVolume::default();
        for (model, h) in [Transform::Gamma, Transform::Linear]
            .into_iter()
            .flat_map(|g| [0.0, 1500.0, 12e3, 20e3, f64::NAN, 1e9].map(|h| (synthetic(g), h)))
        {
            for sun in [-0.3, -0.05, 0.2, 1.5, f64::NAN] {
                let w = weights(&model, h, sun);
                model.volume_into(&sky, blend(&w), top, h, sun, &mut v);
                let m = map(&sky, v.altitude_m);
                for el in [-1.5, -0.2, -0.01, 0.0, 0.003, 0.3, 1.57] {
                    for az in [0.0, 0.5, 3.1, -2.0] {
                        let zero = v.aerial_perspective(&m, az, el, 0.0);
                        assert_eq!(zero.inscatter, [0.0; 3]);
                        assert_eq!(zero.transmittance, [1.0; 3]);
                        let whole = v.aerial_perspective(&m, az, el, f64::INFINITY);
                        assert_eq!(whole.inscatter, m.radiance(az, el), "h {h} el {el}");
                        let (mut last_f, mut last_t) = ([0.0f32; 3], [1.0f32; 3]);
                        for k in 0..200 {
                            let d = 10.0 * 1.08f64.powi(k);
                            let (f, _) = v.segment(az, el, d);
                            // (The transmittance's limits: transmittance.rs's tests.)
                            let t = v.transmittance.transmittance_xyz(el, d).map(|t| t as f32);
                            for c in 0..3 {
                                assert!((0.0..=1.0).contains(&f[c]), "{f:?}");
                                assert!(f[c] >= last_f[c] && t[c] <= last_t[c], "d {d}");
                                assert!(t[c] > 0.0 && t[c] <= 1.0);
                            }
                            (last_f, last_t) = (f, t);
                        }
                    }
                }
                let nan = v.aerial_perspective(&m, f64::NAN, f64::NAN, f64::NAN);
                assert_eq!(nan.inscatter, [0.0; 3]);
                let negative = v.segment(0.0, 0.1, -5.0);
                assert_eq!(negative, ([0.0; 3], [1.0; 3]));
            }
        }
    }

    #[test]
    fn the_fast_fraction_matches_the_reference() {
        let sky = sky_axes();
        let top = sky.bottom_radius_m + 100e3;
        let model = synthetic(Transform::Gamma);
        let mut v = AerialVolume::default();
        let mut worst = 0.0f64;
        for (h, sun) in [
            (0.0, 0.1),
            (5.0, 0.3),
            (1500.0, -0.05),
            (12e3, 0.7),
            (20e3, 0.2),
        ] {
            let w = weights(&model, h, sun);
            model.volume_into(&sky, blend(&w), top, h, sun, &mut v);
            let r = sky.bottom_radius_m + h;
            for el in [-1.2, -0.3, -0.05, -0.01, 0.004, 0.2, 1.0] {
                let (length, _) = view_ray_length_m(sky.bottom_radius_m, top, r, f64::sin(el));
                for az in [0.1, 1.3, 2.9] {
                    for x in [1e-4, 0.003, 0.05, 0.2, 0.5, 0.77, 0.999] {
                        let d = x * length;
                        let (fast, _) = v.segment(az, el, d);
                        let slow = model.reference_fraction(&sky, blend(&w), top, h, az, el, d);
                        for c in 0..3 {
                            let e = (fast[c] as f64 - slow[c]).abs() / slow[c].abs().max(1e-3);
                            worst = worst.max(e);
                            assert!(e < 1e-4, "h {h} el {el} az {az} d {d}: {fast:?} {slow:?}");
                        }
                    }
                }
            }
        }
        assert!(
            worst > 0.0,
            "the two paths should differ in rounding, {worst}"
        );
    }

    #[test]
    fn sky_sh_codes_round_trip_within_their_step() {
        // Rows of very different channel scales, a zero channel, a value beyond f16's range.
        let mut sh = vec![];
        for r in 0..6 {
            for k in 0..9 {
                let x = ((r * 9 + k) as f32 * 0.731).sin();
                sh.extend([
                    x * 10f32.powi(r - 3),
                    0.0,
                    x * 0.01 + 0.02 * (k == 0) as u8 as f32,
                ]);
            }
        }
        sh[5 * 27] = 1e6;
        let (codes, scales) = sky_sh_q8(&sh);
        assert_eq!((codes.len(), scales.len()), (sh.len(), sh.len() / 9));
        let back = sky_sh_from_q8(&codes, &scales);
        for (i, (v, b)) in sh.iter().zip(&back).enumerate() {
            let scale = scales[(i / 27) * 3 + i % 3];
            let want = v.clamp(-65504.0, 65504.0);
            assert!(
                (want - b).abs() <= scale / 254.0 * 1.0001,
                "{i}: {v} -> {b}"
            );
            assert!(scale.is_finite());
        }
        // What a file holds encodes to itself (the model keeps the decoded values).
        assert_eq!(sky_sh_q8(&back), (codes, scales));
        assert_eq!(AerialModel::round_sky_sh(Precision::Q8, &sh), back);
    }

    #[test]
    fn an_empty_volume_is_the_eye() {
        let v = AerialVolume::default();
        assert_eq!(v.segment(0.0, 0.0, 1e4), ([0.0; 3], [1.0; 3]));
    }
}
