//! Resource budgets checked before work starts (docs/reliability.md): the memory a solve, bake,
//! compression, evaluation or render will need, estimated from its parameters alone, against a
//! limit; a request over it is refused with what was asked, what it needs, the limit and how
//! to raise it — never an allocation failure (abort) hours into the work.
//!
//! The limit: [`set_max_memory_bytes`] (the CLI's `--max-memory`), else the environment
//! variable `SKYSVD_MAX_MEMORY`, else the machine's physical memory (`MemTotal` in
//! /proc/meminfo), else 16 GiB. Estimates are upper bounds of the largest live buffers (f64
//! arithmetic, so no parameter can overflow them), within a few tens of % of measured peaks.

use crate::aerial::AerialAxes;
use crate::atmosphere::AtmosphereConfig;
use crate::axes::TableAxes;
use crate::error::{Error, Result};
use crate::transmittance::TransmittanceTable;
use std::sync::atomic::{AtomicU64, Ordering};

/// Without /proc/meminfo: 16 GiB.
pub const FALLBACK_MAX_MEMORY_BYTES: u64 = 16 << 30;

/// Most off-grid reference samples (skies × directions) an evaluation may ask for: 10⁷, about
/// 10 core-minutes of reference-path radiance at the default sampling.
pub const MAX_OFFGRID_SAMPLES: u64 = 10_000_000;

static LIMIT: AtomicU64 = AtomicU64::new(0);

/// Sets the memory limit for this process (0: back to the environment or machine default).
pub fn set_max_memory_bytes(bytes: u64) {
    LIMIT.store(bytes, Ordering::Relaxed);
}

/// The memory limit in force, bytes.
pub fn max_memory_bytes() -> u64 {
    let set = LIMIT.load(Ordering::Relaxed);
    if set > 0 {
        return set;
    }
    if let Some(v) = std::env::var("SKYSVD_MAX_MEMORY")
        .ok()
        .and_then(|v| parse_size(&v).ok())
    {
        return v;
    }
    physical_memory_bytes().unwrap_or(FALLBACK_MAX_MEMORY_BYTES)
}

fn physical_memory_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib.saturating_mul(1024))
}

/// A size as `--max-memory` takes it: bytes, or a number with K, M, G, T (powers of 1024,
/// optionally followed by `iB` or `B`), e.g. `512M`, `8G`, `1.5GiB`, `2e9`.
pub fn parse_size(text: &str) -> Result<u64> {
    let t = text.trim();
    let bad = || {
        Error::invalid(
            "size",
            format!("'{text}' (expected bytes or a number with K, M, G or T, e.g. 8G)"),
        )
    };
    let lower = t.to_ascii_lowercase();
    let stripped = lower
        .strip_suffix("ib")
        .or_else(|| lower.strip_suffix('b'))
        .unwrap_or(&lower);
    let (number, unit) = match stripped.char_indices().last() {
        Some((i, c)) if "kmgt".contains(c) => (&stripped[..i], c),
        _ => (stripped, ' '),
    };
    let value: f64 = number.trim().parse().map_err(|_| bad())?;
    let scale = match unit {
        'k' => 1024f64,
        'm' => 1024f64.powi(2),
        'g' => 1024f64.powi(3),
        't' => 1024f64.powi(4),
        _ => 1.0,
    };
    let bytes = value * scale;
    if !(1.0..1.8e19).contains(&bytes) {
        return Err(bad());
    }
    Ok(bytes as u64)
}

/// Bytes in a readable unit: "512 B", "3.2 MB", "2.1 PB" (decimal units).
pub fn human_bytes(bytes: f64) -> String {
    if !bytes.is_finite() {
        return "an unbounded amount".into();
    }
    let units = ["B", "kB", "MB", "GB", "TB", "PB", "EB"];
    let mut v = bytes;
    let mut u = 0;
    while v >= 1000.0 && u + 1 < units.len() {
        v /= 1000.0;
        u += 1;
    }
    if u == 0 {
        format!("{v:.0} B")
    } else if v >= 1000.0 {
        format!("{v:.3e} {}", units[u])
    } else {
        format!("{v:.1} {}", units[u])
    }
}

/// Refuses `what` when it needs more than the limit.
pub fn check(what: &str, needed_bytes: f64) -> Result<()> {
    let limit = max_memory_bytes();
    if needed_bytes.is_finite() && needed_bytes <= limit as f64 {
        return Ok(());
    }
    Err(Error::invalid(
        "request",
        format!(
            "{what} would need about {} of memory, over the limit of {} (raise it with --max-memory or SKYSVD_MAX_MEMORY, or ask for less)",
            human_bytes(needed_bytes),
            human_bytes(limit as f64)
        ),
    ))
}

