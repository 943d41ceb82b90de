//! A wall-clock budget around any [`Integrator`]: the run stops with a
//! [`FailureKind::WallBudget`] failure at the time reached, its counters and partial
//! results kept.

use super::{Advance, Failure, FailureKind, Integrator, Stats};
use std::time::{Duration, Instant};

/// Sub-intervals are sized to take about this fraction of the budget.
const CHECKS_PER_BUDGET: f64 = 200.0;

/// A budget of wall time, counted from its creation.
#[derive(Debug, Clone, Copy)]
pub(super) struct Clock {
    start: Instant,
    budget: Duration,
}

impl Clock {
    /// A budget of `seconds` from now. Any finite positive value works: one beyond
    /// [`Duration::MAX`] (some 5.8·10¹¹ years) is that; zero, negative or NaN is used up.
    pub fn new(seconds: f64) -> Self {
        let budget =
            Duration::try_from_secs_f64(seconds).unwrap_or(if seconds > 0.0 { Duration::MAX } else { Duration::ZERO });
        Clock { start: Instant::now(), budget }
    }

    /// The budget in seconds.
    pub fn seconds(&self) -> f64 {
        self.budget.as_secs_f64()
    }

    /// The failure at `tau` with step `step` if the budget is used up.
    pub fn check(&self, tau: f64, step: f64) -> Result<(), Failure> {
        if self.start.elapsed() <= self.budget {
            return Ok(());
        }
        let message = format!("the wall-clock budget of {} s is used up", self.seconds());
        Err(Failure { kind: FailureKind::WallBudget { budget: self.budget }, tau, step, message })
    }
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
    clock: Clock,
    /// Integration time per wall second, as last measured.
    rate: Option<f64>,
}

impl<'a> Budget<'a> {
    /// Wraps `inner` with a budget of `seconds` (as [`Clock::new`]), counted from now.
    pub fn new(inner: Box<dyn Integrator + 'a>, seconds: f64) -> Self {
        Budget { inner, clock: Clock::new(seconds), rate: None }
    }
}

impl Integrator for Budget<'_> {
    fn advance(&mut self, tout: f64) -> Result<Advance, Failure> {
        loop {
            self.clock.check(self.inner.time(), self.inner.stats().last_step)?;
            let t0 = self.inner.time();
            let chunk = self.rate.map_or(f64::INFINITY, |r| r * self.clock.seconds() / CHECKS_PER_BUDGET);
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

    fn quadratures(&self) -> Option<&[f64]> {
        self.inner.quadratures()
    }

    fn sensitivity(&self, j: usize) -> Option<&[f64]> {
        self.inner.sensitivity(j)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn any_positive_budget_converts() {
        for seconds in [1.0, 1e9, 1e20, f64::MAX, f64::INFINITY] {
            let clock = Clock::new(seconds);
            assert!(clock.check(0.0, 0.0).is_ok(), "{seconds} s is not used up at once");
            assert!(clock.seconds() > 0.0);
        }
        assert_eq!(Clock::new(1e20).budget, Duration::MAX);
        for seconds in [0.0, -1.0, f64::NAN] {
            std::thread::sleep(Duration::from_millis(1));
            assert!(Clock::new(seconds).check(0.0, 0.0).is_err(), "{seconds} s is no budget");
        }
    }

    #[test]
    fn a_used_up_budget_is_typed_and_has_no_sundials_code() {
        let clock = Clock::new(1e-9);
        std::thread::sleep(Duration::from_millis(1));
        let f = clock.check(2.5, 0.1).unwrap_err();
        assert!(matches!(f.kind, FailureKind::WallBudget { .. }), "{f:?}");
        assert_eq!((f.tau, f.step, f.flag_name(), f.code()), (2.5, 0.1, "WALL_BUDGET_EXCEEDED", None));
        assert_ne!(f.code(), Some(sundials_sys::CV_TOO_MUCH_WORK));
    }
}
