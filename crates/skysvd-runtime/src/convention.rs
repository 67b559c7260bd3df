//! The one angle convention of skysvd, used by the runtime, the CLI, the viewer and every
//! binding (docs/conventions.md):
//!
//! - World frame: x east, y north, z up (a local east-north-up frame at the viewpoint).
//! - Azimuth: a compass bearing, clockwise from north seen from above: north 0, east π/2.
//!   A direction of azimuth α and elevation e is (cos e sin α, cos e cos α, sin e).
//! - Sun azimuth: the bearing of the sun in the same frame.
//! - Relative (view) azimuth: view azimuth − sun azimuth; 0 looks toward the sun. The sky is
//!   mirror-symmetric about the sun's vertical plane, so its sign never matters to radiance.
//! - Camera yaw: the bearing of the view centre; pitch: its elevation.
//!
//! Radians everywhere in code; degrees only at the CLI, file headers and binding surfaces that
//! say so.

/// Unit direction of a bearing and an elevation (rad) in the world frame (x east, y north, z up).
#[inline]
pub fn direction(azimuth_rad: f64, elevation_rad: f64) -> [f64; 3] {
    let (se, ce) = elevation_rad.sin_cos();
    let (sa, ca) = azimuth_rad.sin_cos();
    [ce * sa, ce * ca, se]
}

/// (bearing in (−π, π], elevation in [−π/2, π/2]) of a world direction (need not be unit);
/// a vertical direction has bearing 0.
#[inline]
pub fn angles(d: [f64; 3]) -> (f64, f64) {
    let horizontal = d[0].hypot(d[1]);
    (d[0].atan2(d[1]), d[2].atan2(horizontal))
}

/// The view azimuth relative to the sun, rad: 0 toward the sun's bearing.
#[inline]
pub fn relative_azimuth(view_azimuth_rad: f64, sun_azimuth_rad: f64) -> f64 {
    view_azimuth_rad - sun_azimuth_rad
}

/// The world direction of a direction given relative to the sun (relative azimuth, elevation),
/// for a sun at `sun_azimuth_rad`.
#[inline]
pub fn direction_from_relative(
    relative_azimuth_rad: f64,
    elevation_rad: f64,
    sun_azimuth_rad: f64,
) -> [f64; 3] {
    direction(relative_azimuth_rad + sun_azimuth_rad, elevation_rad)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compass_bearings() {
        let close = |a: [f64; 3], b: [f64; 3]| (0..3).all(|i| (a[i] - b[i]).abs() < 1e-12);
        assert!(close(direction(0.0, 0.0), [0.0, 1.0, 0.0])); // north
        assert!(close(
            direction(std::f64::consts::FRAC_PI_2, 0.0),
            [1.0, 0.0, 0.0]
        )); // east
        assert!(close(
            direction(1.0, std::f64::consts::FRAC_PI_2),
            [0.0, 0.0, 1.0]
        ));
        for (az, el) in [(0.3, 0.2), (-2.0, -0.7), (3.0, 1.2)] {
            let (a, e) = angles(direction(az, el));
            assert!((a - az).abs() < 1e-12 && (e - el).abs() < 1e-12);
        }
        assert_eq!(angles([0.0, 0.0, 2.0]), (0.0, std::f64::consts::FRAC_PI_2));
    }
}
