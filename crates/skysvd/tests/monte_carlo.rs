//! A fully spherical Monte Carlo reference for the multiply scattered sky (#13 item 5): the
//! check the physics docs asked for, against which a plane-parallel or pseudo-spherical solver
//! (DISORT) cannot serve, because in a slab the light scattered several times travels less air.
//!
//! The estimator shares nothing with the solver but the atmosphere's constants: backward paths
//! from the eye in a spherical shell (exact ray–sphere geometry), free flights by delta
//! tracking (Woodcock) against the ground-level extinction, collisions of each constituent in
//! proportion to its extinction, its phase function sampled exactly (Rayleigh by Cardano's
//! formula, Henyey–Greenstein by inversion), a Lambertian ground, and at every collision
//! after the first and every ground hit a next-event estimate toward the sun whose transmittance
//! is estimated by ratio tracking. The first collision along the view ray is forced (sampled
//! from a fine tabulation of the ray's optical depth, the path weighted by the probability of
//! any collision). Every step is unbiased, so the mean converges to the exact
//! radiance of the orders ≥ 2 (the first collision's sun term, single scattering, is left out:
//! the solver computes it exactly, and the physics tests check it against a closed form).
//!
//! Figures: `cargo test --release -p skysvd --test monte_carlo -- --nocapture`; the study with
//! more paths (`SKYSVD_MC_PATHS=4000000`) is in docs/physics.md.

use rayon::prelude::*;
use skysvd::atmosphere::AtmosphereConfig;
use skysvd::progress::Silent;
use skysvd::scattering::Scratch;
use skysvd::sky::{SkyEngine, View};
use std::f64::consts::PI;

type V3 = [f64; 3];

fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn add(a: V3, b: V3, t: f64) -> V3 {
    [a[0] + b[0] * t, a[1] + b[1] * t, a[2] + b[2] * t]
}
fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}
fn unit(a: V3) -> V3 {
    let n = norm(a);
    [a[0] / n, a[1] / n, a[2] / n]
}

/// SplitMix64: a tiny, well-mixed generator; one stream per path keeps runs reproducible
/// whatever the thread count.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e3779b97f4a7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58476d1ce4e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d049bb133111eb);
        z ^= z >> 31;
        // (0, 1): never 0, so −ln is finite.
        ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
}

#[derive(Clone, Copy)]
enum Phase {
    Rayleigh,
    HenyeyGreenstein(f64),
}

impl Phase {
    /// p(cos Θ), sr⁻¹.
    fn value(self, mu: f64) -> f64 {
        match self {
            Phase::Rayleigh => 3.0 / (16.0 * PI) * (1.0 + mu * mu),
            Phase::HenyeyGreenstein(g) => {
                (1.0 - g * g) / (4.0 * PI * (1.0 + g * g - 2.0 * g * mu).powf(1.5))
            }
        }
    }

    /// A cos Θ drawn from p: Rayleigh's CDF 3/8 (μ + μ³/3) + 1/2 = u is the cubic
    /// μ³ + 3μ − (8u − 4) = 0, solved by Cardano; Henyey–Greenstein's inverts in closed form.
    fn sample(self, u: f64) -> f64 {
        match self {
            Phase::Rayleigh => {
                let z = 4.0 * u - 2.0;
                let r = (z * z + 1.0).sqrt();
                (z + r).cbrt() + (z - r).cbrt()
            }
            Phase::HenyeyGreenstein(g) => {
                let s = (1.0 - g * g) / (1.0 - g + 2.0 * g * u);
                ((1.0 + g * g - s * s) / (2.0 * g)).clamp(-1.0, 1.0)
            }
        }
    }
}

/// One constituent: ρ(h) = exp(−h/H), extinction and scattering at ρ = 1, m⁻¹.
#[derive(Clone, Copy)]
struct Species {
    scale_height_m: f64,
    extinction_per_m: f64,
    scattering_per_m: f64,
    phase: Phase,
}

/// A spherical shell of exponential constituents over a Lambertian ground, at one wavelength.
struct Shell {
    bottom_m: f64,
    top_m: f64,
    albedo: f64,
    species: Vec<Species>,
    /// Σ extinction at the ground: the majorant of the extinction everywhere (ρ ≤ 1).
    majorant_per_m: f64,
}

enum Boundary {
    Ground(f64),
    Top(f64),
}

