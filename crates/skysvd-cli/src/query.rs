//! `skysvd query`: radiance for CSV rows of viewpoint, sun and direction.

use crate::progress::Bars;
use anyhow::{bail, Context, Result};
use rayon::prelude::*;
use skysvd::conditions::{Conditions, NAMES};
use skysvd::scattering::Scratch;
use skysvd::sky::{SkyEngine, View};
use std::io::{BufRead, Write};

#[derive(clap::Args)]
pub struct QueryArgs {
    /// Input CSV (header altitude_m,sun_elevation_deg,view_azimuth_deg,view_elevation_deg, then
    /// optionally, in any order, distance_m for aerial perspective and the conditions
    /// visibility_km, ozone_du, ground_albedo); `-` or none reads stdin.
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

/// The optional column of the length of the view-ray segment, m (aerial perspective); an
/// empty field is the whole ray.
const DISTANCE_COLUMN: &str = "distance_m";

/// Distinct conditions one reference query may solve (each solves the atmosphere, ~10 s for
/// the earth preset): a bound on time, stated before it is spent.
pub const MAX_CONDITION_SOLVES: usize = 64;

fn too_many_conditions() -> String {
    format!("more than {MAX_CONDITION_SOLVES} distinct conditions in one query (each solves the atmosphere); split the input")
}

/// Longest input line, bytes: a longer one (or a stream without newlines, /dev/zero) is an
/// error, so memory stays bounded whatever the input.
pub const MAX_LINE_BYTES: usize = 4096;

/// Rows read, solved and written at a time: memory is bounded by one chunk, not the input.
const CHUNK_ROWS: usize = 4096;

/// An optional input column after the four.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Extra {
    Distance,
    /// A condition, by its index in `conditions::NAMES`.
    Condition(usize),
}

impl Extra {
    fn name(self) -> &'static str {
        match self {
            Extra::Distance => DISTANCE_COLUMN,
            Extra::Condition(i) => NAMES[i].0,
        }
    }

    fn all() -> impl Iterator<Item = Extra> {
        std::iter::once(Extra::Distance).chain((0..NAMES.len()).map(Extra::Condition))
    }
}

/// The optional columns of an input, in their order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Layout {
    pub extras: Vec<Extra>,
}

impl Layout {
    /// Whether rows are segments (the distance column is present).
    pub fn with_distance(&self) -> bool {
        self.extras.contains(&Extra::Distance)
    }

    fn header(&self) -> String {
        std::iter::once(HEADER)
            .chain(self.extras.iter().map(|e| e.name()))
            .collect::<Vec<_>>()
            .join(",")
    }
}

/// One input row: its line number, its fields as written (echoed to the output), the view
/// they describe, with a distance column the segment's length (`None`: the whole ray), and the
/// conditions it asks for (unset: the atmosphere's own).
pub struct Row {
    pub line: usize,
    pub fields: Vec<String>,
    pub view: View,
    pub distance_m: Option<f64>,
    pub conditions: Conditions,
}

/// A finite number in column `column` of line `line`.
fn number(line: usize, column: &str, field: &str) -> Result<f64> {
    let shown: String = field.chars().take(40).collect();
    let x = field
        .parse::<f64>()
        .ok()
        .with_context(|| format!("line {line}: column {column} ('{shown}') is not a number"))?;
    if !x.is_finite() {
        bail!("line {line}: column {column} ('{shown}') is not a finite number");
    }
    Ok(x)
}

/// Parses one data line (1-based `line` for messages) of a file with the optional columns of
/// `layout`; `None` for a blank line. An empty optional field is unset.
pub fn parse_line(line: usize, text: &str, layout: &Layout) -> Result<Option<Row>> {
    if text.trim().is_empty() {
        return Ok(None);
    }
    let fields: Vec<&str> = text.split(',').map(str::trim).collect();
    let expected = 4 + layout.extras.len();
    if fields.len() != expected {
        bail!(
            "line {line}: expected {expected} comma-separated values, found {}",
            fields.len()
        );
    }
    let mut v = [0.0; 4];
    for (k, f) in fields.iter().take(4).enumerate() {
        v[k] = number(line, HEADER.split(',').nth(k).unwrap_or("?"), f)?;
    }
    let mut distance_m = None;
    let mut conditions = [None; 3];
    for (extra, f) in layout.extras.iter().zip(&fields[4..]) {
        if f.is_empty() {
            continue;
        }
        let x = number(line, extra.name(), f)?;
        match extra {
            Extra::Distance => {
                if x < 0.0 {
                    bail!("line {line}: column {DISTANCE_COLUMN} ('{f}') must be a finite distance >= 0 m (empty: the whole ray)");
                }
                distance_m = Some(x);
            }
            Extra::Condition(i) => conditions[*i] = Some(x),
        }
    }
    let conditions = Conditions::from_values(conditions);
    conditions
        .validate()
        .with_context(|| format!("line {line}"))?;
    Ok(Some(Row {
        line,
        fields: fields.iter().map(|f| f.to_string()).collect(),
        distance_m,
        conditions,
        view: View {
            altitude_m: v[0],
            sun_elevation_rad: v[1].to_radians(),
            // Bearings fold in degrees first (exact), so 1e308 is still a direction.
            view_azimuth_rad: v[2].rem_euclid(360.0).to_radians(),
            view_elevation_rad: v[3].to_radians(),
        },
    }))
}

