//! Runs a scene: builds the model, grid and integrator, watches the run, and collects a
//! [`Solution`] with its [`StopReason`].

use crate::discretise::FiniteVolume;
use crate::model::{
    centroids, concentrations, discrete_constant, steady_profile, transport, velocity, Centroids, Coefficients,
    Transport,
};
use crate::scene::{CellSpacing, ProfileOutput, Scene, SceneError};
use crate::solver::{self, Events, Failure, Halt, Integrator, Interruptible, Observer, Problem, RhsError, Stats};
use crate::warning::MIN_INTERFACE_CELLS;
use crate::{Error, Warning};
use ndarray::{Array1, Array2};
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Instant;

/// A run that reaches `time.end` below this progress draws [`Warning::SortingIncomplete`].
pub const INCOMPLETE_PROGRESS: f64 = 0.99;

/// Progress levels always reported in [`Solution::progress`].
pub const PROGRESS_LEVELS: [f64; 4] = [0.5, 0.9, 0.95, 0.99];

/// Why a run ended. None of these is an error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
#[non_exhaustive]
pub enum StopReason {
    /// τ reached `time.end`.
    EndTime,
    /// Sorting progress reached `time.stop_at_progress`.
    Progress {
        /// The level reached.
        level: f64,
    },
    /// max |X − X∞| fell to `time.stop_at_steady`.
    SteadyState {
        /// The tolerance met.
        tolerance: f64,
    },
    /// The integrator failed: only ever the stop of the partial solution in
    /// [`Error::Solver`], never of a run that returned `Ok`.
    SolverFailure,
}

impl StopReason {
    /// "end-time", "progress", "steady-state" or "solver-failure", as written to the files.
    pub fn kind(&self) -> &'static str {
        match self {
            StopReason::EndTime => "end-time",
            StopReason::Progress { .. } => "progress",
            StopReason::SteadyState { .. } => "steady-state",
            StopReason::SolverFailure => "solver-failure",
        }
    }
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StopReason::EndTime => write!(f, "reached the end time"),
            StopReason::Progress { level } => write!(f, "reached {}% sorting progress", level * 100.0),
            StopReason::SteadyState { tolerance } => {
                write!(f, "reached the steady state (max |X − X∞| ≤ {tolerance:.2e})")
            }
            StopReason::SolverFailure => write!(f, "stopped by a solver failure"),
        }
    }
}

/// Centroids and progress at one output time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct CentroidRow {
    /// τ.
    pub tau: f64,
    /// Centroid of A.
    pub z_a: f64,
    /// Centroid of B.
    pub z_b: f64,
    /// Sorting progress p(τ); `None` when nothing sorts (K = 0).
    pub progress: Option<f64>,
}

/// The first τ at which sorting progress reached a level.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ProgressTime {
    /// The level p, in (0, 1).
    pub level: f64,
    /// t_p.
    pub tau: f64,
}

/// The transport of each fraction at one output time (docs/model.md §9), in units of
/// h √(g r_AB) and √(g r_AB), and the distance travelled since τ = 0 over r_AB.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct TransportRow {
    /// τ.
    pub tau: f64,
    /// q_A = ∫ u' c_A dz.
    pub q_a: f64,
    /// q_B = ∫ u' c_B dz.
    pub q_b: f64,
    /// ū = ∫ u' c dz / ∫ c dz.
    pub mean_velocity: f64,
    /// x' = ∫₀^τ ū dτ, integrated by the solver's quadrature to its tolerances; `None` for the
    /// methods without quadratures (`erk`, `explicit-fixed`) and in runs with sensitivities
    /// ([`crate::sensitivity()`]), which integrate no quadrature.
    pub distance: Option<f64>,
}

/// Everything a run computed.
///
/// Profiles are rows of the 2-D arrays: row k of [`Solution::x`], [`Solution::c_a`] and
/// [`Solution::c_b`] is the profile at τ = `tau[k]`, column i the cell centred at `z[i]`.
#[derive(Debug, Clone)]
pub struct Solution {
    /// The resolved scene that was run.
    pub scene: Scene,
    /// Its coefficients.
    pub coefficients: Coefficients,
    /// Why the run ended.
    pub stop: StopReason,
    /// Cell centres z = y/h.
    pub z: Array1<f64>,
    /// Cell widths.
    pub widths: Array1<f64>,
    /// Mixture concentration c(z) at the centres.
    pub concentration: Array1<f64>,
    /// τ of each kept profile (the rows of `x`, `c_a`, `c_b`); which are kept is `output.profiles`.
    pub tau: Array1<f64>,
    /// X = (n_A − n_B)/(2n), `tau.len()` × `z.len()`.
    pub x: Array2<f64>,
    /// Volume concentration of A, as `x`.
    pub c_a: Array2<f64>,
    /// Volume concentration of B, as `x`.
    pub c_b: Array2<f64>,
    /// Centroids at every output time (empty when `output.centroids` is false).
    pub centroids: Vec<CentroidRow>,
    /// Transport at every output time (empty when `output.transport` is false).
    pub transport: Vec<TransportRow>,
    /// The progress levels reached, in increasing order of level; see [`Solution::time_to_progress`].
    pub progress: Vec<ProgressTime>,
    /// τ at which the run ended (the failure time for a partial solution).
    pub tau_end: f64,
    /// X at `tau_end`.
    pub final_state: Array1<f64>,
    /// The discrete steady state X∞ at the centres (docs/model.md §5, C from the discrete sum).
    pub steady_state: Array1<f64>,
    /// max over output times of |mean_w X(τ) − mean_w X(0)| (docs/model.md §7).
    pub conservation_error: f64,
    /// Smallest X over all output times, before the bound projection.
    pub x_min: f64,
    /// Largest X over all output times, before the bound projection.
    pub x_max: f64,
    /// The largest change the bound projection made to any output state (max over cells).
    pub projection_correction: f64,
    /// max |X − X∞| at `tau_end`.
    pub steady_state_error: f64,
    /// Resolution of the sorted interface: the number of cells where 0.05 < X∞ + ½ < 0.95.
    pub interface_cells: usize,
    /// Integrator counters.
    pub stats: Stats,
    /// Wall-clock time of the integration, seconds.
    pub wall_seconds: f64,
    /// Physics outside the range where the model holds, and requests that may not do what they seem to.
    pub warnings: Vec<Warning>,
}

