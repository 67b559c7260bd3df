//! skysvd: physically based clear-sky radiance, tabulated and compressed by truncated SVD
//! for real-time display (after Yanagida, Iwasaki, Dobashi & Nishita).

pub mod atmosphere;
pub mod error;
pub mod geometry;
pub mod phase;
pub mod quadrature;
pub mod ray;
pub mod spectrum;
pub mod transmittance;

pub use error::{Error, Result};
pub mod multiple;
pub mod progress;
pub mod scattering;
pub mod sky;
pub mod axes;
pub mod bake;
pub mod container;
pub mod table;
pub mod compress;
pub mod display;
pub mod eval;
pub mod model;
pub mod plot;
pub mod render;
