//! The compressed aerial perspective (docs/aerial-perspective.md): the model's runtime lookups
//! against its table at the grid and against the reference path between grid samples, and the
//! limits that hold exactly; the transmittance grid against the reference at its nodes, and
//! damaged transmittance data refused. Small grids: `cargo test --release -p skysvd --test aerial`.

use skysvd::aerial::{AerialAxes, RowGeometry, TransmittanceAxes};
use skysvd::aerial_compress::transmittance_grid;
use skysvd::bake::{bake, BakeSettings};
use skysvd::compress::{compress, CompressSettings};
use skysvd::model::{Precision, SkyModel};
use skysvd::progress::Silent;
use skysvd::scattering::Scratch;
use skysvd::sky::View;
use skysvd::table::SkyTable;
use std::sync::OnceLock;

mod common;
use common::engine;

fn table() -> &'static SkyTable {
    static TABLE: OnceLock<SkyTable> = OnceLock::new();
    TABLE.get_or_init(|| {
        let mut s = BakeSettings::paper(6360e3);
        s.axes.altitude_count = 4;
        s.axes.sun_elevation_count = 8;
        s.axes.sun_elevation_min_rad = (-6.0f64).to_radians();
        s.axes.azimuth_count = 16;
        s.axes.elevation_count = 16;
        s.aerial = Some(AerialAxes {
            azimuth_count: 8,
            elevation_count: 16,
            distance_count: 9,
        });
        bake(engine(), &s, &Silent).unwrap()
    })
}

/// Every term in f32: the lookups' own error, without the truncation's.
fn exact_model() -> &'static SkyModel {
    static MODEL: OnceLock<SkyModel> = OnceLock::new();
    MODEL.get_or_init(|| {
        let settings = CompressSettings {
            precision: Precision::F32,
            max_bytes: None,
            terms: Some(32),
            aerial: Some(skysvd::aerial_compress::AerialSettings {
                terms: Some(32),
                ..Default::default()
            }),
            ..CompressSettings::default()
        };
        compress(table(), &settings, &Silent).unwrap().0
    })
}

#[test]
fn the_volume_reproduces_the_table_at_its_nodes() {
    let (t, m) = (table(), exact_model());
    let ap = t.aerial.as_ref().unwrap();
    let x = ap.axes;
    let a = &t.axes;
    let dirs = x.directions(a);
    let mut worst = 0f32;
    for ai in 0..a.altitude_count {
        for si in 0..a.sun_elevation_count {
            let h = a.altitude_m(ai);
            let v = m.aerial_volume(h, a.sun_elevation_rad(si)).unwrap();
            let row = ai * a.sun_elevation_count + si;
            for j in 0..x.elevation_count {
                for i in 0..x.azimuth_count {
                    let el = dirs.elevation_rad(j, h);
                    for q in 1..x.distance_count {
                        let d = v.row_length_m[j] * x.node_fraction(q) * (1.0 - 1e-9);
                        if d <= 0.0 {
                            continue;
                        }
                        let (f, _) = v.segment(dirs.azimuth_rad(i), el, d);
                        let at = row * x.columns()
                            + ((j * x.azimuth_count + i) * x.stored_nodes() + q - 1) * 3;
                        for (c, (got, want)) in f.iter().zip(&ap.fraction[at..at + 3]).enumerate() {
                            let e = (got - want).abs();
                            assert!(
                                e < 2e-3,
                                "h {h} sun {si} row {j} col {i} node {q} ch {c}: {got} vs {want}"
                            );
                            worst = worst.max(e);
                        }
                    }
                }
            }
        }
    }
    eprintln!("worst fraction error at the nodes: {worst:e}");
}

