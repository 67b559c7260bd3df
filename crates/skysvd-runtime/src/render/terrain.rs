//! Terrain under the sky, seen through the air: a procedural heightfield (or a flat ground)
//! ray-marched per pixel, lit by the sun and the sky at each point's own altitude, and fogged
//! by the model's aerial perspective (docs/rendering.md, "Terrain with aerial perspective").
//!
//! Frame: the camera's local east-north-up frame (x east, y north, z up). Terrain coordinates
//! (x, y) are metres east and north of the terrain's centre; the camera stands over
//! (`TerrainView::camera_x_m`, `camera_y_m`). The ground is the camera's tangent plane with the
//! Earth's curvature drop: a point at horizontal offset ρ from the camera lies ρ²/(2R) below the
//! plane for the same altitude, so a ray's altitude above the sphere at distance t is the
//! quadratic a(t) = h + t d_z + t² (d_x² + d_y²)/(2R), and far ridges sink below the horizon.
//!
//! Per pixel: the ray's first hit at distance d (exact for the bilinear heightfield: a
//! quadratic per grid cell, empty space skipped by a pyramid of maxima), the normal from
//! central differences, the sun and sky light there ([`SkyModel::surface_light`], tabulated
//! per frame), a shadow ray toward the sun, then
//!
//!   L_surface = albedo · (E_sun · max(0, n·s) · V + E_sky(n)) / π,
//!   L = L_surface · T(d) + L_in(d)       ([`AerialVolume::aerial_perspective`]).

use super::{basis, render_linear, Camera, Scene};
use crate::aerial::{AerialVolume, SurfaceLight};
use crate::error::{Error, Result};
use crate::geometry::distance_to_ground;
use crate::model::{SkyMap, SkyModel};
use rayon::prelude::*;
use std::f64::consts::PI;

/// The procedural heightfield shared by the CPU renderer and the WebGL viewer: ridged fractal
/// value noise, windowed to a disc ([`Self::height_m`], formula in docs/rendering.md).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TerrainParams {
    /// Selects the lattice values (any u32).
    pub seed: u32,
    /// Number of noise octaves, 1..=12; octave o has wavelength `scale_m` / 2^o.
    pub octaves: u32,
    /// Lattice spacing of the first octave, m (10 m … 1000 km).
    pub scale_m: f64,
    /// Largest possible height above the base, m (0 … 10 km); the default terrain's highest
    /// peak reaches 0.92 of it, its median ground 0.36.
    pub amplitude_m: f64,
    /// Altitude of the terrain's foot and of the flat ground around it, m (0 … 20 km).
    pub base_altitude_m: f64,
    /// Radius of the disc the mountains stand on, m (1 km … 500 km); the heights fade to the
    /// base over its outer quarter.
    pub radius_m: f64,
}

impl Default for TerrainParams {
    /// The docs' terrain: ranges 24 km apart, peaks up to 3.7 km, a 120 km wide disc.
    fn default() -> Self {
        TerrainParams {
            seed: 7,
            octaves: 7,
            scale_m: 24e3,
            amplitude_m: 4000.0,
            base_altitude_m: 0.0,
            radius_m: 60e3,
        }
    }
}

/// Chris Wellons' "lowbias32" integer hash (u32 arithmetic wrapping):
/// x ^= x >> 16; x *= 0x7feb352d; x ^= x >> 15; x *= 0x846ca68b; x ^= x >> 16.
#[inline]
pub fn lowbias32(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^= x >> 16;
    x
}

/// Lattice value of octave key `key` at integer point (i, j), in [−1, 1):
/// v = (lowbias32(lowbias32(u32(i) ^ key) ^ u32(j)) >> 8) / 2²³ − 1, with u32(i) the two's
/// complement bits of i (24 bits, so the value is exact in f32 as well).
#[inline]
fn lattice(key: u32, i: i64, j: i64) -> f64 {
    let h = lowbias32(lowbias32(i as i32 as u32 ^ key) ^ j as i32 as u32);
    (h >> 8) as f64 / (1u32 << 23) as f64 - 1.0
}

/// Quintic fade t³(t(6t − 15) + 10): C² joins between lattice cells.
#[inline]
fn fade(t: f64) -> f64 {
    t * t * t * (t * (t * 6.0 - 15.0) + 10.0)
}

/// Value noise in [−1, 1): the four lattice values around (u, v) blended by the faded
/// fractional parts.
fn value_noise(key: u32, u: f64, v: f64) -> f64 {
    let (fu, fv) = (u.floor(), v.floor());
    let (i, j) = (fu as i64, fv as i64);
    let (su, sv) = (fade(u - fu), fade(v - fv));
    let bottom = lattice(key, i, j) + su * (lattice(key, i + 1, j) - lattice(key, i, j));
    let top = lattice(key, i, j + 1) + su * (lattice(key, i + 1, j + 1) - lattice(key, i, j + 1));
    bottom + sv * (top - bottom)
}

