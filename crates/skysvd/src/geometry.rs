//! Ray geometry in a spherically symmetric atmosphere (Bruneton & Neyret 2008, sec. 4).
//!
//! A ray starts at radius r (m, from the planet centre) with direction cosine μ to the local
//! zenith; the sun has zenith cosine μ_s and the ray–sun cosine is ν. At distance t along it:
//!   r_t = √(t² + 2rμt + r²),  μ_t = (rμ + t)/r_t,  μ_s,t = (rμ_s + tν)/r_t,  ν unchanged.

// The distances a renderer needs live in the runtime (one implementation, re-exported).
pub use skysvd_runtime::geometry::{
    air_length_m, distance_into_top, distance_to_ground, distance_to_top, radius_at,
    space_elevation_rad, view_ray_length_m,
};

/// A ray's start moved to where it enters the atmosphere: the distance t₀ from the viewpoint
/// ([`distance_into_top`]; 0 inside the atmosphere) and the ray's (r, μ, μ_s) there, ν
/// unchanged: r₀ = top, μ₀ = (rμ + t₀)/r₀, μ_s,0 = (rμ_s + t₀ν)/r₀ (the module's relations; r₀ is
/// set to `top` exactly so that rounding never leaves it outside).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Entry {
    pub distance_m: f64,
    pub radius_m: f64,
    pub mu: f64,
    pub mu_s: f64,
}

/// The [`Entry`] of the ray from (r, μ) with sun (μ_s, ν), or `None` when a viewpoint above the
/// atmosphere looks past it (it then sees space: no radiance, unit transmittance).
pub fn enter_atmosphere(top: f64, r: f64, mu: f64, mu_s: f64, nu: f64) -> Option<Entry> {
    let t0 = distance_into_top(top, r, mu)?;
    if r <= top {
        return Some(Entry {
            distance_m: 0.0,
            radius_m: r,
            mu,
            mu_s,
        });
    }
    Some(Entry {
        distance_m: t0,
        radius_m: top,
        mu: ((r * mu + t0) / top).clamp(-1.0, 1.0),
        mu_s: ((r * mu_s + t0 * nu) / top).clamp(-1.0, 1.0),
    })
}

/// Cosine of the zenith angle of the geometric horizon seen from radius r: −√(1 − (R/r)²).
#[inline]
pub fn horizon_cos_zenith(bottom: f64, r: f64) -> f64 {
    -(1.0 - (bottom / r).min(1.0).powi(2)).max(0.0).sqrt()
}

/// Distances t in (0, t_max) at which a ray from (r, μ) crosses the sphere of radius `level`.
pub fn sphere_crossings(r: f64, mu: f64, level: f64, t_max: f64, out: &mut Vec<f64>) {
    let disc = r * r * (mu * mu - 1.0) + level * level;
    if disc < 0.0 {
        return;
    }
    let s = disc.sqrt();
    for t in [-r * mu - s, -r * mu + s] {
        if t > 0.0 && t < t_max {
            out.push(t);
        }
    }
}

/// Distances in (0, t_max) where a ray enters or leaves the planet's shadow: the cylinder of
/// radius `bottom` behind the planet along the sun direction (the sun taken as a point).
pub fn shadow_crossings(
    bottom: f64,
    r: f64,
    mu: f64,
    mu_s: f64,
    nu: f64,
    t_max: f64,
    out: &mut Vec<f64>,
) {
    // |p − (p·s)s|² = R² with p = p0 + t d, p0·d = rμ, p0·s = rμ_s, d·s = ν:
    // (1 − ν²) t² + 2 (rμ − rμ_s ν) t + r²(1 − μ_s²) − R² = 0, on the night side p·s < 0.
    let a = 1.0 - nu * nu;
    let b = r * mu - r * mu_s * nu;
    let c = r * r * (1.0 - mu_s * mu_s) - bottom * bottom;
    let mut push = |t: f64| {
        if t > 0.0 && t < t_max && r * mu_s + t * nu <= 0.0 {
            out.push(t);
        }
    };
    if a > 1e-12 {
        let disc = b * b - a * c;
        if disc >= 0.0 {
            let s = disc.sqrt();
            push((-b - s) / a);
            push((-b + s) / a);
        }
    }
    // Where the ray crosses the terminator plane p·s = 0 inside the cylinder.
    if nu.abs() > 1e-12 {
        let t = -r * mu_s / nu;
        if t > 0.0 && t < t_max && a * t * t + 2.0 * b * t + c < 0.0 {
            out.push(t);
        }
    }
}

