//! skysvd: physically based clear-sky radiance, tabulated and compressed by truncated SVD
//! for real-time display (after Yanagida, Iwasaki, Dobashi & Nishita).

// Numeric kernels index several per-wavelength arrays in lockstep, and the ray integrators take
// the ray's full geometry: index loops and long argument lists read better there.
#![allow(clippy::needless_range_loop, clippy::too_many_arguments)]

pub mod atmosphere;
pub mod geometry;
pub mod phase;
pub mod quadrature;
pub mod ray;
pub mod spectrum;
pub mod transmittance;

// The runtime's modules, re-exported so the solver, the CLI and its users see one library.
pub use skysvd_runtime::{
    aerial, axes, colour, conformance, container, convention, display, error, header, lighting,
    model, numbers, sun,
};
pub use skysvd_runtime::{Error, Result};

pub mod aerial_compress;
pub mod allocate;
pub mod bake;
pub mod budget;
pub mod compress;
pub mod conditions;
pub mod curve;
pub mod eval;
pub mod family;
pub mod multiple;
pub mod plot;
pub mod progress;
pub mod render;
pub mod scattering;
pub mod sky;
pub mod table;