/// Smoothstep t²(3 − 2t) of t clamped to [0, 1].
#[inline]
fn smoothstep(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

impl TerrainParams {
    /// Checks every parameter (finite, in range), naming the one that is wrong.
    pub fn validate(&self) -> Result<()> {
        let check = |name: &str, v: f64, lo: f64, hi: f64, unit: &str| {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(Error::invalid(
                    name,
                    format!(
                        "{} {unit} is outside {}..={} {unit}",
                        crate::numbers::num(v),
                        lo,
                        hi
                    ),
                ))
            }
        };
        if !(1..=12).contains(&self.octaves) {
            return Err(Error::invalid(
                "terrain octaves",
                format!("{} is outside 1..=12", self.octaves),
            ));
        }
        check("terrain scale", self.scale_m, 10.0, 1e6, "m")?;
        check("terrain amplitude", self.amplitude_m, 0.0, 10e3, "m")?;
        check(
            "terrain base altitude",
            self.base_altitude_m,
            0.0,
            20e3,
            "m",
        )?;
        check("terrain radius", self.radius_m, 1e3, 500e3, "m")?;
        let side = self.grid_side();
        if side > MAX_GRID_SIDE {
            return Err(Error::invalid(
                "terrain",
                format!(
                    "its sampling grid would be {side} × {side} ({} m apart); at most {MAX_GRID_SIDE} per side: fewer octaves, a larger scale or a smaller radius",
                    crate::numbers::num(self.grid_spacing_m())
                ),
            ));
        }
        Ok(())
    }

    /// Ridged fractal noise in [0, 1] at (x, y) m (no window):
    ///
    ///   p₀ = (x, y) / scale,  p_{o+1} = (1.6 p_x − 1.2 p_y, 1.2 p_x + 1.6 p_y)   (×2, turned 36.87°)
    ///   r_o = (1 − |noise_o(p_o)|)²,  key_o = lowbias32(seed ^ (o · 0x9e3779b9))
    ///   w₀ = 1, w_o = r_{o−1}  (valleys stay smooth, ridges gather detail)
    ///   ridged = Σ_o 2^−o w_o r_o / Σ_o 2^−o.
    pub fn ridged(&self, x_m: f64, y_m: f64) -> f64 {
        let (mut u, mut v) = (x_m / self.scale_m, y_m / self.scale_m);
        let (mut sum, mut norm, mut amplitude, mut weight) = (0.0, 0.0, 1.0, 1.0);
        for o in 0..self.octaves {
            let key = lowbias32(self.seed ^ o.wrapping_mul(0x9e37_79b9));
            let r = (1.0 - value_noise(key, u, v).abs()).powi(2);
            sum += amplitude * weight * r;
            norm += amplitude;
            weight = r;
            amplitude *= 0.5;
            (u, v) = (1.6 * u - 1.2 * v, 1.2 * u + 1.6 * v);
        }
        sum / norm
    }

    /// Height above the base, m: amplitude · window(ρ) · ridged(x, y), with ρ = √(x² + y²) and
    /// window(ρ) = smoothstep((radius − ρ) / (radius / 4)) (1 inside 3/4 of the radius, 0
    /// beyond it).
    pub fn height_m(&self, x_m: f64, y_m: f64) -> f64 {
        let window = smoothstep((self.radius_m - x_m.hypot(y_m)) / (0.25 * self.radius_m));
        if window == 0.0 {
            return 0.0;
        }
        self.amplitude_m * window * self.ridged(x_m, y_m)
    }

    /// Spacing of the render's sampling grid: four samples per wavelength of the finest octave.
    pub fn grid_spacing_m(&self) -> f64 {
        self.scale_m / 2f64.powi(self.octaves as i32 - 1) / 4.0
    }

    /// Samples per side of the sampling grid, which spans [−radius, radius]².
    pub fn grid_side(&self) -> usize {
        (2.0 * self.radius_m / self.grid_spacing_m()).ceil() as usize + 1
    }
}

/// Most samples per side of a terrain's grid (4097² f32: 67 MB).
pub const MAX_GRID_SIDE: usize = 4097;

/// A ground to draw: a sampled heightfield standing on a flat ground, or the flat ground alone.
#[derive(Debug, Clone)]
pub struct Terrain {
    /// The heightfield's parameters; `None` for a flat ground.
    pub params: Option<TerrainParams>,
    /// Altitude of the flat ground (a heightfield's base), m.
    pub ground_altitude_m: f64,
    /// Lambertian albedo per linear-sRGB channel.
    pub albedo: [f32; 3],
    grid: Grid,
}

/// Altitudes (m) sampled on a square grid with a pyramid of maxima: the surface is their
/// bilinear interpolant inside the grid and the flat ground outside.
#[derive(Debug, Clone, Default)]
struct Grid {
    side: usize,
    spacing_m: f64,
    inverse_spacing: f64,
    /// Terrain coordinate of sample 0 on both axes.
    start_m: f64,
    /// `[y][x]`.
    altitude_m: Vec<f32>,
    /// Nodes per side of each pyramid level: level 0 the (side − 1)² cells, level k + 1
    /// halving level k (rounded up) down to one node.
    counts: Vec<usize>,
    /// `[level][y][x]`: the largest sample under each node of levels 1…, its border samples
    /// included (level 0's are the four corners of a cell, read in place).
    max_m: Vec<Vec<f32>>,
    top_m: f64,
}

