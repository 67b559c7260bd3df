//! skysvd-runtime: the part of skysvd a renderer links. It reads a compressed sky model
//! (`.skysvd`), reconstructs the sky map for a viewpoint altitude and sun elevation (the
//! paper's Σ s_k t_k), looks up directions, the sun disc and the light the sky casts on a scene
//! (irradiance, spherical harmonics), and renders frames on the CPU. No solver, image codec or
//! configuration parser comes with it.
//!
//! ```no_run
//! use skysvd_runtime::SkyModel;
//! let model = SkyModel::load(std::path::Path::new("earth.skysvd"))?;
//! let map = model.sky_map(7000.0, 20f64.to_radians()); // per frame, ≈ 0.1 ms
//! let zenith = map.radiance(0.0, std::f64::consts::FRAC_PI_2); // W·m⁻²·sr⁻¹, linear sRGB
//! let ambient = map.sh9(0.0); // order-2 SH of the sky, world frame, sun due north
//! # Ok::<(), skysvd_runtime::Error>(())
//! ```
//!
//! Angles follow [`convention`]: bearings clockwise from north, azimuths relative to the sun.

// Kernels index per-channel arrays in lockstep: index loops read better there.
#![allow(clippy::needless_range_loop)]

pub mod aerial;
pub mod axes;
pub mod colour;
pub mod conditions;
pub mod conformance;
pub mod container;
pub mod convention;
pub mod display;
pub mod error;
pub mod geometry;
pub mod header;
pub mod lighting;
pub mod model;
pub mod numbers;
pub mod render;
pub mod sun;

pub use error::{Error, Result};
pub use model::{SkyMap, SkyModel};