impl Solution {
    /// The first figure of the solution that is not a finite number, named, if any: a run
    /// whose figures are not all finite is not a success.
    pub fn non_finite(&self) -> Option<(&'static str, f64)> {
        let co = &self.coefficients;
        let stop = match self.stop {
            StopReason::Progress { level } => level,
            StopReason::SteadyState { tolerance } => tolerance,
            StopReason::EndTime | StopReason::SolverFailure => 0.0,
        };
        let scalars = [
            ("coefficient J", co.j),
            ("coefficient G", co.g),
            ("coefficient c", co.c),
            ("coefficient H", co.h),
            ("coefficient K", co.k),
            ("coefficient P", co.p),
            ("level or tolerance of the stop", stop),
            ("tau_end", self.tau_end),
            ("conservation_error", self.conservation_error),
            ("x_min", self.x_min),
            ("x_max", self.x_max),
            ("projection_correction", self.projection_correction),
            ("steady_state_error", self.steady_state_error),
            ("stats.last_step", self.stats.last_step),
        ];
        let arrays = [
            ("z", self.z.iter()),
            ("widths", self.widths.iter()),
            ("concentration", self.concentration.iter()),
            ("tau", self.tau.iter()),
            ("final_state", self.final_state.iter()),
            ("steady_state", self.steady_state.iter()),
        ];
        let profiles = [("x", self.x.iter()), ("c_a", self.c_a.iter()), ("c_b", self.c_b.iter())];
        let rows = self.centroids.iter().flat_map(|r| {
            [("centroids: tau", r.tau), ("centroids: z_a", r.z_a), ("centroids: z_b", r.z_b)]
                .into_iter()
                .chain(r.progress.map(|p| ("centroids: progress", p)))
        });
        let times = self.progress.iter().flat_map(|p| [("progress: level", p.level), ("progress: tau", p.tau)]);
        scalars
            .into_iter()
            .chain(arrays.into_iter().flat_map(|(name, v)| v.map(move |&v| (name, v))))
            .chain(profiles.into_iter().flat_map(|(name, v)| v.map(move |&v| (name, v))))
            .chain(rows)
            .chain(times)
            .find(|(_, v)| !v.is_finite())
    }

    /// t_p: the first τ at which sorting progress reached `level`, if the run reached it and
    /// watched it (the levels of [`PROGRESS_LEVELS`] and `time.stop_at_progress`). Levels are
    /// matched to within a few ulps, so `0.1 + 0.2` finds 0.3.
    pub fn time_to_progress(&self, level: f64) -> Option<f64> {
        let close = |l: f64| (l - level).abs() <= 4.0 * f64::EPSILON * level.abs();
        self.progress.iter().find(|p| close(p.level)).map(|p| p.tau)
    }

    /// The progress times keyed by level as the files write them ("0.5", "0.99", …).
    pub fn t_progress(&self) -> BTreeMap<String, f64> {
        self.progress.iter().map(|p| (p.level.to_string(), p.tau)).collect()
    }

    /// How far X went past [−½, ½] at any output before the bound projection: 0 when never.
    pub fn overshoot(&self) -> f64 {
        (self.x_max - 0.5).max(-0.5 - self.x_min).max(0.0)
    }

    /// c_A and c_B of a profile of X on this grid.
    pub fn concentrations(&self, x: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let size_ratio = self.scene.physics.size_ratio;
        x.iter().zip(&self.concentration).map(|(&x, &c)| concentrations(x, c, size_ratio)).unzip()
    }

    /// The grain velocity u' at the cell centres of a profile of X (docs/model.md §9).
    pub fn velocities(&self, x: &[f64]) -> Vec<f64> {
        Velocity::new(&self.scene, &self.coefficients, self.z.as_slice().unwrap_or(&[])).at(x)
    }

    /// u' at every kept profile, as [`Solution::x`]: row k at `tau[k]`.
    pub fn velocity_profiles(&self) -> Array2<f64> {
        let velocity = Velocity::new(&self.scene, &self.coefficients, self.z.as_slice().unwrap_or(&[]));
        let mut u = self.x.clone();
        for mut row in u.rows_mut() {
            row.iter_mut().zip(&velocity.shear).for_each(|(x, &s)| *x = velocity.of(*x, s));
        }
        u
    }

