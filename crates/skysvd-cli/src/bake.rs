//! `skysvd bake`: tabulate the 4-D sky for an atmosphere into a `.skytable` file.

use crate::progress::Bars;
use anyhow::{bail, Context, Result};
use skysvd::aerial::AerialAxes;
use skysvd::atmosphere::AtmosphereConfig;
use skysvd::bake::{bake, baked_aerial, BakeSettings};
use skysvd::conditions::Conditions;
use skysvd::sky::SkyEngine;
use skysvd::table::{ChannelSet, SkyTable};
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args, Clone)]
pub struct BakeArgs {
    /// A preset (earth, paper, rayleigh) or an atmosphere TOML file.
    #[arg(long, default_value = "earth")]
    pub atmosphere: String,
    /// Highest scattering order (default: the atmosphere's setting; 0 = until converged).
    #[arg(long)]
    pub orders: Option<u32>,
    #[command(flatten)]
    pub conditions: ConditionArgs,
    /// Number of viewpoint altitudes.
    #[arg(long, default_value_t = 32)]
    pub altitudes: usize,
    /// Lowest viewpoint altitude, m (an eye height above the ground).
    #[arg(long, default_value_t = 0.0)]
    pub altitude_min: f64,
    /// Highest viewpoint altitude, m.
    #[arg(long, default_value_t = 20000.0)]
    pub altitude_max: f64,
    /// Number of sun elevations.
    #[arg(long, default_value_t = 128)]
    pub sun_elevations: usize,
    /// Lowest sun elevation, degrees.
    #[arg(long, default_value_t = -12.0, allow_negative_numbers = true)]
    pub sun_min: f64,
    /// Highest sun elevation, degrees.
    #[arg(long, default_value_t = 90.0, allow_negative_numbers = true)]
    pub sun_max: f64,
    /// Sky-map size AZIMUTHSxELEVATIONS.
    #[arg(long, default_value = "64x64")]
    pub sky_map: String,
    /// Channels: rgb (linear sRGB), xyz or luminance.
    #[arg(long, default_value = "rgb")]
    pub channels: String,
    /// Skip the aerial perspective (baked by default for rgb tables).
    #[arg(long)]
    pub no_aerial: bool,
    /// Aerial-perspective grid AZIMUTHSxELEVATIONSxDISTANCES.
    #[arg(long, default_value = DEFAULT_AERIAL_GRID)]
    pub aerial_grid: String,
    /// Off-grid reference samples solved and stored with an rgb table, so that `compress` and
    /// `eval` of it at the same counts need no atmosphere solve (0: none).
    #[arg(long, default_value_t = skysvd::eval::DEFAULT_OFFGRID_SKIES)]
    pub offgrid_skies: usize,
    /// Directions (and aerial segments) per off-grid sky.
    #[arg(long, default_value_t = skysvd::eval::DEFAULT_OFFGRID_DIRECTIONS)]
    pub offgrid_directions: usize,
    /// Output file.
    #[arg(short, long, default_value = "sky.skytable")]
    pub output: PathBuf,
    /// Hide the progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Conditions applied to the atmosphere (docs/atmosphere.md "Conditions"); unset: its own.
#[derive(clap::Args, Clone, Default)]
pub struct ConditionArgs {
    /// Meteorological visibility at the ground, km (Koschmieder, 550 nm): scales the aerosols.
    #[arg(long)]
    pub visibility_km: Option<f64>,
    /// Total ozone column, Dobson units: scales the ozone.
    #[arg(long)]
    pub ozone_du: Option<f64>,
    /// Ground albedo, 0..1 (spectrally flat).
    #[arg(long)]
    pub ground_albedo: Option<f64>,
}

impl ConditionArgs {
    pub fn conditions(&self) -> Conditions {
        Conditions {
            visibility_km: self.visibility_km,
            ozone_du: self.ozone_du,
            ground_albedo: self.ground_albedo,
        }
    }
}

/// The atmosphere of a preset or TOML file, limited to `orders` scattering orders, under
/// `conditions` (the one loader of `bake`, `query` and `render --reference`).
pub fn load_atmosphere(
    name: &str,
    orders: Option<u32>,
    conditions: &Conditions,
) -> Result<AtmosphereConfig> {
    let mut config = AtmosphereConfig::load(name)?;
    if let Some(orders) = orders {
        if orders > 200 {
            bail!("--orders {orders}: at most 200 orders (0 = until converged)");
        }
        config.sampling.max_scattering_order = orders;
    }
    Ok(skysvd::conditions::apply(conditions, &config, name)?)
}

pub fn parse_sky_map(s: &str) -> Result<(usize, usize)> {
    let (a, b) = s
        .split_once(['x', 'X'])
        .with_context(|| format!("--sky-map '{s}': expected AZIMUTHSxELEVATIONS, e.g. 64x64"))?;
    let parse = |v: &str| {
        v.trim()
            .parse::<usize>()
            .with_context(|| format!("--sky-map '{s}': '{v}' is not a count"))
    };
    Ok((parse(a)?, parse(b)?))
}

/// `--aerial-grid`'s default: [`AerialAxes::earth`] (a test checks they agree).
pub const DEFAULT_AERIAL_GRID: &str = "16x64x16";

/// The aerial perspective's grid from `--aerial-grid AZxELxD`, validated.
pub fn parse_aerial_grid(s: &str) -> Result<AerialAxes> {
    let counts: Vec<&str> = s.split(['x', 'X']).collect();
    let [az, el, d] = counts[..] else {
        bail!("--aerial-grid '{s}': expected AZIMUTHSxELEVATIONSxDISTANCES, e.g. {DEFAULT_AERIAL_GRID}");
    };
    let parse = |v: &str| {
        v.trim()
            .parse::<usize>()
            .with_context(|| format!("--aerial-grid '{s}': '{v}' is not a count"))
    };
    let axes = AerialAxes {
        azimuth_count: parse(az)?,
        elevation_count: parse(el)?,
        distance_count: parse(d)?,
    };
    axes.validate()
        .with_context(|| format!("--aerial-grid '{s}'"))?;
    Ok(axes)
}

/// Builds the engine and bakes; returns the table and prints nothing.
pub fn bake_table(
    args: &BakeArgs,
    bars: &Bars,
) -> Result<(SkyTable, std::time::Duration, std::time::Duration)> {
    let config = load_atmosphere(&args.atmosphere, args.orders, &args.conditions.conditions())?;
    let (azimuths, elevations) = parse_sky_map(&args.sky_map)?;
    use skysvd::numbers::num;
    for (name, v) in [
        ("--altitude-min", args.altitude_min),
        ("--altitude-max", args.altitude_max),
        ("--sun-min", args.sun_min),
        ("--sun-max", args.sun_max),
    ] {
        if !v.is_finite() {
            bail!("{name}: {} is not a finite number", num(v));
        }
    }
    let top = skysvd::sky::VIEWPOINT_ALTITUDE_MAX_M;
    if !(0.0 <= args.altitude_min
        && args.altitude_min < args.altitude_max
        && args.altitude_max <= top)
    {
        bail!(
            "--altitude-min {} / --altitude-max {}: altitudes must satisfy 0 <= min < max <= {} m",
            num(args.altitude_min),
            num(args.altitude_max),
            num(top),
        );
    }
    if args.sun_min < -20.0 || args.sun_max > 90.0 {
        bail!(
            "--sun-min/--sun-max: sun elevations must lie in -20..=90 degrees (the model's range)"
        );
    }
    let mut settings = BakeSettings::paper(config.bottom_radius_m);
    settings.axes.altitude_count = args.altitudes;
    settings.axes.altitude_min_m = args.altitude_min;
    settings.axes.altitude_max_m = args.altitude_max;
    settings.axes.sun_elevation_count = args.sun_elevations;
    settings.axes.sun_elevation_min_rad = args.sun_min.to_radians();
    settings.axes.sun_elevation_max_rad = args.sun_max.to_radians();
    settings.axes.azimuth_count = azimuths;
    settings.axes.elevation_count = elevations;
    settings.channels = ChannelSet::parse(&args.channels)?;
    let aerial = parse_aerial_grid(&args.aerial_grid)?;
    settings.aerial = (!args.no_aerial).then_some(aerial);
    skysvd::budget::check_offgrid(args.offgrid_skies, args.offgrid_directions)?;
    settings.offgrid = (args.offgrid_skies, args.offgrid_directions);
    settings.axes.validate()?;
    // The whole run's memory, before the solve (the table is allocated only after it).
    let channels = settings.channels.count();
    let aerial = baked_aerial(&settings);
    skysvd::budget::check(
        &skysvd::bake::bake_description(&settings.axes, channels, aerial.as_ref()),
        skysvd::budget::solve_bytes(&config)
            + skysvd::budget::bake_bytes(&settings.axes, channels, aerial.as_ref()),
    )?;
    let start = Instant::now();
    let engine = SkyEngine::new(config, bars)?;
    let solve = start.elapsed();
    let table = bake(&engine, &settings, bars)?;
    bars.finish();
    Ok((table, solve, start.elapsed() - solve))
}

pub fn run(args: BakeArgs) -> Result<()> {
    let bars = Bars::new(args.quiet);
    let start = Instant::now();
    let (table, solve, tabulate) = bake_table(&args, &bars)?;
    table.save(&args.output)?;
    let (min, max) = table
        .radiance
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(*v), hi.max(*v))
        });
    let size = std::fs::metadata(&args.output)
        .map(|m| m.len())
        .unwrap_or(0);
    let a = &table.axes;
    eprintln!(
        "baked {} ({}): {} altitudes x {} sun elevations x {}x{} directions x {} channels = {} entries, {:.1} MB",
        args.output.display(),
        table.atmosphere_name,
        a.altitude_count,
        a.sun_elevation_count,
        a.azimuth_count,
        a.elevation_count,
        table.channel_count(),
        table.radiance.len(),
        size as f64 / 1e6
    );
    match &table.aerial {
        Some(x) => eprintln!(
            "aerial perspective: {}x{} directions x {} distances = {} fractions",
            x.axes.azimuth_count,
            x.axes.elevation_count,
            x.axes.distance_count,
            x.fraction.len()
        ),
        None if !args.no_aerial => eprintln!(
            "no aerial perspective: it is baked for rgb tables only (--channels {})",
            args.channels
        ),
        None => {}
    }
    eprintln!(
        "time {:.1} s (solve {:.1} s, tabulate {:.1} s, write {:.1} s); radiance {min:.3e} .. {max:.3e} {}",
        start.elapsed().as_secs_f64(),
        solve.as_secs_f64(),
        tabulate.as_secs_f64(),
        (start.elapsed() - solve - tabulate).as_secs_f64(),
        table.channels.unit()
    );
    eprintln!("phases: {}", bars.summary());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aerial_grids_parse_or_say_why_not() {
        assert_eq!(
            parse_aerial_grid(DEFAULT_AERIAL_GRID).unwrap(),
            AerialAxes::earth()
        );
        assert_eq!(parse_aerial_grid("8X4x2").unwrap().distance_count, 2);
        for (bad, why) in [
            ("16x32", "AZIMUTHSxELEVATIONSxDISTANCES"),
            ("16x32x16x2", "AZIMUTHSxELEVATIONSxDISTANCES"),
            ("16xbigx16", "'big' is not a count"),
            ("16x31x16", "even"),
            ("16x32x1", "aerial distance count"),
            ("1000x32x16", "aerial azimuth count"),
        ] {
            let e = format!("{:#}", parse_aerial_grid(bad).unwrap_err());
            assert!(e.contains(why) && e.contains(bad), "{bad}: {e}");
        }
    }
}
