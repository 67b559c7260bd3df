//! Transmittance T = exp(−Σ_i σ_i(λ) · C_i), with C_i = ∫ ρ_i dt the column (m) of constituent i
//! along the path and σ_i its extinction coefficient where ρ_i = 1 (Bruneton & Neyret 2008 eq. 2).
//! Columns do not depend on wavelength, so one table of columns serves every wavelength.

use crate::atmosphere::Medium;
use crate::geometry::distance_to_top;
use crate::ray::{RaySamples, Rules};

/// Columns from (r, μ) to the top of the atmosphere, computed by quadrature (reference path).
/// The ray must not hit the ground.
pub fn columns_to_top_exact(
    medium: &Medium,
    r: f64,
    mu: f64,
    points_per_panel: usize,
    out: &mut [f64],
) {
    let rules = Rules::new(points_per_panel);
    let mut samples = RaySamples::default();
    let length = distance_to_top(medium.top_radius_m, r, mu);
    samples.fill(medium, &rules, r, mu, length, &[], points_per_panel);
    out.copy_from_slice(&samples.total_columns_m);
}

/// exp(−Σ σ_i(λ) C_i) for every wavelength.
#[inline]
pub fn transmittance_from_columns(medium: &Medium, columns_m: &[f64], out: &mut [f64]) {
    for (l, o) in out.iter_mut().enumerate() {
        let tau: f64 = medium.optical_depth(columns_m, l);
        *o = (-tau).exp();
    }
}

/// Columns to the top of the atmosphere tabulated over (r, μ) with Bruneton 2017's mapping
/// (`GetTransmittanceTextureUvFromRMu`): x_r = ρ/H, x_μ = (d − d_min)/(d_max − d_min), where
/// ρ = √(r² − R²), H = √(R_top² − R²), d the distance to the top, d_min = R_top − r, d_max = ρ + H.
/// Only rays above the horizon are tabulated (others are in the planet's shadow).
#[derive(Clone)]
pub struct TransmittanceTable {
    radii: usize,
    cosines: usize,
    constituents: usize,
    bottom: f64,
    top: f64,
    /// `[radius][cosine][constituent]`.
    columns_m: Vec<f64>,
}

impl TransmittanceTable {
    pub const DEFAULT_RADII: usize = 64;
    pub const DEFAULT_COSINES: usize = 256;

    pub fn new(medium: &Medium, radii: usize, cosines: usize) -> Self {
        use rayon::prelude::*;
        let nc = medium.constituents.len();
        let (bottom, top) = (medium.bottom_radius_m, medium.top_radius_m);
        let mut columns_m = vec![0.0; radii * cosines * nc];
        columns_m
            .par_chunks_mut(cosines * nc)
            .enumerate()
            .for_each(|(i, row)| {
                let xr = i as f64 / (radii - 1) as f64;
                for j in 0..cosines {
                    let xmu = j as f64 / (cosines - 1) as f64;
                    let (r, mu) = Self::unmap(bottom, top, xr, xmu);
                    columns_to_top_exact(medium, r, mu, 8, &mut row[j * nc..(j + 1) * nc]);
                }
            });
        TransmittanceTable {
            radii,
            cosines,
            constituents: nc,
            bottom,
            top,
            columns_m,
        }
    }

    fn unmap(bottom: f64, top: f64, xr: f64, xmu: f64) -> (f64, f64) {
        let h = (top * top - bottom * bottom).sqrt();
        let rho = h * xr;
        let r = (rho * rho + bottom * bottom).sqrt();
        let d_min = top - r;
        let d_max = rho + h;
        let d = d_min + xmu * (d_max - d_min);
        let mu = if d == 0.0 {
            1.0
        } else {
            ((h * h - rho * rho - d * d) / (2.0 * r * d)).clamp(-1.0, 1.0)
        };
        (r, mu)
    }