    /// q_A, q_B and ū of a profile of X on this grid (docs/model.md §9).
    pub fn transport_of(&self, x: &[f64]) -> Transport {
        let (widths, conc) = (self.widths.as_slice().unwrap_or(&[]), self.concentration.as_slice().unwrap_or(&[]));
        transport(x, &self.velocities(x), widths, conc, self.scene.physics.size_ratio)
    }

    /// The distance travelled by `tau_end`, x'(τ_end), when the run integrated it.
    pub fn distance(&self) -> Option<f64> {
        self.transport.last().filter(|r| r.tau == self.tau_end).and_then(|r| r.distance)
    }
}

/// u' = u₀' + V [1 − (1 − z)^(3/2)] (1 − X δr) on a grid: u₀' and, per cell, V [1 − (1 − z)^(3/2)].
struct Velocity {
    slip: f64,
    delta_r: f64,
    shear: Vec<f64>,
}

impl Velocity {
    fn new(scene: &Scene, coefficients: &Coefficients, z: &[f64]) -> Velocity {
        let p = &scene.physics;
        let v = p.velocity_factor(coefficients);
        Velocity {
            slip: p.slip_velocity,
            delta_r: p.delta_r(),
            shear: z.iter().map(|&z| velocity(0.0, v, 0.0, z, 0.0)).collect(),
        }
    }

    /// u' in a cell of shear part `shear` where X is `x`.
    fn of(&self, x: f64, shear: f64) -> f64 {
        self.slip + shear * (1.0 - x * self.delta_r)
    }

    fn at(&self, x: &[f64]) -> Vec<f64> {
        x.iter().zip(&self.shear).map(|(&x, &s)| self.of(x, s)).collect()
    }
}

/// The sorting model on its grid, with what progress and the steady state need.
struct Sorting {
    op: FiniteVolume,
    velocity: Velocity,
    /// Per cell, w c V [1 − (1 − z)^(3/2)] / Σ w c: ū(X) is a dot product with these (see
    /// [`Sorting::mean_velocity`]).
    mean_velocity_weights: Vec<f64>,
    concentration: Vec<f64>,
    size_ratio: f64,
    /// Per cell, W c and W c z with W the width: what [`Sorting::z_a`] sums.
    z_a_weights: Vec<[f64; 2]>,
    steady: Vec<f64>,
    z_a0: f64,
    z_a_inf: f64,
    /// Progress levels watched as events, then the steady-state event if any.
    levels: Vec<f64>,
    steady_tolerance: Option<f64>,
}

impl Sorting {
    /// The operator, the discrete steady state and the events a resolved scene asks for.
    fn new(scene: &Scene, coefficients: &Coefficients) -> Result<Sorting, SceneError> {
        let physics = &scene.physics;
        let op = FiniteVolume::new(physics, coefficients, scene.grid()?);
        let z = op.grid().centres();
        let concentration: Vec<f64> = z.iter().map(|&z| physics.concentration(coefficients.c, z)).collect();
        let c_inf = steady_constant(&op, coefficients.k, physics.mean_x)?;
        let steady = steady_profile(c_inf, coefficients.k, z);
        let mut levels: Vec<f64> = PROGRESS_LEVELS.to_vec();
        if let Some(p) = scene.time.stop_at_progress.filter(|p| !levels.contains(p)) {
            levels.push(p);
        }
        let velocity = Velocity::new(scene, coefficients, z);
        let mass: f64 = op.grid().widths().iter().zip(&concentration).map(|(w, c)| w * c).sum();
        let mean_velocity_weights =
            op.grid().widths().iter().zip(&concentration).zip(&velocity.shear).map(|((w, c), s)| w * c * s / mass);
        let z_a_weights = op.grid().widths().iter().zip(&concentration).zip(z).map(|((w, c), z)| [w * c, w * c * z]);
        let mut sorting = Sorting {
            z_a_weights: z_a_weights.collect(),
            mean_velocity_weights: mean_velocity_weights.collect(),
            velocity,
            concentration,
            size_ratio: physics.size_ratio,
            z_a0: 0.0,
            z_a_inf: 0.0,
            levels,
            steady_tolerance: scene.time.stop_at_steady,
            steady,
            op,
        };
        sorting.z_a0 = sorting.centroids(&sorting.op.initial_state()).z_a;
        sorting.z_a_inf = sorting.centroids(&sorting.steady).z_a;
        if sorting.progress(sorting.z_a0).is_none() {
            sorting.levels.clear(); // nothing sorts: no progress times, and no error
        }
        Ok(sorting)
    }

    fn centroids(&self, x: &[f64]) -> Centroids {
        let g = self.op.grid();
        centroids(x, g.centres(), g.widths(), &self.concentration, self.size_ratio)
    }

