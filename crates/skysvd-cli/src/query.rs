//! `skysvd query`: radiance for CSV rows of viewpoint, sun and direction.

use crate::progress::Bars;
use anyhow::{bail, Context, Result};
use rayon::prelude::*;
use skysvd::atmosphere::AtmosphereConfig;
use skysvd::scattering::Scratch;
use skysvd::sky::{SkyEngine, View};
use std::io::{BufRead, Write};

#[derive(clap::Args)]
pub struct QueryArgs {
    /// Input CSV (header altitude_m,sun_elevation_deg,view_azimuth_deg,view_elevation_deg, and
    /// optionally ,distance_m for aerial perspective); `-` or none reads stdin.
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

/// The optional fifth column: the length of the view-ray segment, m (aerial perspective); an
/// empty field is the whole ray.
const DISTANCE_COLUMN: &str = "distance_m";

/// Longest input line, bytes: a longer one (or a stream without newlines, /dev/zero) is an
/// error, so memory stays bounded whatever the input.
pub const MAX_LINE_BYTES: usize = 4096;

/// Rows read, solved and written at a time: memory is bounded by one chunk, not the input.
const CHUNK_ROWS: usize = 4096;

/// One input row: its line number, its fields as written (echoed to the output), the view
/// they describe and, with a distance column, the segment's length (`None`: the whole ray).
pub struct Row {
    pub line: usize,
    pub fields: Vec<String>,
    pub view: View,
    pub distance_m: Option<f64>,
}

/// Parses one data line (1-based `line` for messages) of a file with or without the distance
/// column; `None` for a blank line.
pub fn parse_line(line: usize, text: &str, with_distance: bool) -> Result<Option<Row>> {
    if text.trim().is_empty() {
        return Ok(None);
    }
    let fields: Vec<&str> = text.split(',').map(str::trim).collect();
    let expected = 4 + usize::from(with_distance);
    if fields.len() != expected {
        bail!(
            "line {line}: expected {expected} comma-separated values, found {}",
            fields.len()
        );
    }
    let distance_m = match fields.get(4) {
        None | Some(&"") => None,
        Some(f) => {
            let shown: String = f.chars().take(40).collect();
            let d = f.parse::<f64>().ok().with_context(|| {
                format!("line {line}: column {DISTANCE_COLUMN} ('{shown}') is not a number")
            })?;
            if !(d.is_finite() && d >= 0.0) {
                bail!("line {line}: column {DISTANCE_COLUMN} ('{shown}') must be a finite distance >= 0 m (empty: the whole ray)");
            }
            Some(d)
        }
    };
    let mut v = [0.0; 4];
    for (k, f) in fields.iter().take(4).enumerate() {
        let column = HEADER.split(',').nth(k).unwrap_or("?");
        let shown: String = f.chars().take(40).collect();
        let x = f
            .parse::<f64>()
            .ok()
            .with_context(|| format!("line {line}: column {column} ('{shown}') is not a number"))?;
        if !x.is_finite() {
            bail!("line {line}: column {column} ('{shown}') is not a finite number");
        }
        v[k] = x;
    }
    Ok(Some(Row {
        line,
        fields: fields.iter().map(|f| f.to_string()).collect(),
        distance_m,
        view: View {
            altitude_m: v[0],
            sun_elevation_rad: v[1].to_radians(),
            // Bearings fold in degrees first (exact), so 1e308 is still a direction.
            view_azimuth_rad: v[2].rem_euclid(360.0).to_radians(),
            view_elevation_rad: v[3].to_radians(),
        },
    }))
}

/// Checks a header line (a UTF-8 byte-order mark and spaces are allowed): whether it has the
/// distance column.
pub fn check_header(line: usize, text: &str) -> Result<bool> {
    let h = text.trim_start_matches('\u{feff}').trim().replace(' ', "");
    if h == HEADER {
        return Ok(false);
    }
    if h == format!("{HEADER},{DISTANCE_COLUMN}") {
        return Ok(true);
    }
    let shown: String = text.chars().take(80).collect();
    bail!(
        "line {line}: expected the header '{HEADER}' (optionally ',{DISTANCE_COLUMN}'), found '{}'",
        shown.trim()
    );
}

/// A CSV input read line by line in bounded memory.
pub struct CsvReader<R: BufRead> {
    input: R,
    line: usize,
    buf: Vec<u8>,
    /// Whether the header has the distance column.
    pub with_distance: bool,
}

impl<R: BufRead> CsvReader<R> {
    /// Reads and checks the header (the first non-blank line).
    pub fn new(input: R) -> Result<Self> {
        let mut r = CsvReader {
            input,
            line: 0,
            buf: Vec::new(),
            with_distance: false,
        };
        loop {
            match r.next_line()? {
                None => bail!("the input is empty: expected the header '{HEADER}'"),
                Some(t) if t.trim().trim_start_matches('\u{feff}').is_empty() => continue,
                Some(t) => {
                    r.with_distance = check_header(r.line, &t)?;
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
            if let Some(row) = parse_line(self.line, &text, self.with_distance)? {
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
fn prevalidate(input: Option<&str>, check: &dyn Fn(&Row) -> Result<()>) -> Result<()> {
    let mut reader = CsvReader::new(open_input(input)?)?;
    loop {
        let rows = reader.chunk(CHUNK_ROWS)?;
        if rows.is_empty() {
            return Ok(());
        }
        rows.iter().try_for_each(check)?;
    }
}

pub fn run(args: QueryArgs) -> Result<()> {
    let input = args.input.as_deref();
    if let Some(path) = &args.model {
        let model = skysvd::model::SkyModel::load(path)?;
        if is_regular_file(input) {
            prevalidate(input, &|_| Ok(()))?;
        }
        let mut reader = CsvReader::new(open_input(input)?)?;
        if reader.with_distance && model.aerial.is_none() {
            bail!("the input has a {DISTANCE_COLUMN} column but {} holds no aerial perspective (bake without --no-aerial and compress again, or drop --model for the physical reference)", path.display());
        }
        return query_model(&model, &mut reader);
    }
    let mut config = AtmosphereConfig::load(&args.atmosphere)?;
    if let Some(orders) = args.orders {
        if orders > 200 {
            bail!("--orders {orders}: at most 200 orders (0 = until converged)");
        }
        config.sampling.max_scattering_order = orders;
    }
    let top = config.top_radius_m - config.bottom_radius_m;
    let check = |row: &Row| -> Result<()> {
        row.view
            .validate(top)
            .with_context(|| format!("line {}", row.line))?;
        Ok(())
    };
    // Validate rows before the (slower) solve, so a bad row fails fast: every row of a file,
    // the first chunk of a stream.
    if is_regular_file(input) {
        prevalidate(input, &check)?;
    }
    let mut reader = CsvReader::new(open_input(input)?)?;
    let first = reader.chunk(CHUNK_ROWS)?;
    first.iter().try_for_each(check)?;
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
    let bars = Bars::new(args.quiet);
    let engine = SkyEngine::new(config, &bars)?;
    bars.finish();
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let segments = reader.with_distance;
    writeln!(
        out,
        "{}",
        output_header(segments, args.wavelengths.as_deref())
    )?;
    let mut rows = first;
    while !rows.is_empty() {
        rows.iter().try_for_each(check)?;
        // (spectral radiance, spectral transmittance of the segment; empty without distances).
        let results: Vec<(Vec<f64>, Vec<f64>)> = rows
            .par_iter()
            .map_init(Scratch::default, |scratch, row| {
                if segments {
                    let d = row.distance_m.unwrap_or(f64::INFINITY);
                    engine.spectral_segment(&row.view, d, scratch)
                } else {
                    Ok((engine.spectral_radiance(&row.view, scratch)?, vec![]))
                }
            })
            .collect::<skysvd::Result<_>>()?;
        for (row, (spectrum, transmittance)) in rows.iter().zip(&results) {
            let mut values: Vec<f64> = if args.wavelengths.is_some() {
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
                    values.extend(wavelength_index.iter().map(|&i| transmittance[i]));
                } else {
                    values.extend(engine.rgb_transmittance(transmittance));
                }
            }
            write_row(&mut out, row, &values)?;
        }
        rows = reader.chunk(CHUNK_ROWS)?;
    }
    out.flush()?;
    Ok(())
}

/// The output's header: the input columns, then radiance (colour or per wavelength), then with
/// segments their transmittance (per channel or per wavelength).
fn output_header(segments: bool, wavelengths: Option<&[f64]>) -> String {
    let mut cols = vec![HEADER.to_string()];
    if segments {
        cols.push(DISTANCE_COLUMN.into());
    }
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
) -> Result<()> {
    use skysvd::display::luminance_weight;
    use skysvd::spectrum::LUMINOUS_EFFICACY_LM_PER_W;
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let segments = reader.with_distance;
    let mut header_written = false;
    loop {
        let rows = reader.chunk(CHUNK_ROWS)?;
        if !header_written {
            writeln!(out, "{}", output_header(segments, None))?;
            header_written = true;
        }
        if rows.is_empty() {
            break;
        }
        let answers: Vec<([f32; 3], Option<[f32; 3]>)> = rows
            .par_iter()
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
                            let whole =
                                volume.aerial_perspective(&frame.map, az, el, f64::INFINITY);
                            (whole.inscatter, Some(whole.transmittance))
                        }
                        (None, _) => (frame.map.radiance(az, el), None),
                    }
                },
            )
            .collect();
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

fn format_nm(w: f64) -> String {
    if w.fract() == 0.0 {
        format!("{}", w as i64)
    } else {
        format!("{w}")
    }
}
