//! Atmosphere descriptions: the TOML schema (documented key by key in `docs/atmosphere.md`),
//! the built-in presets, validation, and the sampled [`Medium`] the solvers work on.

use crate::error::{Error, Result};
use crate::phase::PhaseFunction;
pub use crate::phase::PhaseSpec;
use crate::spectrum::{self, ColourConverter, Tabulated};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A spectral quantity in an atmosphere file: a constant, a power law in wavelength,
/// a table, or a bundled dataset times a scale.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(untagged, deny_unknown_fields)]
pub enum SpectralValue {
    Constant(f64),
    /// `coefficient · (λ / 1 µm)^(−exponent)`.
    PowerLaw {
        coefficient: f64,
        exponent: f64,
    },
    /// Linear interpolation in a table; every sampled wavelength must lie inside it.
    Table {
        wavelengths_nm: Vec<f64>,
        values: Vec<f64>,
    },
    /// `scale · dataset(λ)` for a dataset bundled with skysvd (see `spectrum::dataset`).
    Dataset {
        dataset: String,
        scale: f64,
    },
}

impl SpectralValue {
    /// `k` times this quantity, in the same form.
    pub fn scaled(&self, k: f64) -> SpectralValue {
        match self {
            SpectralValue::Constant(c) => SpectralValue::Constant(c * k),
            SpectralValue::PowerLaw {
                coefficient,
                exponent,
            } => SpectralValue::PowerLaw {
                coefficient: coefficient * k,
                exponent: *exponent,
            },
            SpectralValue::Table {
                wavelengths_nm,
                values,
            } => SpectralValue::Table {
                wavelengths_nm: wavelengths_nm.clone(),
                values: values.iter().map(|v| v * k).collect(),
            },
            SpectralValue::Dataset { dataset, scale } => SpectralValue::Dataset {
                dataset: dataset.clone(),
                scale: scale * k,
            },
        }
    }
}

/// Solar spectral irradiance at the top of the atmosphere.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum SolarIrradiance {
    /// Constant W·m⁻²·nm⁻¹ (1.0 makes radiances "per unit irradiance").
    Constant(f64),
    /// A bundled spectrum by name: `"astm-g173"`.
    Named(String),
    Table {
        wavelengths_nm: Vec<f64>,
        values: Vec<f64>,
    },
}

/// Vertical density profile of a constituent, relative to the value its coefficients are given at.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum DensityProfile {
    /// exp(−h / H): coefficients are the sea-level values.
    Exponential { scale_height_m: f64 },
    /// Linear between the points, constant beyond the first and last.
    PiecewiseLinear {
        altitudes_m: Vec<f64>,
        values: Vec<f64>,
    },
}

impl DensityProfile {
    /// Relative density at altitude `altitude_m` (dimensionless).
    #[inline]
    pub fn at(&self, altitude_m: f64) -> f64 {
        match self {
            DensityProfile::Exponential { scale_height_m } => (-altitude_m / scale_height_m).exp(),
            DensityProfile::PiecewiseLinear {
                altitudes_m,
                values,
            } => {
                let n = altitudes_m.len();
                if altitude_m <= altitudes_m[0] {
                    return values[0];
                }
                if altitude_m >= altitudes_m[n - 1] {
                    return values[n - 1];
                }
                let i = altitudes_m
                    .partition_point(|&a| a <= altitude_m)
                    .clamp(1, n - 1);
                let f = (altitude_m - altitudes_m[i - 1]) / (altitudes_m[i] - altitudes_m[i - 1]);
                values[i - 1] * (1.0 - f) + values[i] * f
            }
        }
    }

