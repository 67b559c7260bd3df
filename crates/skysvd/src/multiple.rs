//! Multiple scattering by iterating scattering orders (the paper's eq. 2, generalised to every
//! order as in Bruneton & Neyret 2008 sec. 4): at each node (r, μ_s) of a [`SourceGrid`] the
//! order-n sky radiance L_n is integrated along rays in a quadrature set of directions, then
//!
//!   K_{n,i}(ω) = ∫_{4π} p_i(ω·ω') L_n(ω') dω'       (phase-weighted radiance, per scatterer)
//!   E_n(μ_s)   = ∫_{2π} L_n(ω') cos θ' dω'           (ground irradiance, at r = R)
//!
//! and order n + 1 is the light these scatter (Σ_i β_i K_{n,i}) or the ground reflects
//! (α/π E_n). Orders are summed until one adds less than the tolerance.

use crate::atmosphere::Medium;
use crate::geometry::horizon_cos_zenith;
use crate::progress::Progress;
use crate::quadrature::{gauss_legendre_on, gauss_legendre_toward_end};
use crate::scattering::{GroundIrradiance, Integrator, Scratch, SourceGrid, SourceTable, Terms};
use crate::transmittance::TransmittanceTable;
use rayon::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI};

/// Highest order iterated when the configuration asks for convergence.
pub const MAX_ORDERS_UNTIL_CONVERGED: u32 = 60;

/// The geometric tail of the remaining orders is added once it is below this many tolerances.
pub const GEOMETRIC_TAIL_LIMIT: f64 = 30.0;

/// The tail is estimated only from this order on, when the angular shape has settled.
pub const GEOMETRIC_TAIL_FROM_ORDER: u32 = 5;

/// The result of the iteration: everything a ray integration needs for orders ≥ 2.
#[derive(Debug, Clone)]
pub struct MultipleScattering {
    /// Σ_{n=1}^{N−1} K_n: scattered by the air, gives orders 2..N.
    pub sources: SourceTable,
    /// Σ_{n=1}^{N−1} E_n: reflected by the ground, gives orders 2..N.
    pub ground: GroundIrradiance,
    /// N, the highest order included.
    pub orders: u32,
    /// Relative energy each order added (order 2 first); when the iteration ended with a
    /// geometric tail, its estimated relative energy is the last entry.
    pub order_energy: Vec<f64>,
}

/// An incoming-direction quadrature rule at one radius: directions (elevation, azimuth ∈ [0, π])
/// with weights cos e · Δe · Δa (sr); the mirror image a → −a carries the same radiance.
struct Sphere {
    elevation: Vec<f64>,
    azimuth: Vec<f64>,
    weight: Vec<f64>,
}

impl Sphere {
    fn new(bottom: f64, r: f64, sky: usize, ground: usize, azimuths: usize) -> Self {
        // Panels split at the horizon, where radiance jumps from sky to ground. Below it, the
        // rays that end on the ground far away, at grazing incidence, cross the most air: the
        // radiance rises to the horizon like a function of √(horizon − e) (the path to the
        // ground), so those nodes are crowded toward it (x = b − (b − a)u²). With plain
        // Gauss–Legendre there, 6 nodes left order 2 1.1 % low at 680 nm
        // (tests/physics.rs `order_two_matches_brute_force`; 0.2 % now).
        let horizon = horizon_cos_zenith(bottom, r).asin();
        let (es, ws) = gauss_legendre_on(sky, horizon, FRAC_PI_2);
        let (eg, wg) = gauss_legendre_toward_end(ground, -FRAC_PI_2, horizon);
        let (az, wa) = gauss_legendre_on(azimuths, 0.0, PI);
        let mut s = Sphere {
            elevation: vec![],
            azimuth: vec![],
            weight: vec![],
        };
        for (e, we) in eg.iter().zip(&wg).chain(es.iter().zip(&ws)) {
            for (a, w) in az.iter().zip(&wa) {
                s.elevation.push(*e);
                s.azimuth.push(*a);
                s.weight.push(we * w * e.cos());
            }
        }
        s
    }
    fn len(&self) -> usize {
        self.weight.len()
    }
}

