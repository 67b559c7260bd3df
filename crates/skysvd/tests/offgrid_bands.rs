//! A measurement, not a check (ignored by default): the off-grid error of a model against the
//! reference path split by altitude and sun-elevation band, with `eval::offgrid_errors`' rule
//! (each sky's own adaptive exposure, display codes), 24 random skies × 64 random directions a
//! band. docs/error.md "Reach" was measured with it:
//!
//! ```sh
//! SKYSVD_TABLE=reach.skytable SKYSVD_MODEL=reach.skysvd \
//!   cargo test --release -p skysvd --test offgrid_bands -- --ignored --nocapture
//! ```
//!
//! `SKYSVD_MODEL=floor` measures the table itself (`eval::table_as_model`, nothing truncated);
//! `SKYSVD_SPLIT=directions` keeps the skies at grid rows (the sky map's direction lookup alone),
//! `SKYSVD_SPLIT=rows` the directions at texel centres (the interpolation over altitude and
//! sun alone). Bands outside the model's axes are skipped.

use skysvd::display::{sky_percentile, SrgbCodes, EXPOSURE_PERCENTILE};
use skysvd::scattering::Scratch;
use skysvd::sky::{SkyEngine, View};
use std::path::Path;

const ALTITUDE_BANDS_M: [(f64, f64); 5] = [
    (0.0, 20e3),
    (20e3, 40e3),
    (40e3, 60e3),
    (60e3, 80e3),
    (80e3, 100e3),
];
const SUN_BANDS_DEG: [(f64, f64); 4] = [(-18.0, -12.0), (-12.0, 0.0), (0.0, 10.0), (10.0, 90.0)];

fn var(key: &str) -> String {
    std::env::var(key).unwrap_or_default()
}

/// `SKYSVD_MODEL` (`floor`: the table itself) and the reference of `SKYSVD_TABLE`'s atmosphere.
fn model_and_reference() -> (skysvd::model::SkyModel, SkyEngine) {
    let table = skysvd::table::SkyTable::load(Path::new(&var("SKYSVD_TABLE"))).unwrap();
    let model = match var("SKYSVD_MODEL").as_str() {
        "floor" => skysvd::eval::table_as_model(&table),
        path => skysvd::model::SkyModel::load(Path::new(path)).unwrap(),
    };
    let engine = SkyEngine::new(table.atmosphere().unwrap(), &skysvd::progress::Silent).unwrap();
    (model, engine)
}

