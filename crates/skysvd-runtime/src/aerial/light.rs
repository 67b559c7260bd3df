//! The light that reaches a surface point at its own altitude: the sun through the air above
//! it, and the sky's irradiance from the model's per-row SH.

use crate::error::{Error, Result};
use crate::lighting::sh9_irradiance;
use crate::SkyModel;

/// Sun and sky light at a surface point's altitude.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceLight {
    /// Transmittance from the point to the sun per channel.
    pub sun_transmittance: [f32; 3],
    /// Solar irradiance on a surface facing the sun, W·m⁻² (times max(0, n·s) for a normal n).
    pub sun_irradiance: [f32; 3],
    /// The sky's order-2 SH with the sun at bearing 0 (W·m⁻²·sr⁻¹·sr, sun disc excluded).
    pub sky_sh9_sun_frame: [[f32; 3]; 9],
}

/// Coefficients of the sky turned about the vertical by a bearing β (clockwise from north, as
/// a sun moving from bearing 0 to β): L'(d) = L(R(−β) d). Per band, each (m, −m) pair turns
/// by m·β in Sloan's basis order (`lighting::sh9_basis`): (Y₁₋₁, Y₁₁) ∝ (y, x) and
/// (Y₂₋₁, Y₂₁) ∝ (yz, xz) by β, (Y₂₋₂, Y₂₂) ∝ (xy, (x² − y²)/2) by 2β.
pub fn rotate_sh9_about_up(sh: &[[f32; 3]; 9], bearing_rad: f64) -> [[f32; 3]; 9] {
    let b = if bearing_rad.is_finite() {
        bearing_rad
    } else {
        0.0
    };
    let (s1, c1) = b.sin_cos();
    let (s2, c2) = (2.0 * b).sin_cos();
    let mut out = *sh;
    let mut turn = |p: usize, q: usize, s: f64, c: f64| {
        for ch in 0..3 {
            let (a, x) = (sh[p][ch] as f64, sh[q][ch] as f64);
            out[p][ch] = (a * c - x * s) as f32;
            out[q][ch] = (a * s + x * c) as f32;
        }
    };
    turn(1, 3, s1, c1);
    turn(5, 7, s1, c1);
    turn(4, 8, s2, c2);
    out
}

impl SurfaceLight {
    /// Sky irradiance (W·m⁻²) on a surface of world normal `normal` (any length) for a sun at
    /// bearing `sun_azimuth_rad`: the SH irradiance of the normal turned into the sun's frame.
    pub fn sky_irradiance(&self, normal: [f64; 3], sun_azimuth_rad: f64) -> [f32; 3] {
        let b = if sun_azimuth_rad.is_finite() {
            sun_azimuth_rad
        } else {
            0.0
        };
        let (s, c) = b.sin_cos();
        // R(−β): the bearing of the normal relative to the sun.
        let n = [
            normal[0] * c - normal[1] * s,
            normal[0] * s + normal[1] * c,
            normal[2],
        ];
        sh9_irradiance(&self.sky_sh9_sun_frame, n)
    }

    /// The sky's SH in the world frame for a sun at bearing `sun_azimuth_rad`.
    pub fn sky_sh9(&self, sun_azimuth_rad: f64) -> [[f32; 3]; 9] {
        rotate_sh9_about_up(&self.sky_sh9_sun_frame, sun_azimuth_rad)
    }
}

impl SkyModel {
    /// The light at a surface point of altitude `altitude_m` with the sun at
    /// `sun_elevation_rad` above that point's horizon: sun transmittance and irradiance (as
    /// [`SkyModel::sun_irradiance`]) and the sky's SH, bilinear over the rows. Needs a model
    /// with an aerial perspective (the SH table is part of it).
    pub fn surface_light(&self, altitude_m: f64, sun_elevation_rad: f64) -> Result<SurfaceLight> {
        let aerial = self.aerial.as_ref().ok_or_else(no_aerial)?;
        let mut sh = [[0.0f32; 3]; 9];
        for (row, w) in self.row_weights(altitude_m, sun_elevation_rad) {
            for (k, coefficient) in sh.iter_mut().enumerate() {
                for c in 0..3 {
                    coefficient[c] += w as f32 * aerial.sky_sh[(row * 9 + k) * 3 + c];
                }
            }
        }
        Ok(SurfaceLight {
            sun_transmittance: self.sun_transmittance(altitude_m, sun_elevation_rad),
            sun_irradiance: self.sun_irradiance(altitude_m, sun_elevation_rad),
            sky_sh9_sun_frame: sh,
        })
    }

