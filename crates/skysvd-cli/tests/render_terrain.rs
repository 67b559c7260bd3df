//! `skysvd render --terrain` / `--ground-plane` and the runtime's terrain renderer on a small
//! baked Earth model with an aerial perspective: aerial perspective where it must show (far
//! ridges toward the horizon sky, a bluer ground from 12 km), a dark night, the surface-light
//! table against the model, the flat ground against the model's own ground, the model against
//! the physical reference, and bad input.

use skysvd::model::SkyModel;
use skysvd::render::terrain::{
    render_terrain_linear, SurfaceLightTable, SurfacePoint, Terrain, TerrainParams, TerrainView,
    DEFAULT_ALBEDO, LIGHT_TABLE_POINTS,
};
use skysvd::render::{Camera, Projection, Scene};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn skysvd(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_skysvd"))
        .args(args)
        .output()
        .unwrap()
}

fn ok(args: &[&str]) {
    let out = skysvd(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn fails_with(args: &[&str], needle: &str) {
    let out = skysvd(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} should fail");
    assert!(
        err.contains(needle),
        "{args:?}: '{err}' should mention '{needle}'"
    );
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
}

/// A small Earth table and its models with and without an aerial perspective, baked once.
struct Fixture {
    dir: PathBuf,
    table: String,
    model: String,
    plain_model: String,
}

fn fixture() -> &'static Fixture {
    static FIXTURE: OnceLock<Fixture> = OnceLock::new();
    FIXTURE.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("skysvd-terrain-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = |name: &str| dir.join(name).to_str().unwrap().to_string();
        let (table, model, plain_model) = (p("t.skytable"), p("m.skysvd"), p("plain.skysvd"));
        ok(&[
            "bake",
            "-q",
            "--altitudes",
            "5",
            "--sun-elevations",
            "16",
            "--sky-map",
            "32x32",
            "-o",
            &table,
        ]);
        ok(&[
            "compress",
            "-q",
            &table,
            "-o",
            &model,
            "--offgrid-skies",
            "0",
        ]);
        ok(&[
            "compress",
            "-q",
            &table,
            "-o",
            &plain_model,
            "--offgrid-skies",
            "0",
            "--no-aerial",
        ]);
        Fixture {
            dir,
            table,
            model,
            plain_model,
        }
    })
}

fn model() -> SkyModel {
    SkyModel::load(Path::new(&fixture().model)).unwrap()
}

fn luminance(c: [f32; 3]) -> f64 {
    0.2126 * c[0] as f64 + 0.7152 * c[1] as f64 + 0.0722 * c[2] as f64
}

/// A 160 × 90 linear frame (80° field of view) of `terrain` and, per pixel, the surface point
/// its ray meets.
struct Frame {
    pixels: Vec<[f32; 3]>,
    points: Vec<Option<SurfacePoint>>,
    map: skysvd::model::SkyMap,
}

fn frame(
    model: &SkyModel,
    terrain: &Terrain,
    view: TerrainView,
    sun_deg: (f64, f64),
    yaw_pitch_deg: (f64, f64),
) -> Frame {
    let (h, sun) = (view.altitude_m, sun_deg.0.to_radians());
    let map = model.sky_map(h, sun);
    let volume = model.aerial_volume(h, sun).unwrap();
    let scene = Scene {
        sun_elevation_rad: sun,
        sun_azimuth_rad: sun_deg.1.to_radians(),
        sun_radiance: [0.0; 3],
        sun_disc: model.sun,
    };
    let camera = Camera {
        yaw_rad: yaw_pitch_deg.0.to_radians(),
        pitch_rad: yaw_pitch_deg.1.to_radians(),
        fov_rad: 80f64.to_radians(),
        projection: Projection::Perspective,
        width: 160,
        height: 90,
    };
    let pixels =
        render_terrain_linear(model, &map, &volume, &scene, &camera, terrain, &view).unwrap();
    assert!(pixels.iter().flatten().all(|v| v.is_finite()));
    let points = (0..camera.width * camera.height)
        .map(|k| {
            let d = camera
                .pixel_direction(k % camera.width, k / camera.width)
                .unwrap()
                .map(f64::from);
            let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            view.surface_point(
                terrain,
                &scene,
                model.axes.bottom_radius_m,
                d.map(|v| v / n),
            )
        })
        .collect();
    Frame {
        pixels,
        points,
        map,
    }
}

