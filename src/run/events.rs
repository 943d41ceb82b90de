//! The events a run watches: progress levels, located by CVODE's root finding so that t_p is
//! found rather than interpolated from outputs, and the steady state; some of them end the run.

use super::layer::Layer;
use super::solution::StopReason;
use crate::solver::Events;

/// Progress levels always watched and reported in [`super::Solution::progress`].
pub const PROGRESS_LEVELS: [f64; 4] = [0.5, 0.9, 0.95, 0.99];

/// What a run watches for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// Sorting progress p rising through `level`.
    Progress {
        /// The level, in (0, 1).
        level: f64,
    },
    /// max |X − X∞| falling to `tolerance`.
    Steady {
        /// The tolerance.
        tolerance: f64,
    },
}

/// An [`Event`], and whether the run ends when it fires.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Watched {
    pub event: Event,
    pub stops: bool,
}

impl Watched {
    /// The stop reason of the run when this event ends it.
    pub fn stop_reason(&self) -> StopReason {
        match self.event {
            Event::Progress { level } => StopReason::Progress { level },
            Event::Steady { tolerance } => StopReason::SteadyState { tolerance },
        }
    }
}

/// The events of a run: [`PROGRESS_LEVELS`] and `stop_at_progress` (when the layer sorts at
/// all: with K = 0 progress is undefined, and nothing is watched, without an error), then
/// the steady state when `stop_at_steady` is given. The stops are `stop_at_progress`'s
/// level and the steady state.
pub(crate) fn watched(layer: &Layer, stop_at_progress: Option<f64>, stop_at_steady: Option<f64>) -> Vec<Watched> {
    let mut events = Vec::new();
    if layer.sorts() {
        let mut levels: Vec<f64> = PROGRESS_LEVELS.to_vec();
        if let Some(p) = stop_at_progress.filter(|p| !levels.contains(p)) {
            levels.push(p);
        }
        let progress = levels
            .into_iter()
            .map(|level| Watched { event: Event::Progress { level }, stops: stop_at_progress == Some(level) });
        events.extend(progress);
    }
    if let Some(tolerance) = stop_at_steady {
        events.push(Watched { event: Event::Steady { tolerance }, stops: true });
    }
    events
}

/// The event functions CVODE's root finding evaluates, over a layer.
pub(crate) struct EventFunctions<'a> {
    pub layer: &'a Layer,
    pub events: &'a [Watched],
}

impl Events for EventFunctions<'_> {
    fn count(&self) -> usize {
        self.events.len()
    }

    fn directions(&self) -> Vec<i32> {
        let direction = |w: &Watched| match w.event {
            Event::Progress { .. } => 1,
            Event::Steady { .. } => -1,
        };
        self.events.iter().map(direction).collect()
    }

    fn eval(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        // CVODE's root finder never returns once it is given a NaN (it bisects towards t = NaN),
        // which an interpolant far outside [−½, ½] can make of the centroids: such a state
        // counts as no progress, and as far from the steady state, so that it fires nothing.
        // Each quantity is computed once, whatever the number of levels.
        let mut progress = None;
        let mut distance = None;
        for (o, w) in out.iter_mut().zip(self.events) {
            *o = match w.event {
                Event::Progress { level } => {
                    let p = *progress.get_or_insert_with(|| {
                        self.layer.progress(self.layer.z_a(x)).filter(|p| p.is_finite()).unwrap_or(0.0)
                    });
                    p - level
                }
                Event::Steady { tolerance } => {
                    let d = *distance.get_or_insert_with(|| self.layer.distance_to_steady(x));
                    if d.is_finite() {
                        d - tolerance
                    } else {
                        f64::MAX
                    }
                }
            };
            // CVODE refuses a root at which g is exactly zero both at the root and a few ulps
            // past it (CV_ILL_INPUT, "root found at and very near t"), which rounding makes
            // likely for a slowly varying g. Exact zeros count as just past the crossing.
            if *o == 0.0 {
                *o = f64::MIN_POSITIVE;
            }
        }
    }
}
