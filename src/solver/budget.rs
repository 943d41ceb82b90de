//! A wall-clock budget around any [`Integrator`]: the run stops with a `BUDGET_EXCEEDED`
//! failure at the time reached, its counters and partial results kept.

use super::{Advance, Failure, Integrator, Stats};
use std::time::{Duration, Instant};

/// The flag of the failure a budget-stopped run ends with.
pub const BUDGET_EXCEEDED: &str = "BUDGET_EXCEEDED";

/// Sub-intervals are sized to take about this fraction of the budget.
const CHECKS_PER_BUDGET: f64 = 200.0;

/// The failure of a run that used up its budget of `seconds`.
pub(super) fn exceeded(tau: f64, step: f64, seconds: f64) -> Failure {
    let message = format!("the wall-clock budget of {seconds:.1} s is used up");
    Failure { flag: BUDGET_EXCEEDED, code: -1, tau, step, message }
}

/// Checks the elapsed wall time between sub-intervals of each [`Integrator::advance`].
///
/// The first call is passed through unchanged, so that an integrator that estimates its
/// first step from the first output time takes the same steps as without a budget. After
/// that, an interval that would take longer than budget/[`CHECKS_PER_BUDGET`] at the
/// observed rate is split; CVODE and ERKStep step past intermediate times and interpolate
/// there, so this does not change their steps. (`explicit-fixed`, which lands on every
/// time it is given, checks its budget itself.)
pub(crate) struct Budget<'a> {
    inner: Box<dyn Integrator + 'a>,
    budget: Duration,
    start: Instant,
    /// Integration time per wall second, as last measured.
    rate: Option<f64>,
}

impl<'a> Budget<'a> {
    /// Wraps `inner` with a budget of `seconds`, counted from now.
    pub fn new(inner: Box<dyn Integrator + 'a>, seconds: f64) -> Self {
        Budget { inner, budget: Duration::from_secs_f64(seconds), start: Instant::now(), rate: None }
    }
}

impl Integrator for Budget<'_> {
    fn advance(&mut self, tout: f64) -> Result<Advance, Failure> {
        loop {
            let elapsed = self.start.elapsed();
            if elapsed > self.budget {
                return Err(exceeded(self.inner.time(), self.inner.stats().last_step, self.budget.as_secs_f64()));
            }
            let t0 = self.inner.time();
            let chunk = self.rate.map_or(f64::INFINITY, |r| r * self.budget.as_secs_f64() / CHECKS_PER_BUDGET);
            let target = if t0 + chunk < tout { t0 + chunk } else { tout };
            let began = Instant::now();
            let r = self.inner.advance(target)?;
            let wall = began.elapsed().as_secs_f64();
            if wall > 0.0 && self.inner.time() > t0 {
                self.rate = Some((self.inner.time() - t0) / wall);
            }
            if target == tout || matches!(r, Advance::Event(_)) {
                return Ok(r);
            }
        }
    }

    fn time(&self) -> f64 {
        self.inner.time()
    }

    fn state(&self) -> &[f64] {
        self.inner.state()
    }

    fn stats(&self) -> Stats {
        self.inner.stats()
    }
}
