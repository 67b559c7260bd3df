//! The 4-D sky table I(h, φ_sun, θ, φ) and its `.skytable` file (docs/formats.md).

use crate::aerial::{AerialAxes, DISTANCE_MAPPING};
use crate::atmosphere::AtmosphereConfig;
use crate::axes::TableAxes;
use crate::container::{self, Block, Container};
use crate::error::{Error, Result};
use crate::eval::{OffGridReference, SegmentSample, SegmentSamples, SkySample, SkySamples};
use crate::header::{read_axes, write_axes};
use serde_json::{json, Map, Value};
use std::path::Path;

pub const TABLE_MAGIC: &[u8; 8] = b"SKYTABLE";
pub const TABLE_VERSION: u32 = 1;

/// Largest top-of-atmosphere irradiance per channel a table may hold (as a model's header).
pub const MAX_TOA_IRRADIANCE: f64 = 1e6;

/// What a table's channels hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChannelSet {
    /// Linear sRGB radiance, W·m⁻²·sr⁻¹ (CIE 1931-weighted).
    Rgb,
    /// CIE 1931 XYZ, W·m⁻²·sr⁻¹.
    Xyz,
    /// Luminance, cd/m².
    Luminance,
}

impl ChannelSet {
    pub fn names(&self) -> Vec<String> {
        match self {
            ChannelSet::Rgb => vec!["r".into(), "g".into(), "b".into()],
            ChannelSet::Xyz => vec!["x".into(), "y".into(), "z".into()],
            ChannelSet::Luminance => vec!["luminance".into()],
        }
    }
    pub fn unit(&self) -> &'static str {
        match self {
            ChannelSet::Luminance => "cd m^-2",
            _ => "W m^-2 sr^-1",
        }
    }
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "rgb" => Ok(ChannelSet::Rgb),
            "xyz" => Ok(ChannelSet::Xyz),
            "luminance" => Ok(ChannelSet::Luminance),
            _ => Err(Error::invalid(
                "channels",
                format!("'{s}' (expected rgb, xyz or luminance)"),
            )),
        }
    }
    fn from_names(names: &[String]) -> Option<Self> {
        [ChannelSet::Rgb, ChannelSet::Xyz, ChannelSet::Luminance]
            .into_iter()
            .find(|c| c.names() == names)
    }
    pub fn count(&self) -> usize {
        self.names().len()
    }
}

/// A baked table.
#[derive(Debug, Clone, PartialEq)]
pub struct SkyTable {
    pub axes: TableAxes,
    pub channels: ChannelSet,
    pub atmosphere_name: String,
    pub atmosphere_hash: u64,
    /// Canonical TOML of the atmosphere (so a table says exactly what it was baked from).
    pub atmosphere_toml: String,
    pub top_radius_m: f64,
    /// `[altitude][sun][elevation row][azimuth column][channel]`.
    pub radiance: Vec<f32>,
    /// Transmittance from the viewpoint to the sun, weighted by the solar spectrum per channel:
    /// `[altitude][sun][channel]`.
    pub sun_transmittance: Vec<f32>,
    /// Solar irradiance at the top of the atmosphere per channel (W·m⁻² or lux).
    pub toa_irradiance: Vec<f64>,
    /// The aerial perspective over the same rows (rgb tables only; `None` if not baked).
    pub aerial: Option<AerialTable>,
    /// The reference path at the default off-grid checks' samples, solved by the bake (`None`
    /// in tables baked before it did, and in a family's stacked table).
    pub offgrid: Option<OffGridReference>,
}

/// The aerial perspective of a table (docs/aerial-perspective.md) on the sky's (altitude, sun)
/// rows, the directions of [`AerialAxes::directions`] and the distance nodes
/// d_q = D · (q / (n − 1))², q = 1 … n − 1 (node 0, the eye, is zero by definition and not
/// stored): fractions per CIE XYZ channel. (The transmittance is computed by `compress` from the
/// table's atmosphere, not baked; an older table's `aerial_optical_depth` block is ignored.)
#[derive(Debug, Clone, PartialEq)]
pub struct AerialTable {
    pub axes: AerialAxes,
    /// f_c = L_in,c(0..d_q) / L_c(whole ray, ground reflection included) per CIE XYZ channel c
    /// (docs/aerial-perspective.md), in [0, 1] and
    /// non-decreasing along q: `[altitude][sun][elevation j][azimuth i][node q][channel]`
    /// (rows × [`AerialAxes::columns`]).
    pub fraction: Vec<f32>,
}