fn threads() -> f64 {
    rayon::current_num_threads().max(1) as f64
}

/// Memory of solving an atmosphere (`SkyEngine::new`), bytes: the multiple-scattering source
/// tables (sum, current and previous order: 3 × nodes × directions × scatterers × wavelengths
/// f64), the phase matrices (radii × scatterers × directions × sphere points f64), each
/// thread's radiance over the sphere and ray samples, and the transmittance tables.
pub fn solve_bytes(config: &AtmosphereConfig) -> f64 {
    let s = &config.sampling;
    let f = |v: usize| v as f64;
    let nl = f(s.wavelengths_nm.len());
    let constituents = f(config.constituents.len());
    let directions = f(s.source_view_cosines) * f(s.source_azimuths);
    let nodes = f(s.source_radii) * f(s.source_sun_cosines);
    let sphere =
        (f(s.sphere_sky_elevations) + f(s.sphere_ground_elevations)) * f(s.sphere_azimuths);
    let sources = 3.0 * nodes * directions * constituents * nl * 8.0;
    let phase = f(s.source_radii) * constituents * directions * sphere * 8.0;
    // Panels: the longest ray (a grazing chord) in 100 km panels, plus two crossings of each
    // of the ≤ 12 doubling levels and every density breakpoint.
    let chord = 2.0 * (config.top_radius_m.powi(2) - config.bottom_radius_m.powi(2)).sqrt();
    let breakpoints: usize = config
        .constituents
        .iter()
        .map(|c| c.density.breakpoints_m().len())
        .sum();
    let panels = chord / 100e3 + 2.0 * (40.0 + f(breakpoints)) + 4.0;
    let points = panels * f(s.ray_points_per_panel.max(s.solver_points_per_panel));
    let per_thread = sphere * nl * 8.0 + points * (4.0 + 3.0 * constituents + 2.0 * nl) * 8.0;
    let transmittance = f(TransmittanceTable::DEFAULT_RADII)
        * f(TransmittanceTable::DEFAULT_COSINES)
        * (constituents + 2.0 * nl)
        * 8.0;
    sources + phase + threads() * per_thread + transmittance
}

/// Memory of baking `axes` with `channels` channels and an optional aerial perspective, bytes,
/// beyond the solve: the table's values (f32) three times over when it is written (the values,
/// the blocks' bytes and the encoded file: the measured peak of a default bake, 1.76 GB with
/// the aerial perspective, 0.60 GB without) and each thread's slab of one altitude (f32,
/// twice); for the aerial perspective's slab, every node's and the whole ray's radiance and
/// their orders ≥ 2 (f32).
pub fn bake_bytes(axes: &TableAxes, channels: usize, aerial: Option<&AerialAxes>) -> f64 {
    let entries = table_entries(axes, channels);
    let slab = entries / axes.altitude_count.max(1) as f64;
    let sky = entries * 12.0 + threads() * slab * 8.0;
    sky + aerial.map_or(0.0, |x| {
        let f = |v: usize| v as f64;
        let slab = f(axes.sun_elevation_count)
            * f(x.elevation_count)
            * f(x.azimuth_count)
            * f(x.distance_count)
            * 3.0;
        aerial_entries(axes, x) * 12.0 + threads() * slab * 8.0
    })
}

/// Fractions of an aerial perspective: altitudes × sun elevations × [`AerialAxes::columns`].
pub fn aerial_entries(axes: &TableAxes, aerial: &AerialAxes) -> f64 {
    axes.altitude_count as f64 * axes.sun_elevation_count as f64 * aerial.columns() as f64
}

/// Entries of a table: altitudes × sun elevations × sky-map directions × channels.
pub fn table_entries(axes: &TableAxes, channels: usize) -> f64 {
    axes.altitude_count as f64
        * axes.sun_elevation_count as f64
        * axes.azimuth_count as f64
        * axes.elevation_count as f64
        * channels as f64
}