/// Fraction of the sun's disc above the horizon of a point at radius r (Bruneton 2017's
/// smoothstep approximation over the disc's angular radius ρ):
/// smoothstep(−ρ sin θ_h, ρ sin θ_h, μ_s − cos θ_h), with sin θ_h = R/r, cos θ_h = −√(1 − (R/r)²).
#[inline]
pub fn sun_visible_fraction(bottom: f64, r: f64, mu_s: f64, angular_radius_rad: f64) -> f64 {
    let sin_h = (bottom / r).min(1.0);
    let width = angular_radius_rad * sin_h;
    let x = ((mu_s - horizon_cos_zenith(bottom, r) + width) / (2.0 * width)).clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// Whether the (point) sun is above the horizon of a point at radius r with sun cosine μ_s.
#[inline]
pub fn sun_visible(bottom: f64, r: f64, mu_s: f64) -> bool {
    mu_s >= horizon_cos_zenith(bottom, r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances_are_consistent() {
        let (bottom, top) = (6360e3, 6420e3);
        let r = bottom + 1000.0;
        for mu in [-1.0, -0.5, -0.01, 0.0, 0.3, 1.0] {
            let d = distance_to_top(top, r, mu);
            assert!((radius_at(r, mu, d) - top).abs() < 1e-3);
            if let Some(g) = distance_to_ground(bottom, r, mu) {
                assert!((radius_at(r, mu, g) - bottom).abs() < 1e-3);
            }
        }
        assert!(distance_to_ground(bottom, r, horizon_cos_zenith(bottom, r) + 1e-6).is_none());
        assert!(distance_to_ground(bottom, r, horizon_cos_zenith(bottom, r) - 1e-6).is_some());
    }

    #[test]
    fn entry_is_on_the_ray_and_the_top() {
        let (bottom, top) = (6360e3, 6420e3);
        let r = bottom + 100e3;
        let (mu_s, phi) = (0.3f64, 0.7f64);
        for mu in [-1.0f64, -0.5, -0.2, -0.16, 0.0, 0.4] {
            let sin = (1.0 - mu * mu).sqrt();
            let nu = sin * (1.0 - mu_s * mu_s).sqrt() * phi.cos() + mu * mu_s;
            let Some(e) = enter_atmosphere(top, r, mu, mu_s, nu) else {
                // Misses: the ray's lowest radius r·√(1 − μ²) is above the top, or it looks up.
                assert!(mu >= 0.0 || r * sin > top, "{mu}");
                continue;
            };
            assert!((radius_at(r, mu, e.distance_m) - top).abs() < 1e-6, "{mu}");
            // The direction and the sun keep their angles to the ray: the point at distance s
            // beyond the entry is the same seen from either start.
            for s in [1e3, 50e3] {
                let (a, b) = (
                    radius_at(r, mu, e.distance_m + s),
                    radius_at(e.radius_m, e.mu, s),
                );
                assert!((a - b).abs() < 1e-5 * a, "{mu} {s}");
                let (sa, sb) = (
                    (r * mu_s + (e.distance_m + s) * nu) / a,
                    (top * e.mu_s + s * nu) / b,
                );
                assert!((sa - sb).abs() < 1e-9, "{mu} {s}");
            }
        }
        // Inside the atmosphere nothing moves.
        let inside = enter_atmosphere(top, bottom + 5e3, -0.3, 0.2, 0.1).unwrap();
        assert_eq!((inside.distance_m, inside.radius_m), (0.0, bottom + 5e3));
    }

    #[test]
    fn shadow_crossings_match_visibility() {
        let (bottom, top) = (6360e3, 6420e3);
        let r = bottom + 500.0;
        let (mu, mu_s) = (0.05f64, -0.1f64);
        let nu = (1.0 - mu * mu).sqrt() * (1.0 - mu_s * mu_s).sqrt() + mu * mu_s; // toward the sun
        let t_max = distance_to_top(top, r, mu);
        let mut ts = vec![];
        shadow_crossings(bottom, r, mu, mu_s, nu, t_max, &mut ts);
        ts.sort_by(f64::total_cmp);
        let vis = |t: f64| {
            let rt = radius_at(r, mu, t);
            sun_visible(bottom, rt, (r * mu_s + t * nu) / rt)
        };
        // Visibility is constant between crossings and flips at each one.
        let mut edges = vec![0.0];
        edges.extend(&ts);
        edges.push(t_max);
        for w in edges.windows(2) {
            let probe = [
                w[0] + 0.01 * (w[1] - w[0]),
                0.5 * (w[0] + w[1]),
                w[1] - 0.01 * (w[1] - w[0]),
            ];
            let v: Vec<bool> = probe.iter().map(|t| vis(*t)).collect();
            assert!(v[0] == v[1] && v[1] == v[2], "{w:?} {v:?}");
        }
        assert!(!ts.is_empty());
    }
}
