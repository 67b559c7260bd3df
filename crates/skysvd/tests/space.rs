//! Viewpoints above the atmosphere's top (60 km for `earth`): the reference path moves a ray's
//! start to where it enters the atmosphere (`geometry::enter_atmosphere`); nothing is
//! scattered or absorbed in the vacuum before it. Checked here against the geometry done
//! independently (3-D vectors, the entry found by bisection), for continuity through the top,
//! and for the limits of segments and of the sun's transmittance.
//! `cargo test --release -p skysvd --test space`.

use skysvd::scattering::Scratch;
use skysvd::sky::{SkyEngine, View};

mod common;
use common::engine;

fn top_m(e: &SkyEngine) -> f64 {
    e.top_altitude_m()
}

fn radiance(view: &View) -> Vec<f64> {
    engine()
        .spectral_radiance(view, &mut Scratch::default())
        .unwrap()
}

fn view(altitude_m: f64, sun_deg: f64, azimuth_deg: f64, elevation_deg: f64) -> View {
    View {
        altitude_m,
        sun_elevation_rad: sun_deg.to_radians(),
        view_azimuth_rad: azimuth_deg.to_radians(),
        view_elevation_rad: elevation_deg.to_radians(),
    }
}

fn relative_difference(a: &[f64], b: &[f64]) -> f64 {
    let scale = a.iter().fold(0.0f64, |m, x| m.max(x.abs())) + 1e-30;
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs() / scale))
}