#[test]
fn segments_match_the_reference_between_grid_samples() {
    let m = exact_model();
    let e = engine();
    let mut scratch = Scratch::default();
    let (mut worst, mut worst_t) = ((0f64, String::new()), (0f64, String::new()));
    for (h, sun) in [(700.0, 0.3), (3000.0, 0.05), (9000.0, 1.0)] {
        let map = m.sky_map(h, sun);
        let v = m.aerial_volume(h, sun).unwrap();
        let scale = map.values.iter().fold(0f32, |a, b| a.max(*b)) as f64;
        for (az, el) in [(0.2, 0.1), (2.0, -0.05), (1.0, 0.6), (3.0, -0.6)] {
            for d in [300.0, 3e3, 30e3, 200e3] {
                let view = View {
                    altitude_m: h,
                    sun_elevation_rad: sun,
                    view_azimuth_rad: az,
                    view_elevation_rad: el,
                };
                let (spectrum, transmittance) = e.spectral_segment(&view, d, &mut scratch).unwrap();
                let want = e.colour(&spectrum).linear_srgb;
                let t_want = e.rgb_transmittance(&transmittance);
                let got = v.aerial_perspective(&map, az, el, d);
                for c in 0..3 {
                    let err = (got.inscatter[c] as f64 - want[c]).abs() / scale;
                    if err > worst.0 {
                        worst = (err, format!("h {h} sun {sun} az {az} el {el} d {d} ch {c}: {} vs {} (T {} vs {})", got.inscatter[c], want[c], got.transmittance[c], t_want[c]));
                    }
                    // Issue #11's transmittance target against the reference clamped to [0, 1].
                    let t_ref = t_want[c].clamp(0.0, 1.0);
                    let ratio =
                        (got.transmittance[c] as f64 - t_ref).abs() / (0.01 * t_ref).max(0.002);
                    if ratio > worst_t.0 {
                        worst_t = (
                            ratio,
                            format!(
                                "h {h} el {el} d {d} ch {c}: {} vs {}",
                                got.transmittance[c], t_want[c]
                            ),
                        );
                    }
                }
            }
        }
    }
    eprintln!(
        "worst in-scatter error / sky max: {:.4} at {}",
        worst.0, worst.1
    );
    // This coarse grid (8 × 16 directions × 9 distances, 4 × 8 rows) measures 6 % of the sky's
    // largest channel (3 km, sun 3°, 200 km just above the horizon); per-channel linear-sRGB
    // fractions measured 37 % here. The default grid's figures: `skysvd eval`.
    assert!(worst.0 < 0.08, "{}", worst.1);
    eprintln!(
        "worst transmittance |dT| / max(1 % T, 0.002): {:.3} at {}",
        worst_t.0, worst_t.1
    );
    assert!(worst_t.0 <= 1.0, "{}", worst_t.1);
}

#[test]
fn the_transmittance_grid_matches_the_reference_at_its_nodes() {
    // clamp(A exp(−τ_xyz), 0, 1) of an f32 grid against the reference segment's linear-sRGB
    // transmittance (clamped) at every node: the same columns, the same rule, A exact.
    let (e, t) = (engine(), table());
    let m = &e.medium;
    let axes = TransmittanceAxes {
        altitude_count: 3,
        row_count: 16,
        distance_count: 6,
    };
    let grid = transmittance_grid(m, &t.axes, axes, Precision::F32);
    grid.check().unwrap();
    let altitudes = axes.altitudes(&t.axes);
    let mut scratch = Scratch::default();
    let mut worst = (0f64, String::new());
    for ai in 0..axes.altitude_count {
        let h = altitudes.altitude_m(ai);
        let g = RowGeometry::new(m.bottom_radius_m, m.top_radius_m, h);
        for j in 0..axes.row_count {
            let mu = axes.row_mu(j, &g);
            let (length, _) =
                skysvd::geometry::view_ray_length_m(m.bottom_radius_m, m.top_radius_m, g.r, mu);
            for q in 1..axes.distance_count {
                let d = axes.node_fraction(axes.meets_ground(j), q) * length;
                let view = View {
                    altitude_m: h,
                    sun_elevation_rad: 0.3,
                    view_azimuth_rad: 0.0,
                    view_elevation_rad: mu.asin(),
                };
                let (_, spectral) = e.spectral_segment(&view, d, &mut scratch).unwrap();
                let want = e.rgb_transmittance(&spectral);
                let at = ((ai * axes.row_count + j) * axes.stored_nodes() + q - 1) * 3;
                let t_xyz: Vec<f64> = (0..3)
                    .map(|k| (-(grid.depth[at + k] as f64)).exp())
                    .collect();
                for (c, (row, want)) in grid.xyz_to_rgb.iter().zip(want).enumerate() {
                    let got: f64 = (0..3).map(|k| row[k] * t_xyz[k]).sum();
                    let err = (got.clamp(0.0, 1.0) - want.clamp(0.0, 1.0)).abs();
                    if err > worst.0 {
                        worst = (
                            err,
                            format!("h {h} row {j} node {q} ({d:.0} m) ch {c}: {got} vs {want}"),
                        );
                    }
                }
            }
        }
    }
    eprintln!(
        "transmittance grid vs reference at its nodes: worst {:.2e} ({})",
        worst.0, worst.1
    );
    assert!(worst.0 <= 1e-4, "{}", worst.1);
}