/// The albedo of the docs' terrain: grey 0.1, as the `earth` atmosphere's ground, so that the
/// model's own ground (its sky map below the horizon) and the drawn ground agree.
pub const DEFAULT_ALBEDO: [f32; 3] = [0.1; 3];

fn check_albedo(albedo: [f32; 3]) -> Result<()> {
    if albedo.iter().all(|a| (0.0..=1.0).contains(a)) {
        Ok(())
    } else {
        Err(Error::invalid(
            "terrain albedo",
            format!("{albedo:?}: each channel must lie in 0..=1"),
        ))
    }
}

impl Terrain {
    /// Samples `params`' heightfield on its grid (once; reuse the terrain for every frame).
    pub fn heightfield(params: TerrainParams, albedo: [f32; 3]) -> Result<Self> {
        params.validate()?;
        check_albedo(albedo)?;
        let side = params.grid_side();
        let spacing_m = params.grid_spacing_m();
        let start_m = -params.radius_m;
        let mut altitude_m = vec![0.0f32; side * side];
        altitude_m
            .par_chunks_mut(side)
            .enumerate()
            .for_each(|(j, row)| {
                let y = start_m + j as f64 * spacing_m;
                for (i, a) in row.iter_mut().enumerate() {
                    let x = start_m + i as f64 * spacing_m;
                    *a = (params.base_altitude_m + params.height_m(x, y)) as f32;
                }
            });
        let (counts, max_m) = pyramid(&altitude_m, side);
        let top_m = max_m.last().map_or(f32::MIN, |m| m[0]) as f64;
        Ok(Terrain {
            params: Some(params),
            ground_altitude_m: params.base_altitude_m,
            albedo,
            grid: Grid {
                side,
                spacing_m,
                inverse_spacing: 1.0 / spacing_m,
                start_m,
                altitude_m,
                counts,
                max_m,
                top_m,
            },
        })
    }

    /// A flat ground at `altitude_m` (0 … 20 km) to the horizon.
    pub fn plane(altitude_m: f64, albedo: [f32; 3]) -> Result<Self> {
        if !(altitude_m.is_finite() && (0.0..=20e3).contains(&altitude_m)) {
            return Err(Error::invalid(
                "ground plane",
                format!(
                    "{} m is outside 0..=20000 m",
                    crate::numbers::num(altitude_m)
                ),
            ));
        }
        check_albedo(albedo)?;
        Ok(Terrain {
            params: None,
            ground_altitude_m: altitude_m,
            albedo,
            grid: Grid::default(),
        })
    }

    /// Bytes a heightfield's grid takes (for memory checks before building it).
    pub fn grid_bytes(params: &TerrainParams) -> f64 {
        let side = params.grid_side() as f64;
        // The samples, and a third as much again for the pyramid.
        side * side * 4.0 * (1.0 + 1.0 / 3.0)
    }

    /// Highest altitude of the surface, m.
    pub fn top_m(&self) -> f64 {
        if self.params.is_some() {
            self.grid.top_m
        } else {
            self.ground_altitude_m
        }
    }

    /// Altitude of the surface as drawn at terrain point (x, y), m: the bilinear interpolant of
    /// the grid inside it, the flat ground outside.
    pub fn altitude_m(&self, x_m: f64, y_m: f64) -> f64 {
        let g = &self.grid;
        if self.params.is_none() {
            return self.ground_altitude_m;
        }
        let (u, v) = (
            (x_m - g.start_m) / g.spacing_m,
            (y_m - g.start_m) / g.spacing_m,
        );
        let last = (g.side - 1) as f64;
        if !(u >= 0.0 && v >= 0.0 && u <= last && v <= last) {
            return self.ground_altitude_m;
        }
        let (i, j) = ((u as usize).min(g.side - 2), (v as usize).min(g.side - 2));
        let (fu, fv) = (u - i as f64, v - j as f64);
        let h = |i: usize, j: usize| g.altitude_m[j * g.side + i] as f64;
        let bottom = h(i, j) + fu * (h(i + 1, j) - h(i, j));
        let top = h(i, j + 1) + fu * (h(i + 1, j + 1) - h(i, j + 1));
        bottom + fv * (top - bottom)
    }

    /// Gradient (∂a/∂x, ∂a/∂y) of the drawn surface by central differences one grid spacing
    /// either side: continuous across cells (the interpolant itself has kinks there).
    pub fn gradient(&self, x_m: f64, y_m: f64) -> [f64; 2] {
        if self.params.is_none() {
            return [0.0; 2];
        }
        let e = self.grid.spacing_m;
        [
            (self.altitude_m(x_m + e, y_m) - self.altitude_m(x_m - e, y_m)) / (2.0 * e),
            (self.altitude_m(x_m, y_m + e) - self.altitude_m(x_m, y_m - e)) / (2.0 * e),
        ]
    }

    /// The first distance t in [0, `t_max`] at which `ray` meets the surface (its altitude
    /// falls to the surface's), or `None`. Exact for the bilinear heightfield.
    pub fn intersect(&self, ray: &TerrainRay, t_max: f64) -> Option<f64> {
        if self.params.is_some() {
            if let Some(t) = self.intersect_grid(ray, t_max) {
                return Some(t);
            }
        }
        // The flat ground: the first t where a(t) ≤ its altitude.
        below(ray.altitude, self.ground_altitude_m)
            .filter(|(_, hi)| *hi >= 0.0)
            .map(|(lo, _)| lo.max(0.0))
            .filter(|t| *t <= t_max)
    }

