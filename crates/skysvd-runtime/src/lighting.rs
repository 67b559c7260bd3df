//! The light the sky casts on a scene: irradiance on a surface of any orientation and the
//! order-2 spherical-harmonic (SH) projection of the sky for ambient light. Both integrate a
//! reconstructed [`SkyMap`] over the whole sphere, its lower half included (the light from the
//! ground and the air below the horizon), and exclude the sun's disc, whose light is
//! [`crate::SkyModel::sun_irradiance`] · max(0, n·s).
//!
//! Directions are in the world frame of [`crate::convention`] (x east, y north, z up) for a sun
//! at bearing `sun_azimuth_rad`.
//!
//! Fast path: the map's bilinear interpolant integrated cell by cell in the map's own
//! coordinates (a few sub-cells per cell, each weighted by its exact solid angle), mirrored
//! about the sun's vertical plane (the map stores relative azimuths 0…π). Reference path: the
//! same integrals over a fine uniform grid of bilinear lookups in world directions, independent
//! of the map's layout; tests compare the two.

use crate::convention::direction;
use crate::model::SkyMap;
use std::f64::consts::PI;

/// Real SH basis of order ≤ 2 at a unit direction (x, y, z), in the order
/// Y₀₀, Y₁₋₁, Y₁₀, Y₁₁, Y₂₋₂, Y₂₋₁, Y₂₀, Y₂₁, Y₂₂ (Sloan, "Stupid Spherical Harmonics Tricks"):
/// 0.282095; 0.488603 (y, z, x); 1.092548 xy, 1.092548 yz, 0.315392 (3z² − 1), 1.092548 xz,
/// 0.546274 (x² − y²).
#[inline]
pub fn sh9_basis(d: [f64; 3]) -> [f64; 9] {
    let [x, y, z] = d;
    [
        0.282_094_791_773_878_1,
        0.488_602_511_902_919_9 * y,
        0.488_602_511_902_919_9 * z,
        0.488_602_511_902_919_9 * x,
        1.092_548_430_592_079_3 * x * y,
        1.092_548_430_592_079_3 * y * z,
        0.315_391_565_252_520_1 * (3.0 * z * z - 1.0),
        1.092_548_430_592_079_3 * x * z,
        0.546_274_215_296_039_6 * (x * x - y * y),
    ]
}

/// Irradiance (W·m⁻²) on a surface of unit normal `n` from radiance SH coefficients
/// L_lm = ∫ L Y_lm dω: E(n) = Σ Â_l L_lm Y_lm(n), Â₀ = π, Â₁ = 2π/3, Â₂ = π/4 — the clamped
/// cosine's SH convolution (Ramamoorthi & Hanrahan 2001); exact for a sky of order ≤ 2, within a
/// few per cent for a real sky.
///
/// `n` may have any length (it is normalised); a zero or non-finite normal gives zeros.
pub fn sh9_irradiance(coefficients: &[[f32; 3]; 9], n: [f64; 3]) -> [f32; 3] {
    let Some(n) = unit(n) else {
        return [0.0; 3];
    };
    let y = sh9_basis(n);
    let band = [
        PI,
        2.0 * PI / 3.0,
        2.0 * PI / 3.0,
        2.0 * PI / 3.0,
        PI / 4.0,
        PI / 4.0,
        PI / 4.0,
        PI / 4.0,
        PI / 4.0,
    ];
    let mut e = [0.0f64; 3];
    for k in 0..9 {
        for c in 0..3 {
            e[c] += band[k] * coefficients[k][c] as f64 * y[k];
        }
    }
    e.map(|v| v.max(0.0) as f32)
}

/// n / |n|, scaled by its largest component first so that no finite normal (even 1e308 long)
/// overflows; `None` for a zero or non-finite normal.
fn unit(n: [f64; 3]) -> Option<[f64; 3]> {
    let m = n.iter().fold(0f64, |m, v| m.max(v.abs()));
    if !(m.is_finite() && m > 0.0) {
        return None;
    }
    let n = n.map(|v| v / m);
    let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    Some(n.map(|v| v / len))
}

/// [`SkyMap::sh9`]'s quadrature as weights per texel ([`SkyMap::sh9_weights`]).
pub struct Sh9Weights {
    per_texel: Vec<[f64; 9]>,
}

