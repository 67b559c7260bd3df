//! The bake: tabulates the sky over [`TableAxes`] from a solved [`SkyEngine`], fast.
//!
//! It evaluates the same equation as [`crate::scattering::Integrator`] (the reference path,
//! see its module documentation) but shares work the way precomputed-scattering systems do:
//! - each view ray's geometry (points, view transmittance, densities) depends only on the
//!   altitude and the view elevation, so it is built once and reused for all 128 × 64 sun
//!   elevations and azimuths;
//! - sun transmittance comes from a per-wavelength table (no exponential per sample);
//! - orders ≥ 2 are smooth in sun elevation and direction: they are integrated (from the
//!   solver's source table) on every second sun elevation and column, and interpolated.
//!   Single scattering and the ground's reflection of the direct sun are evaluated at every
//!   entry, since they carry the sharp features (aureole, horizon, sunset colours).
//!
//! The aerial perspective (docs/aerial-perspective.md) is the same integral kept at distance
//! nodes: its rays (a coarser direction grid) get a panel boundary at each node, so the running
//! sums at the nodes are the segments' own quadratures ([`Baker::trace`] with
//! [`Rays::keep_nodes`]; the sky is the one-node case), divided by the whole ray's radiance.
//!
//! The result matches `skysvd query` to ≲ 1 % (tested in `tests/pipeline.rs`, the aerial
//! perspective in `tests/aerial_bake.rs`).

use crate::aerial::AerialAxes;
use crate::atmosphere::SUN_ANGULAR_RADIUS_RAD;
use crate::axes::TableAxes;
use crate::error::Result;
use crate::geometry::{air_length_m, radius_at, sun_visible_fraction, view_ray_length_m};
use crate::progress::Progress;
use crate::ray::{RaySamples, Rules};
use crate::sky::SkyEngine;
use crate::table::{AerialTable, ChannelSet, SkyTable};
use crate::transmittance::SpectralTransmittance;
use rayon::prelude::*;
use std::f64::consts::PI;

/// What to bake.
#[derive(Debug, Clone, Copy)]
pub struct BakeSettings {
    pub axes: TableAxes,
    pub channels: ChannelSet,
    /// Gauss–Legendre points per ray panel for single scattering.
    pub points_per_panel: usize,
    /// Gauss–Legendre points per ray panel for orders ≥ 2.
    pub multiple_points_per_panel: usize,
    /// Orders ≥ 2 are integrated on every `multiple_column_step`-th sky-map column, interpolated
    /// between (every row and every sun elevation: near the horizon they change too fast in
    /// elevation to interpolate, and near the sun too fast with the sun's elevation — at every
    /// second sun elevation the table differed from the reference path at its own nodes by up
    /// to 25.9 codes, 14.3 at the 99.9th percentile, in the aureole of a high sun and the
    /// twilight horizon; at every one by 4.6 and 0.62, docs/error.md).
    pub multiple_column_step: usize,
    /// The aerial perspective's grid (`None`: none). Baked for rgb tables only.
    pub aerial: Option<AerialAxes>,
    /// As `multiple_column_step`, for the aerial perspective. 1 by default: at every second sun
    /// and column (the former rule), the interpolated orders ≥ 2 of its segments are off by up to 20 % of an XYZ
    /// channel in deep twilight (sun −9.5°; 0.3 % at every sun and column), measured by
    /// `tests/aerial_bake.rs` `default_grid_fractions_match_the_reference`.
    pub aerial_multiple_column_step: usize,
    /// The off-grid checks' samples solved and stored with an rgb table (skies, directions
    /// per sky; 0 skies: none), so that `compress` and `eval` of it need no atmosphere solve.
    pub offgrid: (usize, usize),
}