    /// The brute-force reference of [`Self::intersect`]: steps of `step_m` along the ray until
    /// its altitude is at or below the surface's, then bisection (for tests).
    pub fn intersect_reference(&self, ray: &TerrainRay, t_max: f64, step_m: f64) -> Option<f64> {
        let gap = |t: f64| {
            let ([x, y], a) = ray.at(t);
            a - self.altitude_m(x, y)
        };
        let top = self.top_m();
        let mut t = 0.0;
        while t <= t_max {
            if gap(t) <= 0.0 {
                if t == 0.0 {
                    return Some(0.0);
                }
                let (mut lo, mut hi) = (t - step_m, t);
                for _ in 0..60 {
                    let mid = 0.5 * (lo + hi);
                    if gap(mid) <= 0.0 {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                return Some(hi);
            }
            let a = ray.altitude;
            // Above every peak and climbing: no later hit.
            if a[0] + t * (a[1] + a[2] * t) > top && a[1] + 2.0 * a[2] * t >= 0.0 {
                return None;
            }
            t += step_m;
        }
        None
    }

    /// The first hit of the heightfield's grid in [0, `t_max`]: the ray's span inside the
    /// grid's square and below its highest sample, then down the pyramid.
    fn intersect_grid(&self, ray: &TerrainRay, t_max: f64) -> Option<f64> {
        let g = &self.grid;
        let end = g.start_m + (g.side - 1) as f64 * g.spacing_m;
        let (mut t0, mut t1) = (0.0f64, t_max);
        for k in 0..2 {
            let (o, d) = (ray.origin_m[k], ray.horizontal[k]);
            if d == 0.0 {
                if !(g.start_m..=end).contains(&o) {
                    return None;
                }
            } else {
                let (a, b) = ((g.start_m - o) / d, (end - o) / d);
                t0 = t0.max(a.min(b));
                t1 = t1.min(a.max(b));
            }
        }
        let (lo, hi) = below(ray.altitude, g.top_m)?;
        t0 = t0.max(lo);
        t1 = t1.min(hi);
        // Every point is at or above the flat ground: the ray meets the surface before it
        // goes below that (this bounds a vertical ray, which no side of the grid does).
        if let Some((ground, _)) = below(ray.altitude, self.ground_altitude_m) {
            t1 = t1.min(ground.max(0.0));
        }
        if t0 > t1 {
            return None;
        }
        self.descend(ray, g.counts.len() - 1, 0, 0, t0, t1)
    }

    /// The first hit within node (i, j) of pyramid level `level` over t ∈ [ta, tb] (the
    /// ray's span inside the node): none if the ray stays above the node's maximum there;
    /// else its children in the order the ray crosses them (split at the node's middle lines),
    /// down to the cells.
    fn descend(
        &self,
        ray: &TerrainRay,
        level: usize,
        i: usize,
        j: usize,
        ta: f64,
        tb: f64,
    ) -> Option<f64> {
        if level == 0 {
            return self.cell_hit(ray, i, j, ta, tb);
        }
        let g = &self.grid;
        if ray.min_altitude(ta, tb) > g.max_m[level][j * g.counts[level] + i] as f64 {
            return None;
        }
        let half_m = (1usize << (level - 1)) as f64 * g.spacing_m;
        let middle = [
            g.start_m + (2 * i + 1) as f64 * half_m,
            g.start_m + (2 * j + 1) as f64 * half_m,
        ];
        let mut splits = [tb; 2];
        for k in 0..2 {
            // (A zero component has an infinite inverse: no split.)
            let t = (middle[k] - ray.origin_m[k]) * ray.inverse[k];
            if t > ta && t < tb {
                splits[k] = t;
            }
        }
        if splits[0] > splits[1] {
            splits.swap(0, 1);
        }
        let children = g.counts[level - 1];
        let mut s0 = ta;
        for (n, s1) in [splits[0], splits[1], tb].into_iter().enumerate() {
            if n > 0 && s1 <= s0 {
                continue;
            }
            // The child holding the sub-span's midpoint.
            let (p, _) = ray.at(0.5 * (s0 + s1));
            let (ci, cj) = (
                2 * i + (p[0] >= middle[0]) as usize,
                2 * j + (p[1] >= middle[1]) as usize,
            );
            if ci < children && cj < children {
                if let Some(t) = self.descend(ray, level - 1, ci, cj, s0, s1) {
                    return Some(t);
                }
            }
            s0 = s1;
        }
        None
    }

    /// The first t in [ta, tb] where the ray meets cell (i, j)'s bilinear patch: both sides are
    /// quadratics in s = t − ta, so their difference A s² + B s + C is solved exactly.
    fn cell_hit(&self, ray: &TerrainRay, i: usize, j: usize, ta: f64, tb: f64) -> Option<f64> {
        let g = &self.grid;
        let h = |i: usize, j: usize| g.altitude_m[j * g.side + i] as f64;
        let (h00, h10, h01, h11) = (h(i, j), h(i + 1, j), h(i, j + 1), h(i + 1, j + 1));
        if ray.min_altitude(ta, tb) > h00.max(h10).max(h01).max(h11) {
            return None;
        }
        let ([x, y], a) = ray.at(ta);
        let (u, v) = (
            (x - g.start_m) * g.inverse_spacing - i as f64,
            (y - g.start_m) * g.inverse_spacing - j as f64,
        );
        let (du, dv) = (
            ray.horizontal[0] * g.inverse_spacing,
            ray.horizontal[1] * g.inverse_spacing,
        );
        // Surface: h00 + e_x u + e_y v + k u v along u = u₀ + du s, v = v₀ + dv s.
        let (ex, ey, k) = (h10 - h00, h01 - h00, h00 - h10 - h01 + h11);
        let [_, a1, a2] = ray.altitude;
        let c = a - (h00 + ex * u + ey * v + k * u * v);
        let b = (a1 + 2.0 * a2 * ta) - (ex * du + ey * dv + k * (u * dv + v * du));
        let q = a2 - k * du * dv;
        first_root(q, b, c, tb - ta).map(|s| ta + s)
    }
}

/// The pyramid of maxima over a side × side grid of samples: (nodes per side per level, the
/// maxima of levels 1…; level 0 is left empty). A node of level k covers cells
/// [2^k i, 2^k (i + 1)) × [2^k j, 2^k (j + 1)) and the samples on their corners.
fn pyramid(altitude_m: &[f32], side: usize) -> (Vec<usize>, Vec<Vec<f32>>) {
    let mut counts = vec![side - 1];
    let mut max_m = vec![vec![]];
    while *counts.last().unwrap_or(&1) > 1 {
        let finer = *counts.last().unwrap_or(&1);
        let n = finer.div_ceil(2);
        let level: Vec<f32> = (0..n * n)
            .map(|k| {
                let (j, i) = (k / n, k % n);
                let mut m = f32::MIN;
                for b in 0..2 {
                    for a in 0..2 {
                        let (ci, cj) = (2 * i + a, 2 * j + b);
                        if ci >= finer || cj >= finer {
                            continue;
                        }
                        m = m.max(if counts.len() == 1 {
                            // A cell: its four corner samples.
                            let at = |x: usize, y: usize| altitude_m[y * side + x];
                            at(ci, cj)
                                .max(at(ci + 1, cj))
                                .max(at(ci, cj + 1))
                                .max(at(ci + 1, cj + 1))
                        } else {
                            max_m[max_m.len() - 1][cj * finer + ci]
                        });
                    }
                }
                m
            })
            .collect();
        counts.push(n);
        max_m.push(level);
    }
    (counts, max_m)
}

/// Smallest s in [0, len] with A s² + B s + C ≤ 0 (the first crossing, C > 0 at the start),
/// or 0 if C ≤ 0.
fn first_root(a: f64, b: f64, c: f64, len: f64) -> Option<f64> {
    if c <= 0.0 {
        return Some(0.0);
    }
    let scale = a.abs() * len * len;
    let roots: [f64; 2] = if scale <= 1e-12 * (b.abs() * len + c) {
        // Linear within rounding.
        [if b < 0.0 { -c / b } else { f64::NAN }, f64::NAN]
    } else {
        let disc = b * b - 4.0 * a * c;
        if disc < 0.0 {
            return None;
        }
        let q = -0.5 * (b + disc.sqrt().copysign(b));
        [q / a, if q != 0.0 { c / q } else { f64::NAN }]
    };
    roots
        .into_iter()
        .filter(|s| (0.0..=len).contains(s))
        .min_by(f64::total_cmp)
}

/// The interval of t where a₀ + a₁ t + a₂ t² ≤ `level` (a₂ ≥ 0), unbounded ends as ±∞;
/// `None` if there is none.
fn below(a: [f64; 3], level: f64) -> Option<(f64, f64)> {
    let [a0, a1, a2] = a;
    let c = a0 - level;
    if a2 == 0.0 {
        return match (a1 == 0.0, a1 < 0.0) {
            (true, _) => (c <= 0.0).then_some((f64::NEG_INFINITY, f64::INFINITY)),
            (false, true) => Some((-c / a1, f64::INFINITY)),
            (false, false) => Some((f64::NEG_INFINITY, -c / a1)),
        };
    }
    let disc = a1 * a1 - 4.0 * a2 * c;
    if disc < 0.0 {
        return None;
    }
    let q = -0.5 * (a1 + disc.sqrt().copysign(a1));
    if q == 0.0 {
        return Some((0.0, 0.0));
    }
    let (r1, r2) = (q / a2, c / q);
    Some((r1.min(r2), r1.max(r2)))
}

/// A straight ray in the camera's frame, parametrised by distance t (m): horizontal terrain
/// position origin + t · horizontal, altitude above the sphere a₀ + a₁ t + a₂ t².
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TerrainRay {
    pub origin_m: [f64; 2],
    pub horizontal: [f64; 2],
    pub altitude: [f64; 3],
    /// 1 / horizontal (±∞ for a zero component), for the march's crossings.
    inverse: [f64; 2],
    /// Where the altitude is lowest (the parabola's vertex; ±∞ for a monotone ray).
    lowest_t: f64,
}

impl TerrainRay {
    /// A view ray from the camera (terrain position `camera_m`, altitude `altitude_m`) along
    /// the unit direction `d`, over a sphere of radius `radius_m`: a(t) = h + t d_z +
    /// t² (d_x² + d_y²) / (2R).
    pub fn from_camera(camera_m: [f64; 2], altitude_m: f64, d: [f64; 3], radius_m: f64) -> Self {
        TerrainRay::new(
            camera_m,
            [d[0], d[1]],
            [
                altitude_m,
                d[2],
                (d[0] * d[0] + d[1] * d[1]) / (2.0 * radius_m),
            ],
        )
    }

    /// A ray from a point of altitude `altitude_m` at terrain position `point_m` along the unit
    /// direction `d` of the camera's frame, the curvature drop still measured from the camera at
    /// `camera_m`: a(t) = h_p + t (d_z + (p − c)·d_h / R) + t² |d_h|² / (2R).
    pub fn from_point(
        point_m: [f64; 2],
        altitude_m: f64,
        d: [f64; 3],
        camera_m: [f64; 2],
        radius_m: f64,
    ) -> Self {
        let offset = [point_m[0] - camera_m[0], point_m[1] - camera_m[1]];
        TerrainRay::new(
            point_m,
            [d[0], d[1]],
            [
                altitude_m,
                d[2] + (offset[0] * d[0] + offset[1] * d[1]) / radius_m,
                (d[0] * d[0] + d[1] * d[1]) / (2.0 * radius_m),
            ],
        )
    }

    /// (terrain position, altitude) at distance t.
    #[inline]
    pub fn at(&self, t: f64) -> ([f64; 2], f64) {
        let [a0, a1, a2] = self.altitude;
        (
            [
                self.origin_m[0] + t * self.horizontal[0],
                self.origin_m[1] + t * self.horizontal[1],
            ],
            a0 + t * (a1 + a2 * t),
        )
    }

    /// Lowest altitude over t ∈ [ta, tb] (a convex parabola: an end or its vertex).
    #[inline]
    fn min_altitude(&self, ta: f64, tb: f64) -> f64 {
        let [a0, a1, a2] = self.altitude;
        let t = self.lowest_t.max(ta).min(tb);
        a0 + t * (a1 + a2 * t)
    }

    /// Fills the derived fields from the others.
    fn new(origin_m: [f64; 2], horizontal: [f64; 2], altitude: [f64; 3]) -> Self {
        let [_, a1, a2] = altitude;
        TerrainRay {
            origin_m,
            horizontal,
            altitude,
            inverse: horizontal.map(|d| 1.0 / d),
            lowest_t: if a2 > 0.0 {
                -a1 / (2.0 * a2)
            } else if a1 >= 0.0 {
                f64::NEG_INFINITY
            } else {
                f64::INFINITY
            },
        }
    }
}

/// Where the camera stands and what a terrain render includes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TerrainView {
    /// The camera's terrain position, m east and north of the terrain's centre.
    pub camera_x_m: f64,
    pub camera_y_m: f64,
    /// The camera's altitude, m.
    pub altitude_m: f64,
    /// Fog the surface by the aerial perspective (false: the bare surface radiance, for
    /// comparisons and timing).
    pub aerial: bool,
    /// Trace a shadow ray toward the sun from each lit point of a heightfield.
    pub shadows: bool,
}

/// A pixel's view ray where it meets the ground, and the geometry its shading needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint {
    /// Distance from the camera along the view ray, m.
    pub distance_m: f64,
    /// The point's altitude, m.
    pub altitude_m: f64,
    /// The view ray's azimuth relative to the sun and its elevation at the camera, rad.
    pub view_azimuth_rad: f64,
    pub view_elevation_rad: f64,
    /// The surface normal in the point's own east-north-up frame.
    pub normal: [f64; 3],
    /// The sun's elevation above the point's own horizon, rad.
    pub sun_elevation_rad: f64,
    /// max(0, n·s), 0 where the shadow ray meets the terrain.
    pub sun_cosine: f64,
}