impl Shell {
    fn new(bottom_m: f64, top_m: f64, albedo: f64, species: Vec<Species>) -> Shell {
        let majorant_per_m = species.iter().map(|s| s.extinction_per_m).sum();
        Shell {
            bottom_m,
            top_m,
            albedo,
            species,
            majorant_per_m,
        }
    }

    /// Where the ray p + t d (p inside the shell) first meets the ground or leaves the top.
    fn boundary(&self, p: V3, d: V3) -> Boundary {
        let b = dot(p, d);
        let c = dot(p, p);
        let ground = b * b - (c - self.bottom_m * self.bottom_m);
        if b < 0.0 && ground >= 0.0 {
            let t = -b - ground.sqrt();
            if t > 0.0 {
                return Boundary::Ground(t);
            }
        }
        let top = (b * b - (c - self.top_m * self.top_m)).max(0.0);
        Boundary::Top(-b + top.sqrt())
    }

    /// Each species' extinction at p, m⁻¹.
    fn extinctions(&self, p: V3, out: &mut [f64]) {
        let h = (norm(p) - self.bottom_m).max(0.0);
        for (o, s) in out.iter_mut().zip(&self.species) {
            *o = s.extinction_per_m * (-h / s.scale_height_m).exp();
        }
    }

    /// Ratio tracking: an unbiased estimate of the transmittance from p along d to the top
    /// (0 through the ground).
    fn transmittance(&self, p: V3, d: V3, rng: &mut Rng, k: &mut [f64]) -> f64 {
        let end = match self.boundary(p, d) {
            Boundary::Ground(_) => return 0.0,
            Boundary::Top(t) => t,
        };
        let (mut t, mut tr) = (0.0, 1.0);
        loop {
            t -= rng.next().ln() / self.majorant_per_m;
            if t >= end {
                return tr;
            }
            self.extinctions(add(p, d, t), k);
            tr *= 1.0 - k.iter().sum::<f64>() / self.majorant_per_m;
        }
    }
}

/// The species a collision belongs to, given x uniform in [0, Σ k): in proportion to k.
fn pick(k: &[f64], mut x: f64) -> usize {
    let mut i = 0;
    while i + 1 < k.len() && x >= k[i] {
        x -= k[i];
        i += 1;
    }
    i
}