    /// Altitudes where the profile is not smooth (quadrature splits its panels there).
    pub fn breakpoints_m(&self) -> &[f64] {
        match self {
            DensityProfile::Exponential { .. } => &[],
            DensityProfile::PiecewiseLinear { altitudes_m, .. } => altitudes_m,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Constituent {
    pub name: String,
    pub density: DensityProfile,
    /// Scattering coefficient where the density is 1, m⁻¹.
    pub scattering_per_m: SpectralValue,
    /// Absorption coefficient where the density is 1, m⁻¹.
    pub absorption_per_m: SpectralValue,
    pub phase: PhaseSpec,
}

/// Numerical settings. Defaults suit the built-in presets.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Sampling {
    /// Wavelengths at which the spectral solution is computed, nm (increasing).
    pub wavelengths_nm: Vec<f64>,
    /// Highest scattering order summed; 0 = iterate until an order adds less than `order_tolerance`.
    pub max_scattering_order: u32,
    /// Relative energy below which an order ends the iteration (with `max_scattering_order = 0`).
    pub order_tolerance: f64,
    /// Gauss–Legendre points per altitude panel along a view ray (the reference path).
    pub ray_points_per_panel: usize,
    /// Gauss–Legendre points per panel for rays traced while solving multiple scattering.
    pub solver_points_per_panel: usize,
    /// Incoming-direction quadrature at each solver node: elevations above / below the horizon
    /// and azimuths over the half circle.
    pub sphere_sky_elevations: usize,
    pub sphere_ground_elevations: usize,
    pub sphere_azimuths: usize,
    /// Resolution of the multiple-scattering source table (radius, cos sun zenith,
    /// cos view zenith, view azimuth relative to the sun).
    pub source_radii: usize,
    pub source_sun_cosines: usize,
    pub source_view_cosines: usize,
    pub source_azimuths: usize,
}

impl Default for Sampling {
    fn default() -> Self {
        Sampling {
            wavelengths_nm: vec![],
            max_scattering_order: 0,
            order_tolerance: 1e-3,
            ray_points_per_panel: 6,
            solver_points_per_panel: 3,
            sphere_sky_elevations: 14,
            sphere_ground_elevations: 6,
            sphere_azimuths: 12,
            source_radii: 14,
            source_sun_cosines: 24,
            source_view_cosines: 24,
            source_azimuths: 12,
        }
    }
}

/// An atmosphere as written in a TOML file.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AtmosphereConfig {
    pub name: String,
    pub bottom_radius_m: f64,
    pub top_radius_m: f64,
    #[serde(default = "zero_value")]
    pub ground_albedo: SpectralValue,
    pub solar_irradiance: SolarIrradiance,
    #[serde(default)]
    pub sampling: Sampling,
    #[serde(default)]
    pub constituents: Vec<Constituent>,
}

fn zero_value() -> SpectralValue {
    SpectralValue::Constant(0.0)
}

/// Documented bounds of the physical inputs (docs/atmosphere.md, docs/reliability.md): wide
/// enough for any planet-like atmosphere, tight enough that every sum and product of the solve
/// stays finite and its memory bounded.
pub mod bounds {
    /// Planet radius, m: 1 m to 10¹⁰ m (Jupiter is 7·10⁷ m; the physics tests use a planet
    /// 100 times the Earth's as a plane-parallel atmosphere).
    pub const BOTTOM_RADIUS_M: (f64, f64) = (1.0, 1e10);
    /// Atmosphere thickness `top_radius_m − bottom_radius_m`, m: at most 1000 km.
    pub const MAX_THICKNESS_M: f64 = 1e6;
    /// Sampled wavelengths: at most 1000.
    pub const MAX_WAVELENGTHS: usize = 1000;
    /// Solar spectral irradiance, W·m⁻²·nm⁻¹: at most 1000 (the Sun's peak is ~2).
    pub const MAX_SOLAR_IRRADIANCE: f64 = 1e3;
    /// Scattering and absorption coefficients at density 1, m⁻¹: at most 1 (dense fog ~0.05).
    pub const MAX_COEFFICIENT_PER_M: f64 = 1.0;
    /// Exponential scale heights, m.
    pub const SCALE_HEIGHT_M: (f64, f64) = (1.0, 1e7);
    /// Piecewise-linear relative densities: at most 1000.
    pub const MAX_RELATIVE_DENSITY: f64 = 1e3;
    /// Phase asymmetry |g|: at most 0.999 (the Henyey–Greenstein peak stays below 10⁵ sr⁻¹).
    pub const MAX_ASYMMETRY: f64 = 0.999;
    /// Largest atmosphere file read, bytes.
    pub const MAX_FILE_BYTES: u64 = 4 << 20;
}

/// Names of the built-in atmospheres.
pub const PRESETS: [&str; 3] = ["earth", "paper", "rayleigh"];

fn preset_text(name: &str) -> Option<&'static str> {
    match name {
        "earth" => Some(include_str!("../presets/earth.toml")),
        "paper" => Some(include_str!("../presets/paper.toml")),
        "rayleigh" => Some(include_str!("../presets/rayleigh.toml")),
        _ => None,
    }
}

