//! `skysvd query`: radiance for CSV rows of viewpoint, sun and direction.

use crate::progress::Bars;
use anyhow::{bail, Context, Result};
use rayon::prelude::*;
use skysvd::atmosphere::AtmosphereConfig;
use skysvd::scattering::Scratch;
use skysvd::sky::{SkyEngine, View};
use std::io::Write;

#[derive(clap::Args)]
pub struct QueryArgs {
    /// Input CSV (header altitude_m,sun_elevation_deg,view_azimuth_deg,view_elevation_deg); `-` or none reads stdin.
    input: Option<String>,
    /// A preset (earth, paper, rayleigh) or an atmosphere TOML file.
    #[arg(long, default_value = "earth")]
    atmosphere: String,
    /// Highest scattering order to sum (default: the atmosphere's setting; 0 = until converged).
    #[arg(long)]
    orders: Option<u32>,
    /// Output spectral radiance at these wavelengths (nm, comma separated) instead of colour.
    #[arg(long, value_delimiter = ',')]
    wavelengths: Option<Vec<f64>>,
    /// Hide the progress bar.
    #[arg(long, short)]
    quiet: bool,
    /// Answer from this compressed model (.skysvd) instead of the physical reference: its
    /// linear sRGB radiance, clamped to its axes as at run time.
    #[arg(long, conflicts_with_all = ["atmosphere", "orders", "wavelengths"])]
    model: Option<std::path::PathBuf>,
}

const HEADER: &str = "altitude_m,sun_elevation_deg,view_azimuth_deg,view_elevation_deg";

/// Parses the CSV; errors give the line number.
fn parse_rows(text: &str) -> Result<Vec<(usize, [String; 4], View)>> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    match lines.next() {
        Some((_, h)) if h.trim().replace(' ', "") == HEADER => {}
        Some((i, h)) => bail!(
            "line {}: expected the header '{HEADER}', found '{}'",
            i + 1,
            h.trim()
        ),
        None => bail!("the input is empty: expected the header '{HEADER}'"),
    }
    let mut rows = vec![];
    for (i, line) in lines {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != 4 {
            bail!(
                "line {}: expected 4 comma-separated values, found {}",
                i + 1,
                fields.len()
            );
        }
        let mut v = [0.0; 4];
        for (k, f) in fields.iter().enumerate() {
            v[k] = f
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .with_context(|| {
                    format!(
                        "line {}: column {} ('{f}') is not a finite number",
                        i + 1,
                        HEADER.split(',').nth(k).unwrap()
                    )
                })?;
        }
        let view = View {
            altitude_m: v[0],
            sun_elevation_rad: v[1].to_radians(),
            view_azimuth_rad: v[2].to_radians(),
            view_elevation_rad: v[3].to_radians(),
        };
        rows.push((i + 1, [0, 1, 2, 3].map(|k| fields[k].to_string()), view));
    }
    Ok(rows)
}

pub fn run(args: QueryArgs) -> Result<()> {
    let text = match args.input.as_deref() {
        None | Some("-") => {
            std::io::read_to_string(std::io::stdin().lock()).context("reading stdin")?
        }
        Some(path) => std::fs::read_to_string(path).with_context(|| format!("reading {path}"))?,
    };
    let rows = parse_rows(&text)?;
    if let Some(path) = &args.model {
        return query_model(path, &rows);
    }
    let mut config = AtmosphereConfig::load(&args.atmosphere)?;
    if let Some(orders) = args.orders {
        if orders > 200 {
            bail!("--orders {orders}: at most 200 orders (0 = until converged)");
        }
        config.sampling.max_scattering_order = orders;
    }
    let top = config.top_radius_m - config.bottom_radius_m;
    // Validate every row before the (slower) solve, so a bad row fails fast.
    for (line, _, view) in &rows {
        view.validate(top).with_context(|| format!("line {line}"))?;
    }
    let mut wavelength_index = vec![];
    if let Some(wl) = &args.wavelengths {
        for w in wl {
            if !w.is_finite() {
                bail!("--wavelengths: {w} is not a wavelength");
            }
        }
        // Solve exactly at the requested wavelengths.
        config.sampling.wavelengths_nm = wl.clone();
        config.sampling.wavelengths_nm.sort_by(f64::total_cmp);
        config.sampling.wavelengths_nm.dedup();
        config.validate(&args.atmosphere).context("--wavelengths")?;
        wavelength_index = wl
            .iter()
            .map(|w| {
                config
                    .sampling
                    .wavelengths_nm
                    .iter()
                    .position(|x| x == w)
                    .unwrap()
            })
            .collect();
    }
    let bars = Bars::new(args.quiet);
    let engine = SkyEngine::new(config, &bars)?;
    bars.finish();
    let results: Vec<Vec<f64>> = rows
        .par_iter()
        .map_init(Scratch::default, |scratch, (_, _, view)| {
            engine.spectral_radiance(view, scratch)
        })
        .collect::<skysvd::Result<_>>()?;
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    match &args.wavelengths {
        Some(wl) => {
            let cols: Vec<String> = wl
                .iter()
                .map(|w| format!("radiance_{}", format_nm(*w)))
                .collect();
            writeln!(out, "{HEADER},{}", cols.join(","))?;
        }
        None => writeln!(out, "{HEADER},r,g,b,luminance_cd_m2")?,
    }
    for ((_, fields, _), spectrum) in rows.iter().zip(&results) {
        write!(out, "{}", fields.join(","))?;
        if args.wavelengths.is_some() {
            for &i in &wavelength_index {
                write!(out, ",{:.6e}", spectrum[i])?;
            }
        } else {
            let c = engine.colour(spectrum);
            write!(
                out,
                ",{:.6e},{:.6e},{:.6e},{:.6e}",
                c.linear_srgb[0], c.linear_srgb[1], c.linear_srgb[2], c.luminance_cd_m2
            )?;
        }
        writeln!(out)?;
    }
    out.flush()?;
    Ok(())
}

/// The model's answer per row (r, g, b and luminance, as for the reference).
fn query_model(path: &std::path::Path, rows: &[(usize, [String; 4], View)]) -> Result<()> {
    use skysvd::display::luminance_weight;
    use skysvd::spectrum::LUMINOUS_EFFICACY_LM_PER_W;
    let model = skysvd::model::SkyModel::load(path)?;
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    writeln!(out, "{HEADER},r,g,b,luminance_cd_m2")?;
    for (_, fields, v) in rows {
        let c = model.radiance(
            v.altitude_m,
            v.sun_elevation_rad,
            v.view_azimuth_rad,
            v.view_elevation_rad,
        );
        let luminance = luminance_weight(&c) * LUMINOUS_EFFICACY_LM_PER_W;
        writeln!(
            out,
            "{},{:.6e},{:.6e},{:.6e},{luminance:.6e}",
            fields.join(","),
            c[0],
            c[1],
            c[2]
        )?;
    }
    out.flush()?;
    Ok(())
}

fn format_nm(w: f64) -> String {
    if w.fract() == 0.0 {
        format!("{}", w as i64)
    } else {
        format!("{w}")
    }
}
