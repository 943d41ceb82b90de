//! Running a scene: one entry point, [`Run`], for a plain run, a run with its error estimate
//! (`--verify`), a run refined to an accuracy (`--accuracy`) and a run with forward
//! sensitivities, each ending in an [`Outcome`].
//!
//! ```
//! use grainsort::{Run, Scene, StopReason};
//!
//! let mut scene = Scene::default();
//! scene.grid.cells = 50;
//! scene.time.stop_at_progress = Some(0.9);
//! let outcome = Run::new(&scene).execute()?;
//! assert!(outcome.failure.is_none());
//! assert_eq!(outcome.solution.stop, StopReason::Progress { level: 0.9 });
//! # Ok::<(), grainsort::scene::SceneError>(())
//! ```
//!
//! A scene is validated and resolved once ([`Prepared`]); the run takes the prepared value and
//! nothing reads the scene again. `Err` is for a refused scene only: a solver failure is an
//! outcome whose `failure` says why and whose `solution` holds everything computed up to it.

mod events;
mod layer;
pub(crate) mod pace;
mod prepared;
mod recorder;
mod solution;
mod steady;
pub mod summary;

pub use events::{Event, PROGRESS_LEVELS};
pub(crate) use prepared::across_interface;
pub use prepared::{Prepared, Requests};
pub use solution::{
    by_level, same_level, CentroidRow, ProgressTime, Solution, StopReason, TransportRow, INCOMPLETE_PROGRESS,
};
pub use steady::{steady_state, SteadyState};
pub use summary::{Summary, TransportSummary};

use crate::scene::{Scene, SceneError};
use crate::sensitivity::{self, Parameter, Sensitivities};
use crate::solver::{self, Failure, FailureKind, Halt, Observer, Problem, Sensitivity, Stats, System as _};
use crate::verify::{self, AccuracyReport, ErrorEstimate, EstimateFailure};
use crate::Warning;
use events::EventFunctions;
use recorder::{Ending, Recorder};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

/// What a run computes besides the solution.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Mode {
    /// The scene as given.
    Plain,
    /// The scene as given, and the estimated error of its results ([`mod@crate::verify`]).
    Verify,
    /// The scene refined until every t_p and final centroid is estimated within this relative
    /// error ([`crate::verify`]'s refinement).
    Accuracy(f64),
}

/// One run of a scene, configured builder-style and then executed.
#[must_use = "a run does nothing until it is executed"]
pub struct Run<'a> {
    source: Source<'a>,
    observer: Option<&'a mut dyn Observer>,
    interrupt: Option<Arc<AtomicBool>>,
    mode: Option<Mode>,
    sensitivities: Vec<Parameter>,
}

enum Source<'a> {
    Scene(&'a Scene),
    Prepared(Box<Prepared>),
}

/// How a run ended: everything it computed.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The solution: complete, or up to the failure.
    pub solution: Solution,
    /// The failure that ended the run early, if any: a solver failure with its τ, step size
    /// and flag, or a solution found not finite ([`FailureKind::NonFinite`]).
    pub failure: Option<Failure>,
    /// With [`Mode::Verify`] or [`Mode::Accuracy`]: the estimated error of the solution's
    /// results, or why it could not be estimated.
    pub estimate: Option<Result<ErrorEstimate, EstimateFailure>>,
    /// With [`Mode::Accuracy`]: what was tried and used, and whether the target was reached.
    pub accuracy: Option<AccuracyReport>,
    /// With [`Run::sensitivities`], for a run that completed: the sensitivities of its results.
    pub sensitivities: Option<Sensitivities>,
    /// With [`Mode::Accuracy`], when a later round of the refinement failed (its run, or its
    /// estimate) after an earlier one was verified: that round. This outcome is the earlier one.
    pub failed_round: Option<Box<Outcome>>,
}

impl Outcome {
    /// The outcome of a run alone: its solution and failure.
    pub(crate) fn new(solution: Solution, failure: Option<Failure>) -> Outcome {
        Outcome { solution, failure, estimate: None, accuracy: None, sensitivities: None, failed_round: None }
    }

    /// The solution of a run that completed, or the failure of one that did not (whose partial
    /// solution this drops: read `solution` first to keep it).
    pub fn into_completed(self) -> Result<Solution, Failure> {
        match self.failure {
            None => Ok(self.solution),
            Some(f) => Err(f),
        }
    }
}