fn view(y_m: f64, altitude_m: f64) -> TerrainView {
    TerrainView {
        camera_x_m: 0.0,
        camera_y_m: y_m,
        altitude_m,
        aerial: true,
        shadows: true,
    }
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

#[test]
fn far_ridges_fade_toward_the_horizon_sky() {
    // The docs' cockpit view: 2000 m, the sun at 5° ahead (bearing −15°), over the terrain's
    // southern half. Relative RGB distance of each terrain pixel from the horizon sky in its
    // direction: ridges beyond 15 km must be closer to it than ground within 6 km.
    let m = model();
    let terrain = Terrain::heightfield(TerrainParams::default(), DEFAULT_ALBEDO).unwrap();
    let f = frame(&m, &terrain, view(-30e3, 2000.0), (5.0, -15.0), (0.0, -2.0));
    let (mut near, mut far) = (vec![], vec![]);
    for (px, p) in f.pixels.iter().zip(&f.points) {
        let Some(p) = p else { continue };
        let sky = f.map.radiance(p.view_azimuth_rad, 0.0);
        let norm = |v: [f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let d = norm([0, 1, 2].map(|c| (px[c] - sky[c]) as f64)) / norm(sky.map(f64::from));
        if p.distance_m < 6e3 {
            near.push(d);
        } else if p.distance_m > 15e3 {
            far.push(d);
        }
    }
    assert!(
        near.len() > 500 && far.len() > 50,
        "{} near, {} far",
        near.len(),
        far.len()
    );
    let (near, far) = (mean(&near), mean(&far));
    assert!(far + 0.05 < near, "far {far:.3} vs near {near:.3}");
}

#[test]
fn ground_seen_from_12_km_is_bluer() {
    // The same flat ground at sea level, 30° down and away from a 30° sun: from 12 km through
    // the whole lower atmosphere (b/r ≈ 1.9 here) and from 10 m (≈ 0.8, the sunlit grey ground).
    let m = model();
    let ground = Terrain::plane(0.0, DEFAULT_ALBEDO).unwrap();
    let ratio = |h: f64| {
        let f = frame(&m, &ground, view(0.0, h), (30.0, 0.0), (180.0, -30.0));
        let r: Vec<f64> = f
            .pixels
            .iter()
            .zip(&f.points)
            .filter(|(_, p)| p.is_some())
            .map(|(c, _)| c[2] as f64 / c[0] as f64)
            .collect();
        assert_eq!(r.len(), 160 * 90);
        mean(&r)
    };
    let (high, low) = (ratio(12e3), ratio(10.0));
    assert!(
        high > 1.5 * low,
        "b/r from 12 km {high:.3}, from 10 m {low:.3}"
    );
}

#[test]
fn terrain_is_dark_at_night() {
    let m = model();
    let terrain = Terrain::heightfield(TerrainParams::default(), DEFAULT_ALBEDO).unwrap();
    let mean_luminance = |sun: f64| {
        let f = frame(&m, &terrain, view(-30e3, 2000.0), (sun, -15.0), (0.0, -2.0));
        let l: Vec<f64> = f
            .pixels
            .iter()
            .zip(&f.points)
            .filter(|(_, p)| p.is_some())
            .map(|(c, _)| luminance(*c))
            .collect();
        mean(&l)
    };
    let (day, night) = (mean_luminance(30.0), mean_luminance(-10.0));
    // Measured: 3.4 and 2e-5 W·m⁻²·sr⁻¹ (nautical twilight: the sky's light alone).
    assert!(day > 1.0, "{day}");
    assert!(night < 1e-4 * day, "night {night:e} vs day {day:e}");
}

#[test]
fn light_table_matches_the_model() {
    let m = model();
    let terrain = Terrain::heightfield(TerrainParams::default(), DEFAULT_ALBEDO).unwrap();
    let v = view(0.0, 2000.0);
    for sun_deg in [5.0f64, -10.0, 40.0] {
        let scene = Scene {
            sun_elevation_rad: sun_deg.to_radians(),
            sun_azimuth_rad: 0.3,
            sun_radiance: [0.0; 3],
            sun_disc: m.sun,
        };
        let radius = m.axes.bottom_radius_m;
        let table =
            SurfaceLightTable::new(&terrain, &v, &scene, radius, LIGHT_TABLE_POINTS, |h, s| {
                m.surface_light(h, s)
            })
            .unwrap();
        let mut worst = 0.0f64;
        for i in 0..=100 {
            for j in 0..=20 {
                let h = i as f64 * terrain.top_m() / 100.0;
                let s = (sun_deg + (j as f64 - 10.0) * 0.3).to_radians();
                let (fast, exact) = (table.at(h, s), m.surface_light(h, s).unwrap());
                let n = [0.3, -0.2, 0.9];
                let (e_fast, e_exact) = (fast.sky_irradiance(n, 0.3), exact.sky_irradiance(n, 0.3));
                for c in 0..3 {
                    let scale = (exact.sun_irradiance[c] + e_exact[c]).abs().max(1e-3) as f64;
                    let e = (fast.sun_irradiance[c] - exact.sun_irradiance[c]).abs()
                        + (e_fast[c] - e_exact[c]).abs();
                    worst = worst.max(e as f64 / scale);
                }
            }
        }
        // Measured on this coarse model (rows 5 km and 6.8° apart): 3–4 %; 0.3–1.3 % on the
        // default one.
        assert!(worst < 0.06, "sun {sun_deg}: {worst}");
    }
}

#[test]
fn flat_ground_at_sea_level_matches_the_models_own_ground() {
    // The sky map below the horizon is the model's ground (albedo 0.1, lit and fogged by the
    // bake); a drawn flat ground of the same albedo at sea level must look the same.
    let m = model();
    let ground = Terrain::plane(0.0, DEFAULT_ALBEDO).unwrap();
    for sun in [10.0, 30.0, 60.0] {
        let f = frame(&m, &ground, view(0.0, 2000.0), (sun, 0.0), (90.0, -35.0));
        let mut errors = vec![];
        for (px, p) in f.pixels.iter().zip(&f.points) {
            let p = p.unwrap();
            let sky = luminance(f.map.radiance(p.view_azimuth_rad, p.view_elevation_rad));
            errors.push((luminance(*px) - sky).abs() / sky);
        }
        let worst = errors.iter().cloned().fold(0.0, f64::max);
        // Measured: mean 0.7–2 %, worst 4–7 %.
        assert!(
            mean(&errors) < 0.04 && worst < 0.12,
            "sun {sun}: mean {} worst {worst}",
            mean(&errors)
        );
    }
}

fn read_exr(path: &Path) -> (usize, Vec<[f32; 3]>) {
    use exr::prelude::*;
    let image = read_first_rgba_layer_from_file(
        path,
        |size, _| {
            (
                size.width(),
                vec![[0.0f32; 3]; size.width() * size.height()],
            )
        },
        |(w, px): &mut (usize, Vec<[f32; 3]>), pos, (r, g, b, _a): (f32, f32, f32, f32)| {
            px[pos.y() * *w + pos.x()] = [r, g, b];
        },
    )
    .unwrap();
    image.layer_data.channel_data.pixels
}

#[test]
fn model_terrain_agrees_with_the_reference() {
    // Model and physical reference of the same ground (the CLI's --reference --terrain):
    // the per-pixel luminance of the 2000 m cockpit view, and its terrain's colour.
    let fx = fixture();
    let out = |name: &str| fx.dir.join(name);
    let common = [
        "--terrain",
        "--camera-y",
        "-30000",
        "--altitude",
        "2000",
        "--sun-elevation",
        "5",
        "--sun-azimuth",
        "-15",
        "--pitch",
        "-2",
        "--fov",
        "80",
        "--width",
        "48",
        "--height",
        "27",
        "-q",
    ];
    let (model_exr, reference_exr) = (out("model.exr"), out("reference.exr"));
    let run = |source: &str, reference: bool, path: &Path| {
        let mut args = vec!["render", source, "-o", path.to_str().unwrap()];
        if reference {
            args.push("--reference");
        }
        args.extend(common);
        ok(&args);
    };
    run(&fx.model, false, &model_exr);
    run("earth", true, &reference_exr);
    let (w, model) = read_exr(&model_exr);
    let (_, reference) = read_exr(&reference_exr);
    // The lower half is all terrain.
    let (mut errors, mut model_br, mut reference_br) = (vec![], vec![], vec![]);
    for k in w * 14..model.len() {
        let (a, b) = (model[k], reference[k]);
        errors.push((luminance(a) - luminance(b)).abs() / luminance(b));
        model_br.push(a[2] as f64 / a[0] as f64);
        reference_br.push(b[2] as f64 / b[0] as f64);
    }
    eprintln!(
        "terrain: model vs reference luminance mean {:.3}, worst {:.3}; b/r {:.3} vs {:.3}",
        mean(&errors),
        errors.iter().cloned().fold(0.0, f64::max),
        mean(&model_br),
        mean(&reference_br)
    );
    assert!(mean(&errors) < 0.1, "mean {}", mean(&errors));
    assert!((mean(&model_br) / mean(&reference_br) - 1.0).abs() < 0.1);
}

#[test]
fn cli_draws_ground_and_names_bad_input() {
    let fx = fixture();
    let png = fx.dir.join("ground.png");
    let png = png.to_str().unwrap();
    let base = [
        "render",
        fx.model.as_str(),
        "-o",
        png,
        "-q",
        "--width",
        "32",
        "--height",
        "18",
    ];
    let with = |extra: &[&'static str]| -> Vec<&str> { [&base[..], extra].concat() };
    ok(&with(&[
        "--terrain",
        "--altitude",
        "2000",
        "--camera-y",
        "-30000",
    ]));
    ok(&with(&[
        "--ground-plane",
        "100",
        "--altitude",
        "2000",
        "--no-aerial",
    ]));
    ok(&with(&[
        "--terrain",
        "--altitude",
        "2000",
        "--no-shadows",
        "--projection",
        "equirect",
    ]));
    for (extra, needle) in [
        (&["--terrain-seed", "3"][..], "--terrain"),
        (&["--albedo", "0.2"][..], "--terrain"),
        (
            &["--terrain", "--ground-plane", "0"][..],
            "cannot be used with",
        ),
        (
            &["--terrain", "--terrain-scale", "NaN"][..],
            "terrain scale",
        ),
        (
            &["--terrain", "--terrain-amplitude", "inf"][..],
            "terrain amplitude",
        ),
        (
            &["--terrain", "--terrain-octaves", "13"][..],
            "terrain octaves",
        ),
        (
            &["--terrain", "--terrain-radius", "1e9"][..],
            "terrain radius",
        ),
        (
            &[
                "--terrain",
                "--terrain-octaves",
                "12",
                "--terrain-radius",
                "500000",
            ][..],
            "sampling grid",
        ),
        (&["--ground-plane", "NaN"][..], "ground plane"),
        (&["--ground-plane", "1e7"][..], "ground plane"),
        (&["--terrain", "--albedo", "2"][..], "--albedo"),
        (&["--terrain", "--albedo", "0.1,x,0.1"][..], "--albedo"),
        (
            &["--terrain", "--altitude", "100"][..],
            "not above the ground",
        ),
        (
            &["--terrain", "--altitude", "2000", "--camera-x", "NaN"][..],
            "finite",
        ),
        (
            &["--ground-plane", "3000", "--altitude", "2000"][..],
            "not above the ground",
        ),
    ] {
        fails_with(&with(extra), needle);
    }
    for (source, needle) in [
        (&fx.table, "ground needs a .skysvd model"),
        (&fx.plain_model, "no aerial perspective"),
    ] {
        fails_with(
            &[
                "render",
                source,
                "-o",
                png,
                "-q",
                "--terrain",
                "--altitude",
                "2000",
            ],
            needle,
        );
    }
}
