//! `skysvd render` and `skysvd bench`: CPU renders of a model (or table, or the physical
//! reference) to PNG/EXR, and the display-speed benchmark.

use crate::bake::load_atmosphere;
use crate::progress::Bars;
use anyhow::{bail, Context, Result};
use skysvd::aerial::AerialVolume;
use skysvd::atmosphere::AtmosphereConfig;
use skysvd::model::SkyModel;
use skysvd::render::terrain::{
    render_terrain_linear, Terrain, TerrainParams, TerrainView, DEFAULT_ALBEDO,
};
use skysvd::render::{
    cube_face_camera, cube_strip, reference_sky_map, render_display_into, render_linear,
    render_reference, render_terrain_reference, to_srgb8, Camera, DisplayCurve, Exposure, Kernel,
    Projection, Scene,
};
use skysvd::sky::SkyEngine;
use skysvd::sun::SunDisc;
use skysvd::table::SkyTable;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(clap::Args)]
pub struct RenderArgs {
    /// A .skysvd model, a .skytable table, or with --reference an atmosphere (preset or TOML).
    source: String,
    /// Output image: .png (tone-mapped sRGB) or .exr (linear radiance, W m^-2 sr^-1).
    #[arg(short, long)]
    output: PathBuf,
    /// Render by the physical reference path (slow) for the atmosphere named by SOURCE.
    #[arg(long)]
    reference: bool,
    /// With --reference: conditions applied to the atmosphere.
    #[command(flatten)]
    conditions: crate::bake::ConditionArgs,
    /// Viewpoint altitude, m.
    #[arg(long, default_value_t = 0.0)]
    altitude: f64,
    /// Sun elevation, degrees.
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true)]
    sun_elevation: f64,
    /// Sun azimuth, degrees: a compass bearing, clockwise from north (docs/conventions.md).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    sun_azimuth: f64,
    /// Camera yaw (bearing of the view centre, clockwise from north), degrees.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    yaw: f64,
    /// Camera pitch (elevation of the view centre), degrees.
    #[arg(long, default_value_t = 10.0, allow_negative_numbers = true)]
    pitch: f64,
    /// Field of view, degrees (horizontal for perspective, across the short side for fisheye).
    #[arg(long, default_value_t = 70.0)]
    fov: f64,
    /// perspective, fisheye, equirect, or cubemap (six 90° faces of --width pixels side by side).
    #[arg(long, default_value = "perspective")]
    projection: String,
    #[arg(long, default_value_t = 1280)]
    width: usize,
    #[arg(long, default_value_t = 720)]
    height: usize,
    /// auto (x = radiance / 98th-percentile sky luminance, before the tone curve) or an EV100 number.
    #[arg(long, default_value = "auto", allow_hyphen_values = true)]
    exposure: String,
    /// Omit the sun disc.
    #[arg(long)]
    no_sun: bool,
    #[command(flatten)]
    ground: GroundArgs,
    /// Hide the progress bar.
    #[arg(long, short)]
    quiet: bool,
}

/// The ground under the sky (docs/rendering.md, "Terrain with aerial perspective").
#[derive(clap::Args)]
pub struct GroundArgs {
    /// Draw the procedural terrain with aerial perspective (a model with an aerial
    /// perspective, or --reference).
    #[arg(long, group = "ground")]
    terrain: bool,
    /// Draw a flat ground at this altitude, m, to the horizon instead.
    #[arg(long, group = "ground", value_name = "ALTITUDE")]
    ground_plane: Option<f64>,
    /// Terrain: seed of the lattice values.
    #[arg(long, requires = "terrain", default_value_t = TerrainParams::default().seed)]
    terrain_seed: u32,
    /// Terrain: noise octaves (1..=12).
    #[arg(long, requires = "terrain", default_value_t = TerrainParams::default().octaves)]
    terrain_octaves: u32,
    /// Terrain: lattice spacing of the first octave, m.
    #[arg(long, requires = "terrain", default_value_t = TerrainParams::default().scale_m)]
    terrain_scale: f64,
    /// Terrain: largest height above the base, m.
    #[arg(long, requires = "terrain", default_value_t = TerrainParams::default().amplitude_m)]
    terrain_amplitude: f64,
    /// Terrain: altitude of its foot and of the flat ground around it, m.
    #[arg(long, requires = "terrain", default_value_t = TerrainParams::default().base_altitude_m)]
    terrain_base: f64,
    /// Terrain: radius of the mountains' disc, m.
    #[arg(long, requires = "terrain", default_value_t = TerrainParams::default().radius_m)]
    terrain_radius: f64,
    /// Ground albedo, linear sRGB: one value (grey) or R,G,B.
    #[arg(long, requires = "ground", default_value_t = DEFAULT_ALBEDO[0].to_string())]
    albedo: String,
    /// Camera position over the terrain, m east of its centre.
    #[arg(
        long,
        requires = "ground",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    camera_x: f64,
    /// Camera position over the terrain, m north of its centre.
    #[arg(
        long,
        requires = "ground",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    camera_y: f64,
    /// Draw the ground without aerial perspective (its bare radiance).
    #[arg(long, requires = "ground")]
    no_aerial: bool,
    /// No shadow rays toward the sun.
    #[arg(long, requires = "terrain")]
    no_shadows: bool,
}

