//! Runs that trail another: an error estimate's comparison runs start beside their base, on
//! other threads, before anyone knows where the base will stop (at a progress level or the
//! steady state, found by root finding). Each takes its next output time only once the base
//! has passed it, and ends at the base's end; its steps are those it would take after the base,
//! since CVODE steps past output times and interpolates back to them.

use crate::solver::{Integrator, Observer, Stats};
use std::cell::Cell;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Condvar, Mutex, PoisonError};
use std::time::{Duration, Instant};

/// How far the base run has got.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Base {
    /// Running, past this output time.
    At(f64),
    /// Ended here, complete.
    Ended(f64),
    /// Failed, or was dropped unfinished: the runs trailing it stop.
    Failed,
}

/// The base run's progress, shared with the runs that trail it.
#[derive(Debug)]
pub(crate) struct Pace {
    base: Mutex<Base>,
    moved: Condvar,
}

impl Pace {
    /// The pace of a base about to start.
    pub fn new() -> Pace {
        Pace { base: Mutex::new(Base::At(0.0)), moved: Condvar::new() }
    }

    /// The pace of a base that ended at `tau_end`.
    pub fn ended(tau_end: f64) -> Pace {
        Pace { base: Mutex::new(Base::Ended(tau_end)), moved: Condvar::new() }
    }

    /// The base has ended, complete at `tau_end`, or else failed (`None`); a base that has
    /// already ended keeps its end.
    pub fn end(&self, tau_end: Option<f64>) {
        self.set(|base| match base {
            Base::At(_) => tau_end.map_or(Base::Failed, Base::Ended),
            ended => ended,
        });
    }

    fn set(&self, to: impl FnOnce(Base) -> Base) {
        let mut base = self.base.lock().unwrap_or_else(PoisonError::into_inner);
        *base = to(*base);
        self.moved.notify_all();
    }

    /// Waits until the base is past `t` or has ended.
    fn past(&self, t: f64) -> Base {
        let base = self.base.lock().unwrap_or_else(PoisonError::into_inner);
        let waiting = |b: &mut Base| matches!(*b, Base::At(at) if at < t);
        *self.moved.wait_while(base, waiting).unwrap_or_else(PoisonError::into_inner)
    }

    /// The sorted output times `outputs` of a run trailing the base, each handed out once the
    /// base has passed it, cut at the base's end (which is handed out last), and none after a
    /// failure of the base. The time spent waiting is added to `waited`.
    pub fn trail<'a>(&'a self, outputs: &'a [f64], waited: &'a Cell<Duration>) -> impl Iterator<Item = f64> + 'a {
        let mut last = f64::NEG_INFINITY;
        outputs.iter().map_while(move |&t| {
            let start = Instant::now();
            let base = self.past(t);
            waited.set(waited.get() + start.elapsed());
            let next = match base {
                Base::At(_) => t,
                Base::Ended(end) => t.min(end),
                Base::Failed => return None,
            };
            (next > last).then(|| {
                last = next;
                next
            })
        })
    }
}

/// The base run's observer: passes everything on to `inner`, and each output time to `pace`.
/// Dropped before the base has ended (a panic in it), it fails the pace, so that nothing waits
/// for the base for ever.
pub(crate) struct Pacer<'a, 'o> {
    pub pace: &'a Pace,
    pub inner: &'a mut (dyn Observer + 'o),
}

impl Observer for Pacer<'_, '_> {
    fn output(&mut self, t: f64, y: &[f64]) {
        self.inner.output(t, y);
        self.pace.set(|base| match base {
            Base::At(_) => Base::At(t),
            ended => ended,
        });
    }
    fn event(&mut self, t: f64, index: usize) {
        self.inner.event(t, index);
    }
    fn advanced(&mut self, t: f64, stats: &Stats) {
        self.inner.advanced(t, stats);
    }
    fn reached(&mut self, integ: &dyn Integrator) {
        self.inner.reached(integ);
    }
    fn interrupt(&self) -> Option<Arc<AtomicBool>> {
        self.inner.interrupt()
    }
}

impl Drop for Pacer<'_, '_> {
    fn drop(&mut self) {
        self.pace.end(None);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trailed(pace: &Pace, outputs: &[f64]) -> Vec<f64> {
        pace.trail(outputs, &Cell::new(Duration::ZERO)).collect()
    }

    #[test]
    fn a_trailing_run_ends_where_the_base_ended() {
        let outputs = [0.0, 1.0, 2.0, 3.0];
        assert_eq!(trailed(&Pace::ended(1.5), &outputs), [0.0, 1.0, 1.5]);
        assert_eq!(trailed(&Pace::ended(2.0), &outputs), [0.0, 1.0, 2.0]);
        assert_eq!(trailed(&Pace::ended(3.0), &outputs), outputs);
        assert_eq!(trailed(&Pace::ended(0.0), &outputs), [0.0]);
        let failed = Pace::new();
        failed.end(None);
        assert!(trailed(&failed, &outputs).is_empty());
        // An end once set stays.
        let pace = Pace::ended(1.5);
        pace.end(None);
        assert_eq!(trailed(&pace, &outputs), [0.0, 1.0, 1.5]);
    }

    #[test]
    fn a_trailing_run_waits_for_the_base_to_pass_each_output() {
        let outputs = [0.0, 1.0, 2.0, 3.0];
        let pace = Pace::new();
        let mut base = ();
        std::thread::scope(|threads| {
            let trailing = threads.spawn(|| {
                let mut got = Vec::new();
                for t in pace.trail(&outputs, &Cell::new(Duration::ZERO)) {
                    // Handed out only once the base is there.
                    let there = match *pace.base.lock().unwrap() {
                        Base::At(at) | Base::Ended(at) => at >= t,
                        Base::Failed => false,
                    };
                    assert!(there, "{t} handed out before the base was there");
                    got.push(t);
                }
                got
            });
            let mut pacer = Pacer { pace: &pace, inner: &mut base };
            for t in [0.0, 1.0, 2.0] {
                std::thread::sleep(Duration::from_millis(20));
                pacer.output(t, &[]);
            }
            // The base stops between outputs, at an event, and reports the stop as an output.
            pacer.output(2.5, &[]);
            pace.end(Some(2.5));
            assert_eq!(trailing.join().unwrap(), [0.0, 1.0, 2.0, 2.5]);
        });
    }

    #[test]
    fn a_base_dropped_unfinished_releases_its_trailing_runs() {
        let pace = Pace::new();
        let mut base = ();
        std::thread::scope(|threads| {
            let trailing = threads.spawn(|| trailed(&pace, &[0.0, 1.0, 2.0]));
            let mut pacer = Pacer { pace: &pace, inner: &mut base };
            pacer.output(0.0, &[]);
            std::thread::sleep(Duration::from_millis(20));
            drop(pacer);
            assert_eq!(trailing.join().unwrap(), [0.0]);
        });
    }
}
