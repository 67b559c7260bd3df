//! Property tests: every public answer of the runtime is finite for any input — random
//! altitudes, sun elevations, bearings, directions, normals and exposures, with the extremes
//! (0, ±1e308, ±infinity, NaN, subnormals) mixed in — for an ordinary model and for one at the
//! edge of what the reader accepts (factors and scales near the reconstruction bound).
//!
//! Deterministic (xorshift seed) and bounded: `SKYSVD_PROPERTY_CASES` raises the case count
//! (default 4000 per model).

use skysvd_runtime::axes::TableAxes;
use skysvd_runtime::display::{
    display_code, exposure_from_ev100, sky_percentile, EXPOSURE_PERCENTILE,
};
use skysvd_runtime::lighting::sh9_irradiance;
use skysvd_runtime::model::{FactorGroup, Precision, SkyModel, Transform};
use skysvd_runtime::render::{
    render_display_into, render_linear, Camera, DisplayCurve, Kernel, Projection, Scene,
};
use skysvd_runtime::sun::SunDisc;

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Mostly a value in [lo, hi], sometimes an extreme.
    fn value(&mut self, lo: f64, hi: f64) -> f64 {
        const EXTREMES: [f64; 12] = [
            0.0,
            -0.0,
            1e308,
            -1e308,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MIN_POSITIVE,
            5e-324,
            1e30,
            -1e30,
            f64::MAX,
        ];
        if self.next() % 5 == 0 {
            EXTREMES[(self.next() % EXTREMES.len() as u64) as usize]
        } else {
            lo + (hi - lo) * self.unit()
        }
    }
}

fn cases() -> usize {
    std::env::var("SKYSVD_PROPERTY_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(4000)
}

/// A gamma model written and read back through the container (so the reader accepted it);
/// `scale` multiplies the row scales (1e24: near the reconstruction bound).
fn model(scale: f32, transform: Transform) -> SkyModel {
    let a = TableAxes {
        altitude_count: 3,
        altitude_min_m: 0.0,
        altitude_max_m: 20000.0,
        sun_elevation_count: 5,
        sun_elevation_min_rad: (-12f64).to_radians(),
        sun_elevation_max_rad: 90f64.to_radians(),
        azimuth_count: 8,
        elevation_count: 8,
        bottom_radius_m: 6_360_000.0,
    };
    let (terms, rows, cols) = (5, a.rows(), a.directions() * 3);
    let m = SkyModel {
        axes: a,
        top_radius_m: 6_420_000.0,
        precision: Precision::F32,
        transform,
        atmosphere_name: "test".into(),
        atmosphere_hash: 1,
        conditions: Default::default(),
        condition_grid: Default::default(),
        row_scale: (0..rows).map(|r| scale * (1.0 + r as f32 * 0.1)).collect(),
        groups: vec![FactorGroup::whole_map(
            &a,
            terms,
            (0..rows * terms)
                .map(|i| (1.0 + (i % 7) as f32) / (1 + i % terms) as f32)
                .collect(),
            (0..terms * cols)
                .map(|i| 0.4 + 0.3 * ((i as f32) * 0.61).sin())
                .collect(),
        )],
        column_scale: (0..cols).map(|c| 0.5 + (c % 3) as f32).collect(),
        sun_transmittance: (0..rows * 3).map(|i| (i % 5) as f32 / 4.0).collect(),
        toa_irradiance_rgb: [1e6, 5e5, 0.0],
        sun: SunDisc::default(),
        aerial: None,
        codec: Default::default(),
    };
    SkyModel::from_bytes("property model", m.to_bytes()).expect("the reader accepts it")
}

#[track_caller]
fn finite(what: &str, v: &[f32], inputs: &dyn std::fmt::Debug) {
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        panic!("{what}[{i}] = {} for {inputs:?} ({} values)", v[i], v.len());
    }
}