impl AtmosphereConfig {
    /// Parses and validates TOML text; `source_name` names it in errors.
    pub fn from_toml(text: &str, source_name: &str) -> Result<Self> {
        let config: AtmosphereConfig = toml::from_str(text).map_err(|e| {
            let key = e
                .span()
                .map(|s| {
                    let line = text[..s.start].matches('\n').count() + 1;
                    format!("line {line}")
                })
                .unwrap_or_else(|| "file".into());
            Error::config(source_name, &key, e.message().to_string())
        })?;
        config.validate(source_name)?;
        Ok(config)
    }

    /// A built-in preset by name.
    pub fn preset(name: &str) -> Result<Self> {
        let text = preset_text(name).ok_or_else(|| {
            Error::config(
                name,
                "preset",
                format!("unknown preset (known: {})", PRESETS.join(", ")),
            )
        })?;
        Self::from_toml(text, &format!("preset '{name}'"))
    }

    /// A preset name, or the path of a TOML file.
    pub fn load(preset_or_path: &str) -> Result<Self> {
        if let Some(text) = preset_text(preset_or_path) {
            return Self::from_toml(text, &format!("preset '{preset_or_path}'"));
        }
        let path = Path::new(preset_or_path);
        if !path.exists() && !preset_or_path.ends_with(".toml") {
            return Err(Error::config(
                preset_or_path,
                "atmosphere",
                format!(
                    "neither a preset ({}) nor an existing file",
                    PRESETS.join(", ")
                ),
            ));
        }
        let text = read_limited(path, bounds::MAX_FILE_BYTES).map_err(|e| Error::io(path, e))?;
        Self::from_toml(&text, preset_or_path)
    }