impl TerrainView {
    /// Checks the camera stands above the surface (by at least a metre) and its values are
    /// finite.
    pub fn validate(&self, terrain: &Terrain) -> Result<()> {
        let (x, y, h) = (self.camera_x_m, self.camera_y_m, self.altitude_m);
        if !(x.is_finite() && y.is_finite() && h.is_finite()) {
            return Err(Error::invalid(
                "camera",
                "its terrain position and altitude must be finite",
            ));
        }
        let ground = terrain.altitude_m(x, y);
        if h < ground + 1.0 {
            return Err(Error::invalid(
                "camera",
                format!(
                    "at {} m it is not above the ground's {} m at its position: raise the altitude or move it",
                    crate::numbers::num(h),
                    crate::numbers::num(ground.round())
                ),
            ));
        }
        Ok(())
    }

    /// The surface point the unit world direction `d` sees, if any: first hit, normal, the
    /// sun's local elevation and shadow.
    ///
    /// The point's own zenith is tilted from the camera's by its horizontal offset ρ⃗ over R:
    /// up_p = normalise(ρ⃗/R, 1), so the sun's local elevation is asin(s · up_p). The normal in
    /// the camera's frame is normalise(−∇a + ρ⃗/R, 1) (the surface with its curvature drop),
    /// giving n·s; in the point's own frame it is normalise(−∇a, 1) (for the sky's irradiance).
    pub fn surface_point(
        &self,
        terrain: &Terrain,
        scene: &Scene,
        radius_m: f64,
        d: [f64; 3],
    ) -> Option<SurfacePoint> {
        let camera = [self.camera_x_m, self.camera_y_m];
        let ray = TerrainRay::from_camera(camera, self.altitude_m, d, radius_m);
        let t = terrain.intersect(&ray, f64::INFINITY)?;
        let (p, altitude_m) = ray.at(t);
        let rho = [(p[0] - camera[0]) / radius_m, (p[1] - camera[1]) / radius_m];
        let g = terrain.gradient(p[0], p[1]);
        let s = crate::convention::direction(scene.sun_azimuth_rad, scene.sun_elevation_rad);
        let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        let unit = |v: [f64; 3]| {
            let n = dot(v, v).sqrt();
            v.map(|x| x / n)
        };
        let up = unit([rho[0], rho[1], 1.0]);
        let world_normal = unit([rho[0] - g[0], rho[1] - g[1], 1.0]);
        let mut sun_cosine = dot(world_normal, s).max(0.0);
        if sun_cosine > 0.0 && self.shadows && terrain.params.is_some() {
            // Half a metre above the surface, so the ray does not meet its own cell.
            let shadow = TerrainRay::from_point(p, altitude_m + 0.5, s, camera, radius_m);
            if terrain.intersect_grid(&shadow, f64::INFINITY).is_some() {
                sun_cosine = 0.0;
            }
        }
        let (bearing, elevation) = crate::convention::angles(d);
        Some(SurfacePoint {
            distance_m: t,
            altitude_m,
            view_azimuth_rad: crate::convention::relative_azimuth(bearing, scene.sun_azimuth_rad),
            view_elevation_rad: elevation,
            normal: unit([-g[0], -g[1], 1.0]),
            sun_elevation_rad: dot(s, up).clamp(-1.0, 1.0).asin(),
            sun_cosine,
        })
    }
}

