//! Aerial perspective: the air between the eye and a surface at a finite distance d,
//!
//!   L_seen = L_surface · T(x, x_d) + L_in(x, x_d),
//!
//! with T the segment's transmittance and L_in the light it scatters toward the eye, all
//! orders (docs/aerial-perspective.md); and the light that reaches a surface point at its own
//! altitude (sun transmittance, sky irradiance).
//!
//! ```no_run
//! use skysvd_runtime::SkyModel;
//! let model = SkyModel::load(std::path::Path::new("earth.skysvd"))?;
//! let (h, sun) = (2000.0, 5f64.to_radians());
//! // Per frame: the sky map and the aerial volume of the viewpoint …
//! let map = model.sky_map(h, sun);
//! let volume = model.aerial_volume(h, sun).expect("the model has an aerial perspective");
//! // … then per pixel: a ridge 40 km away toward the sun, 1° below the horizontal.
//! let ap = volume.aerial_perspective(&map, 0.0, -1f64.to_radians(), 40e3);
//! let surface = [0.05f32, 0.04, 0.03]; // the ridge's own radiance
//! let seen: Vec<f32> = (0..3).map(|c| surface[c] * ap.transmittance[c] + ap.inscatter[c]).collect();
//! # Ok::<(), skysvd_runtime::Error>(())
//! ```
mod axes;
mod cubic;
mod light;
mod model;
mod transmittance;

pub use axes::{AerialAxes, DISTANCE_MAPPING};
pub use light::{rotate_sh9_about_up, SurfaceLight};
pub use model::{inscatter, AerialModel, AerialPerspective, AerialVolume, Blend};
pub use transmittance::{
    xyz_to_rgb_transmittance, RowGeometry, TransmittanceAxes, TransmittanceModel,
    TransmittanceVolume, MAX_OPTICAL_DEPTH, NODE_MAPPING, ROW_MAPPING,
};
