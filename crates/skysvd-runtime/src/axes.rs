//! The axes of the 4-D sky table I(h, φ_sun, θ, φ) and of everything derived from it.
//!
//! Every axis maps an index coordinate x ∈ [0, n − 1] (f = x/(n − 1) ∈ [0, 1]) to a physical
//! value; samples sit at integer x. The mappings (also written into file headers, see
//! `docs/formats.md`) put samples where the sky changes fast:
//! - altitude "quadratic": h = h_min + (h_max − h_min) f², dense near the ground;
//! - sun elevation "asinh": asinh(φ_sun / 20°) uniform, densest around the horizon (sunset and
//!   twilight, where the sky changes within a fraction of a degree) and about 4.6 times sparser
//!   at the zenith — never as sparse as a sine mapping's last step (spacing ∝ 1/cos φ);
//! - sky-map azimuth "quadratic": relative azimuth θ = π (f + f²)/2 over [0, π] (the sky is
//!   mirror-symmetric about the sun's vertical plane), twice as dense toward the sun;
//! - sky-map elevation "horizon-sqrt": the geometric horizon δ(h) = −acos(R/(R + h)) sits at
//!   f = 1/2 for every altitude; above it φ = δ + (π/2 − δ)(2f − 1)², below it
//!   φ = δ − (δ + π/2)(1 − 2f)², concentrating samples at the horizon (after Hillaire 2020).

use crate::error::{Error, Result};
use crate::numbers::{num, num_converted};
use std::f64::consts::{FRAC_PI_2, PI};

/// Scale of the sun-elevation mapping, rad (20°): sample spacing ∝ √(scale² + φ²).
pub const SUN_MAPPING_SCALE_RAD: f64 = 20.0 * PI / 180.0;

/// The sun-elevation axis is uniform in asinh(φ / 20°).
fn sun_mapping(sun_elevation_rad: f64) -> f64 {
    (sun_elevation_rad / SUN_MAPPING_SCALE_RAD).asinh()
}

/// Axes of a sky table or model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TableAxes {
    pub altitude_count: usize,
    pub altitude_min_m: f64,
    pub altitude_max_m: f64,
    pub sun_elevation_count: usize,
    pub sun_elevation_min_rad: f64,
    pub sun_elevation_max_rad: f64,
    /// Sky-map columns (relative azimuth).
    pub azimuth_count: usize,
    /// Sky-map rows (elevation).
    pub elevation_count: usize,
    /// Planet radius, m: fixes the horizon of the elevation mapping.
    pub bottom_radius_m: f64,
}

/// Splits a fractional coordinate into a cell index and the weight of the next sample.
#[inline]
pub fn cell(coord: f64, count: usize) -> (usize, f64) {
    if count < 2 {
        return (0, 0.0);
    }
    let c = coord.clamp(0.0, (count - 1) as f64);
    let i = (c as usize).min(count - 2);
    (i, c - i as f64)
}

/// An altitude clamped to the axis (NaN → the minimum).
pub fn clamp_altitude(axes: &TableAxes, altitude_m: f64) -> f64 {
    if altitude_m.is_nan() {
        axes.altitude_min_m
    } else {
        altitude_m.clamp(axes.altitude_min_m, axes.altitude_max_m)
    }
}

impl TableAxes {
    /// Bilinear weights over (altitude, sun) rows, clamped to the axes (NaN → the minimum):
    /// (row index, weight) × 4.
    pub fn row_weights(&self, altitude_m: f64, sun_elevation_rad: f64) -> [(usize, f64); 4] {
        let ((ia, fa), (is, fs)) = self.row_cells(altitude_m, sun_elevation_rad);
        let n = self.sun_elevation_count;
        [
            (ia * n + is, (1.0 - fa) * (1.0 - fs)),
            (ia * n + is + 1, (1.0 - fa) * fs),
            ((ia + 1) * n + is, fa * (1.0 - fs)),
            ((ia + 1) * n + is + 1, fa * fs),
        ]
    }