/// Solves multiple scattering for a medium. `progress` sees one phase per order.
pub fn solve(
    medium: &Medium,
    transmittance: &TransmittanceTable,
    progress: &dyn Progress,
) -> MultipleScattering {
    let s = &medium.config.sampling;
    let grid = SourceGrid {
        radii: s.source_radii,
        sun_cosines: s.source_sun_cosines,
        view_cosines: s.source_view_cosines,
        azimuths: s.source_azimuths,
        bottom_radius_m: medium.bottom_radius_m,
        top_radius_m: medium.top_radius_m,
    };
    let max_order = if s.max_scattering_order == 0 {
        MAX_ORDERS_UNTIL_CONVERGED
    } else {
        s.max_scattering_order
    };
    let nl = medium.wavelength_count();
    let n_scat = medium.scatterers.len();
    let mut sum = SourceTable::zeros(grid, n_scat, nl);
    let mut ground_sum = GroundIrradiance::zeros(grid, nl);
    let mut order_energy = vec![];
    if max_order < 2 || n_scat == 0 && medium.ground_albedo.iter().all(|a| *a == 0.0) {
        return MultipleScattering {
            sources: sum,
            ground: ground_sum,
            orders: max_order.min(1),
            order_energy,
        };
    }
    let integrator = Integrator::new(medium, transmittance, s.solver_points_per_panel);
    let spheres: Vec<Sphere> = (0..grid.radii)
        .map(|i| {
            Sphere::new(
                medium.bottom_radius_m,
                grid.radius(i),
                s.sphere_sky_elevations,
                s.sphere_ground_elevations,
                s.sphere_azimuths,
            )
        })
        .collect();
    // Phase matrices A_i[o][d] = w_d (p_i(o·d) + p_i(o·d̄)) per radius level.
    let phase_matrices: Vec<Vec<f64>> = spheres
        .iter()
        .map(|sphere| {
            let mut a = vec![0.0; n_scat * grid.directions() * sphere.len()];
            for (si, &ci) in medium.scatterers.iter().enumerate() {
                let p = medium.constituents[ci].phase;
                for k in 0..grid.view_cosines {
                    let mu = grid.view_cosine(k);
                    let sin_o = (1.0 - mu * mu).max(0.0).sqrt();
                    for l in 0..grid.azimuths {
                        let phi = grid.azimuth(l);
                        let o = k * grid.azimuths + l;
                        for d in 0..sphere.len() {
                            let (e, az) = (sphere.elevation[d], sphere.azimuth[d]);
                            let cross = sin_o * e.cos();
                            let along = mu * e.sin();
                            let v = p.eval(cross * (phi - az).cos() + along)
                                + p.eval(cross * (phi + az).cos() + along);
                            a[(si * grid.directions() + o) * sphere.len() + d] =
                                sphere.weight[d] * v;
                        }
                    }
                }
            }
            a
        })
        .collect();

    let mut previous: Option<(SourceTable, GroundIrradiance)> = None;
    let mut previous_energies: Option<Vec<f64>> = None;
    let mut orders = 1;
    for order in 1..max_order {
        progress.phase(&format!("order {}", order + 1), grid.nodes() as u64);
        let mut current = SourceTable::zeros(grid, n_scat, nl);
        let mut ground_now = GroundIrradiance::zeros(grid, nl);
        let node_len = current.node_len();
        let terms = match &previous {
            None => Terms {
                single: true,
                ground_direct: true,
                sources: None,
                ground_diffuse: None,
            },
            Some((k, e)) => Terms {
                single: false,
                ground_direct: false,
                sources: Some(k),
                ground_diffuse: Some(e),
            },
        };
        let ground_rows: Vec<Vec<f64>> = current
            .values
            .par_chunks_mut(node_len)
            .enumerate()
            .map_init(Scratch::default, |scratch, (node, out)| {
                let (ri, si) = (node / grid.sun_cosines, node % grid.sun_cosines);
                let r = grid.radius(ri);
                let mu_s = grid.sun_cosine(si);
                let sin_s = (1.0 - mu_s * mu_s).max(0.0).sqrt();
                let sphere = &spheres[ri];
                // L_n at the node for every quadrature direction: [d][λ].
                let mut radiance = vec![0.0; sphere.len() * nl];
                for d in 0..sphere.len() {
                    let (e, az) = (sphere.elevation[d], sphere.azimuth[d]);
                    let nu = e.cos() * az.cos() * sin_s + e.sin() * mu_s;
                    integrator.radiance(
                        r,
                        e.sin(),
                        mu_s,
                        nu,
                        terms,
                        scratch,
                        &mut radiance[d * nl..(d + 1) * nl],
                    );
                }
                let a = &phase_matrices[ri];
                let nd = sphere.len();
                for si_ in 0..n_scat {
                    for o in 0..grid.directions() {
                        let row = &a[(si_ * grid.directions() + o) * nd
                            ..(si_ * grid.directions() + o + 1) * nd];
                        let dst = &mut out[(o * n_scat + si_) * nl..(o * n_scat + si_ + 1) * nl];
                        for (d, &w) in row.iter().enumerate() {
                            for (x, l) in dst.iter_mut().zip(&radiance[d * nl..(d + 1) * nl]) {
                                *x += w * l;
                            }
                        }
                    }
                }
                let mut e = vec![0.0; nl];
                if ri == 0 {
                    for d in 0..nd {
                        let up = sphere.elevation[d].sin();
                        if up > 0.0 {
                            for l in 0..nl {
                                e[l] += 2.0 * sphere.weight[d] * up * radiance[d * nl + l];
                            }
                        }
                    }
                }
                progress.advance(1);
                e
            })
            .collect();
        for si in 0..grid.sun_cosines {
            ground_now.values[si * nl..(si + 1) * nl].copy_from_slice(&ground_rows[si]);
        }
        // Energy this order adds per (sun cosine, wavelength), and relative to the total so far.
        let energies = energy_by_sun(&current, &ground_now);
        let mut relative: f64 = 0.0;
        for (e, t) in energies.iter().zip(&energy_by_sun(&sum, &ground_sum)) {
            if e + t > 0.0 {
                relative = relative.max(e / (e + t));
            }
        }
        for (s, c) in sum.values.iter_mut().zip(&current.values) {
            *s += c;
        }
        for (s, c) in ground_sum.values.iter_mut().zip(&ground_now.values) {
            *s += c;
        }
        orders = order + 1;
        order_energy.push(relative);
        if s.max_scattering_order == 0 {
            if relative < s.order_tolerance {
                break;
            }
            // High orders tend to a fixed angular shape, each a factor q smaller than the one
            // before (q per sun cosine and wavelength). Once the remaining orders' geometric
            // estimate q/(1 − q)·(this order) is below GEOMETRIC_TAIL_LIMIT, add it and stop:
            // its error is that of the shape assumption, a few % of it (tested against full
            // iteration in tests/physics.rs).
            if let Some(previous_energies) = previous_energies
                .as_ref()
                .filter(|_| orders >= GEOMETRIC_TAIL_FROM_ORDER)
            {
                let ratio: Vec<f64> = energies
                    .iter()
                    .zip(previous_energies)
                    .map(|(e, p)| if *p > 0.0 { e / p } else { 0.0 })
                    .collect();
                let tail: f64 = ratio.iter().map(|q| q / (1.0 - q)).fold(0.0, f64::max) * relative;
                if ratio.iter().all(|q| *q < 0.9) && tail < GEOMETRIC_TAIL_LIMIT * s.order_tolerance
                {
                    add_geometric_tail(&mut sum, &mut ground_sum, &current, &ground_now, &ratio);
                    order_energy.push(tail);
                    break;
                }
            }
        }
        previous_energies = Some(energies);
        previous = Some((current, ground_now));
    }
    MultipleScattering {
        sources: sum,
        ground: ground_sum,
        orders,
        order_energy,
    }
}

