//! `skysvd compress` and `skysvd eval`: SVD compression of a table and its error report.

use crate::progress::Bars;
use anyhow::{bail, Context, Result};
use skysvd::aerial_compress::AerialSettings;
use skysvd::compress::{compress, CompressSettings};
use skysvd::eval::{self, AerialErrors, OffGridErrors, OffGridReference, TermErrors};
use skysvd::model::{Codec, Precision, SkyModel, Transform};
use skysvd::progress::Progress;
use skysvd::sky::SkyEngine;
use skysvd::table::SkyTable;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(clap::Args)]
pub struct CompressArgs {
    /// The .skytable to compress, or several: a family's shards, tables of one atmosphere baked
    /// under different conditions (`bake --visibility-km/--ozone-du/--ground-albedo`), every
    /// combination once; the first table's conditions are the family's default.
    #[arg(required = true, num_args = 1..)]
    tables: Vec<PathBuf>,
    /// Output model.
    #[arg(short, long, default_value = "sky.skysvd")]
    output: PathBuf,
    /// Target fixed-exposure error in 8-bit display values: a number of codes (1) or a fraction (1/255).
    #[arg(long, default_value = "1/255")]
    max_error: String,
    /// Target adaptive-exposure maximum error, codes (each sky exposed by its own L98).
    #[arg(long, default_value_t = skysvd::compress::LOSSLESS_TARGETS.adaptive_max)]
    max_adaptive_error: f64,
    /// Target adaptive-exposure 99.9th-percentile error, codes.
    #[arg(long, default_value_t = skysvd::compress::LOSSLESS_TARGETS.adaptive_p999)]
    max_adaptive_p999: f64,
    /// Keep exactly this many terms in every column group instead of choosing the smallest
    /// model meeting the targets.
    #[arg(long)]
    terms: Option<usize>,
    /// Most terms any column group may keep.
    #[arg(long, default_value_t = CompressSettings::default().max_terms)]
    max_terms: usize,
    /// Bands of sky-map elevation rows factored separately: "default" (the horizon rows in
    /// bands of 2, docs/error.md), "one" (a single basis, format version 1), or "0-27,28-31,…".
    #[arg(long, default_value = "default")]
    column_groups: String,
    /// Storage precision of the factors: q8 (leading terms f16, the rest 8-bit), f16 or f32.
    #[arg(long, default_value = "q8")]
    precision: String,
    /// How the file stores a q8 model's blocks: deflate (each term deflated, file version 4) or
    /// none (as they are, versions 1 to 3, for readers built before version 4).
    #[arg(long, default_value = "deflate")]
    codec: String,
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
    /// Random off-grid skies compared with the physical reference (0 skips the check). At the
    /// defaults a table's stored reference samples serve (no solve).
    #[arg(long, default_value_t = eval::DEFAULT_OFFGRID_SKIES)]
    offgrid_skies: usize,
    /// Random directions per off-grid sky.
    #[arg(long, default_value_t = eval::DEFAULT_OFFGRID_DIRECTIONS)]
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
    let mut tables = args
        .tables
        .iter()
        .map(|p| SkyTable::load(p))
        .collect::<skysvd::Result<Vec<_>>>()?;
    // (A family's check between its conditions always solves.)
    let (skies, directions) = (args.offgrid_skies, args.offgrid_directions);
    let aerial = tables[0].aerial.is_some() && !args.aerial.no_aerial;
    if tables.len() > 1 || stored_reference(&tables[0], skies, directions, aerial).is_none() {
        check_offgrid_solve(&tables[0], skies, directions)?;
    }
    let family = match tables.len() {
        1 => None,
        _ => {
            let names: Vec<String> = args
                .tables
                .iter()
                .map(|p| p.display().to_string())
                .collect();
            Some(skysvd::family::gather(std::mem::take(&mut tables), &names)?)
        }
    };
    if let Some(f) = &family {
        warn_albedo_blend(f);
    }
    let table = match &family {
        Some(f) => f.default_shard(),
        None => &tables[0],
    };
    let settings = CompressSettings {
        max_code_error,
        max_adaptive_code_error: args.max_adaptive_error,
        max_adaptive_p999_code_error: args.max_adaptive_p999,
        column_groups: skysvd::compress::parse_column_groups(
            &args.column_groups,
            table.axes.elevation_count,
        )?,
        terms: args.terms,
        max_terms: args.max_terms.max(1),
        precision: Precision::parse(&args.precision)?,
        transform: Transform::parse(&args.transform)?,
        max_bytes: (args.max_bytes > 0).then_some(args.max_bytes),
        equalise_rows: !args.no_row_weights,
        aerial: args.aerial.settings()?,
        codec: Codec::parse(&args.codec)?,
    };
    if args.terms == Some(0) {
        bail!("--terms must be at least 1");
    }
    let bars = Bars::new(args.quiet);
    let (mut model, report) = match &family {
        Some(f) => skysvd::compress::compress_family(f, &settings, &bars)?,
        None => compress(table, &settings, &bars)?,
    };
    model.save(&args.output)?;
    let chosen = &report.errors;
    let source = match &family {
        Some(f) => format!(
            "a family of {} tables ({})",
            f.shards.len(),
            f.grid.describe()
        ),
        None => args.tables[0].display().to_string(),
    };
    eprintln!(
        "compressed {} -> {}: L = {} terms, {} bytes ({:.1} KB), {:.1} s",
        source,
        args.output.display(),
        model.terms_label(),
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
        if let (Some(f), true) = (
            &family,
            r.terms < FEW_AERIAL_TERMS && args.aerial.aerial_terms.is_none(),
        ) {
            eprintln!(
                "warning: only {} aerial terms fit --aerial-max-bytes {}: each of the family's {} conditions has its own transmittance grid and sky SH; raise --aerial-max-bytes for this family",
                r.terms,
                args.aerial.aerial_max_bytes,
                f.shards.len()
            );
        }
    } else if table.aerial.is_some() {
        eprintln!("aerial perspective: left out (--no-aerial)");
    } else {
        eprintln!("aerial perspective: none (the table was baked with --no-aerial)");
    }
    // (After the compression, not beside it: run together, the solve and the SVD's threads
    // slowed each other down, 29.7 -> 43.4 s wall.)
    let aerial = model.aerial.is_some();
    if let Some(reference) = &reference(table, skies, directions, aerial, &bars)? {
        let heading = family.as_ref().map(|_| {
            format!(
                "at the default conditions ({})",
                model.conditions.describe()
            )
        });
        report_offgrid(heading, &model, reference, &bars)?;
    }
    if let (Some(f), true) = (&family, args.offgrid_skies > 0) {
        // Between the baked conditions: the middle of each axis's first cell (in its
        // interpolation coordinate), against the reference solved there.
        let between = between_conditions(f);
        let config = skysvd::conditions::apply(&between, &table.atmosphere()?, "the family")?;
        let engine = SkyEngine::new(config, &bars)?;
        model.set_conditions(&between)?;
        let reference = OffGridReference::solve(&engine, &model.axes, skies, directions, aerial)?;
        let heading = format!("between the baked conditions ({})", between.describe());
        report_offgrid(Some(heading), &model, &reference, &bars)?;
    }
    eprintln!("phases: {}", bars.summary());
    if !report.met_target {
        let limit = if report.capped_by_bytes {
            format!(" (the most that fit --max-bytes {})", args.max_bytes)
        } else {
            String::new()
        };
        eprintln!(
            "warning: {} terms{limit} do not meet the targets (--max-error {}, --max-adaptive-error {}, --max-adaptive-p999 {})",
            model.terms_label(), args.max_error, args.max_adaptive_error, args.max_adaptive_p999
        );
    }
    Ok(())
}

