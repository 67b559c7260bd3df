//! Model families (docs/formats.md "Model families"): shards baked under different conditions,
//! gathered and compressed together; the runtime at each baked condition against that shard,
//! between conditions, at and beyond the axes' ends; the file round trip.

use skysvd::aerial::AerialAxes;
use skysvd::atmosphere::AtmosphereConfig;
use skysvd::bake::{bake, BakeSettings};
use skysvd::compress::{compress, compress_family, CompressSettings};
use skysvd::conditions::{apply, Conditions};
use skysvd::family::{gather, Family};
use skysvd::model::SkyModel;
use skysvd::progress::Silent;
use skysvd::sky::SkyEngine;
use skysvd::table::SkyTable;
use std::sync::OnceLock;

fn base() -> AtmosphereConfig {
    let mut c = AtmosphereConfig::preset("earth").unwrap();
    c.sampling.wavelengths_nm = vec![400.0, 450.0, 500.0, 550.0, 600.0, 680.0];
    c.sampling.source_sun_cosines = 16;
    c.sampling.source_view_cosines = 16;
    c
}

fn settings() -> BakeSettings {
    let mut s = BakeSettings::paper(6360e3);
    s.axes.altitude_count = 4;
    s.axes.sun_elevation_count = 10;
    s.axes.azimuth_count = 16;
    s.axes.elevation_count = 16;
    s.aerial = Some(AerialAxes {
        azimuth_count: 8,
        elevation_count: 8,
        distance_count: 4,
    });
    s
}

fn conditions(visibility_km: f64, ground_albedo: f64) -> Conditions {
    Conditions {
        visibility_km: Some(visibility_km),
        ozone_du: None,
        ground_albedo: Some(ground_albedo),
    }
}

fn shard(c: Conditions) -> SkyTable {
    let engine = SkyEngine::new(apply(&c, &base(), "earth").unwrap(), &Silent).unwrap();
    bake(&engine, &settings(), &Silent).unwrap()
}

/// Visibility 15 / 60 km × albedo 0 / 1, given in a shuffled order (15 km, albedo 1 first:
/// the default).
fn shards() -> &'static [SkyTable] {
    static SHARDS: OnceLock<Vec<SkyTable>> = OnceLock::new();
    SHARDS.get_or_init(|| {
        [(15.0, 1.0), (60.0, 0.0), (15.0, 0.0), (60.0, 1.0)]
            .map(|(v, a)| shard(conditions(v, a)))
            .into()
    })
}

fn names(n: usize) -> Vec<String> {
    (0..n).map(|i| format!("t{i}")).collect()
}

fn family() -> Family {
    gather(shards().to_vec(), &names(4)).unwrap()
}

fn compress_settings() -> CompressSettings {
    CompressSettings {
        terms: Some(12),
        ..CompressSettings::default()
    }
}

fn model() -> &'static SkyModel {
    static MODEL: OnceLock<SkyModel> = OnceLock::new();
    MODEL.get_or_init(|| {
        compress_family(&family(), &compress_settings(), &Silent)
            .unwrap()
            .0
    })
}

/// RMS of (model − table) / RMS(table) over a table's grid rows, at the model's conditions.
fn relative_rms(model: &SkyModel, table: &SkyTable) -> f64 {
    let a = &table.axes;
    let (mut err, mut sum) = (0.0, 0.0);
    for ai in 0..a.altitude_count {
        for si in 0..a.sun_elevation_count {
            let map = model.sky_map(a.altitude_m(ai), a.sun_elevation_rad(si));
            for (m, t) in map.values.iter().zip(table.sky_map(ai, si)) {
                err += ((m - t) as f64).powi(2);
                sum += (*t as f64).powi(2);
            }
        }
    }
    (err / sum).sqrt()
}

