//! `skysvd compress` and `skysvd eval`: SVD compression of a table and its error report.

use crate::progress::Bars;
use anyhow::{bail, Context, Result};
use skysvd::aerial_compress::AerialSettings;
use skysvd::atmosphere::AtmosphereConfig;
use skysvd::compress::{compress, CompressSettings};
use skysvd::eval::{self, aerial_errors, offgrid_errors, AerialErrors, OffGridErrors, TermErrors};
use skysvd::model::{Precision, SkyModel, Transform};
use skysvd::progress::Progress;
use skysvd::sky::SkyEngine;
use skysvd::table::SkyTable;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(clap::Args)]
pub struct CompressArgs {
    /// The .skytable to compress.
    table: PathBuf,
    /// Output model.
    #[arg(short, long, default_value = "sky.skysvd")]
    output: PathBuf,
    /// Target fixed-exposure error in 8-bit display values: a number of codes (1) or a fraction (1/255).
    #[arg(long, default_value = "1/255")]
    max_error: String,
    /// Keep exactly this many terms instead of choosing the smallest meeting --max-error.
    #[arg(long)]
    terms: Option<usize>,
    /// Storage precision of the factors: q8 (leading terms f16, the rest 8-bit), f16 or f32.
    #[arg(long, default_value = "q8")]
    precision: String,
    /// Largest sky part of the model file to choose, bytes (0: no limit; the aerial perspective
    /// has its own --aerial-max-bytes); ignored with --terms.
    #[arg(long, default_value_t = skysvd::compress::PAPER_MODEL_BYTES)]
    max_bytes: usize,
    /// What the SVD factors: gamma (radiance^(1/2.4), default), log, or linear (the paper's).
    #[arg(long, default_value = "gamma")]
    transform: String,
    /// Skip the reweighted second SVD that evens out the worst errors across skies.
    #[arg(long)]
    no_row_weights: bool,
    /// Random off-grid skies compared with the physical reference (0 skips the reference solve).
    #[arg(long, default_value_t = 48)]
    offgrid_skies: usize,
    /// Random directions per off-grid sky.
    #[arg(long, default_value_t = 128)]
    offgrid_directions: usize,
    #[command(flatten)]
    aerial: AerialArgs,
    /// Hide the progress bar.
    #[arg(long, short)]
    quiet: bool,
}

/// The aerial perspective's share of `skysvd compress`.
#[derive(clap::Args)]
pub struct AerialArgs {
    /// Leave the table's aerial perspective out of the model.
    #[arg(long)]
    no_aerial: bool,
    /// Keep exactly this many aerial-perspective terms instead of the most that fit --aerial-max-bytes.
    #[arg(long)]
    aerial_terms: Option<usize>,
    /// Largest size of the aerial-perspective data in the model, bytes.
    #[arg(long, default_value_t = skysvd::aerial_compress::AERIAL_MODEL_BYTES)]
    aerial_max_bytes: usize,
}

impl AerialArgs {
    fn settings(&self) -> Result<Option<AerialSettings>> {
        if self.aerial_terms == Some(0) {
            bail!("--aerial-terms must be at least 1");
        }
        Ok((!self.no_aerial).then_some(AerialSettings {
            terms: self.aerial_terms,
            max_bytes: self.aerial_max_bytes,
            ..AerialSettings::default()
        }))
    }
}

/// "1/255" → 1 code (a fraction of full scale), "0.5" → 0.5 codes (a plain number is in codes).
pub fn parse_max_error(s: &str) -> Result<f64> {
    let value = match s.split_once('/') {
        Some((a, b)) => {
            let (a, b): (f64, f64) = (a.trim().parse()?, b.trim().parse()?);
            a / b * 255.0
        }
        None => s
            .trim()
            .parse::<f64>()
            .with_context(|| format!("--max-error '{s}' is not a number"))?,
    };
    if !(value.is_finite() && value > 0.0) {
        bail!(
            "--max-error '{s}' must be a finite positive number (got {})",
            skysvd::numbers::num(value)
        );
    }
    Ok(value)
}