    /// The aerial fraction's weights over (altitude, sun) rows, clamped to the axes as
    /// [`Self::row_weights`]: linear in the altitude coordinate, and in the sun's the
    /// Catmull-Rom cubic through the four rows around it (uniform in the index coordinate; an
    /// end row stands in for the missing neighbour at the axis's ends): (row index, weight) × 8,
    /// summing to 1, exact at the rows. The fraction of a twilight sky changes fast with the
    /// sun (the shadow's edge moves along the rays); linear blends of neighbouring suns cost
    /// 0.4 codes at the in-scatter's 99.9th percentile (docs/aerial-perspective.md). Weights
    /// may be negative: the volume clamps what it blends.
    pub fn fraction_row_weights(
        &self,
        altitude_m: f64,
        sun_elevation_rad: f64,
    ) -> [(usize, f64); 8] {
        let ((ia, fa), (is, t)) = self.row_cells(altitude_m, sun_elevation_rad);
        self.sun_cubic_weights((ia, fa), (is, t))
    }

    /// For an eye below the first altitude row above a ground-level axis (altitude_min_m = 0,
    /// where an eye is on the ground and its ground rays have no length): the fraction's
    /// weights for the elevation rows that meet the ground, the upper row's (h / h₁)^power
    /// (as [`Self::fraction_row_weights`] in the sun). A ground ray's fraction grows from 0 in
    /// proportion to its length, so to the eye's height, and the rows blend g⁻¹(f) (g(x) = x^γ
    /// the fraction's transform): power = 1/γ gives f ∝ h. Blended in the coordinate √h, an eye
    /// at 8 m took 0.62^2.4 = 0.32 of the 20.8 m row's fraction instead of 8 / 20.8 = 0.38
    /// (8.3 codes at the in-scatter's maximum; linear in h, 0.38^2.4 = 0.10 of it: 28 codes;
    /// docs/aerial-perspective.md). `None` elsewhere (the rule is the other rows').
    pub fn ground_fraction_row_weights(
        &self,
        altitude_m: f64,
        sun_elevation_rad: f64,
        power: f64,
    ) -> Option<[(usize, f64); 8]> {
        let ((ia, fa), sun) = self.row_cells(altitude_m, sun_elevation_rad);
        if ia != 0 || self.altitude_min_m != 0.0 || fa <= 0.0 {
            return None;
        }
        let h = clamp_altitude(self, altitude_m);
        let upper = (h / self.altitude_m(1)).clamp(0.0, 1.0).powf(power);
        Some(self.sun_cubic_weights((0, upper), sun))
    }

    /// Weights linear over the altitude cell (lower row, fraction) and Catmull-Rom over the sun
    /// cell's four rows.
    fn sun_cubic_weights(
        &self,
        (ia, fa): (usize, f64),
        (is, t): (usize, f64),
    ) -> [(usize, f64); 8] {
        let n = self.sun_elevation_count;
        let (t2, t3) = (t * t, t * t * t);
        let sun = [
            (is.saturating_sub(1), (-t3 + 2.0 * t2 - t) / 2.0),
            (is, (3.0 * t3 - 5.0 * t2 + 2.0) / 2.0),
            (is + 1, (-3.0 * t3 + 4.0 * t2 + t) / 2.0),
            ((is + 2).min(n - 1), (t3 - t2) / 2.0),
        ];
        let mut out = [(0, 0.0); 8];
        for (k, (a, wa)) in [(ia, 1.0 - fa), (ia + 1, fa)].into_iter().enumerate() {
            for (q, &(s, ws)) in sun.iter().enumerate() {
                out[k * 4 + q] = (a * n + s, wa * ws);
            }
        }
        out
    }

    /// The (lower index, fraction) cells of a viewpoint's altitude and sun on the axes, both
    /// clamped (NaN → the minimum).
    fn row_cells(&self, altitude_m: f64, sun_elevation_rad: f64) -> ((usize, f64), (usize, f64)) {
        let e = if sun_elevation_rad.is_nan() {
            self.sun_elevation_min_rad
        } else {
            sun_elevation_rad
        };
        let e = e.clamp(self.sun_elevation_min_rad, self.sun_elevation_max_rad);
        let altitude = cell(
            self.altitude_coord(clamp_altitude(self, altitude_m)),
            self.altitude_count,
        );
        (
            altitude,
            cell(self.sun_elevation_coord(e), self.sun_elevation_count),
        )
    }