/// The count `key` of the header object `field` (named `name` in messages): a whole number in
/// 0..=u32::MAX.
pub(crate) fn header_count(c: &Container, field: &Value, name: &str, key: &str) -> Result<usize> {
    match field.get(key).and_then(Value::as_f64) {
        Some(v) if v.fract() == 0.0 && (0.0..=u32::MAX as f64).contains(&v) => Ok(v as usize),
        Some(v) => Err(c.error(format!("{name}.{key} = {v} is not a count"))),
        None => Err(c.error(format!("header lacks a number {name}.{key}"))),
    }
}

impl AerialTable {
    /// Index in `fraction` of node q (1 ≤ q < n), channel 0, for a table with `sky`'s rows.
    #[inline]
    pub fn fraction_index(
        &self,
        sky: &TableAxes,
        altitude: usize,
        sun: usize,
        row: usize,
        column: usize,
        node: usize,
    ) -> usize {
        let x = &self.axes;
        let sky_row = altitude * sky.sun_elevation_count + sun;
        ((sky_row * x.elevation_count + row) * x.azimuth_count + column) * x.stored_nodes() * 3
            + (node - 1) * 3
    }

    fn fraction_shape(&self, sky: &TableAxes) -> Vec<usize> {
        let x = &self.axes;
        vec![
            sky.altitude_count,
            sky.sun_elevation_count,
            x.elevation_count,
            x.azimuth_count,
            x.stored_nodes(),
            3,
        ]
    }

    fn header(&self) -> Value {
        let x = &self.axes;
        json!({
            "azimuth_count": x.azimuth_count,
            "elevation_count": x.elevation_count,
            "distance_count": x.distance_count,
            "distance_mapping": DISTANCE_MAPPING,
        })
    }

    fn blocks(&self, sky: &TableAxes) -> [Block<'static>; 1] {
        [Block {
            name: "aerial_fraction".into(),
            dtype: "f32",
            shape: self.fraction_shape(sky),
            bytes: container::f32_bytes(&self.fraction),
            coding: None,
        }]
    }

    /// What a reader accepts: the axes valid, the block as long as its shape, fractions in
    /// [0, 1]. The message names the block.
    pub fn check(&self, sky: &TableAxes) -> std::result::Result<(), String> {
        self.axes.validate().map_err(|e| e.to_string())?;
        let (shape, values) = (self.fraction_shape(sky), &self.fraction);
        let len: usize = shape.iter().product();
        if values.len() != len {
            return Err(format!(
                "block 'aerial_fraction' holds {} values, its shape {shape:?} needs {len}",
                values.len()
            ));
        }
        if let Some(i) = container::first_failing(values, |v| (0.0..=1.0).contains(v)) {
            return Err(format!(
                "block 'aerial_fraction' entry {i} is {} (outside 0..=1)",
                values[i]
            ));
        }
        Ok(())
    }

    /// Reads the header field "aerial" and its blocks; `None` for a table without the field.
    fn read(c: &Container, sky: &TableAxes, channels: ChannelSet) -> Result<Option<Self>> {
        let Some(field) = c.header.get("aerial") else {
            return Ok(None);
        };
        if channels != ChannelSet::Rgb {
            return Err(c.error("aerial perspective in a table whose channels are not rgb"));
        }
        let count = |key: &str| header_count(c, field, "aerial", key);
        let axes = AerialAxes {
            azimuth_count: count("azimuth_count")?,
            elevation_count: count("elevation_count")?,
            distance_count: count("distance_count")?,
        };
        axes.validate()
            .map_err(|e| c.error(format!("inconsistent header: {e}")))?;
        let mapping = field
            .get("distance_mapping")
            .and_then(Value::as_str)
            .unwrap_or("");
        if mapping != DISTANCE_MAPPING {
            return Err(c.error(format!(
                "aerial.distance_mapping '{mapping}' is not supported (expected '{DISTANCE_MAPPING}')"
            )));
        }
        let mut table = AerialTable {
            axes,
            fraction: vec![],
        };
        table.fraction = c.f32_block("aerial_fraction", &table.fraction_shape(sky))?;
        table.check(sky).map_err(|e| c.error(e))?;
        Ok(Some(table))
    }
}

