//! The observer of a run that records what the scene asks for, and turns it into the
//! [`Solution`] at the end.

use super::events::{Event, Watched};
use super::layer::Layer;
use super::prepared::Prepared;
use super::solution::{CentroidRow, ProgressTime, Solution, StopReason, TransportRow, INCOMPLETE_PROGRESS};
use crate::model::{concentrations, Coefficients, Transport};
use crate::scene::{ProfileOutput, Scene};
use crate::solver::{Integrator, Observer, Stats, System as _};
use crate::Warning;
use ndarray::{Array1, Array2};

/// Collects the outputs of a run as the executor reports them, and passes them on to `outer`.
pub(crate) struct Recorder<'a> {
    layer: &'a Layer,
    events: &'a [Watched],
    profiles: ProfileOutput,
    want_centroids: bool,
    /// Whether output states get the bound projection: only the methods whose steps are projected.
    project_outputs: bool,
    mean0: f64,
    profile_times: Vec<f64>,
    profile_rows: Vec<f64>,
    centroids: Vec<CentroidRow>,
    want_transport: bool,
    transport: Vec<TransportRow>,
    t_progress: Vec<ProgressTime>,
    conservation_error: f64,
    x_min: f64,
    x_max: f64,
    projection_correction: f64,
    /// The time and state the run has reached.
    pub last: (f64, Vec<f64>),
    outer: &'a mut dyn Observer,
}

impl<'a> Recorder<'a> {
    pub fn new(prepared: &'a Prepared, outer: &'a mut dyn Observer) -> Self {
        let layer = &prepared.layer;
        let x0 = layer.op.initial_state();
        let r = prepared.requests;
        Recorder {
            layer,
            events: &prepared.events,
            profiles: r.profiles,
            want_centroids: r.centroids,
            project_outputs: prepared.options.method.info().projects,
            mean0: layer.op.weighted_mean(&x0),
            profile_times: Vec::new(),
            profile_rows: Vec::new(),
            centroids: Vec::new(),
            want_transport: r.transport,
            transport: Vec::new(),
            t_progress: Vec::new(),
            conservation_error: 0.0,
            x_min: f64::INFINITY,
            x_max: f64::NEG_INFINITY,
            projection_correction: 0.0,
            last: (0.0, x0),
            outer,
        }
    }
}

impl Observer for Recorder<'_> {
    fn output(&mut self, t: f64, x: &[f64]) {
        for &v in x {
            self.x_min = self.x_min.min(v);
            self.x_max = self.x_max.max(v);
        }
        // CVODE's interpolant between projected steps may overshoot a bound by about the
        // local error; outputs get the same conservative projection as the steps.
        let mut projected = Vec::new();
        let x = if self.project_outputs && x.iter().any(|v| v.abs() > 0.5) {
            projected.extend_from_slice(x);
            self.layer.op.project_bounds(&mut projected);
            let change = projected.iter().zip(x).fold(0.0f64, |m, (p, v)| m.max((p - v).abs()));
            self.projection_correction = self.projection_correction.max(change);
            &projected[..]
        } else {
            x
        };
        let drift = (self.layer.op.weighted_mean(x) - self.mean0).abs();
        self.conservation_error = self.conservation_error.max(drift);
        if self.profiles == ProfileOutput::All {
            self.profile_times.push(t);
            self.profile_rows.extend_from_slice(x);
        }
        if self.want_centroids {
            let c = self.layer.centroids(x);
            self.centroids.push(CentroidRow { tau: t, z_a: c.z_a, z_b: c.z_b, progress: self.layer.progress(c.z_a) });
        }
        if self.want_transport {
            let Transport { q_a, q_b, mean_velocity } = self.layer.transport(x);
            // The quadrature's value arrives in `reached`, right after.
            let distance = (t == 0.0).then_some(0.0);
            self.transport.push(TransportRow { tau: t, q_a, q_b, mean_velocity, distance });
        }
        self.last = (t, x.to_vec());
        self.outer.output(t, x);
    }

    fn event(&mut self, t: f64, index: usize) {
        if let Some(Watched { event: Event::Progress { level }, .. }) = self.events.get(index).copied() {
            if !self.t_progress.iter().any(|p| p.level == level) {
                self.t_progress.push(ProgressTime { level, tau: t });
            }
        }
        self.outer.event(t, index);
    }

    fn advanced(&mut self, t: f64, stats: &Stats) {
        self.outer.advanced(t, stats);
    }

    fn reached(&mut self, integ: &dyn Integrator) {
        if let (Some(row), Some(q)) = (self.transport.last_mut(), integ.quadratures()) {
            if row.tau == integ.time() {
                row.distance = q.first().copied();
            }
        }
        self.outer.reached(integ);
    }
}