impl BakeSettings {
    /// The paper's resolution: 32 altitudes (0–20 km) × 128 sun elevations (−12°–90°) × a
    /// 64 × 64 sky map, linear sRGB, and the default aerial perspective
    /// ([`AerialAxes::earth`]).
    pub fn paper(bottom_radius_m: f64) -> Self {
        BakeSettings {
            axes: TableAxes {
                altitude_count: 32,
                altitude_min_m: 0.0,
                altitude_max_m: 20e3,
                sun_elevation_count: 128,
                sun_elevation_min_rad: (-12.0f64).to_radians(),
                sun_elevation_max_rad: 90.0f64.to_radians(),
                azimuth_count: 64,
                elevation_count: 64,
                bottom_radius_m,
            },
            channels: ChannelSet::Rgb,
            points_per_panel: 3,
            multiple_points_per_panel: 2,
            multiple_column_step: 2,
            aerial: Some(AerialAxes::earth()),
            aerial_multiple_column_step: 1,
            offgrid: (
                crate::eval::DEFAULT_OFFGRID_SKIES,
                crate::eval::DEFAULT_OFFGRID_DIRECTIONS,
            ),
        }
    }
}

/// Per-wavelength weights of each output channel.
pub fn channel_weights(engine: &SkyEngine, channels: ChannelSet) -> Vec<Vec<f64>> {
    let colour = &engine.medium.colour;
    match channels {
        ChannelSet::Rgb => colour.srgb_weights().to_vec(),
        ChannelSet::Xyz => colour.xyz_weights.to_vec(),
        ChannelSet::Luminance => vec![colour.xyz_weights[1]
            .iter()
            .map(|w| w * crate::spectrum::LUMINOUS_EFFICACY_LM_PER_W)
            .collect()],
    }
}

/// Sample indices 0, step, 2·step, … within `start..end`, always including `end − 1`.
fn subsample(start: usize, end: usize, step: usize) -> Vec<usize> {
    let mut v: Vec<usize> = (start..end).step_by(step.max(1)).collect();
    if *v.last().unwrap() != end - 1 {
        v.push(end - 1);
    }
    v
}

/// For each full index in `start..end`: (position of the sub-sample below, weight of the next).
fn interpolation_map(
    sub: &[usize],
    offset: usize,
    start: usize,
    end: usize,
) -> Vec<(usize, usize, f64)> {
    (start..end)
        .map(|i| {
            let k = sub
                .partition_point(|&s| s <= i)
                .clamp(1, sub.len().max(2) - 1);
            if sub.len() == 1 {
                return (offset, offset, 0.0);
            }
            let (a, b) = (sub[k - 1], sub[k]);
            (offset + k - 1, offset + k, (i - a) as f64 / (b - a) as f64)
        })
        .collect()
}

/// A view ray's quantities that do not depend on the sun.
struct ViewRay {
    radius: Vec<f64>,
    distance: Vec<f64>,
    mu: Vec<f64>,
    /// w_k T_view(λ) ρ_i β_i(λ) per point, per scatterer, per wavelength: [k][scat][λ].
    weights: Vec<f64>,
    /// Ground: (distance, T(x, ground) α/π per wavelength).
    ground: Option<(f64, Vec<f64>)>,
    /// Node q's segment [0, d_q] holds the samples 0..node_ends[q] (the nodes are panel
    /// boundaries, so its sums are the segment's own quadrature); the last node is the ray's end.
    node_ends: Vec<usize>,
}

impl ViewRay {
    fn nodes(&self) -> usize {
        self.node_ends.len()
    }
}

/// Sums along a ray's nodes: row q of `out` (n_λ values each, nodes + 1 rows) becomes
/// Σ_{k < node_ends[q]} term_k, where `add(k, row)` adds sample k's term to a row; the last row
/// (the whole ray's, see [`whole_row`]) is zeroed.
fn cumulate(ray: &ViewRay, nl: usize, out: &mut [f64], mut add: impl FnMut(usize, &mut [f64])) {
    out.iter_mut().for_each(|o| *o = 0.0);
    let mut start = 0;
    for (q, &end) in ray.node_ends.iter().enumerate() {
        if q > 0 {
            out.copy_within((q - 1) * nl..q * nl, q * nl);
        }
        let row = &mut out[q * nl..(q + 1) * nl];
        for k in start..end {
            add(k, row);
        }
        start = end;
    }
}

