//! `skysvd`: the command-line front end. All logic lives in the `skysvd` library crate.

mod bake;
mod progress;
mod query;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "skysvd", version, about = "Physically based sky colour, compressed by SVD for real-time display")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Sky radiance for viewpoints and directions read as CSV (the physical reference path).
    Query(query::QueryArgs),
    /// Tabulate the 4-D sky I(altitude, sun elevation, azimuth, elevation) into a .skytable file.
    Bake(bake::BakeArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Query(args) => query::run(args),
        Command::Bake(args) => bake::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
