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
use crate::quadrature::gauss_legendre_on;
use crate::scattering::{GroundIrradiance, Integrator, Scratch, SourceGrid, SourceTable, Terms};
use crate::transmittance::TransmittanceTable;
use rayon::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI};

/// Highest order iterated when the configuration asks for convergence.
pub const MAX_ORDERS_UNTIL_CONVERGED: u32 = 60;

/// The result of the iteration: everything a ray integration needs for orders ≥ 2.
#[derive(Debug, Clone)]
pub struct MultipleScattering {
    /// Σ_{n=1}^{N−1} K_n: scattered by the air, gives orders 2..N.
    pub sources: SourceTable,
    /// Σ_{n=1}^{N−1} E_n: reflected by the ground, gives orders 2..N.
    pub ground: GroundIrradiance,
    /// N, the highest order included.
    pub orders: u32,
    /// Relative energy each order added (order 2 first).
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
        // Panels split at the horizon, where radiance jumps from sky to ground.
        let horizon = horizon_cos_zenith(bottom, r).asin();
        let (es, ws) = gauss_legendre_on(sky, horizon, FRAC_PI_2);
        let (eg, wg) = gauss_legendre_on(ground, -FRAC_PI_2, horizon);
        let (az, wa) = gauss_legendre_on(azimuths, 0.0, PI);
        let mut s = Sphere { elevation: vec![], azimuth: vec![], weight: vec![] };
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
pub fn solve(medium: &Medium, transmittance: &TransmittanceTable, progress: &dyn Progress) -> MultipleScattering {
    let s = &medium.config.sampling;
    let grid = SourceGrid {
        radii: s.source_radii,
        sun_cosines: s.source_sun_cosines,
        view_cosines: s.source_view_cosines,
        azimuths: s.source_azimuths,
        bottom_radius_m: medium.bottom_radius_m,
        top_radius_m: medium.top_radius_m,
    };
    let max_order = if s.max_scattering_order == 0 { MAX_ORDERS_UNTIL_CONVERGED } else { s.max_scattering_order };
    let nl = medium.wavelength_count();
    let n_scat = medium.scatterers.len();
    let mut sum = SourceTable::zeros(grid, n_scat, nl);
    let mut ground_sum = GroundIrradiance::zeros(grid, nl);
    let mut order_energy = vec![];
    if max_order < 2 || n_scat == 0 && medium.ground_albedo.iter().all(|a| *a == 0.0) {
        return MultipleScattering { sources: sum, ground: ground_sum, orders: max_order.min(1), order_energy };
    }
    let integrator = Integrator::new(medium, transmittance, s.solver_points_per_panel);
    let spheres: Vec<Sphere> = (0..grid.radii)
        .map(|i| Sphere::new(medium.bottom_radius_m, grid.radius(i), s.sphere_sky_elevations, s.sphere_ground_elevations, s.sphere_azimuths))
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
                            let v = p.eval(cross * (phi - az).cos() + along) + p.eval(cross * (phi + az).cos() + along);
                            a[(si * grid.directions() + o) * sphere.len() + d] = sphere.weight[d] * v;
                        }
                    }
                }
            }
            a
        })
        .collect();

    let mut previous: Option<(SourceTable, GroundIrradiance)> = None;
    let mut orders = 1;
    for order in 1..max_order {
        progress.phase(&format!("order {}", order + 1), grid.nodes() as u64);
        let mut current = SourceTable::zeros(grid, n_scat, nl);
        let mut ground_now = GroundIrradiance::zeros(grid, nl);
        let node_len = current.node_len();
        let terms = match &previous {
            None => Terms { single: true, ground_direct: true, sources: None, ground_diffuse: None },
            Some((k, e)) => Terms { single: false, ground_direct: false, sources: Some(k), ground_diffuse: Some(e) },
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
                    integrator.radiance(r, e.sin(), mu_s, nu, terms, scratch, &mut radiance[d * nl..(d + 1) * nl]);
                }
                let a = &phase_matrices[ri];
                let nd = sphere.len();
                for si_ in 0..n_scat {
                    for o in 0..grid.directions() {
                        let row = &a[(si_ * grid.directions() + o) * nd..(si_ * grid.directions() + o + 1) * nd];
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
        // Energy this order adds, relative to the total so far, worst wavelength.
        let mut relative: f64 = 0.0;
        for l in 0..nl {
            let added: f64 = current.values.iter().skip(l).step_by(nl).sum::<f64>()
                + ground_now.values.iter().skip(l).step_by(nl).sum::<f64>();
            let total: f64 = sum.values.iter().skip(l).step_by(nl).sum::<f64>()
                + ground_sum.values.iter().skip(l).step_by(nl).sum::<f64>()
                + added;
            if total > 0.0 {
                relative = relative.max(added / total);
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
        previous = Some((current, ground_now));
        if s.max_scattering_order == 0 && relative < s.order_tolerance {
            break;
        }
    }
    MultipleScattering { sources: sum, ground: ground_sum, orders, order_energy }
}