pub fn run(args: CompressArgs) -> Result<()> {
    let start = Instant::now();
    // Everything refusable is refused before the compression writes anything.
    let max_code_error = parse_max_error(&args.max_error)?;
    skysvd::budget::check_offgrid(args.offgrid_skies, args.offgrid_directions)?;
    let table = SkyTable::load(&args.table)?;
    check_offgrid_solve(&table, args.offgrid_skies, args.offgrid_directions)?;
    let settings = CompressSettings {
        max_code_error,
        terms: args.terms,
        precision: Precision::parse(&args.precision)?,
        transform: Transform::parse(&args.transform)?,
        max_bytes: (args.max_bytes > 0).then_some(args.max_bytes),
        equalise_rows: !args.no_row_weights,
        aerial: args.aerial.settings()?,
        ..CompressSettings::default()
    };
    if args.terms == Some(0) {
        bail!("--terms must be at least 1");
    }
    let bars = Bars::new(args.quiet);
    let (model, report) = compress(&table, &settings, &bars)?;
    model.save(&args.output)?;
    let chosen = &report.curve[model.terms - 1];
    eprintln!(
        "compressed {} -> {}: L = {} terms, {} bytes ({:.1} KB), {:.1} s",
        args.table.display(),
        args.output.display(),
        model.terms,
        chosen.model_bytes,
        chosen.model_bytes as f64 / 1024.0,
        start.elapsed().as_secs_f64()
    );
    print_errors(chosen);
    if let Some(r) = &report.aerial {
        eprintln!(
            "aerial perspective: {} terms, {} bytes ({:.1} KB); file {} bytes; grid in-scatter error adaptive max {:.3} codes, p99.9 {:.3}",
            r.terms,
            r.bytes,
            r.bytes as f64 / 1024.0,
            std::fs::metadata(&args.output)?.len(),
            r.grid_max_code_error,
            r.grid_p999_code_error
        );
    } else if table.aerial.is_some() {
        eprintln!("aerial perspective: left out (--no-aerial)");
    } else {
        eprintln!("aerial perspective: none (the table was baked with --no-aerial)");
    }
    if let Some(o) = offgrid(
        &table,
        &model,
        args.offgrid_skies,
        args.offgrid_directions,
        &bars,
    )? {
        eprintln!("{}", offgrid_line(&o.0));
        if let Some(a) = &o.1 {
            eprintln!("{}", aerial_line(a));
        }
    }
    eprintln!("phases: {}", bars.summary());
    if !report.met_target {
        let limit = if report.capped_by_bytes {
            format!(" (the most that fit --max-bytes {})", args.max_bytes)
        } else {
            String::new()
        };
        eprintln!(
            "warning: {} terms{limit} do not meet --max-error {}",
            model.terms, args.max_error
        );
    }
    Ok(())
}

/// Refuses, before any work, an off-grid check whose solve and samples exceed the memory budget.
fn check_offgrid_solve(table: &SkyTable, skies: usize, directions: usize) -> Result<()> {
    if skies == 0 {
        return Ok(());
    }
    // The table reader validated the embedded atmosphere and its hash.
    let config = AtmosphereConfig::from_toml(&table.atmosphere_toml, "the table's atmosphere")?;
    skysvd::budget::check(
        &skysvd::sky::solve_description(&config),
        skysvd::budget::solve_bytes(&config) + skysvd::budget::offgrid_bytes(skies, directions),
    )?;
    Ok(())
}

/// The off-grid check against the table's atmosphere (`None` for 0 skies).
fn offgrid(
    table: &SkyTable,
    model: &SkyModel,
    skies: usize,
    directions: usize,
    bars: &Bars,
) -> Result<Option<(OffGridErrors, Option<AerialErrors>)>> {
    if skies == 0 {
        return Ok(None);
    }
    let config = AtmosphereConfig::from_toml(&table.atmosphere_toml, "the table's atmosphere")?;
    let engine = SkyEngine::new(config, bars)?;
    bars.phase("off-grid check", 1);
    let errors = offgrid_errors(model, &engine, skies, directions)?;
    bars.advance(1);
    let aerial = match model.aerial {
        Some(_) => {
            bars.phase("aerial perspective check", 1);
            let e = aerial_errors(model, &engine, skies, directions)?;
            bars.advance(1);
            Some(e)
        }
        None => None,
    };
    bars.finish();
    Ok(Some((errors, aerial)))
}

fn aerial_line(e: &AerialErrors) -> String {
    format!(
        "aerial perspective vs reference ({} segments): in-scatter adaptive max {:.3} codes, p99.9 {:.3}; transmittance max |dT| {:.2e}, max |dT| / max(1 % T, 0.002) {:.3}",
        e.segments, e.inscatter_max_code_error, e.inscatter_p999_code_error, e.transmittance_max_abs_error, e.transmittance_max_tolerance_ratio
    )
}

fn offgrid_line(o: &OffGridErrors) -> String {
    format!(
        "off-grid vs reference ({} skies x {} directions): adaptive max {:.3} codes, p99.9 {:.3}, relative RMS {:.2e}",
        o.skies, o.directions_per_sky, o.offgrid_adaptive_max_code_error, o.offgrid_adaptive_p999_code_error, o.offgrid_relative_rms_error
    )
}

fn print_errors(e: &TermErrors) {
    eprintln!(
        "errors: fixed exposure max {:.3} codes; adaptive max {:.3}, p99.9 {:.3} codes; relative RMS {:.2e}",
        e.fixed_max_code_error, e.adaptive_max_code_error, e.adaptive_p999_code_error, e.relative_rms_error
    );
}

#[derive(clap::Args)]
pub struct EvalArgs {
    /// The .skytable the model was compressed from.
    table: PathBuf,
    /// The .skysvd model.
    model: PathBuf,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
    /// Random off-grid skies compared with the physical reference (0 skips the reference solve).
    #[arg(long, default_value_t = 48)]
    offgrid_skies: usize,
    /// Random directions per off-grid sky.
    #[arg(long, default_value_t = 128)]
    offgrid_directions: usize,
    /// Write the per-direction term map and singular-value plot PNGs with this path prefix.
    #[arg(long)]
    plots: Option<PathBuf>,
    /// Hide the progress bar.
    #[arg(long, short)]
    quiet: bool,
}

