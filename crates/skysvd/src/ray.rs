//! Quadrature along a ray: panels split where the integrand is not smooth, Gauss–Legendre
//! points inside each panel, and the optical column of every constituent up to each point.
//!
//! Panels break at the altitude levels of [`Medium::panel_altitudes_m`] (so every panel spans a
//! bounded fraction of a scale height), at the ray's lowest point, at extra distances given by
//! the caller (shadow boundaries), and wherever a panel would exceed `MAX_PANEL_M`.

use crate::atmosphere::Medium;
use crate::geometry::{distance_into_top, radius_at, sphere_crossings};
use crate::quadrature::gauss_legendre;

/// Longest panel, m: keeps the sun's transmittance smooth within a panel on grazing rays.
const MAX_PANEL_M: f64 = 100e3;

/// Points along a ray with their weights (m) and columns ∫₀ᵗ ρ_i dt (m, per constituent).
#[derive(Debug, Default, Clone)]
pub struct RaySamples {
    pub distance_m: Vec<f64>,
    pub weight_m: Vec<f64>,
    /// `columns[k * n_constituents + i]`: column of constituent i from the start to point k.
    pub columns_m: Vec<f64>,
    /// Column of each constituent over the whole ray.
    pub total_columns_m: Vec<f64>,
    /// Panel boundaries in order along the ray (0 and the ray's length included), m.
    pub boundary_m: Vec<f64>,
    /// Samples before each boundary: the points of the ray's first `boundary_samples[b]`
    /// samples lie in [0, boundary_m[b]].
    pub boundary_samples: Vec<usize>,
    breaks: Vec<f64>,
    density: Vec<f64>,
}

/// Cached Gauss–Legendre rules by point count.
pub struct Rules {
    rules: Vec<(Vec<f64>, Vec<f64>)>,
}

impl Rules {
    pub fn new(max_points: usize) -> Self {
        Rules {
            rules: (0..=max_points)
                .map(|n| {
                    if n == 0 {
                        (vec![], vec![])
                    } else {
                        gauss_legendre(n)
                    }
                })
                .collect(),
        }
    }
    #[inline]
    pub fn get(&self, n: usize) -> (&[f64], &[f64]) {
        let (x, w) = &self.rules[n];
        (x, w)
    }
}

impl RaySamples {
    /// Empties the samples and zeroes the total columns (a ray of length 0: one boundary, at 0).
    pub fn clear_columns(&mut self, constituents: usize) {
        self.distance_m.clear();
        self.weight_m.clear();
        self.columns_m.clear();
        self.total_columns_m.clear();
        self.total_columns_m.resize(constituents, 0.0);
        self.boundary_m.clear();
        self.boundary_m.push(0.0);
        self.boundary_samples.clear();
        self.boundary_samples.push(0);
    }

    /// Fills the samples for the ray from radius r with zenith cosine μ over [0, length].
    /// Extra breaks in (0, length) become panel boundaries (closer than 1 mm to another
    /// boundary, they merge with it). From a viewpoint above the atmosphere's top the air
    /// begins where the ray enters it, t₀ = [`distance_into_top`]: [0, t₀] is vacuum, an empty
    /// first panel (a ray that never enters has no samples); distances stay measured from the
    /// viewpoint.
    pub fn fill(
        &mut self,
        medium: &Medium,
        rules: &Rules,
        r: f64,
        mu: f64,
        length_m: f64,
        extra_breaks: &[f64],
        points_per_panel: usize,
    ) {
        let nc = medium.constituents.len();
        self.clear_columns(nc);
        self.density.resize(nc, 0.0);
        if length_m <= 0.0 {
            return;
        }
        let Some(start) = distance_into_top(medium.top_radius_m, r, mu) else {
            return;
        };
        if start >= length_m {
            return;
        }
        if start > 0.0 {
            self.boundary_m.push(start);
            self.boundary_samples.push(0);
        }
        let breaks = &mut self.breaks;
        breaks.clear();
        breaks.push(start);
        breaks.push(length_m);
        let lowest = -r * mu;
        if lowest > 0.0 && lowest < length_m {
            breaks.push(lowest);
        }
        for h in &medium.panel_altitudes_m {
            sphere_crossings(r, mu, medium.bottom_radius_m + h, length_m, breaks);
        }
        breaks.extend(extra_breaks.iter().filter(|t| **t > 0.0 && **t < length_m));
        // Nothing before the air begins.
        breaks.retain(|t| *t >= start);
        breaks.sort_by(f64::total_cmp);
        breaks.dedup_by(|a, b| (*a - *b).abs() < 1e-3);
        let (x, w) = rules.get(points_per_panel);
        let mut column = vec![0.0; nc];
        for k in 0..breaks.len() - 1 {
            let (a0, b0) = (breaks[k], breaks[k + 1]);
            let pieces = ((b0 - a0) / MAX_PANEL_M).ceil().max(1.0) as usize;
            for p in 0..pieces {
                let a = a0 + (b0 - a0) * p as f64 / pieces as f64;
                let b = a0 + (b0 - a0) * (p + 1) as f64 / pieces as f64;
                let half = 0.5 * (b - a);
                for (xi, wi) in x.iter().zip(w) {
                    let t = a + half * (xi + 1.0);
                    self.distance_m.push(t);
                    self.weight_m.push(wi * half);
                    // Column from the panel start to this point, with the same rule on [a, t].
                    let sub_half = 0.5 * (t - a);
                    let start = self.columns_m.len();
                    self.columns_m.extend_from_slice(&column);
                    for (xj, wj) in x.iter().zip(w) {
                        let s = a + sub_half * (xj + 1.0);
                        medium.densities(radius_at(r, mu, s), &mut self.density);
                        for i in 0..nc {
                            self.columns_m[start + i] += wj * sub_half * self.density[i];
                        }
                    }
                }
                // Advance the running column over the whole panel.
                for (xi, wi) in x.iter().zip(w) {
                    let s = a + half * (xi + 1.0);
                    medium.densities(radius_at(r, mu, s), &mut self.density);
                    for i in 0..nc {
                        column[i] += wi * half * self.density[i];
                    }
                }
                self.boundary_m.push(b);
                self.boundary_samples.push(self.distance_m.len());
            }
        }
        self.total_columns_m.copy_from_slice(&column);
    }

    /// Index of the panel boundary nearest distance t (m): with t among the extra breaks of
    /// [`Self::fill`], the boundary at t (or within 1 mm of it).
    pub fn boundary_nearest(&self, t: f64) -> usize {
        let b = self.boundary_m.partition_point(|x| *x < t);
        match (b.checked_sub(1), self.boundary_m.get(b)) {
            (Some(lo), Some(hi)) if t - self.boundary_m[lo] < hi - t => lo,
            (Some(lo), None) => lo,
            _ => b,
        }
    }

    pub fn len(&self) -> usize {
        self.distance_m.len()
    }

    pub fn is_empty(&self) -> bool {
        self.distance_m.is_empty()
    }
}
