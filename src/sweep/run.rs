//! The parallel loop of a sweep's scenes.

use super::{Point, Sweep, SweepError};
use crate::run::{Mode, Outcome, Run};
use crate::scene::SceneError;
use crate::solver::Observer;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// What [`run_with`] gave: one result per scene it ran, in the order of its indices (the scenes
/// left when an interrupt came are not run).
#[derive(Debug)]
pub struct Ran<T> {
    /// What `each` returned for each scene run.
    pub results: Vec<T>,
    /// Whether the interrupt flag stopped the sweep before every scene had run.
    pub interrupted: bool,
}

/// Computes the scenes `indices` of `sweep` (e.g. [`Plan::todo`](super::Plan::todo)) in parallel on rayon's
/// current thread pool (run it inside `ThreadPoolBuilder::build()?.install` to choose the
/// number of threads). Each scene is made and validated on the thread that runs it, just
/// before it runs, so the first starts at once. `each` receives every point with its result
/// as soon as that is computed, on the thread that computed it, so it can store or report it
/// at once; a scene refused by its validation comes with `Err(Error::Scene(_))` and is not run.
pub fn run<T: Send>(
    sweep: &Sweep,
    indices: &[usize],
    each: impl Fn(&Point, Result<Outcome, SceneError>) -> T + Sync,
) -> Result<Ran<T>, SweepError> {
    run_with(sweep, indices, None, |_| (), each)
}

/// [`run()`], with each point's run watched by the observer `observer` makes for it, and an
/// `interrupt` flag: once it is set, the scenes not started are left, and those under way stop
/// within one right-hand side. Fails only for a scene whose values do not make a scene at all,
/// which [`Sweep::plan`] refuses first.
pub fn run_with<T, O>(
    sweep: &Sweep,
    indices: &[usize],
    interrupt: Option<&Arc<AtomicBool>>,
    observer: impl Fn(&Point) -> O + Sync,
    each: impl Fn(&Point, Result<Outcome, SceneError>) -> T + Sync,
) -> Result<Ran<T>, SweepError>
where
    T: Send,
    O: Observer,
{
    let stopped = || interrupt.is_some_and(|f| f.load(Ordering::Relaxed));
    let results = indices
        .par_iter()
        .map(|&index| {
            if stopped() {
                return Ok(None);
            }
            let (point, _) = sweep.unvalidated(index)?;
            let mut watch = observer(&point);
            // A sweep runs each scene as given: its `accuracy` is not applied (and warned of).
            let mut run = Run::new(&point.scene).mode(Mode::Plain).observer(&mut watch);
            if let Some(flag) = interrupt {
                run = run.interrupt(flag.clone());
            }
            Ok(Some(each(&point, run.execute())))
        })
        .collect::<Result<Vec<Option<T>>, SweepError>>()?;
    let results: Vec<T> = results.into_iter().flatten().collect();
    Ok(Ran { interrupted: results.len() < indices.len(), results })
}
