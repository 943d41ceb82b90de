//! The error of [`crate::simulate`], the shorthand that drops a failed run's partial solution.

use crate::scene::SceneError;
use crate::solver::Failure;

/// Why [`crate::simulate`] returned no solution.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// The scene is invalid.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// The run failed; [`crate::Run`] keeps its partial solution in the [`crate::Outcome`].
    #[error("solver failed: {0}")]
    Solver(#[from] Failure),
}
