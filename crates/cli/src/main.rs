//! `tetfem`: the command-line program. It parses arguments, chains the library crates and
//! prints; the physics lives in the libraries.

mod beam;
mod memory;
mod meshfile;
mod model;
mod plot;
mod report;
mod run;
mod scene;
mod study;
mod vtk;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Finite-element simulation of soft solids on tetrahedral meshes.
#[derive(Debug, Parser)]
#[command(name = "tetfem", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Skip the memory checks: build meshes and factorizations whatever their estimated
    /// size against the memory available (one that does not fit then fails or is killed
    /// part-way). `TETFEM_MEMORY_LIMIT` (e.g. `8GB`) caps all the memory tetfem may use.
    #[arg(long, global = true)]
    ignore_memory_limit: bool,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Solve a scene file (TOML); without a file, the embedded default scene (the course
    /// beam, linear and Neo-Hookean, written to out/).
    Run(run::RunArgs),
    /// Print what a scene will build and compute (mesh, DOFs, factorization memory)
    /// without solving.
    Check(run::CheckArgs),
    /// Convert a tet mesh between formats (by extension), or mesh an STL surface by voxels
    /// or TetGen.
    Mesh(meshfile::MeshArgs),
    /// Run a scene at several mesh resolutions and settings, and report what accuracy each
    /// costs in time and memory (study.csv, study.json, study.svg, study.png).
    Study(study::StudyArgs),
    /// Describe a tet mesh: counts, volume, quality, regions, markers, problems.
    Info(meshfile::InfoArgs),
    /// The course's cantilever experiment: a box clamped at x = 0, loaded on the bottom of
    /// its right half.
    Beam(beam::BeamArgs),
}

/// Exit code of a run that finished but did not converge (its files say `unconverged`).
pub const EXIT_UNCONVERGED: u8 = 2;

fn main() -> ExitCode {
    let cli = Cli::parse();
    memory::set_ignore_limit(cli.ignore_memory_limit);
    let result = match cli.command {
        Command::Run(args) => run::run(&args),
        Command::Check(args) => run::check(&args),
        Command::Mesh(args) => meshfile::mesh_command(&args),
        Command::Info(args) => meshfile::info_command(&args),
        Command::Study(args) => study::study(&args),
        Command::Beam(args) => beam::run(&args),
    };
    match result {
        Ok(code) => code,
        Err(err) => {
            eprintln!("error: {err}");
            for cause in err.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::FAILURE
        }
    }
}
