//! The bake → table file → SVD model → runtime pipeline on a small grid: the bake against the
//! reference path, file formats against damage, and the model's reconstruction guarantees.
#![allow(clippy::needless_range_loop)]

use std::f64::consts::{FRAC_PI_2, PI};

use skysvd::bake::{bake, BakeSettings};
use skysvd::compress::{compress, CompressSettings};
use skysvd::model::{Precision, SkyModel, Transform};
use skysvd::progress::Silent;
use skysvd::scattering::Scratch;
use skysvd::sky::View;
use skysvd::table::SkyTable;
use std::sync::OnceLock;

mod common;
use common::engine;

/// 4 altitudes × 10 sun elevations × a 16 × 16 map; `SKYSVD_TEST_FULL_MAP=1` uses the default
/// 128 sun elevations and 64 × 64 map instead (slower: ~30 s; measured in docs/benchmarks.md).
fn small_settings() -> BakeSettings {
    let mut s = BakeSettings::paper(6360e3);
    s.axes.altitude_count = 4;
    s.offgrid = (6, 32);
    if std::env::var_os("SKYSVD_TEST_FULL_MAP").is_none() {
        s.axes.sun_elevation_count = 10;
        s.axes.azimuth_count = 16;
        s.axes.elevation_count = 16;
    }
    s
}

fn table() -> &'static SkyTable {
    static TABLE: OnceLock<SkyTable> = OnceLock::new();
    TABLE.get_or_init(|| bake(engine(), &small_settings(), &Silent).unwrap())
}

#[test]
fn bake_matches_the_reference_path() {
    // Every entry of a sampled subset against `skysvd query`'s path: within 1 % relative or
    // 1e-4 of the table's maximum, whichever is larger (issue #3). Every sun elevation (the
    // columns thinned instead, offset per sun): a bake that integrated orders ≥ 2 on every
    // second sun only and interpolated between was exact on the even rows this test once
    // sampled alone, and up to 17 % off near the sun on the odd ones.
    let (e, t) = (engine(), table());
    let a = t.axes;
    let max = t.radiance.iter().fold(0.0f32, |m, v| m.max(v.abs())) as f64;
    let mut scratch = Scratch::default();
    let (mut worst, mut worst_at) = (0.0f64, String::new());
    let mut n = 0;
    for ai in 0..a.altitude_count {
        for si in 0..a.sun_elevation_count {
            for row in (0..a.elevation_count).step_by(3) {
                for col in (5 * (si % 2)..a.azimuth_count).step_by(10) {
                    let h = a.altitude_m(ai);
                    let view = View {
                        altitude_m: h,
                        sun_elevation_rad: a.sun_elevation_rad(si),
                        view_azimuth_rad: a.azimuth_rad(col),
                        view_elevation_rad: a.elevation_rad(row, h),
                    };
                    let reference = e
                        .colour(&e.spectral_radiance(&view, &mut scratch).unwrap())
                        .linear_srgb;
                    let at = t.index(ai, si, row, col);
                    for c in 0..3 {
                        let got = t.radiance[at + c] as f64;
                        let allowed = (0.01 * reference[c].abs()).max(1e-4 * max);
                        let ratio = (got - reference[c]).abs() / allowed;
                        if ratio > worst {
                            worst = ratio;
                            worst_at = format!(
                                "alt {h} sun {:.2}° row {row} col {col} ch {c}: {got} vs {}",
                                a.sun_elevation_rad(si).to_degrees(),
                                reference[c]
                            );
                        }
                        n += 1;
                    }
                }
            }
        }
    }
    eprintln!(
        "bake vs reference: {n} values, worst at {:.2} of the tolerance ({worst_at})",
        worst
    );
    assert!(worst <= 1.0, "worst {worst_at}");
}

