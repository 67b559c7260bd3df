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

/// Most values of one condition axis, and most conditions of a family (the product).
pub const MAX_AXIS_VALUES: usize = 64;
pub const MAX_FAMILY_CONDITIONS: usize = 256;

/// What a family blends between its baked conditions, which sets the visibility coordinate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Blending {
    /// Radiance-like rows (the sky's s_k and row scales, the aerial fractions, the sky SH, the
    /// sun's transmittance): linear in ln V.
    Radiance,
    /// Optical depths (the aerial transmittance grid): linear in 1/V, exact for the aerosol's
    /// share, which the visibility rule scales by (3.912/V − β_other)/β_aerosol.
    OpticalDepth,
}

/// One condition axis of a model family: the condition (index into [`NAMES`]) and its baked
/// values, strictly increasing. Interpolation is linear in the axis's coordinate ([`Blending`]):
/// ln V or 1/V for visibility, the value itself for ozone (optical depths are linear in it) and
/// albedo. (Between visibilities 10 and 40 km the
/// reference at 16 km is matched, in the gamma space the model blends in, to a 90th percentile
/// of 5.7 % with ln V, 12.4 % with the aerosol amount 1/V, 8.0 % with 1/√V; docs/atmosphere.md.)
#[derive(Debug, Clone, PartialEq)]
pub struct ConditionAxis {
    pub condition: usize,
    pub values: Vec<f64>,
}

impl ConditionAxis {
    pub fn name(&self) -> &'static str {
        NAMES[self.condition].0
    }

    /// The interpolation coordinate of a value.
    fn coordinate(&self, v: f64, blending: Blending) -> f64 {
        match (self.condition, blending) {
            (0, Blending::Radiance) => v.ln(),
            (0, Blending::OpticalDepth) => 1.0 / v,
            _ => v,
        }
    }

    /// The value a fraction `f` of the way across cell `i` in the radiance coordinate
    /// (the inverse of [`ConditionAxis::cell`] with [`Blending::Radiance`]).
    pub fn value_at(&self, i: usize, f: f64) -> f64 {
        let r = Blending::Radiance;
        let (a, b) = (
            self.coordinate(self.values[i], r),
            self.coordinate(self.values[i + 1], r),
        );
        let x = a + f * (b - a);
        if self.condition == 0 {
            x.exp()
        } else {
            x
        }
    }

    /// The cell and the weight of its upper value for `v`, clamped to the axis (NaN: the
    /// first value).
    pub fn cell(&self, v: f64, blending: Blending) -> (usize, f64) {
        let n = self.values.len();
        let v = if v.is_nan() { self.values[0] } else { v };
        let v = v.clamp(self.values[0], self.values[n - 1]);
        let i = self.values.partition_point(|x| *x <= v).clamp(1, n - 1) - 1;
        let (a, b) = (
            self.coordinate(self.values[i], blending),
            self.coordinate(self.values[i + 1], blending),
        );
        let f = ((self.coordinate(v, blending) - a) / (b - a)).clamp(0.0, 1.0);
        (i, if f.is_finite() { f } else { 0.0 })
    }
}

/// The condition axes of a model family (none: a model of one atmosphere). Rows of every
/// per-sky block run over the conditions first, the first axis slowest:
/// `[condition 0][condition 1]…[altitude][sun]`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ConditionGrid {
    pub axes: Vec<ConditionAxis>,
}

impl ConditionGrid {
    /// Number of baked conditions (1 without axes).
    pub fn count(&self) -> usize {
        self.axes.iter().map(|a| a.values.len()).product()
    }

    /// The block-shape prefix of the condition dimensions.
    pub fn shape(&self) -> Vec<usize> {
        self.axes.iter().map(|a| a.values.len()).collect()
    }

    /// The conditions of grid index `i` (values of the axes; others unset).
    pub fn conditions_at(&self, mut i: usize) -> Conditions {
        let mut v = [None; 3];
        for a in self.axes.iter().rev() {
            v[a.condition] = Some(a.values[i % a.values.len()]);
            i /= a.values.len();
        }
        Conditions::from_values(v)
    }

    /// Multilinear weights over the grid for `request` (a value it leaves unset, or NaN, is
    /// taken from `defaults`; values clamp to each axis) in the coordinates of `blending`:
    /// (grid index, weight), at most 2^axes.
    pub fn weights(
        &self,
        request: &Conditions,
        defaults: &Conditions,
        blending: Blending,
    ) -> Vec<(usize, f64)> {
        let mut out = vec![(0usize, 1.0f64)];
        let (want, fallback) = (request.values(), defaults.values());
        for a in &self.axes {
            let n = a.values.len();
            let v = want[a.condition]
                .filter(|v| !v.is_nan())
                .or(fallback[a.condition])
                .unwrap_or(f64::NAN);
            let (i, f) = a.cell(v, blending);
            out = out
                .iter()
                .flat_map(|&(k, w)| [(k * n + i, w * (1.0 - f)), (k * n + i + 1, w * f)])
                .filter(|(_, w)| *w > 0.0)
                .collect();
        }
        out
    }

    /// "visibility_km 10/40/200 x ground_albedo 0/1" (values to at most 4 decimals).
    pub fn describe(&self) -> String {
        self.axes
            .iter()
            .map(|a| {
                let values: Vec<String> = a.values.iter().map(|v| format!("{v:.4}")).collect();
                let values: Vec<&str> = values
                    .iter()
                    .map(|v| v.trim_end_matches('0').trim_end_matches('.'))
                    .collect();
                format!("{} {}", a.name(), values.join("/"))
            })
            .collect::<Vec<_>>()
            .join(" x ")
    }

