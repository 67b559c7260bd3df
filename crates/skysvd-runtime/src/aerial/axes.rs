//! The axes of the aerial perspective: the sky's (altitude, sun elevation) rows, a coarser
//! grid of view directions with the sky map's own mappings, and a distance axis along each
//! direction's view ray.
//!
//! Distance "quadratic": node j of n sits at d_j = D · (j / (n − 1))², D the length of the view
//! ray to the ground or the top of the atmosphere ([`crate::geometry::view_ray_length_m`]).
//! Node 0 is the eye (no in-scatter, unit transmittance) and node n − 1 the ray's end; the
//! nodes crowd near the eye, where a ray climbing through the lowest scale height gathers most
//! of its light and column (docs/aerial-perspective.md measures the choice).

use crate::axes::TableAxes;
use crate::error::{Error, Result};

/// The one distance mapping a file may name.
pub const DISTANCE_MAPPING: &str = "quadratic";

/// The largest count of every aerial grid axis (the fraction's and the transmittance's).
pub(crate) const MAX_COUNT: usize = 256;

/// Direction and distance counts of the aerial perspective (its rows are the sky's).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AerialAxes {
    /// Relative azimuths over [0, π] (the sky map's "quadratic" mapping).
    pub azimuth_count: usize,
    /// View elevations (the sky map's "horizon-sqrt" mapping; even, the horizon between the
    /// two middle rows, so rows below it are exactly the rays that meet the ground).
    pub elevation_count: usize,
    /// Distance nodes along each view ray, the eye and the ray's end included.
    pub distance_count: usize,
}

impl AerialAxes {
    /// The default grid: 16 azimuths × 64 elevations × 16 distances (docs/aerial-perspective.md
    /// measures the choice: the elevation rows limit the in-scatter's error most).
    pub fn earth() -> Self {
        AerialAxes {
            azimuth_count: 16,
            elevation_count: 64,
            distance_count: 16,
        }
    }

    /// Checks counts (user input and file headers).
    pub fn validate(&self) -> Result<()> {
        for (name, n) in [
            ("aerial azimuth count", self.azimuth_count),
            ("aerial elevation count", self.elevation_count),
            ("aerial distance count", self.distance_count),
        ] {
            if !(2..=MAX_COUNT).contains(&n) {
                return Err(Error::invalid(
                    name,
                    format!("{n} is outside 2..={MAX_COUNT}"),
                ));
            }
        }
        if self.elevation_count % 2 != 0 {
            return Err(Error::invalid(
                "aerial elevation count",
                format!(
                    "{} must be even (the horizon lies between the two middle rows)",
                    self.elevation_count
                ),
            ));
        }
        Ok(())
    }

    /// The sky's axes with this grid's direction counts: its azimuth and elevation mappings
    /// ([`TableAxes::azimuth_rad`], [`TableAxes::elevation_rad`], their inverses) are the
    /// aerial perspective's.
    pub fn directions(&self, sky: &TableAxes) -> TableAxes {
        TableAxes {
            azimuth_count: self.azimuth_count,
            elevation_count: self.elevation_count,
            ..*sky
        }
    }

    /// Whether elevation row `j` looks below the horizon (its ray ends on the ground).
    pub fn meets_ground(&self, j: usize) -> bool {
        j < self.elevation_count / 2
    }

    /// Stored nodes per direction and channel: 1 … n − 1 (node 0 is zero by definition).
    pub fn stored_nodes(&self) -> usize {
        self.distance_count - 1
    }

    /// Columns of the fraction matrix: `[elevation][azimuth][node 1..n−1][channel]`.
    pub fn columns(&self) -> usize {
        self.elevation_count * self.azimuth_count * self.stored_nodes() * 3
    }

    /// Fraction of the view ray's length at node j: (j / (n − 1))².
    pub fn node_fraction(&self, j: usize) -> f64 {
        let f = j as f64 / (self.distance_count - 1) as f64;
        f * f
    }

    /// Fractional node coordinate of a distance that is `fraction` of the ray's length
    /// (clamped to [0, 1]; NaN → 0).
    pub fn node_coord(&self, fraction: f64) -> f64 {
        let f = if fraction.is_nan() {
            0.0
        } else {
            fraction.clamp(0.0, 1.0)
        };
        f.sqrt() * (self.distance_count - 1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nodes_invert_and_span_the_ray() {
        let a = AerialAxes::earth();
        a.validate().unwrap();
        for j in 0..a.distance_count {
            assert!((a.node_coord(a.node_fraction(j)) - j as f64).abs() < 1e-12);
        }
        assert_eq!(a.node_fraction(0), 0.0);
        assert_eq!(a.node_fraction(a.distance_count - 1), 1.0);
        assert_eq!(a.node_coord(f64::NAN), 0.0);
        assert_eq!(a.node_coord(7.0), (a.distance_count - 1) as f64);
        let odd = AerialAxes {
            elevation_count: 31,
            ..a
        };
        assert!(odd.validate().is_err());
        let huge = AerialAxes {
            distance_count: 1 << 20,
            ..a
        };
        assert!(huge.validate().is_err());
    }

    #[test]
    fn rows_below_the_middle_meet_the_ground() {
        let a = AerialAxes::earth();
        let sky = TableAxes {
            altitude_count: 4,
            altitude_min_m: 0.0,
            altitude_max_m: 20e3,
            sun_elevation_count: 4,
            sun_elevation_min_rad: -0.2,
            sun_elevation_max_rad: 1.5,
            azimuth_count: 64,
            elevation_count: 64,
            bottom_radius_m: 6360e3,
        };
        let d = a.directions(&sky);
        let (bottom, top) = (6360e3, 6460e3);
        for h in [50.0, 2000.0, 20e3] {
            for j in 0..a.elevation_count {
                let mu = d.elevation_rad(j, h).sin();
                let (_, ground) = crate::geometry::view_ray_length_m(bottom, top, bottom + h, mu);
                assert_eq!(ground, a.meets_ground(j), "h {h} row {j}");
            }
        }
    }
}