/// Energy (sum of K and E entries) per (sun cosine, wavelength): `[s·n_λ + λ]`.
fn energy_by_sun(k: &SourceTable, e: &GroundIrradiance) -> Vec<f64> {
    let g = k.grid;
    let nl = k.wavelengths;
    let mut out = e.values.clone();
    for (node, chunk) in k.values.chunks_exact(k.node_len()).enumerate() {
        let s = node % g.sun_cosines;
        for (i, v) in chunk.iter().enumerate() {
            out[s * nl + i % nl] += v;
        }
    }
    out
}

/// Adds Σ_{m≥1} q^m × (last order) = q/(1 − q) × (last order), q per (sun cosine, wavelength).
fn add_geometric_tail(
    sum: &mut SourceTable,
    ground_sum: &mut GroundIrradiance,
    last: &SourceTable,
    ground_last: &GroundIrradiance,
    ratio: &[f64],
) {
    let g = last.grid;
    let nl = last.wavelengths;
    let node_len = last.node_len();
    for (node, (dst, src)) in sum
        .values
        .chunks_exact_mut(node_len)
        .zip(last.values.chunks_exact(node_len))
        .enumerate()
    {
        let s = node % g.sun_cosines;
        for (i, (d, v)) in dst.iter_mut().zip(src).enumerate() {
            let q = ratio[s * nl + i % nl];
            *d += v * q / (1.0 - q);
        }
    }
    for (i, (d, v)) in ground_sum
        .values
        .iter_mut()
        .zip(&ground_last.values)
        .enumerate()
    {
        let q = ratio[i];
        *d += v * q / (1.0 - q);
    }
}
