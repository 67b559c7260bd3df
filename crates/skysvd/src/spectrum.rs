//! Spectral data tables and the conversion of spectral radiance to colour.
//!
//! Data (see the `#` headers of each file in `data/`):
//! - CIE 1931 2° colour-matching functions, 5 nm, 360–830 nm (ISO/CIE 11664-1:2019, via CVRL).
//! - ASTM G-173-03 extraterrestrial solar spectral irradiance, W·m⁻²·nm⁻¹ (via pvlib's copy).
//! - O₃ absorption cross-section, m², 10 nm bins (IUP Bremen 2011 spectra, 233 K, via Bruneton 2017).

use crate::error::{Error, Result};

const CMF_CSV: &str = include_str!("../data/cie1931_2deg_cmf_5nm.csv");
const SOLAR_CSV: &str = include_str!("../data/astm_g173_extraterrestrial.csv");
const OZONE_CSV: &str = include_str!("../data/ozone_cross_section.csv");

/// The runtime owns the display constants (one definition).
pub use skysvd_runtime::display::{LUMINOUS_EFFICACY_LM_PER_W, SRGB_LUMINANCE_WEIGHTS};

/// A function of wavelength tabulated at increasing wavelengths, linearly interpolated.
#[derive(Debug, Clone)]
pub struct Tabulated {
    pub wavelengths_nm: Vec<f64>,
    pub values: Vec<f64>,
}

impl Tabulated {
    /// Linear interpolation; `None` outside the tabulated range.
    pub fn at(&self, wavelength_nm: f64) -> Option<f64> {
        let w = &self.wavelengths_nm;
        if w.is_empty() || !(wavelength_nm >= w[0] && wavelength_nm <= w[w.len() - 1]) {
            return None;
        }
        let i = w
            .partition_point(|&x| x <= wavelength_nm)
            .clamp(1, w.len().max(2) - 1);
        if w.len() == 1 {
            return Some(self.values[0]);
        }
        let (x0, x1) = (w[i - 1], w[i]);
        let f = if x1 > x0 {
            (wavelength_nm - x0) / (x1 - x0)
        } else {
            0.0
        };
        Some(self.values[i - 1] * (1.0 - f) + self.values[i] * f)
    }

    /// Mean of the function weighted by a triangle ("hat") centred on `centre_nm` reaching zero
    /// at `centre_nm ± half_width_nm`: the value a spectral sample at `centre_nm` stands for.
    pub fn hat_average(&self, centre_nm: f64, half_width_nm: f64) -> Option<f64> {
        if half_width_nm <= 0.0 {
            return self.at(centre_nm);
        }
        let steps = 200;
        let (mut sum, mut weight) = (0.0, 0.0);
        for k in 0..=steps {
            let x = -1.0 + 2.0 * k as f64 / steps as f64;
            let w = 1.0 - x.abs();
            sum += w * self.at(centre_nm + x * half_width_nm)?;
            weight += w;
        }
        Some(sum / weight)
    }
}

/// Parses one of the bundled CSV tables: `#` comments, one header line, numeric rows.
fn parse_csv(name: &str, text: &str) -> Vec<Vec<f64>> {
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|v| {
                    v.trim()
                        .parse::<f64>()
                        .unwrap_or_else(|_| panic!("bundled table {name} is malformed: {l}"))
                })
                .collect()
        })
        .collect()
}

fn column(rows: &[Vec<f64>], index: usize) -> Tabulated {
    Tabulated {
        wavelengths_nm: rows.iter().map(|r| r[0]).collect(),
        values: rows.iter().map(|r| r[index]).collect(),
    }
}

/// ASTM G-173-03 extraterrestrial solar spectral irradiance, W·m⁻²·nm⁻¹, 300–1000 nm.
pub fn astm_g173_extraterrestrial() -> Tabulated {
    column(&parse_csv("astm_g173", SOLAR_CSV), 1)
}