/// Points per axis of a frame's [`SurfaceLightTable`].
pub const LIGHT_TABLE_POINTS: usize = 33;

/// Equally spaced values along one axis of a [`SurfaceLightTable`].
#[derive(Debug, Clone, Copy, PartialEq)]
struct Levels {
    first: f64,
    step: f64,
    count: usize,
}

impl Levels {
    /// `count` values from `lo` to `hi`, or the one value `lo` if `hi ≤ lo`.
    fn new(lo: f64, hi: f64, count: usize) -> Self {
        let count = if hi > lo { count.max(2) } else { 1 };
        Levels {
            first: lo,
            step: if count > 1 {
                (hi - lo) / (count - 1) as f64
            } else {
                0.0
            },
            count,
        }
    }
    fn value(&self, i: usize) -> f64 {
        self.first + self.step * i as f64
    }
    /// (lower index, weight of the next) of x, clamped to the ends.
    fn bracket(&self, x: f64) -> (usize, f64) {
        if self.count < 2 {
            return (0, 0.0);
        }
        let u = ((x - self.first) / self.step).clamp(0.0, (self.count - 1) as f64);
        let u = if u.is_nan() { 0.0 } else { u };
        let i = (u as usize).min(self.count - 2);
        (i, u - i as f64)
    }
}