#[test]
fn damaged_transmittance_data_is_refused() {
    let good = exact_model();
    let refused = |damage: &dyn Fn(&mut SkyModel), needle: &str| {
        let mut bad = good.clone();
        damage(&mut bad);
        let e = match SkyModel::from_bytes("m", bad.to_bytes()) {
            Ok(_) => panic!("damage naming {needle} was read"),
            Err(e) => e.to_string(),
        };
        assert!(e.contains(needle), "'{e}' should name {needle}");
    };
    fn tr(m: &mut SkyModel) -> &mut skysvd::aerial::TransmittanceModel {
        &mut m.aerial.as_mut().unwrap().transmittance
    }
    refused(&|m| tr(m).depth[5] = -0.5, "aerial_transmittance_depth");
    refused(&|m| tr(m).depth[5] = f32::NAN, "aerial_transmittance_depth");
    refused(&|m| tr(m).depth[5] = 60.0, "aerial_transmittance_depth");
    refused(&|m| tr(m).xyz_to_rgb[0][1] += 0.1, "sums to");
    refused(&|m| tr(m).axes.row_count = 31, "even");
    let back = SkyModel::from_bytes("m", good.to_bytes()).unwrap();
    assert!(&back == good, "round trip");
}

#[test]
fn the_aerial_budget_holds_coded_and_stored_as_it_is() {
    // The file's own growth from the aerial perspective stays within the budget, and the
    // report's bytes are the blocks' (the blocks' header entries, a few hundred bytes, aside);
    // coded, the same budget holds more terms.
    let budget = 200_000;
    let compressed = |codec: skysvd::model::Codec, aerial: bool| {
        let settings = CompressSettings {
            terms: Some(8),
            codec,
            aerial: aerial.then(|| skysvd::aerial_compress::AerialSettings {
                max_bytes: budget,
                ..Default::default()
            }),
            ..CompressSettings::default()
        };
        compress(table(), &settings, &Silent).unwrap()
    };
    let mut terms = vec![];
    for codec in [skysvd::model::Codec::None, skysvd::model::Codec::Deflate] {
        let (m, report) = compressed(codec, true);
        let (sky, _) = compressed(codec, false);
        let r = report.aerial.unwrap();
        let growth = m.to_bytes().len() - sky.to_bytes().len();
        assert!(r.bytes <= budget, "{codec:?}: {} bytes", r.bytes);
        assert!(growth <= budget, "{codec:?}: the file grew by {growth}");
        assert!(
            growth.abs_diff(r.bytes) < 1000,
            "{codec:?}: {growth} vs {}",
            r.bytes
        );
        let a = m.aerial.as_ref().unwrap();
        assert_eq!(
            r.bytes,
            skysvd::aerial_compress::aerial_bytes(
                a,
                &m.axes,
                &m.condition_grid,
                m.precision,
                m.codec
            )
        );
        terms.push(r.terms);
    }
    assert!(
        terms[1] > terms[0],
        "coded {} vs stored {} terms",
        terms[1],
        terms[0]
    );
}