/// Checks a header line (a UTF-8 byte-order mark and spaces are allowed): the four columns,
/// then each optional column at most once, in any order.
pub fn check_header(line: usize, text: &str) -> Result<Layout> {
    let h = text.trim_start_matches('\u{feff}').trim().replace(' ', "");
    let shown: String = text.chars().take(80).collect();
    let optional: Vec<&str> = Extra::all().map(Extra::name).collect();
    let Some(rest) = h.strip_prefix(HEADER) else {
        bail!(
            "line {line}: expected the header '{HEADER}' (then optionally any of {}), found '{}'",
            optional.join(", "),
            shown.trim()
        );
    };
    let mut layout = Layout::default();
    if rest.is_empty() {
        return Ok(layout);
    }
    let Some(rest) = rest.strip_prefix(',') else {
        bail!(
            "line {line}: the header '{}' does not start with '{HEADER}'",
            shown.trim()
        );
    };
    for name in rest.split(',') {
        let Some(extra) = Extra::all().find(|e| e.name() == name) else {
            bail!(
                "line {line}: unknown column '{name}' (the optional columns are {})",
                optional.join(", ")
            );
        };
        if layout.extras.contains(&extra) {
            bail!("line {line}: column '{name}' appears twice");
        }
        layout.extras.push(extra);
    }
    Ok(layout)
}

/// A CSV input read line by line in bounded memory.
pub struct CsvReader<R: BufRead> {
    input: R,
    line: usize,
    buf: Vec<u8>,
    /// The header's optional columns.
    pub layout: Layout,
}

impl<R: BufRead> CsvReader<R> {
    /// Reads and checks the header (the first non-blank line).
    pub fn new(input: R) -> Result<Self> {
        let mut r = CsvReader {
            input,
            line: 0,
            buf: Vec::new(),
            layout: Layout::default(),
        };
        loop {
            match r.next_line()? {
                None => bail!("the input is empty: expected the header '{HEADER}'"),
                Some(t) if t.trim().trim_start_matches('\u{feff}').is_empty() => continue,
                Some(t) => {
                    r.layout = check_header(r.line, &t)?;
                    return Ok(r);
                }
            }
        }
    }

    /// The next line without its end of line, or `None` at the end of the input.
    fn next_line(&mut self) -> Result<Option<String>> {
        self.buf.clear();
        self.line += 1;
        let mut any = false;
        loop {
            let available = self
                .input
                .fill_buf()
                .with_context(|| format!("reading line {}", self.line))?;
            if available.is_empty() {
                break;
            }
            any = true;
            let (take, done) = match available.iter().position(|b| *b == b'\n') {
                Some(i) => (i, true),
                None => (available.len(), false),
            };
            let room = MAX_LINE_BYTES + 1 - self.buf.len().min(MAX_LINE_BYTES + 1);
            self.buf.extend_from_slice(&available[..take.min(room)]);
            self.input.consume(take + usize::from(done));
            if self.buf.len() > MAX_LINE_BYTES {
                bail!(
                    "line {}: longer than {MAX_LINE_BYTES} bytes (not a row of four numbers)",
                    self.line
                );
            }
            if done {
                break;
            }
        }
        if !any {
            return Ok(None);
        }
        if self.buf.last() == Some(&b'\r') {
            self.buf.pop();
        }
        let text = std::str::from_utf8(&self.buf)
            .with_context(|| format!("line {}: not UTF-8 text", self.line))?;
        Ok(Some(text.to_string()))
    }

    /// Up to `max` rows (fewer only at the end of the input).
    pub fn chunk(&mut self, max: usize) -> Result<Vec<Row>> {
        let mut rows = Vec::with_capacity(max.min(CHUNK_ROWS));
        while rows.len() < max {
            let Some(text) = self.next_line()? else { break };
            if let Some(row) = parse_line(self.line, &text, &self.layout)? {
                rows.push(row);
            }
        }
        Ok(rows)
    }
}