    /// z_A of [`Sorting::centroids`] (to rounding) in a pass that vectorises, as the progress
    /// events need it at every root check: with a = 1 + 2X and b = (1 − 2X)(r_B/r_A)³,
    /// c_A = c a/(a + b), so z_A = Σ W c z a/(a + b) / Σ W c a/(a + b), in [`LANES`] running
    /// sums. No form without a division per cell is exact unless r_A = r_B.
    fn z_a(&self, x: &[f64]) -> f64 {
        let s = self.size_ratio.powi(-3);
        let lanes = solver::lane_fold(x, &self.z_a_weights, [0.0; 2], |[mass, moment], x, [wc, wcz]| {
            let a = x * 2.0 + 1.0;
            let share = a / (a + (1.0 - x * 2.0) * s);
            [mass + wc * share, moment + wcz * share]
        });
        let (mass, moment) = lanes.iter().fold((0.0, 0.0), |(m, z), [a, b]| (m + a, z + b));
        if mass > 0.0 {
            moment / mass
        } else {
            f64::NAN
        }
    }

    fn transport(&self, x: &[f64]) -> Transport {
        transport(x, &self.velocity.at(x), self.op.grid().widths(), &self.concentration, self.size_ratio)
    }

    /// ū = Σ w u (c_A + c_B) / Σ w c of [`Sorting::transport`] in one pass and without the
    /// split into fractions, since c_A + c_B = c: u₀' + Σ m (1 − X δr) with m the
    /// `mean_velocity_weights`. It is the distance quadrature's integrand, at every step.
    fn mean_velocity(&self, x: &[f64]) -> f64 {
        let v = &self.velocity;
        v.slip + x.iter().zip(&self.mean_velocity_weights).map(|(&x, &m)| m * (1.0 - x * v.delta_r)).sum::<f64>()
    }

    /// p(τ), or `None` when the steady state does not move z_A (K = 0).
    fn progress(&self, z_a: f64) -> Option<f64> {
        let span = self.z_a_inf - self.z_a0;
        (span.abs() > 1e-12).then(|| (z_a - self.z_a0) / span)
    }

    /// max |X − X∞|, a NaN entry skipped as `f64::max` skips it, in lanes that vectorise.
    fn distance_to_steady(&self, x: &[f64]) -> f64 {
        let lanes = solver::lane_fold(x, &self.steady, 0.0f64, |m, a, b| {
            let d = (a - b).abs();
            if d > m {
                d
            } else {
                m
            }
        });
        lanes.iter().fold(0.0, |m, &d| m.max(d))
    }

    /// Indices of the events that end the run: the `stop_at_progress` level, then the steady state.
    fn stop_events(&self, scene: &Scene) -> Vec<usize> {
        let progress = scene.time.stop_at_progress.and_then(|p| self.levels.iter().position(|&l| l == p));
        let steady = self.steady_tolerance.map(|_| self.levels.len());
        progress.into_iter().chain(steady).collect()
    }

    /// The stop reason of the event with this index: a progress level, or else the steady
    /// state, the only other event. (The executor stops only at the indices of
    /// [`Sorting::stop_events`]; were it to report another, the NaN tolerance would fail the
    /// finiteness check of the solution.)
    fn stop_reason(&self, event: usize) -> StopReason {
        match self.levels.get(event) {
            Some(&level) => StopReason::Progress { level },
            None => StopReason::SteadyState { tolerance: self.steady_tolerance.unwrap_or(f64::NAN) },
        }
    }
}

/// The sorting model with the distance travelled, x' = ∫ ū dτ (docs/model.md §9), as the
/// solver's one quadrature: to the solver's accuracy, where a sum over outputs would be only as
/// good as their spacing.
struct Travelling<'a>(&'a Sorting);

impl Problem for Travelling<'_> {
    crate::solver::forward_state!(0.op);
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
        self.0.op.rhs(t, y, dy)
    }
    fn quadrature_count(&self) -> usize {
        1
    }
    fn quadrature(&self, _t: f64, y: &[f64], q: &mut [f64]) -> Result<(), RhsError> {
        q[0] = self.0.mean_velocity(y);
        // An iterate far outside [−½, ½] can make ū non-finite: a smaller step is tried.
        if q[0].is_finite() {
            Ok(())
        } else {
            Err(RhsError::NonFinite)
        }
    }
}

/// C of the discrete steady state on `op`'s grid (docs/model.md §5, from the discrete sum).
pub(crate) fn steady_constant(op: &FiniteVolume, k: f64, mean_x: f64) -> Result<f64, SceneError> {
    discrete_constant(k, mean_x, op.grid().centres(), op.weights())
        .map_err(|e| SceneError::not_computable(e.to_string(), "the grid and the fields of K"))
}

impl Events for Sorting {
    fn count(&self) -> usize {
        self.levels.len() + usize::from(self.steady_tolerance.is_some())
    }

    fn directions(&self) -> Vec<i32> {
        let mut d = vec![1; self.levels.len()];
        if self.steady_tolerance.is_some() {
            d.push(-1);
        }
        d
    }

    fn eval(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        // CVODE's root finder never returns once it is given a NaN (it bisects towards t = NaN),
        // which an interpolant far outside [−½, ½] can make of the centroids: such a state
        // counts as no progress, and as far from the steady state, so that it fires nothing.
        if !self.levels.is_empty() {
            let p = self.progress(self.z_a(x)).filter(|p| p.is_finite()).unwrap_or(0.0);
            for (o, level) in out.iter_mut().zip(&self.levels) {
                *o = p - level;
            }
        }
        if let (Some(tol), Some(o)) = (self.steady_tolerance, out.get_mut(self.levels.len())) {
            let d = self.distance_to_steady(x);
            *o = if d.is_finite() { d - tol } else { f64::MAX };
        }
        // CVODE refuses a root at which g is exactly zero both at the root and a few ulps
        // past it (CV_ILL_INPUT, "root found at and very near t"), which rounding makes
        // likely for a slowly varying g. Exact zeros count as just past the crossing.
        for o in out.iter_mut().filter(|o| **o == 0.0) {
            *o = f64::MIN_POSITIVE;
        }
    }
}