/// The view from the point where the ray of `v` enters the atmosphere, found with 3-D vectors:
/// eye p = (0, 0, r), direction d, sun s; the entry p + t d with |p + t d| = top by bisection
/// on the descending part of the ray; its own zenith, elevation and the sun's relative azimuth.
/// Returns the entry's view and t, or None if the ray never comes within the top.
fn entry_by_vectors(e: &SkyEngine, v: &View) -> Option<(View, f64)> {
    let (bottom, top) = (e.medium.bottom_radius_m, e.medium.top_radius_m);
    let r = bottom + v.altitude_m;
    let (se, ce) = v.view_elevation_rad.sin_cos();
    let (sa, ca) = v.view_azimuth_rad.sin_cos();
    let (ss, cs) = v.sun_elevation_rad.sin_cos();
    let d = [ce * ca, ce * sa, se];
    let s = [cs, 0.0, ss];
    let at = |t: f64| [t * d[0], t * d[1], r + t * d[2]];
    let norm = |p: [f64; 3]| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    // The closest approach is at t = −r sin e; the entry lies between 0 and it.
    let closest = -r * se;
    if closest <= 0.0 || norm(at(closest)) > top {
        return None;
    }
    let (mut lo, mut hi) = (0.0, closest);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if norm(at(mid)) > top {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let t = 0.5 * (lo + hi);
    let q = at(t);
    let up = q.map(|x| x / norm(q));
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let elevation = dot(d, up).clamp(-1.0, 1.0).asin();
    let sun_elevation = dot(s, up).clamp(-1.0, 1.0).asin();
    // Relative azimuth from ν = cos e cos e_s cos φ + sin e sin e_s.
    let nu = dot(d, s);
    let cos_phi = ((nu - elevation.sin() * sun_elevation.sin())
        / (elevation.cos() * sun_elevation.cos()))
    .clamp(-1.0, 1.0);
    Some((
        View {
            altitude_m: norm(q) - bottom,
            sun_elevation_rad: sun_elevation,
            view_azimuth_rad: cos_phi.acos(),
            view_elevation_rad: elevation,
        },
        t,
    ))
}

#[test]
fn the_sky_from_above_the_top_is_the_sky_from_where_each_ray_enters() {
    let e = engine();
    let mut worst = 0.0f64;
    let mut compared = 0;
    for altitude in [70e3, 100e3, 400e3] {
        for sun in [-15.0, -4.0, 0.5, 25.0, 80.0] {
            for az in [0.0, 60.0, 150.0] {
                for el in [-90.0, -40.0, -12.0, -9.0, -7.0, -5.0, -1.0, 3.0] {
                    let v = view(altitude, sun, az, el);
                    let got = radiance(&v);
                    match entry_by_vectors(e, &v) {
                        Some((at_entry, _)) => {
                            let want = radiance(&at_entry);
                            let d = relative_difference(&want, &got);
                            assert!(d < 1e-6, "{v:?}: {d:e} of the entry's radiance");
                            worst = worst.max(d);
                            compared += 1;
                        }
                        None => assert!(
                            got.iter().all(|x| *x == 0.0),
                            "{v:?} misses the atmosphere but sees {got:?}"
                        ),
                    }
                }
            }
        }
    }
    eprintln!("{compared} rays from above the top: worst {worst:.2e} of the entry's radiance");
    assert!(compared > 60);
}

#[test]
fn radiance_and_sun_transmittance_are_continuous_through_the_top() {
    // One metre of air at 60 km against one of vacuum: nothing visible changes, measured
    // against the brightest of the directions. (Not the horizontal: from just inside the top
    // it grazes ~7 km of the thinnest air, from just outside it sees space.)
    let e = engine();
    let top = top_m(e);
    for sun in [-10.0, -2.0, 5.0, 45.0] {
        for az in [0.0, 90.0, 180.0] {
            let elevations = [-90.0, -30.0, -7.5, -6.0, -3.0, 0.5, 20.0];
            let at = |h: f64| -> Vec<f64> {
                elevations
                    .iter()
                    .flat_map(|el| radiance(&view(h, sun, az, *el)))
                    .collect()
            };
            let (below, above) = (at(top - 1.0), at(top + 1.0));
            let d = relative_difference(&below, &above);
            assert!(d < 1e-3, "sun {sun} az {az}: {d:e}");
        }
        let below = e.sun_transmittance(top - 1.0, f64::to_radians(sun));
        let above = e.sun_transmittance(top + 1.0, f64::to_radians(sun));
        assert!(relative_difference(&below, &above) < 1e-3, "sun {sun}");
    }
}

#[test]
fn segments_from_above_begin_where_the_ray_enters() {
    let e = engine();
    let mut scratch = Scratch::default();
    let v = view(100e3, 20.0, 40.0, -30.0);
    let (at_entry, t0) = entry_by_vectors(e, &v).unwrap();
    // Within the vacuum: nothing scattered, nothing absorbed.
    for d in [0.0, 1.0, 0.5 * t0, t0 - 1.0] {
        let (inscatter, transmittance) = e.spectral_segment(&v, d, &mut scratch).unwrap();
        assert!(inscatter.iter().all(|x| *x == 0.0), "{d} m: {inscatter:?}");
        assert!(transmittance.iter().all(|x| *x == 1.0), "{d} m");
    }
    // Beyond it: the segment of the same air seen from the entry.
    for s in [100.0, 10e3, 60e3] {
        let (a, ta) = e.spectral_segment(&v, t0 + s, &mut scratch).unwrap();
        let (b, tb) = e.spectral_segment(&at_entry, s, &mut scratch).unwrap();
        assert!(relative_difference(&b, &a) < 1e-5, "{s} m past the entry");
        assert!(relative_difference(&tb, &ta) < 1e-6, "{s} m past the entry");
    }
    // The whole ray is the sky.
    let (whole, _) = e.spectral_segment(&v, f64::INFINITY, &mut scratch).unwrap();
    assert_eq!(whole, radiance(&v));
}

#[test]
fn the_sun_from_above_is_dimmed_only_by_the_air_its_ray_crosses() {
    let e = engine();
    let top = top_m(e);
    let r = e.medium.bottom_radius_m + 100e3;
    // Sun above the local horizontal, or its ray passing above the top: unit transmittance.
    for sun in [30.0, 0.0, -5.0] {
        let t = e.sun_transmittance(100e3, f64::to_radians(sun));
        let lowest = r * f64::to_radians(sun.min(0.0)).cos();
        assert!(lowest > e.medium.top_radius_m, "{sun}°");
        assert!(t.iter().all(|x| *x == 1.0), "{sun}°: {t:?}");
    }
    // A ray through the shell: the same as the transmittance from its entry at the top, which
    // is also the continuation of a ray from the top looking as far below its horizontal.
    let sun = -8.5f64.to_radians();
    let t = e.sun_transmittance(100e3, sun);
    let tangent_m = r * sun.cos() - e.medium.bottom_radius_m;
    assert!((0.0..top).contains(&tangent_m));
    let (entry, _) = entry_by_vectors(e, &view(100e3, 0.0, 0.0, sun.to_degrees())).unwrap();
    let from_entry = e.sun_transmittance(entry.altitude_m, entry.view_elevation_rad);
    assert!(relative_difference(&from_entry, &t) < 1e-6);
    assert!(t.iter().all(|x| *x > 0.0 && *x < 1.0), "{t:?}");
    // Below the planet's edge: hidden.
    let hidden = e.sun_transmittance(100e3, -12.0f64.to_radians());
    assert!(hidden.iter().all(|x| *x == 0.0));
}

#[test]
fn viewpoints_above_the_highest_are_refused() {
    let v = view(skysvd::sky::VIEWPOINT_ALTITUDE_MAX_M * 1.01, 10.0, 0.0, 0.0);
    let err = engine()
        .spectral_radiance(&v, &mut Scratch::default())
        .unwrap_err()
        .to_string();
    assert!(err.contains("altitude"), "{err}");
}