    /// One frame's aerial volume at a viewpoint and sun ([`crate::aerial::AerialVolume`]); `None`
    /// if the model has no aerial perspective.
    pub fn aerial_volume(
        &self,
        altitude_m: f64,
        sun_elevation_rad: f64,
    ) -> Option<crate::aerial::AerialVolume> {
        let mut v = crate::aerial::AerialVolume::default();
        self.aerial_volume_into(altitude_m, sun_elevation_rad, &mut v)
            .then_some(v)
    }

    /// As [`Self::aerial_volume`], reusing `volume`'s storage; false without an aerial
    /// perspective.
    pub fn aerial_volume_into(
        &self,
        altitude_m: f64,
        sun_elevation_rad: f64,
        volume: &mut crate::aerial::AerialVolume,
    ) -> bool {
        let Some(aerial) = &self.aerial else {
            return false;
        };
        let (rows, conditions) = (
            self.fraction_row_weights(altitude_m, sun_elevation_rad),
            self.depth_weights(),
        );
        let ground = self.ground_fraction_row_weights(altitude_m, sun_elevation_rad);
        aerial.volume_into(
            &self.axes,
            crate::aerial::Blend {
                rows: &rows,
                ground_rows: ground.as_deref(),
                conditions: &conditions,
            },
            self.top_radius_m,
            altitude_m,
            sun_elevation_rad,
            volume,
        );
        true
    }

    /// In-scatter and transmittance of the first `distance_m` metres of one view ray (relative
    /// azimuth, elevation, rad): reconstructs a sky map and a volume (use
    /// [`Self::aerial_volume`] and [`crate::aerial::AerialVolume::aerial_perspective`] for many).
    pub fn aerial_perspective(
        &self,
        altitude_m: f64,
        sun_elevation_rad: f64,
        view_azimuth_rad: f64,
        view_elevation_rad: f64,
        distance_m: f64,
    ) -> Result<crate::aerial::AerialPerspective> {
        let volume = self
            .aerial_volume(altitude_m, sun_elevation_rad)
            .ok_or_else(no_aerial)?;
        let map = self.sky_map(altitude_m, sun_elevation_rad);
        Ok(volume.aerial_perspective(&map, view_azimuth_rad, view_elevation_rad, distance_m))
    }
}

fn no_aerial() -> Error {
    Error::invalid(
        "model",
        "it has no aerial perspective (bake without --no-aerial and compress again)",
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::axes::TableAxes;
    use crate::model::SkyMap;

    fn map() -> SkyMap {
        let axes = TableAxes {
            altitude_count: 2,
            altitude_min_m: 0.0,
            altitude_max_m: 20e3,
            sun_elevation_count: 2,
            sun_elevation_min_rad: -0.2,
            sun_elevation_max_rad: 1.5,
            azimuth_count: 16,
            elevation_count: 16,
            bottom_radius_m: 6360e3,
        };
        SkyMap {
            axes,
            altitude_m: 3000.0,
            sun_elevation_rad: 0.3,
            space_elevation_rad: f64::INFINITY,
            values: (0..axes.directions() * 3)
                .map(|i| 1.0 + (i as f32 * 0.11).sin() + 0.01 * i as f32)
                .collect(),
        }
    }

    #[test]
    fn rotated_sh_matches_the_sky_turned_with_its_sun() {
        let m = map();
        let sun_frame = m.sh9(0.0);
        for bearing in [0.4, 1.7, -2.5, 3.1] {
            let want = m.sh9(bearing);
            let got = rotate_sh9_about_up(&sun_frame, bearing);
            for k in 0..9 {
                for c in 0..3 {
                    let scale = want[0][c].abs();
                    assert!(
                        (got[k][c] - want[k][c]).abs() <= 1e-5 * scale,
                        "bearing {bearing} coefficient {k}: {} vs {}",
                        got[k][c],
                        want[k][c]
                    );
                }
            }
        }
    }

    #[test]
    fn irradiance_turns_the_normal_into_the_sun_frame() {
        let m = map();
        let light = SurfaceLight {
            sun_transmittance: [1.0; 3],
            sun_irradiance: [1.0; 3],
            sky_sh9_sun_frame: m.sh9(0.0),
        };
        let bearing = 1.1;
        for n in [[0.0, 0.0, 1.0], [0.6, -0.3, 0.5], [-1.0, 0.2, -0.1]] {
            let want = crate::lighting::sh9_irradiance(&m.sh9(bearing), n);
            let got = light.sky_irradiance(n, bearing);
            for c in 0..3 {
                assert!((got[c] - want[c]).abs() <= 1e-5 * want[c].abs().max(1.0));
            }
        }
    }
}