    /// Checks every value against its documented bounds ([`bounds`]); errors name the key.
    pub fn validate(&self, src: &str) -> Result<()> {
        use crate::numbers::num;
        let err = |key: &str, reason: String| Err(Error::config(src, key, reason));
        if self.name.trim().is_empty() {
            return err("name", "must not be empty".into());
        }
        let (lo, hi) = bounds::BOTTOM_RADIUS_M;
        if !(self.bottom_radius_m.is_finite() && (lo..=hi).contains(&self.bottom_radius_m)) {
            return err(
                "bottom_radius_m",
                format!(
                    "must lie in {}..={} m (got {})",
                    num(lo),
                    num(hi),
                    num(self.bottom_radius_m)
                ),
            );
        }
        let thickness = self.top_radius_m - self.bottom_radius_m;
        if !(self.top_radius_m.is_finite()
            && thickness > 0.0
            && thickness <= bounds::MAX_THICKNESS_M)
        {
            return err(
                "top_radius_m",
                format!(
                    "must exceed bottom_radius_m = {} by at most {} m (got {})",
                    num(self.bottom_radius_m),
                    num(bounds::MAX_THICKNESS_M),
                    num(self.top_radius_m)
                ),
            );
        }
        let s = &self.sampling;
        if s.wavelengths_nm.is_empty() {
            return err(
                "sampling.wavelengths_nm",
                "the wavelength list is empty".into(),
            );
        }
        if s.wavelengths_nm.len() > bounds::MAX_WAVELENGTHS {
            return err(
                "sampling.wavelengths_nm",
                format!(
                    "{} wavelengths: at most {} are allowed",
                    s.wavelengths_nm.len(),
                    bounds::MAX_WAVELENGTHS
                ),
            );
        }
        for (i, w) in s.wavelengths_nm.iter().enumerate() {
            if !(w.is_finite() && (360.0..=830.0).contains(w)) {
                return err(
                    &format!("sampling.wavelengths_nm[{i}]"),
                    format!("must lie in 360-830 nm (got {})", num(*w)),
                );
            }
            if i > 0 && *w <= s.wavelengths_nm[i - 1] {
                return err(
                    &format!("sampling.wavelengths_nm[{i}]"),
                    "wavelengths must increase".into(),
                );
            }
        }
        if s.max_scattering_order > 200 {
            return err(
                "sampling.max_scattering_order",
                "must be at most 200".into(),
            );
        }
        if !(s.order_tolerance.is_finite() && s.order_tolerance > 0.0 && s.order_tolerance < 1.0) {
            return err(
                "sampling.order_tolerance",
                format!("must lie in (0, 1) (got {})", num(s.order_tolerance)),
            );
        }
        let counts = [
            ("ray_points_per_panel", s.ray_points_per_panel, 1, 64),
            ("solver_points_per_panel", s.solver_points_per_panel, 1, 64),
            ("sphere_sky_elevations", s.sphere_sky_elevations, 2, 256),
            (
                "sphere_ground_elevations",
                s.sphere_ground_elevations,
                1,
                256,
            ),
            ("sphere_azimuths", s.sphere_azimuths, 2, 512),
            ("source_radii", s.source_radii, 2, 256),
            ("source_sun_cosines", s.source_sun_cosines, 2, 256),
            ("source_view_cosines", s.source_view_cosines, 2, 256),
            ("source_azimuths", s.source_azimuths, 2, 256),
        ];
        for (key, v, lo, hi) in counts {
            if v < lo || v > hi {
                return err(
                    &format!("sampling.{key}"),
                    format!("must lie in {lo}..={hi} (got {v})"),
                );
            }
        }
        check_spectral(
            src,
            "ground_albedo",
            &self.ground_albedo,
            &s.wavelengths_nm,
            1.0,
            "",
        )?;
        match &self.solar_irradiance {
            SolarIrradiance::Constant(v)
                if !(v.is_finite() && *v > 0.0 && *v <= bounds::MAX_SOLAR_IRRADIANCE) =>
            {
                return err(
                    "solar_irradiance",
                    format!(
                        "must lie in (0, {}] W m^-2 nm^-1 (got {})",
                        num(bounds::MAX_SOLAR_IRRADIANCE),
                        num(*v)
                    ),
                );
            }
            SolarIrradiance::Named(n) if n != "astm-g173" => {
                return err(
                    "solar_irradiance",
                    format!("unknown spectrum '{n}' (known: astm-g173)"),
                );
            }
            SolarIrradiance::Table {
                wavelengths_nm,
                values,
            } => {
                check_table(
                    src,
                    "solar_irradiance",
                    wavelengths_nm,
                    values,
                    &s.wavelengths_nm,
                )?;
                if let Some(v) = values
                    .iter()
                    .find(|v| !(0.0..=bounds::MAX_SOLAR_IRRADIANCE).contains(*v))
                {
                    return err(
                        "solar_irradiance",
                        format!(
                            "values must lie in 0..={} W m^-2 nm^-1 (got {})",
                            num(bounds::MAX_SOLAR_IRRADIANCE),
                            num(*v)
                        ),
                    );
                }
            }
            _ => {}
        }
        if self.constituents.is_empty() {
            return err("constituents", "at least one constituent is needed".into());
        }
        for (i, c) in self.constituents.iter().enumerate() {
            let key = |k: &str| format!("constituents[{i}].{k}");
            match &c.density {
                DensityProfile::Exponential { scale_height_m } => {
                    let (lo, hi) = bounds::SCALE_HEIGHT_M;
                    if !(scale_height_m.is_finite() && (lo..=hi).contains(scale_height_m)) {
                        return err(
                            &key("density.scale_height_m"),
                            format!(
                                "must lie in {}..={} m (got {})",
                                num(lo),
                                num(hi),
                                num(*scale_height_m)
                            ),
                        );
                    }
                }
                DensityProfile::PiecewiseLinear {
                    altitudes_m,
                    values,
                } => {
                    if altitudes_m.is_empty() || altitudes_m.len() != values.len() {
                        return err(
                            &key("density"),
                            "altitudes_m and values must be non-empty and of equal length".into(),
                        );
                    }
                    if altitudes_m
                        .windows(2)
                        .any(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater))
                        || altitudes_m.iter().any(|a| !a.is_finite())
                    {
                        return err(
                            &key("density.altitudes_m"),
                            "must be finite and increasing".into(),
                        );
                    }
                    if let Some(v) = values
                        .iter()
                        .find(|v| !(0.0..=bounds::MAX_RELATIVE_DENSITY).contains(*v))
                    {
                        return err(
                            &key("density.values"),
                            format!(
                                "must lie in 0..={} (got {})",
                                num(bounds::MAX_RELATIVE_DENSITY),
                                num(*v)
                            ),
                        );
                    }
                }
            }
            check_spectral(
                src,
                &key("scattering_per_m"),
                &c.scattering_per_m,
                &s.wavelengths_nm,
                bounds::MAX_COEFFICIENT_PER_M,
                " m^-1",
            )?;
            check_spectral(
                src,
                &key("absorption_per_m"),
                &c.absorption_per_m,
                &s.wavelengths_nm,
                bounds::MAX_COEFFICIENT_PER_M,
                " m^-1",
            )?;
            match c.phase {
                PhaseSpec::HenyeyGreenstein { g } | PhaseSpec::CornetteShanks { g }
                    if !(g.is_finite() && g.abs() <= bounds::MAX_ASYMMETRY) =>
                {
                    return err(
                        &key("phase.g"),
                        format!(
                            "|g| must be at most {} (got {})",
                            bounds::MAX_ASYMMETRY,
                            num(g)
                        ),
                    );
                }
                _ => {}
            }
        }
        Ok(())
    }

    /// A stable 64-bit FNV-1a hash of the canonical TOML form: identifies the atmosphere a
    /// table or model was baked from.
    pub fn hash(&self) -> u64 {
        let text = toml::to_string(self).unwrap_or_default();
        text.bytes().fold(0xcbf29ce484222325u64, |h, b| {
            (h ^ b as u64).wrapping_mul(0x100000001b3)
        })
    }

    /// Canonical TOML text (stored in table files so a table says what it was baked from).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }
}

