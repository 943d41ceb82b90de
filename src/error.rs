//! The crate's error type.

use crate::scene::SceneError;
use crate::solver::Failure;
use crate::Solution;

/// Why a run could not complete.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The scene is invalid.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// The integrator failed; `partial` holds everything computed up to `failure.tau`.
    #[error("solver failed: {failure}")]
    Solver {
        /// Flag, τ, step size and message.
        failure: Failure,
        /// The outputs up to the failure, and the state at it.
        partial: Box<Solution>,
    },
}

impl Error {
    /// The results computed before a solver failure.
    pub fn partial(&self) -> Option<&Solution> {
        match self {
            Error::Solver { partial, .. } => Some(partial),
            Error::Scene(_) => None,
        }
    }
}