/// A deterministic uniform generator on [0, 1) (xorshift64).
fn uniform_from(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed;
    move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
#[ignore]
fn offgrid_error_by_altitude_and_sun() {
    let (model, engine) = model_and_reference();
    let split = var("SKYSVD_SPLIT");
    let a = model.axes;
    let codes = SrgbCodes::new();
    let mut uniform = uniform_from(12345);
    let mut scratch = Scratch::default();
    let (sun_lo, sun_hi) = (a.sun_elevation_min_rad, a.sun_elevation_max_rad);
    for (h0, h1) in ALTITUDE_BANDS_M {
        for (s0, s1) in SUN_BANDS_DEG {
            if h0 < a.altitude_min_m - 1.0
                || h1 > a.altitude_max_m + 1.0
                || s0.to_radians() < sun_lo - 1e-6
                || s1.to_radians() > sun_hi + 1e-6
            {
                continue;
            }
            let mut errors: Vec<f32> = vec![];
            for _ in 0..24 {
                let mut h = h0 + (h1 - h0) * uniform();
                let mut sun = (s0 + (s1 - s0) * uniform()).to_radians();
                if split == "directions" {
                    h = a.altitude_m(a.altitude_coord(h).round() as usize);
                    sun = a.sun_elevation_rad(a.sun_elevation_coord(sun).round() as usize);
                }
                let map = model.sky_map(h, sun);
                let k = 1.0 / sky_percentile(&a, h, &map.values, 3, EXPOSURE_PERCENTILE);
                for _ in 0..64 {
                    let (mut az, mut el) = (
                        std::f64::consts::PI * uniform(),
                        (2.0 * uniform() - 1.0).asin(),
                    );
                    if split == "rows" {
                        let column = (uniform() * a.azimuth_count as f64) as usize;
                        let row = (uniform() * a.elevation_count as f64) as usize;
                        az = a.azimuth_rad(column.min(a.azimuth_count - 1));
                        el = a.elevation_rad(row.min(a.elevation_count - 1), h);
                    }
                    let view = View {
                        altitude_m: h,
                        sun_elevation_rad: sun,
                        view_azimuth_rad: az,
                        view_elevation_rad: el,
                    };
                    let spectrum = engine.spectral_radiance(&view, &mut scratch).unwrap();
                    let reference = engine.colour(&spectrum).linear_srgb;
                    let got = map.radiance(az, el);
                    for c in 0..3 {
                        let exposed = |x: f32| codes.code(k as f32 * x);
                        errors.push((exposed(reference[c] as f32) - exposed(got[c])).abs());
                    }
                }
            }
            errors.sort_by(f32::total_cmp);
            let n = errors.len();
            eprintln!(
                "altitude {:>3}-{:>3} km, sun {s0:>4}..{s1:>3} deg: p99 {:6.2}  p99.9 {:6.2}  max {:6.2} codes",
                h0 / 1e3,
                h1 / 1e3,
                errors[n * 99 / 100],
                errors[n * 999 / 1000],
                errors[n - 1]
            );
        }
    }
}

/// The aerial perspective by altitude band, with `eval::aerial_errors`' rule (random segments,
/// distances log-uniform from 100 m to the ray's length): in-scatter codes (p99.9 / max) and
/// the transmittance's worst |ΔT| / max(1 % T, 0.002) against the reference clamped to [0, 1].
/// `SKYSVD_TABLE=T SKYSVD_MODEL=M cargo test --release -p skysvd --test offgrid_bands aerial
/// -- --ignored --nocapture` (a model with an aerial perspective).
#[test]
#[ignore]
fn aerial_error_by_altitude() {
    let (model, engine) = model_and_reference();
    let (a, m) = (model.axes, &engine.medium);
    let codes = SrgbCodes::new();
    let mut uniform = uniform_from(54321);
    let mut scratch = Scratch::default();
    for (h0, h1) in ALTITUDE_BANDS_M {
        if h0 < a.altitude_min_m - 1.0 || h1 > a.altitude_max_m + 1.0 {
            continue;
        }
        let (mut codes_err, mut worst_t) = (vec![], 0.0f64);
        for _ in 0..24 {
            let h = h0 + (h1 - h0) * uniform();
            let sun = a.sun_elevation_at_coord(uniform() * (a.sun_elevation_count - 1) as f64);
            let map = model.sky_map(h, sun);
            let volume = model.aerial_volume(h, sun).unwrap();
            let k = (1.0 / sky_percentile(&a, h, &map.values, 3, EXPOSURE_PERCENTILE)) as f32;
            for _ in 0..64 {
                let (az, el) = (
                    std::f64::consts::PI * uniform(),
                    (2.0 * uniform() - 1.0).asin(),
                );
                let (length, _) = skysvd::geometry::view_ray_length_m(
                    m.bottom_radius_m,
                    m.top_radius_m,
                    m.bottom_radius_m + h,
                    el.sin(),
                );
                let d = (100f64.ln() + uniform() * (length.max(101.0).ln() - 100f64.ln())).exp();
                let view = View {
                    altitude_m: h,
                    sun_elevation_rad: sun,
                    view_azimuth_rad: az,
                    view_elevation_rad: el,
                };
                let (inscatter, t) = engine.spectral_segment(&view, d, &mut scratch).unwrap();
                let reference = engine.colour(&inscatter).linear_srgb;
                let t_ref = engine.rgb_transmittance(&t);
                let got = volume.aerial_perspective(&map, az, el, d);
                for c in 0..3 {
                    let exposed = |x: f32| codes.code(k * x);
                    codes_err
                        .push((exposed(reference[c] as f32) - exposed(got.inscatter[c])).abs());
                    let want = t_ref[c].clamp(0.0, 1.0);
                    let dt = (got.transmittance[c] as f64 - want).abs();
                    worst_t = worst_t.max(dt / (0.01 * want).max(0.002));
                }
            }
        }
        codes_err.sort_by(f32::total_cmp);
        let n = codes_err.len();
        eprintln!(
            "altitude {:>3}-{:>3} km: in-scatter p99.9 {:6.2} max {:6.2} codes; transmittance worst {:.2} of its tolerance",
            h0 / 1e3,
            h1 / 1e3,
            codes_err[n * 999 / 1000],
            codes_err[n - 1],
            worst_t
        );
    }
}
