//! CPU rendering: the runtime's renderer ([`skysvd_runtime::render`]), plus the same frame from
//! the physical reference path for comparisons.

pub use skysvd_runtime::render::*;

use crate::axes::TableAxes;
use crate::convention::{angles, relative_azimuth};
use crate::error::Result;
use crate::model::SkyMap;
use crate::scattering::Scratch;
use crate::sky::{SkyEngine, View};
use rayon::prelude::*;

/// The same frame from the physical reference path, per pixel (slow; for comparisons).
pub fn render_reference(
    engine: &SkyEngine,
    altitude_m: f64,
    scene: &Scene,
    camera: &Camera,
) -> Result<Vec<[f32; 3]>> {
    camera.validate()?;
    let sun = scene.sun_geometry();
    let horizon = engine.medium.bottom_radius_m / (engine.medium.bottom_radius_m + altitude_m);
    let mut pixels = vec![[0.0f32; 3]; camera.width * camera.height];
    pixels
        .par_chunks_mut(camera.width)
        .enumerate()
        .try_for_each_init(Scratch::default, |scratch, (y, row)| -> Result<()> {
            for (x, out) in row.iter_mut().enumerate() {
                let Some(d) = camera.pixel_direction(x, y) else {
                    continue;
                };
                let (bearing, elevation) = angles(d.map(|v| v as f64));
                let view = View {
                    altitude_m,
                    sun_elevation_rad: scene.sun_elevation_rad,
                    view_azimuth_rad: relative_azimuth(bearing, scene.sun_azimuth_rad),
                    view_elevation_rad: elevation,
                };
                let c = engine
                    .colour(&engine.spectral_radiance(&view, scratch)?)
                    .linear_srgb;
                *out = [c[0] as f32, c[1] as f32, c[2] as f32];
                if elevation > -(horizon.min(1.0).acos()) {
                    scene.add_sun_disc(out, d, &sun, 1.0);
                }
            }
            Ok(())
        })?;
    Ok(pixels)
}

/// A 64 × 64 sky map of the physical reference at one viewpoint and sun (the texel directions of
/// the default sky-map axes): what the reference path's auto exposure is keyed on, so that
/// every source of a render uses the one L98 rule of [`crate::display::sky_percentile`].
pub fn reference_sky_map(
    engine: &SkyEngine,
    altitude_m: f64,
    sun_elevation_rad: f64,
) -> Result<SkyMap> {
    let axes = TableAxes {
        altitude_count: 2,
        altitude_min_m: 0.0,
        altitude_max_m: engine.top_altitude_m(),
        sun_elevation_count: 2,
        sun_elevation_min_rad: -std::f64::consts::FRAC_PI_2,
        sun_elevation_max_rad: std::f64::consts::FRAC_PI_2,
        azimuth_count: 64,
        elevation_count: 64,
        bottom_radius_m: engine.medium.bottom_radius_m,
    };
    let texels: Vec<[f32; 3]> = (0..axes.directions())
        .into_par_iter()
        .map_init(Scratch::default, |scratch, k| -> Result<[f32; 3]> {
            let (j, i) = (k / axes.azimuth_count, k % axes.azimuth_count);
            let view = View {
                altitude_m,
                sun_elevation_rad,
                view_azimuth_rad: axes.azimuth_rad(i),
                view_elevation_rad: axes.elevation_rad(j, altitude_m),
            };
            let c = engine
                .colour(&engine.spectral_radiance(&view, scratch)?)
                .linear_srgb;
            Ok([c[0] as f32, c[1] as f32, c[2] as f32])
        })
        .collect::<Result<_>>()?;
    Ok(SkyMap {
        axes,
        altitude_m,
        sun_elevation_rad,
        values: texels.concat(),
    })
}
