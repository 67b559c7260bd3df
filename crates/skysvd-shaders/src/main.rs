//! `skysvd-shaders`: validate the GLSL of shaders/ with naga and write its translations.
//!
//!     cargo run -p skysvd-shaders                  rewrite shaders/generated/
//!     cargo run -p skysvd-shaders -- --check       exit 1 if shaders/generated/ is stale
//!     cargo run -p skysvd-shaders -- --out DIR --define SKYSVD_TERM_VECTORS=4
//!                                                  translations with defines, into DIR
//!     options: --root DIR (the repository; default: this crate's ../..), --quiet

use std::path::PathBuf;
use std::process::ExitCode;

use skysvd_shaders::{generate, stale, write, Sources, GENERATED_DIR};

const USAGE: &str =
    "usage: skysvd-shaders [--check] [--root DIR] [--out DIR] [--define NAME=VALUE]... [--quiet]";

fn main() -> ExitCode {
    match run() {
        Ok(code) => code,
        Err(message) => {
            eprintln!("skysvd-shaders: {message}");
            ExitCode::from(2)
        }
    }
}

fn run() -> Result<ExitCode, String> {
    let mut root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut out = None;
    let mut defines = Vec::new();
    let mut check = false;
    let mut quiet = false;
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        let mut value = |name: &str| {
            args.next()
                .ok_or_else(|| format!("{name} needs a value\n{USAGE}"))
        };
        match arg.as_str() {
            "--check" => check = true,
            "--quiet" | "-q" => quiet = true,
            "--root" => root = PathBuf::from(value("--root")?),
            "--out" => out = Some(PathBuf::from(value("--out")?)),
            "--define" | "-D" => {
                let d = value("--define")?;
                let (name, v) = d.split_once('=').unwrap_or((d.as_str(), "1"));
                if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
                    return Err(format!("--define {d}: NAME must be an identifier"));
                }
                defines.push((name.to_string(), v.to_string()));
            }
            "--help" | "-h" => {
                println!("{USAGE}");
                return Ok(ExitCode::SUCCESS);
            }
            other => return Err(format!("unknown argument {other}\n{USAGE}")),
        }
    }
    if !defines.is_empty() && out.is_none() {
        return Err("--define changes the translations: give --out DIR (shaders/generated/ holds the default ones)".into());
    }
    let dir = out.unwrap_or_else(|| root.join(GENERATED_DIR));
    let generation = match generate(&Sources::new(&root), &defines) {
        Ok(g) => g,
        Err(failures) => {
            eprintln!("{failures}");
            return Ok(ExitCode::FAILURE);
        }
    };
    if !quiet {
        for (entry, c) in &generation.compiled {
            println!(
                "ok {:<58} {:<8} {} ({} functions reached, {} resources){}",
                entry.file,
                format!("{:?}", entry.stage).to_lowercase(),
                c.translated.dialect.describe(),
                c.reachable_functions().len(),
                c.resources().len(),
                if entry.output.is_some() {
                    ""
                } else {
                    "  [validated only]"
                }
            );
        }
    }
    if check {
        let problems = stale(&generation.files, &dir);
        for p in &problems {
            eprintln!("{}: {p}", dir.display());
        }
        if !problems.is_empty() {
            eprintln!("run `cargo run -p skysvd-shaders` to regenerate");
            return Ok(ExitCode::FAILURE);
        }
        if !quiet {
            println!(
                "{} is up to date ({} files)",
                dir.display(),
                generation.files.len()
            );
        }
        return Ok(ExitCode::SUCCESS);
    }
    let changed =
        write(&generation.files, &dir).map_err(|e| format!("writing {}: {e}", dir.display()))?;
    if !quiet {
        for n in &changed {
            println!("wrote {}", dir.join(n).display());
        }
        println!(
            "{}: {} files, {} changed",
            dir.display(),
            generation.files.len(),
            changed.len()
        );
    }
    Ok(ExitCode::SUCCESS)
}