/// The off-grid reference's part of a table file (docs/formats.md "Off-grid reference"): the
/// header field "offgrid" and the blocks `offgrid_sky`, `offgrid_segments`.
impl OffGridReference {
    /// Whether every number of every sample is finite (what a table's reader requires).
    pub fn is_finite(&self) -> bool {
        let sky = self.sky.samples.iter().flat_map(|s| s.to_values());
        let segments = self.segments.iter().flat_map(|g| &g.samples);
        sky.chain(segments.flat_map(|s| s.to_values()))
            .all(f64::is_finite)
    }

    /// The segments a table with (`aerial`) or without an aerial perspective stores: none
    /// without one (they check nothing there, and its reader refuses them).
    fn stored_segments(&self, aerial: bool) -> Option<&SegmentSamples> {
        self.segments.as_ref().filter(|_| aerial)
    }

    /// The table header's field "offgrid" (`aerial`: the table has an aerial perspective).
    fn header(&self, aerial: bool) -> serde_json::Value {
        let segments = self.stored_segments(aerial);
        serde_json::json!({
            "skies": self.sky.skies,
            "directions": self.sky.directions,
            "segment_skies": segments.map(|s| s.skies),
            "segments_per_sky": segments.map(|s| s.segments_per_sky),
        })
    }

    fn blocks(&self, aerial: bool) -> Vec<container::Block<'static>> {
        let block = |name: &str, shape: Vec<usize>, values: Vec<f64>| container::Block {
            name: name.into(),
            dtype: "f64",
            shape,
            bytes: container::f64_bytes(&values),
            coding: None,
        };
        let s = &self.sky;
        let mut blocks = vec![block(
            "offgrid_sky",
            vec![s.skies, s.directions, SkySample::VALUES],
            s.samples.iter().flat_map(|x| x.to_values()).collect(),
        )];
        if let Some(g) = self.stored_segments(aerial) {
            blocks.push(block(
                "offgrid_segments",
                vec![g.skies, g.segments_per_sky, SegmentSample::VALUES],
                g.samples.iter().flat_map(|x| x.to_values()).collect(),
            ));
        }
        blocks
    }

    /// Reads the header field "offgrid" and its blocks (`None` without the field); segments
    /// only in a table with an aerial perspective (`aerial`).
    fn read(c: &container::Container, aerial: bool) -> crate::Result<Option<Self>> {
        let Some(field) = c.header.get("offgrid") else {
            return Ok(None);
        };
        let count = |key: &str| header_count(c, field, "offgrid", key);
        let (skies, directions) = (count("skies")?, count("directions")?);
        crate::budget::check_offgrid(skies, directions).map_err(|e| c.error(e.to_string()))?;
        let values = c.f64_block("offgrid_sky", &[skies, directions, SkySample::VALUES])?;
        let sky = SkySamples {
            skies,
            directions,
            samples: values
                .chunks_exact(SkySample::VALUES)
                .map(SkySample::from_values)
                .collect(),
        };
        let segments = match (field.get("segments_per_sky"), aerial) {
            (None | Some(serde_json::Value::Null), _) => None,
            (Some(_), false) => {
                return Err(c.error("offgrid segments in a table without an aerial perspective"))
            }
            (Some(_), true) => {
                let (skies, per_sky) = (count("segment_skies")?, count("segments_per_sky")?);
                crate::budget::check_offgrid(skies, per_sky).map_err(|e| c.error(e.to_string()))?;
                let shape = [skies, per_sky, SegmentSample::VALUES];
                let values = c.f64_block("offgrid_segments", &shape)?;
                Some(SegmentSamples {
                    skies,
                    segments_per_sky: per_sky,
                    samples: values
                        .chunks_exact(SegmentSample::VALUES)
                        .map(SegmentSample::from_values)
                        .collect(),
                })
            }
        };
        Ok(Some(OffGridReference { sky, segments }))
    }
}

impl SkyTable {
    /// The atmosphere the table was baked from (its embedded TOML, checked when it was read).
    pub fn atmosphere(&self) -> Result<AtmosphereConfig> {
        AtmosphereConfig::from_toml(&self.atmosphere_toml, "the table's atmosphere")
    }

    pub fn channel_count(&self) -> usize {
        self.channels.count()
    }

    /// Index of an entry.
    #[inline]
    pub fn index(&self, altitude: usize, sun: usize, row: usize, column: usize) -> usize {
        let a = &self.axes;
        (((altitude * a.sun_elevation_count + sun) * a.elevation_count + row) * a.azimuth_count
            + column)
            * self.channel_count()
    }

