//! Display encoding used by the error metrics and renderers: exposure, 8-bit sRGB codes,
//! percentile exposure and tone mapping (docs/error.md, docs/rendering.md).

use crate::axes::TableAxes;

/// Luminous efficacy of the photopic curve's peak, lm/W: luminance (cd/m²) = 683 · Y.
pub const LUMINOUS_EFFICACY_LM_PER_W: f64 = 683.0;

/// Luminance Y of linear sRGB primaries (IEC 61966-2-1, D65): Y = 0.2127 r + 0.7152 g + 0.0722 b.
pub const SRGB_LUMINANCE_WEIGHTS: [f64; 3] = [0.2126729, 0.7151522, 0.0721750];

/// sRGB transfer function (IEC 61966-2-1) of a linear value in [0, 1].
#[inline]
pub fn srgb_encode(linear: f64) -> f64 {
    let x = linear.clamp(0.0, 1.0);
    if x <= 0.0031308 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// A fast table of 255 · srgb_encode(x) on [0, 1], linearly interpolated (error < 0.002 code).
pub struct SrgbCodes {
    // (A fixed length: the index's bound is then known, so loops over `code` vectorise.)
    table: Box<[f32; Self::SIZE + 1]>,
}

impl SrgbCodes {
    const SIZE: usize = 1 << 16;

    pub fn new() -> Self {
        // Square-root spacing resolves the steep start of the curve.
        let mut table = Box::new([0.0f32; Self::SIZE + 1]);
        for (i, v) in table.iter_mut().enumerate() {
            let u = i as f64 / Self::SIZE as f64;
            *v = (255.0 * srgb_encode(u * u)) as f32;
        }
        SrgbCodes { table }
    }

    /// 255 · sRGB(clamp(x, 0, 1)) (continuous, not rounded).
    #[inline]
    pub fn code(&self, x: f32) -> f32 {
        let u = x.clamp(0.0, 1.0).sqrt() * Self::SIZE as f32;
        let i = table_index(u, Self::SIZE - 1);
        let f = u - i as f32;
        self.table[i] * (1.0 - f) + self.table[i + 1] * f
    }
}

/// ⌊u⌋ clamped to [0, `last`] (NaN gives 0), in a form loops over many values vectorise:
/// `u as usize` saturates out-of-range values, which the compiler converts one lane at a time.
#[inline(always)]
pub fn table_index(u: f32, last: usize) -> usize {
    debug_assert!(last < 1 << 24, "an f32 holds every index exactly");
    let u = if u > 0.0 { u.min(last as f32) } else { 0.0 };
    // SAFETY: u is finite and in [0, last], within i32.
    (unsafe { u.to_int_unchecked::<i32>() }) as usize
}

impl Default for SrgbCodes {
    fn default() -> Self {
        Self::new()
    }
}

/// Luminance-proportional value of a pixel: Y of linear sRGB, or the single channel.
#[inline]
pub fn luminance_weight(pixel: &[f32]) -> f64 {
    if pixel.len() == 3 {
        SRGB_LUMINANCE_WEIGHTS
            .iter()
            .zip(pixel)
            .map(|(w, v)| w * *v as f64)
            .sum()
    } else if pixel.len() == 1 {
        pixel[0] as f64
    } else {
        pixel.iter().map(|v| *v as f64).sum::<f64>() / pixel.len() as f64
    }
}

/// Solid angle (sr, up to a constant factor) each sky-map texel stands for, at an altitude.
pub fn texel_solid_angles(axes: &TableAxes, altitude_m: f64) -> Vec<f64> {
    let (e, z) = (axes.elevation_count, axes.azimuth_count);
    let mut w = vec![0.0; e * z];
    let edge = |n: usize, i: usize, f: &dyn Fn(usize) -> f64| {
        let lo = if i == 0 {
            f(0)
        } else {
            0.5 * (f(i - 1) + f(i))
        };
        let hi = if i + 1 == n {
            f(n - 1)
        } else {
            0.5 * (f(i) + f(i + 1))
        };
        (lo, hi)
    };
    for j in 0..e {
        let (e0, e1) = edge(e, j, &|k| axes.elevation_rad(k, altitude_m));
        let band = (e1.sin() - e0.sin()).abs();
        for i in 0..z {
            let (a0, a1) = edge(z, i, &|k| axes.azimuth_rad(k));
            w[j * z + i] = band * (a1 - a0).abs();
        }
    }
    w
}

/// The solid-angle-weighted `fraction` percentile of luminance over the sky above the horizon
/// of a sky map `[row][column][channel]`: the value the adaptive exposure maps to white.
pub fn sky_percentile(
    axes: &TableAxes,
    altitude_m: f64,
    map: &[f32],
    channels: usize,
    fraction: f64,
) -> f64 {
    let weights = texel_solid_angles(axes, altitude_m);
    let (e, z) = (axes.elevation_count, axes.azimuth_count);
    let mut values: Vec<(f64, f64)> = (e / 2..e)
        .flat_map(|j| (0..z).map(move |i| j * z + i))
        .map(|k| {
            (
                luminance_weight(&map[k * channels..(k + 1) * channels]),
                weights[k],
            )
        })
        .collect();
    values.sort_by(|a, b| a.0.total_cmp(&b.0));
    let total: f64 = values.iter().map(|v| v.1).sum();
    let mut acc = 0.0;
    for (v, w) in &values {
        acc += w;
        if acc >= fraction * total {
            return v.max(1e-30);
        }
    }
    values.last().map_or(1.0, |v| v.0.max(1e-30))
}

/// Percentile used for exposure: the error metrics map the sky's 98th-percentile luminance to
/// display white (x = 1); through the renderers' tone curve it lands at 1 − e⁻¹ (code 208).
pub const EXPOSURE_PERCENTILE: f64 = 0.98;

/// Photographic exposure: the linear multiplier for an EV100 value, with the saturation-based
/// convention L_max = 1.2 · 2^EV100 cd/m² (ISO 2720 / Lagarde & de Rousiers 2014), applied to
/// radiance in W·m⁻²·sr⁻¹ (× 683 lm/W to luminance).
pub fn exposure_from_ev100(ev100: f64) -> f64 {
    LUMINOUS_EFFICACY_LM_PER_W / (1.2 * 2f64.powf(ev100))
}

/// Tone curve of the renderers: y = 1 − exp(−x) per channel (Bruneton 2017's demo).
#[inline]
pub fn tone_map(x: f64) -> f64 {
    1.0 - (-x.max(0.0)).exp()
}

/// The 8-bit display code of an exposed linear value x = exposure · radiance:
/// round(255 · sRGB(1 − e⁻ˣ)), 0 for NaN or x ≤ 0. The one display rule of every renderer;
/// `render::DisplayCurve` is its fast table.
pub fn display_code(x: f64) -> u8 {
    if x.is_nan() {
        return 0;
    }
    (255.0 * srgb_encode(tone_map(x)) + 0.5) as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn code_table_matches_the_transfer_function() {
        let t = SrgbCodes::new();
        for i in 0..=2000 {
            let x = (i as f64 / 2000.0).powi(3);
            assert!(
                (t.code(x as f32) as f64 - 255.0 * srgb_encode(x)).abs() < 0.01,
                "{x}"
            );
        }
        assert_eq!(t.code(-1.0), 0.0);
        assert!((t.code(2.0) - 255.0).abs() < 1e-3);
        assert!(t.code(f32::NAN).is_nan());
    }

    #[test]
    fn table_indices_are_clamped_floors() {
        for (u, want) in [
            (0.0, 0),
            (0.99, 0),
            (1.0, 1),
            (41.7, 41),
            (99.0, 99),
            (100.5, 99),
            (1e30, 99),
            (f32::INFINITY, 99),
            (-3.5, 0),
            (f32::NEG_INFINITY, 0),
            (f32::NAN, 0),
        ] {
            assert_eq!(table_index(u, 99), want, "{u}");
        }
    }
}