/// How a run ended, for [`Recorder::into_solution`].
pub(crate) struct Ending {
    /// The stop, or `None` after a failure.
    pub stop: Option<StopReason>,
    pub stats: Stats,
    pub wall_seconds: f64,
}

impl Recorder<'_> {
    /// Adds the final state to the profiles if the scene asks for it (after a failure, when
    /// every output is kept, too) and it is not there yet, and orders the progress times by level.
    fn close(&mut self, failed: bool) {
        let (tau_end, final_state) = &self.last;
        let keep_final = match self.profiles {
            ProfileOutput::Final => true,
            ProfileOutput::All => failed,
            ProfileOutput::None => false,
        };
        if keep_final && self.profile_times.last() != Some(tau_end) {
            self.profile_times.push(*tau_end);
            self.profile_rows.extend_from_slice(final_state);
        }
        self.t_progress.sort_by(|a, b| a.level.total_cmp(&b.level));
    }

    /// The solution of the run this recorder watched, with `scene` (resolved) and its
    /// `coefficients` and the warnings known before the run.
    pub fn into_solution(
        mut self,
        scene: Scene,
        coefficients: Coefficients,
        ending: Ending,
        mut warnings: Vec<Warning>,
        interface_warning: Option<Warning>,
    ) -> Solution {
        let Ending { stop, stats, wall_seconds } = ending;
        self.close(stop.is_none());
        let Recorder {
            layer,
            profile_times,
            profile_rows,
            centroids,
            transport,
            t_progress,
            conservation_error,
            x_min,
            x_max,
            projection_correction,
            last,
            ..
        } = self;
        let (tau_end, final_state) = last;
        let grid = layer.op.grid();
        let n = grid.len();
        let x = Array2::from_shape_fn((profile_times.len(), n), |(r, i)| value_at(&profile_rows, r * n + i));
        warnings.extend(sorting_incomplete(layer, stop, &final_state, tau_end));
        warnings.extend(interface_warning);
        let (c_a, c_b) = split_concentrations(layer, &x, scene.physics.size_ratio);
        Solution {
            coefficients,
            stop: stop.unwrap_or(StopReason::SolverFailure),
            z: Array1::from(grid.centres().to_vec()),
            widths: Array1::from(grid.widths().to_vec()),
            concentration: Array1::from(layer.concentration.clone()),
            tau: Array1::from(profile_times),
            x,
            c_a,
            c_b,
            centroids,
            transport,
            progress: t_progress,
            tau_end,
            steady_state_error: layer.distance_to_steady(&final_state),
            final_state: Array1::from(final_state),
            steady_state: Array1::from(layer.steady.clone()),
            conservation_error,
            x_min,
            x_max,
            projection_correction,
            interface_cells: layer.interface_cells(),
            stats,
            wall_seconds,
            warnings,
            scene,
        }
    }
}

/// Value `i` of `v`, or NaN where a row of output is short: every row has the n values of
/// a state, and a missing one shows as NaN, which `Solution::non_finite` reports.
fn value_at(v: &[f64], i: usize) -> f64 {
    v.get(i).copied().unwrap_or(f64::NAN)
}

/// The warning that a run stopped at its end time short of [`INCOMPLETE_PROGRESS`].
fn sorting_incomplete(layer: &Layer, stop: Option<StopReason>, final_state: &[f64], tau_end: f64) -> Option<Warning> {
    if stop != Some(StopReason::EndTime) {
        return None;
    }
    let progress = layer.progress(layer.centroids(final_state).z_a);
    progress.filter(|&p| p < INCOMPLETE_PROGRESS).map(|progress| Warning::SortingIncomplete { progress, tau_end })
}

/// The concentrations c_A and c_B of every profile in `x`.
fn split_concentrations(layer: &Layer, x: &Array2<f64>, size_ratio: f64) -> (Array2<f64>, Array2<f64>) {
    let split = |(r, i): (usize, usize)| concentrations(x[[r, i]], value_at(&layer.concentration, i), size_ratio);
    (Array2::from_shape_fn(x.raw_dim(), |ri| split(ri).0), Array2::from_shape_fn(x.raw_dim(), |ri| split(ri).1))
}
