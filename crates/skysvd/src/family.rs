//! Model families: tables baked under different conditions (shards, `skysvd bake
//! --visibility-km … --ozone-du … --ground-albedo …`) gathered into one grid of conditions,
//! compressed together so that every condition shares the sky maps t_k and has its own s_k
//! (docs/atmosphere.md "Conditions", docs/formats.md "Model families").

use crate::atmosphere::AtmosphereConfig;
use crate::conditions::{measure, Conditions, NAMES};
use crate::error::{Error, Result};
use crate::table::SkyTable;
use skysvd_runtime::conditions::{Blending, ConditionAxis, ConditionGrid, MAX_FAMILY_CONDITIONS};

/// Values of one condition closer than this (relative) are the same baked value: a value
/// applied by `bake` measures back within ~1e-15.
const SAME_VALUE: f64 = 1e-9;

/// Shards in grid order (the first axis slowest) and their grid.
pub struct Family {
    pub grid: ConditionGrid,
    /// The conditions a loaded family shows first: the first table's.
    pub defaults: Conditions,
    pub shards: Vec<SkyTable>,
}

fn same(a: f64, b: f64) -> bool {
    (a - b).abs() <= SAME_VALUE * a.abs().max(b.abs()).max(1e-300)
}

/// Whether two atmospheres are the same but for their conditions: `b` under `a`'s conditions
/// equals `a` (numbers within 1e-9 relative: scaling a coefficient twice rounds).
fn same_atmosphere(a: &AtmosphereConfig, b: &AtmosphereConfig) -> bool {
    // (`b` may not take `a`'s conditions at all: no aerosol to scale, no ozone.)
    let Ok(b) = crate::conditions::apply(&measure(a), b, &b.name) else {
        return false;
    };
    match (toml::Value::try_from(a), toml::Value::try_from(&b)) {
        (Ok(x), Ok(y)) => close(&x, &y),
        _ => false,
    }
}

fn close(x: &toml::Value, y: &toml::Value) -> bool {
    use toml::Value as V;
    match (x, y) {
        (V::Float(a), V::Float(b)) => same(*a, *b),
        (V::Array(a), V::Array(b)) => {
            a.len() == b.len() && a.iter().zip(b).all(|(a, b)| close(a, b))
        }
        (V::Table(a), V::Table(b)) => {
            a.len() == b.len() && a.iter().all(|(k, v)| b.get(k).is_some_and(|w| close(v, w)))
        }
        _ => x == y,
    }
}

/// Gathers shards into a family: every table rgb, on the same axes (and aerial grid) and of
/// the same atmosphere but for its conditions, together covering each combination of the
/// conditions that vary exactly once. `names` label the tables in errors.
pub fn gather(tables: Vec<SkyTable>, names: &[String]) -> Result<Family> {
    let bad = |why: String| Err(Error::invalid("family", why));
    if tables.len() < 2 {
        return bad("a family needs at least two tables".into());
    }
    let configs: Vec<AtmosphereConfig> = tables
        .iter()
        .map(|t| t.atmosphere())
        .collect::<Result<_>>()?;
    let conditions: Vec<Conditions> = configs.iter().map(measure).collect();
    let first = &tables[0];
    for (k, t) in tables.iter().enumerate().skip(1) {
        if t.axes != first.axes || t.channels != first.channels {
            return bad(format!(
                "{} and {} differ in axes or channels",
                names[k], names[0]
            ));
        }
        if t.aerial.as_ref().map(|a| a.axes) != first.aerial.as_ref().map(|a| a.axes) {
            return bad(format!(
                "{} and {} differ in their aerial perspective (bake both with the same --aerial-grid, or both with --no-aerial)",
                names[k], names[0]
            ));
        }
        if !same_atmosphere(&configs[0], &configs[k]) {
            return bad(format!(
                "{} is not {}'s atmosphere under other conditions (only visibility, ozone and ground albedo may differ)",
                names[k], names[0]
            ));
        }
    }
    // The axes: each condition whose values differ, its distinct values increasing.
    let mut axes = vec![];
    for (i, (name, ..)) in NAMES.iter().enumerate() {
        let mut values = vec![];
        for (k, c) in conditions.iter().enumerate() {
            let Some(v) = c.values()[i] else {
                if conditions.iter().any(|c| c.values()[i].is_some()) {
                    return bad(format!("{}'s atmosphere does not define {name}", names[k]));
                }
                continue;
            };
            if !values.iter().any(|x| same(*x, v)) {
                values.push(v);
            }
        }
        if values.len() > 1 {
            values.sort_by(f64::total_cmp);
            axes.push(ConditionAxis {
                condition: i,
                values,
            });
        }
    }
    let grid = ConditionGrid { axes };
    if grid.axes.is_empty() {
        return bad("the tables share every condition: nothing to interpolate".into());
    }
    if grid.count() > MAX_FAMILY_CONDITIONS {
        return bad(format!(
            "{} conditions (at most {MAX_FAMILY_CONDITIONS})",
            grid.count()
        ));
    }
    // Each grid point exactly once.
    let mut slots: Vec<Option<usize>> = vec![None; grid.count()];
    for (k, c) in conditions.iter().enumerate() {
        let index = grid.axes.iter().fold(0, |acc, a| {
            let v = c.values()[a.condition].unwrap_or(f64::NAN);
            acc * a.values.len() + a.values.iter().position(|x| same(*x, v)).unwrap_or(0)
        });
        if let Some(other) = slots[index] {
            return bad(format!(
                "{} and {} have the same conditions ({})",
                names[other],
                names[k],
                c.describe()
            ));
        }
        slots[index] = Some(k);
    }
    if let Some(missing) = slots.iter().position(Option::is_none) {
        let c = grid.conditions_at(missing);
        return bad(format!(
            "no table for {} (a family needs every combination of {}; {} of {} given)",
            c.describe(),
            grid.describe(),
            tables.len(),
            grid.count()
        ));
    }
    let defaults = conditions[0];
    let mut tables: Vec<Option<SkyTable>> = tables.into_iter().map(Some).collect();
    let shards = slots
        .iter()
        .map(|k| {
            tables[k.expect("every slot filled")]
                .take()
                .expect("each table once")
        })
        .collect();
    Ok(Family {
        grid,
        defaults,
        shards,
    })
}

impl Family {
    /// The shards' sky rows as one table (`[condition][altitude][sun]` as altitudes × suns of a
    /// taller altitude axis; only its row count is meaningful) for the sky's compression.
    pub fn stacked(&self) -> SkyTable {
        let first = &self.shards[0];
        let mut axes = first.axes;
        axes.altitude_count *= self.shards.len();
        SkyTable {
            axes,
            channels: first.channels,
            atmosphere_name: first.atmosphere_name.clone(),
            atmosphere_hash: first.atmosphere_hash,
            atmosphere_toml: first.atmosphere_toml.clone(),
            top_radius_m: first.top_radius_m,
            radiance: self
                .shards
                .iter()
                .flat_map(|s| s.radiance.iter().copied())
                .collect(),
            sun_transmittance: self
                .shards
                .iter()
                .flat_map(|s| s.sun_transmittance.iter().copied())
                .collect(),
            toa_irradiance: first.toa_irradiance.clone(),
            aerial: None,
            offgrid: None,
        }
    }

    /// The shard the family shows first.
    pub fn default_shard(&self) -> &SkyTable {
        let w = self
            .grid
            .weights(&self.defaults, &self.defaults, Blending::Radiance);
        &self.shards[w[0].0]
    }
}
