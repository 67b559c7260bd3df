//! `skysvd conformance`: the runtime's answers for one model, which the C, Python and
//! JavaScript bindings and the shaders are tested against (docs/formats.md).

use anyhow::{Context, Result};
use skysvd::conformance::vectors;
use skysvd::model::SkyModel;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct ConformanceArgs {
    /// The .skysvd model.
    model: PathBuf,
    /// Output file (plain text records; '-' for stdout).
    #[arg(short, long, default_value = "-")]
    output: PathBuf,
}

pub fn run(args: ConformanceArgs) -> Result<()> {
    let bytes =
        std::fs::read(&args.model).with_context(|| format!("reading {}", args.model.display()))?;
    let model = SkyModel::from_bytes(&args.model.display().to_string(), bytes.clone())?;
    let text = vectors(&model, &bytes);
    if args.output.as_os_str() == "-" {
        print!("{text}");
    } else {
        skysvd::container::write_atomic(&args.output, text.as_bytes())?;
    }
    Ok(())
}