fn check_table(src: &str, key: &str, wl: &[f64], values: &[f64], sampled: &[f64]) -> Result<()> {
    if wl.is_empty() || wl.len() != values.len() {
        return Err(Error::config(
            src,
            key,
            "wavelengths_nm and values must be non-empty and of equal length",
        ));
    }
    if wl
        .windows(2)
        .any(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater))
    {
        return Err(Error::config(src, key, "wavelengths_nm must increase"));
    }
    if values.iter().any(|v| !v.is_finite()) {
        return Err(Error::config(src, key, "values must be finite"));
    }
    if let Some(w) = sampled
        .iter()
        .find(|w| **w < wl[0] || **w > wl[wl.len() - 1])
    {
        return Err(Error::config(
            src,
            key,
            format!(
                "table covers {}-{} nm but {w} nm is sampled",
                wl[0],
                wl[wl.len() - 1]
            ),
        ));
    }
    Ok(())
}

fn check_spectral(
    src: &str,
    key: &str,
    v: &SpectralValue,
    sampled: &[f64],
    max: f64,
    unit: &str,
) -> Result<()> {
    use crate::numbers::num;
    if let SpectralValue::Table {
        wavelengths_nm,
        values,
    } = v
    {
        check_table(src, key, wavelengths_nm, values, sampled)?;
    }
    if let SpectralValue::Dataset { dataset, scale } = v {
        spectrum::dataset(dataset).map_err(|e| Error::config(src, key, e.to_string()))?;
        if !scale.is_finite() {
            return Err(Error::config(src, key, "scale must be finite"));
        }
    }
    if let SpectralValue::PowerLaw {
        coefficient,
        exponent,
    } = v
    {
        if !coefficient.is_finite() || !exponent.is_finite() {
            return Err(Error::config(
                src,
                key,
                "coefficient and exponent must be finite",
            ));
        }
    }
    for w in sampled {
        let x = sample(v, *w);
        let reason = if x.is_nan() {
            Some(format!("is not a number at {} nm", num(*w)))
        } else if x.is_infinite() {
            Some(format!("is infinite at {} nm", num(*w)))
        } else if x < 0.0 {
            Some(format!(
                "must not be negative (got {} at {} nm)",
                num(x),
                num(*w)
            ))
        } else if x > max {
            Some(format!(
                "must not exceed {}{unit} (got {} at {} nm)",
                num(max),
                num(x),
                num(*w)
            ))
        } else {
            None
        };
        if let Some(reason) = reason {
            return Err(Error::config(src, key, reason));
        }
    }
    Ok(())
}

/// Reads at most `limit` bytes of UTF-8 text; a longer input (e.g. /dev/zero) is an error.
fn read_limited(path: &Path, limit: u64) -> std::io::Result<String> {
    use std::io::Read;
    let mut bytes = Vec::new();
    std::fs::File::open(path)?
        .take(limit + 1)
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("larger than {} bytes: not an atmosphere file", limit),
        ));
    }
    String::from_utf8(bytes)
        .map_err(|_| std::io::Error::new(std::io::ErrorKind::InvalidData, "not UTF-8 text"))
}