/// Warnings about what the scene asks of the run (the physics' own come from [`crate::model::Physics::warnings`]).
fn request_warnings(scene: &Scene, sorting: &Sorting) -> Vec<Warning> {
    let mut w = Vec::new();
    if sorting.levels.is_empty() && scene.time.stop_at_progress.is_some() {
        w.push(Warning::StopAtProgressIgnored);
    }
    if scene.grid.spacing == CellSpacing::Clustered && matches!(scene.interface(), Ok(None)) {
        w.push(Warning::ClusteredWithoutInterface);
    }
    if scene.output.profiles == ProfileOutput::Final && !scene.output.centroids {
        w.push(Warning::OnlyFinalProfile);
    }
    if scene.accuracy.is_some() {
        w.push(Warning::AccuracyNotApplied);
    }
    w
}

/// Times at which only [`Observer::advanced`] is called, for progress reporting: 99
/// log-spaced from the first output time, so that CVODE's initial step (estimated from the
/// first tout) is the same with and without them.
fn ticks(outputs: &[f64], end: f64) -> Vec<f64> {
    let first = outputs.iter().copied().find(|&t| t > 0.0).unwrap_or(end);
    let ratio = end / first;
    let tick = |k: usize| match ratio.is_finite() {
        true => first * ratio.powf(k as f64 / 100.0),
        // In logarithms when end/first overflows (τ_end > 10¹⁶⁸ with first outputs near MIN_TIME).
        false => (first.ln() + (end.ln() - first.ln()) * k as f64 / 100.0).exp(),
    };
    (1..100).map(tick).collect()
}

/// Collects the outputs of a run as the executor reports them.
struct Recorder<'a> {
    sorting: &'a Sorting,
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
    last: (f64, Vec<f64>),
    outer: &'a mut dyn Observer,
}

impl<'a> Recorder<'a> {
    fn new(scene: &Scene, sorting: &'a Sorting, outer: &'a mut dyn Observer) -> Self {
        let x0 = sorting.op.initial_state();
        Recorder {
            sorting,
            profiles: scene.output.profiles,
            want_centroids: scene.output.centroids,
            project_outputs: scene.solver.method.is_bdf(),
            mean0: sorting.op.weighted_mean(&x0),
            profile_times: Vec::new(),
            profile_rows: Vec::new(),
            centroids: Vec::new(),
            want_transport: scene.output.transport,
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
            self.sorting.op.project_bounds(&mut projected);
            let change = projected.iter().zip(x).fold(0.0f64, |m, (p, v)| m.max((p - v).abs()));
            self.projection_correction = self.projection_correction.max(change);
            &projected[..]
        } else {
            x
        };
        let drift = (self.sorting.op.weighted_mean(x) - self.mean0).abs();
        self.conservation_error = self.conservation_error.max(drift);
        if self.profiles == ProfileOutput::All {
            self.profile_times.push(t);
            self.profile_rows.extend_from_slice(x);
        }
        if self.want_centroids {
            let c = self.sorting.centroids(x);
            self.centroids.push(CentroidRow { tau: t, z_a: c.z_a, z_b: c.z_b, progress: self.sorting.progress(c.z_a) });
        }
        if self.want_transport {
            let Transport { q_a, q_b, mean_velocity } = self.sorting.transport(x);
            // The quadrature's value arrives in `reached`, right after.
            let distance = (t == 0.0).then_some(0.0);
            self.transport.push(TransportRow { tau: t, q_a, q_b, mean_velocity, distance });
        }
        self.last = (t, x.to_vec());
        self.outer.output(t, x);
    }

