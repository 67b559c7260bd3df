//! `skysvd view`: serve the WebGL2 viewer for a model; with no model, the built-in `earth`
//! model, baked and compressed on first run and cached in the user's cache directory.

use crate::bake::{bake_table, BakeArgs, ConditionArgs};
use crate::progress::Bars;
use anyhow::{Context, Result};
use skysvd::compress::{compress, CompressSettings};
use skysvd::model::SkyModel;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct ViewArgs {
    /// A .skysvd model; default: the built-in earth model (cached after the first run).
    model: Option<PathBuf>,
    /// Port to listen on (0 = any free port).
    #[arg(long, default_value_t = 0)]
    port: u16,
    /// Address to bind.
    #[arg(long, default_value = "127.0.0.1")]
    host: String,
    /// Rebuild the cached built-in model even if it is valid.
    #[arg(long)]
    rebuild: bool,
}

/// Changes whenever the bake or compression changes what they make (2: q8 factors within
/// 800 KB; 3: the asinh sun axis; 4: column groups and the aerial perspective's own
/// transmittance grid; 5: orders ≥ 2 baked at every sun elevation, the gamma aerial fraction,
/// the 8-bit sky SH; 6: deflated blocks, format version 4; 7: 64 aerial elevation rows),
/// so a cached model from an older build is not reused.
const MODEL_REVISION: u32 = 7;

/// Where the built-in model is cached: `$XDG_CACHE_HOME/skysvd` (or the platform's cache
/// directory; `SKYSVD_CACHE_DIR` overrides it).
pub fn cache_dir() -> PathBuf {
    std::env::var_os("SKYSVD_CACHE_DIR")
        .map(PathBuf::from)
        .or_else(|| dirs::cache_dir().map(|d| d.join("skysvd")))
        .unwrap_or_else(|| std::env::temp_dir().join("skysvd-cache"))
}

/// The cached built-in model's bytes, rebuilding it when absent, unreadable or corrupt.
pub fn builtin_model(rebuild: bool) -> Result<Vec<u8>> {
    let dir = cache_dir();
    let path = dir.join(format!(
        "earth-v{}-{MODEL_REVISION}.skysvd",
        env!("CARGO_PKG_VERSION")
    ));
    if !rebuild {
        if let Ok(bytes) = std::fs::read(&path) {
            match SkyModel::from_bytes(&path.display().to_string(), bytes.clone()) {
                Ok(_) => return Ok(bytes),
                Err(e) => eprintln!("cached model is unusable ({e}); rebuilding it"),
            }
        }
    }
    eprintln!(
        "building the built-in earth model (first run only) into {}",
        path.display()
    );
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let args = BakeArgs {
        atmosphere: "earth".into(),
        orders: None,
        conditions: ConditionArgs::default(),
        altitudes: 32,
        altitude_min: 0.0,
        altitude_max: 20000.0,
        sun_elevations: 128,
        sun_min: -12.0,
        sun_max: 90.0,
        sky_map: "64x64".into(),
        channels: "rgb".into(),
        no_aerial: false,
        aerial_grid: crate::bake::DEFAULT_AERIAL_GRID.into(),
        // (The viewer checks nothing against the reference.)
        offgrid_skies: 0,
        offgrid_directions: 0,
        output: path.clone(),
        quiet: false,
    };
    let bars = Bars::new(false);
    let (table, _, _) = bake_table(&args, &bars)?;
    // The compress defaults: the recommended model (docs/error.md).
    let (model, _) = compress(&table, &CompressSettings::default(), &bars)?;
    bars.finish();
    model.save(&path)?;
    eprintln!(
        "cached {} ({} terms, {} bytes)",
        path.display(),
        model.terms_label(),
        model.to_bytes().len()
    );
    Ok(model.to_bytes())
}

pub fn run(args: ViewArgs) -> Result<()> {
    let bytes = match &args.model {
        Some(path) => {
            let bytes =
                std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
            SkyModel::from_bytes(&path.display().to_string(), bytes.clone())?;
            bytes
        }
        None => builtin_model(args.rebuild)?,
    };
    crate::view::serve(bytes, &args.host, args.port, |url| {
        println!("skysvd viewer: {url}")
    })
}
