//! The aerial perspective's bake (docs/aerial-perspective.md) against the reference path
//! (`SkyEngine::spectral_segment`) at its grid nodes, its limits, and its table file.
//! Small grids: `cargo test --release -p skysvd --test aerial_bake`.
// Per-channel loops index several arrays in lockstep.
#![allow(clippy::needless_range_loop)]

use skysvd::aerial::AerialAxes;
use skysvd::bake::{bake, BakeSettings};
use skysvd::geometry::view_ray_length_m;
use skysvd::progress::Silent;
use skysvd::scattering::Scratch;
use skysvd::sky::{SkyEngine, View};
use skysvd::spectrum::xyz_to_linear_srgb;
use skysvd::table::{ChannelSet, SkyTable};
use std::sync::OnceLock;

mod common;
use common::engine;

/// 3 altitudes × 6 sun elevations from −6° (civil twilight) to 90°, a 16 × 16 sky map and a
/// 8 × 16 × 9 aerial perspective.
fn settings() -> BakeSettings {
    let mut s = BakeSettings::paper(6360e3);
    s.axes.altitude_count = 3;
    s.axes.sun_elevation_count = 6;
    s.axes.sun_elevation_min_rad = (-6.0f64).to_radians();
    s.axes.azimuth_count = 16;
    s.axes.elevation_count = 16;
    s.aerial = Some(AerialAxes {
        azimuth_count: 8,
        elevation_count: 16,
        distance_count: 9,
    });
    s
}

fn table() -> &'static SkyTable {
    static TABLE: OnceLock<SkyTable> = OnceLock::new();
    TABLE.get_or_init(|| bake(engine(), &settings(), &Silent).unwrap())
}

/// The view of aerial direction (row, column) at a table row.
fn view(t: &SkyTable, altitude: usize, sun: usize, row: usize, column: usize) -> View {
    let d = t.aerial.as_ref().unwrap().axes.directions(&t.axes);
    let h = d.altitude_m(altitude);
    View {
        altitude_m: h,
        sun_elevation_rad: d.sun_elevation_rad(sun),
        view_azimuth_rad: d.azimuth_rad(column),
        view_elevation_rad: d.elevation_rad(row, h),
    }
}

/// Length of the view ray, m, and whether it ends on the ground.
fn ray_length(e: &SkyEngine, v: &View) -> (f64, bool) {
    let m = &e.medium;
    view_ray_length_m(
        m.bottom_radius_m,
        m.top_radius_m,
        m.bottom_radius_m + v.altitude_m,
        v.view_elevation_rad.sin(),
    )
}

/// One error measure's worst value (in units of 1 % of its scale) and where it occurred.
#[derive(Default)]
struct Worst {
    ratio: f64,
    at: String,
}

impl Worst {
    fn add(&mut self, ratio: f64, at: impl FnOnce() -> String) {
        if ratio > self.ratio {
            self.ratio = ratio;
            self.at = at();
        }
    }
}