impl GroundArgs {
    /// The ground and view asked for, if any (the camera's altitude from the render).
    fn build(&self, altitude_m: f64) -> Result<Option<(Terrain, f64, TerrainView)>> {
        let albedo = parse_albedo(&self.albedo)?;
        let (terrain, bytes) = if self.terrain {
            let params = TerrainParams {
                seed: self.terrain_seed,
                octaves: self.terrain_octaves,
                scale_m: self.terrain_scale,
                amplitude_m: self.terrain_amplitude,
                base_altitude_m: self.terrain_base,
                radius_m: self.terrain_radius,
            };
            params.validate()?;
            let bytes = Terrain::grid_bytes(&params);
            skysvd::budget::check("the terrain's sampling grid", bytes)?;
            (Terrain::heightfield(params, albedo)?, bytes)
        } else if let Some(a) = self.ground_plane {
            (Terrain::plane(a, albedo)?, 0.0)
        } else {
            return Ok(None);
        };
        let view = TerrainView {
            camera_x_m: self.camera_x,
            camera_y_m: self.camera_y,
            altitude_m,
            aerial: !self.no_aerial,
            shadows: !self.no_shadows,
        };
        view.validate(&terrain)?;
        Ok(Some((terrain, bytes, view)))
    }
}

/// "0.1" (grey) or "R,G,B", each in 0..=1.
fn parse_albedo(s: &str) -> Result<[f32; 3]> {
    let values: Vec<f32> = s
        .split(',')
        .map(|v| v.trim().parse::<f32>())
        .collect::<std::result::Result<_, _>>()
        .ok()
        .filter(|v: &Vec<f32>| v.len() == 1 || v.len() == 3)
        .with_context(|| format!("--albedo '{s}': expected one number or R,G,B"))?;
    let albedo = if values.len() == 1 {
        [values[0]; 3]
    } else {
        [values[0], values[1], values[2]]
    };
    if !albedo.iter().all(|a| (0.0..=1.0).contains(a)) {
        bail!("--albedo '{s}': each value must lie in 0..=1");
    }
    Ok(albedo)
}

pub fn parse_exposure(s: &str) -> Result<Exposure> {
    if s == "auto" {
        return Ok(Exposure::Auto);
    }
    let ev: f64 = s
        .parse()
        .ok()
        .filter(|v: &f64| v.is_finite())
        .with_context(|| format!("--exposure '{s}': expected auto or an EV100 number"))?;
    // Beyond ±60 EV the exposure factor 683/(1.2·2^EV) leaves f32 range (0 or infinite).
    if !(-60.0..=60.0).contains(&ev) {
        bail!(
            "--exposure {}: EV100 must lie in -60..=60",
            skysvd::numbers::num(ev)
        );
    }
    Ok(Exposure::Ev100(ev))
}

fn is_model(path: &str) -> bool {
    std::fs::File::open(path)
        .and_then(|mut f| {
            let mut magic = [0u8; 8];
            std::io::Read::read_exact(&mut f, &mut magic)?;
            Ok(&magic == skysvd::model::MODEL_MAGIC)
        })
        .unwrap_or(false)
}