    /// Fractional (radius, cosine) indices of (r, μ) in the table.
    #[inline]
    fn coords(&self, r: f64, mu: f64) -> (f64, f64) {
        let (bottom, top) = (self.bottom, self.top);
        let h = (top * top - bottom * bottom).sqrt();
        let r = r.clamp(bottom, top);
        let rho = (r * r - bottom * bottom).max(0.0).sqrt();
        let d = distance_to_top(top, r, mu);
        let d_min = top - r;
        let d_max = rho + h;
        let xmu = if d_max > d_min {
            ((d - d_min) / (d_max - d_min)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let xr = (rho / h).clamp(0.0, 1.0);
        (
            xr * (self.radii - 1) as f64,
            xmu * (self.cosines - 1) as f64,
        )
    }

    /// Columns from (r, μ) to the top (bilinear in the mapped coordinates).
    #[inline]
    pub fn columns_to_top(&self, r: f64, mu: f64, out: &mut [f64]) {
        let (fr, fm) = self.coords(r, mu);
        let nc = self.constituents;
        bilinear(&self.columns_m, self.radii, self.cosines, nc, fr, fm, out);
    }

    /// The same table holding transmittance per wavelength instead of columns: no exponential
    /// per lookup, for the bake's inner loop.
    pub fn spectral(&self, medium: &Medium) -> SpectralTransmittance {
        let nc = self.constituents;
        let nl = medium.wavelength_count();
        let mut values = vec![0.0; self.radii * self.cosines * nl];
        for (entry, out) in self
            .columns_m
            .chunks_exact(nc)
            .zip(values.chunks_exact_mut(nl))
        {
            transmittance_from_columns(medium, entry, out);
        }
        SpectralTransmittance {
            table: TransmittanceTable {
                constituents: nl,
                columns_m: values,
                ..*self
            },
        }
    }
}

/// Transmittance to the top per wavelength over the [`TransmittanceTable`]'s axes.
pub struct SpectralTransmittance {
    table: TransmittanceTable,
}

impl SpectralTransmittance {
    /// Transmittance to the top of the atmosphere from (r, μ), per wavelength.
    #[inline]
    pub fn to_top(&self, r: f64, mu: f64, out: &mut [f64]) {
        let t = &self.table;
        let (fr, fm) = t.coords(r, mu);
        bilinear(
            &t.columns_m,
            t.radii,
            t.cosines,
            t.constituents,
            fr,
            fm,
            out,
        );
    }
}

#[inline]
fn bilinear(
    values: &[f64],
    rows: usize,
    cols: usize,
    width: usize,
    fr: f64,
    fm: f64,
    out: &mut [f64],
) {
    let (i0, j0) = ((fr as usize).min(rows - 2), (fm as usize).min(cols - 2));
    let (wr, wm) = (fr - i0 as f64, fm - j0 as f64);
    let at = |i: usize, j: usize| (i * cols + j) * width;
    let (a, b, c, e) = (
        at(i0, j0),
        at(i0, j0 + 1),
        at(i0 + 1, j0),
        at(i0 + 1, j0 + 1),
    );
    let (wa, wb, wc, we) = (
        (1.0 - wr) * (1.0 - wm),
        (1.0 - wr) * wm,
        wr * (1.0 - wm),
        wr * wm,
    );
    for k in 0..width {
        out[k] = wa * values[a + k] + wb * values[b + k] + wc * values[c + k] + we * values[e + k];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::atmosphere::AtmosphereConfig;
    use crate::geometry::horizon_cos_zenith;

    fn earth() -> Medium {
        Medium::new(AtmosphereConfig::preset("earth").unwrap()).unwrap()
    }

    #[test]
    fn vertical_column_matches_exponential_integral() {
        // Vertical ray from h0: C = H (e^{−h0/H} − e^{−h_top/H}) for an exponential profile.
        let m = earth();
        for h0 in [0.0, 1500.0, 12000.0] {
            let mut cols = vec![0.0; m.constituents.len()];
            columns_to_top_exact(&m, m.bottom_radius_m + h0, 1.0, 6, &mut cols);
            for (i, scale) in [(0usize, 8000.0f64), (1, 1200.0)] {
                let exact = scale * ((-h0 / scale).exp() - (-60e3 / scale).exp());
                assert!(
                    (cols[i] / exact - 1.0).abs() < 1e-7,
                    "h0={h0} i={i}: {} vs {exact}",
                    cols[i]
                );
            }
            // The ozone tent's column is piecewise quadratic: exact for h0 below 10 km.
            if h0 < 10e3 {
                assert!((cols[2] - 15e3).abs() < 1e-6, "{}", cols[2]);
            }
        }
    }

    #[test]
    fn quadrature_converges_on_grazing_rays() {
        let m = earth();
        let r = m.bottom_radius_m + 200.0;
        let mu = horizon_cos_zenith(m.bottom_radius_m, r) + 1e-4;
        let (mut a, mut b) = (vec![0.0; 3], vec![0.0; 3]);
        columns_to_top_exact(&m, r, mu, 6, &mut a);
        columns_to_top_exact(&m, r, mu, 24, &mut b);
        for i in 0..3 {
            assert!((a[i] / b[i] - 1.0).abs() < 1e-6, "{a:?} {b:?}");
        }
    }

    #[test]
    fn table_matches_reference() {
        let m = earth();
        let table = TransmittanceTable::new(
            &m,
            TransmittanceTable::DEFAULT_RADII,
            TransmittanceTable::DEFAULT_COSINES,
        );
        let n = m.wavelength_count();
        let (mut ce, mut ct) = (vec![0.0; 3], vec![0.0; 3]);
        let (mut te, mut tt) = (vec![0.0; n], vec![0.0; n]);
        let mut worst: f64 = 0.0;
        for h in [0.0, 700.0, 5000.0, 19000.0, 45000.0] {
            let r = m.bottom_radius_m + h;
            let mu_h = horizon_cos_zenith(m.bottom_radius_m, r);
            for k in 0..40 {
                // Sun elevations from the horizon (slant transmittance ~e⁻⁴⁰ at 380 nm) upward.
                let mu = mu_h + (1.0 - mu_h) * (k as f64 / 39.0).powi(3) + 1e-5;
                columns_to_top_exact(&m, r, mu.min(1.0), 8, &mut ce);
                table.columns_to_top(r, mu.min(1.0), &mut ct);
                transmittance_from_columns(&m, &ce, &mut te);
                transmittance_from_columns(&m, &ct, &mut tt);
                for l in 0..n {
                    // Absolute error relative to the unattenuated sun: what radiance sees.
                    // Above 40 km the ozone tent's kinks cost more (< 5e-3 there).
                    let scale = if h > 40e3 { 0.2 } else { 1.0 };
                    worst = worst.max(scale * (te[l] - tt[l]).abs());
                }
            }
        }
        assert!(worst < 1e-3, "worst transmittance error {worst}");
    }
}
