//! The planet and axes sections shared by `.skytable` and `.skysvd` headers (docs/formats.md).

use crate::axes::TableAxes;
use crate::container::Container;
use crate::error::Result;
use serde_json::{json, Map, Value};

/// Writes the planet and axes sections shared by table and model headers (read by `read_axes`).
pub fn write_axes(h: &mut Map<String, Value>, a: &TableAxes, top_radius_m: f64) {
    h.insert(
        "planet".into(),
        json!({"bottom_radius_m": a.bottom_radius_m, "top_radius_m": top_radius_m}),
    );
    h.insert("altitude".into(), json!({"count": a.altitude_count, "min_m": a.altitude_min_m, "max_m": a.altitude_max_m, "mapping": "quadratic"}));
    h.insert(
        "sun_elevation".into(),
        json!({"count": a.sun_elevation_count, "min_deg": header_degrees(a.sun_elevation_min_rad), "max_deg": header_degrees(a.sun_elevation_max_rad), "mapping": "asinh", "mapping_scale_deg": 20.0}),
    );
    h.insert(
        "sky_map".into(),
        json!({"azimuth_count": a.azimuth_count, "elevation_count": a.elevation_count, "azimuth_mapping": "quadratic", "elevation_mapping": "horizon-sqrt"}),
    );
}

/// Degrees for a file header, rounded to 1e-9° so that whole-degree inputs read back exactly.
pub fn header_degrees(rad: f64) -> f64 {
    (rad.to_degrees() * 1e9).round() / 1e9
}

/// Reads and checks the axes in a table or model header.
pub fn read_axes(c: &Container) -> Result<(TableAxes, f64)> {
    let num = |section: &str, key: &str| -> Result<f64> {
        c.field(section)?
            .get(key)
            .and_then(Value::as_f64)
            .ok_or_else(|| c.error(format!("header lacks a number {section}.{key}")))
    };
    let count = |section: &str, key: &str| -> Result<usize> {
        let v = num(section, key)?;
        if v.fract() != 0.0 || v < 0.0 {
            return Err(c.error(format!("{section}.{key} = {v} is not a count")));
        }
        Ok(v as usize)
    };
    for (section, expected) in [("altitude", "quadratic"), ("sun_elevation", "asinh")] {
        let m = c
            .field(section)?
            .get("mapping")
            .and_then(Value::as_str)
            .unwrap_or("");
        if m != expected {
            return Err(c.error(format!(
                "{section}.mapping '{m}' is not supported (expected '{expected}')"
            )));
        }
    }
    let sky = c.field("sky_map")?;
    for (key, expected) in [
        ("azimuth_mapping", "quadratic"),
        ("elevation_mapping", "horizon-sqrt"),
    ] {
        let m = sky.get(key).and_then(Value::as_str).unwrap_or("");
        if m != expected {
            return Err(c.error(format!(
                "sky_map.{key} '{m}' is not supported (expected '{expected}')"
            )));
        }
    }
    let axes = TableAxes {
        altitude_count: count("altitude", "count")?,
        altitude_min_m: num("altitude", "min_m")?,
        altitude_max_m: num("altitude", "max_m")?,
        sun_elevation_count: count("sun_elevation", "count")?,
        sun_elevation_min_rad: num("sun_elevation", "min_deg")?.to_radians(),
        sun_elevation_max_rad: num("sun_elevation", "max_deg")?.to_radians(),
        azimuth_count: count("sky_map", "azimuth_count")?,
        elevation_count: count("sky_map", "elevation_count")?,
        bottom_radius_m: num("planet", "bottom_radius_m")?,
    };
    axes.validate()
        .map_err(|e| c.error(format!("inconsistent header: {e}")))?;
    let top = num("planet", "top_radius_m")?;
    if top.is_nan() || top <= axes.bottom_radius_m {
        return Err(c.error("inconsistent header: the atmosphere's top is not above the ground"));
    }
    if axes.altitude_max_m > crate::geometry::VIEWPOINT_ALTITUDE_MAX_M {
        return Err(c.error(format!(
            "inconsistent header: altitudes above {} m (the highest viewpoint)",
            crate::geometry::VIEWPOINT_ALTITUDE_MAX_M
        )));
    }
    Ok((axes, top))
}