pub fn run(args: RenderArgs) -> Result<()> {
    for (name, v) in [
        ("--altitude", args.altitude),
        ("--sun-elevation", args.sun_elevation),
        ("--sun-azimuth", args.sun_azimuth),
        ("--yaw", args.yaw),
        ("--pitch", args.pitch),
        ("--fov", args.fov),
    ] {
        if !v.is_finite() {
            bail!("{name}: {} is not a finite number", skysvd::numbers::num(v));
        }
    }
    if !(-90.0..=90.0).contains(&args.sun_elevation) {
        bail!(
            "--sun-elevation {} is outside -90..=90 degrees",
            skysvd::numbers::num(args.sun_elevation)
        );
    }
    if !(args.fov > 0.0 && args.fov < 360.0) {
        bail!(
            "--fov {} must lie in (0, 360) degrees",
            skysvd::numbers::num(args.fov)
        );
    }
    // A cube map is six 90° views at the face size --width (docs/rendering.md).
    let cubemap = args.projection == "cubemap";
    // Bearings fold to [0, 360) in degrees first (exact), so that any finite bearing, even
    // 1e308, is a direction and never a NaN after the trigonometry.
    let (yaw_deg, sun_azimuth_deg) = (
        args.yaw.rem_euclid(360.0),
        args.sun_azimuth.rem_euclid(360.0),
    );
    let camera = Camera {
        yaw_rad: yaw_deg.to_radians(),
        pitch_rad: args.pitch.to_radians(),
        fov_rad: args.fov.to_radians(),
        projection: if cubemap {
            Projection::Perspective
        } else {
            Projection::parse(&args.projection)?
        },
        width: args.width,
        height: args.height,
    };
    camera.validate()?;
    let exposure = parse_exposure(&args.exposure)?;
    let ext = args
        .output
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    if ext != "png" && ext != "exr" {
        bail!(
            "{}: the output must end in .png or .exr",
            args.output.display()
        );
    }
    let sun_el = args.sun_elevation.to_radians();
    let mut needed = skysvd::budget::render_bytes(camera.width, camera.height);
    let mut what = format!("a {}x{} render", camera.width, camera.height);
    let conditions = args.conditions.conditions();
    if !args.reference && !is_model(&args.source) && !conditions.is_empty() {
        bail!("--visibility-km, --ozone-du and --ground-albedo apply to --reference or a model family (a table holds the atmosphere it was baked from)");
    }
    if args.reference {
        let config = load_atmosphere(&args.source, None, &conditions)?;
        needed += skysvd::budget::solve_bytes(&config);
        what = format!("{what} by {}", skysvd::sky::solve_description(&config));
    }
    let ground = args.ground.build(args.altitude)?;
    if let Some((_, bytes, _)) = &ground {
        needed += bytes;
    }
    skysvd::budget::check(&what, needed)?;
    let mut scene = Scene {
        sun_elevation_rad: sun_el,
        sun_azimuth_rad: sun_azimuth_deg.to_radians(),
        sun_radiance: [0.0; 3],
        sun_disc: SunDisc::default(),
    };
    let start = Instant::now();
    // The sky map that sets the auto exposure (L98, one rule for every source) and, except
    // for the reference path, the one that is drawn.
    let (source, map) = if args.reference {
        let bars = Bars::new(args.quiet);
        let engine = SkyEngine::new(load_atmosphere(&args.source, None, &conditions)?, &bars)?;
        bars.finish();
        if !args.no_sun {
            let c = engine
                .colour(&engine.sun_centre_radiance(args.altitude, sun_el))
                .linear_srgb;
            scene.sun_radiance = [c[0] as f32, c[1] as f32, c[2] as f32];
        }
        let map = reference_sky_map(&engine, args.altitude, sun_el)?;
        (Source::Reference(Box::new(engine)), map)
    } else if is_model(&args.source) {
        let mut model = SkyModel::load(Path::new(&args.source))?;
        model
            .set_conditions(&conditions)
            .with_context(|| args.source.clone())?;
        scene.sun_disc = model.sun;
        if !args.no_sun {
            scene.sun_radiance = model.sun_radiance(args.altitude, sun_el);
        }
        let map = model.sky_map(args.altitude, sun_el);
        if ground.is_none() {
            (Source::Map, map)
        } else {
            let volume = model.aerial_volume(args.altitude, sun_el).with_context(|| {
                format!(
                    "{}: the model has no aerial perspective to draw ground with (bake without --no-aerial and compress again)",
                    args.source
                )
            })?;
            (Source::Model(Box::new((model, volume))), map)
        }
    } else if ground.is_some() {
        bail!(
            "{}: ground needs a .skysvd model with an aerial perspective, or --reference",
            args.source
        );
    } else {
        let table = SkyTable::load(Path::new(&args.source))?;
        if table.channels != skysvd::table::ChannelSet::Rgb {
            bail!("{}: only rgb tables can be rendered", args.source);
        }
        if !args.no_sun {
            let t: Vec<f32> = (0..3)
                .map(|c| {
                    table
                        .axes
                        .row_weights(args.altitude, sun_el)
                        .iter()
                        .map(|(r, w)| *w as f32 * table.sun_transmittance[r * 3 + c])
                        .sum()
                })
                .collect();
            let solid = SunDisc::default().effective_solid_angle_sr();
            scene.sun_radiance =
                [0, 1, 2].map(|c| (t[c] as f64 * table.toa_irradiance[c] / solid) as f32);
        }
        (Source::Map, table.sky_map_at(args.altitude, sun_el))
    };
    let draw = |camera: &Camera| -> Result<Vec<[f32; 3]>> {
        Ok(match (&source, &ground) {
            (Source::Reference(engine), None) => {
                render_reference(engine, args.altitude, &scene, camera)?
            }
            (Source::Reference(engine), Some((terrain, _, view))) => {
                render_terrain_reference(engine, &scene, camera, terrain, view)?
            }
            (Source::Model(m), Some((terrain, _, view))) => {
                render_terrain_linear(&m.0, &map, &m.1, &scene, camera, terrain, view)?
            }
            _ => render_linear(&map, &scene, camera)?,
        })
    };
    let (pixels, camera) = if cubemap {
        let faces = (0..6)
            .map(|f| draw(&cube_face_camera(f, args.width)))
            .collect::<Result<Vec<_>>>()?;
        let strip = Camera {
            width: 6 * args.width,
            height: args.width,
            ..camera
        };
        (cube_strip(&faces, args.width), strip)
    } else {
        (draw(&camera)?, camera)
    };
    let elapsed = start.elapsed();
    check_finite(&args.output, &pixels, camera.width)?;
    if ext == "exr" {
        write_exr(&args.output, &pixels, camera.width, camera.height)?;
    } else {
        let scale = exposure.scale(&map);
        write_png(
            &args.output,
            &to_srgb8(&pixels, scale, &DisplayCurve::new()),
            camera.width,
            camera.height,
        )?;
    }
    if !args.quiet {
        eprintln!(
            "rendered {} ({}x{}) in {:.1} ms",
            args.output.display(),
            camera.width,
            camera.height,
            elapsed.as_secs_f64() * 1e3
        );
    }
    Ok(())
}