#[test]
fn table_file_round_trips_and_rejects_damage() {
    let t = table();
    let bytes = t.to_bytes();
    assert_eq!(bytes, t.to_bytes(), "deterministic");
    assert_eq!(&SkyTable::from_bytes("t", bytes.clone()).unwrap(), t);
    let dir = std::env::temp_dir().join(format!("skysvd-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("small.skytable");
    t.save(&path).unwrap();
    assert_eq!(&SkyTable::load(&path).unwrap(), t);
    let check = |b: Vec<u8>, needle: &str| {
        let e = SkyTable::from_bytes("t", b).unwrap_err().to_string();
        assert!(e.contains(needle), "'{e}' should mention {needle}");
    };
    check(bytes[..bytes.len() / 2].to_vec(), "truncated");
    let mut corrupt = bytes.clone();
    let n = corrupt.len();
    corrupt[n / 2] ^= 1;
    check(corrupt, "checksum");
    let mut model_magic = bytes.clone();
    model_magic[..8].copy_from_slice(b"SKYSVDMD");
    check(model_magic, "magic");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_bakes_offgrid_reference_is_the_checks_own() {
    // The samples a bake stores are those the checks would solve: a model's off-grid and aerial
    // errors against them equal those against the solved reference.
    let t = table();
    let stored = t
        .offgrid
        .as_ref()
        .expect("an rgb bake stores its reference");
    let (skies, directions) = small_settings().offgrid;
    assert_eq!(
        (stored.sky.skies, stored.sky.directions),
        (skies, directions)
    );
    let m = model(Some(6), Precision::Q8, Transform::Gamma);
    let solved = skysvd::eval::offgrid_errors(&m, engine(), skies, directions).unwrap();
    assert_eq!(skysvd::eval::sky_sample_errors(&m, &stored.sky), solved);
    assert!(solved.offgrid_adaptive_max_code_error > 0.0);
    let segments = stored
        .segments
        .as_ref()
        .expect("the table has an aerial perspective");
    assert_eq!(
        skysvd::eval::segment_sample_errors(&m, segments).unwrap(),
        skysvd::eval::aerial_errors(&m, engine(), skies, directions).unwrap()
    );
}

#[test]
fn deterministic_bake() {
    let again = bake(engine(), &small_settings(), &Silent).unwrap();
    assert_eq!(again.to_bytes(), table().to_bytes());
}

fn model(terms: Option<usize>, precision: Precision, transform: Transform) -> SkyModel {
    let settings = CompressSettings {
        terms,
        precision,
        transform,
        max_terms: 40,
        ..CompressSettings::default()
    };
    compress(table(), &settings, &Silent).unwrap().0
}

#[test]
fn full_rank_linear_model_reproduces_the_table() {
    let t = table();
    let rank = t.axes.rows();
    let m = model(Some(rank), Precision::F32, Transform::Linear);
    // Every column group at full rank (its columns outnumber the rows).
    assert!(m.groups.len() > 1 && m.groups.iter().all(|g| g.terms == rank));
    let a = t.axes;
    let max = t.radiance.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    for ai in 0..a.altitude_count {
        for si in 0..a.sun_elevation_count {
            let map = m.sky_map(a.altitude_m(ai), a.sun_elevation_rad(si));
            for (x, y) in map.values.iter().zip(t.sky_map(ai, si)) {
                assert!(
                    (x - y).abs() <= 1e-4 * max.max(1.0) + 1e-4 * y.abs(),
                    "{x} vs {y}"
                );
            }
        }
    }
}

#[test]
fn error_decreases_with_terms_and_models_round_trip() {
    // A single basis measured at every count to 16, then every second (curve::measured_counts;
    // without row weights: a reweighted pass measures from half its survey's choice).
    let (full, report) = compress(
        table(),
        &CompressSettings {
            max_terms: 20,
            max_bytes: None,
            column_groups: Some(vec![(0, table().axes.elevation_count)]),
            equalise_rows: false,
            ..CompressSettings::default()
        },
        &Silent,
    )
    .unwrap();
    assert_eq!(report.curves.len(), 1);
    let c = &report.curves[0];
    for e in c {
        eprintln!(
            "{} terms: adaptive max {:.3} rms {:.3e}",
            e.terms, e.adaptive_max_code_error, e.relative_rms_error
        );
    }
    let counts: Vec<usize> = c.iter().map(|e| e.terms).collect();
    assert_eq!(counts, skysvd::curve::measured_counts(20));
    let last = c.len() - 1;
    assert!(c[last].adaptive_max_code_error < c[0].adaptive_max_code_error);
    assert!(
        c[last].relative_rms_error < 0.5 * c[0].relative_rms_error,
        "{:?}",
        c
    );
    for w in c.windows(2) {
        assert!(
            w[1].relative_rms_error <= w[0].relative_rms_error * 1.05,
            "{w:?}"
        );
    }
    let bytes = full.to_bytes();
    assert_eq!(SkyModel::from_bytes("m", bytes.clone()).unwrap(), full);
    let err = |b: Vec<u8>| SkyModel::from_bytes("m", b).unwrap_err().to_string();
    assert!(err(bytes[..bytes.len() - 100].to_vec()).contains("truncated"));
    let mut bad = bytes.clone();
    bad[bytes.len() - 50] ^= 4;
    assert!(err(bad).contains("checksum"));
    let mut bad = bytes.clone();
    bad[8] = 9;
    assert!(err(bad).contains("version"));
    assert!(err(table().to_bytes()).contains("magic"));
}

#[test]
fn runtime_clamps_and_never_returns_nan() {
    let m = model(Some(8), Precision::F16, Transform::Log);
    let a = m.axes;
    // Clamping at the axes' ends: outside equals the end.
    let inside = m.sky_map(a.altitude_max_m, a.sun_elevation_max_rad);
    let outside = m.sky_map(a.altitude_max_m * 3.0, 2.0);
    assert_eq!(inside.values, outside.values);
    let low = m.sky_map(-100.0, -1.0);
    assert_eq!(
        low.values,
        m.sky_map(a.altitude_min_m, a.sun_elevation_min_rad).values
    );
    for (h, s) in [
        (0.0, -0.2),
        (0.0, 1.57),
        (20e3, -0.2),
        (20e3, 1.57),
        (f64::NAN, f64::NAN),
        (f64::INFINITY, f64::NEG_INFINITY),
    ] {
        let map = m.sky_map(h, s);
        for az in [-7.0, 0.0, 1.0, PI, 10.0, f64::NAN] {
            for el in [-1.6, -FRAC_PI_2, -0.05, 0.0, 0.3, FRAC_PI_2, 2.0, f64::NAN] {
                let rgb = map.radiance(az, el);
                assert!(
                    rgb.iter().all(|v| v.is_finite()),
                    "{h} {s} {az} {el}: {rgb:?}"
                );
            }
        }
        assert!(m.sun_radiance(h, s).iter().all(|v| v.is_finite()));
    }
}

#[test]
fn q8_matches_f16_at_half_the_bytes_per_term() {
    let one = Some(vec![(0, table().axes.elevation_count)]);
    let (f16, f16_report) = compress(
        table(),
        &CompressSettings {
            terms: Some(16),
            precision: Precision::F16,
            column_groups: one.clone(),
            ..CompressSettings::default()
        },
        &Silent,
    )
    .unwrap();
    let (q8, q8_report) = compress(
        table(),
        &CompressSettings {
            terms: Some(16),
            column_groups: one,
            // Stored as they are: the bytes per term below are the codes' own.
            codec: skysvd::model::Codec::None,
            ..CompressSettings::default()
        },
        &Silent,
    )
    .unwrap();
    assert_eq!(q8.precision, Precision::Q8);
    let (e16, e8) = (&f16_report.errors, &q8_report.errors);
    eprintln!("16 terms: f16 {e16:?}\n          q8 {e8:?}");
    // The 8-bit rounding of terms 5..16 adds little to their truncation error: 10 % of RMS, and
    // on the maxima (one entry of 30 720, so noisier: 28.6 vs 29.2 codes measured) 5 %.
    assert!(e8.relative_rms_error < 1.1 * e16.relative_rms_error);
    assert!(e8.adaptive_max_code_error < 1.05 * e16.adaptive_max_code_error);
    assert!(e8.fixed_max_code_error < 1.05 * e16.fixed_max_code_error);
    // Per 8-bit term: one byte per value instead of two.
    let per_term = |m: &SkyModel| {
        (m.truncated(&[16]).to_bytes().len() - m.truncated(&[15]).to_bytes().len()) as f64
    };
    let ratio = per_term(&q8) / per_term(&f16);
    assert!((0.45..0.55).contains(&ratio), "{ratio}");
}

#[test]
fn byte_budget_caps_the_terms() {
    let budget = 20_000;
    // The budget is the sky's (the aerial perspective has its own, `AerialSettings::max_bytes`):
    // without one the file is the sky.
    let settings = CompressSettings {
        max_bytes: Some(budget),
        aerial: None,
        column_groups: Some(vec![(0, table().axes.elevation_count)]),
        ..CompressSettings::default()
    };
    let (coded, report) = compress(table(), &settings, &Silent).unwrap();
    assert!(report.capped_by_bytes);
    assert!(coded.to_bytes().len() <= budget);
    // Stored as they are, one more term (of its own factorisation) would not have fit; coded,
    // the same budget holds more terms.
    let plain = CompressSettings {
        codec: skysvd::model::Codec::None,
        ..settings.clone()
    };
    let (m, _) = compress(table(), &plain, &Silent).unwrap();
    assert!(m.to_bytes().len() <= budget);
    assert!(
        coded.terms() > m.terms(),
        "{} vs {}",
        coded.terms(),
        m.terms()
    );
    let (more, _) = compress(
        table(),
        &CompressSettings {
            terms: Some(m.terms() + 1),
            max_bytes: None,
            ..plain
        },
        &Silent,
    )
    .unwrap();
    assert!(more.to_bytes().len() > budget, "{} terms", m.terms());
    // The same with column groups (the unlimited default's; this budget's default is one): the
    // file stays in the budget.
    let grouped = CompressSettings {
        column_groups: Some(skysvd::compress::default_column_groups(
            &table().axes,
            None,
            false,
        )),
        ..settings.clone()
    };
    let (g, report) = compress(table(), &grouped, &Silent).unwrap();
    assert!(g.groups.len() > 1 && report.capped_by_bytes && g.to_bytes().len() <= budget);
    let tiny = CompressSettings {
        max_bytes: Some(100),
        ..settings
    };
    let err = compress(table(), &tiny, &Silent).unwrap_err().to_string();
    assert!(err.contains("100 bytes"), "{err}");
}

#[test]
fn row_weights_lower_the_worst_error() {
    let run = |equalise_rows| {
        let settings = CompressSettings {
            terms: Some(8),
            equalise_rows,
            ..CompressSettings::default()
        };
        compress(table(), &settings, &Silent).unwrap().1.errors
    };
    let (plain, weighted) = (run(false), run(true));
    eprintln!("8 terms: plain {plain:?}\n weighted {weighted:?}");
    let worst =
        |e: &skysvd::eval::TermErrors| e.fixed_max_code_error + 0.5 * e.adaptive_max_code_error;
    assert!(worst(&weighted) < worst(&plain));
}

#[test]
fn lighting_matches_brute_force_on_a_real_sky() {
    // Irradiance and SH of a reconstructed sky (ground half included) against the uniform-grid
    // integrals of bilinear lookups: the texel quadrature's error on this 16 × 16 map.
    let m = model(None, Precision::Q8, Transform::Gamma);
    let mut worst = (0.0f64, 0.0f64);
    for (h, sun_deg, sun_az) in [(0.0, 30.0, 0.4), (3000.0, 2.0, -2.0), (20e3, 60.0, 1.0)] {
        let map = m.sky_map(h, f64::to_radians(sun_deg));
        for n in [
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
            skysvd::convention::direction(sun_az, 0.0),
            skysvd::convention::direction(sun_az + PI, 0.3),
        ] {
            let (fast, slow) = (
                map.irradiance(n, sun_az),
                map.irradiance_reference(n, sun_az, 300),
            );
            for c in 0..3 {
                worst.0 = worst.0.max((fast[c] as f64 / slow[c] as f64 - 1.0).abs());
            }
        }
        let (fast, slow) = (map.sh9(sun_az), map.sh9_reference(sun_az, 300));
        for k in 0..9 {
            for c in 0..3 {
                worst.1 = worst
                    .1
                    .max(((fast[k][c] - slow[k][c]) / slow[0][c]).abs() as f64);
            }
        }
    }
    eprintln!(
        "irradiance worst relative error {:.2e}, SH worst (of L00) {:.2e}",
        worst.0, worst.1
    );
    assert!(worst.0 < 5e-3 && worst.1 < 5e-3, "{worst:?}");
}

#[test]
fn conformance_vectors_survive_the_file_and_catch_a_change() {
    let m = model(None, Precision::Q8, Transform::Gamma);
    let bytes = m.to_bytes();
    let text = skysvd::conformance::vectors(&m, &bytes);
    let loaded = SkyModel::from_bytes("round trip", bytes).unwrap();
    let checked = skysvd::conformance::check(&loaded, &text).unwrap();
    assert!(checked > 5000, "{checked} values");
    // A model with one term fewer is caught.
    let fewer = loaded.truncated(&[loaded.groups[0].terms - 1]);
    assert!(skysvd::conformance::check(&fewer, &text).is_err());
    // So is a damaged record.
    let l98 = text.lines().find(|l| l.starts_with("l98 ")).unwrap();
    let value: f64 = l98[4..].parse().unwrap();
    let damaged = text.replacen(l98, &format!("l98 {}", value * 1.01), 1);
    assert!(skysvd::conformance::check(&loaded, &damaged).is_err());
}

#[test]
fn grouped_errors_match_a_direct_measurement() {
    // The reference: every grid sky reconstructed by the runtime and compared entry by entry
    // with the linear sRGB codes of docs/error.md, the percentile by sorting.
    let t = table();
    let a = t.axes;
    let (m, report) = compress(
        t,
        &CompressSettings {
            terms: Some(6),
            ..CompressSettings::default()
        },
        &Silent,
    )
    .unwrap();
    assert!(m.groups.len() > 1);
    let exposures = skysvd::eval::exposures(t);
    let codes = skysvd::display::SrgbCodes::new();
    let (mut fixed, mut adaptive, mut all, mut relative) = (0f32, 0f32, vec![], 0f64);
    for row in 0..a.rows() {
        let (ai, si) = (row / a.sun_elevation_count, row % a.sun_elevation_count);
        let map = m.sky_map(a.altitude_m(ai), a.sun_elevation_rad(si));
        let (kf, ka) = (exposures.fixed as f32, exposures.adaptive[row] as f32);
        let (mut num, mut den) = (0f64, 0f64);
        for (v, o) in map.values.iter().zip(t.sky_map(ai, si)) {
            fixed = fixed.max((codes.code(kf * o) - codes.code(kf * v)).abs());
            let e = (codes.code(ka * o) - codes.code(ka * v)).abs();
            adaptive = adaptive.max(e);
            all.push(e);
            num += ((o - v) as f64).powi(2);
            den += (*o as f64).powi(2);
        }
        relative += num / den.max(1e-300);
    }
    all.sort_by(f32::total_cmp);
    let p999 = all[(all.len() as f64 * 0.999).ceil() as usize - 1] as f64;
    let rms = (relative / a.rows() as f64).sqrt();
    let e = &report.errors;
    eprintln!("direct: fixed {fixed} adaptive {adaptive} p99.9 {p999} rms {rms:.4e}; curve {e:?}");
    assert!(
        (e.fixed_max_code_error - fixed as f64).abs() < 0.02,
        "{e:?}"
    );
    assert!(
        (e.adaptive_max_code_error - adaptive as f64).abs() < 0.02,
        "{e:?}"
    );
    // The histogram reports the upper edge of the percentile's bin (0.02 codes wide below
    // 25.6 codes, 1 code above).
    let bin = if p999 < skysvd::curve::FINE_LIMIT_CODES {
        0.02
    } else {
        1.0
    };
    assert!(
        (0.0..2.0 * bin).contains(&(e.adaptive_p999_code_error - p999)),
        "{e:?}"
    );
    assert!((e.relative_rms_error / rms - 1.0).abs() < 1e-3, "{e:?}");
    assert_eq!(e.group_terms, vec![6; m.groups.len()]);
}