fn open_input(input: Option<&str>) -> Result<Box<dyn BufRead>> {
    Ok(match input {
        None | Some("-") => Box::new(std::io::BufReader::new(std::io::stdin())),
        Some(path) => Box::new(std::io::BufReader::new(
            std::fs::File::open(path).with_context(|| format!("reading {path}"))?,
        )),
    })
}

/// A regular file can be read twice: every row is checked before the (slower) solve and before
/// anything is written. Stdin and pipes are checked a chunk at a time (docs/cli.md).
fn is_regular_file(input: Option<&str>) -> bool {
    match input {
        None | Some("-") => false,
        Some(path) => std::fs::metadata(path)
            .map(|m| m.is_file())
            .unwrap_or(false),
    }
}

/// Checks every row of a regular file in bounded memory (one chunk at a time).
fn prevalidate(input: Option<&str>, check: &mut dyn FnMut(&Row) -> Result<()>) -> Result<()> {
    let mut reader = CsvReader::new(open_input(input)?)?;
    loop {
        let rows = reader.chunk(CHUNK_ROWS)?;
        if rows.is_empty() {
            return Ok(());
        }
        rows.iter().try_for_each(&mut *check)?;
    }
}

pub fn run(args: QueryArgs) -> Result<()> {
    let input = args.input.as_deref();
    if let Some(path) = &args.model {
        let model = skysvd::model::SkyModel::load(path)?;
        let check = |row: &Row| check_model_conditions(&model, path, row);
        if is_regular_file(input) {
            prevalidate(input, &mut |row| check(row))?;
        }
        let mut reader = CsvReader::new(open_input(input)?)?;
        if reader.layout.with_distance() && model.aerial.is_none() {
            bail!("the input has a {DISTANCE_COLUMN} column but {} holds no aerial perspective (bake without --no-aerial and compress again, or drop --model for the physical reference)", path.display());
        }
        return query_model(&model, &mut reader, &check);
    }
    let mut config =
        crate::bake::load_atmosphere(&args.atmosphere, args.orders, &Conditions::default())?;
    let mut wavelength_index = vec![];
    if let Some(wl) = &args.wavelengths {
        for w in wl {
            if !w.is_finite() {
                bail!(
                    "--wavelengths: {} is not a wavelength",
                    skysvd::numbers::num(*w)
                );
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
                    .unwrap_or(0)
            })
            .collect();
    }
    let mut solver = Solver::new(config, args.atmosphere.clone(), args.quiet);
    // Validate rows before the (slower) solves, so a bad row fails fast: every row of a file
    // (and the count of distinct conditions it asks for), the first chunk of a stream.
    if is_regular_file(input) {
        let mut distinct = std::collections::HashSet::new();
        prevalidate(input, &mut |row: &Row| {
            solver.check(row)?;
            distinct.insert(condition_key(&row.conditions));
            if distinct.len() > MAX_CONDITION_SOLVES {
                bail!("line {}: {}", row.line, too_many_conditions());
            }
            Ok(())
        })?;
    }
    let mut reader = CsvReader::new(open_input(input)?)?;
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let layout = reader.layout.clone();
    let segments = layout.with_distance();
    let mut header_written = false;
    loop {
        let rows = reader.chunk(CHUNK_ROWS)?;
        rows.iter().try_for_each(|row| solver.check(row))?;
        if !header_written {
            writeln!(
                out,
                "{}",
                output_header(&layout, args.wavelengths.as_deref())
            )?;
            header_written = true;
        }
        if rows.is_empty() {
            break;
        }
        let mut values: Vec<Vec<f64>> = vec![vec![]; rows.len()];
        for (conditions, members) in by_conditions(&rows) {
            let engine = solver.engine(&conditions)?;
            // (spectral radiance, spectral transmittance of the segment; empty without distances).
            let results: Vec<(Vec<f64>, Vec<f64>)> = members
                .par_iter()
                .map_init(Scratch::default, |scratch, &i| {
                    let row = &rows[i];
                    if segments {
                        let d = row.distance_m.unwrap_or(f64::INFINITY);
                        engine.spectral_segment(&row.view, d, scratch)
                    } else {
                        Ok((engine.spectral_radiance(&row.view, scratch)?, vec![]))
                    }
                })
                .collect::<skysvd::Result<_>>()?;
            for (&i, (spectrum, transmittance)) in members.iter().zip(&results) {
                let mut v: Vec<f64> = if args.wavelengths.is_some() {
                    wavelength_index.iter().map(|&i| spectrum[i]).collect()
                } else {
                    let c = engine.colour(spectrum);
                    vec![
                        c.linear_srgb[0],
                        c.linear_srgb[1],
                        c.linear_srgb[2],
                        c.luminance_cd_m2,
                    ]
                };
                if segments {
                    if args.wavelengths.is_some() {
                        v.extend(wavelength_index.iter().map(|&i| transmittance[i]));
                    } else {
                        v.extend(engine.rgb_transmittance(transmittance));
                    }
                }
                values[i] = v;
            }
        }
        for (row, v) in rows.iter().zip(&values) {
            write_row(&mut out, row, v)?;
        }
    }
    out.flush()?;
    Ok(())
}