    /// Values of one sky map (one (altitude, sun) row of the SVD matrix).
    pub fn sky_map(&self, altitude: usize, sun: usize) -> &[f32] {
        let len = self.axes.directions() * self.channel_count();
        let start = self.index(altitude, sun, 0, 0);
        &self.radiance[start..start + len]
    }

    /// The table's sky map at any (altitude, sun), linearly interpolated between its four
    /// neighbouring rows (the uncompressed counterpart of `SkyModel::sky_map`). RGB tables only.
    pub fn sky_map_at(&self, altitude_m: f64, sun_elevation_rad: f64) -> crate::model::SkyMap {
        let len = self.axes.directions() * self.channel_count();
        let mut values = vec![0.0f32; len];
        for (row, w) in self.axes.row_weights(altitude_m, sun_elevation_rad) {
            for (v, x) in values
                .iter_mut()
                .zip(&self.radiance[row * len..(row + 1) * len])
            {
                *v += w as f32 * x;
            }
        }
        crate::model::SkyMap::new(
            self.axes,
            self.top_radius_m,
            crate::axes::clamp_altitude(&self.axes, altitude_m),
            sun_elevation_rad,
            values,
        )
    }

    fn header(&self) -> Map<String, Value> {
        let a = &self.axes;
        let mut h = Map::new();
        h.insert("format".into(), json!("skysvd-table"));
        h.insert("version".into(), json!(TABLE_VERSION));
        h.insert(
            "atmosphere".into(),
            json!({"name": self.atmosphere_name, "hash": format!("{:016x}", self.atmosphere_hash), "toml": self.atmosphere_toml}),
        );
        h.insert("channels".into(), json!(self.channels.names()));
        h.insert("radiance_unit".into(), json!(self.channels.unit()));
        write_axes(&mut h, a, self.top_radius_m);
        h.insert("toa_irradiance".into(), json!(self.toa_irradiance));
        if let Some(aerial) = &self.aerial {
            h.insert("aerial".into(), aerial.header());
        }
        if let Some(o) = &self.offgrid {
            h.insert("offgrid".into(), o.header(self.aerial.is_some()));
        }
        h
    }

    /// Serialises to the `.skytable` container.
    pub fn to_bytes(&self) -> Vec<u8> {
        let a = &self.axes;
        let nc = self.channel_count();
        let mut blocks = vec![
            Block {
                name: "radiance".into(),
                dtype: "f32",
                shape: vec![
                    a.altitude_count,
                    a.sun_elevation_count,
                    a.elevation_count,
                    a.azimuth_count,
                    nc,
                ],
                bytes: container::f32_bytes(&self.radiance),
                coding: None,
            },
            Block {
                name: "sun_transmittance".into(),
                dtype: "f32",
                shape: vec![a.altitude_count, a.sun_elevation_count, nc],
                bytes: container::f32_bytes(&self.sun_transmittance),
                coding: None,
            },
        ];
        if let Some(aerial) = &self.aerial {
            blocks.extend(aerial.blocks(a));
        }
        if let Some(o) = &self.offgrid {
            blocks.extend(o.blocks(self.aerial.is_some()));
        }
        container::encode(TABLE_MAGIC, TABLE_VERSION, self.header(), &blocks)
    }

    /// Writes atomically (temp file, then rename); refuses a table its reader would refuse
    /// (non-finite values, an out-of-range solar irradiance) instead of writing it.
    pub fn save(&self, path: &Path) -> Result<()> {
        self.check_writable()?;
        container::write_atomic(path, &self.to_bytes())
    }

    /// The values a table file may hold: finite radiance and transmittance, toa irradiance in
    /// 0..=[`MAX_TOA_IRRADIANCE`], an aerial perspective that passes [`AerialTable::check`].
    pub fn check_writable(&self) -> Result<()> {
        let bad = |what: &str| {
            Err(Error::invalid(
                "table",
                format!("{what}; nothing written (the atmosphere's inputs are out of range)"),
            ))
        };
        if let Some(i) = container::first_failing(&self.radiance, |v| v.is_finite()) {
            return bad(&format!("radiance entry {i} is {}", self.radiance[i]));
        }
        if self.sun_transmittance.iter().any(|v| !v.is_finite()) {
            return bad("the sun transmittance is not finite");
        }
        if let Some(v) = self
            .toa_irradiance
            .iter()
            .find(|v| !(0.0..=MAX_TOA_IRRADIANCE).contains(*v))
        {
            return bad(&format!(
                "the solar irradiance per channel is {} (outside 0..=1e6)",
                crate::numbers::num(*v)
            ));
        }
        if let Some(aerial) = &self.aerial {
            let refuse = |why: String| Error::invalid("table", format!("{why}; nothing written"));
            if self.channels != ChannelSet::Rgb {
                return Err(refuse("an aerial perspective needs rgb channels".into()));
            }
            aerial.check(&self.axes).map_err(refuse)?;
        }
        if let Some(o) = &self.offgrid {
            if !o.is_finite() {
                return bad("an off-grid reference sample is not finite");
            }
        }
        Ok(())
    }