/// What a render draws: a sky map (model or table), a model's sky map with ground (the model
/// and the frame's aerial volume), or the physical reference, per pixel.
enum Source {
    Map,
    Model(Box<(SkyModel, AerialVolume)>),
    Reference(Box<SkyEngine>),
}

pub fn write_png(path: &Path, rgb: &[u8], width: usize, height: usize) -> Result<()> {
    let img = image::RgbImage::from_raw(width as u32, height as u32, rgb.to_vec())
        .context("image buffer size")?;
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )?;
    skysvd::container::write_atomic(path, &bytes)?;
    Ok(())
}

/// Refuses an image holding a non-finite radiance (no NaN or infinity is ever written).
fn check_finite(path: &Path, pixels: &[[f32; 3]], width: usize) -> Result<()> {
    if let Some(i) = pixels.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
        bail!(
            "{}: pixel ({}, {}) is not finite ({:?}); nothing written",
            path.display(),
            i % width.max(1),
            i / width.max(1),
            pixels[i]
        );
    }
    Ok(())
}

/// Writes linear radiance as an RGB float EXR, encoded in memory and written atomically (a
/// unique temporary beside the target, then a rename: see `container::write_atomic`). Refuses
/// non-finite pixels: an EXR of NaN is never written.
fn write_exr(path: &Path, pixels: &[[f32; 3]], width: usize, height: usize) -> Result<()> {
    use exr::prelude::{Image, SpecificChannels, Vec2, WritableImage};
    check_finite(path, pixels, width)?;
    let channels = SpecificChannels::rgb(|Vec2(x, y): Vec2<usize>| {
        let p = pixels[y * width + x];
        (p[0], p[1], p[2])
    });
    let mut bytes = std::io::Cursor::new(Vec::new());
    Image::from_channels((width, height), channels)
        .write()
        .to_buffered(&mut bytes)
        .with_context(|| format!("encoding {}", path.display()))?;
    skysvd::container::write_atomic(path, bytes.get_ref())?;
    Ok(())
}

