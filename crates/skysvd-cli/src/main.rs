//! `skysvd`: the command-line front end. All logic lives in the `skysvd` library crate.

mod bake;
mod compress;
mod conformance;
#[cfg(test)]
mod fuzz;
mod http;
mod progress;
mod query;
mod render;
mod signals;
mod view;
mod viewcmd;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "skysvd",
    version,
    about = "Physically based sky colour, compressed by SVD for real-time display"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Memory limit for the work asked (e.g. 8G, 512M; default: SKYSVD_MAX_MEMORY, else the
    /// machine's physical memory): a bake, solve, compression or render estimated to need
    /// more is refused before it starts.
    #[arg(long, global = true, value_name = "SIZE")]
    max_memory: Option<String>,
}

#[derive(Subcommand)]
enum Command {
    /// Sky radiance for viewpoints and directions read as CSV (the physical reference path).
    Query(query::QueryArgs),
    /// Tabulate the 4-D sky I(altitude, sun elevation, azimuth, elevation) into a .skytable file.
    Bake(bake::BakeArgs),
    /// Compress a .skytable by truncated SVD into a .skysvd model.
    Compress(compress::CompressArgs),
    /// Error report of a model against its table and the physical reference.
    Eval(compress::EvalArgs),
    /// Serve the real-time WebGL2 viewer (default: the built-in earth model, built and cached on first run).
    View(viewcmd::ViewArgs),
    /// Render a view of a model, table or the reference path to PNG or EXR.
    Render(render::RenderArgs),
    /// Display-speed benchmark: sky-map reconstruction, CPU frame, reference path.
    Bench(render::BenchArgs),
    /// Conformance vectors: a model's answers to probe queries, for testing other implementations.
    Conformance(conformance::ConformanceArgs),
}

fn main() -> ExitCode {
    signals::install();
    let cli = Cli::parse();
    if let Some(size) = &cli.max_memory {
        match skysvd::budget::parse_size(size) {
            Ok(bytes) => skysvd::budget::set_max_memory_bytes(bytes),
            Err(e) => {
                eprintln!("error: --max-memory: {e}");
                return ExitCode::FAILURE;
            }
        }
    }
    let result = match cli.command {
        Command::Query(args) => query::run(args),
        Command::Bake(args) => bake::run(args),
        Command::Compress(args) => compress::run(args),
        Command::Eval(args) => compress::run_eval(args),
        Command::View(args) => viewcmd::run(args),
        Command::Render(args) => render::run(args),
        Command::Bench(args) => render::run_bench(args),
        Command::Conformance(args) => conformance::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", chain_message(&e));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes joined by ": ", skipping a cause whose text the message already
/// ends with (an I/O error shown by its wrapper and again as its source).
fn chain_message(e: &anyhow::Error) -> String {
    let mut message = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if message.ends_with(&text) {
            continue;
        }
        if !message.is_empty() {
            message.push_str(": ");
        }
        message.push_str(&text);
    }
    message
}