    /// The header array `[{"name": "visibility_km", "values": [...]}, …]`.
    pub fn to_header(&self) -> Value {
        Value::Array(
            self.axes
                .iter()
                .map(|a| json!({"name": a.name(), "values": a.values}))
                .collect(),
        )
    }

    /// Reads and checks a header array written by [`ConditionGrid::to_header`].
    pub fn from_header(v: &Value, what: &str) -> Result<ConditionGrid> {
        let bad = |why: String| Err(Error::invalid(what, why));
        let Some(list) = v.as_array() else {
            return bad("is not an array".into());
        };
        let mut axes: Vec<ConditionAxis> = vec![];
        for (k, item) in list.iter().enumerate() {
            let name = item.get("name").and_then(Value::as_str).unwrap_or("");
            let Some(condition) = NAMES.iter().position(|(n, ..)| *n == name) else {
                return bad(format!("[{k}]: unknown condition '{name}'"));
            };
            if axes.iter().any(|a| a.condition == condition) {
                return bad(format!("[{k}]: '{name}' appears twice"));
            }
            let values: Vec<f64> = item
                .get("values")
                .and_then(Value::as_array)
                .map(|a| a.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect())
                .unwrap_or_default();
            if !(2..=MAX_AXIS_VALUES).contains(&values.len()) {
                return bad(format!(
                    "[{k}] '{name}': {} values (2..={MAX_AXIS_VALUES} expected)",
                    values.len()
                ));
            }
            let (_, _, unit, (lo, hi)) = NAMES[condition];
            if values
                .iter()
                .any(|x| !(x.is_finite() && (lo..=hi).contains(x)))
                || values.windows(2).any(|w| w[1] <= w[0])
            {
                return bad(format!(
                    "[{k}] '{name}': values must increase within {}..={}{unit}",
                    num(lo),
                    num(hi)
                ));
            }
            axes.push(ConditionAxis { condition, values });
        }
        let grid = ConditionGrid { axes };
        if grid.count() > MAX_FAMILY_CONDITIONS {
            return bad(format!(
                "{} conditions (at most {MAX_FAMILY_CONDITIONS})",
                grid.count()
            ));
        }
        Ok(grid)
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

#[cfg(test)]
mod grid_tests {
    use super::*;

    fn grid() -> ConditionGrid {
        ConditionGrid {
            axes: vec![
                ConditionAxis {
                    condition: 0,
                    values: vec![10.0, 40.0, 200.0],
                },
                ConditionAxis {
                    condition: 2,
                    values: vec![0.0, 1.0],
                },
            ],
        }
    }

    #[test]
    fn weights_are_multilinear_and_clamp() {
        let g = grid();
        assert_eq!(g.count(), 6);
        let defaults = Conditions {
            visibility_km: Some(40.0),
            ozone_du: None,
            ground_albedo: Some(0.0),
        };
        // A grid point is itself.
        assert_eq!(
            g.weights(&Conditions::default(), &defaults, Blending::Radiance),
            vec![(2, 1.0)]
        );
        assert_eq!(g.conditions_at(2), defaults);
        // Visibility 20 km: ln 20 lies halfway from ln 10 to ln 40; albedo 0.25.
        let w = g.weights(
            &Conditions {
                visibility_km: Some(20.0),
                ozone_du: Some(300.0),
                ground_albedo: Some(0.25),
            },
            &defaults,
            Blending::Radiance,
        );
        let f = 0.5;
        let expect = [
            (0, (1.0 - f) * 0.75),
            (1, (1.0 - f) * 0.25),
            (2, f * 0.75),
            (3, f * 0.25),
        ];
        for ((i, w), (j, e)) in w.iter().zip(expect) {
            assert_eq!(*i, j);
            assert!((w - e).abs() < 1e-12);
        }
        // Beyond the ends and NaN: clamped, never NaN.
        for v in [1.0, 1e4, f64::NAN] {
            let w = g.weights(
                &Conditions {
                    visibility_km: Some(v),
                    ozone_du: None,
                    ground_albedo: Some(f64::NAN),
                },
                &defaults,
                Blending::OpticalDepth,
            );
            assert!(w.iter().all(|(_, w)| w.is_finite()));
            assert!((w.iter().map(|x| x.1).sum::<f64>() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn grid_headers_round_trip_and_bad_ones_say_why() {
        let g = grid();
        assert_eq!(ConditionGrid::from_header(&g.to_header(), "c").unwrap(), g);
        assert_eq!(g.describe(), "visibility_km 10/40/200 x ground_albedo 0/1");
        for (bad, why) in [
            (json!({}), "not an array"),
            (
                json!([{"name": "haze", "values": [1, 2]}]),
                "unknown condition 'haze'",
            ),
            (json!([{"name": "ozone_du", "values": [300]}]), "1 values"),
            (
                json!([{"name": "ozone_du", "values": [300, 200]}]),
                "must increase",
            ),
            (
                json!([{"name": "ground_albedo", "values": [0, 2]}]),
                "within 0..=1",
            ),
            (
                json!([{"name": "ozone_du", "values": [1, 2]}, {"name": "ozone_du", "values": [1, 2]}]),
                "appears twice",
            ),
        ] {
            let e = ConditionGrid::from_header(&bad, "condition_axes")
                .unwrap_err()
                .to_string();
            assert!(e.contains(why), "{e}");
        }
    }
}