/// Prints the off-grid check of `model` against `reference` (and of its aerial perspective),
/// under `heading` if given.
fn report_offgrid(
    heading: Option<String>,
    model: &SkyModel,
    reference: &OffGridReference,
    bars: &Bars,
) -> Result<()> {
    let (o, a) = offgrid(model, reference, bars)?;
    if let Some(heading) = heading {
        eprintln!("{heading}:");
    }
    eprintln!("{}", offgrid_line(&o));
    if let Some(a) = &a {
        eprintln!("{}", aerial_line(a));
    }
    Ok(())
}

/// A family that varies the ground albedo is blended between its albedos in the model's gamma
/// space, as every condition is; for directions that see the ground, whose radiance is nearly
/// all reflection, that is far from the reference (docs/atmosphere.md, "Ground albedo between
/// the baked values"): worth a warning until the albedo is blended in radiance.
fn warn_albedo_blend(f: &skysvd::family::Family) {
    if f.grid.axes.iter().any(|a| a.name() == "ground_albedo") {
        eprintln!(
            "warning: the family varies ground_albedo: between the baked albedos the model blends in its gamma space, which for directions that see the ground is far from the reference (measured at albedo 0.25: up to 85 % low between albedos 0 and 1, 62 % with 0, 0.5 and 1; docs/atmosphere.md \"Ground albedo between the baked values\"); bake the albedos you show"
        );
    }
}