/// The surface light of one frame on a grid of point altitudes × local sun elevations,
/// bilinear between the nodes: terrain pixels read it instead of calling
/// [`SkyModel::surface_light`] each (which costs ≈ 0.5 µs).
#[derive(Debug, Clone)]
pub struct SurfaceLightTable {
    altitudes: Levels,
    suns: Levels,
    /// `[altitude][sun]`.
    lights: Vec<SurfaceLight>,
}

impl SurfaceLightTable {
    /// Tabulates `light(altitude, sun elevation)` over the altitudes of `terrain` and the sun
    /// elevations its visible points can see: the scene's, tilted by at most the farthest
    /// visible ground's offset over R, reach = √(2R(h − g)) + √(2R(top − g)) (the camera's
    /// horizon on the ground g plus a peak's), `points` nodes per axis.
    pub fn new(
        terrain: &Terrain,
        view: &TerrainView,
        scene: &Scene,
        radius_m: f64,
        points: usize,
        light: impl Fn(f64, f64) -> Result<SurfaceLight>,
    ) -> Result<Self> {
        let g = terrain.ground_altitude_m;
        let top = terrain.top_m();
        let reach_m = (2.0 * radius_m * (view.altitude_m - g).max(0.0)).sqrt()
            + (2.0 * radius_m * (top - g)).sqrt();
        let tilt = reach_m / radius_m;
        let altitudes = Levels::new(g, top, points);
        let suns = Levels::new(
            scene.sun_elevation_rad - tilt,
            scene.sun_elevation_rad + tilt,
            points,
        );
        let mut lights = Vec::with_capacity(altitudes.count * suns.count);
        for i in 0..altitudes.count {
            for j in 0..suns.count {
                lights.push(light(altitudes.value(i), suns.value(j))?);
            }
        }
        Ok(SurfaceLightTable {
            altitudes,
            suns,
            lights,
        })
    }