/// A direction at cos θ = mu from `axis`, azimuth uniform.
fn turn(axis: V3, mu: f64, u: f64) -> V3 {
    let a = if axis[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let x = unit(add(a, axis, -dot(a, axis)));
    let y = [
        axis[1] * x[2] - axis[2] * x[1],
        axis[2] * x[0] - axis[0] * x[2],
        axis[0] * x[1] - axis[1] * x[0],
    ];
    let s = (1.0 - mu * mu).max(0.0).sqrt();
    let phi = 2.0 * PI * u;
    let (sp, cp) = phi.sin_cos();
    [
        axis[0] * mu + (x[0] * cp + y[0] * sp) * s,
        axis[1] * mu + (x[1] * cp + y[1] * sp) * s,
        axis[2] * mu + (x[2] * cp + y[2] * sp) * s,
    ]
}

/// The first collision along the view ray, forced (every path then scatters at least once,
/// so none is wasted): the optical depth τ(t) on a fine grid of the segment, sampled by its
/// inverse; the path's weight is the probability of a collision at all, 1 − e^(−τ(end)).
/// (τ by trapezoids on 20 000 steps of at most 10 m: within ~1e-5 of exact.)
struct Forced {
    t_m: Vec<f64>,
    tau: Vec<f64>,
    weight: f64,
}

impl Forced {
    fn new(shell: &Shell, eye: V3, view: V3) -> Forced {
        let end = match shell.boundary(eye, view) {
            Boundary::Ground(t) | Boundary::Top(t) => t,
        };
        let n = 20_000;
        let mut k = vec![0.0; shell.species.len()];
        let mut beta = |t: f64| {
            shell.extinctions(add(eye, view, t), &mut k);
            k.iter().sum::<f64>()
        };
        let t_m: Vec<f64> = (0..=n).map(|i| end * i as f64 / n as f64).collect();
        let mut tau = vec![0.0; n + 1];
        let mut previous = beta(0.0);
        for i in 1..=n {
            let b = beta(t_m[i]);
            tau[i] = tau[i - 1] + 0.5 * (previous + b) * (t_m[i] - t_m[i - 1]);
            previous = b;
        }
        let weight = 1.0 - (-tau[n]).exp();
        Forced { t_m, tau, weight }
    }

    /// The distance of a collision drawn with density β(t) e^(−τ(t)) / weight.
    fn sample(&self, u: f64) -> f64 {
        let target = -(1.0 - u * self.weight).ln();
        let i = self
            .tau
            .partition_point(|x| *x < target)
            .clamp(1, self.tau.len() - 1);
        let f = (target - self.tau[i - 1]) / (self.tau[i] - self.tau[i - 1]).max(1e-300);
        self.t_m[i - 1] + f.clamp(0.0, 1.0) * (self.t_m[i] - self.t_m[i - 1])
    }
}

/// One backward path's estimates of the single-scattered radiance and of the radiance of
/// orders ≥ 2 at `eye` looking along `view`, per unit solar irradiance from `sun`.
fn path(shell: &Shell, eye: V3, view: V3, sun: V3, forced: &Forced, rng: &mut Rng) -> [f64; 2] {
    let mut k = vec![0.0; shell.species.len()];
    // The forced first collision: its sun term is single scattering (the check of this
    // estimator's geometry and transmittance against the solver's exact order 1).
    let mut p = add(eye, view, forced.sample(rng.next()));
    shell.extinctions(p, &mut k);
    let i = pick(&k, rng.next() * k.iter().sum::<f64>());
    let s = shell.species[i];
    let mut w = forced.weight * s.scattering_per_m / s.extinction_per_m;
    let single = w * s.phase.value(dot(view, sun)) * shell.transmittance(p, sun, rng, &mut k);
    let mut d = turn(view, s.phase.sample(rng.next()), rng.next());
    let mut score = 0.0;
    for _order in 0..10_000 {
        // Free flight by delta tracking to a real collision or the boundary.
        let end = shell.boundary(p, d);
        let limit = match end {
            Boundary::Ground(t) | Boundary::Top(t) => t,
        };
        let mut t = 0.0;
        let collided = loop {
            t -= rng.next().ln() / shell.majorant_per_m;
            if t >= limit {
                break None;
            }
            shell.extinctions(add(p, d, t), &mut k);
            let total: f64 = k.iter().sum();
            if rng.next() * shell.majorant_per_m < total {
                break Some(pick(&k, rng.next() * total));
            }
        };
        match collided {
            Some(i) => {
                let s = shell.species[i];
                p = add(p, d, t);
                w *= s.scattering_per_m / s.extinction_per_m;
                score += w * s.phase.value(dot(d, sun)) * shell.transmittance(p, sun, rng, &mut k);
                d = turn(d, s.phase.sample(rng.next()), rng.next());
            }
            None => match end {
                Boundary::Top(_) => break,
                Boundary::Ground(_) => {
                    if shell.albedo == 0.0 {
                        break;
                    }
                    p = add(p, d, t.min(limit));
                    let n = unit(p);
                    // Keep the point on the ground, not a rounding below it.
                    p = [
                        n[0] * shell.bottom_m,
                        n[1] * shell.bottom_m,
                        n[2] * shell.bottom_m,
                    ];
                    let mu_sun = dot(n, sun);
                    if mu_sun > 0.0 {
                        score += w * shell.albedo / PI
                            * mu_sun
                            * shell.transmittance(p, sun, rng, &mut k);
                    }
                    w *= shell.albedo;
                    // Cosine-weighted about the normal.
                    d = turn(n, rng.next().sqrt(), rng.next());
                }
            },
        }
        if w < 1e-3 {
            // Russian roulette: unbiased, ends long paths.
            if rng.next() < 0.5 {
                break;
            }
            w *= 2.0;
        }
    }
    [single, score]
}

/// Mean and standard error of the single-scattered and of the orders-≥-2 radiance over `paths`
/// paths.
fn monte_carlo(shell: &Shell, v: &View, paths: usize, seed: u64) -> [(f64, f64); 2] {
    let eye = [0.0, 0.0, shell.bottom_m + v.altitude_m];
    let (se, ce) = v.sun_elevation_rad.sin_cos();
    let sun = [ce, 0.0, se];
    let (sv, cv) = v.view_elevation_rad.sin_cos();
    let (sa, ca) = v.view_azimuth_rad.sin_cos();
    let view = [cv * ca, cv * sa, sv];
    let forced = Forced::new(shell, eye, view);
    let chunks = 64;
    let sums: Vec<[f64; 4]> = (0..chunks)
        .into_par_iter()
        .map(|c| {
            let mut s = [0.0; 4];
            for i in (c..paths).step_by(chunks) {
                let mut rng = Rng(seed ^ (i as u64).wrapping_mul(0x2545f4914f6cdd1d));
                let x = path(shell, eye, view, sun, &forced, &mut rng);
                for o in 0..2 {
                    s[2 * o] += x[o];
                    s[2 * o + 1] += x[o] * x[o];
                }
            }
            s
        })
        .collect();
    let n = paths as f64;
    [0, 1].map(|o| {
        let s: f64 = sums.iter().map(|x| x[2 * o]).sum();
        let s2: f64 = sums.iter().map(|x| x[2 * o + 1]).sum();
        let mean = s / n;
        (mean, ((s2 / n - mean * mean).max(0.0) / n).sqrt())
    })
}

fn view(altitude_m: f64, sun_deg: f64, az_deg: f64, el_deg: f64) -> View {
    View {
        altitude_m,
        sun_elevation_rad: sun_deg.to_radians(),
        view_azimuth_rad: az_deg.to_radians(),
        view_elevation_rad: el_deg.to_radians(),
    }
}

const SHELL_TOML: &str = r#"
name = "mc-shell"
bottom_radius_m = 6360000.0
top_radius_m = 6420000.0
ground_albedo = ALBEDO
solar_irradiance = 1.0

[sampling]
wavelengths_nm = [440.0, 550.0, 680.0]

[[constituents]]
name = "molecules"
density = { type = "exponential", scale_height_m = 8000.0 }
scattering_per_m = { coefficient = 1.24062e-6, exponent = 4.0 }
absorption_per_m = 0.0
phase = { type = "rayleigh" }
"#;

const AEROSOL_TOML: &str = r#"
[[constituents]]
name = "aerosols"
density = { type = "exponential", scale_height_m = 1200.0 }
scattering_per_m = 3.996e-6
absorption_per_m = 4.44e-7
phase = { type = "henyey-greenstein", g = 0.7 }
"#;

/// The solver's atmosphere and the Monte Carlo shell at each of its wavelengths.
fn setup(albedo: f64, aerosol: bool) -> (AtmosphereConfig, Vec<Shell>) {
    let mut text = SHELL_TOML.replace("ALBEDO", &format!("{albedo:.3}"));
    if aerosol {
        text.push_str(AEROSOL_TOML);
    }
    let config = AtmosphereConfig::from_toml(&text, "monte carlo").unwrap();
    let shells = config
        .sampling
        .wavelengths_nm
        .iter()
        .map(|&nm| {
            let mut species = vec![Species {
                scale_height_m: 8000.0,
                extinction_per_m: 1.24062e-6 * (nm / 1000.0f64).powi(-4),
                scattering_per_m: 1.24062e-6 * (nm / 1000.0f64).powi(-4),
                phase: Phase::Rayleigh,
            }];
            if aerosol {
                species.push(Species {
                    scale_height_m: 1200.0,
                    extinction_per_m: 3.996e-6 + 4.44e-7,
                    scattering_per_m: 3.996e-6,
                    phase: Phase::HenyeyGreenstein(0.7),
                });
            }
            Shell::new(6_360_000.0, 6_420_000.0, albedo, species)
        })
        .collect();
    (config, shells)
}

/// The solver's total and single-scattering radiance per wavelength for each view.
fn solver(config: &AtmosphereConfig, views: &[View]) -> Vec<(Vec<f64>, Vec<f64>)> {
    let all = SkyEngine::new(config.clone(), &Silent).unwrap();
    let mut single = config.clone();
    single.sampling.max_scattering_order = 1;
    let single = SkyEngine::new(single, &Silent).unwrap();
    views
        .iter()
        .map(|v| {
            let mut s = Scratch::default();
            (
                all.spectral_radiance(v, &mut s).unwrap(),
                single.spectral_radiance(v, &mut s).unwrap(),
            )
        })
        .collect()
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

/// The solver against the spherical Monte Carlo, per view and wavelength: its multiply
/// scattered radiance (in units of the total radiance, of itself and of the MC error) and its
/// single scattering (in units of the MC error). Returns the signed median error of the total,
/// of the multiple part, and the worst disagreements of the multiple and single parts in
/// standard errors.
fn compare(albedo: f64, aerosol: bool, paths: usize) -> (f64, f64, f64, f64) {
    let (config, shells) = setup(albedo, aerosol);
    let mut views = vec![];
    for h in [0.0, 12_000.0] {
        for sun in [10.0, 40.0, 70.0] {
            for (az, el) in [
                (0.0, 90.0),
                (0.0, 30.0),
                (90.0, 20.0),
                (180.0, 30.0),
                (180.0, 60.0),
            ] {
                views.push(view(h, sun, az, el));
            }
        }
    }
    let solved = solver(&config, &views);
    let (mut total_errors, mut multiple_errors) = (vec![], vec![]);
    let (mut worst_sigma, mut worst_single) = (0.0f64, 0.0f64);
    for (v, (all, single)) in views.iter().zip(&solved) {
        for (l, shell) in shells.iter().enumerate() {
            let [(mc_single, single_sigma), (mc, sigma)] =
                monte_carlo(shell, v, paths, 0x5eed ^ l as u64);
            worst_single = worst_single.max((single[l] - mc_single).abs() / single_sigma);
            let multiple = all[l] - single[l];
            let total_error = (multiple - mc) / (single[l] + mc);
            total_errors.push(total_error);
            multiple_errors.push((multiple - mc) / mc);
            worst_sigma = worst_sigma.max((multiple - mc).abs() / sigma);
            eprintln!(
                "h {:5.0} m sun {:4.0} az {:4.0} el {:4.0} {:3.0} nm: multiple solver {:.5e} MC {:.5e} ± {:.2e} ({:+.2} %), of the total {:+.3} %",
                v.altitude_m,
                v.sun_elevation_rad.to_degrees(),
                v.view_azimuth_rad.to_degrees(),
                v.view_elevation_rad.to_degrees(),
                config.sampling.wavelengths_nm[l],
                multiple,
                mc,
                sigma,
                100.0 * (multiple - mc) / mc,
                100.0 * total_error
            );
        }
    }
    let m_total = median(total_errors);
    let m_multiple = median(multiple_errors);
    eprintln!(
        "albedo {albedo}, aerosol {aerosol}, {paths} paths: signed median of the total {:+.3} %, of the multiple part {:+.2} %, worst {:.1} sigma (single scattering: worst {:.1} sigma)",
        100.0 * m_total,
        100.0 * m_multiple,
        worst_sigma,
        worst_single
    );
    (m_total, m_multiple, worst_sigma, worst_single)
}

fn paths() -> usize {
    std::env::var("SKYSVD_MC_PATHS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(40_000)
}

#[test]
fn phase_sampling_matches_the_phase_functions() {
    // Histogram of sampled cos Θ against ∫ p over each bin (2π p dμ).
    for phase in [Phase::Rayleigh, Phase::HenyeyGreenstein(0.7)] {
        let n = 400_000;
        let bins = 20;
        let mut hist = vec![0.0; bins];
        let mut rng = Rng(7);
        for _ in 0..n {
            let mu = phase.sample(rng.next());
            hist[(((mu + 1.0) / 2.0 * bins as f64) as usize).min(bins - 1)] += 1.0 / n as f64;
        }
        for (b, h) in hist.iter().enumerate() {
            let (a, z) = (
                -1.0 + 2.0 * b as f64 / bins as f64,
                -1.0 + 2.0 * (b + 1) as f64 / bins as f64,
            );
            let expect: f64 = (0..100)
                .map(|i| {
                    let mu = a + (z - a) * (i as f64 + 0.5) / 100.0;
                    2.0 * PI * phase.value(mu) * (z - a) / 100.0
                })
                .sum();
            assert!(
                (h - expect).abs() < 5.0 * (expect / n as f64).sqrt() + 1e-4,
                "bin {b}: {h} vs {expect}"
            );
        }
    }
}

#[test]
fn multiple_scattering_matches_a_spherical_monte_carlo() {
    let n = paths();
    for (albedo, aerosol) in [(0.0, false), (0.3, true)] {
        let (total, _multiple, sigma, single) = compare(albedo, aerosol, n);
        assert!(total.abs() < 0.003, "signed median {total}");
        assert!(sigma < 6.0, "worst disagreement {sigma} sigma");
        assert!(single < 6.0, "single scattering off by {single} sigma");
    }
}
