//! Physics checks of the reference path (`SkyEngine::spectral_radiance`): closed forms in the
//! optically thin limit, symmetry, linearity, conservation of energy, convergence under
//! refinement, the order-2 truncation deficit, order 2 against a brute-force integral and
//! agreement with DISORT (on the Earth and in the plane-parallel limit).
//!
//! Configurations are coarse and use 1–3 wavelengths so the file runs in well under a minute.
//! Figures are printed with `eprintln!` (see them with `cargo test --test physics -- --nocapture`);
//! `docs/physics.md` records the measured values.

use skysvd::atmosphere::{AtmosphereConfig, Medium, SolarIrradiance, SpectralValue};
use skysvd::progress::Silent;
use skysvd::quadrature::gauss_legendre_on;
use skysvd::scattering::{Integrator, Scratch};
use skysvd::sky::{SkyEngine, View};
use skysvd::transmittance::columns_to_top_exact;
use std::f64::consts::{FRAC_PI_2, PI};

const RAYLEIGH_TOML: &str = r#"
name = "test-rayleigh"
bottom_radius_m = 6360000.0
top_radius_m = 6420000.0
ground_albedo = 0.0
solar_irradiance = 1.0

[sampling]
wavelengths_nm = [440.0, 680.0]

[[constituents]]
name = "molecules"
density = { type = "exponential", scale_height_m = 8000.0 }
scattering_per_m = { coefficient = 1.24062e-6, exponent = 4.0 }
absorption_per_m = 0.0
phase = { type = "rayleigh" }
"#;

const HG_TOML: &str = r#"
name = "test-hg"
bottom_radius_m = 6360000.0
top_radius_m = 6420000.0
ground_albedo = 0.0
solar_irradiance = 1.0

[sampling]
wavelengths_nm = [550.0]

[[constituents]]
name = "aerosol"
density = { type = "exponential", scale_height_m = 1200.0 }
scattering_per_m = 4.0e-5
absorption_per_m = 4.0e-6
phase = { type = "henyey-greenstein", g = 0.7 }
"#;

fn config(text: &str) -> AtmosphereConfig {
    AtmosphereConfig::from_toml(text, "physics test").unwrap()
}

/// Multiplies every scattering and absorption coefficient by `f`.
fn scale_coefficients(mut c: AtmosphereConfig, f: f64) -> AtmosphereConfig {
    for k in &mut c.constituents {
        k.scattering_per_m = k.scattering_per_m.scaled(f);
        k.absorption_per_m = k.absorption_per_m.scaled(f);
    }
    c
}

/// Cheap solver tables (the symmetry and linearity tests need only a consistent solution).
fn coarse(mut c: AtmosphereConfig) -> AtmosphereConfig {
    let s = &mut c.sampling;
    s.solver_points_per_panel = 2;
    s.sphere_sky_elevations = 6;
    s.sphere_ground_elevations = 3;
    s.sphere_azimuths = 6;
    s.source_radii = 6;
    s.source_sun_cosines = 8;
    s.source_view_cosines = 10;
    s.source_azimuths = 6;
    c
}

fn engine(c: AtmosphereConfig) -> SkyEngine {
    SkyEngine::new(c, &Silent).unwrap()
}

fn view(altitude_m: f64, sun_deg: f64, az_deg: f64, el_deg: f64) -> View {
    View {
        altitude_m,
        sun_elevation_rad: sun_deg.to_radians(),
        view_azimuth_rad: az_deg.to_radians(),
        view_elevation_rad: el_deg.to_radians(),
    }
}