/// The whole ray's row (after the nodes'), set to the last node's, for the ground's terms.
fn whole_row(out: &mut [f64], nodes: usize, nl: usize) -> &mut [f64] {
    out.copy_within((nodes - 1) * nl..nodes * nl, nodes * nl);
    &mut out[nodes * nl..(nodes + 1) * nl]
}

/// The rays a slab traces: a direction grid, and the nodes along each ray at which the
/// cumulative in-scatter is kept.
struct Rays<'g> {
    /// Directions: counts and the sky map's azimuth and elevation mappings.
    directions: TableAxes,
    /// Node distances as fractions of the ray's length, ascending, the last 1.
    node_fractions: &'g [f64],
    /// Keep every node's value and the whole ray's (aerial perspective), or the whole ray's
    /// only (sky).
    keep_nodes: bool,
    /// Orders ≥ 2 are integrated on every `multiple_column_step`-th column (every sun
    /// elevation).
    multiple_column_step: usize,
}

impl Rays<'_> {
    /// Values per direction: the nodes' and the whole ray's, or the whole ray's.
    fn values(&self) -> usize {
        if self.keep_nodes {
            self.node_fractions.len() + 1
        } else {
            1
        }
    }
}

struct Baker<'a> {
    engine: &'a SkyEngine,
    settings: BakeSettings,
    sun_table: SpectralTransmittance,
    rules: Rules,
    weights: Vec<Vec<f64>>,
}