#[test]
fn shards_gather_into_a_grid_or_say_why_not() {
    let f = family();
    let g = &f.grid;
    assert_eq!(g.axes.len(), 2);
    assert_eq!(
        (g.axes[0].name(), g.axes[1].name()),
        ("visibility_km", "ground_albedo")
    );
    assert_eq!(g.axes[1].values, vec![0.0, 1.0]);
    assert!((g.axes[0].values[0] - 15.0).abs() < 1e-9);
    // Grid order: visibility slowest; the defaults are the first table's.
    let c = skysvd::conditions::measure(&f.shards[1].atmosphere().unwrap());
    assert!((c.visibility_km.unwrap() - 15.0).abs() < 1e-9 && c.ground_albedo == Some(1.0));
    assert_eq!(f.defaults.ground_albedo, Some(1.0));
    let s = shards();
    let rayleigh = {
        let engine =
            SkyEngine::new(AtmosphereConfig::preset("rayleigh").unwrap(), &Silent).unwrap();
        let mut st = settings();
        st.aerial = s[0].aerial.as_ref().map(|a| a.axes);
        bake(&engine, &st, &Silent).unwrap()
    };
    let mut other_axes = s[3].clone();
    other_axes.axes.altitude_max_m = 10e3;
    for (tables, why) in [
        (vec![s[0].clone()], "at least two tables"),
        (s[..3].to_vec(), "no table for visibility 60"),
        (vec![s[0].clone(), s[0].clone()], "nothing to interpolate"),
        (
            vec![s[0].clone(), s[1].clone(), s[2].clone(), s[2].clone()],
            "t2 and t3 have the same conditions",
        ),
        (
            vec![s[0].clone(), rayleigh],
            "t1 is not t0's atmosphere under other conditions",
        ),
        (vec![s[0].clone(), other_axes], "differ in axes"),
    ] {
        let n = tables.len();
        let e = match gather(tables, &names(n)) {
            Ok(_) => panic!("{why}: gathered"),
            Err(e) => e.to_string(),
        };
        assert!(e.contains(why), "{why}: {e}");
    }
}