impl<'a> Run<'a> {
    /// A run of `scene`, validated when the run is executed. The mode is the scene's: refined to
    /// its `accuracy` when it gives one, else as given.
    pub fn new(scene: &'a Scene) -> Self {
        Run { source: Source::Scene(scene), observer: None, interrupt: None, mode: None, sensitivities: Vec::new() }
    }

    /// A run of a scene prepared before (validated and resolved).
    pub fn prepared(prepared: Prepared) -> Self {
        let source = Source::Prepared(Box::new(prepared));
        Run { source, observer: None, interrupt: None, mode: None, sensitivities: Vec::new() }
    }

    /// Reports the outputs and progress of every integration of the run (the comparison runs of
    /// an estimate included) to `observer` as they happen.
    pub fn observer(self, observer: &'a mut dyn Observer) -> Self {
        Run { observer: Some(observer), ..self }
    }

    /// Ends the run within one right-hand-side evaluation once `flag` is set, from any thread
    /// (e.g. on Ctrl-C), with a [`FailureKind::Interrupted`] failure and its results kept.
    pub fn interrupt(self, flag: Arc<AtomicBool>) -> Self {
        Run { interrupt: Some(flag), ..self }
    }

    /// Computes `mode`'s results, whatever the scene's `accuracy` says.
    pub fn mode(self, mode: Mode) -> Self {
        Run { mode: Some(mode), ..self }
    }

    /// [`Mode::Verify`].
    pub fn verify(self) -> Self {
        self.mode(Mode::Verify)
    }

    /// [`Mode::Accuracy`] with `target`.
    pub fn accuracy(self, target: f64) -> Self {
        self.mode(Mode::Accuracy(target))
    }

    /// Integrates the forward sensitivities of the results with respect to `params`
    /// ([`mod@crate::sensitivity`]); each parameter once, and a method that has them.
    pub fn sensitivities(self, params: &[Parameter]) -> Self {
        Run { sensitivities: params.to_vec(), ..self }
    }

    /// Runs it. `Err` when the scene or the request is refused, before anything is computed.
    pub fn execute(self) -> Result<Outcome, SceneError> {
        let Run { source, observer, interrupt, mode, sensitivities } = self;
        let prepared = match source {
            Source::Scene(scene) => Prepared::new(scene)?,
            Source::Prepared(p) => *p,
        };
        let mode = mode.unwrap_or(match prepared.scene.accuracy {
            Some(target) => Mode::Accuracy(target),
            None => Mode::Plain,
        });
        sensitivity::check(&prepared, &sensitivities)?;
        let mut ignore = ();
        let observer = observer.unwrap_or(&mut ignore);
        let context = Context { observer, interrupt: interrupt.as_deref() };
        match mode {
            Mode::Plain => Ok(plain(prepared, &sensitivities, context)),
            Mode::Verify => {
                let scene = prepared.scene.clone();
                Ok(verify::verified(&scene, context, false, |context| plain(prepared, &sensitivities, context)))
            }
            Mode::Accuracy(target) => {
                if !sensitivities.is_empty() {
                    return Err(SceneError::Conflict {
                        field: "accuracy",
                        other: "sensitivities",
                        why: "refinement changes the grid and the tolerances: take the sensitivities on the scene \
                              the refinement ends on",
                    });
                }
                verify::refine(prepared, target, context)
            }
        }
    }
}

/// Where the integrations of one [`Run`] report, and what interrupts them.
pub(crate) struct Context<'o, 'i> {
    pub observer: &'o mut dyn Observer,
    pub interrupt: Option<&'i AtomicBool>,
}

impl Context<'_, '_> {
    /// The same observer and interrupt, for one more integration.
    pub fn reborrow(&mut self) -> Context<'_, '_> {
        Context { observer: &mut *self.observer, interrupt: self.interrupt }
    }
}

/// A run of `prepared` as given, with the sensitivities of `params` if any.
fn plain(prepared: Prepared, params: &[Parameter], context: Context) -> Outcome {
    let mut prepared = prepared;
    if prepared.scene.accuracy.is_some() {
        prepared.warnings.push(Warning::AccuracyNotApplied);
    }
    if params.is_empty() {
        let (solution, failure) = integrate(&prepared, None, context);
        return Outcome::new(solution, failure);
    }
    let (solution, failure, sensitivities) = sensitivity::integrate(&prepared, params, context);
    Outcome { sensitivities, ..Outcome::new(solution, failure) }
}