    /// Checks counts and ranges (used on user input and on file headers).
    pub fn validate(&self) -> Result<()> {
        let bad = |what: &str, why: String| Err(Error::invalid(what, why));
        for (name, n) in [
            ("altitude count", self.altitude_count),
            ("sun elevation count", self.sun_elevation_count),
            ("sky-map azimuth count", self.azimuth_count),
            ("sky-map elevation count", self.elevation_count),
        ] {
            if !(2..=4096).contains(&n) {
                return bad(name, format!("{n} is outside 2..=4096"));
            }
        }
        if self.elevation_count % 2 != 0 {
            return bad(
                "sky-map elevation count",
                format!(
                    "{} must be even (the horizon lies between the two middle rows)",
                    self.elevation_count
                ),
            );
        }
        if !(self.altitude_min_m.is_finite()
            && self.altitude_max_m.is_finite()
            && self.altitude_min_m >= 0.0
            && self.altitude_max_m > self.altitude_min_m)
        {
            return bad(
                "altitude range",
                format!(
                    "{}..{} m must satisfy 0 <= min < max",
                    num(self.altitude_min_m),
                    num(self.altitude_max_m)
                ),
            );
        }
        let (lo, hi) = (self.sun_elevation_min_rad, self.sun_elevation_max_rad);
        if !(lo.is_finite()
            && hi.is_finite()
            && lo >= -FRAC_PI_2
            && hi <= FRAC_PI_2 + 1e-12
            && hi > lo)
        {
            return bad(
                "sun elevation range",
                format!(
                    "{}°..{}° must satisfy -90 <= min < max <= 90",
                    num_converted(lo.to_degrees()),
                    num_converted(hi.to_degrees())
                ),
            );
        }
        if !(self.bottom_radius_m.is_finite() && self.bottom_radius_m > 0.0) {
            return bad("planet radius", format!("{} m", num(self.bottom_radius_m)));
        }
        Ok(())
    }

    pub fn rows(&self) -> usize {
        self.altitude_count * self.sun_elevation_count
    }
    pub fn directions(&self) -> usize {
        self.azimuth_count * self.elevation_count
    }

    fn fraction(i: usize, n: usize) -> f64 {
        i as f64 / (n - 1) as f64
    }

    pub fn altitude_m(&self, i: usize) -> f64 {
        let f = Self::fraction(i, self.altitude_count);
        self.altitude_min_m + (self.altitude_max_m - self.altitude_min_m) * f * f
    }
    /// Fractional altitude index (clamped to the axis).
    pub fn altitude_coord(&self, altitude_m: f64) -> f64 {
        let f = ((altitude_m - self.altitude_min_m) / (self.altitude_max_m - self.altitude_min_m))
            .clamp(0.0, 1.0);
        f.sqrt() * (self.altitude_count - 1) as f64
    }

    pub fn sun_elevation_rad(&self, i: usize) -> f64 {
        self.sun_elevation_at_coord(i as f64)
    }

    /// The sun elevation at a fractional index coordinate (the inverse of
    /// [`Self::sun_elevation_coord`]), rad.
    pub fn sun_elevation_at_coord(&self, coord: f64) -> f64 {
        let f = coord / (self.sun_elevation_count - 1) as f64;
        let (a, b) = (
            sun_mapping(self.sun_elevation_min_rad),
            sun_mapping(self.sun_elevation_max_rad),
        );
        (SUN_MAPPING_SCALE_RAD * (a + (b - a) * f).sinh()).clamp(-FRAC_PI_2, FRAC_PI_2)
    }
    pub fn sun_elevation_coord(&self, sun_elevation_rad: f64) -> f64 {
        let (a, b) = (
            sun_mapping(self.sun_elevation_min_rad),
            sun_mapping(self.sun_elevation_max_rad),
        );
        ((sun_mapping(sun_elevation_rad) - a) / (b - a)).clamp(0.0, 1.0)
            * (self.sun_elevation_count - 1) as f64
    }

