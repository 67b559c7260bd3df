//! The runtime as a renderer uses it: load a model, reconstruct the sky for a viewpoint and a
//! sun, and take what a frame needs from it — sky radiance, the sun, ambient light and a
//! display frame.
//!
//! `cargo run --release -p skysvd-runtime --example sky -- earth.skysvd [frame.ppm]`

use skysvd_runtime::convention::direction;
use skysvd_runtime::lighting::sh9_irradiance;
use skysvd_runtime::render::{
    render_display_into, Camera, DisplayCurve, Exposure, Kernel, Projection, Scene,
};
use skysvd_runtime::SkyModel;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(path) = args.first() else {
        eprintln!("usage: sky MODEL.skysvd [frame.ppm]");
        return ExitCode::from(2);
    };
    match run(path, args.get(1)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(path: &str, frame_path: Option<&String>) -> Result<(), Box<dyn std::error::Error>> {
    let model = SkyModel::load(std::path::Path::new(path))?;
    // A viewpoint 1 km up, the sun 20° high in the south-east (bearing 135°).
    let (altitude_m, sun_elevation_rad, sun_azimuth_rad) =
        (1000.0, 20f64.to_radians(), 135f64.to_radians());
    let map = model.sky_map(altitude_m, sun_elevation_rad); // once per frame
    let zenith = map.radiance(0.0, std::f64::consts::FRAC_PI_2);
    let toward_sun = map.radiance(0.0, 0.02);
    let away = map.radiance(std::f64::consts::PI, 0.02);
    println!(
        "model: {} terms, {} x {} sky map",
        model.terms_label(),
        map.axes.elevation_count,
        map.axes.azimuth_count
    );
    println!("zenith radiance      {zenith:?} W m^-2 sr^-1");
    println!("horizon toward sun   {toward_sun:?}");
    println!("horizon away         {away:?}");
    println!(
        "sun disc centre      {:?}",
        model.sun_radiance(altitude_m, sun_elevation_rad)
    );
    let sun_e = model.sun_irradiance(altitude_m, sun_elevation_rad);
    println!("sun irradiance       {sun_e:?} W m^-2 (facing the sun)");
    // Ambient light for the rest of the scene: the sky's SH, then irradiance on any normal.
    let up = [0.0, 0.0, 1.0];
    let sh = map.sh9(sun_azimuth_rad);
    println!(
        "sky irradiance (up)  {:?} exact, {:?} from SH",
        map.irradiance(up, sun_azimuth_rad),
        sh9_irradiance(&sh, up)
    );
    let facing_sun = direction(sun_azimuth_rad, 0.0);
    println!(
        "sky irradiance on a wall facing the sun {:?}",
        map.irradiance(facing_sun, sun_azimuth_rad)
    );
    // A display frame, auto exposure (L98), looking toward the sun.
    let scene = Scene {
        sun_elevation_rad,
        sun_azimuth_rad,
        sun_radiance: model.sun_radiance(altitude_m, sun_elevation_rad),
        sun_disc: model.sun,
    };
    let camera = Camera {
        yaw_rad: sun_azimuth_rad,
        pitch_rad: 0.2,
        fov_rad: 70f64.to_radians(),
        projection: Projection::Perspective,
        width: 320,
        height: 180,
    };
    let (curve, mut frame) = (DisplayCurve::new(), Vec::new());
    render_display_into(
        &map,
        &scene,
        &camera,
        Exposure::Auto.scale(&map),
        &curve,
        Kernel::Auto,
        &mut frame,
    )?;
    if let Some(out) = frame_path {
        let mut ppm = format!("P6\n{} {}\n255\n", camera.width, camera.height).into_bytes();
        ppm.extend(frame.iter().flatten());
        std::fs::write(out, ppm)?;
        println!("wrote {out}");
    }
    Ok(())
}