impl Baker<'_> {
    /// The ray from (r, μ) to the ground or the top, with a panel boundary at each node
    /// d_q = fraction_q · length.
    fn view_ray(
        &self,
        r: f64,
        mu: f64,
        node_fractions: &[f64],
        points_per_panel: usize,
        samples: &mut RaySamples,
    ) -> ViewRay {
        let m = &self.engine.medium;
        let nl = m.wavelength_count();
        let nc = m.constituents.len();
        let ns = m.scatterers.len();
        let (length, meets_ground) = view_ray_length_m(m.bottom_radius_m, m.top_radius_m, r, mu);
        let ground = meets_ground.then_some(length);
        // The nodes lie along the air part of the ray: from the viewpoint, or from above the
        // atmosphere from where the ray enters it (`geometry::air_length_m`).
        let air = air_length_m(m.bottom_radius_m, m.top_radius_m, r, mu);
        let nodes_m: Vec<f64> = node_fractions
            .iter()
            .map(|f| (length - air) + f * air)
            .collect();
        samples.fill(m, &self.rules, r, mu, length, &nodes_m, points_per_panel);
        let n = samples.len();
        let boundaries: Vec<usize> = nodes_m
            .iter()
            .map(|d| samples.boundary_nearest(*d))
            .collect();
        let mut ray = ViewRay {
            radius: vec![0.0; n],
            distance: vec![0.0; n],
            mu: vec![0.0; n],
            weights: vec![0.0; n * ns * nl],
            ground: None,
            node_ends: boundaries
                .iter()
                .map(|b| samples.boundary_samples[*b])
                .collect(),
        };
        let mut density = vec![0.0; nc];
        for k in 0..n {
            let t = samples.distance_m[k];
            let rt = radius_at(r, mu, t);
            ray.radius[k] = rt;
            ray.distance[k] = t;
            ray.mu[k] = ((r * mu + t) / rt).clamp(-1.0, 1.0);
            m.densities(rt, &mut density);
            let cols = &samples.columns_m[k * nc..(k + 1) * nc];
            for l in 0..nl {
                let tau: f64 = m.optical_depth(cols, l);
                let tw = samples.weight_m[k] * (-tau).exp();
                for (s, &ci) in m.scatterers.iter().enumerate() {
                    ray.weights[(k * ns + s) * nl + l] =
                        tw * density[ci] * m.constituents[ci].scattering_per_m[l];
                }
            }
        }
        if let Some(d) = ground {
            let t: Vec<f64> = (0..nl)
                .map(|l| {
                    let tau: f64 = m.optical_depth(&samples.total_columns_m, l);
                    (-tau).exp() * m.ground_albedo[l] / PI
                })
                .collect();
            ray.ground = Some((d, t));
        }
        ray
    }

    /// Single scattering, spectral, for one sun and azimuth: row q of `out` ((nodes + 1) × n_λ)
    /// the segment [0, d_q]'s, Σ_k w_k T_view E_sun T_sun V Σ_i ρ_i β_i p_i(ν) (eq. 1 of
    /// scattering.rs); the last row the whole ray's plus the ground-reflected direct sun
    /// T(x, x_g) (α/π) E_sun μ_s,g T_sun(x_g).
    fn single(
        &self,
        ray: &ViewRay,
        r: f64,
        mu_s: f64,
        nu: f64,
        sun_t: &mut [f64],
        out: &mut [f64],
    ) {
        let m = &self.engine.medium;
        let nl = m.wavelength_count();
        let ns = m.scatterers.len();
        let phase: Vec<f64> = m
            .scatterers
            .iter()
            .map(|&ci| m.constituents[ci].phase.eval(nu))
            .collect();
        cumulate(ray, nl, out, |k, row| {
            let rt = ray.radius[k];
            let mu_s_t = ((r * mu_s + ray.distance[k] * nu) / rt).clamp(-1.0, 1.0);
            let visible =
                sun_visible_fraction(m.bottom_radius_m, rt, mu_s_t, SUN_ANGULAR_RADIUS_RAD);
            if visible == 0.0 {
                return;
            }
            self.sun_table.to_top(rt, mu_s_t, sun_t);
            let w = &ray.weights[k * ns * nl..(k + 1) * ns * nl];
            for l in 0..nl {
                let mut s = 0.0;
                for (si, p) in phase.iter().enumerate() {
                    s += p * w[si * nl + l];
                }
                row[l] += visible * sun_t[l] * s;
            }
        });
        for row in out[..ray.nodes() * nl].chunks_exact_mut(nl) {
            for l in 0..nl {
                row[l] *= m.solar_irradiance[l];
            }
        }
        let whole = whole_row(out, ray.nodes(), nl);
        if let Some((d, t)) = &ray.ground {
            let mu_s_g = ((r * mu_s + d * nu) / m.bottom_radius_m).clamp(-1.0, 1.0);
            if mu_s_g > 0.0 {
                self.sun_table.to_top(m.bottom_radius_m, mu_s_g, sun_t);
                for l in 0..nl {
                    whole[l] += t[l] * m.solar_irradiance[l] * mu_s_g * sun_t[l];
                }
            }
        }
    }

    /// Orders ≥ 2, spectral, for one sun and azimuth, laid out as [`Self::single`]: the
    /// segments' Σ_k w_k T_view Σ_i ρ_i β_i K_i (the solver's source table), the whole ray's
    /// plus the ground-reflected sky T(x, x_g) (α/π) E_diffuse(μ_s,g).
    fn multiple(
        &self,
        ray: &ViewRay,
        r: f64,
        mu_s: f64,
        nu: f64,
        k_buf: &mut [f64],
        out: &mut [f64],
    ) {
        let e = self.engine;
        let m = &e.medium;
        let nl = m.wavelength_count();
        let ns = m.scatterers.len();
        if e.multiple.orders < 2 {
            out.iter_mut().for_each(|o| *o = 0.0);
            return;
        }
        cumulate(ray, nl, out, |k, row| {
            let rt = ray.radius[k];
            let mu_t = ray.mu[k];
            let mu_s_t = ((r * mu_s + ray.distance[k] * nu) / rt).clamp(-1.0, 1.0);
            k_buf.iter_mut().for_each(|x| *x = 0.0);
            if !e
                .multiple
                .sources
                .accumulate(rt, mu_s_t, mu_t, nu, 1.0, k_buf)
            {
                return;
            }
            let w = &ray.weights[k * ns * nl..(k + 1) * ns * nl];
            for (o, (wv, kv)) in (0..ns * nl).map(|i| (i % nl, (w[i], k_buf[i]))) {
                row[o] += wv * kv;
            }
        });
        let whole = whole_row(out, ray.nodes(), nl);
        if let Some((d, t)) = &ray.ground {
            let mu_s_g = ((r * mu_s + d * nu) / m.bottom_radius_m).clamp(-1.0, 1.0);
            let mut irradiance = vec![0.0; nl];
            e.multiple.ground.accumulate(mu_s_g, 1.0, &mut irradiance);
            for l in 0..nl {
                whole[l] += t[l] * irradiance[l];
            }
        }
    }

    /// Channel values c = Σ_λ w_c(λ) L(λ) of one spectrum.
    fn project(&self, spectrum: &[f64], out: &mut [f32]) {
        for (o, w) in out.iter_mut().zip(&self.weights) {
            *o = w.iter().zip(spectrum).map(|(a, b)| a * b).sum::<f64>() as f32;
        }
    }

    /// Projects the rows of `spectra` ((nodes + 1) × n_λ) that `rays` keeps.
    fn project_values(&self, rays: &Rays, spectra: &[f64], out: &mut [f32]) {
        let nl = self.engine.medium.wavelength_count();
        let nch = self.weights.len();
        let first = rays.node_fractions.len() + 1 - rays.values();
        for (v, o) in out.chunks_exact_mut(nch).enumerate() {
            self.project(&spectra[(first + v) * nl..(first + v + 1) * nl], o);
        }
    }

    /// Radiance of one altitude over a ray grid: `out[sun][row][column][value][channel]`, the
    /// values those of [`Rays::values`]. Single scattering and the ground's reflection of the
    /// direct sun at every entry; orders ≥ 2 on every row and sun elevation, every
    /// [`Rays::multiple_column_step`]-th column, interpolated ([`add_interpolated`]). Advances `progress` by one
    /// per row.
    fn trace(&self, altitude_index: usize, rays: &Rays, out: &mut [f32], progress: &dyn Progress) {
        let a = &rays.directions;
        let m = &self.engine.medium;
        let nl = m.wavelength_count();
        let width = rays.values() * self.weights.len();
        let h = a.altitude_m(altitude_index);
        let r = m.bottom_radius_m + h;
        let sub_col = subsample(0, a.azimuth_count, rays.multiple_column_step);
        let mut samples = RaySamples::default();
        let (mut spectra, mut sun_t, mut k_buf) = (
            vec![0.0; (rays.node_fractions.len() + 1) * nl],
            vec![0.0; nl],
            vec![0.0; m.scatterers.len() * nl],
        );
        let mut pixel = vec![0.0f32; width];
        let sun: Vec<(f64, f64)> = (0..a.sun_elevation_count)
            .map(|s| a.sun_elevation_rad(s).sin_cos())
            .collect();
        let cos_az: Vec<f64> = (0..a.azimuth_count)
            .map(|i| a.azimuth_rad(i).cos())
            .collect();
        // Orders ≥ 2 on every row and sun elevation (near the horizon they change too fast in
        // elevation, near the sun with the sun's elevation, to interpolate), every
        // `multiple_column_step`-th column: [sun][row][column'][width].
        let mut multiple =
            vec![0.0f32; a.sun_elevation_count * a.elevation_count * sub_col.len() * width];
        for row in 0..a.elevation_count {
            let (se, ce) = a.elevation_rad(row, h).sin_cos();
            let nodes = rays.node_fractions;
            let ray = self.view_ray(r, se, nodes, self.settings.points_per_panel, &mut samples);
            // Orders ≥ 2 vary slowly along the ray: fewer points suffice.
            let ms_ray = self.view_ray(
                r,
                se,
                nodes,
                self.settings.multiple_points_per_panel,
                &mut samples,
            );
            for (s, &(ss, cs)) in sun.iter().enumerate() {
                for (i, &ca) in cos_az.iter().enumerate() {
                    let nu = (ce * cs * ca + se * ss).clamp(-1.0, 1.0);
                    self.single(&ray, r, ss, nu, &mut sun_t, &mut spectra);
                    self.project_values(rays, &spectra, &mut pixel);
                    let at = ((s * a.elevation_count + row) * a.azimuth_count + i) * width;
                    out[at..at + width].copy_from_slice(&pixel);
                    if let Some(cp) = sub_col.iter().position(|&x| x == i) {
                        self.multiple(&ms_ray, r, ss, nu, &mut k_buf, &mut spectra);
                        self.project_values(rays, &spectra, &mut pixel);
                        let at = ((s * a.elevation_count + row) * sub_col.len() + cp) * width;
                        multiple[at..at + width].copy_from_slice(&pixel);
                    }
                }
            }
            progress.advance(1);
        }
        let grid = [
            a.sun_elevation_count,
            a.elevation_count,
            a.azimuth_count,
            width,
        ];
        add_interpolated(&multiple, &sub_col, grid, out);
    }

    /// One altitude's sky slab: [sun][row][column][channel].
    fn slab(&self, altitude_index: usize, slab: &mut [f32], progress: &dyn Progress) {
        let rays = Rays {
            directions: self.settings.axes,
            node_fractions: &[1.0],
            keep_nodes: false,
            multiple_column_step: self.settings.multiple_column_step,
        };
        self.trace(altitude_index, &rays, slab, progress);
    }

    /// One altitude of the aerial perspective: `fraction` [sun][row][column][node][XYZ channel]
    /// ([`aerial_fractions`] of the traced in-scatter). (The transmittance is not baked:
    /// `compress` computes it from the atmosphere, `aerial_compress::transmittance_grid`.)
    fn aerial_slab(
        &self,
        aerial: &AerialAxes,
        altitude_index: usize,
        fraction: &mut [f32],
        progress: &dyn Progress,
    ) {
        let a = &self.settings.axes;
        let nodes: Vec<f64> = (1..aerial.distance_count)
            .map(|q| aerial.node_fraction(q))
            .collect();
        let rays = Rays {
            directions: aerial.directions(a),
            node_fractions: &nodes,
            keep_nodes: true,
            multiple_column_step: self.settings.aerial_multiple_column_step,
        };
        let nch = self.weights.len();
        let width = rays.values() * nch;
        let d = &rays.directions;
        let mut radiance =
            vec![0.0f32; d.sun_elevation_count * d.elevation_count * d.azimuth_count * width];
        self.trace(altitude_index, &rays, &mut radiance, progress);
        // The fractions are of XYZ (never negative for a physical spectrum, so every partial
        // sum grows to the whole): linear sRGB is M · XYZ, so XYZ = M⁻¹ · rgb exactly.
        for v in radiance.chunks_exact_mut(3) {
            let xyz = crate::colour::linear_srgb_to_xyz([v[0] as f64, v[1] as f64, v[2] as f64]);
            for c in 0..3 {
                v[c] = xyz[c] as f32;
            }
        }
        for (values, f) in radiance
            .chunks_exact(width)
            .zip(fraction.chunks_exact_mut(nodes.len() * nch))
        {
            aerial_fractions(values, nch, &nodes, f);
        }
    }

    /// The aerial perspective of every altitude (progress phase "aerial perspective", one item
    /// per altitude and elevation row).
    fn aerial(&self, aerial: &AerialAxes, progress: &dyn Progress) -> AerialTable {
        let a = &self.settings.axes;
        progress.phase(
            "aerial perspective",
            (a.altitude_count * aerial.elevation_count) as u64,
        );
        let fraction_len = a.sun_elevation_count * aerial.columns();
        let mut fraction = vec![0.0f32; a.altitude_count * fraction_len];
        fraction
            .par_chunks_mut(fraction_len)
            .enumerate()
            .for_each(|(i, f)| self.aerial_slab(aerial, i, f, progress));
        AerialTable {
            axes: *aerial,
            fraction,
        }
    }
}