    /// Relative azimuth of sky-map column i, rad in [0, π].
    pub fn azimuth_rad(&self, i: usize) -> f64 {
        self.azimuth_at_coord(i as f64)
    }
    /// Relative azimuth at a fractional column, θ = π (f + f²)/2 with f = column/(n − 1).
    pub fn azimuth_at_coord(&self, column: f64) -> f64 {
        let f = column / (self.azimuth_count - 1) as f64;
        PI * (f + f * f) * 0.5
    }
    /// Fractional column of a relative azimuth (any angle: folded into [0, π] by symmetry).
    pub fn azimuth_coord(&self, azimuth_rad: f64) -> f64 {
        let a = azimuth_rad.rem_euclid(2.0 * PI);
        let theta = if a > PI { 2.0 * PI - a } else { a };
        let f = (-1.0 + (1.0 + 8.0 * theta / PI).sqrt()) * 0.5;
        f.clamp(0.0, 1.0) * (self.azimuth_count - 1) as f64
    }

    /// Elevation of the geometric horizon seen from an altitude, rad (≤ 0).
    pub fn horizon_elevation_rad(&self, altitude_m: f64) -> f64 {
        -(self.bottom_radius_m / (self.bottom_radius_m + altitude_m.max(0.0)))
            .min(1.0)
            .acos()
    }