impl Sh9Weights {
    /// L_lm = Σ_texel w[texel][lm] · values[texel] per channel, for the values of a map on the
    /// weights' axes (`[texel][channel]`, as [`SkyMap::values`]).
    pub fn apply(&self, values: &[f32]) -> [[f32; 3]; 9] {
        let mut sh = [[0.0f64; 3]; 9];
        for (w, l) in self.per_texel.iter().zip(values.chunks_exact(3)) {
            for (k, w) in w.iter().enumerate() {
                for c in 0..3 {
                    sh[k][c] += w * l[c] as f64;
                }
            }
        }
        sh.map(|k| k.map(|v| v as f32))
    }
}

impl SkyMap {
    /// Visits the quadrature samples of the sphere: (world direction, solid angle sr, the
    /// map coordinates (column, row) to look up, `None` where the viewpoint sees space). Each cell between four texels is split into `SUB_ROWS` × `SUB_COLUMNS`
    /// sub-cells in map coordinates, each sampled at its centre by the map's bilinear lookup
    /// and weighted by its exact solid angle |sin e₁ − sin e₀| · (θ₁ − θ₀); every sample is
    /// used twice, mirrored about the sun's vertical plane (Σ weights = 4π).
    fn for_each_sample(
        &self,
        sun_azimuth_rad: f64,
        mut f: impl FnMut([f64; 3], f64, Option<(f64, f64)>),
    ) {
        const SUB_ROWS: usize = 3;
        const SUB_COLUMNS: usize = 2;
        let a = &self.axes;
        let sun_az = if sun_azimuth_rad.is_finite() {
            sun_azimuth_rad
        } else {
            0.0
        };
        let rows = (a.elevation_count - 1) * SUB_ROWS;
        let columns = (a.azimuth_count - 1) * SUB_COLUMNS;
        let row_at = |k: f64| k / SUB_ROWS as f64;
        let column_at = |k: f64| k / SUB_COLUMNS as f64;
        // Per sub-column: centre coordinate, azimuth span, the two mirrored bearings' sin/cos.
        struct Column {
            x: f64,
            span: f64,
            one_side: (f64, f64),
            other_side: (f64, f64),
        }
        let column_data: Vec<Column> = (0..columns)
            .map(|c| {
                let theta = a.azimuth_at_coord(column_at(c as f64 + 0.5));
                Column {
                    x: column_at(c as f64 + 0.5),
                    span: a.azimuth_at_coord(column_at(c as f64 + 1.0))
                        - a.azimuth_at_coord(column_at(c as f64)),
                    one_side: (sun_az + theta).sin_cos(),
                    other_side: (sun_az - theta).sin_cos(),
                }
            })
            .collect();
        for r in 0..rows {
            let e = |k: f64| a.elevation_at_coord(row_at(k), self.altitude_m);
            let band = (e(r as f64 + 1.0).sin() - e(r as f64).sin()).abs();
            let centre = e(r as f64 + 0.5);
            let (se, ce) = centre.sin_cos();
            let y = row_at(r as f64 + 0.5);
            let space = centre > self.space_elevation_rad;
            for col in &column_data {
                let at = (!space).then_some((col.x, y));
                let w = band * col.span;
                let ((s1, c1), (s2, c2)) = (col.one_side, col.other_side);
                f([ce * s1, ce * c1, se], w, at);
                f([ce * s2, ce * c2, se], w, at);
            }
        }
    }

    /// Sky irradiance on a surface of normal `normal` (world frame, any length), W·m⁻² per
    /// linear-sRGB channel: E(n) = ∫ L(ω) max(0, n·ω) dω over the sphere, sun disc excluded.
    /// A zero or non-finite normal gives zeros.
    pub fn irradiance(&self, normal: [f64; 3], sun_azimuth_rad: f64) -> [f32; 3] {
        let Some(n) = unit(normal) else {
            return [0.0; 3];
        };
        let mut e = [0.0f64; 3];
        self.for_each_sample(sun_azimuth_rad, |d, w, at| {
            let cos = n[0] * d[0] + n[1] * d[1] + n[2] * d[2];
            if let (true, Some((x, y))) = (cos > 0.0, at) {
                let l = self.lookup(x, y);
                for c in 0..3 {
                    e[c] += l[c] as f64 * cos * w;
                }
            }
        });
        e.map(|v| v as f32)
    }

    /// Order-2 SH coefficients of the sky's radiance, L_lm = ∫ L(ω) Y_lm(ω) dω (basis and order
    /// of [`sh9_basis`], world frame), per linear-sRGB channel, W·m⁻²·sr⁻¹·sr; sun disc excluded.
    /// [`sh9_irradiance`] turns them into irradiance for any normal.
    pub fn sh9(&self, sun_azimuth_rad: f64) -> [[f32; 3]; 9] {
        let mut sh = [[0.0f64; 3]; 9];
        self.for_each_sample(sun_azimuth_rad, |d, w, at| {
            let Some((x, y)) = at else { return };
            let l = self.lookup(x, y);
            for (k, y) in sh9_basis(d).iter().enumerate() {
                for c in 0..3 {
                    sh[k][c] += l[c] as f64 * y * w;
                }
            }
        });
        sh.map(|k| k.map(|v| v as f32))
    }