/// The bits of a row's conditions, as a map key (unset and set values differ).
fn condition_key(c: &Conditions) -> [Option<u64>; 3] {
    c.values().map(|v| v.map(f64::to_bits))
}

/// A chunk's row indices grouped by the conditions they ask for, in order of first appearance.
fn by_conditions(rows: &[Row]) -> Vec<(Conditions, Vec<usize>)> {
    let mut groups: Vec<(Conditions, Vec<usize>)> = vec![];
    let mut index = std::collections::HashMap::new();
    for (i, row) in rows.iter().enumerate() {
        let g = *index
            .entry(condition_key(&row.conditions))
            .or_insert_with(|| {
                groups.push((row.conditions, vec![]));
                groups.len() - 1
            });
        groups[g].1.push(i);
    }
    groups
}

/// The reference atmosphere under the conditions rows ask for: solved on first use, the last
/// few kept (rows usually come grouped by condition).
struct Solver {
    config: skysvd::atmosphere::AtmosphereConfig,
    source: String,
    quiet: bool,
    engines: Vec<([Option<u64>; 3], std::sync::Arc<SkyEngine>)>,
    solves: usize,
    /// Conditions already checked (applying them clones and validates the atmosphere: once
    /// per distinct conditions, not per row; bounded by a chunk plus the solves' limit).
    checked: std::collections::HashSet<[Option<u64>; 3]>,
}

/// Solved atmospheres kept at a time (each holds its source tables).
const KEPT_ENGINES: usize = 2;

impl Solver {
    fn new(config: skysvd::atmosphere::AtmosphereConfig, source: String, quiet: bool) -> Self {
        Solver {
            config,
            source,
            quiet,
            engines: vec![],
            solves: 0,
            checked: Default::default(),
        }
    }

    /// The atmosphere a row asks for, checked (its view and its conditions), not solved.
    fn check(&mut self, row: &Row) -> Result<()> {
        row.view
            .validate()
            .with_context(|| format!("line {}", row.line))?;
        let key = condition_key(&row.conditions);
        if !row.conditions.is_empty() && !self.checked.contains(&key) {
            skysvd::conditions::apply(&row.conditions, &self.config, &self.source)
                .with_context(|| format!("line {}", row.line))?;
            self.checked.insert(key);
        }
        Ok(())
    }

    fn engine(&mut self, conditions: &Conditions) -> Result<std::sync::Arc<SkyEngine>> {
        let key = condition_key(conditions);
        if let Some(i) = self.engines.iter().position(|(k, _)| *k == key) {
            return Ok(self.engines[i].1.clone());
        }
        self.solves += 1;
        if self.solves > MAX_CONDITION_SOLVES {
            bail!(too_many_conditions());
        }
        let config = skysvd::conditions::apply(conditions, &self.config, &self.source)?;
        let bars = Bars::new(self.quiet);
        let engine = std::sync::Arc::new(SkyEngine::new(config, &bars)?);
        bars.finish();
        if self.engines.len() == KEPT_ENGINES {
            self.engines.remove(0);
        }
        self.engines.push((key, engine.clone()));
        Ok(engine)
    }
}

/// A model answers the conditions it holds: a family any (clamped to its axes), one
/// atmosphere only its own.
fn check_model_conditions(
    model: &skysvd::model::SkyModel,
    path: &std::path::Path,
    row: &Row,
) -> Result<()> {
    model
        .resolve_conditions(&row.conditions)
        .with_context(|| format!("line {}: {}", row.line, path.display()))?;
    Ok(())
}

/// The output's header: the input columns, then radiance (colour or per wavelength), then with
/// segments their transmittance (per channel or per wavelength).
fn output_header(layout: &Layout, wavelengths: Option<&[f64]>) -> String {
    let segments = layout.with_distance();
    let mut cols = vec![layout.header()];
    match wavelengths {
        Some(wl) => {
            cols.extend(wl.iter().map(|w| format!("radiance_{}", format_nm(*w))));
            if segments {
                cols.extend(
                    wl.iter()
                        .map(|w| format!("transmittance_{}", format_nm(*w))),
                );
            }
        }
        None => {
            cols.push("r,g,b,luminance_cd_m2".into());
            if segments {
                cols.push("transmittance_r,transmittance_g,transmittance_b".into());
            }
        }
    }
    cols.join(",")
}

