//! Solver failures, callback panics and recoverable right-hand-side errors.

mod common;

use grainsort::scene::ProfileOutput;
use grainsort::solver::{self, BandSink, Configuration, FailureKind, Observer, Options, Problem, RhsError, System};
use grainsort::{Run, StopReason};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Issue #2, test 9: an exhausted step budget is a typed error that keeps what was computed.
#[test]
fn max_steps_gives_a_typed_error_with_partial_results() {
    let mut s = common::scene(25.0, 100, 6000.0);
    // The distance's quadrature is in the error test: the first five steps reach 5e-6.
    s.time.outputs = Some(vec![1e-6, 1e-5, 1e-4, 1e-3, 1e-2]);
    s.time.output_count = None;
    s.solver.max_steps = 5;
    let outcome = Run::new(&s).execute().unwrap();
    let (Some(failure), partial) = (&outcome.failure, &outcome.solution) else { panic!("{:?}", outcome.solution.stop) };
    assert_eq!(failure.kind, FailureKind::StepBudget { max_steps: 5, method: solver::Method::Bdf });
    assert_eq!((failure.flag_name(), failure.code()), ("CV_TOO_MUCH_WORK", Some(-1)));
    assert!(failure.tau > 0.0 && failure.tau < 6000.0 && failure.step > 0.0, "{failure:?}");
    assert_eq!(partial.stats.steps, 5);
    assert_eq!(partial.tau_end, failure.tau);
    assert!(partial.centroids.len() > 1, "outputs before the failure are kept: {failure:?} {:?}", partial.centroids);
    assert!(partial.centroids.iter().all(|c| c.tau <= failure.tau));
    assert_eq!(partial.x.nrows(), 1, "the state at the failure is kept");
    let msg = grainsort::Error::from(failure.clone()).to_string();
    assert!(msg.contains("CV_TOO_MUCH_WORK") && msg.contains("τ =") && msg.contains("step size"), "{msg}");
}

/// dy/dt = −y, with a panic or a one-off recoverable error injected into the right-hand side.
struct Decay {
    panic_at: Option<f64>,
    fail_once: Cell<bool>,
}

impl System for Decay {
    fn len(&self) -> usize {
        3
    }
    fn initial_state(&self) -> Vec<f64> {
        vec![1.0, 2.0, 3.0]
    }
    fn bandwidths(&self) -> (usize, usize) {
        (0, 0)
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
        if self.panic_at.is_some_and(|p| t > p) {
            panic!("injected panic at t = {t}");
        }
        if t > 0.5 && self.fail_once.replace(false) {
            return Err(RhsError::NonFinite);
        }
        dy.iter_mut().zip(y).for_each(|(d, y)| *d = -y);
        Ok(())
    }
    fn jacobian<S: BandSink>(&self, _t: f64, y: &[f64], jac: &mut S) {
        (0..y.len()).for_each(|i| jac.set(i, i, -1.0));
    }
}

fn solve(problem: &Decay) -> Vec<f64> {
    let options = Options { rtol: 1e-8, atol: 1e-12, ..Options::default() };
    let mut integ = solver::integrator(Problem::new(problem), &(), &options).unwrap();
    solver::integrate(integ.as_mut(), [1.0], &[], &[], &mut ()).unwrap();
    integ.state().to_vec()
}

#[test]
fn a_recoverable_rhs_error_is_retried() {
    let y = solve(&Decay { panic_at: None, fail_once: Cell::new(true) });
    assert!((y[2] - 3.0 * (-1.0f64).exp()).abs() < 1e-6, "{y:?}");
}

#[test]
fn a_panic_in_a_callback_unwinds_through_cvode_as_a_rust_panic() {
    let result = std::panic::catch_unwind(|| solve(&Decay { panic_at: Some(0.3), fail_once: Cell::new(false) }));
    let payload = result.unwrap_err();
    let msg = payload.downcast_ref::<String>().unwrap();
    assert!(msg.contains("injected panic"), "{msg}");
    // CVODE was freed during the unwind and a new run still works.
    let y = solve(&Decay { panic_at: None, fail_once: Cell::new(false) });
    assert!((y[0] - (-1.0f64).exp()).abs() < 1e-6);
}

/// Sets its interrupt flag at the output with this index, as a Ctrl-C handler would from
/// another thread.
struct InterruptAt(usize, Arc<AtomicBool>, usize);

impl Observer for InterruptAt {
    fn output(&mut self, _t: f64, _y: &[f64]) {
        if self.2 == self.0 {
            self.1.store(true, Ordering::Relaxed);
        }
        self.2 += 1;
    }
}

/// Every method stops at the first right-hand side after the interrupt, with a typed failure
/// and the results up to it; the flag is not a panic, a recoverable error nor a retry.
#[test]
fn an_interrupt_ends_every_method_with_its_results_kept() {
    for method in [
        Configuration::BDF_BAND,
        Configuration::BDF_BAND_DQ,
        Configuration::ADAMS,
        Configuration::ERK,
        Configuration::EXPLICIT_FIXED,
    ] {
        let mut s = common::scene(25.0, 50, 6000.0);
        s.time.output_count = Some(10);
        s.time.spacing = grainsort::scene::Spacing::Linear;
        s.output.profiles = ProfileOutput::All;
        s.solver = s.solver.with_configuration(method);
        let times = s.output_times();
        let flag = Arc::new(AtomicBool::new(false));
        let mut observer = InterruptAt(3, flag.clone(), 0);
        let outcome = Run::new(&s).observer(&mut observer).interrupt(flag).execute().unwrap();
        let (Some(failure), partial) = (&outcome.failure, &outcome.solution) else { panic!("{method}") };
        assert_eq!(failure.kind, FailureKind::Interrupted, "{method}: {failure:?}");
        assert_eq!(
            (failure.flag_name(), failure.code(), failure.message.as_str()),
            ("INTERRUPTED", None, "interrupted")
        );
        assert_eq!(partial.stop, StopReason::SolverFailure);
        // Outputs 0 … 3, then the state the integrator had reached, before output 4.
        assert_eq!(partial.tau.as_slice().unwrap()[..4], times[..4], "{method}");
        assert!(partial.tau.len() <= 5 && partial.tau_end == failure.tau, "{method}: {failure:?}");
        assert!(failure.tau >= times[3] && failure.tau < times[4], "{method}: {failure:?}");
        assert!(partial.conservation_error < 1e-12, "{method}: {}", partial.conservation_error);
    }
}