/// Integrates `prepared` on its layer's operator, projected onto its bounds and conserved
/// mean, with `sensitivity` if given, or else with the distance quadrature when the scene asks
/// for transport; the solution, and the failure that ended it early if any.
pub(crate) fn integrate(
    prepared: &Prepared,
    sensitivity: Option<&dyn Sensitivity>,
    context: Context,
) -> (Solution, Option<Failure>) {
    integrate_through(prepared, sensitivity, context, prepared.outputs.iter().copied())
}

/// [`integrate`] through `outputs`, the scene's output times as another source hands them out
/// (a comparison run trailing its base, [`pace`]).
pub(crate) fn integrate_through(
    prepared: &Prepared,
    sensitivity: Option<&dyn Sensitivity>,
    context: Context,
    outputs: impl Iterator<Item = f64>,
) -> (Solution, Option<Failure>) {
    let layer = &prepared.layer;
    let mut problem = Problem::new(&layer.op).with_projection(&layer.op).with_interrupt(context.interrupt);
    match sensitivity {
        Some(s) => problem = problem.with_sensitivity(s),
        None if prepared.requests.transport && prepared.scene.physics.distance_integrated() => {
            problem = problem.with_quadrature(layer)
        }
        None => {}
    }
    let mut recorder = Recorder::new(prepared, context.observer);
    let start = Instant::now();
    let (result, stats) = step(prepared, problem, outputs, &mut recorder);
    let ending = Ending { stop: result.as_ref().ok().copied(), stats, wall_seconds: start.elapsed().as_secs_f64() };
    let (scene, warnings) = (prepared.scene.clone(), prepared.warnings.clone());
    let solution = recorder.into_solution(scene, prepared.coefficients, ending, warnings, prepared.interface_warning);
    let failure = match result {
        Ok(_) => solution.non_finite().map(|(name, value)| {
            let message = format!("the solution's {name} is {value} (run to τ = {:e})", solution.tau_end);
            let kind = FailureKind::NonFinite { figure: name };
            Failure { kind, tau: solution.tau_end, step: solution.stats.last_step, message }
        }),
        Err(failure) => Some(failure),
    };
    (solution, failure)
}

/// Steps from the initial state to the run's stop, reporting to `recorder`.
fn step(
    prepared: &Prepared,
    problem: Problem<'_, crate::discretise::FiniteVolume>,
    outputs: impl Iterator<Item = f64>,
    recorder: &mut Recorder,
) -> (Result<StopReason, Failure>, Stats) {
    let layer = &prepared.layer;
    let x0 = layer.op.initial_state();
    let at_steady = prepared.events.iter().find_map(|w| match w.event {
        Event::Steady { tolerance } if layer.distance_to_steady(&x0) <= tolerance => Some(tolerance),
        _ => None,
    });
    if let Some(tolerance) = at_steady {
        recorder.output(0.0, &x0);
        return (Ok(StopReason::SteadyState { tolerance }), Stats::default());
    }
    let events = EventFunctions { layer, events: &prepared.events };
    let mut integ = match solver::integrator(problem, &events, &prepared.options) {
        Ok(integ) => integ,
        Err(f) => return (Err(f), Stats::default()),
    };
    let stops: Vec<usize> = prepared.events.iter().enumerate().filter(|(_, w)| w.stops).map(|(k, _)| k).collect();
    let r = solver::integrate(integ.as_mut(), outputs, &prepared.ticks, &stops, recorder);
    if r.is_err() {
        // Keep the state the integrator had reached.
        recorder.last = (integ.time(), integ.state().to_vec());
    }
    let reason = r.map(|stop| match stop {
        Halt::End => StopReason::EndTime,
        Halt::Event(k) => prepared.events[k].stop_reason(),
    });
    (reason, integ.stats())
}

/// Runs a scene as given to its stop: shorthand for `Run::new(scene).mode(Mode::Plain)`, the
/// solution of a run that completed or why not (without the partial solution: use [`Run`] to
/// keep it).
pub fn simulate(scene: &Scene) -> Result<Solution, crate::Error> {
    let outcome = Run::new(scene).mode(Mode::Plain).execute()?;
    Ok(outcome.into_completed()?)
}