#[derive(clap::Args)]
pub struct BenchArgs {
    /// The model to benchmark (default: the cached built-in earth model).
    model: Option<PathBuf>,
    /// Atmosphere for the reference-path comparison (default: the model's, if a preset).
    #[arg(long)]
    atmosphere: Option<String>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The terrain cockpit view of docs/rendering.md (1280 × 720, 2000 m, sun 5° ahead) from the
/// model: whole frames (sky map, aerial volume, terrain), with and without the aerial
/// perspective, interleaved.
fn bench_terrain(model: &SkyModel) -> Result<()> {
    if model.aerial.is_none() {
        println!("terrain: the model has no aerial perspective (not timed)");
        return Ok(());
    }
    let t = Instant::now();
    let terrain = Terrain::heightfield(TerrainParams::default(), DEFAULT_ALBEDO)?;
    let build_ms = t.elapsed().as_secs_f64() * 1e3;
    let (h, sun) = (2000.0, 5f64.to_radians());
    let camera = Camera {
        yaw_rad: 0.0,
        pitch_rad: (-2f64).to_radians(),
        fov_rad: 80f64.to_radians(),
        projection: Projection::Perspective,
        width: 1280,
        height: 720,
    };
    let scene = Scene {
        sun_elevation_rad: sun,
        sun_azimuth_rad: (-15f64).to_radians(),
        sun_radiance: model.sun_radiance(h, sun),
        sun_disc: model.sun,
    };
    let mut map = model.sky_map(h, sun);
    let mut volume = AerialVolume::default();
    let (mut with_ms, mut without_ms) = (vec![], vec![]);
    for _ in 0..7 {
        for (aerial, times) in [(true, &mut with_ms), (false, &mut without_ms)] {
            let view = TerrainView {
                camera_x_m: 0.0,
                camera_y_m: -30e3,
                altitude_m: h,
                aerial,
                shadows: true,
            };
            let t = Instant::now();
            model.sky_map_into(h, sun, &mut map);
            model.aerial_volume_into(h, sun, &mut volume);
            std::hint::black_box(render_terrain_linear(
                model, &map, &volume, &scene, &camera, &terrain, &view,
            )?);
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    let (with, without) = (median(with_ms), median(without_ms));
    println!(
        "1280x720 terrain frame (2000 m, sun 5 deg, shadows; linear radiance): {with:.0} ms with aerial perspective, {without:.0} ms without (medians of 7, interleaved): ratio {:.2}; terrain grid built once in {build_ms:.0} ms",
        with / without
    );
    Ok(())
}

fn peak_memory_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

pub fn run_bench(args: BenchArgs) -> Result<()> {
    let model = match &args.model {
        Some(p) => SkyModel::load(p)?,
        None => SkyModel::from_bytes(
            "built-in earth model",
            crate::viewcmd::builtin_model(false)?,
        )?,
    };
    let (h, sun) = (7000.0, 20f64.to_radians());
    let mut map = model.sky_map(h, sun);
    let reconstruct: Vec<f64> = (0..300)
        .map(|i| {
            let t = Instant::now();
            model.sky_map_into(h + i as f64, sun, &mut map);
            t.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    let (mut irradiance, mut sh) = (vec![], vec![]);
    for i in 0..50 {
        let t = Instant::now();
        std::hint::black_box(map.irradiance([0.1 * i as f64, 0.3, 1.0], 0.2));
        irradiance.push(t.elapsed().as_secs_f64() * 1e6);
        let t = Instant::now();
        std::hint::black_box(map.sh9(0.2));
        sh.push(t.elapsed().as_secs_f64() * 1e6);
    }
    let camera = Camera {
        yaw_rad: 0.0,
        pitch_rad: 0.05,
        fov_rad: 70f64.to_radians(),
        projection: Projection::Perspective,
        width: 1920,
        height: 1080,
    };
    let scene = Scene {
        sun_elevation_rad: sun,
        sun_azimuth_rad: 0.0,
        sun_radiance: model.sun_radiance(h, sun),
        sun_disc: model.sun,
    };
    let curve = DisplayCurve::new();
    let scale = Exposure::Auto.scale(&map);
    // A display frame as an application makes it: sky map, then exposure, tone curve and
    // sRGB fused into the per-pixel pass, into a frame buffer reused from frame to frame.
    let mut frame = vec![];
    let (mut frame_ms, mut scalar_ms, mut linear_ms) = (vec![], vec![], vec![]);
    for _ in 0..30 {
        // The vector kernel, then the same frame without it (its reference path).
        for (kernel, times) in [
            (Kernel::Auto, &mut frame_ms),
            (Kernel::Scalar, &mut scalar_ms),
        ] {
            let t = Instant::now();
            model.sky_map_into(h, sun, &mut map);
            render_display_into(&map, &scene, &camera, scale, &curve, kernel, &mut frame)?;
            times.push(t.elapsed().as_secs_f64() * 1e3);
            std::hint::black_box(&frame);
        }
        // The linear-radiance image (what EXR output holds), allocated per call.
        let t = Instant::now();
        std::hint::black_box(render_linear(&map, &scene, &camera)?);
        linear_ms.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let atmosphere = args
        .atmosphere
        .clone()
        .unwrap_or_else(|| model.atmosphere_name.clone());
    let config = AtmosphereConfig::load(&atmosphere)
        .with_context(|| format!("reference atmosphere '{atmosphere}' (use --atmosphere)"))?;
    if config.hash() != model.atmosphere_hash {
        eprintln!(
            "warning: the model's '{}' atmosphere (hash {:016x}) differs from the reference '{atmosphere}' ({:016x}); the timing still holds, the pictures would differ",
            model.atmosphere_name,
            model.atmosphere_hash,
            config.hash()
        );
    }
    let engine = SkyEngine::new(config, &skysvd::progress::Silent)?;
    // The reference path on a 1/400 subsample (96 × 54 pixels of the same view), extrapolated.
    let sub = Camera {
        width: 96,
        height: 54,
        ..camera
    };
    let t = Instant::now();
    std::hint::black_box(render_reference(&engine, h, &scene, &sub)?);
    let reference_ms = t.elapsed().as_secs_f64() * 1e3 * (1920.0 * 1080.0) / (96.0 * 54.0);
    let frame = median(frame_ms);
    println!(
        "skysvd bench ({} terms, {}, {} threads)",
        model.terms_label(),
        model.precision.name(),
        rayon::current_num_threads()
    );
    println!(
        "sky-map reconstruction ({}x{}x3, L = {}): {:.1} us (median of 300)",
        model.axes.azimuth_count,
        model.axes.elevation_count,
        model.terms_label(),
        median(reconstruct)
    );
    println!(
        "lighting: sky irradiance {:.0} us, order-2 SH {:.0} us (medians of 50)",
        median(irradiance),
        median(sh)
    );
    println!("1920x1080 display frame from the model: {frame:.2} ms (sky map, lookup, sun, exposure, tone curve, sRGB; median of 30)");
    println!(
        "1920x1080 display frame, scalar path: {:.2} ms; linear-radiance image (as EXR holds): {:.2} ms (medians of 30)",
        median(scalar_ms),
        median(linear_ms)
    );
    println!(
        "1920x1080 frame by the reference path: {:.0} ms (extrapolated from a 96x54 subsample)",
        reference_ms
    );
    println!("reference / model: {:.0}x", reference_ms / frame);
    bench_terrain(&model)?;
    if let Some(mb) = peak_memory_mb() {
        println!("peak memory: {mb:.0} MB");
    }
    Ok(())
}