/// Writes one output row; a non-finite value is an error naming the line, never "NaN" in CSV.
fn write_row(out: &mut impl Write, row: &Row, values: &[f64]) -> Result<()> {
    if values.iter().any(|v| !v.is_finite()) {
        bail!(
            "line {}: the radiance is not finite ({values:?}); the atmosphere's inputs are out of range",
            row.line
        );
    }
    write!(out, "{}", row.fields.join(","))?;
    for v in values {
        write!(out, ",{v:.6e}")?;
    }
    writeln!(out)?;
    Ok(())
}

/// One viewpoint and sun's reconstructed sky map and aerial volume (consecutive rows share it).
struct ModelFrame {
    key: (f64, f64),
    map: skysvd::model::SkyMap,
    volume: Option<skysvd::aerial::AerialVolume>,
}

/// The model's answer per row (r, g, b and luminance, as for the reference; with distances the
/// segment's in-scatter and transmittance from the model's aerial perspective), a chunk at a time.
fn query_model<R: BufRead>(
    model: &skysvd::model::SkyModel,
    reader: &mut CsvReader<R>,
    check: &dyn Fn(&Row) -> Result<()>,
) -> Result<()> {
    use skysvd::display::luminance_weight;
    use skysvd::spectrum::LUMINOUS_EFFICACY_LM_PER_W;
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let layout = reader.layout.clone();
    let segments = layout.with_distance();
    let mut header_written = false;
    loop {
        let rows = reader.chunk(CHUNK_ROWS)?;
        rows.iter().try_for_each(check)?;
        if !header_written {
            writeln!(out, "{}", output_header(&layout, None))?;
            header_written = true;
        }
        if rows.is_empty() {
            break;
        }
        let mut answers: Vec<([f32; 3], Option<[f32; 3]>)> = vec![([0.0; 3], None); rows.len()];
        for (conditions, members) in by_conditions(&rows) {
            let mut at = model.clone();
            at.set_conditions(&conditions)?;
            let got = model_answers(&at, &rows, &members, segments);
            for (i, a) in members.into_iter().zip(got) {
                answers[i] = a;
            }
        }
        for (row, (c, transmittance)) in rows.iter().zip(&answers) {
            let luminance = luminance_weight(c) * LUMINOUS_EFFICACY_LM_PER_W;
            let mut values = vec![c[0] as f64, c[1] as f64, c[2] as f64, luminance];
            values.extend(transmittance.iter().flatten().map(|t| *t as f64));
            write_row(&mut out, row, &values)?;
        }
    }
    out.flush()?;
    Ok(())
}

/// The model's answers to the rows `members` of a chunk (radiance; with distances the
/// segment's in-scatter and transmittance), one sky map per run of rows with the same
/// viewpoint and sun.
fn model_answers(
    model: &skysvd::model::SkyModel,
    rows: &[Row],
    members: &[usize],
    segments: bool,
) -> Vec<([f32; 3], Option<[f32; 3]>)> {
    members
        .par_iter()
        .map(|&i| &rows[i])
        .map_init(
            || None::<ModelFrame>,
            |cache, row| {
                let v = &row.view;
                let key = (v.altitude_m, v.sun_elevation_rad);
                if cache.as_ref().map(|c| c.key) != Some(key) {
                    *cache = Some(ModelFrame {
                        key,
                        map: model.sky_map(key.0, key.1),
                        volume: segments
                            .then(|| model.aerial_volume(key.0, key.1))
                            .flatten(),
                    });
                }
                let frame = cache.as_ref().expect("just filled");
                let (az, el) = (v.view_azimuth_rad, v.view_elevation_rad);
                match (&frame.volume, row.distance_m) {
                    (Some(volume), Some(d)) => {
                        let ap = volume.aerial_perspective(&frame.map, az, el, d);
                        (ap.inscatter, Some(ap.transmittance))
                    }
                    (Some(volume), None) => {
                        let whole = volume.aerial_perspective(&frame.map, az, el, f64::INFINITY);
                        (whole.inscatter, Some(whole.transmittance))
                    }
                    (None, _) => (frame.map.radiance(az, el), None),
                }
            },
        )
        .collect()
}

fn format_nm(w: f64) -> String {
    if w.fract() == 0.0 {
        format!("{}", w as i64)
    } else {
        format!("{w}")
    }
}