    /// [`Self::sh9`] as a linear map of the texels, for many maps of one altitude (the
    /// lighting of a whole table): the same samples, each sample's Y_lm · dω spread over the
    /// four texels of its bilinear lookup. Depends on the map's axes, altitude and space cut,
    /// not on its values.
    pub fn sh9_weights(&self, sun_azimuth_rad: f64) -> Sh9Weights {
        let a = &self.axes;
        let mut per_texel = vec![[0.0f64; 9]; a.directions()];
        self.for_each_sample(sun_azimuth_rad, |d, w, at| {
            let Some((x, y)) = at else { return };
            let basis = sh9_basis(d);
            let (i, fi) = crate::axes::cell(x, a.azimuth_count);
            let (j, fj) = crate::axes::cell(y, a.elevation_count);
            for (texel, b) in [
                (j * a.azimuth_count + i, (1.0 - fj) * (1.0 - fi)),
                (j * a.azimuth_count + i + 1, (1.0 - fj) * fi),
                ((j + 1) * a.azimuth_count + i, fj * (1.0 - fi)),
                ((j + 1) * a.azimuth_count + i + 1, fj * fi),
            ] {
                for (t, y) in per_texel[texel].iter_mut().zip(&basis) {
                    *t += y * w * b;
                }
            }
        });
        Sh9Weights { per_texel }
    }

    /// Reference for [`Self::irradiance`]: the integral over a uniform grid of `n` × 2`n` cells
    /// in (sin elevation, bearing), each cell's bilinear lookup at its centre (equal solid
    /// angles 4π / 2n²). Slow; for tests.
    pub fn irradiance_reference(
        &self,
        normal: [f64; 3],
        sun_azimuth_rad: f64,
        n: usize,
    ) -> [f32; 3] {
        let Some(unit_n) = unit(normal) else {
            return [0.0; 3];
        };
        let mut e = [0.0f64; 3];
        self.grid_reference(n, |d, bearing, elevation, w| {
            let cos = unit_n[0] * d[0] + unit_n[1] * d[1] + unit_n[2] * d[2];
            if cos > 0.0 {
                let l = self.radiance(bearing - sun_azimuth_rad, elevation);
                for c in 0..3 {
                    e[c] += l[c] as f64 * cos * w;
                }
            }
        });
        e.map(|v| v as f32)
    }

    /// Reference for [`Self::sh9`] on the grid of [`Self::irradiance_reference`].
    pub fn sh9_reference(&self, sun_azimuth_rad: f64, n: usize) -> [[f32; 3]; 9] {
        let mut sh = [[0.0f64; 3]; 9];
        self.grid_reference(n, |d, bearing, elevation, w| {
            let l = self.radiance(bearing - sun_azimuth_rad, elevation);
            for (k, y) in sh9_basis(d).iter().enumerate() {
                for c in 0..3 {
                    sh[k][c] += l[c] as f64 * y * w;
                }
            }
        });
        sh.map(|k| k.map(|v| v as f32))
    }

