//! Column groups (format version 2): a model split into bands of rows reconstructs what the
//! bands' factors say, round-trips through its file, and bad layouts are refused by name.

use skysvd_runtime::axes::TableAxes;
use skysvd_runtime::model::{Codec, FactorGroup, Precision, SkyModel, Transform};
use skysvd_runtime::sun::SunDisc;

fn axes() -> TableAxes {
    TableAxes {
        altitude_count: 3,
        altitude_min_m: 0.0,
        altitude_max_m: 20_000.0,
        sun_elevation_count: 5,
        sun_elevation_min_rad: (-12f64).to_radians(),
        sun_elevation_max_rad: 90f64.to_radians(),
        azimuth_count: 8,
        elevation_count: 8,
        bottom_radius_m: 6_360_000.0,
    }
}

/// A one-group model with smooth synthetic factors.
fn whole(precision: Precision) -> SkyModel {
    let a = axes();
    let (terms, rows, cols) = (5, a.rows(), a.directions() * 3);
    let mut group = FactorGroup::whole_map(
        &a,
        terms,
        (0..rows * terms)
            .map(|i| (1.0 + (i % 7) as f32) / (1 + i % terms) as f32)
            .collect(),
        (0..terms * cols)
            .map(|i| 0.4 + 0.3 * ((i as f32) * 0.61).sin())
            .collect(),
    );
    group.round(precision);
    SkyModel {
        axes: a,
        top_radius_m: 6_420_000.0,
        precision,
        transform: Transform::Gamma,
        atmosphere_name: "test".into(),
        atmosphere_hash: 1,
        conditions: Default::default(),
        condition_grid: Default::default(),
        row_scale: (0..rows).map(|r| 1.0 + r as f32 * 0.1).collect(),
        groups: vec![group],
        column_scale: vec![1.0; cols],
        sun_transmittance: vec![0.5; rows * 3],
        toa_irradiance_rgb: [500.0, 480.0, 450.0],
        sun: SunDisc::default(),
        aerial: None,
        codec: Default::default(),
    }
}

/// `m`'s single group cut into bands (first row, rows, terms): each band keeps the group's
/// s and its first `terms` terms over its rows.
fn regrouped(m: &SkyModel, bands: &[(usize, usize, usize)]) -> SkyModel {
    let g = &m.groups[0];
    let per_row = m.axes.azimuth_count * 3;
    let cols = g.rows * per_row;
    let groups = bands
        .iter()
        .map(|&(first, rows, terms)| {
            let cut = g.truncated(terms);
            let t = (0..terms)
                .flat_map(|k| {
                    cut.t[k * cols + first * per_row..k * cols + (first + rows) * per_row].to_vec()
                })
                .collect();
            FactorGroup {
                first_row: first,
                rows,
                terms,
                s: cut.s,
                t,
                quantisers: cut.quantisers,
            }
        })
        .collect();
    SkyModel {
        groups,
        ..m.clone()
    }
}

#[test]
fn bands_reconstruct_their_rows_and_round_trip() {
    // f32 (never coded), q8 stored as it is (versions 1 and 2) and q8 coded (version 4).
    for (precision, codec) in [
        (Precision::F32, Codec::Deflate),
        (Precision::Q8, Codec::None),
        (Precision::Q8, Codec::Deflate),
    ] {
        let m = SkyModel {
            codec,
            ..whole(precision)
        };
        let bands = [(0, 3, 5), (3, 2, 2), (5, 3, 5)];
        let g = regrouped(&m, &bands);
        let bytes = g.to_bytes();
        let coded = precision == Precision::Q8 && codec == Codec::Deflate;
        let version = |b: &[u8]| u32::from_le_bytes(b[8..12].try_into().unwrap());
        assert_eq!(version(&bytes), if coded { 4 } else { 2 });
        assert_eq!(
            version(&m.to_bytes()),
            if coded { 4 } else { 1 },
            "one group stays version 1 unless coded"
        );
        let back = SkyModel::from_bytes("grouped", bytes).unwrap();
        assert_eq!(back, g);
        assert_eq!(back.terms(), 12);
        assert_eq!(back.terms_label(), "5+2+5");
        // Rows of full bands equal the one-group model's; the 2-term band equals its truncation.
        let short = m.truncated(&[2]);
        let per_row = m.axes.azimuth_count * 3;
        for (h, sun) in [(0.0, 0.1), (7000.0, -0.05), (20_000.0, 1.2)] {
            let (a, b, c) = (
                m.sky_map(h, sun),
                back.sky_map(h, sun),
                short.sky_map(h, sun),
            );
            for (i, v) in b.values.iter().enumerate() {
                let row = i / per_row;
                let want = if (3..5).contains(&row) {
                    c.values[i]
                } else {
                    a.values[i]
                };
                assert!(
                    (v - want).abs() <= 1e-6 * want.abs().max(1e-3),
                    "{precision:?} row {row}: {v} vs {want}"
                );
            }
        }
    }
}

#[test]
fn bad_layouts_are_refused_by_name() {
    let m = whole(Precision::F32);
    let refused = |bands: &[(usize, usize, usize)], needle: &str| {
        let e = SkyModel::from_bytes("bad", regrouped(&m, bands).to_bytes())
            .expect_err("must be refused")
            .to_string();
        assert!(e.contains(needle), "{e} should say {needle}");
    };
    refused(&[(0, 3, 5), (3, 3, 5)], "groups cover rows 0..6");
    refused(&[(0, 3, 5), (4, 4, 5)], "starts at row 4, not at row 3");
    refused(&[(1, 7, 5), (0, 1, 5)], "starts at row 1, not at row 0");
}
