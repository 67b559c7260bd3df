//! Atmospheric conditions as users state them — meteorological visibility at the ground (km),
//! total ozone column (Dobson units), ground albedo — and their accepted ranges. The physics that
//! measures them in an atmosphere and applies them to one is `skysvd::conditions`; a model's
//! header records the conditions it was compressed from (docs/formats.md).

use crate::error::{Error, Result};
use crate::numbers::num;
use serde_json::{json, Map, Value};

/// Accepted ranges of the user-facing values (an atmosphere's own bounds apply after them).
pub mod range {
    /// Visibility, km: from a thick haze to far beyond any aerosol-free air.
    pub const VISIBILITY_KM: (f64, f64) = (1.0, 10_000.0);
    /// Total ozone column, DU (the ozone hole reaches ~100, the highest observed ~600).
    pub const OZONE_DU: (f64, f64) = (0.0, 1000.0);
    /// Ground albedo (dimensionless).
    pub const GROUND_ALBEDO: (f64, f64) = (0.0, 1.0);
}

/// Conditions of an atmosphere. In a request `None` keeps the atmosphere's own value; in a
/// measurement it means the atmosphere does not define it (no aerosols, no cross-section ozone,
/// a spectrally varying albedo).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Conditions {
    pub visibility_km: Option<f64>,
    pub ozone_du: Option<f64>,
    pub ground_albedo: Option<f64>,
}

/// The three conditions: their header/column names, labels and units as printed, and ranges.
pub const NAMES: [(&str, &str, &str, (f64, f64)); 3] = [
    ("visibility_km", "visibility", " km", range::VISIBILITY_KM),
    ("ozone_du", "ozone", " DU", range::OZONE_DU),
    ("ground_albedo", "ground albedo", "", range::GROUND_ALBEDO),
];

impl Conditions {
    /// The values in the order of [`NAMES`].
    pub fn values(&self) -> [Option<f64>; 3] {
        [self.visibility_km, self.ozone_du, self.ground_albedo]
    }

    /// Builds conditions from values in the order of [`NAMES`].
    pub fn from_values(v: [Option<f64>; 3]) -> Conditions {
        Conditions {
            visibility_km: v[0],
            ozone_du: v[1],
            ground_albedo: v[2],
        }
    }

    /// Whether nothing is set.
    pub fn is_empty(&self) -> bool {
        *self == Conditions::default()
    }

    /// Checks each value is finite and in its [`range`]; errors name the condition.
    pub fn validate(&self) -> Result<()> {
        for ((name, _, unit, (lo, hi)), v) in NAMES.iter().zip(self.values()) {
            if let Some(v) = v {
                if !(v.is_finite() && (*lo..=*hi).contains(&v)) {
                    return Err(Error::invalid(
                        name,
                        format!(
                            "{}{unit} is outside {}..={}{unit}",
                            num(v),
                            num(*lo),
                            num(*hi)
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Whether every value set in `request` equals this one's within `relative` (a value this
    /// one lacks matches only an unset request).
    pub fn satisfies(&self, request: &Conditions, relative: f64) -> bool {
        self.values()
            .iter()
            .zip(request.values())
            .all(|(have, want)| match (have, want) {
                (_, None) => true,
                (Some(h), Some(w)) => (h - w).abs() <= relative * h.abs().max(w.abs()).max(1e-300),
                (None, Some(_)) => false,
            })
    }

    /// "visibility 217 km, ozone 300 DU, ground albedo 0.1" (what is set).
    pub fn describe(&self) -> String {
        let parts: Vec<String> = NAMES
            .iter()
            .zip(self.values())
            .filter_map(|((_, label, unit, _), v)| v.map(|v| format!("{label} {}{unit}", num(v))))
            .collect();
        if parts.is_empty() {
            "no stated conditions".into()
        } else {
            parts.join(", ")
        }
    }

    /// The header object `{"visibility_km": …, …}` (unset values left out).
    pub fn to_header(&self) -> Value {
        let mut m = Map::new();
        for ((name, ..), v) in NAMES.iter().zip(self.values()) {
            if let Some(v) = v {
                m.insert(name.to_string(), json!(v));
            }
        }
        Value::Object(m)
    }

    /// Reads a header object written by [`Conditions::to_header`]; `what` names it in errors.
    pub fn from_header(v: &Value, what: &str) -> Result<Conditions> {
        let Some(m) = v.as_object() else {
            return Err(Error::invalid(what, "is not an object"));
        };
        if let Some(k) = m.keys().find(|k| !NAMES.iter().any(|(n, ..)| n == k)) {
            return Err(Error::invalid(what, format!("unknown condition '{k}'")));
        }
        let mut values = [None; 3];
        for ((name, ..), slot) in NAMES.iter().zip(values.iter_mut()) {
            if let Some(x) = m.get(*name) {
                *slot = Some(
                    x.as_f64()
                        .ok_or_else(|| Error::invalid(what, format!("{name} is not a number")))?,
                );
            }
        }
        let c = Conditions::from_values(values);
        c.validate()
            .map_err(|e| Error::invalid(what, e.to_string()))?;
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headers_round_trip_and_bad_ones_say_why() {
        let c = Conditions {
            visibility_km: Some(23.0),
            ozone_du: None,
            ground_albedo: Some(0.25),
        };
        assert_eq!(Conditions::from_header(&c.to_header(), "c").unwrap(), c);
        assert_eq!(c.describe(), "visibility 23 km, ground albedo 0.25");
        for (bad, why) in [
            (json!([1]), "not an object"),
            (json!({"haze": 1}), "unknown condition 'haze'"),
            (json!({"ozone_du": "x"}), "ozone_du is not a number"),
            (json!({"ground_albedo": 2.0}), "outside 0..=1"),
        ] {
            let e = Conditions::from_header(&bad, "atmosphere.conditions")
                .unwrap_err()
                .to_string();
            assert!(
                e.contains(why) && e.contains("atmosphere.conditions"),
                "{e}"
            );
        }
    }

    #[test]
    fn requests_are_matched_value_by_value() {
        let have = Conditions {
            visibility_km: Some(217.3),
            ozone_du: Some(300.0),
            ground_albedo: None,
        };
        let want = |v, o, a| Conditions {
            visibility_km: v,
            ozone_du: o,
            ground_albedo: a,
        };
        assert!(have.satisfies(&Conditions::default(), 1e-6));
        assert!(have.satisfies(&want(Some(217.3), None, None), 1e-6));
        assert!(!have.satisfies(&want(Some(23.0), None, None), 1e-6));
        assert!(!have.satisfies(&want(None, None, Some(0.1)), 1e-6));
    }
}
