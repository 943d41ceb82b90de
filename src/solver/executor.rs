//! Drives an [`Integrator`] through output times and events to a stop.

use super::{Advance, Failure, Integrator, Stats};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// Why [`integrate`] stopped, at [`Integrator::time`]: the solver's view, which
/// [`crate::simulate`] turns into the physical [`crate::StopReason`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Halt {
    /// The last output time was reached.
    End,
    /// A stopping event (its index) crossed zero.
    Event(usize),
}

/// Watches a run. Each method has a default that does nothing.
pub trait Observer {
    /// The state at a requested output time, and at the stop if that is not an output time.
    fn output(&mut self, _t: f64, _y: &[f64]) {}
    /// Event `index` crossed zero at `t`.
    fn event(&mut self, _t: f64, _index: usize) {}
    /// The integrator has advanced to `t`; called at every output and at `ticks`.
    fn advanced(&mut self, _t: f64, _stats: &Stats) {}
    /// Right after each [`Observer::output`] and after the [`Observer::event`]s of one time:
    /// the integrator positioned there, for what it computes besides the state, such as
    /// [`Integrator::quadratures`].
    fn reached(&mut self, _integ: &dyn Integrator) {}
    /// A flag that interrupts the run once set, from any thread (e.g. on Ctrl-C): the run ends
    /// within one right-hand-side evaluation with a [`super::FailureKind::Interrupted`] failure,
    /// its results up to then kept. Asked once, before the run.
    /// Default `None`: not interruptible.
    fn interrupt(&self) -> Option<Arc<AtomicBool>> {
        None
    }
}

impl Observer for () {}

/// Advances `integ` through the sorted `outputs`, reporting to `observer`, until the last
/// output or until one of the events listed in `stops` fires. `outputs` is taken one time at a
/// time, when the integrator is to go there: a run trailing another learns its next output only
/// when the other has passed it. `ticks` are extra times at
/// which only [`Observer::advanced`] is called, e.g. to move a progress bar; the
/// integrator interpolates there, so they do not change its steps.
pub fn integrate(
    integ: &mut dyn Integrator,
    outputs: impl IntoIterator<Item = f64>,
    ticks: &[f64],
    stops: &[usize],
    observer: &mut dyn Observer,
) -> Result<Halt, Failure> {
    let mut ticks = ticks.iter().copied().peekable();
    for tout in outputs {
        if tout <= integ.time() {
            if tout == integ.time() {
                observer.output(tout, integ.state());
                observer.reached(&*integ);
            }
            continue;
        }
        loop {
            while ticks.next_if(|&t| t <= integ.time()).is_some() {}
            let tick = ticks.next_if(|&t| t < tout);
            match integ.advance(tick.unwrap_or(tout))? {
                Advance::Reached if tick.is_some() => observer.advanced(integ.time(), &integ.stats()),
                Advance::Reached => break,
                Advance::Event(fired) => {
                    let t = integ.time();
                    fired.iter().for_each(|&k| observer.event(t, k));
                    // A stopping event is also the last output: one `reached` for both.
                    if let Some(&k) = fired.iter().find(|k| stops.contains(k)) {
                        observer.output(t, integ.state());
                        observer.reached(&*integ);
                        observer.advanced(t, &integ.stats());
                        return Ok(Halt::Event(k));
                    }
                    observer.reached(&*integ);
                }
            }
        }
        observer.output(tout, integ.state());
        observer.reached(&*integ);
        let stats = integ.stats();
        log::debug!(
            "τ = {tout:.6e}: {} steps, last step {:.3e}, order {}",
            stats.steps,
            stats.last_step,
            stats.last_order
        );
        observer.advanced(tout, &stats);
    }
    Ok(Halt::End)
}
