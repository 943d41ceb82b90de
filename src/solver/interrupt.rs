//! Stopping a run from outside: a flag, set from any thread, that the right-hand side checks.

use super::{Problem, RhsError};
use std::sync::atomic::{AtomicBool, Ordering};

/// A [`Problem`] whose right-hand side fails with [`RhsError::Interrupted`] once `flag` is set,
/// and is `problem` otherwise.
///
/// The check is one relaxed load per evaluation, against the evaluation's O(N) work, and it
/// stops an integrator within one evaluation wherever it is, even inside a long step or a
/// Newton iteration. The integrators treat the error as unrecoverable and end with a
/// [`super::FailureKind::Interrupted`] failure at the time reached, their results kept.
pub struct Interruptible<'a, P> {
    problem: &'a P,
    flag: Option<&'a AtomicBool>,
}

impl<'a, P: Problem> Interruptible<'a, P> {
    /// `problem`, interrupted once `flag` is set; never with `None`.
    pub fn new(problem: &'a P, flag: Option<&'a AtomicBool>) -> Self {
        Interruptible { problem, flag }
    }
}

impl<P: Problem> Problem for Interruptible<'_, P> {
    crate::solver::forward_state!(problem);
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
        // Relaxed: the flag orders nothing else, and the next evaluation sees it soon enough.
        if self.flag.is_some_and(|f| f.load(Ordering::Relaxed)) {
            return Err(RhsError::Interrupted);
        }
        self.problem.rhs(t, y, dy)
    }
    fn quadrature_count(&self) -> usize {
        self.problem.quadrature_count()
    }
    fn quadrature(&self, t: f64, y: &[f64], q: &mut [f64]) -> Result<(), RhsError> {
        self.problem.quadrature(t, y, q)
    }
    fn sensitivity_count(&self) -> usize {
        self.problem.sensitivity_count()
    }
    fn initial_sensitivity(&self, j: usize, s0: &mut [f64]) {
        self.problem.initial_sensitivity(j, s0)
    }
    fn sensitivity_scale(&self, j: usize) -> f64 {
        self.problem.sensitivity_scale(j)
    }
    fn sensitivity_rhs(
        &self,
        t: f64,
        y: &[f64],
        ydot: &[f64],
        s: &[&[f64]],
        sdot: &mut [&mut [f64]],
    ) -> Result<(), RhsError> {
        self.problem.sensitivity_rhs(t, y, ydot, s, sdot)
    }
}