pub fn run_eval(args: EvalArgs) -> Result<()> {
    skysvd::budget::check_offgrid(args.offgrid_skies, args.offgrid_directions)?;
    let table = SkyTable::load(&args.table)?;
    let model = SkyModel::load(&args.model)?;
    check_offgrid_solve(&table, args.offgrid_skies, args.offgrid_directions)?;
    skysvd::budget::check(
        &format!("evaluating {} terms", model.terms),
        skysvd::budget::evaluate_bytes(&table.axes, model.terms),
    )?;
    if model.axes != table.axes || model.atmosphere_hash != table.atmosphere_hash {
        bail!(
            "{} was not compressed from {}: axes or atmosphere differ",
            args.model.display(),
            args.table.display()
        );
    }
    let bars = Bars::new(args.quiet);
    let exposures = eval::exposures(&table);
    let (curve, term_map) = eval::errors_by_terms(&table, &model, &exposures, 1.0);
    let errors = curve[model.terms - 1].clone();
    let model_bytes = std::fs::metadata(&args.model)?.len() as usize;
    let (offgrid, aerial) = match offgrid(
        &table,
        &model,
        args.offgrid_skies,
        args.offgrid_directions,
        &bars,
    )? {
        Some((o, a)) => (Some(o), a),
        None => (None, None),
    };
    if let Some(prefix) = &args.plots {
        write_plots(prefix, &model, &curve, &term_map)?;
    }
    let report = serde_json::json!({
        "terms": model.terms,
        "model_bytes": model_bytes,
        "precision": model.precision.name(),
        "fixed_max_code_error": errors.fixed_max_code_error,
        "adaptive_max_code_error": errors.adaptive_max_code_error,
        "adaptive_p999_code_error": errors.adaptive_p999_code_error,
        "relative_rms_error": errors.relative_rms_error,
        "offgrid_adaptive_max_code_error": offgrid.as_ref().map(|o| o.offgrid_adaptive_max_code_error),
        "offgrid_adaptive_p999_code_error": offgrid.as_ref().map(|o| o.offgrid_adaptive_p999_code_error),
        "offgrid_relative_rms_error": offgrid.as_ref().map(|o| o.offgrid_relative_rms_error),
        "offgrid_samples": offgrid.as_ref().map(|o| o.skies * o.directions_per_sky),
        "aerial": model.aerial.as_ref().map(|m| serde_json::json!({
            "terms": m.terms,
            "bytes": skysvd::aerial_compress::aerial_bytes(m, &model.axes, model.precision),
            "reference": aerial,
        })),
        "curve": curve,
    });
    if args.json {
        println!("{report}");
    } else {
        println!(
            "terms {} ({} bytes, {})",
            model.terms,
            model_bytes,
            model.precision.name()
        );
        print_errors(&errors);
        if let Some(o) = &offgrid {
            println!("{}", offgrid_line(o));
        }
        if let Some(a) = &aerial {
            println!("{}", aerial_line(a));
        }
        println!("terms  bytes    fixed_max  adaptive_max  adaptive_p999  relative_rms");
        for e in &curve {
            println!(
                "{:>5}  {:>7}  {:>9.3}  {:>12.3}  {:>13.3}  {:>12.2e}",
                e.terms,
                e.model_bytes,
                e.fixed_max_code_error,
                e.adaptive_max_code_error,
                e.adaptive_p999_code_error,
                e.relative_rms_error
            );
        }
    }
    Ok(())
}

fn write_plots(
    prefix: &Path,
    model: &SkyModel,
    curve: &[TermErrors],
    term_map: &[Option<usize>],
) -> Result<()> {
    let with = |suffix: &str| {
        let mut p = prefix.as_os_str().to_owned();
        p.push(suffix);
        PathBuf::from(p)
    };
    skysvd::plot::term_map_png(&with("-term-map.png"), &model.axes, term_map, model.terms)?;
    skysvd::plot::curve_png(&with("-error-curve.png"), curve)?;
    // Term sizes ‖s_k‖ · ‖t_k‖ in the normalised matrix: its singular values when the rows are
    // unweighted (orthogonal factors), the weighted SVD's divided back otherwise.
    let cols = model.axes.directions() * 3;
    let sigma: Vec<f64> = (0..model.terms)
        .map(|k| {
            let s: f64 = model
                .s
                .iter()
                .skip(k)
                .step_by(model.terms)
                .map(|v| (*v as f64).powi(2))
                .sum();
            let t: f64 = model.t[k * cols..(k + 1) * cols]
                .iter()
                .map(|v| (*v as f64).powi(2))
                .sum();
            (s * t).sqrt()
        })
        .collect();
    skysvd::plot::singular_values_png(&with("-singular-values.png"), &sigma)?;
    Ok(())
}