    fn grid_reference(&self, n: usize, mut f: impl FnMut([f64; 3], f64, f64, f64)) {
        let n = n.max(1);
        let w = 4.0 * PI / (2 * n * n) as f64;
        for j in 0..n {
            let elevation = (-1.0 + 2.0 * (j as f64 + 0.5) / n as f64).asin();
            for i in 0..2 * n {
                let bearing = 2.0 * PI * (i as f64 + 0.5) / (2 * n) as f64;
                f(direction(bearing, elevation), bearing, elevation, w);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::axes::TableAxes;

    fn map(values: impl Fn(f64, f64) -> [f32; 3]) -> SkyMap {
        let axes = TableAxes {
            altitude_count: 2,
            altitude_min_m: 0.0,
            altitude_max_m: 20e3,
            sun_elevation_count: 2,
            sun_elevation_min_rad: -0.2,
            sun_elevation_max_rad: 1.5,
            azimuth_count: 64,
            elevation_count: 64,
            bottom_radius_m: 6360e3,
        };
        let altitude_m = 3000.0;
        let mut v = vec![];
        for j in 0..64 {
            for i in 0..64 {
                v.extend(values(
                    axes.azimuth_rad(i),
                    axes.elevation_rad(j, altitude_m),
                ));
            }
        }
        SkyMap {
            axes,
            altitude_m,
            sun_elevation_rad: 0.3,
            space_elevation_rad: f64::INFINITY,
            values: v,
        }
    }

    #[test]
    fn a_uniform_sky_gives_pi_on_every_surface() {
        // E = ∫ L max(0, n·ω) dω = π L for any normal; SH: L₀₀ = √(4π) L, the rest 0.
        let m = map(|_, _| [1.0, 2.0, 0.5]);
        for n in [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.3, -0.4, -0.8]] {
            let e = m.irradiance(n, 0.7);
            for (c, l) in [1.0, 2.0, 0.5].iter().enumerate() {
                assert!((e[c] as f64 / (PI * l) - 1.0).abs() < 2e-3, "{n:?}: {e:?}");
            }
        }
        let sh = m.sh9(0.7);
        assert!((sh[0][1] as f64 / (2.0 * (4.0 * PI).sqrt()) - 1.0).abs() < 2e-3);
        for k in 1..9 {
            assert!(sh[k][1].abs() < 5e-3, "{k}: {:?}", sh[k]);
        }
    }

    #[test]
    fn fast_paths_match_the_brute_force_integrals() {
        // A sky with a bright aureole toward the sun, a horizon band and a dark ground.
        let m = map(|theta, e| {
            let glow = (-(theta * theta + (e - 0.3).powi(2)) * 4.0).exp() as f32;
            let sky = if e > -0.03 {
                1.0 + 0.5 * (1.0 - e.sin()) as f32
            } else {
                0.2
            };
            [sky + 3.0 * glow, sky + 2.0 * glow, sky * 1.5 + glow]
        });
        for sun_az in [0.0, 1.3, -2.5] {
            for n in [
                [0.0, 0.0, 1.0],
                [0.0, 0.0, -1.0],
                direction(sun_az, 0.1),
                direction(sun_az + 2.0, -0.3),
            ] {
                let (fast, slow) = (
                    m.irradiance(n, sun_az),
                    m.irradiance_reference(n, sun_az, 400),
                );
                for c in 0..3 {
                    let rel = (fast[c] / slow[c] - 1.0).abs();
                    assert!(rel < 5e-3, "sun {sun_az} n {n:?}: {fast:?} vs {slow:?}");
                }
            }
            let (fast, slow) = (m.sh9(sun_az), m.sh9_reference(sun_az, 400));
            let scale = slow[0][0].abs();
            for k in 0..9 {
                for c in 0..3 {
                    assert!(
                        (fast[k][c] - slow[k][c]).abs() < 5e-3 * scale,
                        "sun {sun_az} k {k}: {:?} vs {:?}",
                        fast[k],
                        slow[k]
                    );
                }
            }
            // The SH irradiance approximates the exact one (smooth sky: within a few per cent).
            let up = sh9_irradiance(&fast, [0.0, 0.0, 1.0]);
            let exact = m.irradiance([0.0, 0.0, 1.0], sun_az);
            assert!((up[1] / exact[1] - 1.0).abs() < 0.05, "{up:?} vs {exact:?}");
        }
        assert_eq!(m.irradiance([0.0; 3], 0.0), [0.0; 3]);
        assert_eq!(m.irradiance([f64::NAN, 0.0, 1.0], 0.0), [0.0; 3]);
    }

    #[test]
    fn texel_weights_give_the_maps_sh() {
        // Any map, a space cut included: the weights are the same quadrature, summed per texel.
        let mut m = map(|theta, e| {
            let glow = (-(theta * theta + (e - 0.1).powi(2)) * 9.0).exp() as f32;
            [1.0 + glow, 0.5 + 2.0 * glow, (e.cos() as f32) * 0.3]
        });
        for space in [f64::INFINITY, 0.2, -0.1] {
            m.space_elevation_rad = space;
            for sun_az in [0.0, 1.1] {
                let (direct, weighted) = (m.sh9(sun_az), m.sh9_weights(sun_az).apply(&m.values));
                let scale = direct[0].iter().fold(0f32, |s, v| s.max(v.abs()));
                for k in 0..9 {
                    for c in 0..3 {
                        let e = (direct[k][c] - weighted[k][c]).abs();
                        assert!(
                            e < 1e-6 * scale,
                            "space {space} k {k}: {direct:?} vs {weighted:?}"
                        );
                    }
                }
            }
        }
    }
}
