//! CPU rendering: the runtime's renderer ([`skysvd_runtime::render`]), plus the same frame from
//! the physical reference path for comparisons.

pub use skysvd_runtime::render::*;

use crate::aerial::SurfaceLight;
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
    let sky = ReferenceSky::new(engine, altitude_m, scene);
    let mut pixels = vec![[0.0f32; 3]; camera.width * camera.height];
    pixels
        .par_chunks_mut(camera.width)
        .enumerate()
        .try_for_each_init(Scratch::default, |scratch, (y, row)| -> Result<()> {
            for (x, out) in row.iter_mut().enumerate() {
                if let Some(d) = camera.pixel_direction(x, y) {
                    *out = sky.pixel(d, scratch)?;
                }
            }
            Ok(())
        })?;
    Ok(pixels)
}

/// The reference sky of one viewpoint and sun, per direction: the sky's spectral radiance in
/// linear sRGB plus the sun's disc above the geometric horizon.
struct ReferenceSky<'a> {
    engine: &'a SkyEngine,
    altitude_m: f64,
    scene: &'a Scene,
    sun: SunGeometry,
    /// Elevation of the geometric horizon, rad (negative).
    horizon_rad: f64,
}

impl<'a> ReferenceSky<'a> {
    fn new(engine: &'a SkyEngine, altitude_m: f64, scene: &'a Scene) -> Self {
        let r = engine.medium.bottom_radius_m;
        ReferenceSky {
            engine,
            altitude_m,
            scene,
            sun: scene.sun_geometry(),
            horizon_rad: -(r / (r + altitude_m)).min(1.0).acos(),
        }
    }

    fn pixel(&self, d: [f32; 3], scratch: &mut Scratch) -> Result<[f32; 3]> {
        let (bearing, elevation) = angles(d.map(|v| v as f64));
        let view = View {
            altitude_m: self.altitude_m,
            sun_elevation_rad: self.scene.sun_elevation_rad,
            view_azimuth_rad: relative_azimuth(bearing, self.scene.sun_azimuth_rad),
            view_elevation_rad: elevation,
        };
        let c = self
            .engine
            .colour(&self.engine.spectral_radiance(&view, scratch)?)
            .linear_srgb;
        let mut out = [c[0] as f32, c[1] as f32, c[2] as f32];
        if elevation > self.horizon_rad {
            self.scene.add_sun_disc(&mut out, d, &self.sun, 1.0);
        }
        Ok(out)
    }
}

/// Nodes per axis of the reference's surface-light table (each a 64 × 64 reference sky map).
const REFERENCE_LIGHT_POINTS: usize = 3;

/// A terrain frame by the physical reference path (slow; small images): the same surface
/// points as [`terrain::render_terrain_linear`] (the runtime's ray march, normals, shadows and
/// local sun elevations), lit and fogged by the reference instead of the model: sun
/// irradiance from the spectral transmittance to the sun at each point
/// (`SkyEngine::sun_transmittance`), sky irradiance from the reference sky's SH
/// (`SkyMap::sh9(0.0)` of 64 × 64 [`reference_sky_map`]s, as a model stores them, on a 3 × 3
/// [`terrain::SurfaceLightTable`]), in-scatter and transmittance from
/// `SkyEngine::spectral_segment` per pixel; the reference sky where rays miss the ground.
pub fn render_terrain_reference(
    engine: &SkyEngine,
    scene: &Scene,
    camera: &Camera,
    ground: &terrain::Terrain,
    view: &terrain::TerrainView,
) -> Result<Vec<[f32; 3]>> {
    camera.validate()?;
    view.validate(ground)?;
    let radius_m = engine.medium.bottom_radius_m;
    let (lo, hi) = crate::sky::SUN_ELEVATION_RANGE_RAD;
    let solar = &engine.medium.solar_irradiance;
    // Sun light at a surface point: the spectral transmittance to the sun, through colour.
    let sun_light = |altitude_m: f64, sun_rad: f64| {
        let t_sun = engine.sun_transmittance(altitude_m, sun_rad.clamp(lo, hi));
        let transmitted: Vec<f64> = t_sun.iter().zip(solar).map(|(t, e)| t * e).collect();
        (
            engine.rgb_transmittance(&t_sun).map(|v| v as f32),
            engine.colour(&transmitted).linear_srgb.map(|v| v as f32),
        )
    };
    let light = terrain::SurfaceLightTable::new(
        ground,
        view,
        scene,
        radius_m,
        REFERENCE_LIGHT_POINTS,
        |h, sun| {
            let (sun_transmittance, sun_irradiance) = sun_light(h, sun);
            Ok(SurfaceLight {
                sun_transmittance,
                sun_irradiance,
                sky_sh9_sun_frame: reference_sky_map(engine, h, sun.clamp(lo, hi))?.sh9(0.0),
            })
        },
    )?;
    let sky = ReferenceSky::new(engine, view.altitude_m, scene);
    let mut pixels = vec![[0.0f32; 3]; camera.width * camera.height];
    pixels
        .par_chunks_mut(camera.width)
        .enumerate()
        .try_for_each_init(Scratch::default, |scratch, (y, row)| -> Result<()> {
            for (x, out) in row.iter_mut().enumerate() {
                let Some(d) = camera.pixel_direction(x, y) else {
                    continue;
                };
                let d64 = d.map(f64::from);
                let n = (d64[0] * d64[0] + d64[1] * d64[1] + d64[2] * d64[2]).sqrt();
                let Some(p) = view.surface_point(ground, scene, radius_m, d64.map(|v| v / n))
                else {
                    *out = sky.pixel(d, scratch)?;
                    continue;
                };
                // The table's sky SH; the sun exactly at the point.
                let mut surface_light = light.at(p.altitude_m, p.sun_elevation_rad);
                (
                    surface_light.sun_transmittance,
                    surface_light.sun_irradiance,
                ) = sun_light(p.altitude_m, p.sun_elevation_rad);
                let surface = terrain::surface_radiance(
                    ground.albedo,
                    surface_light.sun_irradiance,
                    p.sun_cosine,
                    surface_light.sky_irradiance(p.normal, scene.sun_azimuth_rad),
                );
                let segment = View {
                    altitude_m: view.altitude_m,
                    sun_elevation_rad: scene.sun_elevation_rad,
                    view_azimuth_rad: p.view_azimuth_rad,
                    view_elevation_rad: p.view_elevation_rad,
                };
                let distance = terrain::aerial_distance_m(
                    radius_m,
                    view.altitude_m,
                    p.view_elevation_rad,
                    p.distance_m,
                );
                let (inscatter, transmittance) =
                    engine.spectral_segment(&segment, distance, scratch)?;
                let l_in = engine.colour(&inscatter).linear_srgb;
                let t = engine.rgb_transmittance(&transmittance);
                *out = [0, 1, 2].map(|c| (surface[c] as f64 * t[c] + l_in[c]) as f32);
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
    Ok(SkyMap::new(
        axes,
        engine.medium.top_radius_m,
        altitude_m,
        sun_elevation_rad,
        texels.concat(),
    ))
}