    pub fn load(path: &Path) -> Result<Self> {
        Self::from_container(&Container::read(path, TABLE_MAGIC, TABLE_VERSION)?)
    }

    pub fn from_bytes(name: &str, bytes: Vec<u8>) -> Result<Self> {
        Self::from_container(&Container::decode(name, bytes, TABLE_MAGIC, TABLE_VERSION)?)
    }

    fn from_container(c: &Container) -> Result<Self> {
        let (axes, top_radius_m) = read_axes(c)?;
        let names: Vec<String> = c
            .field("channels")?
            .as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|v| v.as_str().map(String::from))
                    .collect()
            })
            .unwrap_or_default();
        let channels = ChannelSet::from_names(&names)
            .ok_or_else(|| c.error(format!("unknown channel set {names:?}")))?;
        let nc = channels.count();
        let atmosphere = c.field("atmosphere")?;
        let text = |v: &Value, k: &str| {
            v.get(k)
                .and_then(Value::as_str)
                .map(String::from)
                .ok_or_else(|| c.error(format!("header lacks atmosphere.{k}")))
        };
        let hash_text = text(atmosphere, "hash")?;
        let atmosphere_hash = u64::from_str_radix(&hash_text, 16)
            .map_err(|_| c.error(format!("atmosphere.hash '{hash_text}' is not hexadecimal")))?;
        let toa_values = c
            .field("toa_irradiance")?
            .as_array()
            .ok_or_else(|| c.error("toa_irradiance is not a list of numbers"))?;
        if toa_values.len() != nc {
            return Err(c.error(format!(
                "toa_irradiance has {} values for {nc} channels",
                toa_values.len()
            )));
        }
        let mut toa_irradiance = Vec::with_capacity(nc);
        for (i, v) in toa_values.iter().enumerate() {
            // What a bake can write: finite, not negative, within 1e6 (the runtime's bound).
            match v.as_f64() {
                Some(x) if (0.0..=MAX_TOA_IRRADIANCE).contains(&x) => toa_irradiance.push(x),
                _ => {
                    return Err(c.error(format!(
                        "toa_irradiance[{i}] = {v} is not a number in 0..=1e6 (a table whose solar irradiance overflowed cannot be used)"
                    )))
                }
            }
        }
        let atmosphere_toml = text(atmosphere, "toml")?;
        // The embedded atmosphere is what eval and compress re-solve: it must pass the same
        // checks (and budget) as a file, and be the one the hash names.
        let config = AtmosphereConfig::from_toml(
            &atmosphere_toml,
            &format!("{}: atmosphere.toml", c.name()),
        )?;
        if config.hash() != atmosphere_hash {
            return Err(c.error(format!(
                "atmosphere.toml does not match atmosphere.hash {hash_text} (it hashes to {:016x}): the header was altered",
                config.hash()
            )));
        }
        let sun_transmittance = c.f32_block(
            "sun_transmittance",
            &[axes.altitude_count, axes.sun_elevation_count, nc],
        )?;
        // Colour-weighted, as in a model: slightly below 0 or above 1 for a reddened sun.
        if sun_transmittance
            .iter()
            .any(|v| !(-0.05..=1.05).contains(v))
        {
            return Err(c.error("sun_transmittance holds values outside -0.05..=1.05"));
        }
        let radiance = c.f32_block(
            "radiance",
            &[
                axes.altitude_count,
                axes.sun_elevation_count,
                axes.elevation_count,
                axes.azimuth_count,
                nc,
            ],
        )?;
        let aerial = AerialTable::read(c, &axes, channels)?;
        let offgrid = OffGridReference::read(c, aerial.is_some())?;
        Ok(SkyTable {
            radiance,
            sun_transmittance,
            axes,
            channels,
            atmosphere_name: text(atmosphere, "name")?,
            atmosphere_hash,
            atmosphere_toml,
            top_radius_m,
            toa_irradiance,
            aerial,
            offgrid,
        })
    }
}
