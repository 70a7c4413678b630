//! `tetfem`: the command-line program. It parses arguments, chains the library crates and
//! prints; the physics lives in the libraries.

mod beam;
mod check;
mod console;
mod distributed;
mod dynamics;
mod fit;
mod memory;
mod meshfile;
mod model;
mod path;
mod picture;
mod plot;
mod probe;
mod report;
mod results;
mod run;
mod scene;
#[cfg(test)]
mod scene_fuzz;
mod selection;
mod study;
mod validate;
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
    Check(check::CheckArgs),
    /// Convert a tet mesh between formats (by extension), or mesh an STL surface by voxels
    /// or TetGen.
    Mesh(meshfile::MeshArgs),
    /// Run a scene at several mesh resolutions and settings, and report what accuracy each
    /// costs in time and memory (study.csv, study.json, study.svg, study.png).
    Study(study::StudyArgs),
    /// Describe a tet mesh: counts, volume, quality, regions, markers, problems.
    Info(meshfile::InfoArgs),
    /// Calibrate hyperelastic constants from uniaxial, equibiaxial and pure-shear test
    /// data (CSV), with their standard errors, stability and a scene `[[material]]` table.
    Fit(fit::FitArgs),
    /// The course's cantilever experiment: a box clamped at x = 0, loaded on the bottom of
    /// its right half.
    Beam(beam::BeamArgs),
}

/// Exit code of a run that finished but did not converge (its files say `unconverged`).
pub const EXIT_UNCONVERGED: u8 = 2;
/// Exit code of every error: bad arguments or input, an output folder in use, a failed
/// write. Nothing was replaced.
const EXIT_ERROR: u8 = 1;

fn main() -> ExitCode {
    // clap's own exit code for bad arguments is 2, which tetfem keeps for "computed but not
    // converged".
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // Help and --version go to stdout; a closed pipe there is no error.
            let _ = e.print();
            return if e.use_stderr() { ExitCode::from(EXIT_ERROR) } else { ExitCode::SUCCESS };
        }
    };
    memory::set_ignore_limit(cli.ignore_memory_limit);
    let result = match cli.command {
        Command::Run(args) => run::run(&args),
        Command::Check(args) => check::check(&args),
        Command::Mesh(args) => meshfile::mesh_command(&args),
        Command::Info(args) => meshfile::info_command(&args),
        Command::Study(args) => study::study(&args),
        Command::Beam(args) => beam::run(&args),
        Command::Fit(args) => fit::fit_command(&args),
    };
    console::flush();
    match result {
        Ok(code) => match console::stdout_error() {
            // What the command printed is its result (`info`, `check`): losing it is an error.
            Some(e) if code == ExitCode::SUCCESS => {
                console::errln!("error: writing to standard output: {e}");
                ExitCode::from(EXIT_ERROR)
            }
            _ => code,
        },
        Err(err) => {
            console::errln!("error: {err}");
            for cause in err.chain().skip(1) {
                console::errln!("  caused by: {cause}");
            }
            ExitCode::from(EXIT_ERROR)
        }
    }
}