fn check_model(model: &SkyModel, seed: u64) {
    let mut rng = Rng(seed);
    let curve = DisplayCurve::new();
    let mut frame = vec![];
    for case in 0..cases() {
        let h = rng.value(-1e3, 3e4);
        let sun = rng.value(-2.0, 2.0);
        let sun_az = rng.value(-10.0, 10.0);
        let (az, el) = (rng.value(-10.0, 10.0), rng.value(-2.0, 2.0));
        let normal = [
            rng.value(-1.0, 1.0),
            rng.value(-1.0, 1.0),
            rng.value(-1.0, 1.0),
        ];
        let inputs = (h, sun, sun_az, az, el, normal);
        finite("radiance", &model.radiance(h, sun, az, el), &inputs);
        finite("sun_radiance", &model.sun_radiance(h, sun), &inputs);
        finite("sun_irradiance", &model.sun_irradiance(h, sun), &inputs);
        finite(
            "sun_transmittance",
            &model.sun_transmittance(h, sun),
            &inputs,
        );
        let map = model.sky_map(h, sun);
        finite("sky_map", &map.values, &inputs);
        finite("irradiance", &map.irradiance(normal, sun_az), &inputs);
        let sh = map.sh9(sun_az);
        finite("sh9", sh.as_flattened(), &inputs);
        finite("sh9_irradiance", &sh9_irradiance(&sh, normal), &inputs);
        let l98 = sky_percentile(
            &map.axes,
            map.altitude_m,
            &map.values,
            3,
            EXPOSURE_PERCENTILE,
        );
        assert!(l98.is_finite() && l98 > 0.0, "L98 {l98} for {inputs:?}");
        let ev = rng.value(-60.0, 60.0);
        let exposure = if ev.is_finite() && ev.abs() <= 60.0 {
            exposure_from_ev100(ev)
        } else {
            1.0 / l98
        };
        assert!(exposure.is_finite(), "exposure of EV {ev}");
        let _ = display_code(exposure * map.values[0] as f64);
        // A small frame of every projection, with the sun disc.
        if case % 16 == 0 {
            let projection = [
                Projection::Perspective,
                Projection::Fisheye,
                Projection::Equirect,
            ][(case / 16) % 3];
            let camera = Camera {
                yaw_rad: rng.value(-10.0, 10.0),
                pitch_rad: rng.unit() * 3.0 - 1.5,
                fov_rad: 0.1 + rng.unit() * 2.5,
                projection,
                width: 24,
                height: 12,
            };
            let scene = Scene {
                sun_elevation_rad: sun,
                sun_azimuth_rad: sun_az,
                sun_radiance: model.sun_radiance(h, sun),
                sun_disc: model.sun,
            };
            if camera.validate().is_ok() {
                let linear = render_linear(&map, &scene, &camera).unwrap();
                finite(
                    "render_linear",
                    linear.as_flattened(),
                    &(inputs, camera.yaw_rad),
                );
                for kernel in [Kernel::Auto, Kernel::Scalar] {
                    render_display_into(
                        &map, &scene, &camera, exposure, &curve, kernel, &mut frame,
                    )
                    .unwrap();
                }
            } else {
                // An unusable camera is an error, never a panic or a NaN frame.
                assert!(render_linear(&map, &scene, &camera).is_err());
            }
        }
    }
}

#[test]
fn an_ordinary_model_answers_finite_values_everywhere() {
    check_model(&model(1.0, Transform::Gamma), 0x5EED_0001);
    check_model(&model(1.0, Transform::Log), 0x5EED_0002);
    check_model(&model(1.0, Transform::Linear), 0x5EED_0003);
}

#[test]
fn a_model_at_the_readers_bound_answers_finite_values_everywhere() {
    // Row scales of 1e27 put the reconstruction bound at ~1.4e29 W m^-2 sr^-1 (under 1e30).
    check_model(&model(1e27, Transform::Gamma), 0x5EED_0004);
    // Far more is refused by the reader.
    let mut m = model(1.0, Transform::Gamma);
    m.row_scale.iter_mut().for_each(|v| *v *= 1e29);
    let e = SkyModel::from_bytes("over", m.to_bytes())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("can reconstruct radiance up to"), "{e}");
}

#[test]
fn display_helpers_are_total() {
    for x in [
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        0.0,
        -1.0,
        1e308,
        5e-324,
    ] {
        let _ = display_code(x);
    }
    for ev in [-60.0, 60.0, 0.0] {
        let k = exposure_from_ev100(ev);
        assert!(
            k.is_finite() && k > 0.0 && (k as f32).is_finite(),
            "EV {ev}: {k}"
        );
    }
}
