//! Calibrates the hyperelastic constants of [tetfem](../../README.md)'s rubber models from
//! homogeneous test data: uniaxial, equibiaxial and pure-shear nominal stress against
//! stretch, one CSV file per test ([`TestData`]).
//!
//! A fit ([`fit`]) minimizes the weighted residuals of the model's homogeneous response
//! by Levenberg–Marquardt from several starts, and reports ([`FitReport`]) the constants
//! with their standard errors, their correlations and the condition number, the error in
//! every mode, how a fit to each mode alone predicts the others, and the model's Drucker
//! stability over a stretch range, with warnings where any of these is poor. The
//! responses are those the solver computes: closed forms for an incompressible fit, and
//! for a compressible one the `tetfem-material` model itself, its traction-free lateral
//! stretch found by a root find. The report gives the constants as a scene's
//! `[[material]]` table ([`FitReport::scene_material`]) and as JSON
//! ([`FitReport::to_json`]).
//!
//! ```
//! use tetfem_fit::{fit, FitOptions, Mode, Model, ModelKind, TestData, Volume};
//! // Uniaxial and equibiaxial points of a Mooney–Rivlin solid, C10 = 0.2 MPa, C01 = 0.05 MPa.
//! let model = Model { kind: ModelKind::MooneyRivlin, volume: Volume::Incompressible };
//! let truth = [0.2e6, 0.05e6];
//! let csv = |mode: Mode| {
//!     let mut text = format!("# synthetic\nmode,{mode}\nstretch,nominal_stress_pa\n");
//!     for l in [1.2, 1.5, 2.0, 2.5, 3.0] {
//!         text += &format!("{l},{}\n", model.nominal_stress(&truth, mode, l).unwrap());
//!     }
//!     TestData::parse(&text, "synthetic.csv").unwrap()
//! };
//! let data = [csv(Mode::Uniaxial), csv(Mode::Equibiaxial)];
//! let report = fit(&data, model, &FitOptions::default()).unwrap();
//! assert!((report.parameters[0].value / 0.2e6 - 1.0).abs() < 1e-9);
//! assert!((report.parameters[1].value / 0.05e6 - 1.0).abs() < 1e-9);
//! assert!(report.scene_material().contains("model = \"mooney_rivlin\""));
//! assert!(report.stability.stable);
//! ```
#![deny(missing_docs)]

mod data;
mod fit;
mod lm;
mod model;
mod report;
mod stability;

pub use data::{DataPoint, Mode, TestData};
pub use fit::{
    fit, DataSummary, FitOptions, FitReport, ModeError, Parameter, SingleModePrediction, Weighting,
    CORRELATION_WARNING, MISPREDICTION_WARNING, RELATIVE_ERROR_WARNING,
};
pub use model::{compressible_stress, Model, ModelKind, Volume, INCOMPRESSIBLE_SCENE_POISSON};
pub use report::comparison_table;
pub use stability::{drucker_stability, is_drucker_stable, ModeStability, Stability, DEFAULT_STABILITY_RANGE};

use tetfem_material::MaterialError;

/// Why data could not be read or a fit could not be made.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FitError {
    /// A data file that does not follow the format; `line` is 1-based (0: no such line).
    #[error("{file}, line {line}: {reason}")]
    Csv {
        /// The file.
        file: String,
        /// The line.
        line: usize,
        /// What is wrong, in words.
        reason: String,
    },
    /// A data file that cannot be read.
    #[error("reading {file}: {source}")]
    Io {
        /// The file.
        file: String,
        /// The operating system's reason.
        #[source]
        source: std::io::Error,
    },
    /// A request the fit cannot serve (no data, too few points, a bad option).
    #[error("{0}")]
    InvalidInput(String),
    /// Constants the model does not accept.
    #[error("{0}")]
    InvalidParameters(String),
    /// Constants the material crate refuses, with its reason.
    #[error(transparent)]
    Material(#[from] MaterialError),
    /// A compressible model with no traction-free lateral stretch in a test.
    #[error("no traction-free lateral stretch found in {mode} at stretch {stretch}")]
    NoTractionFreeState {
        /// The test.
        mode: Mode,
        /// The stretch.
        stretch: f64,
    },
    /// No start led to an admissible fit.
    #[error("the fit failed: {0}")]
    NoConvergence(String),
}

#[cfg(test)]
mod tests;
