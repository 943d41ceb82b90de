//! # grainsort
//!
//! Vertical sorting (segregation) of two-grain mixtures in steep collisional flows, from
//! the Larcher–Jenkins kinetic theory in its dry form and in its water-carried form with a
//! linear concentration profile. The sorting equation is discretised by conservative,
//! well-balanced finite volumes and integrated by SUNDIALS' CVODES (CVODE's adaptive BDF
//! with a banded Jacobian, in the CVODES library), which keeps slow slopes (10°–20°) and long horizons practical.
//!
//! ```
//! use grainsort::{steady_state, Run, Scene, StopReason};
//!
//! // The docs/model.md defaults at 20°, on 100 cells, stopped at 95 % sorting progress.
//! let mut scene = Scene::default();
//! scene.physics.slope_deg = 20.0;
//! scene.grid.cells = 100;
//! scene.time.end = Some(1e5);
//! scene.time.stop_at_progress = Some(0.95);
//!
//! // A failed run is an outcome too: its `failure` says why, its `solution` is kept.
//! let outcome = Run::new(&scene).execute()?;
//! let solution = outcome.into_completed()?;
//! assert_eq!(solution.stop, StopReason::Progress { level: 0.95 });
//! assert!(solution.conservation_error < 1e-12);
//! let t95 = solution.time_to_progress(0.95).expect("the run stopped there");
//! let last = solution.centroids.last().unwrap();
//! assert!(last.z_a > last.z_b, "the larger grains A rise");
//! // Profiles are rows of 2-D arrays: X, c_A and c_B at τ = solution.tau[k], cells at solution.z.
//! let final_x = solution.x.row(solution.x.nrows() - 1);
//! assert_eq!(final_x.len(), solution.z.len());
//!
//! // The final sorted state needs no time integration at all.
//! let steady = steady_state(&scene)?;
//! println!("t_0.95 = {t95:.0}, interface at z* = {:?}", steady.interface);
//! # Ok::<(), grainsort::Error>(())
//! ```
//!
//! Modules: [`model`] (coefficients, steady state), [`discretise`] (finite volumes and the
//! band Jacobian), [`solver`] (the capabilities a [`solver::Problem`] is made of, CVODE and the
//! executor), [`scene`] (configuration and its validation), [`mod@run`] (the one entry point of a
//! run, and its [`Solution`]), [`mod@sensitivity`] (forward sensitivities), [`mod@fit`]
//! (calibration to measurements), [`sweep`] (parameter studies), [`stress`] (the stability
//! grid), [`compare`] (one scene with several methods, measured against a tight reference),
//! [`mod@verify`] (error estimates of a run, and refinement to an accuracy) and [`output`]
//! (files written, and the scene and sweep files a user
//! names, read within a size).

#![warn(missing_docs)]
#![deny(unsafe_code)]

pub mod compare;
pub mod discretise;
mod error;
pub mod fit;
pub mod model;
pub mod output;
pub mod run;
pub mod scene;
pub mod sensitivity;
pub mod solver;
pub mod stress;
pub mod sweep;
pub mod text;
pub mod verify;
mod warning;

pub use error::{Error, FailureRecord};
pub use fit::{fit, FitError, FitOptions, FitProblem, FitResult};
pub use model::{CoefficientSet, Coefficients, Model, Physics};
pub use ndarray;
pub use run::{
    simulate, steady_state, CentroidRow, Mode, Outcome, Prepared, ProgressTime, Run, Solution, SteadyState, StopReason,
    TransportRow, PROGRESS_LEVELS,
};
pub use scene::{CellSpacing, ProfileOutput, Scene, SceneError, Spacing};
pub use sensitivity::{Parameter, Sensitivities};
pub use solver::{Failure, FailureKind, Method, Observer, Options, Stats};
pub use verify::{AccuracyReport, ErrorEstimate, EstimateFailure};
pub use warning::{Allowed, Warning};

/// Version of the SUNDIALS that grainsort was built against, e.g. "6.4.1".
pub fn sundials_version() -> &'static str {
    solver::cvode::sundials_version()
}

/// The Rust examples of the README and of the user guide's pages, compiled and run by
/// `cargo test --doc` so that they stay true.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
#[doc = include_str!("../docs/getting-started.md")]
#[doc = include_str!("../docs/library.md")]
pub struct GuideExamples;