/// Adds the orders ≥ 2 computed at the columns `sub_col` ([sun][row][column'][width]) to every
/// column of `out` ([sun][row][column][width]), linear in the column index between them.
fn add_interpolated(multiple: &[f32], sub_col: &[usize], grid: [usize; 4], out: &mut [f32]) {
    let [suns, rows, columns, width] = grid;
    let col_map = interpolation_map(sub_col, 0, 0, columns);
    let nq = sub_col.len();
    for sr in 0..suns * rows {
        for (i, &(c0, c1, wc)) in col_map.iter().enumerate() {
            let dst = (sr * columns + i) * width;
            for ch in 0..width {
                let v = |c: usize| multiple[(sr * nq + c) * width + ch] as f64;
                out[dst + ch] += ((1.0 - wc) * v(c0) + wc * v(c1)) as f32;
            }
        }
    }
}

/// Largest channel ratio of a direction's whole-ray radiance below which a channel's fraction
/// is taken from the channel sums (its own ratio would be noise over a near-zero value).
const FRACTION_GUARD: f64 = 1e-4;

/// The fractions of one direction, `out` [node q][channel]: from `values` = the cumulative
/// in-scatter [q][channel] then the whole ray's radiance L_c (ground reflection included),
///   f_c(q) = L_in,c(0..d_q) / L_c,
/// or Σ_c L_in,c(0..d_q) / Σ_c L_c where L_c ≤ 10⁻⁴ max_c L_c (or ≤ 0), or d_q / D
/// (`node_fractions`) where Σ_c L_c ≤ 0 (a dark direction: any fraction reproduces it);
/// clamped to [0, 1] and made non-decreasing along q. A sky ray's last node is exactly 1 (its
/// whole ray is its last segment, bit for bit).
fn aerial_fractions(values: &[f32], nch: usize, node_fractions: &[f64], out: &mut [f32]) {
    let q_count = node_fractions.len();
    let whole = &values[q_count * nch..(q_count + 1) * nch];
    let largest = whole.iter().fold(0.0f64, |m, v| m.max(*v as f64));
    let whole_sum: f64 = whole.iter().map(|v| *v as f64).sum();
    let mut previous = vec![0.0f32; nch];
    for (q, (node, f)) in values
        .chunks_exact(nch)
        .zip(out.chunks_exact_mut(nch))
        .enumerate()
    {
        let node_sum: f64 = node.iter().map(|v| *v as f64).sum();
        for c in 0..nch {
            let l = whole[c] as f64;
            let ratio = if l > 0.0 && l > FRACTION_GUARD * largest {
                node[c] as f64 / l
            } else if whole_sum > 0.0 {
                node_sum / whole_sum
            } else {
                node_fractions[q]
            };
            f[c] = (ratio.clamp(0.0, 1.0) as f32).max(previous[c]);
        }
        previous.copy_from_slice(f);
    }
}