/// Errors of the fractions f_c(q) (per CIE XYZ channel c) over `suns` × `rows` × `columns` ×
/// `nodes` of every altitude, against L (the reference sky radiance) and L_in (the reference
/// segment's in-scatter), in units of 1 % of a scale:
/// - `[0]` |f_c L_c − L_in,c| in XYZ, scale the channel's L_c (at least 1e-3 of the
///   direction's largest channel);
/// - `[1]` the linear-sRGB in-scatter the runtime makes, M · (f ⊙ L_xyz), against L_in's,
///   scale the direction's largest linear-sRGB channel.
///
/// A ground ray's last node is cut 1 mm short: the fraction's segment stops before the
/// ground (whose reflection is in L only). Returns the worst of each and the values compared.
fn fraction_errors(
    t: &SkyTable,
    suns: &[usize],
    rows: &[usize],
    columns: &[usize],
    nodes: &[usize],
) -> ([Worst; 2], usize) {
    let e = engine();
    let aerial = t.aerial.as_ref().unwrap();
    let x = aerial.axes;
    let mut scratch = Scratch::default();
    let mut worst: [Worst; 2] = Default::default();
    let mut n = 0;
    for ai in 0..t.axes.altitude_count {
        for &si in suns {
            for &row in rows {
                for &col in columns {
                    let v = view(t, ai, si, row, col);
                    let sky = e.colour(&e.spectral_radiance(&v, &mut scratch).unwrap());
                    let largest = sky.xyz.iter().fold(0.0f64, |m, c| m.max(*c));
                    let largest_rgb = sky.linear_srgb.iter().fold(0.0f64, |m, c| m.max(*c));
                    let (length, ground) = ray_length(e, &v);
                    // The nodes lie along the ray's air part (from above the atmosphere, after
                    // the vacuum before it).
                    let air = skysvd::geometry::air_length_m(
                        e.medium.bottom_radius_m,
                        e.medium.top_radius_m,
                        e.medium.bottom_radius_m + v.altitude_m,
                        v.view_elevation_rad.sin(),
                    );
                    for &q in nodes {
                        let mut d = (length - air) + air * x.node_fraction(q);
                        if ground && q == x.distance_count - 1 {
                            d -= 1e-3;
                        }
                        // Looking down from the ground itself there is no air to see.
                        let reference = if d > 0.0 {
                            let (inscatter, _) = e.spectral_segment(&v, d, &mut scratch).unwrap();
                            e.colour(&inscatter)
                        } else {
                            e.colour(&vec![0.0; e.medium.wavelength_count()])
                        };
                        let at = aerial.fraction_index(&t.axes, ai, si, row, col, q);
                        let f: [f64; 3] = std::array::from_fn(|c| aerial.fraction[at + c] as f64);
                        let rebuilt =
                            xyz_to_linear_srgb(std::array::from_fn(|c| f[c] * sky.xyz[c]));
                        let describe = |c: usize| {
                            move || {
                                format!(
                                    "alt {} m sun {:.2}° az {:.1}° el {:.2}° node {q} ({d:.0} m) ch {c}: f {f:.5?}, xyz in-scatter {:.4?} vs reference {:.4?}, rgb {rebuilt:.4?} vs {:.4?}",
                                    v.altitude_m,
                                    v.sun_elevation_rad.to_degrees(),
                                    v.view_azimuth_rad.to_degrees(),
                                    v.view_elevation_rad.to_degrees(),
                                    std::array::from_fn::<f64, 3, _>(|c| f[c] * sky.xyz[c]),
                                    reference.xyz,
                                    reference.linear_srgb,
                                )
                            }
                        };
                        for c in 0..3 {
                            let scale = 0.01 * sky.xyz[c].max(1e-3 * largest) + 1e-30;
                            let error = (f[c] * sky.xyz[c] - reference.xyz[c]).abs();
                            worst[0].add(error / scale, describe(c));
                            let error = (rebuilt[c] - reference.linear_srgb[c]).abs();
                            worst[1].add(error / (0.01 * largest_rgb + 1e-30), describe(c));
                            n += 1;
                        }
                    }
                }
            }
        }
    }
    (worst, n)
}

#[test]
fn fractions_match_the_reference_segments() {
    // At the suns and columns where orders ≥ 2 are integrated (every second one and the last;
    // the others are interpolated, measured on the default grid by
    // `default_grid_fractions_match_the_reference`), every third row (below the horizon,
    // grazing, above), toward the sun, sideways and away from it, near and far nodes: within
    // 1 % of each XYZ channel's radiance, and of the largest channel in linear sRGB.
    let t = table();
    let x = t.aerial.as_ref().unwrap().axes;
    let rows: Vec<usize> = (0..x.elevation_count).step_by(3).collect();
    let columns = [0, x.azimuth_count / 2, x.azimuth_count - 1];
    let nodes = [1, 2, 4, x.distance_count - 1];
    let ([xyz, rgb], n) = fraction_errors(t, &[0, 2, 4, 5], &rows, &columns, &nodes);
    eprintln!(
        "aerial fraction vs reference: {n} values, worst {:.3} of 1 % of the XYZ channel ({}); linear sRGB: {:.3} of 1 % of the largest channel ({})",
        xyz.ratio, xyz.at, rgb.ratio, rgb.at
    );
    assert!(xyz.ratio <= 1.0, "{}", xyz.at);
    assert!(rgb.ratio <= 1.0, "{}", rgb.at);
}