/// Memory of compressing a table with up to `max_terms` terms, bytes: the table (f32), the
/// normalised matrix (f64), the randomized SVD's panels ((rows + 4 columns) × width f64) and
/// the error accumulators.
pub fn compress_bytes(axes: &TableAxes, max_terms: usize) -> f64 {
    let entries = table_entries(axes, 3);
    let rows = axes.altitude_count as f64 * axes.sun_elevation_count as f64;
    let cols = entries / rows.max(1.0);
    let width = (max_terms as f64 + 16.0).min(rows.min(cols));
    entries * 12.0 + (rows + 4.0 * cols) * width * 8.0 + evaluate_bytes(axes, max_terms)
}

/// Memory of the table-vs-model error curve for `terms` terms beyond the table and model:
/// per thread, a histogram of 12 750 bins and a per-direction maximum per term count.
pub fn evaluate_bytes(axes: &TableAxes, terms: usize) -> f64 {
    let dirs = axes.azimuth_count as f64 * axes.elevation_count as f64;
    threads() * terms as f64 * (12_750.0 * 4.0 + dirs * 4.0 + 64.0)
}

/// Refuses an off-grid check of `skies` × `directions` reference samples over
/// [`MAX_OFFGRID_SAMPLES`], naming the flags.
pub fn check_offgrid(skies: usize, directions: usize) -> Result<()> {
    let samples = skies as f64 * directions as f64;
    if samples > MAX_OFFGRID_SAMPLES as f64 {
        return Err(Error::invalid(
            "off-grid check",
            format!(
                "--offgrid-skies {skies} x --offgrid-directions {directions} = {samples:e} reference samples, over the limit of {MAX_OFFGRID_SAMPLES:e} (each is a reference-path radiance, ~0.1 ms)"
            ),
        ));
    }
    Ok(())
}

/// Memory of an off-grid check, bytes: three code errors per sample (f32, twice when sorted)
/// and the sample directions (two f64).
pub fn offgrid_bytes(skies: usize, directions: usize) -> f64 {
    skies as f64 * directions as f64 * (3.0 * 4.0 * 2.0 + 16.0)
}

/// Memory of a `width` × `height` render, bytes: linear radiance (3 f32), display codes (3 u8)
/// and the encoded image (up to 3 f32 per pixel for EXR).
pub fn render_bytes(width: usize, height: usize) -> f64 {
    width as f64 * height as f64 * (12.0 + 3.0 + 12.0 + 4.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_and_print() {
        assert_eq!(parse_size("512").unwrap(), 512);
        assert_eq!(parse_size("8G").unwrap(), 8 << 30);
        assert_eq!(parse_size("1.5GiB").unwrap(), 3 << 29);
        assert_eq!(parse_size("64mb").unwrap(), 64 << 20);
        assert_eq!(parse_size("2e9").unwrap(), 2_000_000_000);
        for bad in ["", "-1", "x", "1e400", "NaN", "0", "8Q"] {
            assert!(parse_size(bad).is_err(), "{bad}");
        }
        assert_eq!(human_bytes(512.0), "512 B");
        assert_eq!(human_bytes(2.2e15), "2.2 PB");
        assert_eq!(human_bytes(f64::INFINITY), "an unbounded amount");
    }

    #[test]
    fn bake_estimates_count_the_aerial_perspective() {
        let a = crate::bake::BakeSettings::paper(6360e3).axes;
        let x = AerialAxes::earth();
        let (sky, both) = (bake_bytes(&a, 3, None), bake_bytes(&a, 3, Some(&x)));
        // The default aerial perspective holds 3.75 times the sky's entries.
        assert!(both > 4.25 * sky && both < 5.25 * sky, "{sky} {both}");
        assert_eq!(aerial_entries(&a, &x), 4096.0 * 64.0 * 16.0 * 15.0 * 3.0);
    }

    #[test]
    fn estimates_stay_finite_and_grow_with_the_request() {
        let mut c = AtmosphereConfig::preset("earth").unwrap();
        let small = solve_bytes(&c);
        assert!(small > 1e6 && small < 2e9, "{small}");
        eprintln!("earth solve estimate: {}", human_bytes(small));
        c.sampling.source_radii = 256;
        c.sampling.source_sun_cosines = 256;
        c.sampling.source_view_cosines = 256;
        c.sampling.source_azimuths = 256;
        let big = solve_bytes(&c);
        assert!(big.is_finite() && big > 1e12, "{big}");
        let e = check("the test", big).unwrap_err().to_string();
        assert!(
            e.contains("--max-memory") && e.contains("TB") && e.contains("limit"),
            "{e}"
        );
        assert!(check_offgrid(usize::MAX, usize::MAX).is_err());
        assert!(check_offgrid(48, 128).is_ok());
    }
}