    fn event(&mut self, t: f64, index: usize) {
        if let Some(&level) = self.sorting.levels.get(index) {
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

/// Runs a scene to its stop. Equivalent to [`simulate_with`] with no observer.
pub fn simulate(scene: &Scene) -> Result<Solution, Error> {
    simulate_with(scene, &mut ())
}

/// Runs a scene, reporting outputs and progress to `observer` as they happen.
pub fn simulate_with(scene: &Scene, observer: &mut dyn Observer) -> Result<Solution, Error> {
    let (scene, coefficients, sorting) = prepare(scene)?;
    if scene.output.transport {
        execute(scene, coefficients, &sorting, &Travelling(&sorting), observer)
    } else {
        execute(scene, coefficients, &sorting, &sorting.op, observer)
    }
}

/// Runs a scene as [`simulate_with`] does, on the problem `extend` makes from the resolved
/// scene, its coefficients and its operator: a [`Problem`] that is the operator with more
/// (sensitivities, quadratures), which [`Observer::reached`] can read at every output.
pub(crate) fn simulate_extended<P: Problem>(
    scene: &Scene,
    extend: impl FnOnce(&Scene, &Coefficients, &FiniteVolume) -> P,
    observer: &mut dyn Observer,
) -> Result<Solution, Error> {
    let (scene, coefficients, sorting) = prepare(scene)?;
    let problem = extend(&scene, &coefficients, &sorting.op);
    execute(scene, coefficients, &sorting, &problem, observer)
}

/// The validated, resolved scene, its coefficients and its model on the grid.
fn prepare(scene: &Scene) -> Result<(Scene, Coefficients, Sorting), Error> {
    scene.validate()?;
    let scene = scene.resolved();
    let coefficients = scene.physics.coefficients();
    let sorting = Sorting::new(&scene, &coefficients)?;
    Ok((scene, coefficients, sorting))
}

/// Runs a prepared scene on `problem`, which is `sorting`'s operator or extends it.
fn execute<P: Problem>(
    scene: Scene,
    coefficients: Coefficients,
    sorting: &Sorting,
    problem: &P,
    observer: &mut dyn Observer,
) -> Result<Solution, Error> {
    let mut warnings = scene.physics.warnings(&coefficients);
    warnings.extend(request_warnings(&scene, sorting));

    let interrupt = observer.interrupt();
    let problem = Interruptible::new(problem, interrupt.as_deref());
    let mut recorder = Recorder::new(&scene, sorting, observer);
    let start = Instant::now();
    let (result, stats) = integrate(&scene, sorting, &problem, &mut recorder);
    let wall_seconds = start.elapsed().as_secs_f64();
    let solution =
        recorder.into_solution(scene, coefficients, result.as_ref().ok().copied(), stats, wall_seconds, warnings);
    match result {
        Ok(_) => match solution.non_finite() {
            None => Ok(solution),
            Some((name, value)) => Err(Error::Scene(SceneError::not_computable(
                format!("the solution's {name} is {value} (run to τ = {:e})", solution.tau_end),
                "the physics, the grid and the solver's tolerances",
            ))),
        },
        Err(failure) => Err(Error::Solver { failure, partial: Box::new(solution) }),
    }
}

/// Integrates from the initial state to the scene's stop, reporting to `recorder`.
fn integrate<P: Problem>(
    scene: &Scene,
    sorting: &Sorting,
    problem: &P,
    recorder: &mut Recorder,
) -> (Result<StopReason, Failure>, Stats) {
    let x0 = sorting.op.initial_state();
    if let Some(tolerance) = scene.time.stop_at_steady.filter(|&tol| sorting.distance_to_steady(&x0) <= tol) {
        recorder.output(0.0, &x0);
        return (Ok(StopReason::SteadyState { tolerance }), Stats::default());
    }
    let mut integ = match solver::integrator(problem, sorting, &scene.solver) {
        Ok(integ) => integ,
        Err(f) => return (Err(f), Stats::default()),
    };
    let outputs = scene.output_times();
    let r = solver::integrate(
        integ.as_mut(),
        &outputs,
        &ticks(&outputs, scene.expected_end()),
        &sorting.stop_events(scene),
        recorder,
    );
    if r.is_err() {
        // Keep the state the integrator had reached.
        recorder.last = (integ.time(), integ.state().to_vec());
    }
    let reason = r.map(|stop| match stop {
        Halt::End => StopReason::EndTime,
        Halt::Event(k) => sorting.stop_reason(k),
    });
    (reason, integ.stats())
}

impl Recorder<'_> {
    /// The solution of the run this recorder watched; `stop` is `None` after a failure.
    fn into_solution(
        self,
        scene: Scene,
        coefficients: Coefficients,
        stop: Option<StopReason>,
        stats: Stats,
        wall_seconds: f64,
        warnings: Vec<Warning>,
    ) -> Solution {
        let Recorder {
            sorting,
            mut profile_times,
            mut profile_rows,
            centroids,
            transport,
            mut t_progress,
            conservation_error,
            x_min,
            x_max,
            projection_correction,
            last,
            ..
        } = self;
        let (tau_end, final_state) = last;
        let keep_final = match scene.output.profiles {
            ProfileOutput::Final => true,
            ProfileOutput::All => stop.is_none(),
            ProfileOutput::None => false,
        };
        if keep_final && profile_times.last() != Some(&tau_end) {
            profile_times.push(tau_end);
            profile_rows.extend_from_slice(&final_state);
        }
        t_progress.sort_by(|a, b| a.level.total_cmp(&b.level));
        let grid = sorting.op.grid();
        let n = grid.len();
        // Every row has the n values of a state; a missing one would show as NaN, which
        // `Solution::non_finite` reports.
        let at = |v: &[f64], i: usize| v.get(i).copied().unwrap_or(f64::NAN);
        let x = Array2::from_shape_fn((profile_times.len(), n), |(r, i)| at(&profile_rows, r * n + i));
        let interface_cells = sorting.steady.iter().filter(|x| x.abs() < 0.45).count();
        let mut warnings = warnings;
        if stop == Some(StopReason::EndTime) {
            let progress = sorting.progress(sorting.centroids(&final_state).z_a);
            if let Some(progress) = progress.filter(|&p| p < INCOMPLETE_PROGRESS) {
                warnings.push(Warning::SortingIncomplete { progress, tau_end });
            }
        }
        // Only a saturated steady state has an interface between two sorted parts to resolve.
        let saturated = sorting.steady.iter().any(|&x| x < -0.45) && sorting.steady.iter().any(|&x| x > 0.45);
        if saturated && interface_cells < MIN_INTERFACE_CELLS {
            warnings.push(Warning::UnresolvedInterface { cells: interface_cells, grid_cells: n });
        }
        let size_ratio = scene.physics.size_ratio;
        let split = |(r, i): (usize, usize)| concentrations(x[[r, i]], at(&sorting.concentration, i), size_ratio);
        let c_a = Array2::from_shape_fn(x.raw_dim(), |ri| split(ri).0);
        let c_b = Array2::from_shape_fn(x.raw_dim(), |ri| split(ri).1);
        Solution {
            coefficients,
            stop: stop.unwrap_or(StopReason::SolverFailure),
            z: Array1::from(grid.centres().to_vec()),
            widths: Array1::from(grid.widths().to_vec()),
            concentration: Array1::from(sorting.concentration.clone()),
            tau: Array1::from(profile_times),
            x,
            c_a,
            c_b,
            centroids,
            transport,
            progress: t_progress,
            tau_end,
            steady_state_error: sorting.distance_to_steady(&final_state),
            final_state: Array1::from(final_state),
            steady_state: Array1::from(sorting.steady.clone()),
            conservation_error,
            x_min,
            x_max,
            projection_correction,
            interface_cells,
            stats,
            wall_seconds,
            warnings,
            scene,
        }
    }
}

/// The closed-form steady state of a scene, without time integration.
#[derive(Debug, Clone, Serialize)]
pub struct SteadyState {
    /// The resolved scene.
    pub scene: Scene,
    /// Its coefficients.
    pub coefficients: Coefficients,
    /// The constant C of X∞ = ½ tanh(C + (K/2) ln(1 − z)), from the continuous integral.
    pub constant: f64,
    /// Interface height z*, where X∞ = 0, if it lies in the domain.
    pub interface: Option<f64>,
    /// Cell centres of the scene's grid.
    pub z: Array1<f64>,
    /// X∞ at `z`.
    pub x: Array1<f64>,
    /// c_A at `z`.
    pub c_a: Array1<f64>,
    /// c_B at `z`.
    pub c_b: Array1<f64>,
    /// Centroids of the steady profile.
    pub centroids: Centroids,
    /// Physics warnings.
    pub warnings: Vec<Warning>,
}

/// X∞ of docs/model.md §5 on the scene's grid, with C from the continuous conservation integral.
pub fn steady_state(scene: &Scene) -> Result<SteadyState, Error> {
    scene.validate()?;
    let scene = scene.resolved();
    let physics = &scene.physics;
    let co = physics.coefficients();
    let domain = physics.domain();
    let constant = crate::model::continuous_constant(physics.conserved_weight(&co), co.k, physics.mean_x, domain)
        .map_err(|e| SceneError::not_computable(e.to_string(), "the fields of K"))?;
    let interface = crate::model::interface_height(constant, co.k, domain);
    let grid = scene.grid()?;
    let z = grid.centres();
    let x = steady_profile(constant, co.k, z);
    let conc: Vec<f64> = z.iter().map(|&z| physics.concentration(co.c, z)).collect();
    let (c_a, c_b): (Vec<f64>, Vec<f64>) =
        x.iter().zip(&conc).map(|(&x, &c)| concentrations(x, c, physics.size_ratio)).unzip();
    let cen = centroids(&x, z, grid.widths(), &conc, physics.size_ratio);
    let figures = [constant, cen.z_a, cen.z_b].into_iter().chain(x.iter().chain(&c_a).chain(&c_b).copied());
    if let Some(v) = figures.chain(interface).find(|v| !v.is_finite()) {
        return Err(
            SceneError::not_computable(format!("the steady state holds {v}"), "the physics and the grid").into()
        );
    }
    Ok(SteadyState {
        centroids: cen,
        warnings: physics.warnings(&co),
        coefficients: co,
        constant,
        interface,
        z: Array1::from(z.to_vec()),
        x: Array1::from(x),
        c_a: Array1::from(c_a),
        c_b: Array1::from(c_b),
        scene,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::continuous_constant;
    use crate::scene::CellSpacing;

    /// CVODE's root finder loops for ever on a NaN; an interpolant far outside [−½, ½] (seen
    /// with bdf-dense on a wet scene at the top of the layer) made the centroids NaN.
    #[test]
    fn events_stay_finite_on_a_wild_state() {
        let mut scene = Scene::default();
        scene.time.stop_at_progress = Some(0.7);
        scene.time.stop_at_steady = Some(1e-6);
        let scene = scene.resolved();
        let sorting = Sorting::new(&scene, &scene.physics.coefficients()).unwrap();
        let mut out = vec![0.0; sorting.count()];
        for wild in [f64::NAN, -0.5, 1e300] {
            let mut x = vec![wild; scene.grid.cells];
            x[0] = -1e300;
            sorting.eval(0.0, &x, &mut out);
            assert!(out.iter().all(|g| g.is_finite()), "{wild}: {out:?}");
            // Nothing fires: below every progress level, and far from the steady state.
            assert!(out[..sorting.levels.len()].iter().all(|&g| g < 0.0) && out[sorting.levels.len()] > 0.0);
        }
    }

    /// The events' one-pass z_A is the centroids', and their distance to the steady state the
    /// plain maximum, on wet and clustered grids, equal and unequal sizes, lengths that
    /// leave a tail after the lanes.
    #[test]
    fn the_events_centroid_and_distance_are_the_plain_ones() {
        for (model, spacing, size_ratio, cells) in [
            (crate::Model::Dry, CellSpacing::Uniform, 1.1, 200),
            (crate::Model::Wet, CellSpacing::Clustered, 1.6, 61),
            (crate::Model::Dry, CellSpacing::Uniform, 1.0, 13),
            (crate::Model::Wet, CellSpacing::Uniform, 40.0, 5),
        ] {
            let mut scene = Scene::default();
            (scene.physics.model, scene.physics.size_ratio, scene.grid.cells) = (model, size_ratio, cells);
            scene.grid.spacing = spacing;
            let scene = scene.resolved();
            let sorting = Sorting::new(&scene, &scene.physics.coefficients()).unwrap();
            let x: Vec<f64> = (0..cells).map(|i| 0.5 * (i as f64 * 0.37).sin()).collect();
            let (fast, slow) = (sorting.z_a(&x), sorting.centroids(&x).z_a);
            assert!((fast / slow - 1.0).abs() < 1e-14, "{model:?} {size_ratio}: {fast} vs {slow}");
            let plain = x.iter().zip(&sorting.steady).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            assert_eq!(sorting.distance_to_steady(&x), plain);
        }
    }

    /// The quadrature's one-pass ū is the transport's, on wet and clustered grids with slip.
    #[test]
    fn the_mean_velocity_is_the_transports() {
        for (model, spacing) in [(crate::Model::Dry, CellSpacing::Uniform), (crate::Model::Wet, CellSpacing::Clustered)]
        {
            let mut scene = Scene::default();
            (scene.physics.model, scene.physics.slip_velocity, scene.physics.size_ratio) = (model, 0.7, 1.6);
            scene.grid.spacing = spacing;
            let scene = scene.resolved();
            let sorting = Sorting::new(&scene, &scene.physics.coefficients()).unwrap();
            let x: Vec<f64> = (0..scene.grid.cells).map(|i| 0.5 * (i as f64 * 0.37).sin()).collect();
            let (fast, slow) = (sorting.mean_velocity(&x), sorting.transport(&x).mean_velocity);
            assert!((fast / slow - 1.0).abs() < 1e-13, "{model:?}: {fast} vs {slow}");
        }
    }

    #[test]
    fn a_non_finite_figure_is_found() {
        let mut scene = Scene::default();
        scene.grid.cells = 20;
        scene.time.end = Some(100.0);
        let mut sol = simulate(&scene).unwrap();
        assert_eq!(sol.non_finite(), None);
        sol.centroids[3].z_b = f64::NAN;
        assert_eq!(sol.non_finite().map(|(name, _)| name), Some("centroids: z_b"));
        sol.c_a[[0, 7]] = f64::INFINITY;
        assert_eq!(sol.non_finite().map(|(name, _)| name), Some("c_a"));
    }

    /// At 10° the steady interface is ~1e-4 thick: 300 uniform cells miss it, 300 clustered
    /// cells resolve it, and the run still conserves, stays bounded and reaches X∞.
    #[test]
    fn clustered_grid_resolves_a_ten_degree_interface() {
        let mut scene = Scene::default();
        scene.physics.slope_deg = 10.0;
        scene.grid.cells = 300;
        scene.grid.spacing = CellSpacing::Clustered;
        scene.time.end = Some(1e15);
        scene.time.spacing = crate::scene::Spacing::Log;
        scene.time.stop_at_steady = Some(1e-7);
        scene.output.profiles = ProfileOutput::Final;
        let sol = simulate(&scene).unwrap();
        assert_eq!(sol.stop, StopReason::SteadyState { tolerance: 1e-7 });
        assert!(sol.conservation_error <= 1e-12, "{}", sol.conservation_error);
        // Raw outputs, interpolated between projected steps: measured 5.2e-9 since the projection
        // fills the cells beside an overshoot to the bound (1e-9 held before), 6e-4 of one local error.
        let local = scene.solver.local_error_bound(scene.grid.cells, 0.5);
        assert!(sol.overshoot() <= 1e-2 * local, "X past the bounds by {}", sol.overshoot());
        assert!(sol.interface_cells >= 60, "{} cells across the interface", sol.interface_cells);

        // The discrete X∞ on this grid is the continuous one of docs/model.md §5: the interface is where it should be.
        let physics = &scene.physics;
        let k = sol.coefficients.k;
        let exact = steady_profile(
            continuous_constant(physics.conserved_weight(&sol.coefficients), k, 0.0, [0.0, 1.0]).unwrap(),
            k,
            sol.z.as_slice().unwrap(),
        );
        let gap = sol.steady_state.iter().zip(&exact).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(gap < 0.02, "max |X∞ discrete − X∞ continuous| = {gap}");

        let uniform =
            steady_state(&Scene { grid: crate::scene::GridSpec { cells: 300, ..Default::default() }, ..scene })
                .unwrap();
        let across = uniform.x.iter().filter(|x| x.abs() < 0.45).count();
        assert!(across <= 1, "uniform grid: {across} cells across the interface");
    }
}
