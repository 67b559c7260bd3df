//! Ray geometry in a spherically symmetric atmosphere (Bruneton & Neyret 2008, sec. 4), the
//! part a renderer needs: where a view ray ends. A ray starts at radius r (m, from the planet
//! centre) with direction cosine μ to the local zenith; at distance t along it
//!   r_t = √(t² + 2rμt + r²).

/// Highest viewpoint altitude a table or model may have, m (low Earth orbit): above the
/// atmosphere's top a view ray crosses vacuum to where it enters the air, or sees space.
pub const VIEWPOINT_ALTITUDE_MAX_M: f64 = 1.0e6;

/// Radius at distance t (m) along a ray from (r, μ).
#[inline]
pub fn radius_at(r: f64, mu: f64, t: f64) -> f64 {
    (t * t + 2.0 * r * mu * t + r * r).max(0.0).sqrt()
}

/// Distance from (r, μ) to where the ray leaves the sphere of radius `top`, m (0 if it never
/// meets it from outside).
#[inline]
pub fn distance_to_top(top: f64, r: f64, mu: f64) -> f64 {
    let disc = r * r * (mu * mu - 1.0) + top * top;
    if disc < 0.0 {
        return 0.0;
    }
    (-r * mu + disc.sqrt()).max(0.0)
}

/// Distance from (r, μ) to the ground sphere, if the ray hits it, m.
#[inline]
pub fn distance_to_ground(bottom: f64, r: f64, mu: f64) -> Option<f64> {
    if mu >= 0.0 {
        return None;
    }
    let disc = r * r * (mu * mu - 1.0) + bottom * bottom;
    if disc < 0.0 {
        return None;
    }
    Some((-r * mu - disc.sqrt()).max(0.0))
}

/// Distance from (r, μ) to where the ray enters the sphere of radius `top`, m: 0 for a
/// viewpoint inside it (r ≤ top); for one above it, the nearer root of r_t = top,
/// t₀ = −rμ − √(r²(μ² − 1) + top²), or `None` if the ray passes the sphere or looks away from it
/// (μ ≥ 0 or a negative discriminant). Light from space reaches such a viewpoint unchanged
/// through the vacuum, so everything it sees begins at t₀.
#[inline]
pub fn distance_into_top(top: f64, r: f64, mu: f64) -> Option<f64> {
    if r <= top {
        return Some(0.0);
    }
    let disc = r * r * (mu * mu - 1.0) + top * top;
    (mu < 0.0 && disc >= 0.0).then(|| (-r * mu - disc.sqrt()).max(0.0))
}

/// Length of the part of a view ray from (r, μ) that is in the air, m: its length
/// ([`view_ray_length_m`]) less the vacuum before it enters the atmosphere
/// ([`distance_into_top`]; none inside it), 0 for a ray that passes it. The aerial
/// perspective's distance nodes lie along this part.
#[inline]
pub fn air_length_m(bottom: f64, top: f64, r: f64, mu: f64) -> f64 {
    let (length, _) = view_ray_length_m(bottom, top, r, mu);
    match distance_into_top(top, r, mu) {
        Some(entry) => (length - entry).max(0.0),
        None => 0.0,
    }
}

/// Elevation above which a viewpoint sees space, rad: from above the atmosphere's top every ray
/// higher than the top's tangent, −acos(top / r), passes it ([`distance_into_top`] is `None`)
/// and its radiance is exactly 0; from inside, +∞ (every ray sees air).
#[inline]
pub fn space_elevation_rad(bottom: f64, top: f64, altitude_m: f64) -> f64 {
    let r = bottom + altitude_m.max(0.0);
    if r > top {
        -(top / r).acos()
    } else {
        f64::INFINITY
    }
}

/// Length of a view ray from (r, μ), m: to the ground if it meets it, else to the top of the
/// atmosphere; and whether it meets the ground. The sky's ray and the aerial perspective's
/// distance axis both end there.
#[inline]
pub fn view_ray_length_m(bottom: f64, top: f64, r: f64, mu: f64) -> (f64, bool) {
    match distance_to_ground(bottom, r, mu) {
        Some(d) => (d, true),
        None => (distance_to_top(top, r, mu), false),
    }
}