/// Value of a spectral quantity at one wavelength (NaN outside a table's or dataset's range;
/// the sampled wavelengths of a validated file are inside).
pub(crate) fn sample(v: &SpectralValue, wavelength_nm: f64) -> f64 {
    match v {
        SpectralValue::Constant(c) => *c,
        SpectralValue::PowerLaw {
            coefficient,
            exponent,
        } => coefficient * (wavelength_nm / 1000.0).powf(-exponent),
        SpectralValue::Table {
            wavelengths_nm,
            values,
        } => Tabulated {
            wavelengths_nm: wavelengths_nm.clone(),
            values: values.clone(),
        }
        .at(wavelength_nm)
        .unwrap_or(f64::NAN),
        SpectralValue::Dataset { dataset, scale } => spectrum::dataset(dataset)
            .ok()
            .and_then(|t| t.at(wavelength_nm))
            .map_or(f64::NAN, |x| x * scale),
    }
}

/// One constituent sampled at the solver's wavelengths.
#[derive(Debug, Clone)]
pub struct SampledConstituent {
    pub name: String,
    pub density: DensityProfile,
    /// Scattering coefficient per wavelength where density = 1, m⁻¹.
    pub scattering_per_m: Vec<f64>,
    /// Extinction (scattering + absorption) per wavelength where density = 1, m⁻¹.
    pub extinction_per_m: Vec<f64>,
    pub phase: PhaseFunction,
}

impl SampledConstituent {
    pub fn scatters(&self) -> bool {
        self.scattering_per_m.iter().any(|&s| s > 0.0)
    }
}

/// The atmosphere sampled at its wavelengths: what every solver works on.
#[derive(Debug, Clone)]
pub struct Medium {
    pub config: AtmosphereConfig,
    pub bottom_radius_m: f64,
    pub top_radius_m: f64,
    pub wavelengths_nm: Vec<f64>,
    pub constituents: Vec<SampledConstituent>,
    /// Indices into `constituents` of those that scatter (the multiple-scattering solver keeps
    /// one phase-convolved radiance per scatterer).
    pub scatterers: Vec<usize>,
    pub ground_albedo: Vec<f64>,
    /// Solar spectral irradiance at the top of the atmosphere, W·m⁻²·nm⁻¹.
    pub solar_irradiance: Vec<f64>,
    /// Altitudes at which ray quadrature panels are split, m.
    pub panel_altitudes_m: Vec<f64>,
    pub colour: ColourConverter,
}

/// Half-width of the triangular band over which the solar spectrum is averaged per sample, nm.
pub const SOLAR_BAND_HALF_WIDTH_NM: f64 = 10.0;

pub use skysvd_runtime::sun::SUN_ANGULAR_RADIUS_RAD;

impl Medium {
    pub fn new(config: AtmosphereConfig) -> Result<Self> {
        config.validate(&config.name)?;
        let wl = config.sampling.wavelengths_nm.clone();
        let solar_irradiance = match &config.solar_irradiance {
            SolarIrradiance::Constant(c) => vec![*c; wl.len()],
            SolarIrradiance::Named(_) => {
                let table = spectrum::astm_g173_extraterrestrial();
                // A fixed 10 nm triangular band per sample: the value at a wavelength does not
                // depend on which other wavelengths are sampled.
                wl.iter()
                    .map(|w| {
                        table
                            .hat_average(*w, SOLAR_BAND_HALF_WIDTH_NM)
                            .unwrap_or(f64::NAN)
                    })
                    .collect()
            }
            SolarIrradiance::Table {
                wavelengths_nm,
                values,
            } => {
                let t = Tabulated {
                    wavelengths_nm: wavelengths_nm.clone(),
                    values: values.clone(),
                };
                wl.iter().map(|w| t.at(*w).unwrap_or(f64::NAN)).collect()
            }
        };
        let constituents: Vec<SampledConstituent> = config
            .constituents
            .iter()
            .map(|c| {
                let scattering: Vec<f64> =
                    wl.iter().map(|w| sample(&c.scattering_per_m, *w)).collect();
                let extinction = wl
                    .iter()
                    .zip(&scattering)
                    .map(|(w, s)| s + sample(&c.absorption_per_m, *w))
                    .collect();
                SampledConstituent {
                    name: c.name.clone(),
                    density: c.density.clone(),
                    scattering_per_m: scattering,
                    extinction_per_m: extinction,
                    phase: PhaseFunction::from_spec(&c.phase),
                }
            })
            .collect();
        let scatterers = (0..constituents.len())
            .filter(|&i| constituents[i].scatters())
            .collect();
        let top_altitude = config.top_radius_m - config.bottom_radius_m;
        let mut panel_altitudes_m: Vec<f64> = Vec::new();
        // Levels doubling from 250 m: every panel spans at most a factor 2 in altitude, which
        // Gauss–Legendre integrates to high accuracy for exponential profiles.
        let mut h = 250.0;
        while h < top_altitude {
            panel_altitudes_m.push(h);
            h *= 2.0;
        }
        for c in &constituents {
            panel_altitudes_m.extend(
                c.density
                    .breakpoints_m()
                    .iter()
                    .filter(|a| **a > 0.0 && **a < top_altitude),
            );
        }
        panel_altitudes_m.sort_by(f64::total_cmp);
        panel_altitudes_m.dedup_by(|a, b| (*a - *b).abs() < 1.0);
        Ok(Medium {
            bottom_radius_m: config.bottom_radius_m,
            top_radius_m: config.top_radius_m,
            ground_albedo: wl
                .iter()
                .map(|w| sample(&config.ground_albedo, *w))
                .collect(),
            colour: ColourConverter::new(&wl),
            wavelengths_nm: wl,
            constituents,
            scatterers,
            solar_irradiance,
            panel_altitudes_m,
            config,
        })
    }