    /// Bilinear in (altitude, sun elevation), clamped to the table's ends.
    pub fn at(&self, altitude_m: f64, sun_elevation_rad: f64) -> SurfaceLight {
        let (i, wi) = self.altitudes.bracket(altitude_m);
        let (j, wj) = self.suns.bracket(sun_elevation_rad);
        let n = self.suns.count;
        let next = |k: usize, count: usize| (k + 1).min(count - 1);
        let mut out = SurfaceLight {
            sun_transmittance: [0.0; 3],
            sun_irradiance: [0.0; 3],
            sky_sh9_sun_frame: [[0.0; 3]; 9],
        };
        for (a, wa) in [(i, 1.0 - wi), (next(i, self.altitudes.count), wi)] {
            for (s, ws) in [(j, 1.0 - wj), (next(j, n), wj)] {
                let w = (wa * ws) as f32;
                let l = &self.lights[a * n + s];
                for c in 0..3 {
                    out.sun_transmittance[c] += w * l.sun_transmittance[c];
                    out.sun_irradiance[c] += w * l.sun_irradiance[c];
                    for k in 0..9 {
                        out.sky_sh9_sun_frame[k][c] += w * l.sky_sh9_sun_frame[k][c];
                    }
                }
            }
        }
        out
    }
}

/// Radiance leaving a Lambertian surface, W·m⁻²·sr⁻¹:
/// albedo · (E_sun · cos_sun + E_sky) / π, with E_sun the transmitted solar irradiance on a
/// surface facing the sun, cos_sun = max(0, n·s) (0 in shadow) and E_sky the sky's irradiance
/// on the normal.
pub fn surface_radiance(
    albedo: [f32; 3],
    sun_irradiance: [f32; 3],
    sun_cosine: f64,
    sky_irradiance: [f32; 3],
) -> [f32; 3] {
    [0, 1, 2].map(|c| {
        albedo[c] * (sun_irradiance[c] * sun_cosine as f32 + sky_irradiance[c].max(0.0)) / PI as f32
    })
}

/// The distance at which to read the aerial perspective of a surface hit at `distance_m`: just
/// short of where the view ray (altitude, elevation) meets the sphere of radius `radius_m`, if
/// it does. The surface stands in front of the sky's ground, so the segment must not include
/// that ground's reflection (the aerial perspective's whole-ray value does).
pub fn aerial_distance_m(
    radius_m: f64,
    altitude_m: f64,
    elevation_rad: f64,
    distance_m: f64,
) -> f64 {
    match distance_to_ground(
        radius_m,
        radius_m + altitude_m.max(0.0),
        elevation_rad.sin(),
    ) {
        Some(ground) => distance_m.min(ground * (1.0 - 1e-6)),
        None => distance_m,
    }
}

/// A frame of linear radiance: the sky of `map` (as [`render_linear`]), and the terrain where
/// rays meet it, lit by `model`'s surface light and fogged by `volume` (one sky map and one
/// aerial volume per frame, at the camera's altitude and sun). Rows in parallel.
pub fn render_terrain_linear(
    model: &SkyModel,
    map: &SkyMap,
    volume: &AerialVolume,
    scene: &Scene,
    camera: &Camera,
    terrain: &Terrain,
    view: &TerrainView,
) -> Result<Vec<[f32; 3]>> {
    view.validate(terrain)?;
    let radius_m = map.axes.bottom_radius_m;
    let light = SurfaceLightTable::new(
        terrain,
        view,
        scene,
        radius_m,
        LIGHT_TABLE_POINTS,
        |h, sun| model.surface_light(h, sun),
    )?;
    let mut pixels = render_linear(map, scene, camera)?;
    let b = basis(camera);
    pixels
        .par_chunks_mut(camera.width)
        .enumerate()
        .for_each(|(y, row)| {
            for (x, px) in row.iter_mut().enumerate() {
                let Some(d) = camera.direction(&b, x, y) else {
                    continue;
                };
                let d = d.map(f64::from);
                let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                let Some(p) = view.surface_point(terrain, scene, radius_m, d.map(|v| v / n)) else {
                    continue;
                };
                let light = light.at(p.altitude_m, p.sun_elevation_rad);
                let surface = surface_radiance(
                    terrain.albedo,
                    light.sun_irradiance,
                    p.sun_cosine,
                    light.sky_irradiance(p.normal, scene.sun_azimuth_rad),
                );
                *px = if view.aerial {
                    let ap = volume.aerial_perspective(
                        map,
                        p.view_azimuth_rad,
                        p.view_elevation_rad,
                        aerial_distance_m(
                            radius_m,
                            view.altitude_m,
                            p.view_elevation_rad,
                            p.distance_m,
                        ),
                    );
                    [0, 1, 2].map(|c| surface[c] * ap.transmittance[c] + ap.inscatter[c])
                } else {
                    surface
                };
            }
        });
    Ok(pixels)
}