/// O₃ absorption cross-section, m² per molecule, 360–830 nm (value of bin [λ, λ+10 nm)).
pub fn ozone_cross_section_m2() -> Tabulated {
    let mut t = column(&parse_csv("ozone", OZONE_CSV), 1);
    // Each tabulated value is a bin average over [λ, λ+10): place it at the bin centre, and keep
    // the table's full span by repeating the last bin at its upper edge.
    for w in &mut t.wavelengths_nm {
        *w += 5.0;
    }
    t.wavelengths_nm.insert(0, 360.0);
    t.values.insert(0, t.values[0]);
    t.wavelengths_nm.push(840.0);
    t.values.push(*t.values.last().unwrap());
    t
}

/// CIE 1931 2° colour-matching functions x̄, ȳ, z̄ (5 nm, 360–830 nm).
pub fn cie1931_cmf() -> [Tabulated; 3] {
    let rows = parse_csv("cie1931", CMF_CSV);
    [column(&rows, 1), column(&rows, 2), column(&rows, 3)]
}

pub use skysvd_runtime::colour::{xyz_to_linear_srgb, XYZ_TO_LINEAR_SRGB};

/// Converts spectral radiance sampled at a set of wavelengths to CIE XYZ and linear sRGB.
///
/// The spectrum is taken as piecewise linear between the samples and constant beyond the first
/// and last, over the observer's 360–830 nm support; then X = ∫ L(λ) x̄(λ) dλ (likewise Y, Z),
/// so for L in W·m⁻²·sr⁻¹·nm⁻¹ the result is in W·m⁻²·sr⁻¹ and 683·Y is luminance in cd/m².
#[derive(Debug, Clone)]
pub struct ColourConverter {
    /// `weights[c][i]`: contribution of sample i to X (c = 0), Y (1), Z (2), in nm.
    pub xyz_weights: [Vec<f64>; 3],
}

impl ColourConverter {
    pub fn new(wavelengths_nm: &[f64]) -> Self {
        let cmf = cie1931_cmf();
        let n = wavelengths_nm.len();
        let mut xyz_weights = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
        // Integrate at 0.5 nm: the hat functions of the samples are exact under linear
        // interpolation of the 5 nm CMF table at this resolution to well below 1e-4.
        let step_nm = 0.5;
        let mut lambda: f64 = 360.0;
        while lambda <= 830.0 + 1e-9 {
            let end_weight = if lambda == 360.0 || (lambda - 830.0).abs() < 1e-9 {
                0.5
            } else {
                1.0
            };
            let hats = hat_weights(wavelengths_nm, lambda);
            for (c, table) in cmf.iter().enumerate() {
                let v = table.at(lambda).unwrap_or(0.0) * step_nm * end_weight;
                for &(i, h) in &hats {
                    xyz_weights[c][i] += v * h;
                }
            }
            lambda += step_nm;
        }
        ColourConverter { xyz_weights }
    }

    /// CIE XYZ of a spectrum (same length as the wavelengths given to `new`).
    pub fn xyz(&self, spectrum: &[f64]) -> [f64; 3] {
        let mut out = [0.0; 3];
        for c in 0..3 {
            out[c] = self.xyz_weights[c]
                .iter()
                .zip(spectrum)
                .map(|(w, l)| w * l)
                .sum();
        }
        out
    }

    /// Weights taking a spectrum straight to linear sRGB: `rgb[c] = Σ_i w[c][i] · L_i`.
    pub fn srgb_weights(&self) -> [Vec<f64>; 3] {
        let n = self.xyz_weights[0].len();
        let mut w = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
        for (c, row) in XYZ_TO_LINEAR_SRGB.iter().enumerate() {
            for i in 0..n {
                w[c][i] = (0..3).map(|k| row[k] * self.xyz_weights[k][i]).sum();
            }
        }
        w
    }
}

