//! The terrain of `render::terrain`: its height function against the formula of
//! docs/rendering.md (values from an independent transcription), the exact ray march against a
//! brute-force one, the flat ground against its closed form, and bad input.

use skysvd_runtime::render::terrain::{
    lowbias32, Terrain, TerrainParams, TerrainRay, TerrainView, DEFAULT_ALBEDO,
};

const EARTH_RADIUS_M: f64 = 6_360_000.0;

struct Rng(u64);

impl Rng {
    fn unit(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn height_matches_the_documented_formula() {
    // Values of docs/rendering.md's formula computed by an independent transcription of it (a
    // Python script with arbitrary-precision integers for the hash), as the WebGL viewer is
    // checked; the docs list the same points.
    assert_eq!(lowbias32(0), 0);
    assert_eq!(lowbias32(1), 0x6889_90c0);
    assert_eq!(lowbias32(0xdead_beef), 0xe628_c683);
    let p = TerrainParams::default();
    assert_eq!(
        (p.seed, p.octaves, p.scale_m, p.amplitude_m, p.radius_m),
        (7, 7, 24e3, 4000.0, 60e3)
    );
    for (x, y, want) in [
        (0.0, 0.0, 616.897367079038),
        (1234.5, -6789.25, 1346.9870931913763),
        (-20000.0, 15000.0, 1594.4540916759765),
        (40000.0, 30000.0, 1419.6707004603768),
        (50000.0, -1.0, 1016.153560054531),
        (70000.0, 0.0, 0.0),
    ] {
        let got = p.height_m(x, y);
        assert!((got - want).abs() < 1e-9, "({x}, {y}): {got} vs {want}");
    }
    let other = TerrainParams {
        seed: 3,
        octaves: 4,
        scale_m: 5000.0,
        amplitude_m: 2500.0,
        base_altitude_m: 0.0,
        radius_m: 20e3,
    };
    let got = other.height_m(3000.0, -4000.0);
    assert!((got - 1215.2826922005108).abs() < 1e-9, "{got}");
}

#[test]
fn sampled_surface_follows_the_height_function() {
    // The renderer draws the bilinear interpolant of height_m sampled four times per finest
    // wavelength: exact at the samples, close between them.
    let p = TerrainParams {
        base_altitude_m: 500.0,
        ..TerrainParams::default()
    };
    let terrain = Terrain::heightfield(p, DEFAULT_ALBEDO).unwrap();
    let step = p.grid_spacing_m();
    let mut rng = Rng(7);
    let (mut worst, mut sum, n) = (0.0f64, 0.0, 20000);
    for _ in 0..n {
        let (i, j) = ((rng.unit() * 1200.0) as i64, (rng.unit() * 1200.0) as i64);
        let (x, y) = (-60e3 + i as f64 * step, -60e3 + j as f64 * step);
        let exact = 500.0 + p.height_m(x, y);
        assert!(
            (terrain.altitude_m(x, y) - exact).abs() < 1e-3,
            "sample ({x}, {y})"
        );
        let (x, y) = (x + rng.unit() * step, y + rng.unit() * step);
        let e = (terrain.altitude_m(x, y) - (500.0 + p.height_m(x, y))).abs();
        worst = worst.max(e);
        sum += e;
    }
    // Measured: mean 0.9 m, worst 34 m (a ridge's crease between samples) for peaks of 3.7 km.
    let mean = sum / n as f64;
    eprintln!("grid interpolation: mean {mean} m, worst {worst} m");
    assert!(mean < 5.0, "mean {mean}");
    assert!(worst < 80.0, "worst {worst}");
    // Outside the grid, and beyond the disc, the flat ground at the base.
    assert_eq!(terrain.altitude_m(1e6, 0.0), 500.0);
    assert_eq!(terrain.altitude_m(59e3, 59e3), 500.0);
}

#[test]
fn ray_march_matches_a_brute_force_march() {
    let terrain = Terrain::heightfield(TerrainParams::default(), DEFAULT_ALBEDO).unwrap();
    let mut rng = Rng(12345);
    let (mut hits, mut misses, mut worst) = (0, 0, 0.0f64);
    let mut cases = 0;
    while cases < 300 {
        let azimuth = rng.unit() * std::f64::consts::TAU;
        let elevation = -0.25 * rng.unit() + 0.02;
        let h = 500.0 + rng.unit() * 5000.0;
        let c = [(rng.unit() - 0.5) * 100e3, (rng.unit() - 0.5) * 100e3];
        if terrain.altitude_m(c[0], c[1]) + 1.0 > h {
            continue;
        }
        cases += 1;
        let d = skysvd_runtime::convention::direction(azimuth, elevation);
        // Every second ray starts at a surface point (as a shadow ray does).
        let ray = if cases % 2 == 0 {
            TerrainRay::from_camera(c, h, d, EARTH_RADIUS_M)
        } else {
            let p = [c[0] + 3e3, c[1] - 2e3];
            let a = terrain.altitude_m(p[0], p[1]) + 0.5;
            TerrainRay::from_point(p, a, d, c, EARTH_RADIUS_M)
        };
        let fast = terrain.intersect(&ray, 150e3);
        let slow = terrain.intersect_reference(&ray, 150e3, 0.5);
        match (fast, slow) {
            (Some(a), Some(b)) => {
                hits += 1;
                worst = worst.max((a - b).abs());
            }
            (None, None) => misses += 1,
            _ => panic!("ray {cases}: {fast:?} vs {slow:?} ({ray:?})"),
        }
    }
    assert!(hits > 100 && misses > 20, "{hits} hits, {misses} misses");
    // Straight down (no horizontal motion: no side of the grid bounds the ray).
    for c in [[0.0, 0.0], [1234.5, -6789.25], [59e3, 59e3]] {
        let ray = TerrainRay::from_camera(c, 5000.0, [0.0, 0.0, -1.0], EARTH_RADIUS_M);
        let want = 5000.0 - terrain.altitude_m(c[0], c[1]);
        let got = terrain.intersect(&ray, f64::INFINITY).unwrap();
        assert!((got - want).abs() < 1e-6, "{c:?}: {got} vs {want}");
    }
    assert!(worst < 1e-3, "worst distance difference {worst} m");
}

#[test]
fn flat_ground_meets_its_closed_form() {
    // a(t) = h + t sin e + t² cos² e / (2R) = g: t = the smaller root.
    let terrain = Terrain::plane(300.0, DEFAULT_ALBEDO).unwrap();
    for (h, e_deg) in [
        (2000.0f64, -10.0f64),
        (12e3, -5.0),
        (301.0, -0.5),
        (5000.0, -60.0),
    ] {
        let e = e_deg.to_radians();
        let d = [0.0, e.cos(), e.sin()];
        let ray = TerrainRay::from_camera([0.0; 2], h, d, EARTH_RADIUS_M);
        let (a, b, c) = (e.cos().powi(2) / (2.0 * EARTH_RADIUS_M), e.sin(), h - 300.0);
        let want = (-b - (b * b - 4.0 * a * c).sqrt()) / (2.0 * a);
        let got = terrain
            .intersect(&ray, f64::INFINITY)
            .unwrap_or_else(|| panic!("h {h} e {e_deg}: {ray:?} want {want}"));
        assert!(
            (got - want).abs() < 1e-6 * want,
            "h {h} e {e_deg}: {got} vs {want}"
        );
    }
    // Above its horizon (the curvature drop: from 12 km the ground's horizon lies 3.5° below
    // the horizontal, from 2 km 1.4°), and upward, a ray never meets it.
    for (h, e_deg) in [(12e3f64, -2.0f64), (2000.0, -1.0)] {
        let e = e_deg.to_radians();
        let ray = TerrainRay::from_camera([0.0; 2], h, [0.0, e.cos(), e.sin()], EARTH_RADIUS_M);
        assert_eq!(
            terrain.intersect(&ray, f64::INFINITY),
            None,
            "h {h} e {e_deg}"
        );
    }
    let ray = TerrainRay::from_camera([0.0; 2], 2000.0, [0.0, 0.6, 0.8], EARTH_RADIUS_M);
    assert_eq!(terrain.intersect(&ray, f64::INFINITY), None);
}

#[test]
fn bad_terrains_and_views_are_named() {
    let base = TerrainParams::default();
    let err = |p: TerrainParams| {
        Terrain::heightfield(p, DEFAULT_ALBEDO)
            .err()
            .unwrap_or_else(|| panic!("{p:?} accepted"))
            .to_string()
    };
    for (p, needle) in [
        (
            TerrainParams {
                scale_m: f64::NAN,
                ..base
            },
            "terrain scale",
        ),
        (
            TerrainParams {
                amplitude_m: f64::INFINITY,
                ..base
            },
            "terrain amplitude",
        ),
        (
            TerrainParams {
                amplitude_m: -1.0,
                ..base
            },
            "terrain amplitude",
        ),
        (
            TerrainParams {
                base_altitude_m: f64::NAN,
                ..base
            },
            "terrain base altitude",
        ),
        (
            TerrainParams {
                radius_m: 1e9,
                ..base
            },
            "terrain radius",
        ),
        (TerrainParams { octaves: 0, ..base }, "terrain octaves"),
        (
            TerrainParams {
                octaves: 13,
                ..base
            },
            "terrain octaves",
        ),
        (
            TerrainParams {
                octaves: 12,
                radius_m: 500e3,
                ..base
            },
            "sampling grid",
        ),
    ] {
        let e = err(p);
        assert!(e.contains(needle), "{p:?}: '{e}' should name {needle}");
    }
    for albedo in [[f32::NAN; 3], [0.1, -0.1, 0.1], [2.0; 3]] {
        let e = Terrain::heightfield(base, albedo).unwrap_err().to_string();
        assert!(e.contains("albedo"), "{e}");
    }
    for a in [f64::NAN, -5.0, 1e6] {
        let e = Terrain::plane(a, DEFAULT_ALBEDO).unwrap_err().to_string();
        assert!(e.contains("ground plane"), "{e}");
    }
    let terrain = Terrain::heightfield(base, DEFAULT_ALBEDO).unwrap();
    let view = |x: f64, h: f64| TerrainView {
        camera_x_m: x,
        camera_y_m: 0.0,
        altitude_m: h,
        aerial: true,
        shadows: true,
    };
    assert!(view(0.0, 2000.0).validate(&terrain).is_ok());
    let below = view(0.0, 100.0).validate(&terrain).unwrap_err().to_string();
    assert!(below.contains("not above the ground"), "{below}");
    for (x, h) in [(f64::NAN, 2000.0), (0.0, f64::INFINITY)] {
        let e = view(x, h).validate(&terrain).unwrap_err().to_string();
        assert!(e.contains("finite"), "{e}");
    }
}