    pub fn wavelength_count(&self) -> usize {
        self.wavelengths_nm.len()
    }

    /// Optical depth at wavelength index `l` of a path with the given columns (m):
    /// τ = Σ_i σ_i(λ) C_i.
    #[inline]
    pub fn optical_depth(&self, columns_m: &[f64], l: usize) -> f64 {
        self.constituents
            .iter()
            .zip(columns_m)
            .map(|(c, col)| c.extinction_per_m[l] * col)
            .sum()
    }

    /// Relative densities of all constituents at a radius (m from the planet centre).
    #[inline]
    pub fn densities(&self, radius_m: f64, out: &mut [f64]) {
        let altitude = radius_m - self.bottom_radius_m;
        for (o, c) in out.iter_mut().zip(&self.constituents) {
            *o = c.density.at(altitude);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_parse_and_validate() {
        for p in PRESETS {
            let c = AtmosphereConfig::preset(p).unwrap();
            Medium::new(c).unwrap();
        }
    }

    #[test]
    fn earth_rayleigh_optical_depth_at_550nm() {
        // τ_R(550 nm) = 1.24062e-6 · 0.55⁻⁴ · 8000 m (1 − e^(−60/8)) ≈ 0.1085 (the figure).
        let m = Medium::new(AtmosphereConfig::preset("earth").unwrap()).unwrap();
        let i = m.wavelengths_nm.iter().position(|w| *w == 555.0).unwrap();
        let beta = m.constituents[0].scattering_per_m[i] * (555.0f64 / 550.0).powi(4);
        let tau = beta * 8000.0 * (1.0 - (-60.0f64 / 8.0).exp());
        assert!((tau - 0.1085).abs() < 0.001, "{tau}");
    }

    fn expect_error(text: &str, key_fragment: &str) {
        let e = AtmosphereConfig::from_toml(text, "test.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("test.toml") && e.contains(key_fragment), "{e}");
    }

    #[test]
    fn invalid_files_name_the_key() {
        let base = include_str!("../presets/rayleigh.toml");
        expect_error(
            &base.replace("top_radius_m = 6420000.0", "top_radius_m = 6000000.0"),
            "top_radius_m",
        );
        expect_error(
            &base.replace("absorption_per_m = 0.0", "absorption_per_m = -1.0"),
            "absorption_per_m",
        );
        expect_error(
            &base.replace("name = \"rayleigh\"", "name = \"r\"\ncolour = 3"),
            "unknown field",
        );
        expect_error(
            &base.replace(
                "phase = { type = \"rayleigh\" }",
                "phase = { type = \"henyey-greenstein\", g = 1.0 }",
            ),
            "phase.g",
        );
        let empty = base.split("wavelengths_nm").next().unwrap().to_string()
            + "wavelengths_nm = []\n"
            + base.split("755.0]").nth(1).unwrap();
        expect_error(&empty, "wavelengths_nm");
        expect_error("this is not toml = = =", "line");
    }
}