    /// Elevation of sky-map row j seen from an altitude, rad.
    pub fn elevation_rad(&self, j: usize, altitude_m: f64) -> f64 {
        self.elevation_at_coord(j as f64, altitude_m)
    }
    /// Elevation at a fractional row seen from an altitude, rad (the "horizon-sqrt" mapping).
    pub fn elevation_at_coord(&self, row: f64, altitude_m: f64) -> f64 {
        let f = row / (self.elevation_count - 1) as f64;
        let delta = self.horizon_elevation_rad(altitude_m);
        if f >= 0.5 {
            delta + (FRAC_PI_2 - delta) * (2.0 * f - 1.0).powi(2)
        } else {
            delta - (delta + FRAC_PI_2) * (1.0 - 2.0 * f).powi(2)
        }
    }
    /// Fractional row of an elevation seen from an altitude.
    pub fn elevation_coord(&self, elevation_rad: f64, altitude_m: f64) -> f64 {
        let delta = self.horizon_elevation_rad(altitude_m);
        let e = elevation_rad.clamp(-FRAC_PI_2, FRAC_PI_2);
        let f = if e >= delta {
            0.5 + 0.5 * ((e - delta) / (FRAC_PI_2 - delta)).sqrt()
        } else {
            0.5 - 0.5 * ((delta - e) / (delta + FRAC_PI_2)).sqrt()
        };
        f.clamp(0.0, 1.0) * (self.elevation_count - 1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axes() -> TableAxes {
        TableAxes {
            altitude_count: 32,
            altitude_min_m: 0.0,
            altitude_max_m: 20e3,
            sun_elevation_count: 128,
            sun_elevation_min_rad: (-12.0f64).to_radians(),
            sun_elevation_max_rad: FRAC_PI_2,
            azimuth_count: 64,
            elevation_count: 64,
            bottom_radius_m: 6360e3,
        }
    }

    #[test]
    fn mappings_invert() {
        let a = axes();
        a.validate().unwrap();
        for i in 0..a.altitude_count {
            assert!((a.altitude_coord(a.altitude_m(i)) - i as f64).abs() < 1e-9);
        }
        for i in 0..a.sun_elevation_count {
            assert!((a.sun_elevation_coord(a.sun_elevation_rad(i)) - i as f64).abs() < 1e-6);
        }
        for i in 0..a.azimuth_count {
            assert!((a.azimuth_coord(a.azimuth_rad(i)) - i as f64).abs() < 1e-9);
            assert!((a.azimuth_coord(-a.azimuth_rad(i)) - i as f64).abs() < 1e-9);
        }
        for h in [0.0, 7000.0, 20e3] {
            for j in 0..a.elevation_count {
                assert!((a.elevation_coord(a.elevation_rad(j, h), h) - j as f64).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn fraction_row_weights_sum_to_one_are_exact_at_rows_and_quadratic_between() {
        let a = axes();
        let n = a.sun_elevation_count;
        let sum = |w: &[(usize, f64)]| w.iter().map(|x| x.1).sum::<f64>();
        for (h, sun) in [
            (0.0, -1.0),
            (3000.0, 0.01),
            (20e3, 2.0),
            (f64::NAN, f64::NAN),
        ] {
            let w = a.fraction_row_weights(h, sun);
            assert!((sum(&w) - 1.0).abs() < 1e-12, "{w:?}");
            assert!(w.iter().all(|(r, x)| *r < a.rows() && x.is_finite()));
        }
        // At a row: that row alone.
        for i in [0, 1, 57, n - 2, n - 1] {
            let w = a.fraction_row_weights(a.altitude_m(3), a.sun_elevation_rad(i));
            let at: f64 = w.iter().filter(|x| x.0 == 3 * n + i).map(|x| x.1).sum();
            assert!((at - 1.0).abs() < 1e-9, "sun row {i}: {w:?}");
        }
        // Between rows, a quadratic in the sun's index coordinate is reproduced exactly
        // (Catmull-Rom's; a linear blend's is not): rows holding c² give the coordinate's square.
        let coord = 40.3;
        let sun = a.sun_elevation_at_coord(coord);
        let h = a.altitude_m(5);
        let cubic: f64 = a
            .fraction_row_weights(h, sun)
            .iter()
            .map(|&(r, w)| w * ((r % n) as f64).powi(2))
            .sum();
        assert!((cubic - coord * coord).abs() < 1e-6, "{cubic}");
        let linear: f64 = a
            .row_weights(h, sun)
            .iter()
            .map(|&(r, w)| w * ((r % n) as f64).powi(2))
            .sum();
        assert!((linear - coord * coord).abs() > 0.1, "{linear}");
        // Ground rows of an eye below the first altitude row: linear in the altitude itself.
        let h1 = a.altitude_m(1);
        let g = a
            .ground_fraction_row_weights(0.3 * h1, 0.2, 1.0)
            .expect("first cell");
        assert!((sum(&g) - 1.0).abs() < 1e-12);
        let upper: f64 = g.iter().filter(|x| x.0 / n == 1).map(|x| x.1).sum();
        assert!((upper - 0.3).abs() < 1e-12, "{upper}");
        let sky: f64 = a
            .fraction_row_weights(0.3 * h1, 0.2)
            .iter()
            .filter(|x| x.0 / n == 1)
            .map(|x| x.1)
            .sum();
        assert!((sky - 0.3f64.sqrt()).abs() < 1e-12, "{sky}");
        assert!(a.ground_fraction_row_weights(1.5 * h1, 0.2, 1.0).is_none());
        let gamma = a
            .ground_fraction_row_weights(0.3 * h1, 0.2, 1.0 / 2.4)
            .unwrap();
        let upper_gamma: f64 = gamma.iter().filter(|x| x.0 / n == 1).map(|x| x.1).sum();
        assert!((upper_gamma - 0.3f64.powf(1.0 / 2.4)).abs() < 1e-12);
        assert!(a.ground_fraction_row_weights(0.0, 0.2, 1.0).is_none());
        let raised = TableAxes {
            altitude_min_m: 2.0,
            ..a
        };
        assert!(raised.ground_fraction_row_weights(3.0, 0.2, 1.0).is_none());
    }

    #[test]
    fn sun_rows_are_dense_at_the_horizon_and_never_sparse() {
        let a = axes();
        let step = |i: usize| (a.sun_elevation_rad(i + 1) - a.sun_elevation_rad(i)).to_degrees();
        let n = a.sun_elevation_count;
        let horizon = (0..n - 1)
            .find(|i| a.sun_elevation_rad(i + 1) > 0.0)
            .unwrap();
        assert!(step(horizon) < 0.5, "{}", step(horizon));
        assert!(step(n - 2) < 2.1, "{}", step(n - 2));
        assert!((a.sun_elevation_rad(n - 1) - FRAC_PI_2).abs() < 1e-12);
        assert!((a.sun_elevation_rad(0) - a.sun_elevation_min_rad).abs() < 1e-12);
    }

    #[test]
    fn horizon_sits_between_the_middle_rows() {
        let a = axes();
        let h = 12e3;
        let delta = a.horizon_elevation_rad(h);
        assert!(
            (delta.to_degrees() + 3.52).abs() < 0.05,
            "{}",
            delta.to_degrees()
        );
        assert!(a.elevation_rad(31, h) < delta && a.elevation_rad(32, h) > delta);
        assert!((a.elevation_rad(63, h) - FRAC_PI_2).abs() < 1e-12);
        assert!((a.elevation_rad(0, h) + FRAC_PI_2).abs() < 1e-12);
    }
}