#[test]
fn default_grid_fractions_match_the_reference() {
    // The default 128 sun elevations (twilight every 0.44°) and aerial grid, 3 altitudes,
    // every fourth row and third column, within 1 % as above.
    let mut s = settings();
    let paper = BakeSettings::paper(6360e3);
    s.axes.sun_elevation_count = paper.axes.sun_elevation_count;
    s.axes.sun_elevation_min_rad = paper.axes.sun_elevation_min_rad;
    s.aerial = paper.aerial;
    let t = bake(engine(), &s, &Silent).unwrap();
    let x = t.aerial.as_ref().unwrap().axes;
    let suns: Vec<usize> = (0..s.axes.sun_elevation_count).collect();
    let rows: Vec<usize> = (0..x.elevation_count).step_by(4).collect();
    let columns: Vec<usize> = (0..x.azimuth_count).step_by(3).collect();
    let nodes = [2, 8, x.distance_count - 1];
    let (worst, n) = fraction_errors(&t, &suns, &rows, &columns, &nodes);
    for (w, what) in worst
        .iter()
        .zip(["of the XYZ channel", "linear sRGB, of the largest channel"])
    {
        eprintln!(
            "default grid, {n} values: worst {:.3} of 1 % {what} ({})",
            w.ratio, w.at
        );
    }
    assert!(worst[0].ratio <= 1.0, "{}", worst[0].at);
    assert!(worst[1].ratio <= 1.0, "{}", worst[1].at);
}

#[test]
fn a_bake_above_the_atmosphere_matches_the_reference() {
    // Altitudes 0, 25 and 100 km (the top is at 60 km): from 100 km every ray crosses vacuum
    // before it enters the air, or sees space. The sky map's entries within 1 % of the
    // reference (or 1e-4 of the table's largest), the fractions as above.
    let mut s = settings();
    s.axes.altitude_max_m = 100e3;
    s.axes.azimuth_count = BakeSettings::paper(6360e3).axes.azimuth_count;
    let t = bake(engine(), &s, &Silent).unwrap();
    let e = engine();
    let a = t.axes;
    let largest = t.radiance.iter().fold(0.0f32, |m, v| m.max(v.abs())) as f64;
    let mut scratch = Scratch::default();
    let mut sky = Worst::default();
    for si in 0..a.sun_elevation_count {
        for row in 0..a.elevation_count {
            for col in (si % 3..a.azimuth_count).step_by(3) {
                let h = a.altitude_m(a.altitude_count - 1);
                let v = View {
                    altitude_m: h,
                    sun_elevation_rad: a.sun_elevation_rad(si),
                    view_azimuth_rad: a.azimuth_rad(col),
                    view_elevation_rad: a.elevation_rad(row, h),
                };
                let reference = e
                    .colour(&e.spectral_radiance(&v, &mut scratch).unwrap())
                    .linear_srgb;
                let at = t.index(a.altitude_count - 1, si, row, col);
                for c in 0..3 {
                    let got = t.radiance[at + c] as f64;
                    let allowed = (0.01 * reference[c].abs()).max(1e-4 * largest);
                    sky.add((got - reference[c]).abs() / allowed, || {
                        format!("{v:?} ch {c}: {got} vs {}", reference[c])
                    });
                }
            }
        }
    }
    assert!(sky.ratio <= 1.0, "sky from 100 km: {}", sky.at);
    // Between the texels: above the top's tangent the map is exactly the reference's black
    // space (its bilinear interpolant alone would carry the limb's light up into it), below
    // it the limb.
    let h = a.altitude_m(a.altitude_count - 1);
    let space =
        skysvd::geometry::space_elevation_rad(e.medium.bottom_radius_m, e.medium.top_radius_m, h);
    let map = t.sky_map_at(h, 10f64.to_radians());
    for az in [0.0f64, 1.0, 3.0] {
        assert_eq!(map.radiance(az, space + 1e-4), [0.0; 3]);
        assert_eq!(map.radiance(az, 0.5), [0.0; 3]);
        assert!(map.radiance(az, space - 0.02)[2] > 0.0);
    }
    let x = t.aerial.as_ref().unwrap().axes;
    let rows: Vec<usize> = (0..x.elevation_count).step_by(2).collect();
    let columns = [0, x.azimuth_count / 2, x.azimuth_count - 1];
    let nodes = [1, 3, 5, x.distance_count - 1];
    let ([xyz, rgb], n) = fraction_errors(&t, &[0, 2, 4, 5], &rows, &columns, &nodes);
    eprintln!(
        "from 0-100 km: sky worst {:.3} of the tolerance; fractions ({n} values) {:.3} / {:.3} of 1 %",
        sky.ratio, xyz.ratio, rgb.ratio
    );
    assert!(xyz.ratio <= 1.0, "{}", xyz.at);
    assert!(rgb.ratio <= 1.0, "{}", rgb.at);
}