fn radiance(e: &SkyEngine, v: &View) -> Vec<f64> {
    e.spectral_radiance(v, &mut Scratch::default()).unwrap()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Optically thin, single scattering, black ground: L = E Σ_i β_i p_i(ν) C_i(view ray), with
/// the column C_i computed exactly (and checked against H(1 − e^{−Z/H})/μ, its plane-parallel
/// value). ν is the cosine between the view and the sun: azimuth 0 looks toward the sun.
#[test]
fn thin_single_scattering_matches_closed_form() {
    for text in [RAYLEIGH_TOML, HG_TOML] {
        let mut c = scale_coefficients(config(text), 1e-4);
        c.sampling.max_scattering_order = 1;
        let e = engine(c);
        let m: &Medium = &e.medium;
        assert_eq!(e.multiple.orders, 1);
        let sun = 60.0f64;
        let mut worst: f64 = 0.0;
        let mut worst_pp: f64 = 0.0;
        for altitude in [0.0, 3000.0] {
            for el in [30.0, 45.0, 60.0, 75.0, 90.0f64] {
                for az in [0.0, 45.0, 90.0, 135.0, 180.0f64] {
                    let v = view(altitude, sun, az, el);
                    let got = radiance(&e, &v);
                    let r = m.bottom_radius_m + altitude;
                    let mu = el.to_radians().sin();
                    let mut cols = vec![0.0; m.constituents.len()];
                    columns_to_top_exact(m, r, mu, 24, &mut cols);
                    let nu = el.to_radians().cos() * sun.to_radians().cos() * az.to_radians().cos()
                        + el.to_radians().sin() * sun.to_radians().sin();
                    for (l, g) in got.iter().enumerate() {
                        let expect: f64 = m
                            .constituents
                            .iter()
                            .zip(&cols)
                            .map(|(k, col)| {
                                m.solar_irradiance[l]
                                    * k.scattering_per_m[l]
                                    * k.phase.eval(nu)
                                    * col
                            })
                            .sum();
                        worst = worst.max(rel(*g, expect));
                        // Plane-parallel column: H e^{−h0/H}(1 − e^{−(Z−h0)/H})/μ (within ~1 %
                        // of the spherical one at 30° elevation).
                        let h_top = m.top_radius_m - m.bottom_radius_m;
                        let pp: f64 = m
                            .config
                            .constituents
                            .iter()
                            .zip(&m.constituents)
                            .map(|(kc, k)| {
                                let skysvd::atmosphere::DensityProfile::Exponential {
                                    scale_height_m: h,
                                } = kc.density
                                else {
                                    unreachable!()
                                };
                                let col = h
                                    * (-altitude / h).exp()
                                    * (1.0 - (-(h_top - altitude) / h).exp())
                                    / mu;
                                m.solar_irradiance[l]
                                    * k.scattering_per_m[l]
                                    * k.phase.eval(nu)
                                    * col
                            })
                            .sum();
                        worst_pp = worst_pp.max(rel(*g, pp));
                        if el == 90.0 {
                            assert!(rel(*g, pp) < 1e-3, "zenith: {g} vs plane-parallel {pp}");
                        }
                    }
                }
            }
        }
        eprintln!(
            "thin single scattering ({}): worst relative error {worst:.2e} (exact column), {worst_pp:.2e} (plane-parallel column)",
            e.medium.config.name
        );
        assert!(worst < 5e-3, "worst relative error {worst}");
        assert!(worst_pp < 2e-2, "plane-parallel column off by {worst_pp}");
    }
    // Phase convention: with a forward-scattering HG aerosol, looking toward the sun's azimuth
    // (0) is far brighter than looking away (180) at the same elevation.
    let mut c = scale_coefficients(config(HG_TOML), 1e-4);
    c.sampling.max_scattering_order = 1;
    let e = engine(c);
    let toward = radiance(&e, &view(0.0, 60.0, 0.0, 60.0))[0];
    let away = radiance(&e, &view(0.0, 60.0, 180.0, 60.0))[0];
    assert!(toward > 20.0 * away, "toward {toward} away {away}");
}

/// ±azimuth give the same radiance, and the radiance is continuous through azimuth 0 and π.
#[test]
fn azimuth_mirror_symmetry_and_continuity() {
    let mut c = coarse(config(RAYLEIGH_TOML));
    c.ground_albedo = SpectralValue::Constant(0.3);
    c.sampling.max_scattering_order = 3;
    let mut aer = config(HG_TOML).constituents.remove(0);
    aer.name = "aerosol".into();
    c.constituents.push(aer);
    c.sampling.wavelengths_nm = vec![550.0];
    let e = engine(c);
    let mut worst_mirror: f64 = 0.0;
    let mut worst_cont: f64 = 0.0;
    for (alt, sun) in [(0.0, 20.0), (0.0, -4.0), (5000.0, 45.0), (30000.0, 2.0)] {
        for el in [-60.0, -5.0, 0.0, 3.0, 20.0, 70.0] {
            for az in [10.0, 60.0, 100.0, 170.0] {
                let a = radiance(&e, &view(alt, sun, az, el))[0];
                let b = radiance(&e, &view(alt, sun, -az, el))[0];
                let c2 = radiance(&e, &view(alt, sun, 360.0 - az, el))[0];
                worst_mirror = worst_mirror.max(rel(a, b)).max(rel(c2, b));
            }
            for az0 in [0.0f64, 180.0] {
                let a = radiance(&e, &view(alt, sun, az0, el))[0];
                let d = 1e-6f64.to_degrees();
                let b = radiance(&e, &view(alt, sun, az0 + d, el))[0];
                let c2 = radiance(&e, &view(alt, sun, az0 - d, el))[0];
                worst_cont = worst_cont.max(rel(a, b)).max(rel(a, c2));
            }
        }
    }
    eprintln!("azimuth: mirror asymmetry {worst_mirror:.1e}, jump over 1e-6 rad {worst_cont:.1e}");
    assert!(worst_mirror < 1e-10, "{worst_mirror}");
    assert!(worst_cont < 1e-5, "{worst_cont}");
}

/// Radiance goes to zero with the density, linearly in the thin limit (all orders, black ground).
#[test]
fn radiance_is_linear_in_density_when_thin() {
    let base = coarse(config(RAYLEIGH_TOML));
    let views = [
        view(0.0, 30.0, 0.0, 10.0),
        view(0.0, 30.0, 120.0, 60.0),
        view(2000.0, 5.0, 180.0, -20.0),
    ];
    let eval = |f: f64| -> Vec<f64> {
        let e = engine(scale_coefficients(base.clone(), f));
        views.iter().flat_map(|v| radiance(&e, v)).collect()
    };
    let (a, b, z) = (eval(1e-5), eval(2e-5), eval(1e-12));
    let full = eval(1.0);
    let mut worst: f64 = 0.0;
    for i in 0..a.len() {
        worst = worst.max(rel(b[i], 2.0 * a[i]));
        assert!(
            a[i] > 0.0 && a[i] < 1e-3 * full[i],
            "{} vs {}",
            a[i],
            full[i]
        );
        assert!(z[i] < 1e-10 * full[i], "{} vs {}", z[i], full[i]);
    }
    eprintln!("thin limit: L(2e-5)/(2 L(1e-5)) − 1 at most {worst:.1e}");
    assert!(worst < 1e-4, "{worst}");
}

/// Upward flux leaving the top, F = 2π ∫_{e<0} L(e) |sin e| cos e de, for a sun at the zenith.
fn outgoing_flux(e: &SkyEngine) -> Vec<f64> {
    let top = e.top_altitude_m();
    let horizon = -(e.medium.bottom_radius_m / e.medium.top_radius_m).acos();
    let nl = e.medium.wavelength_count();
    let mut flux = vec![0.0; nl];
    let mut scratch = Scratch::default();
    for (a, b, n) in [(-FRAC_PI_2, horizon, 32), (horizon, 0.0, 32)] {
        let (x, w) = gauss_legendre_on(n, a, b);
        for (el, wt) in x.iter().zip(&w) {
            let v = View {
                altitude_m: top,
                sun_elevation_rad: FRAC_PI_2,
                view_azimuth_rad: 0.0,
                view_elevation_rad: *el,
            };
            let l = e.spectral_radiance(&v, &mut scratch).unwrap();
            for (f, l) in flux.iter_mut().zip(&l) {
                *f += 2.0 * PI * wt * el.sin().abs() * el.cos() * l;
            }
        }
    }
    flux
}

/// Conservation of energy: no absorption, white ground, sun at the zenith, all orders. Locally
/// at the sub-solar point the flux leaving the top is μ_s E_sun diluted by the larger area of
/// the top sphere: a horizontally uniform Lambertian emitter at radius R gives (R/R_top)² at
/// R_top (−1.86 % for the Earth, −0.019 % for a 100× planet). The remaining error is the
/// solver's; the radius axis of the source table dominates it (see docs/physics.md).
#[test]
fn energy_is_conserved() {
    let mut c = config(RAYLEIGH_TOML);
    c.ground_albedo = SpectralValue::Constant(1.0);
    c.solar_irradiance = SolarIrradiance::Constant(1.0);
    c.sampling.max_scattering_order = 0;
    c.sampling.order_tolerance = 1e-4;
    c.sampling.source_radii = 28;
    let mut big = c.clone();
    big.bottom_radius_m *= 100.0;
    big.top_radius_m = big.bottom_radius_m + 60e3;
    // Cheaper tables for the large planet (it needs ~27 orders at 1e-4): only the sun at the
    // zenith is checked, so the sun and azimuth axes can be coarse.
    big.sampling.order_tolerance = 5e-4;
    big.sampling.source_sun_cosines = 12;
    big.sampling.source_azimuths = 6;
    big.sampling.sphere_azimuths = 8;
    for (label, cfg, tol) in [("Earth radius", c, 2e-3), ("100x radius", big, 3e-3)] {
        let e = engine(cfg);
        let dilution = (e.medium.bottom_radius_m / e.medium.top_radius_m).powi(2);
        let f = outgoing_flux(&e);
        eprintln!(
            "energy ({label}): {} orders; at {:?} nm F_out/(mu_s E) - 1 = {:?}, F_out/(mu_s E (R/R_top)^2) - 1 = {:?}",
            e.multiple.orders,
            e.medium.wavelengths_nm,
            f.iter().map(|x| format!("{:+.2e}", x - 1.0)).collect::<Vec<_>>(),
            f.iter().map(|x| format!("{:+.2e}", x / dilution - 1.0)).collect::<Vec<_>>(),
        );
        assert!(e.multiple.orders > 5);
        for x in &f {
            assert!((x / dilution - 1.0).abs() < tol, "{label}: F_out = {x}");
            assert!(
                (x - 1.0).abs() < 1.0 - dilution + tol,
                "{label}: F_out = {x}"
            );
        }
    }
}

/// Doubling the sample counts: successive differences shrink and the finest is small.
#[test]
fn converges_as_samples_double() {
    let views = [
        view(0.0, 30.0, 0.0, 90.0),
        view(0.0, 30.0, 180.0, 20.0),
        view(0.0, 5.0, 90.0, 5.0),
        view(0.0, 30.0, 45.0, -30.0),
        view(8000.0, 10.0, 150.0, 40.0),
    ];
    let mut c = config(RAYLEIGH_TOML);
    c.ground_albedo = SpectralValue::Constant(0.3);
    c.sampling.wavelengths_nm = vec![440.0];
    c.sampling.max_scattering_order = 2;
    // Ray points per panel along the view ray (tables fixed).
    let e = engine(coarse(c.clone()));
    let ray: Vec<Vec<f64>> = [3usize, 6, 12]
        .iter()
        .map(|&n| {
            let integ = Integrator::new(&e.medium, &e.transmittance, n);
            views
                .iter()
                .map(|v| {
                    let rv = v.radial(e.medium.bottom_radius_m);
                    let mut out = vec![0.0];
                    integ.radiance(
                        rv.radius_m,
                        rv.mu,
                        rv.mu_s,
                        rv.nu,
                        e.terms(),
                        &mut Scratch::default(),
                        &mut out,
                    );
                    out[0]
                })
                .collect()
        })
        .collect();
    // Solver resolutions (sphere_* and source_*), all doubled together: ½×, 1×, 2× the defaults.
    let d = skysvd::atmosphere::Sampling::default();
    let tables: Vec<Vec<f64>> = [1usize, 2, 4]
        .iter()
        .map(|&k| {
            let mut t = c.clone();
            let s = &mut t.sampling;
            s.sphere_sky_elevations = d.sphere_sky_elevations * k / 2;
            s.sphere_ground_elevations = d.sphere_ground_elevations * k / 2;
            s.sphere_azimuths = d.sphere_azimuths * k / 2;
            s.source_radii = d.source_radii * k / 2;
            s.source_sun_cosines = d.source_sun_cosines * k / 2;
            s.source_view_cosines = d.source_view_cosines * k / 2;
            s.source_azimuths = d.source_azimuths * k / 2;
            let e = engine(t);
            views.iter().map(|v| radiance(&e, v)[0]).collect()
        })
        .collect();
    for (label, levels, finest_tol) in [
        ("ray points 3/6/12", ray, 1e-3),
        ("solver tables 0.5x/1x/2x default", tables, 5e-3),
    ] {
        let d = |i: usize| -> f64 {
            (0..views.len())
                .map(|k| rel(levels[i][k], levels[i + 1][k]))
                .fold(0.0, f64::max)
        };
        let (d1, d2) = (d(0), d(1));
        eprintln!("convergence ({label}): max |L_2n - L_n|/L_2n = {d1:.2e}, then {d2:.2e}");
        assert!(d2 < d1 || d2 < 1e-6, "{label}: {d1} then {d2}");
        assert!(d2 < finest_tol, "{label}: finest difference {d2}");
    }
}

/// Truncating at order 2 (the `paper` preset) loses light at 440 nm in the zenith.
#[test]
fn paper_orders_fall_short_of_full_solution() {
    let mut paper = AtmosphereConfig::preset("paper").unwrap();
    paper.sampling.wavelengths_nm = vec![440.0];
    assert_eq!(paper.sampling.max_scattering_order, 2);
    let mut full = paper.clone();
    full.sampling.max_scattering_order = 0;
    let (p, f) = (engine(paper), engine(full));
    assert_eq!(p.multiple.orders, 2);
    assert!(f.multiple.orders > 2);
    // docs/physics.md: zenith deficit of `paper` at 440 nm, sea level (CLI, default sampling).
    for (sun, lo, hi) in [(10.0, 0.08, 0.16), (30.0, 0.06, 0.14), (90.0, 0.02, 0.07)] {
        let v = view(0.0, sun, 0.0, 90.0);
        let (a, b) = (radiance(&p, &v)[0], radiance(&f, &v)[0]);
        let deficit = 1.0 - a / b;
        eprintln!(
            "paper deficit at sun {sun}°: {:.1} % ({a:.4e} vs {b:.4e}, {} orders)",
            100.0 * deficit,
            f.multiple.orders
        );
        assert!(deficit > lo && deficit < hi, "sun {sun}: deficit {deficit}");
    }
}

/// Signed relative errors against the DISORT reference rows of `case`, by view elevation (°),
/// with the planet's radii multiplied by `planet_scale` (the atmosphere's thickness kept), and
/// the worst row's description.
fn disort_errors(
    rows: &[Vec<String>],
    case: &str,
    planet_scale: f64,
) -> (std::collections::BTreeMap<i64, Vec<f64>>, (f64, String)) {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let mut c = AtmosphereConfig::load(&format!("{root}/validation/disort/{case}.toml")).unwrap();
    c.sampling.wavelengths_nm = vec![440.0, 550.0, 680.0];
    let depth = c.top_radius_m - c.bottom_radius_m;
    c.bottom_radius_m *= planet_scale;
    c.top_radius_m = c.bottom_radius_m + depth;
    let e = engine(c);
    let mut by_elevation: std::collections::BTreeMap<i64, Vec<f64>> = Default::default();
    let mut worst = (0.0, String::new());
    let mut scratch = Scratch::default();
    for row in rows.iter().filter(|r| r[0] == case) {
        let x: Vec<f64> = row[1..].iter().map(|s| s.parse().unwrap()).collect();
        let l = e
            .medium
            .wavelengths_nm
            .iter()
            .position(|w| *w == x[0])
            .expect("wavelength");
        let v = view(x[1], x[2], x[3], x[4]);
        let got = e.spectral_radiance(&v, &mut scratch).unwrap()[l] / e.medium.solar_irradiance[l];
        let err = got / x[5] - 1.0;
        if err.abs() > worst.0 {
            worst = (
                err.abs(),
                format!(
                    "{} nm, alt {} m, sun {}°, az {}°, el {}°: {got:.5e} vs {:.5e}",
                    x[0], x[1], x[2], x[3], x[4], x[5]
                ),
            );
        }
        by_elevation.entry(x[4] as i64).or_default().push(err);
    }
    assert!(!by_elevation.is_empty(), "no rows for case {case}");
    (by_elevation, worst)
}

/// Agreement with plane-parallel DISORT (validation/disort/generate.py), on the Earth and, as the
/// plane-parallel limit, on a planet 100× larger with the same atmosphere.
///
/// On the Earth skysvd is below DISORT at every elevation (signed median −0.5 % at the zenith,
/// −1.1 to −1.4 % at 30°, −4 % at 10°). That is the sphere, not an error: the spherical view
/// column is shorter at low elevations, and the multiple scattering is smaller because grazing
/// paths are finite (order 2 in a plane-parallel slab is 5–10 % above the spherical one at
/// 680 nm, `order_two_matches_brute_force`). On the 100× planet the same solver agrees with
/// DISORT to a signed median within ±0.1 % at every elevation, 10° included.
#[test]
fn matches_disort_reference() {
    let csv = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/disort_reference.csv"
    );
    let Ok(text) = std::fs::read_to_string(csv) else {
        eprintln!(
            "SKIPPED matches_disort_reference: {csv} is absent (run validation/disort/generate.py)"
        );
        return;
    };
    let mut lines = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty());
    let header = lines.next().unwrap();
    assert_eq!(
        header.trim(),
        "case,wavelength_nm,altitude_m,sun_elevation_deg,view_azimuth_deg,view_elevation_deg,radiance_per_unit_irradiance"
    );
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(|s| s.trim().to_string()).collect())
        .collect();
    let mut failures = vec![];
    for case in ["rayleigh", "rayleigh_hg"] {
        // (planet scale, |signed median| limit and worst limit at 30–90°, the same at 10°).
        for (scale, high, low) in [
            (1.0, (0.015, 0.035), (0.045, 0.07)),
            (100.0, (0.002, 0.004), (0.002, 0.004)),
        ] {
            let (by_elevation, worst) = disort_errors(&rows, case, scale);
            eprintln!(
                "DISORT {case}, planet ×{scale}: worst {:.2} % ({})",
                100.0 * worst.0,
                worst.1
            );
            for (el, errs) in by_elevation {
                let (median_limit, worst_limit) = if el >= 30 { high } else { low };
                let m = errs.iter().fold(0.0f64, |m, e| m.max(e.abs()));
                let med = median(errs);
                eprintln!(
                    "  view elevation {el:>4}°: signed median {:+.2} %, worst {:.2} %",
                    100.0 * med,
                    100.0 * m
                );
                if med.abs() > median_limit || m > worst_limit {
                    failures.push(format!(
                        "{case} ×{scale}, elevation {el}°: signed median {med}, worst {m}"
                    ));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}

/// The aerial perspective of a segment: its limits (distance 0, the whole ray), monotonicity,
/// transmittance against the closed form of a short horizontal path, and additivity:
/// L(0, d₂) = L(0, d₁) + T(0, d₁) · L(d₁, d₂), the second segment seen from the point x_{d₁}.
#[test]
fn segments_add_up_and_meet_their_limits() {
    let mut c = coarse(config(HG_TOML));
    c.ground_albedo = SpectralValue::Constant(0.3);
    let e = engine(c);
    let m = &e.medium;
    let mut scratch = Scratch::default();
    for v in [
        view(500.0, 20.0, 30.0, 2.0),
        view(3000.0, 5.0, 0.0, -4.0),
        view(0.0, 60.0, 120.0, 30.0),
    ] {
        let whole = radiance(&e, &v);
        let (inf, t_inf) = e.spectral_segment(&v, f64::INFINITY, &mut scratch).unwrap();
        assert_eq!(inf, whole, "the whole ray is the sky's radiance");
        let (zero, t_zero) = e.spectral_segment(&v, 0.0, &mut scratch).unwrap();
        assert!(zero.iter().all(|x| *x == 0.0) && t_zero.iter().all(|t| *t == 1.0));
        let mut last = (zero, t_zero);
        for d in [100.0, 1e3, 1e4, 1e5, 1e6] {
            let next = e.spectral_segment(&v, d, &mut scratch).unwrap();
            for l in 0..next.0.len() {
                assert!(
                    next.0[l] >= last.0[l] * (1.0 - 1e-12),
                    "in-scatter falls at {d} m"
                );
                assert!(
                    next.1[l] <= last.1[l] * (1.0 + 1e-12),
                    "transmittance rises at {d} m"
                );
            }
            last = next;
        }
        assert!(t_inf
            .iter()
            .zip(&last.1)
            .all(|(a, b)| (a - b).abs() < 1e-12 || *a <= *b));
        // Additivity at d₁ = 2 km, d₂ = 7 km (both inside the ray).
        let (d1, d2) = (2000.0, 7000.0);
        let r = v.radial(m.bottom_radius_m);
        let r1 = (r.radius_m.powi(2) + d1 * d1 + 2.0 * r.radius_m * r.mu * d1).sqrt();
        let (mu1, mu_s1) = (
            (r.radius_m * r.mu + d1) / r1,
            (r.radius_m * r.mu_s + d1 * r.nu) / r1,
        );
        let (first, t1) = e.spectral_segment(&v, d1, &mut scratch).unwrap();
        let (both, _) = e.spectral_segment(&v, d2, &mut scratch).unwrap();
        let mut second = vec![0.0; first.len()];
        e.integrator().segment(
            r1,
            mu1,
            mu_s1,
            r.nu,
            d2 - d1,
            e.terms(),
            &mut scratch,
            &mut second,
        );
        for l in 0..first.len() {
            let sum = first[l] + t1[l] * second[l];
            assert!(rel(sum, both[l]) < 2e-4, "{v:?}: {sum} vs {}", both[l]);
        }
    }
    // Transmittance of 100 m along the ground: exp(−β_e(ground) · 100 m) (the path rises 0.8 mm).
    let (_, t) = e
        .spectral_segment(&view(0.0, 30.0, 0.0, 0.0), 100.0, &mut scratch)
        .unwrap();
    let beta: f64 = (0..m.constituents.len())
        .map(|i| m.constituents[i].extinction_per_m[0])
        .sum();
    assert!(
        rel(t[0], (-beta * 100.0).exp()) < 1e-6,
        "{} vs {}",
        t[0],
        (-beta * 100.0).exp()
    );
    // Bad distances are refused.
    assert!(e
        .spectral_segment(&view(0.0, 30.0, 0.0, 0.0), -1.0, &mut scratch)
        .is_err());
    assert!(e
        .spectral_segment(&view(0.0, 30.0, 0.0, 0.0), f64::NAN, &mut scratch)
        .is_err());
}

/// Brute-force order 2 for one exponential Rayleigh layer, sun at the zenith of the observer,
/// zenith view, black ground: nothing shared with the solver but the constants and the
/// Gauss–Legendre rule. On the
/// observer's vertical (the sun's axis) the sky is symmetric about the vertical, so
///
///   L₂(h) = ∫_h^Z T(h, z) β(z) K(z) dz,   K(z) = 2π ∫ p(sin e) L₁(z, e) cos e de,
///   L₁(z, e) = p(sin e) ∫₀ᵈ β(x_t) T(x, x_t) T_sun(x_t) dt   (E_sun = 1),
///
/// β(z) = β₀ e^{−z/H}, p = 3/(16π)(1 + cos²Θ) and cos Θ = sin e. `spherical` traces L₁ along
/// straight rays in the spherical shell (to the ground or the top); otherwise along rays in a
/// plane-parallel slab of the same vertical profile (T = e^{−Δτ/|μ|}), which is what a
/// plane-parallel (or pseudo-spherical, whose diffuse field is plane-parallel) solver does.
/// Returns L₂ at each observer altitude in `altitudes_m` (sr⁻¹, per unit solar irradiance).
fn brute_force_order_two(
    beta0: f64,
    spherical: bool,
    refine: usize,
    altitudes_m: &[f64],
) -> Vec<f64> {
    let k_ref = refine as f64;
    let (rg, rt, h) = (6_360_000.0f64, 6_420_000.0f64, 8000.0f64);
    let top = rt - rg;
    let phase = |c: f64| 3.0 / (16.0 * PI) * (1.0 + c * c);
    let density = |r: f64| (-(r - rg) / h).exp();
    // Vertical optical depth between altitudes a < b.
    let tau = |a: f64, b: f64| beta0 * h * ((-a / h).exp() - (-b / h).exp());
    let (gx, gw) = gauss_legendre_on(6, 0.0, 1.0);
    // Column from radius r straight up along a line at distance b from the centre's vertical
    // (x = e^{−(r'−r)/H} substitution: C = H ρ(r) ∫ r'/√(r'² − b²) dx).
    let sun_column = |r: f64, b: f64| -> f64 {
        let x_top = (-(rt - r) / h).exp();
        let (x, w) = gauss_legendre_on(10, x_top, 1.0);
        h * density(r)
            * x.iter()
                .zip(&w)
                .map(|(x, w)| {
                    let rp = r - h * x.ln();
                    w * rp / (rp * rp - b * b).sqrt()
                })
                .sum::<f64>()
    };
    // L₁ at radius r looking at elevation e (sun at this point's zenith).
    let l1 = |r: f64, e: f64| -> f64 {
        let (mu, s) = (e.sin(), e.cos());
        if !spherical {
            let z = r - rg;
            let (a, b) = if mu > 0.0 { (z, top) } else { (0.0, z) };
            // ∫ over the slab between a and b in 200 m panels (÷ refine), 6 points each.
            let n = ((b - a) * k_ref / 200.0).ceil().max(1.0) as usize;
            let mut sum = 0.0;
            for p in 0..n {
                let (z0, z1) = (
                    a + (b - a) * p as f64 / n as f64,
                    a + (b - a) * (p + 1) as f64 / n as f64,
                );
                for (x, w) in gx.iter().zip(&gw) {
                    let zp = z0 + (z1 - z0) * x;
                    let view_tau = if mu > 0.0 { tau(z, zp) } else { tau(zp, z) } / mu.abs();
                    sum += w * (z1 - z0) / mu.abs()
                        * beta0
                        * (-zp / h).exp()
                        * (-view_tau - tau(zp, top)).exp();
                }
            }
            return phase(mu) * sum;
        }
        // Squared distance of the ray's line from the planet's centre.
        let b2 = r * r * (1.0 - mu * mu);
        let disc_g = rg * rg - b2;
        let d = if mu < 0.0 && disc_g >= 0.0 {
            -r * mu - disc_g.sqrt()
        } else {
            -r * mu + (rt * rt - b2).sqrt()
        };
        // Panels: the crossings of altitude levels every 500 m, the lowest point, ≤ 10 km long
        // (both ÷ refine).
        let mut cuts = vec![0.0, d];
        let t_low = (-r * mu).clamp(0.0, d);
        cuts.push(t_low);
        let r_low = b2.sqrt().max(rg);
        let mut level = rg;
        while level < rt {
            if level > r_low {
                let q = (level * level - b2).max(0.0).sqrt();
                for t in [-r * mu - q, -r * mu + q] {
                    if t > 0.0 && t < d {
                        cuts.push(t);
                    }
                }
            }
            level += 500.0 / k_ref;
        }
        cuts.sort_by(f64::total_cmp);
        let mut fine = vec![0.0];
        for w in cuts.windows(2) {
            let n = ((w[1] - w[0]) * k_ref / 10_000.0).ceil().max(1.0) as usize;
            for k in 1..=n {
                fine.push(w[0] + (w[1] - w[0]) * k as f64 / n as f64);
            }
        }
        let radius = |t: f64| (r * r + 2.0 * r * mu * t + t * t).sqrt();
        let mut column = 0.0;
        let mut sum = 0.0;
        for w in fine.windows(2) {
            let (t0, t1) = (w[0], w[1]);
            if t1 <= t0 {
                continue;
            }
            for (x, wx) in gx.iter().zip(&gw) {
                let t = t0 + (t1 - t0) * x;
                let rt_ = radius(t);
                // View column to t: the panel start plus the part of the panel before t.
                let part: f64 = gx
                    .iter()
                    .zip(&gw)
                    .map(|(y, wy)| wy * (t - t0) * density(radius(t0 + (t - t0) * y)))
                    .sum();
                let off_axis = t * s;
                let sun = sun_column(rt_, off_axis);
                sum +=
                    wx * (t1 - t0) * beta0 * density(rt_) * (-beta0 * (column + part + sun)).exp();
            }
            column += gx
                .iter()
                .zip(&gw)
                .map(|(y, wy)| wy * (t1 - t0) * density(radius(t0 + (t1 - t0) * y)))
                .sum::<f64>();
        }
        phase(mu) * sum
    };
    // Elevations: panels graded geometrically toward the horizon from both sides.
    let k_of = |z: f64| -> f64 {
        let r = rg + z;
        let horizon = if spherical {
            -(rg / r).min(1.0).acos()
        } else {
            0.0
        };
        let mut cuts = vec![-FRAC_PI_2, horizon, FRAC_PI_2];
        for k in 1..(12 * refine as i32) {
            let g = 0.5f64.powi(k);
            cuts.push(horizon + (FRAC_PI_2 - horizon) * g);
            cuts.push(horizon - (horizon + FRAC_PI_2) * g);
        }
        cuts.sort_by(f64::total_cmp);
        let mut sum = 0.0;
        for w in cuts.windows(2) {
            let (e, we) = gauss_legendre_on(6, w[0], w[1]);
            for (e, we) in e.iter().zip(&we) {
                sum += 2.0 * PI * we * e.cos() * phase(e.sin()) * l1(r, *e);
            }
        }
        sum
    };
    // The observer's vertical in 3 km panels ÷ refine (observer altitudes on panel ends).
    let mut k_nodes = vec![];
    let dz = 3000.0 / k_ref;
    for p in 0..(top / dz).round() as usize {
        let (z0, z1) = (dz * p as f64, dz * (p + 1) as f64);
        let (z, w) = gauss_legendre_on(4, z0, z1);
        for (z, w) in z.iter().zip(&w) {
            k_nodes.push((*z, *w, k_of(*z)));
        }
    }
    altitudes_m
        .iter()
        .map(|&a| {
            k_nodes
                .iter()
                .filter(|(z, _, _)| *z > a)
                .map(|(z, w, k)| w * beta0 * (-z / h).exp() * (-tau(a, *z)).exp() * k)
                .sum()
        })
        .collect()
}

/// skysvd's order 2 (orders ≤ 2 minus order 1, default sampling) against
/// [`brute_force_order_two`] in the spherical shell, zenith sun and view, at 0 and 12 km, 680 nm
/// (where order 2 is most of the multiple scattering and the near-horizon light matters most).
/// The solver's quadrature below the horizon once missed the bright grazing paths that end on
/// the ground (order 2 was 1.1 % low here); it now agrees to 0.2 %. The same integral in a
/// plane-parallel slab is 5 % (ground) and 10 % (12 km) higher: a plane-parallel or
/// pseudo-spherical reference sees more multiple scattering than a spherical atmosphere has.
/// `SKYSVD_SLOW_CHECKS=1` adds 440 and 550 nm and refines the brute force ×2 (≈ 5 min).
#[test]
fn order_two_matches_brute_force() {
    let slow = std::env::var_os("SKYSVD_SLOW_CHECKS").is_some();
    let wavelengths = if slow {
        vec![440.0, 550.0, 680.0]
    } else {
        vec![680.0]
    };
    let altitudes = [0.0, 12000.0];
    let mut c = config(RAYLEIGH_TOML);
    c.sampling.wavelengths_nm = wavelengths.clone();
    let mut c1 = c.clone();
    c1.sampling.max_scattering_order = 1;
    c.sampling.max_scattering_order = 2;
    let (e1, e2) = (engine(c1), engine(c));
    for (l, wl) in wavelengths.iter().enumerate() {
        let beta0 = 1.24062e-6 * (1000.0 / wl).powi(4);
        let spherical = brute_force_order_two(beta0, true, 1, &altitudes);
        let flat = brute_force_order_two(beta0, false, 1, &altitudes);
        if slow {
            for (label, k, coarse) in [
                ("spherical", true, &spherical),
                ("plane-parallel", false, &flat),
            ] {
                let fine = brute_force_order_two(beta0, k, 2, &altitudes);
                let change = coarse
                    .iter()
                    .zip(&fine)
                    .map(|(a, b)| rel(*a, *b))
                    .fold(0.0, f64::max);
                eprintln!(
                    "brute force {label} {wl} nm refined x2: largest relative change {change:.1e}"
                );
            }
        }
        for (i, a) in altitudes.iter().enumerate() {
            let v = view(*a, 90.0, 0.0, 90.0);
            let single = radiance(&e1, &v)[l];
            let got = radiance(&e2, &v)[l] - single;
            let err = got / spherical[i] - 1.0;
            let excess = flat[i] / spherical[i] - 1.0;
            eprintln!(
                "order 2, {wl} nm, {a} m: skysvd {got:.5e}, spherical {:.5e} ({:+.2} %), plane-parallel {:.5e} ({:+.2} % above spherical); order 1 {single:.5e}",
                spherical[i],
                100.0 * err,
                flat[i],
                100.0 * excess
            );
            assert!(err.abs() < 5e-3, "{wl} nm, {a} m: order 2 off by {err}");
            if *wl == 680.0 {
                assert!(
                    excess > 0.03,
                    "{wl} nm, {a} m: plane-parallel excess {excess}"
                );
            }
        }
    }
}

/// The conditions move the sky the way the physics says: haze whitens the horizon (the ratio
/// of red to blue radiance there rises as the visibility falls), more ozone makes the twilight
/// zenith bluer (Chappuis absorption of orange light), a brighter ground brightens the sky.
#[test]
fn conditions_change_the_sky_as_physics_says() {
    use skysvd::conditions::{apply, Conditions};
    let mut earth = coarse(AtmosphereConfig::preset("earth").unwrap());
    earth.sampling.wavelengths_nm = vec![440.0, 550.0, 600.0, 680.0];
    let solve = |c: Conditions| engine(apply(&c, &earth, "earth").unwrap());
    let with = |v: Option<f64>, o: Option<f64>, a: Option<f64>| Conditions {
        visibility_km: v,
        ozone_du: o,
        ground_albedo: a,
    };
    // Low sky on the sun's side (45° and 90° from it, 5° up, sun at 30°): the preset's aerosol
    // extinction is grey, so more of it brings the colour toward the sun's (measured: red/blue
    // 0.93 and 0.57 at 10 km, 0.39 and 0.33 at 150 km).
    let (hazy, clear) = (
        solve(with(Some(10.0), None, None)),
        solve(with(Some(150.0), None, None)),
    );
    for az in [45.0, 90.0] {
        let red_over_blue = |e: &SkyEngine| {
            let l = radiance(e, &view(0.0, 30.0, az, 5.0));
            l[3] / l[0]
        };
        let (h, c) = (red_over_blue(&hazy), red_over_blue(&clear));
        assert!(h > 1.3 * c, "azimuth {az}: red/blue hazy {h}, clear {c}");
    }
    let zenith = view(0.0, -4.0, 0.0, 90.0);
    let blue_over_orange = |e: &SkyEngine| {
        let l = radiance(e, &zenith);
        l[0] / l[2]
    };
    let (thin, thick) = (
        blue_over_orange(&solve(with(None, Some(200.0), None))),
        blue_over_orange(&solve(with(None, Some(450.0), None))),
    );
    assert!(
        thick > 1.3 * thin,
        "twilight zenith blue/orange: 450 DU {thick}, 200 DU {thin}"
    );
    let up = view(0.0, 30.0, 90.0, 10.0);
    let dark = radiance(&solve(with(None, None, Some(0.0))), &up);
    let bright = radiance(&solve(with(None, None, Some(1.0))), &up);
    assert!(
        (0..4).all(|l| bright[l] > 1.2 * dark[l]),
        "{dark:?} {bright:?}"
    );
}