/// What a bake is, for budget messages.
pub fn bake_description(a: &TableAxes, channels: usize, aerial: Option<&AerialAxes>) -> String {
    let mut text = format!(
        "a bake of {} altitudes x {} sun elevations x {}x{} directions x {channels} channels ({:.3e} entries)",
        a.altitude_count,
        a.sun_elevation_count,
        a.azimuth_count,
        a.elevation_count,
        crate::budget::table_entries(a, channels)
    );
    if let Some(x) = aerial {
        text += &format!(
            " with an aerial perspective of {}x{} directions x {} distances ({:.3e} entries)",
            x.azimuth_count,
            x.elevation_count,
            x.distance_count,
            crate::budget::aerial_entries(a, x)
        );
    }
    text
}

/// The aerial perspective a bake makes: the settings' grid for an rgb table, else none.
pub fn baked_aerial(settings: &BakeSettings) -> Option<AerialAxes> {
    settings
        .aerial
        .filter(|_| settings.channels == ChannelSet::Rgb)
}

/// Bakes the table. Progress phases: "sky table" (one item per altitude and sky-map row), then
/// "aerial perspective" (one per altitude and aerial elevation row) if [`baked_aerial`], then
/// "off-grid reference" (one item) for an rgb table with `settings.offgrid`.
pub fn bake(
    engine: &SkyEngine,
    settings: &BakeSettings,
    progress: &dyn Progress,
) -> Result<SkyTable> {
    let mut settings = *settings;
    settings.axes.bottom_radius_m = engine.medium.bottom_radius_m;
    settings.axes.validate()?;
    let aerial = baked_aerial(&settings);
    if let Some(x) = &aerial {
        x.validate()?;
    }
    let top = crate::sky::VIEWPOINT_ALTITUDE_MAX_M;
    if settings.axes.altitude_max_m > top {
        return Err(crate::Error::invalid(
            "altitude range",
            format!(
                "{} m exceeds the highest viewpoint ({top} m)",
                settings.axes.altitude_max_m
            ),
        ));
    }
    let a = settings.axes;
    let nch = settings.channels.count();
    crate::budget::check(
        &bake_description(&a, nch, aerial.as_ref()),
        crate::budget::bake_bytes(&a, nch, aerial.as_ref()),
    )?;
    let weights = channel_weights(engine, settings.channels);
    let baker = Baker {
        engine,
        sun_table: engine.transmittance.spectral(&engine.medium),
        rules: Rules::new(
            settings
                .points_per_panel
                .max(settings.multiple_points_per_panel),
        ),
        weights,
        settings,
    };
    progress.phase("sky table", (a.altitude_count * a.elevation_count) as u64);
    let slab_len = a.sun_elevation_count * a.directions() * nch;
    let mut radiance = vec![0.0f32; a.altitude_count * slab_len];
    radiance
        .par_chunks_mut(slab_len)
        .enumerate()
        .for_each(|(i, slab)| baker.slab(i, slab, progress));
    let aerial = aerial.map(|x| baker.aerial(&x, progress));
    // Sun transmittance per channel, weighted by the solar spectrum.
    let solar = &engine.medium.solar_irradiance;
    let toa_irradiance: Vec<f64> = baker
        .weights
        .iter()
        .map(|w| w.iter().zip(solar).map(|(a, b)| a * b).sum())
        .collect();
    let mut sun_transmittance = Vec::with_capacity(a.rows() * nch);
    for ai in 0..a.altitude_count {
        for s in 0..a.sun_elevation_count {
            let t = engine.sun_transmittance(a.altitude_m(ai), a.sun_elevation_rad(s));
            sun_transmittance.extend(
                crate::spectrum::channel_transmittance(&baker.weights, solar, &t)
                    .iter()
                    .map(|v| *v as f32),
            );
        }
    }
    let offgrid = match (settings.channels, settings.offgrid) {
        (ChannelSet::Rgb, (skies, directions)) if skies > 0 => {
            progress.phase("off-grid reference", 1);
            let r = crate::eval::OffGridReference::solve(
                engine,
                &a,
                skies,
                directions,
                aerial.is_some(),
            )?;
            progress.advance(1);
            Some(r)
        }
        _ => None,
    };
    let config = &engine.medium.config;
    Ok(SkyTable {
        axes: a,
        channels: settings.channels,
        atmosphere_name: config.name.clone(),
        atmosphere_hash: config.hash(),
        atmosphere_toml: config.to_toml(),
        top_radius_m: engine.medium.top_radius_m,
        radiance,
        sun_transmittance,
        toa_irradiance,
        aerial,
        offgrid,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subsampling_keeps_ends_and_interpolates() {
        assert_eq!(subsample(0, 7, 2), vec![0, 2, 4, 6]);
        assert_eq!(subsample(0, 8, 2), vec![0, 2, 4, 6, 7]);
        let sub = subsample(4, 8, 2);
        let map = interpolation_map(&sub, 10, 4, 8);
        assert_eq!(map[0], (10, 11, 0.0));
        assert_eq!(map[1], (10, 11, 0.5));
        assert_eq!(map[3], (11, 12, 1.0));
    }
}