#[test]
fn fractions_keep_their_limits() {
    // In [0, 1] and non-decreasing along the nodes (node 0, not stored, is 0); a sky ray's
    // last node exactly 1, the nadir's well below 1 (a grazing ground ray's rounds to 1: its
    // ground is seen through hundreds of km of air). (The transmittance is not baked: its grid
    // is tested in tests/aerial.rs.)
    let t = table();
    let aerial = t.aerial.as_ref().unwrap();
    let x = aerial.axes;
    let a = t.axes;
    let last = x.distance_count - 1;
    for ai in 0..a.altitude_count {
        for si in 0..a.sun_elevation_count {
            for row in 0..x.elevation_count {
                for col in 0..x.azimuth_count {
                    for c in 0..3 {
                        let f =
                            |q| aerial.fraction[aerial.fraction_index(&a, ai, si, row, col, q) + c];
                        let mut previous = 0.0;
                        for q in 1..=last {
                            assert!((previous..=1.0).contains(&f(q)), "node {q}: {}", f(q));
                            previous = f(q);
                        }
                        if row == 0 {
                            // Looking straight down the ground's reflection is a large part.
                            assert!(f(last) < 0.95, "nadir: {}", f(last));
                        } else if !x.meets_ground(row) {
                            assert_eq!(f(last), 1.0, "sky row {row}");
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn the_sky_is_the_same_with_or_without_the_aerial_perspective() {
    let mut s = settings();
    s.aerial = None;
    let sky_only = bake(engine(), &s, &Silent).unwrap();
    assert!(sky_only.aerial.is_none());
    assert_eq!(sky_only.radiance, table().radiance);
    s.channels = ChannelSet::Xyz;
    s.aerial = settings().aerial;
    assert!(
        bake(engine(), &s, &Silent).unwrap().aerial.is_none(),
        "rgb only"
    );
}

#[test]
fn aerial_tables_round_trip_and_refuse_damage() {
    let t = table();
    let bytes = t.to_bytes();
    assert_eq!(&SkyTable::from_bytes("t", bytes).unwrap(), t);
    let mut sky_only = t.clone();
    sky_only.aerial = None;
    let back = SkyTable::from_bytes("t", sky_only.to_bytes()).unwrap();
    assert!(back.aerial.is_none());
    let refused = |damage: &dyn Fn(&mut SkyTable), needle: &str| {
        let mut bad = t.clone();
        damage(&mut bad);
        let e = SkyTable::from_bytes("t", bad.to_bytes())
            .unwrap_err()
            .to_string();
        assert!(e.contains(needle), "'{e}' should name {needle}");
        let e = bad.check_writable().unwrap_err().to_string();
        assert!(e.contains(needle), "'{e}' should name {needle}");
    };
    fn aerial(t: &mut SkyTable) -> &mut skysvd::table::AerialTable {
        t.aerial.as_mut().unwrap()
    }
    refused(&|t| aerial(t).fraction[7] = 1.5, "aerial_fraction");
    refused(&|t| aerial(t).fraction[7] = f32::NAN, "aerial_fraction");
    refused(&|t| aerial(t).axes.elevation_count = 15, "elevation count");
    refused(
        &|t| aerial(t).fraction.pop().map(|_| ()).unwrap(),
        "aerial_fraction",
    );
}