/// Fewer aerial terms than this give in-scatter errors of tens of codes (a family of three
/// visibilities in 1 MB: 3 terms, 47 codes at the 99.9th percentile): worth a warning.
const FEW_AERIAL_TERMS: usize = 8;

/// The conditions halfway across each axis's first cell in its interpolation coordinate (the
/// farthest from the baked values there), the defaults elsewhere.
fn between_conditions(f: &skysvd::family::Family) -> skysvd::conditions::Conditions {
    let mut v = f.defaults.values();
    for a in &f.grid.axes {
        v[a.condition] = Some(a.value_at(0, 0.5));
    }
    skysvd::conditions::Conditions::from_values(v)
}

/// Refuses, before any work, an off-grid check whose solve and samples exceed the memory budget.
fn check_offgrid_solve(table: &SkyTable, skies: usize, directions: usize) -> Result<()> {
    if skies == 0 {
        return Ok(());
    }
    // The table reader validated the embedded atmosphere and its hash.
    let config = table.atmosphere()?;
    skysvd::budget::check(
        &skysvd::sky::solve_description(&config),
        skysvd::budget::solve_bytes(&config) + skysvd::budget::offgrid_bytes(skies, directions),
    )?;
    Ok(())
}

/// The samples stored with `table` if they serve a check at `skies` × `directions` (with its
/// segments if `aerial`).
fn stored_reference(
    table: &SkyTable,
    skies: usize,
    directions: usize,
    aerial: bool,
) -> Option<&OffGridReference> {
    table
        .offgrid
        .as_ref()
        .filter(|o| o.covers(skies, directions, aerial))
}

/// The off-grid checks' reference for `table`: the samples stored with it when they are the
/// ones asked for (segments too if `aerial`), else solved now from its atmosphere; `None` for 0
/// skies (no check).
fn reference(
    table: &SkyTable,
    skies: usize,
    directions: usize,
    aerial: bool,
    progress: &dyn Progress,
) -> Result<Option<OffGridReference>> {
    if skies == 0 {
        return Ok(None);
    }
    if let Some(stored) = stored_reference(table, skies, directions, aerial) {
        return Ok(Some(stored.clone()));
    }
    let engine = SkyEngine::new(table.atmosphere()?, progress)?;
    Ok(Some(OffGridReference::solve(
        &engine,
        &table.axes,
        skies,
        directions,
        aerial,
    )?))
}