/// (sample index, weight) pairs of the piecewise-linear interpolation of samples at `lambda`.
fn hat_weights(wavelengths_nm: &[f64], lambda: f64) -> Vec<(usize, f64)> {
    let n = wavelengths_nm.len();
    if n == 1 || lambda <= wavelengths_nm[0] {
        return vec![(0, 1.0)];
    }
    if lambda >= wavelengths_nm[n - 1] {
        return vec![(n - 1, 1.0)];
    }
    let i = wavelengths_nm
        .partition_point(|&x| x <= lambda)
        .clamp(1, n - 1);
    let (x0, x1) = (wavelengths_nm[i - 1], wavelengths_nm[i]);
    let f = (lambda - x0) / (x1 - x0);
    vec![(i - 1, 1.0 - f), (i, f)]
}

/// Checks a bundled-dataset name and returns its table.
pub fn dataset(name: &str) -> Result<Tabulated> {
    match name {
        "ozone-cross-section-m2" => Ok(ozone_cross_section_m2()),
        "astm-g173" => Ok(astm_g173_extraterrestrial()),
        _ => Err(Error::invalid(
            "dataset",
            format!("unknown dataset '{name}' (known: ozone-cross-section-m2, astm-g173)"),
        )),
    }
}

/// Per-channel transmittance of sunlight for a spectral transmittance T(λ): the transmitted
/// fraction of the solar spectrum E as each channel sees it,
/// Σ_λ w_c(λ) E(λ) T(λ) / Σ_λ w_c(λ) E(λ) (0 for a channel that sees no sunlight).
pub fn channel_transmittance(weights: &[Vec<f64>], solar: &[f64], t: &[f64]) -> Vec<f64> {
    weights
        .iter()
        .map(|w| {
            let lit: f64 = w
                .iter()
                .zip(solar)
                .zip(t)
                .map(|((w, e), t)| w * e * t)
                .sum();
            let all: f64 = w.iter().zip(solar).map(|(w, e)| w * e).sum();
            if all != 0.0 {
                lit / all
            } else {
                0.0
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cmf_y_integral_matches_cie() {
        // Σ ȳ·Δλ over the 5 nm table is 106.857 (CIE 1931, normalised to ȳ(555) = 1).
        let [_, y, _] = cie1931_cmf();
        let sum: f64 = y.values.iter().sum::<f64>() * 5.0;
        assert!((sum - 106.857).abs() < 0.01, "{sum}");
    }

    #[test]
    fn flat_spectrum_converts_to_equal_energy_white() {
        // A flat spectrum is illuminant E: X = Y = Z up to the CMF table's normalisation (±0.1 %).
        let wl: Vec<f64> = (0..16).map(|i| 380.0 + 25.0 * i as f64).collect();
        let conv = ColourConverter::new(&wl);
        let xyz = conv.xyz(&vec![1.0; wl.len()]);
        assert!((xyz[1] - 106.857).abs() < 0.2, "{xyz:?}");
        assert!((xyz[0] / xyz[1] - 1.0).abs() < 2e-3 && (xyz[2] / xyz[1] - 1.0).abs() < 2e-3);
    }

    #[test]
    fn solar_spectrum_in_expected_range() {
        let s = astm_g173_extraterrestrial();
        let v = s.hat_average(500.0, 10.0).unwrap();
        assert!(v > 1.8 && v < 2.1, "{v}");
        assert!(s.at(200.0).is_none());
    }

    #[test]
    fn d65_white_maps_to_equal_rgb() {
        // D65 white point (x, y) = (0.3127, 0.3290) maps to R = G = B in linear sRGB.
        let (x, y) = (0.3127, 0.3290);
        let rgb = xyz_to_linear_srgb([x / y, 1.0, (1.0 - x - y) / y]);
        for c in rgb {
            assert!((c - 1.0).abs() < 1e-3, "{rgb:?}");
        }
    }
}