#[test]
fn a_family_shows_each_shard_and_blends_between() {
    let m = model();
    let f = family();
    assert_eq!(m.condition_grid, f.grid);
    // At each baked condition, the family against that shard: as close as the shard's own
    // model of as many terms (one basis serves all four; rows of the wrong condition would be
    // off by tens of percent).
    for table in shards() {
        let c = skysvd::conditions::measure(&table.atmosphere().unwrap());
        let mut at = m.clone();
        at.set_conditions(&c).unwrap();
        let own = compress(table, &compress_settings(), &Silent).unwrap().0;
        let (family_error, own_error) = (relative_rms(&at, table), relative_rms(&own, table));
        eprintln!(
            "{}: family {family_error:.2e}, own model {own_error:.2e}",
            c.describe()
        );
        assert!(
            family_error < 3.0 * own_error + 2e-3,
            "{family_error} vs {own_error}"
        );
        // The transmittance of a shard is its own grid, exactly.
        let (v, w) = (
            at.aerial_volume(1500.0, 0.2).unwrap(),
            own.aerial_volume(1500.0, 0.2).unwrap(),
        );
        assert_eq!(v.transmittance.depth, w.transmittance.depth);
    }
    // Between: albedo 0.5 lies between 0 and 1 everywhere (radiance grows with albedo), and
    // the haze makes the aerial transmittance fall as the visibility falls.
    let at = |v: f64, a: f64| {
        let mut x = m.clone();
        x.set_conditions(&conditions(v, a)).unwrap();
        x
    };
    let (dark, mid, bright) = (at(30.0, 0.0), at(30.0, 0.5), at(30.0, 1.0));
    for (h, sun) in [(0.0, 0.5), (5000.0, 0.05), (300.0, 1.2)] {
        let maps = [&dark, &mid, &bright].map(|x| x.sky_map(h, sun).values);
        for (i, ((d, m), b)) in maps[0].iter().zip(&maps[1]).zip(&maps[2]).enumerate() {
            let (lo, hi) = (d.min(*b), d.max(*b));
            assert!(*m >= lo - 1e-6 && *m <= hi + 1e-6, "{i}");
        }
        assert!(maps[2].iter().sum::<f32>() > maps[0].iter().sum::<f32>());
    }
    let t = |v: f64| {
        at(v, 0.0)
            .aerial_perspective(0.0, 0.3, 1.0, 0.02, 20e3)
            .unwrap()
            .transmittance
    };
    let (hazy, between, clear) = (t(15.0), t(30.0), t(60.0));
    for c in 0..3 {
        assert!(
            hazy[c] < between[c] && between[c] < clear[c],
            "{hazy:?} {between:?} {clear:?}"
        );
    }
    // Between, the optical depths blend in 1/V, in which the aerosol's share is linear: they
    // match a shard baked at 30 km (in ln V, halfway instead of 2/3 of the way, they would not).
    let baked = compress(&shard(conditions(30.0, 0.0)), &compress_settings(), &Silent)
        .unwrap()
        .0;
    let (v, w) = (
        at(30.0, 0.0).aerial_volume(800.0, 0.3).unwrap(),
        baked.aerial_volume(800.0, 0.3).unwrap(),
    );
    // In units of the transmittance tolerance max(1 % T, 0.002) (docs/aerial-perspective.md).
    let tolerance = |a: &[f32], b: &[f32]| {
        a.iter()
            .zip(b)
            .map(|(a, b)| {
                let (ta, tb) = ((-a).exp(), (-b).exp());
                (ta - tb).abs() / (0.01 * tb).max(0.002)
            })
            .fold(0f32, f32::max)
    };
    let worst = tolerance(&v.transmittance.depth, &w.transmittance.depth);
    // The same halfway in ln V, from the two shards' own grids.
    let own = |x: f64| {
        let m = compress(&shard(conditions(x, 0.0)), &compress_settings(), &Silent).unwrap();
        m.0.aerial_volume(800.0, 0.3).unwrap().transmittance.depth
    };
    let (d15, d60) = (own(15.0), own(60.0));
    let halfway: Vec<f32> = d15.iter().zip(&d60).map(|(a, b)| 0.5 * (a + b)).collect();
    let ln_v = tolerance(&halfway, &w.transmittance.depth);
    eprintln!("transmittance between visibilities vs a shard baked there, in tolerances: 1/V {worst:.3}, ln V {ln_v:.3}");
    assert!(worst < 1.0 && ln_v > 1.0, "1/V {worst}, ln V {ln_v}");
    // Beyond the axes and NaN: clamped to the ends, never NaN.
    let far = at(1e4, 7.0);
    assert_eq!(far.conditions, {
        let mut c = far.conditions;
        c.visibility_km = Some(f.grid.axes[0].values[1]);
        c.ground_albedo = Some(1.0);
        c
    });
    let mut nan = m.clone();
    nan.set_conditions(&conditions(f64::NAN, f64::NAN)).unwrap();
    assert_eq!(nan.conditions, m.conditions);
    assert!(nan.sky_map(100.0, 0.1).values.iter().all(|v| v.is_finite()));
    // A condition the family does not vary must be its own.
    let mut ozone = m.clone();
    let e = ozone
        .set_conditions(&Conditions {
            ozone_du: Some(200.0),
            ..Default::default()
        })
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("a family varying only visibility_km, ground_albedo"),
        "{e}"
    );
}

#[test]
fn a_family_file_round_trips() {
    // Coded (version 4) and stored as it is (version 3: what older readers read).
    for (codec, version) in [
        (skysvd::model::Codec::Deflate, 4),
        (skysvd::model::Codec::None, 3),
    ] {
        let mut m = model().clone();
        m.codec = codec;
        let bytes = m.to_bytes();
        assert_eq!(
            u32::from_le_bytes(bytes[8..12].try_into().unwrap()),
            version
        );
        let back = SkyModel::from_bytes("family", bytes).unwrap();
        assert_eq!(back.condition_grid, m.condition_grid);
        assert_eq!(back.conditions, m.conditions);
        assert_eq!(
            back.sky_map(700.0, 0.3).values,
            m.sky_map(700.0, 0.3).values
        );
        assert_eq!(back.row_scale, m.row_scale);
        assert_eq!(back.codec, codec);
    }
}