/// The off-grid check of a model against `reference` (and of its aerial perspective, if it
/// has one).
fn offgrid(
    model: &SkyModel,
    reference: &OffGridReference,
    bars: &Bars,
) -> Result<(OffGridErrors, Option<AerialErrors>)> {
    bars.phase("off-grid check", 1);
    let errors = eval::sky_sample_errors(model, &reference.sky);
    bars.advance(1);
    let aerial = match (&model.aerial, &reference.segments) {
        (Some(_), Some(segments)) => {
            bars.phase("aerial perspective check", 1);
            let e = eval::segment_sample_errors(model, segments)?;
            bars.advance(1);
            Some(e)
        }
        _ => None,
    };
    bars.finish();
    Ok((errors, aerial))
}

fn aerial_line(e: &AerialErrors) -> String {
    format!(
        "aerial perspective vs reference ({} segments): in-scatter adaptive max {:.3} codes, p99.9 {:.3} (with the reference's sky: max {:.3}, p99.9 {:.3}); transmittance (reference clamped to [0, 1]) max |dT| {:.2e}, max |dT| / max(1 % T, 0.002) {:.3}, {:.2} % outside; unclamped reference: max |dT| {:.2e}, ratio {:.3}",
        e.segments, e.inscatter_max_code_error, e.inscatter_p999_code_error, e.fraction_max_code_error, e.fraction_p999_code_error, e.transmittance_max_abs_error, e.transmittance_max_tolerance_ratio,
        100.0 * e.transmittance_outside_fraction, e.transmittance_raw_max_abs_error, e.transmittance_raw_max_tolerance_ratio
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
    /// Random off-grid skies compared with the physical reference (0 skips the check). At the
    /// defaults a table's stored reference samples serve (no solve).
    #[arg(long, default_value_t = eval::DEFAULT_OFFGRID_SKIES)]
    offgrid_skies: usize,
    /// Random directions per off-grid sky.
    #[arg(long, default_value_t = eval::DEFAULT_OFFGRID_DIRECTIONS)]
    offgrid_directions: usize,
    /// Write the per-direction term map and singular-value plot PNGs with this path prefix.
    #[arg(long)]
    plots: Option<PathBuf>,
    /// Also check the table itself (uncompressed, interpolated as a model) at the same off-grid
    /// samples: the floor every model of this table shares.
    #[arg(long)]
    floor: bool,
    /// Hide the progress bar.
    #[arg(long, short)]
    quiet: bool,
}

pub fn run_eval(args: EvalArgs) -> Result<()> {
    skysvd::budget::check_offgrid(args.offgrid_skies, args.offgrid_directions)?;
    let table = SkyTable::load(&args.table)?;
    let model = SkyModel::load(&args.model)?;
    if !model.condition_grid.axes.is_empty() {
        bail!(
            "{} is a model family: eval compares a model with the one table it was compressed from (compress prints a family's errors over every shard, at its default conditions and between them)",
            args.model.display()
        );
    }
    let (skies, directions) = (args.offgrid_skies, args.offgrid_directions);
    if stored_reference(&table, skies, directions, model.aerial.is_some()).is_none() {
        check_offgrid_solve(&table, skies, directions)?;
    }
    skysvd::budget::check(
        &format!("evaluating {} terms", model.terms_label()),
        skysvd::budget::evaluate_bytes(
            &table.axes,
            model.groups.iter().map(|g| g.terms).max().unwrap_or(1),
        ),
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
    let (errors, curves, term_map) = eval::model_errors(&table, &model, &exposures, 1.0);
    let model_bytes = std::fs::metadata(&args.model)?.len() as usize;
    // One reference for the model's check and the floor's.
    let aerial = model.aerial.is_some();
    let reference = reference(
        &table,
        args.offgrid_skies,
        args.offgrid_directions,
        aerial,
        &bars,
    )?;
    let (offgrid, aerial) = match &reference {
        Some(r) => {
            let (o, a) = offgrid(&model, r, &bars)?;
            (Some(o), a)
        }
        None => (None, None),
    };
    if let Some(prefix) = &args.plots {
        write_plots(prefix, &model, &curves, &term_map)?;
    }
    let floor = match (&reference, args.floor) {
        // (`self::`: the local `offgrid` above holds the model's figures.)
        (Some(r), true) => Some(self::offgrid(&eval::table_as_model(&table), r, &bars)?.0),
        _ => None,
    };
    let report = serde_json::json!({
        "terms": model.terms(),
        "group_terms": errors.group_terms,
        "column_groups": model.groups.iter().map(|g| [g.first_row, g.first_row + g.rows - 1]).collect::<Vec<_>>(),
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
        "offgrid_floor": floor,
        "aerial": model.aerial.as_ref().map(|m| serde_json::json!({
            "terms": m.terms,
            "bytes": skysvd::aerial_compress::aerial_bytes(m, &model.axes, &model.condition_grid, model.precision, model.codec),
            "reference": aerial,
        })),
        "curve": curves,
    });
    if args.json {
        println!("{report}");
    } else {
        println!(
            "terms {} ({} bytes, {})",
            model.terms_label(),
            model_bytes,
            model.precision.name()
        );
        print_errors(&errors);
        if let Some(o) = &offgrid {
            println!("{}", offgrid_line(o));
        }
        if let Some(o) = &floor {
            println!("floor (the table itself): {}", offgrid_line(o));
        }
        if let Some(a) = &aerial {
            println!("{}", aerial_line(a));
        }
        for (g, curve) in curves.iter().enumerate() {
            let group = &model.groups[g];
            println!(
                "column group {g} (rows {}-{}): the model with this group at each measured count",
                group.first_row,
                group.first_row + group.rows - 1
            );
            println!("terms  bytes    fixed_max  adaptive_max  adaptive_p999  relative_rms");
            for e in curve {
                println!(
                    "{:>5}  {:>7}  {:>9.3}  {:>12.3}  {:>13.3}  {:>12.2e}",
                    e.group_terms[g],
                    e.model_bytes,
                    e.fixed_max_code_error,
                    e.adaptive_max_code_error,
                    e.adaptive_p999_code_error,
                    e.relative_rms_error
                );
            }
        }
    }
    Ok(())
}

fn write_plots(
    prefix: &Path,
    model: &SkyModel,
    curves: &[Vec<TermErrors>],
    term_map: &[Option<usize>],
) -> Result<()> {
    let with = |suffix: &str| {
        let mut p = prefix.as_os_str().to_owned();
        p.push(suffix);
        PathBuf::from(p)
    };
    let most = model.groups.iter().map(|g| g.terms).max().unwrap_or(1);
    skysvd::plot::term_map_png(&with("-term-map.png"), &model.axes, term_map, most)?;
    // The curve of the group that varies most (a one-group model's only one).
    if let Some(curve) = curves.iter().max_by_key(|c| c.len()) {
        skysvd::plot::curve_png(&with("-error-curve.png"), curve)?;
    }
    // Term sizes ‖s_k‖ · ‖t_k‖ in the normalised matrix, group after group: its singular values
    // when the rows are unweighted (orthogonal factors), the weighted SVD's divided back otherwise.
    let sigma: Vec<f64> = model
        .groups
        .iter()
        .flat_map(|g| {
            let cols = g.t.len() / g.terms;
            (0..g.terms).map(move |k| {
                let s: f64 =
                    g.s.iter()
                        .skip(k)
                        .step_by(g.terms)
                        .map(|v| (*v as f64).powi(2))
                        .sum();
                let t: f64 = g.t[k * cols..(k + 1) * cols]
                    .iter()
                    .map(|v| (*v as f64).powi(2))
                    .sum();
                (s * t).sqrt()
            })
        })
        .collect();
    skysvd::plot::singular_values_png(&with("-singular-values.png"), &sigma)?;
    Ok(())
}
