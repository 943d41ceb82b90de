//! Calibration: the values of chosen physical parameters that fit measured concentration
//! profiles or centroid histories, with their standard errors and correlations.
//!
//! # Method
//! Weighted least squares: the estimate θ̂ minimises Σ_i ((y_i − m_i(θ))/σ_i)² over the data
//! values y_i, where m_i is the model at the datum's time and height. The model is run with the
//! data's times as its output times (stops at a progress level or the steady state removed,
//! the horizon cut to the last datum), so nothing is interpolated in time. In height, a
//! profile value is interpolated piecewise-linearly between the two cell centres around the
//! datum's height, and held at the outermost cell's value between that centre and the
//! domain's edge: the cells hold averages, which a line between centres represents to the
//! scheme's second order. The Jacobian ∂m_i/∂θ_j comes from the forward sensitivities
//! ([`mod@crate::sensitivity`]) of the same run, so every model evaluation gives residuals and
//! Jacobian together.
//!
//! Times are τ, or seconds (`t`) with the scene's `[grains]`: τ = t/√(r_AB/g), and r_AB moves
//! with a free grain diameter. So every evaluation converts the data's times with its own
//! parameters ([`TimeUnit::tau`]), and the Jacobian adds the datum's moving time,
//! ∂m_i/∂θ_j += ṁ_i·∂τ_i/∂θ_j with ṁ_i the model's rate at the datum (from f(X) for a
//! profile value, the centroids' rates for a centroid). Heights are z = y/h in every data
//! file, which no parameter converts.
//!
//! The minimiser is a projected Levenberg–Marquardt (Marquardt's diagonal scaling, Nielsen's
//! damping update): a trial step is clipped into the free parameters' valid ranges (the
//! ranges scene validation allows, [`Parameter::range`]); a parameter on a bound with the
//! gradient pointing out is held there while the others move, and the estimate is reported
//! as on that bound. It is written here rather than taken from the `levenberg-marquardt`
//! crate because that crate (a MINPACK port) has no bounds, evaluates residuals and Jacobian
//! through separate calls where one run gives both, and is built on another nalgebra than ours.
//! A trial point that cannot be run (a derived quantity past its limit, a solver failure) is
//! rejected as a step that does not decrease the cost.
//!
//! # Identifiability
//! A free parameter the data cannot see is not fitted: it stays at its start, its interval is
//! unbounded, and the fit's status is [`FitStatus::NotIdentifiable`]. Its *visibility* is
//! measured over a plausible change δ_j of it ([`plausible_change`]: its value, or the width of
//! its valid range if narrower), as the smallest of three ratios, each of which must be at
//! least 1:
//! - **noise**: the change of the weighted model (y − m)/σ over δ_j that no combination of the
//!   other fitted parameters reproduces, ‖(I − P)·J_w,j‖·δ_j with P the projection onto the
//!   others' weighted columns: 1 is the noise of the data (it is δ_j/σ_j, the plausible change
//!   in units of the parameter's standard error);
//! - **solver**: the largest change of the model at a datum over δ_j, max_i |J_ij|·δ_j, against
//!   the model's numerical accuracy there, [`ACCURACY_FACTOR`]·(rtol·|m_i| + atol) with the
//!   scene's tolerances: a sensitivity below it is rounding and truncation error;
//! - **combination**: the share of the weighted column that the others do not reproduce,
//!   ‖(I − P)·J_w,j‖/‖J_w,j‖, against [`ACCURACY_FACTOR`]·rtol: a parameter whose effect the
//!   others match to the model's accuracy cannot be told from them.
//!
//! Parameters below the solver's accuracy at the start are held there from the first
//! iteration (their steps would be steered by noise); at the estimate the least visible
//! parameter under 1 is reset to its start and the others refitted, until every fitted one
//! is visible. A parameter so reset that the data see again at the others' new estimates
//! (the iterations had wandered onto a plateau where it did nothing, say) is fitted again
//! from there, once.
//!
//! # Uncertainty
//! Standard errors are the linearised ones, the square roots of the diagonal of
//! (JᵀWJ)⁻¹ over the identifiable parameters at the estimate, and the 95 % intervals are
//! estimate ± 1.96 standard errors (normal theory). Without a `sigma` column, a data set's
//! noise is estimated from its residuals as √(SS/(n − p·n/N)) (its share of the degrees of
//! freedom, p the parameters fitted), at least [`SIGMA_RANGE`]'s lower end, and the fit is
//! repeated with these weights until they settle; the result says so ([`Noise::estimated`]),
//! and χ²_reduced is then 1 by construction.

use crate::model::{centroids, concentrations, Evolution, Physics};
use crate::run::{Context, Prepared};
use crate::scene::{number, Scene, SceneError, MAX_OUTPUTS, MAX_PROFILE_VALUES, MIN_TIME};
use crate::sensitivity::{self, repeated, Parameter, Sensitivities};
use crate::solver::System as _;
use crate::{simulate, CellSpacing, Error, ProfileOutput, Solution};
use nalgebra::{DMatrix, DVector};
use num_dual::Dual64;
use serde::Serialize;
use std::collections::HashSet;
use std::fmt;
use std::ops::Bound;
use std::sync::atomic::{AtomicBool, Ordering};

/// The range of a datum's `sigma`. Below 10⁻¹⁵ a noise is finer than doubles resolve values
/// of order 1 (and 1/σ² would overflow long before 10⁻¹⁶⁰); above 1 it exceeds the span of
/// every quantity measured (c_A, c_B, z_A, z_B lie in [0, 1]) and tells nothing.
pub const SIGMA_RANGE: [f64; 2] = [1e-15, 1.0];

/// A measured concentration lies in [0, c_M] with c_M at most this, the largest
/// `max_concentration` allowed.
pub const MAX_MEASURED_CONCENTRATION: f64 = 0.7405;

/// The margin around [0, [`MAX_MEASURED_CONCENTRATION`]] within which a measured c_A or c_B
/// is accepted, for its noise: the larger of this and 6σ.
pub const CONCENTRATION_MARGIN: f64 = 0.25;

/// Most data rows of a fit, over all its data sets: each row's values and their Jacobian row
/// are held in memory (up to about 2 GB at 14 free parameters).
pub const MAX_DATA_ROWS: usize = 1_000_000;

/// The model's numerical accuracy at a datum, as a multiple of its error test's tolerance
/// rtol·|m| + atol ([`mod@self`], "Identifiability"): a run's global error is some times the
/// local error it controls.
pub const ACCURACY_FACTOR: f64 = 10.0;

/// Output times the fitted model is drawn at, besides the data's.
const DRAWN_OUTPUTS: usize = 200;

/// The unit of a data set's times.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TimeUnit {
    /// The dimensionless τ, column `tau`.
    #[default]
    Tau,
    /// Seconds, column `t`: τ = t/√(r_AB/g) with the scene's `[grains]`; downstream metres,
    /// column `x_m`: x' = x/r_AB ([`Evolution::scale`]).
    Seconds,
}

impl TimeUnit {
    /// The name of the time column of a data file in this unit for `evolution`: `tau` or `t`,
    /// downstream `distance` or `x_m`.
    pub fn column(self, evolution: Evolution) -> &'static str {
        match (self, evolution) {
            (TimeUnit::Tau, _) => evolution.variable(),
            (TimeUnit::Seconds, Evolution::Time) => "t",
            (TimeUnit::Seconds, Evolution::Downstream) => "x_m",
        }
    }

    /// τ of a time in this unit for `physics`: the time itself, or t/√(r_AB/g) with the
    /// grains of `physics` (NaN without them). The one conversion of the data's times,
    /// redone with every model run's own parameters.
    pub fn tau(self, time: f64, physics: &Physics) -> f64 {
        match self {
            TimeUnit::Tau => time,
            TimeUnit::Seconds => physics.grains.map_or(f64::NAN, |g| time / physics.evolution.scale(&g)),
        }
    }
}

/// One measured point of a concentration profile (a row of `tau,z,c_a[,c_b][,sigma]`, or
/// `t` for `tau`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ProfilePoint {
    /// The time, in its data set's [`TimeUnit`].
    pub time: f64,
    /// Height z = y/h, inside the scene's domain.
    pub z: f64,
    /// c_A.
    pub c_a: f64,
    /// c_B, if measured.
    pub c_b: Option<f64>,
    /// Standard deviation of the noise of c_A (and c_B), if known, in [`SIGMA_RANGE`].
    pub sigma: Option<f64>,
}

/// One measured point of a centroid history (a row of `tau,z_a,z_b[,sigma]`, or `t` for `tau`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CentroidPoint {
    /// The time, in its data set's [`TimeUnit`].
    pub time: f64,
    /// z_A.
    pub z_a: f64,
    /// z_B.
    pub z_b: f64,
    /// Standard deviation of the noise of z_A and z_B, if known, in [`SIGMA_RANGE`].
    pub sigma: Option<f64>,
}

/// What a data set measured.
#[derive(Debug, Clone, PartialEq)]
pub enum Measurements {
    /// Concentration profiles.
    Profiles(Vec<ProfilePoint>),
    /// Centroid histories.
    Centroids(Vec<CentroidPoint>),
}

impl Measurements {
    /// The number of rows.
    pub fn len(&self) -> usize {
        match self {
            Measurements::Profiles(p) => p.len(),
            Measurements::Centroids(p) => p.len(),
        }
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// One set of measurements, e.g. one data file.
#[derive(Debug, Clone, PartialEq)]
pub struct DataSet {
    /// Its name in messages and results: the file's path for a file.
    pub name: String,
    /// The unit of its times.
    pub time_unit: TimeUnit,
    /// The points.
    pub measurements: Measurements,
}

/// A value of a data set that cannot be fitted, by row (0 for the first data row) and column.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{name}, row {row}, column `{column}`: {message}")]
pub struct DataError {
    /// The data set's name.
    pub name: String,
    /// The row, counted from 0 among the data rows.
    pub row: usize,
    /// The column's header.
    pub column: &'static str,
    /// What is wrong.
    pub message: String,
}

impl DataSet {
    /// Checks every value against the scene, alone: [`check_data`] of this one set.
    pub fn check(&self, scene: &Scene) -> Result<(), DataError> {
        check_data(std::slice::from_ref(self), scene)
    }

    /// Whether the data set gives its noise.
    fn has_sigma(&self) -> bool {
        match &self.measurements {
            Measurements::Profiles(p) => p.first().is_some_and(|p| p.sigma.is_some()),
            Measurements::Centroids(p) => p.first().is_some_and(|p| p.sigma.is_some()),
        }
    }
}

/// Checks the data sets of a fit against the scene, with everything a datum can reach
/// downstream, so that the first problem is named by data set, row and column:
/// - finite numbers, and an optional column in every row or in none;
/// - times in seconds only with the scene's `[grains]`; every τ (at the scene's values, for
///   times in seconds) 0 or in [[`MIN_TIME`], the horizon `time.end`], and the last no earlier
///   than `solver.initial_step`;
/// - heights (and centroids) in the domain; c_A and c_B within
///   [−w, [`MAX_MEASURED_CONCENTRATION`] + w], w the larger of [`CONCENTRATION_MARGIN`] and
///   6σ; `sigma` in [`SIGMA_RANGE`];
/// - at most [`MAX_DATA_ROWS`] rows; the distinct times, with τ = 0 and the end, at most
///   [`MAX_OUTPUTS`], and times grid.cells at most [`MAX_PROFILE_VALUES`], the profiles the
///   model's runs hold (the fitted model is drawn at fewer extra times where they leave less
///   room).
pub fn check_data(data: &[DataSet], scene: &Scene) -> Result<(), DataError> {
    let [zb, zt] = scene.domain();
    let horizon = scene.horizon();
    let physics = scene.physics.with_grains();
    let mut rows = 0usize;
    let mut distinct: HashSet<u64> = HashSet::new();
    let cells = scene.grid.cells.max(1);
    // τ = 0 and the end are output times too.
    let most_times = (MAX_PROFILE_VALUES / cells).min(MAX_OUTPUTS).saturating_sub(2);
    // The row of the latest time, for solver.initial_step.
    let mut last: Option<(usize, usize, f64)> = None;
    for (s, set) in data.iter().enumerate() {
        let time_column = set.time_unit.column(physics.evolution);
        let fail = |row: usize, column: &'static str, message: String| {
            Err(DataError { name: set.name.clone(), row, column, message })
        };
        let finite = |row, column, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                fail(row, column, format!("{} is not a finite number", number(v)))
            }
        };
        if set.measurements.is_empty() {
            return fail(0, time_column, "no data rows".into());
        }
        if set.time_unit == TimeUnit::Seconds && physics.grains.is_none() {
            return fail(
                0,
                time_column,
                "times in seconds need the scene's [grains], whose time scale √(r_AB/g) converts them to τ".into(),
            );
        }
        if rows + set.measurements.len() > MAX_DATA_ROWS {
            return fail(
                MAX_DATA_ROWS - rows,
                time_column,
                format!("more than {MAX_DATA_ROWS} data rows in the fit, the most held in memory"),
            );
        }
        rows += set.measurements.len();
        let time = |row, t: f64| {
            finite(row, time_column, t)?;
            let tau = set.time_unit.tau(t, &physics);
            // A time in seconds is named with its τ at the scene's values.
            let what = match set.time_unit {
                TimeUnit::Tau => format!("{} = {}", physics.evolution.symbols().0, number(t)),
                TimeUnit::Seconds => {
                    let (symbol, si, unit) = match physics.evolution {
                        Evolution::Time => ("τ", "t", "s"),
                        Evolution::Downstream => ("x'", "x", "m"),
                    };
                    format!("{si} = {} {unit} ({symbol} = {} at the scene's grains)", number(t), number(tau))
                }
            };
            if tau < 0.0 {
                return fail(row, time_column, format!("{what} is negative"));
            }
            if tau > 0.0 && tau < MIN_TIME {
                return fail(
                    row,
                    time_column,
                    format!("{what} is neither 0 nor ≥ {MIN_TIME:e}, the smallest time the integrators step to"),
                );
            }
            if tau > horizon {
                return fail(
                    row,
                    time_column,
                    format!("{what} is after the scene's horizon time.end = {}", number(horizon)),
                );
            }
            Ok(())
        };
        let height = |row, column, v: f64| {
            finite(row, column, v)?;
            if !(zb..=zt).contains(&v) {
                return fail(row, column, format!("height {} is outside the domain [{zb}, {zt}]", number(v)));
            }
            Ok(())
        };
        let sigma = |row, v: Option<f64>| match v {
            Some(s) if !(SIGMA_RANGE[0]..=SIGMA_RANGE[1]).contains(&s) => fail(
                row,
                "sigma",
                format!(
                    "{} is outside [{:e}, {}]: finer than doubles resolve the values, or coarser than their whole \
                     range [0, 1]",
                    number(s),
                    SIGMA_RANGE[0],
                    SIGMA_RANGE[1]
                ),
            ),
            _ => Ok(()),
        };
        let concentration = |row, column, v: f64, sigma: Option<f64>| {
            finite(row, column, v)?;
            let w = sigma.map_or(CONCENTRATION_MARGIN, |s| (6.0 * s).max(CONCENTRATION_MARGIN));
            if !(-w..=MAX_MEASURED_CONCENTRATION + w).contains(&v) {
                return fail(
                    row,
                    column,
                    format!(
                        "{} is outside [{}, {}]: a concentration lies in [0, c_M] with c_M ≤ \
                         {MAX_MEASURED_CONCENTRATION}, widened by {w} for the noise",
                        number(v),
                        -w,
                        MAX_MEASURED_CONCENTRATION + w
                    ),
                );
            }
            Ok(())
        };
        // An optional column is in every row or none.
        let all_or_none = |present: &[bool], column: &'static str| match present.iter().position(|&p| p != present[0]) {
            Some(row) => fail(row, column, "empty where other rows have a value".into()),
            None => Ok(()),
        };
        let taus = match &set.measurements {
            Measurements::Profiles(points) => {
                let mut taus = Vec::with_capacity(points.len());
                for (row, p) in points.iter().enumerate() {
                    time(row, p.time)?;
                    taus.push(set.time_unit.tau(p.time, &physics));
                    height(row, "z", p.z)?;
                    sigma(row, p.sigma)?;
                    concentration(row, "c_a", p.c_a, p.sigma)?;
                    if let Some(c) = p.c_b {
                        concentration(row, "c_b", c, p.sigma)?;
                    }
                }
                all_or_none(&points.iter().map(|p| p.c_b.is_some()).collect::<Vec<_>>(), "c_b")?;
                all_or_none(&points.iter().map(|p| p.sigma.is_some()).collect::<Vec<_>>(), "sigma")?;
                taus
            }
            Measurements::Centroids(points) => {
                let mut taus = Vec::with_capacity(points.len());
                for (row, p) in points.iter().enumerate() {
                    time(row, p.time)?;
                    taus.push(set.time_unit.tau(p.time, &physics));
                    height(row, "z_a", p.z_a)?;
                    height(row, "z_b", p.z_b)?;
                    sigma(row, p.sigma)?;
                }
                all_or_none(&points.iter().map(|p| p.sigma.is_some()).collect::<Vec<_>>(), "sigma")?;
                taus
            }
        };
        for (row, &tau) in taus.iter().enumerate() {
            if tau > 0.0 && distinct.insert(tau.to_bits()) && distinct.len() > most_times {
                return fail(
                    row,
                    time_column,
                    format!(
                        "more than {most_times} distinct times: each is an output of the model's runs, which hold \
                         grid.cells = {cells} × the output times (τ = 0 and the end besides) ≤ {MAX_PROFILE_VALUES} \
                         profile values and at most {MAX_OUTPUTS} output times"
                    ),
                );
            }
            if last.is_none_or(|l| tau > l.2) {
                last = Some((s, row, tau));
            }
        }
    }
    if let (Some(h), Some((s, row, tau))) = (scene.solver.initial_step, last) {
        if tau > 0.0 && tau < h {
            let set = &data[s];
            return Err(DataError {
                name: set.name.clone(),
                row,
                column: set.time_unit.column(scene.physics.evolution),
                message: format!(
                    "the last time, τ = {}, ends the model's runs before solver.initial_step = {}: give a smaller \
                     initial step or none",
                    number(tau),
                    number(h)
                ),
            });
        }
    }
    Ok(())
}

/// The parameters a fit can free: every [`Parameter`] but `slip_velocity`, which moves the
/// grains and not their sorting, so that no profile or centroid depends on it.
pub fn fittable() -> impl Iterator<Item = Parameter> {
    Parameter::ALL.into_iter().filter(|&p| p != Parameter::SlipVelocity)
}

/// What is fitted: a scene (the starting values of the free parameters, and everything
/// held fixed), the data and the free parameters.
#[derive(Debug, Clone)]
pub struct FitProblem {
    /// The scene; its values of the free parameters are the start.
    pub scene: Scene,
    /// The data sets.
    pub data: Vec<DataSet>,
    /// The parameters estimated, each once.
    pub free: Vec<Parameter>,
}

/// How the fit iterates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOptions {
    /// Most Levenberg–Marquardt iterations (each one model run with sensitivities). Default 50.
    pub max_iterations: usize,
    /// Converged when no parameter moves by more than this relative to its value (relative
    /// to 1 for values below 1) in a step, or the cost falls by less than this squared,
    /// relatively, in an accepted step. Default 1e-6; a model run's own tolerances
    /// (`solver.rtol`) should be well below it.
    pub tolerance: f64,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions { max_iterations: 50, tolerance: 1e-6 }
    }
}

/// Which end of its range a parameter's estimate lies against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// The lower bound.
    Lower,
    /// The upper bound.
    Upper,
}

/// One free parameter's estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    /// The parameter.
    pub param: Parameter,
    /// The scene's value, where the fit started.
    pub start: f64,
    /// The estimate; the start when the parameter is not identifiable.
    pub estimate: f64,
    /// Its linearised standard error; `None` when it is not identifiable.
    pub std_error: Option<f64>,
    /// estimate ± 1.96 standard errors; (−∞, ∞) when it is not identifiable (null ends in
    /// fit.json, whose JSON has no infinities).
    pub ci95: [f64; 2],
    /// The bound the estimate lies against, with the cost still falling outwards.
    pub on_bound: Option<Side>,
    /// Whether the data see the parameter: its visibility is at least 1.
    pub identifiable: bool,
    /// How far the data see it, in units of what they can resolve ([`mod@self`],
    /// "Identifiability"); at least 1 for a fitted parameter.
    pub visibility: f64,
}

/// The noise of one data set: given in the data, or estimated from the residuals.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Noise {
    /// The data set's name.
    pub data: String,
    /// Whether σ was estimated from the residuals (the data set had no `sigma`).
    pub estimated: bool,
    /// The estimated σ; `None` when given per row.
    pub sigma: Option<f64>,
}

/// Why the data cannot see a parameter: which of the ratios of its visibility is below 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Blind {
    /// Its effect on the weighted model is below the noise.
    Noise,
    /// Its effect on the model is below the model's numerical accuracy.
    Solver,
    /// The other free parameters reproduce its effect to within the model's accuracy.
    Combination,
}

/// How a fit ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum FitStatus {
    /// Every free parameter is identifiable and the iterations converged.
    Converged,
    /// Some free parameter is not identifiable from the data: it was left at its start (the
    /// others converged).
    NotIdentifiable,
    /// The iterations ran out before convergence.
    NotConverged,
}

impl FitStatus {
    /// The name in fit.json and on the console.
    pub fn name(self) -> &'static str {
        match self {
            FitStatus::Converged => "converged",
            FitStatus::NotIdentifiable => "not identifiable",
            FitStatus::NotConverged => "not converged",
        }
    }
}

/// Something to know about a fit's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[non_exhaustive]
pub enum FitWarning {
    /// Two parameters' estimates correlate beyond ±0.99: the data do not tell them apart.
    Correlated {
        /// One parameter.
        a: Parameter,
        /// The other.
        b: Parameter,
        /// Their correlation.
        correlation: f64,
    },
    /// An estimate lies on the bound of its valid range; its standard error and interval
    /// describe an interior optimum and are only indicative.
    OnBound {
        /// The parameter.
        param: Parameter,
        /// The bound's value.
        bound: f64,
        /// Which bound.
        side: Side,
    },
    /// The data do not see a parameter: it was left at its start, with an unbounded interval.
    NotIdentifiable {
        /// The parameter.
        param: Parameter,
        /// Its start, where it was left.
        start: f64,
        /// Its visibility, below 1.
        visibility: f64,
        /// The plausible change it was measured over.
        change: f64,
        /// Which limit it is below.
        blind: Blind,
    },
    /// A data set has no `sigma`: its noise was estimated from the residuals.
    NoiseEstimated {
        /// The data set.
        data: String,
        /// The estimate.
        sigma: f64,
    },
    /// The iterations ran out before convergence.
    NotConverged {
        /// The iterations run.
        iterations: usize,
    },
    /// The grid is clustered at the steady interface, which moves with the parameters: the
    /// model jumps a little as the grid changes, which the Jacobian does not see.
    ClusteredGrid,
}

impl fmt::Display for FitWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FitWarning::Correlated { a, b, correlation } => {
                write!(f, "{a} and {b} correlate at {correlation:+.4}: the data do not identify them separately")
            }
            FitWarning::OnBound { param, bound, side } => write!(
                f,
                "{param} lies on the {} bound {bound} of its valid range: its standard error and interval are only \
                 indicative",
                match side {
                    Side::Lower => "lower",
                    Side::Upper => "upper",
                }
            ),
            FitWarning::NotIdentifiable { param, start, visibility, change, blind } => {
                let why = match blind {
                    Blind::Noise => "its effect on the weighted model is below the data's noise",
                    Blind::Solver => "its effect on the model is below the model's numerical accuracy",
                    Blind::Combination => "the other free parameters reproduce its effect",
                };
                write!(
                    f,
                    "{param} is not identifiable from these data: over a change of {change:.3e} {why} (visibility \
                     {visibility:.2e} < 1); left at its start {start}, interval unbounded"
                )
            }
            FitWarning::NoiseEstimated { data, sigma } => {
                write!(f, "{data} has no sigma: its noise was estimated from the residuals as σ = {sigma:.4e}")
            }
            FitWarning::NotConverged { iterations } => write!(f, "not converged after {iterations} iterations"),
            FitWarning::ClusteredGrid => write!(
                f,
                "grid.spacing = \"clustered\" moves the cells with the parameters, which the Jacobian does not see; a \
                 uniform grid fits more reliably"
            ),
        }
    }
}

/// What [`fit`] found.
#[derive(Debug, Clone)]
pub struct FitResult {
    /// The estimates, in the order of [`FitProblem::free`].
    pub params: Vec<Estimate>,
    /// Correlations of the estimates, in the same order; `None` in the rows and columns of a
    /// parameter that is not identifiable (null in fit.json).
    pub correlation: Vec<Vec<Option<f64>>>,
    /// Root mean square of the residuals y − m, in the data's own units.
    pub residual_rms: f64,
    /// χ²/(N − p) with the weights 1/σ² and p the identifiable parameters: about 1 when the
    /// model fits to the noise. Always finite (σ within [`SIGMA_RANGE`], values within their
    /// ranges).
    pub chi2_reduced: f64,
    /// How the fit ended.
    pub status: FitStatus,
    /// Levenberg–Marquardt iterations, over every reweighting round.
    pub iterations: usize,
    /// Model runs (each with sensitivities).
    pub evaluations: usize,
    /// N: the data values fitted (c_A and c_B of a profile row count as two, as do z_A and z_B).
    pub data_points: usize,
    /// Each data set's noise.
    pub noise: Vec<Noise>,
    /// What to know about the result.
    pub warnings: Vec<FitWarning>,
    /// The scene with the estimates.
    pub scene: Scene,
    /// The model at the estimates, run on the scene's horizon cut to the last datum, with
    /// outputs at the data's times and 200 evenly spaced ones, for drawing it against the data.
    pub model: Solution,
    /// The model's value at each datum, data set by data set in their rows' order (c_A then
    /// c_B of each profile row, z_A then z_B of each centroid row).
    pub fitted: Vec<Vec<f64>>,
}

impl FitResult {
    /// Whether every parameter is identifiable and the iterations converged.
    pub fn converged(&self) -> bool {
        self.status == FitStatus::Converged
    }
}

/// Why a fit could not be made.
#[derive(Debug, thiserror::Error)]
pub enum FitError {
    /// A data set has a value that cannot be fitted.
    #[error(transparent)]
    Data(#[from] DataError),
    /// The free parameters are not a usable list.
    #[error("free parameters: {0}")]
    Free(String),
    /// The scene, or the model run at the start, failed.
    #[error(transparent)]
    Run(#[from] Error),
    /// The fit was interrupted from outside.
    #[error("the fit was interrupted")]
    Interrupted,
}

/// The quantity a datum measures.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Quantity {
    /// c_A at a height.
    Ca(f64),
    /// c_B at a height.
    Cb(f64),
    /// z_A.
    Za,
    /// z_B.
    Zb,
}

/// One data value to fit.
#[derive(Debug, Clone, Copy)]
struct Observation {
    /// Its data set.
    set: usize,
    /// Its time, in `unit`.
    time: f64,
    unit: TimeUnit,
    quantity: Quantity,
    value: f64,
    /// Given σ, or `None` for the data set's estimated noise.
    sigma: Option<f64>,
}

/// The data values of all data sets, in order.
fn observations(data: &[DataSet]) -> Vec<Observation> {
    let mut out = Vec::new();
    for (set, d) in data.iter().enumerate() {
        let unit = d.time_unit;
        match &d.measurements {
            Measurements::Profiles(points) => {
                for p in points {
                    let obs =
                        |quantity, value| Observation { set, time: p.time, unit, quantity, value, sigma: p.sigma };
                    out.push(obs(Quantity::Ca(p.z), p.c_a));
                    if let Some(c_b) = p.c_b {
                        out.push(obs(Quantity::Cb(p.z), c_b));
                    }
                }
            }
            Measurements::Centroids(points) => {
                for p in points {
                    let obs =
                        |quantity, value| Observation { set, time: p.time, unit, quantity, value, sigma: p.sigma };
                    out.push(obs(Quantity::Za, p.z_a));
                    out.push(obs(Quantity::Zb, p.z_b));
                }
            }
        }
    }
    out
}

/// The data's times as τ with the parameters of `scene`, and their derivatives ∂τ_i/∂θ_j
/// along `free` (nonzero for times in seconds and a parameter that moves √(r_AB/g)).
fn data_times(scene: &Scene, obs: &[Observation], free: &[Parameter]) -> (Vec<f64>, DMatrix<f64>) {
    let physics = &scene.physics;
    let tau: Vec<f64> = obs.iter().map(|o| o.unit.tau(o.time, physics)).collect();
    // d ln √(r_AB/g)/dθ_j; τ = t/√(r_AB/g) has −τ times it.
    let dlog: Vec<f64> = free.iter().map(|p| p.time_scale(physics).map_or(0.0, |s| s.eps / s.re)).collect();
    let dtau = DMatrix::from_fn(obs.len(), free.len(), |i, j| match obs[i].unit {
        TimeUnit::Tau => 0.0,
        TimeUnit::Seconds => -tau[i] * dlog[j],
    });
    (tau, dtau)
}

/// The scene the model runs: the data's times `tau` as outputs, no early stop, every profile
/// kept. Data at τ = 0 alone need no evolution: such a run ends at the evolution time.
fn model_scene(scene: &Scene, tau: &[f64], extra_outputs: usize) -> Scene {
    let mut s = scene.clone();
    let last = tau.iter().copied().fold(0.0, f64::max);
    s.time.end = Some(if last > 0.0 { last } else { scene.evolution_time().min(scene.horizon()) });
    let end = s.horizon();
    let mut times: Vec<f64> = tau.iter().copied().filter(|&t| t > 0.0 && t < end).collect();
    times.extend((1..extra_outputs).map(|k| end * k as f64 / extra_outputs as f64));
    times.sort_by(f64::total_cmp);
    times.dedup();
    s.time.outputs = Some(times);
    s.time.output_count = None;
    s.time.stop_at_progress = None;
    s.time.stop_at_steady = None;
    s.output.profiles = ProfileOutput::All;
    s.output.centroids = true;
    s.output.plots = false;
    s
}

/// How many output times the fitted model is drawn at besides the data's: [`DRAWN_OUTPUTS`],
/// or fewer where the data's times leave less room in the profiles a run holds.
fn drawn_outputs(scene: &Scene, tau: &[f64]) -> usize {
    let distinct: HashSet<u64> = tau.iter().filter(|&&t| t > 0.0).map(|t| t.to_bits()).collect();
    let room = (MAX_PROFILE_VALUES / scene.grid.cells.max(1)).min(MAX_OUTPUTS).saturating_sub(distinct.len() + 2);
    DRAWN_OUTPUTS.min(room)
}

/// The row of `times` at `tau`: outputs are reported at their requested times exactly.
fn row_at(times: &[f64], tau: f64) -> Option<usize> {
    let k = times.partition_point(|&t| t < tau);
    (times.get(k) == Some(&tau)).then_some(k)
}

/// The two cells whose centres bracket `z`, and the weight of the upper one: piecewise-linear
/// between centres, the outermost cell's value beyond them.
pub(crate) fn bracket(centres: &[f64], z: f64) -> (usize, usize, f64) {
    let n = centres.len();
    let k = centres.partition_point(|&c| c <= z);
    match k {
        0 => (0, 0, 0.0),
        _ if k == n => (n - 1, n - 1, 0.0),
        _ => (k - 1, k, (z - centres[k - 1]) / (centres[k] - centres[k - 1])),
    }
}

/// The model values m_i and ∂m_i/∂θ_j at the observations, at times `tau` moving with θ as
/// `dtau`, from a run with sensitivities.
fn model_at(
    prepared: &Prepared,
    sol: &Solution,
    sens: &Sensitivities,
    obs: &[Observation],
    tau: &[f64],
    dtau: &DMatrix<f64>,
) -> Option<(DVector<f64>, DMatrix<f64>)> {
    let physics = &sol.scene.physics;
    let m = sens.params.len();
    let z = sol.z.as_slice()?;
    let widths = sol.widths.as_slice()?;
    let sens_times = sens.tau.as_slice()?;
    let sol_times = sol.tau.as_slice()?;
    // Per parameter, the mixture concentration of each cell and r_A/r_B with their derivatives.
    let seeded: Vec<(Vec<Dual64>, Dual64)> = sens
        .params
        .iter()
        .map(|p| {
            let inputs = p.seeded(physics);
            let c = physics.coefficients_of(&inputs).c;
            (z.iter().map(|&z| physics.concentration(c, z)).collect(), inputs.size_ratio)
        })
        .collect();
    // The same without derivatives, for the rates dX/dτ = f(X) where a datum's time moves.
    let moves = dtau.iter().any(|&d| d != 0.0);
    let conc: Vec<Dual64> = sol.concentration.iter().map(|&c| Dual64::from(c)).collect();
    let ratio = Dual64::from(physics.size_ratio);
    let op = &prepared.layer.op;
    let rate = |k: usize| -> Option<Vec<Dual64>> {
        let x = sol.x.row(k).to_vec();
        let mut f = vec![0.0; x.len()];
        op.rhs(sol_times[k], &x, &mut f).ok()?;
        Some(x.iter().zip(&f).map(|(&x, &f)| Dual64::new(x, f)).collect())
    };
    let mut values = DVector::zeros(obs.len());
    let mut jac = DMatrix::zeros(obs.len(), m);
    for (i, o) in obs.iter().enumerate() {
        let ks = row_at(sens_times, tau[i])?;
        let k = row_at(sol_times, tau[i])?;
        let rated = if moves && dtau.row(i).iter().any(|&d| d != 0.0) { Some(rate(k)?) } else { None };
        // dm/dτ at the datum, where its time moves.
        let mdot = match o.quantity {
            Quantity::Ca(height) | Quantity::Cb(height) => {
                let (lo, hi, w) = bracket(z, height);
                let a = matches!(o.quantity, Quantity::Ca(_));
                let pick = |(ca, cb): (Dual64, Dual64)| if a { ca } else { cb };
                for j in 0..m {
                    let (conc, ratio) = &seeded[j];
                    let cell = |c: usize| {
                        let x = Dual64::new(sol.x[[k, c]], sens.dx[j][[ks, c]]);
                        pick(concentrations(x, conc[c], *ratio))
                    };
                    let v = cell(lo) * (1.0 - w) + cell(hi) * w;
                    values[i] = v.re;
                    jac[(i, j)] = v.eps;
                }
                rated.map(|x| {
                    let cell = |c: usize| pick(concentrations(x[c], conc[c], ratio)).eps;
                    cell(lo) * (1.0 - w) + cell(hi) * w
                })
            }
            Quantity::Za | Quantity::Zb => {
                let c = sol.centroids.get(k)?;
                let za = o.quantity == Quantity::Za;
                let (v, d) = if za { (c.z_a, &sens.dz_a) } else { (c.z_b, &sens.dz_b) };
                values[i] = v;
                for j in 0..m {
                    jac[(i, j)] = d[[ks, j]];
                }
                rated.map(|x| {
                    let c = centroids(&x, z, widths, &conc, ratio);
                    if za {
                        c.z_a.eps
                    } else {
                        c.z_b.eps
                    }
                })
            }
        };
        if let Some(mdot) = mdot {
            for j in 0..m {
                jac[(i, j)] += mdot * dtau[(i, j)];
            }
        }
    }
    Some((values, jac))
}

/// One evaluation of the model: its values m, the unweighted residuals y − m and the
/// Jacobian ∂m/∂θ over every free parameter.
struct Evaluation {
    values: DVector<f64>,
    residuals: DVector<f64>,
    jacobian: DMatrix<f64>,
}

impl Evaluation {
    /// The weighted residuals (y − m)/σ and Jacobian (∂m/∂θ)/σ, in the columns `columns`.
    fn weighted(&self, sigma: &[f64], columns: &[usize]) -> (DVector<f64>, DMatrix<f64>) {
        let r = DVector::from_fn(sigma.len(), |i, _| self.residuals[i] / sigma[i]);
        let j = DMatrix::from_fn(sigma.len(), columns.len(), |i, c| self.jacobian[(i, columns[c])] / sigma[i]);
        (r, j)
    }
}

/// The effective bounds of a parameter's range: an excluded end is kept 1e-6 of its scale away.
fn bounds(param: Parameter) -> (f64, f64) {
    let inside = |b: f64| 1e-6 * b.abs().max(1.0);
    let (lo, hi) = param.range();
    let lo = match lo {
        Bound::Included(b) => b,
        Bound::Excluded(b) => b + inside(b),
        Bound::Unbounded => f64::NEG_INFINITY,
    };
    let hi = match hi {
        Bound::Included(b) => b,
        Bound::Excluded(b) => b - inside(b),
        Bound::Unbounded => f64::INFINITY,
    };
    (lo, hi)
}

/// The plausible change δ of a parameter at `value`, over which its visibility is measured:
/// |value| (a change by a factor of two either way), or the width of the parameter's valid
/// range if that is narrower (c_M, say), or that width at 0 (X̄ = 0), or 1 where both are
/// unusable.
pub fn plausible_change(param: Parameter, value: f64) -> f64 {
    let (lo, hi) = bounds(param);
    let width = hi - lo;
    let delta = match (value != 0.0, width.is_finite()) {
        (true, true) => value.abs().min(width),
        (true, false) => value.abs(),
        (false, true) => width,
        (false, false) => 1.0,
    };
    if delta.is_finite() && delta > 0.0 {
        delta
    } else {
        1.0
    }
}

/// The three ratios of a parameter's visibility ([`mod@self`], "Identifiability").
#[derive(Debug, Clone, Copy)]
struct Sight {
    noise: f64,
    solver: f64,
    combination: f64,
}

impl Sight {
    /// The smallest ratio (a ratio that is not a number, 0/0, sees nothing), and why it is
    /// under 1, the deepest reason first: below the model's accuracy, the effect is rounding
    /// whatever the noise.
    fn limit(&self) -> (f64, Blind) {
        let ratios = [(self.solver, Blind::Solver), (self.combination, Blind::Combination), (self.noise, Blind::Noise)]
            .map(|(v, blind)| (if v.is_nan() { 0.0 } else { v }, blind));
        let visibility = ratios.iter().map(|r| r.0).fold(f64::INFINITY, f64::min);
        let why = ratios.iter().find(|r| r.0 < 1.0).map_or(Blind::Noise, |r| r.1);
        (visibility, why)
    }

    fn visibility(&self) -> f64 {
        self.limit().0
    }
}

/// The visibility of each parameter of `columns` of the evaluation when they are fitted
/// together, with the noise `sigma` of each datum, the plausible changes `delta` and the
/// scene's tolerances (rtol, atol).
fn sights(e: &Evaluation, sigma: &[f64], delta: &[f64], tolerances: (f64, f64), columns: &[usize]) -> Vec<Sight> {
    let (rtol, atol) = tolerances;
    let (n, k) = (sigma.len(), columns.len());
    // The weighted columns scaled by their δ, B = QR: distances between B's columns are those
    // between R's, so each parameter's part that the others do not reproduce is the last
    // diagonal entry of the QR of R with its column last (k × k, k ≤ 14).
    let b = DMatrix::from_fn(n, k, |i, c| e.jacobian[(i, columns[c])] * delta[columns[c]] / sigma[i]);
    let r = if n >= k { Some(b.clone().qr().r()) } else { None };
    (0..k)
        .map(|c| {
            let j = columns[c];
            let solver = (0..n)
                .map(|i| e.jacobian[(i, j)].abs() * delta[j] / (ACCURACY_FACTOR * (rtol * e.values[i].abs() + atol)))
                .fold(0.0, f64::max);
            let noise = r.as_ref().map_or(0.0, |r| {
                let order: Vec<usize> = (0..k).filter(|&o| o != c).chain([c]).collect();
                DMatrix::from_fn(k, k, |p, q| r[(p, order[q])]).qr().r()[(k - 1, k - 1)].abs()
            });
            Sight { noise, solver, combination: noise / b.column(c).norm() / (ACCURACY_FACTOR * rtol) }
        })
        .collect()
}

/// The visibility of the parameter in column `j` when fitted with the columns `others`.
fn sight(e: &Evaluation, sigma: &[f64], delta: &[f64], tolerances: (f64, f64), j: usize, others: &[usize]) -> Sight {
    let columns: Vec<usize> = others.iter().copied().filter(|&c| c != j).chain([j]).collect();
    sights(e, sigma, delta, tolerances, &columns)[columns.len() - 1]
}

/// What [`minimise`] ends with.
struct Minimum {
    theta: Vec<f64>,
    converged: bool,
    iterations: usize,
    /// Each parameter's bound, where it is held there.
    active: Vec<Option<Side>>,
}

/// The parameters held on a bound: at it, with the gradient g = Jᵀr (the descent direction
/// of ½‖r‖²'s decrease) pointing out of the range.
fn held(theta: &[f64], g: &DVector<f64>, lo: &[f64], hi: &[f64]) -> Vec<Option<Side>> {
    (0..theta.len())
        .map(|j| {
            if theta[j] <= lo[j] && g[j] < 0.0 {
                Some(Side::Lower)
            } else if theta[j] >= hi[j] && g[j] > 0.0 {
                Some(Side::Upper)
            } else {
                None
            }
        })
        .collect()
}
/// Projected Levenberg–Marquardt on ½‖r(θ)‖² within [lo, hi]. `eval` gives the weighted
/// residuals y − m and Jacobian ∂m/∂θ at θ, or `None` where the model cannot be run (the
/// step there is rejected); `first` is its value at `theta`.
fn minimise(
    mut theta: Vec<f64>,
    first: (DVector<f64>, DMatrix<f64>),
    lo: &[f64],
    hi: &[f64],
    options: &FitOptions,
    mut eval: impl FnMut(&[f64]) -> Option<(DVector<f64>, DMatrix<f64>)>,
) -> Minimum {
    let m = theta.len();
    let (mut r, mut jac) = first;
    let mut cost = 0.5 * r.norm_squared();
    let (mut lambda, mut nu) = (1e-3, 2.0);
    let mut converged = false;
    let mut iterations = 0;
    while iterations < options.max_iterations && !converged {
        iterations += 1;
        let a = jac.transpose() * &jac;
        let g = jac.transpose() * &r;
        // Marquardt's scaling; a column that does not move the model gets a unit scale.
        let top = a.diagonal().max().max(f64::MIN_POSITIVE);
        let d: Vec<f64> = (0..m).map(|j| a[(j, j)].max(1e-12 * top)).collect();
        let active = held(&theta, &g, lo, hi);
        let free: Vec<usize> = (0..m).filter(|&j| active[j].is_none()).collect();
        if free.is_empty() {
            converged = true;
            break;
        }
        let mut system = DMatrix::from_fn(free.len(), free.len(), |p, q| a[(free[p], free[q])]);
        for (p, &j) in free.iter().enumerate() {
            system[(p, p)] += lambda * d[j];
        }
        let rhs = DVector::from_fn(free.len(), |p, _| g[free[p]]);
        let Some(step) = system.cholesky().map(|c| c.solve(&rhs)) else {
            (lambda, nu) = (lambda * nu, nu * 2.0);
            continue;
        };
        let mut trial = theta.clone();
        for (p, &j) in free.iter().enumerate() {
            trial[j] = (theta[j] + step[p]).clamp(lo[j], hi[j]);
        }
        let delta = DVector::from_fn(m, |j, _| trial[j] - theta[j]);
        let small = (0..m).all(|j| delta[j].abs() <= options.tolerance * theta[j].abs().max(1.0));
        if small {
            converged = true;
            break;
        }
        // The decrease the linearised model predicts for the clipped step.
        let predicted = g.dot(&delta) - 0.5 * delta.dot(&(&a * &delta));
        let accepted = eval(&trial).and_then(|(r2, j2)| {
            let cost2 = 0.5 * r2.norm_squared();
            (cost2.is_finite() && cost2 < cost).then_some((r2, j2, cost2))
        });
        match accepted {
            Some((r2, j2, cost2)) => {
                let rho = (cost - cost2) / predicted.max(f64::MIN_POSITIVE);
                converged = cost - cost2 <= options.tolerance * options.tolerance * cost;
                (theta, r, jac, cost) = (trial, r2, j2, cost2);
                lambda *= (1.0 - (2.0 * rho - 1.0).powi(3)).max(1.0 / 3.0);
                nu = 2.0;
            }
            None => (lambda, nu) = (lambda * nu, nu * 2.0),
        }
        if lambda > 1e20 {
            // No step, however short, lowers the cost: a minimum at the model's accuracy.
            converged = true;
        }
    }
    let g = jac.transpose() * &r;
    let active = held(&theta, &g, lo, hi);
    Minimum { theta, converged, iterations, active }
}

/// The scene of `problem` with its free parameters at `theta`.
fn scene_at(problem: &FitProblem, theta: &[f64]) -> Scene {
    let mut scene = problem.scene.clone();
    for (p, &v) in problem.free.iter().zip(theta) {
        p.set(&mut scene.physics, v);
    }
    scene
}

/// The model at the observations `obs` (values `y`) with the free parameters at `theta`: one
/// run with sensitivities, on the data's times converted with these parameters, stopped by
/// `interrupt`.
fn evaluate(
    problem: &FitProblem,
    obs: &[Observation],
    y: &DVector<f64>,
    theta: &[f64],
    interrupt: Option<&AtomicBool>,
) -> Result<Evaluation, Error> {
    let scene = scene_at(problem, theta);
    let (tau, dtau) = data_times(&scene, obs, &problem.free);
    let prepared = Prepared::new(&model_scene(&scene, &tau, 0))?;
    let context = Context { observer: &mut (), interrupt };
    let (solution, failure, sens) = sensitivity::integrate(&prepared, &problem.free, context);
    let sens = match (failure, sens) {
        (Some(f), _) => return Err(f.into()),
        (None, sens) => sens.ok_or_else(|| SceneError::not_computable("the sensitivities".into(), "the scene"))?,
    };
    let (values, jacobian) = model_at(&prepared, &solution, &sens, obs, &tau, &dtau).ok_or_else(|| {
        Error::Scene(SceneError::not_computable("the model at the data's times".into(), "time.end and the data's tau"))
    })?;
    Ok(Evaluation { residuals: y - &values, values, jacobian })
}

/// Fits the free parameters of `problem` to its data; see the [module](self) for the method.
/// Once `interrupt` is set (from any thread, e.g. on Ctrl-C) the model run under way stops
/// within one right-hand side, and the fit with [`FitError::Interrupted`].
pub fn fit(problem: &FitProblem, options: &FitOptions, interrupt: Option<&AtomicBool>) -> Result<FitResult, FitError> {
    let free = &problem.free;
    if free.is_empty() {
        return Err(FitError::Free("none given".into()));
    }
    if let Some(p) = repeated(free) {
        return Err(FitError::Free(format!("{p} is given twice")));
    }
    // With [grains] the three ratios are derived from the grains on every run, so a fitted
    // ratio would never reach the model.
    if let Some(p) = free.iter().find(|p| problem.scene.physics.grains.is_some() && p.field().from_grains.is_some()) {
        return Err(FitError::Free(format!(
            "{p} follows from the scene's [grains]: fit it in a scene that gives the ratios instead"
        )));
    }
    if let Some(p) = free.iter().find(|&&p| !fittable().any(|q| q == p)) {
        return Err(FitError::Free(format!(
            "{p} moves the grains, not their sorting: no profile or centroid depends on it"
        )));
    }
    if let Some(p) = free.iter().find(|p| p.of_grains() && problem.scene.physics.grains.is_none()) {
        return Err(FitError::Free(format!("{p} is a field of [grains], which the scene does not give")));
    }
    problem.scene.validate().map_err(Error::Scene)?;
    check_data(&problem.data, &problem.scene)?;
    let obs = observations(&problem.data);
    let (n, m) = (obs.len(), free.len());
    if n <= m {
        return Err(FitError::Free(format!("{m} free parameters need more than the {n} data values given")));
    }
    let y = DVector::from_iterator(n, obs.iter().map(|o| o.value));
    let interrupted = || interrupt.is_some_and(|f| f.load(Ordering::Relaxed));
    let run = |theta: &[f64]| match evaluate(problem, &obs, &y, theta, interrupt) {
        _ if interrupted() => Err(FitError::Interrupted),
        e => e.map_err(FitError::from),
    };
    let (lo, hi): (Vec<f64>, Vec<f64>) = free.iter().map(|&p| bounds(p)).unzip();
    let start: Vec<f64> = free.iter().map(|p| p.value(&problem.scene.physics)).collect();
    let deltas =
        |theta: &[f64]| -> Vec<f64> { free.iter().zip(theta).map(|(&p, &v)| plausible_change(p, v)).collect() };
    let tolerances = (problem.scene.solver.rtol, problem.scene.solver.atol);
    // Each data set without sigma has one unknown σ, estimated between rounds.
    let mut set_sigma = vec![1.0; problem.data.len()];
    let estimated: Vec<bool> = problem.data.iter().map(|d| !d.has_sigma()).collect();
    let sigmas = |set_sigma: &[f64]| -> Vec<f64> { obs.iter().map(|o| o.sigma.unwrap_or(set_sigma[o.set])).collect() };
    let mut theta = start.clone();
    let (mut iterations, mut evaluations, mut converged) = (0, 1, true);
    let mut current = run(&theta)?;
    // A parameter below the model's accuracy at the start is held there from the first
    // iteration: its steps would follow rounding errors. The others are judged at the estimate.
    let mut blind: Vec<Option<Sight>> = (0..m)
        .map(|j| {
            let s = sight(&current, &sigmas(&set_sigma), &deltas(&theta), tolerances, j, &[]);
            (s.solver < 1.0).then_some(s)
        })
        .collect();
    let mut on_bound = vec![None; m];
    let mut retried = vec![false; m];
    loop {
        let active: Vec<usize> = (0..m).filter(|&j| blind[j].is_none()).collect();
        for _round in 0..4 {
            let sigma = sigmas(&set_sigma);
            let base = theta.clone();
            let full = |t: &[f64]| {
                let mut th = base.clone();
                for (&j, &v) in active.iter().zip(t) {
                    th[j] = v;
                }
                th
            };
            let sub = |v: &[f64]| -> Vec<f64> { active.iter().map(|&j| v[j]).collect() };
            // The lowest-cost run of this round, which is the estimate's: taken without running
            // it again. (Only an estimate that is not, the start of the round, keeps `current`.)
            let mut best: Option<(f64, Vec<f64>, Evaluation)> = None;
            // With every parameter blind, only the noise is estimated, at the start.
            if !active.is_empty() {
                let first = current.weighted(&sigma, &active);
                let min = minimise(sub(&theta), first, &sub(&lo), &sub(&hi), options, |t| {
                    evaluations += 1;
                    let th = full(t);
                    let e = run(&th).ok()?;
                    let w = e.weighted(&sigma, &active);
                    let cost = w.0.norm_squared();
                    if best.as_ref().is_none_or(|b| cost < b.0) {
                        best = Some((cost, th, e));
                    }
                    Some(w)
                });
                if interrupted() {
                    return Err(FitError::Interrupted);
                }
                iterations += min.iterations;
                converged = min.converged;
                for (&j, &side) in active.iter().zip(&min.active) {
                    on_bound[j] = side;
                }
                let estimate = full(&min.theta);
                if let Some((_, t, e)) = best.filter(|b| b.1 == estimate) {
                    (theta, current) = (t, e);
                } else if estimate != theta {
                    evaluations += 1;
                    current = run(&estimate)?;
                    theta = estimate;
                }
            }
            // The noise of each data set without sigma, from its share of the degrees of freedom.
            let mut changed = false;
            for (s, sigma_s) in set_sigma.iter_mut().enumerate() {
                if !estimated[s] {
                    continue;
                }
                let idx: Vec<usize> = (0..n).filter(|&i| obs[i].set == s).collect();
                let ss: f64 = idx.iter().map(|&i| current.residuals[i].powi(2)).sum();
                let dof = idx.len() as f64 * (n - active.len()) as f64 / n as f64;
                let new = (ss / dof).sqrt().max(SIGMA_RANGE[0]);
                changed |= (new / *sigma_s - 1.0).abs() > 1e-3;
                *sigma_s = new;
            }
            // One unknown σ for all the data scales every weight alike and leaves the optimum where it is.
            if !changed || (problem.data.len() == 1 && estimated[0]) {
                break;
            }
        }
        // At the estimate, the least visible fitted parameter under 1 goes back to its start,
        // and the others are fitted again.
        let (sigma, delta) = (sigmas(&set_sigma), deltas(&theta));
        let worst = active
            .iter()
            .copied()
            .zip(sights(&current, &sigma, &delta, tolerances, &active))
            .filter(|(_, s)| s.visibility() < 1.0)
            .min_by(|a, b| a.1.visibility().total_cmp(&b.1.visibility()));
        let Some((j, s)) = worst else {
            // A parameter that lost sight at an estimate the iterations wandered to (a plateau
            // where the data see it no more, say) and sees again from here, with the others
            // fitted at its start, is fitted again from here: once.
            let again = (0..m).find(|&j| {
                let mut with = active.clone();
                with.push(j);
                blind[j].is_some()
                    && !retried[j]
                    && sight(&current, &sigma, &delta, tolerances, j, &with).visibility() >= 1.0
            });
            match again {
                Some(j) => {
                    (retried[j], blind[j]) = (true, None);
                    continue;
                }
                None => break,
            }
        };
        blind[j] = Some(s);
        on_bound[j] = None;
        theta[j] = start[j];
        evaluations += 1;
        current = match run(&theta) {
            Ok(e) => e,
            // The others' estimates with this one's start may not run: all from the start, then.
            Err(_) => {
                theta.clone_from(&start);
                evaluations += 1;
                run(&theta)?
            }
        };
    }
    let sigma = sigmas(&set_sigma);
    let active: Vec<usize> = (0..m).filter(|&j| blind[j].is_none()).collect();
    let (r, jw) = current.weighted(&sigma, &active);
    let covariance = (jw.transpose() * &jw).cholesky().map(|c| c.inverse());
    // The column of each parameter in the covariance, if it has one.
    let slot = |j: usize| active.iter().position(|&a| a == j).filter(|_| covariance.is_some());
    let std_errors: Vec<Option<f64>> = (0..m)
        .map(|j| slot(j).and_then(|a| covariance.as_ref().map(|c| c[(a, a)].sqrt())).filter(|s| s.is_finite()))
        .collect();
    let correlation: Vec<Vec<Option<f64>>> = (0..m)
        .map(|a| {
            (0..m)
                .map(|b| {
                    let (c, sa, sb) = (covariance.as_ref()?, slot(a)?, slot(b)?);
                    Some(c[(sa, sb)] / (c[(sa, sa)] * c[(sb, sb)]).sqrt()).filter(|v| v.is_finite())
                })
                .collect()
        })
        .collect();
    let mut warnings = Vec::new();
    for a in 0..m {
        for b in a + 1..m {
            if let Some(r) = correlation[a][b].filter(|r| r.abs() > 0.99) {
                warnings.push(FitWarning::Correlated { a: free[a], b: free[b], correlation: r });
            }
        }
    }
    let delta = deltas(&theta);
    let seen = sights(&current, &sigma, &delta, tolerances, &active);
    let params = (0..m)
        .map(|j| {
            if let Some(side) = on_bound[j] {
                let bound = if side == Side::Lower { lo[j] } else { hi[j] };
                warnings.push(FitWarning::OnBound { param: free[j], bound, side });
            }
            let identifiable = blind[j].is_none() && std_errors[j].is_some();
            let sight = match (blind[j], active.iter().position(|&a| a == j)) {
                (Some(s), _) => s,
                (None, Some(a)) => seen[a],
                (None, None) => unreachable!("a parameter is active or blind"),
            };
            let (visibility, why) = sight.limit();
            if !identifiable {
                let change = delta[j];
                let blind = if blind[j].is_some() { why } else { Blind::Combination };
                warnings.push(FitWarning::NotIdentifiable {
                    param: free[j],
                    start: start[j],
                    visibility,
                    change,
                    blind,
                });
            }
            let ci95 = match std_errors[j] {
                Some(s) if identifiable => [theta[j] - 1.96 * s, theta[j] + 1.96 * s],
                _ => [f64::NEG_INFINITY, f64::INFINITY],
            };
            Estimate {
                param: free[j],
                start: start[j],
                estimate: theta[j],
                std_error: std_errors[j].filter(|_| identifiable),
                ci95,
                on_bound: on_bound[j],
                identifiable,
                visibility,
            }
        })
        .collect::<Vec<Estimate>>();
    let noise = problem
        .data
        .iter()
        .enumerate()
        .map(|(s, d)| {
            if estimated[s] {
                warnings.push(FitWarning::NoiseEstimated { data: d.name.clone(), sigma: set_sigma[s] });
            }
            Noise { data: d.name.clone(), estimated: estimated[s], sigma: estimated[s].then_some(set_sigma[s]) }
        })
        .collect();
    let status = if !converged {
        warnings.push(FitWarning::NotConverged { iterations });
        FitStatus::NotConverged
    } else if params.iter().any(|e| !e.identifiable) {
        FitStatus::NotIdentifiable
    } else {
        FitStatus::Converged
    };
    if problem.scene.grid.spacing == CellSpacing::Clustered {
        warnings.push(FitWarning::ClusteredGrid);
    }
    let scene = scene_at(problem, &theta);
    let (tau, _) = data_times(&scene, &obs, free);
    let model = simulate(&model_scene(&scene, &tau, drawn_outputs(&scene, &tau)))?;
    let mut fitted = vec![Vec::new(); problem.data.len()];
    for (i, o) in obs.iter().enumerate() {
        fitted[o.set].push(current.values[i]);
    }
    Ok(FitResult {
        params,
        correlation,
        residual_rms: (current.residuals.norm_squared() / n as f64).sqrt(),
        chi2_reduced: r.norm_squared() / (n - active.len()) as f64,
        status,
        iterations,
        evaluations,
        data_points: n,
        noise,
        warnings,
        scene,
        model,
        fitted,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The grains of docs/model.md §10's check, 30 cells at 25°, tight tolerances.
    fn grains_scene() -> Scene {
        let mut s = Scene::default();
        s.physics.grains = Some(crate::model::tests::check_grains());
        s.grid.cells = 30;
        s.time.end = Some(3000.0);
        s.solver.rtol = 1e-10;
        s.solver.atol = 1e-13;
        s
    }

    /// Profile and centroid data at 2, 5, 10 and 20 s (τ ≈ 84 … 845 at the scene's grains).
    fn seconds_data(unit: TimeUnit, scale: f64) -> Vec<DataSet> {
        let times = [2.0, 5.0, 10.0, 20.0].map(|t: f64| t / scale);
        let profiles = times
            .iter()
            .flat_map(|&time| {
                [0.2, 0.5, 0.85].map(|z| ProfilePoint { time, z, c_a: 0.25, c_b: Some(0.25), sigma: Some(0.01) })
            })
            .collect();
        let centroids =
            times.iter().map(|&time| CentroidPoint { time, z_a: 0.6, z_b: 0.4, sigma: Some(0.002) }).collect();
        vec![
            DataSet { name: "p".into(), time_unit: unit, measurements: Measurements::Profiles(profiles) },
            DataSet { name: "c".into(), time_unit: unit, measurements: Measurements::Centroids(centroids) },
        ]
    }

    /// Data in seconds with free diameters: the Jacobian, with the data's moving times, is the
    /// central difference of whole runs, whose data times are converted at each θ. The same data
    /// in τ, fixed at the start's conversion (what the fit did before it converted at every
    /// evaluation), have a Jacobian that misses ṁ·∂τ/∂θ by far more than that agreement.
    #[test]
    fn the_jacobian_of_data_in_seconds_is_the_central_difference_of_whole_runs() {
        let scene = grains_scene();
        let free = vec![Parameter::DiameterA, Parameter::DiameterB, Parameter::Alpha];
        let problem = FitProblem { scene: scene.clone(), data: seconds_data(TimeUnit::Seconds, 1.0), free };
        check_data(&problem.data, &problem.scene).unwrap();
        let obs = observations(&problem.data);
        let y = DVector::from_iterator(obs.len(), obs.iter().map(|o| o.value));
        let theta: Vec<f64> = problem.free.iter().map(|p| p.value(&scene.physics)).collect();
        let e = evaluate(&problem, &obs, &y, &theta, None).unwrap();
        let mut worst: f64 = 0.0;
        for j in 0..theta.len() {
            let h = 1e-5 * theta[j];
            let at = |d: f64| {
                let mut t = theta.clone();
                t[j] += d;
                evaluate(&problem, &obs, &y, &t, None).unwrap().values
            };
            let fd = (at(h) - at(-h)) / (2.0 * h);
            let column = e.jacobian.column(j);
            let scale = column.amax();
            assert!(scale > 0.0);
            worst = worst.max((column - &fd).amax() / scale);
        }
        eprintln!("Jacobian against central differences: largest difference {worst:.2e} of a column's largest entry");
        assert!(worst < 1e-5, "Jacobian against central differences: {worst:e}");
        // In τ at the start's conversion, the times stand still.
        let scale = scene.physics.grains.unwrap().time_scale();
        let fixed = FitProblem { data: seconds_data(TimeUnit::Tau, scale), ..problem.clone() };
        let e_fixed = evaluate(&fixed, &observations(&fixed.data), &y, &theta, None).unwrap();
        assert_eq!(e_fixed.values, e.values, "the same model values at the start");
        let missing =
            (0..2).map(|j| (e.jacobian.column(j) - e_fixed.jacobian.column(j)).amax() / e.jacobian.column(j).amax());
        for (j, m) in missing.enumerate() {
            eprintln!("column {j}: the moving times' term is {m:.2e} of its largest entry");
            assert!(m > 1e-2, "the moving times' share of column {j}: {m:e}");
        }
        // α does not move the time scale: its column is the same.
        assert_eq!(e.jacobian.column(2), e_fixed.jacobian.column(2));
    }

    #[test]
    fn bracket_is_linear_between_centres_and_flat_beyond() {
        let c = [0.1, 0.3, 0.5];
        assert_eq!(bracket(&c, 0.0), (0, 0, 0.0));
        assert_eq!(bracket(&c, 0.6), (2, 2, 0.0));
        let (lo, hi, w) = bracket(&c, 0.35);
        assert_eq!((lo, hi), (1, 2));
        assert!((w - 0.25).abs() < 1e-12);
        assert_eq!(bracket(&c, 0.3), (1, 2, 0.0));
    }

    /// The minimiser on y = a·exp(b·t), against the solution of the same problem found by a
    /// dense scan, and with b's range cut below the optimum, where it must stop on the bound.
    #[test]
    fn minimise_finds_the_least_squares_optimum_and_stops_on_a_bound() {
        let t: Vec<f64> = (0..20).map(|k| k as f64 * 0.1).collect();
        // Data with a deterministic wobble, so the optimum is not the generating point.
        let y: Vec<f64> =
            t.iter().enumerate().map(|(k, &t)| 2.0 * (-1.3 * t).exp() + 0.01 * (k as f64).sin()).collect();
        let eval = |th: &[f64]| {
            let r = DVector::from_iterator(t.len(), t.iter().zip(&y).map(|(&t, &y)| y - th[0] * (th[1] * t).exp()));
            let j = DMatrix::from_fn(t.len(), 2, |i, k| {
                let e = (th[1] * t[i]).exp();
                if k == 0 {
                    e
                } else {
                    th[0] * t[i] * e
                }
            });
            Some((r, j))
        };
        let cost = |th: &[f64]| eval(th).map(|(r, _)| r.norm_squared()).unwrap_or(f64::INFINITY);
        let options = FitOptions { max_iterations: 100, tolerance: 1e-10 };
        let start = vec![1.0, -0.5];
        let inf = f64::INFINITY;
        let min = minimise(start.clone(), eval(&start).unwrap(), &[-inf, -inf], &[inf, inf], &options, eval);
        assert!(min.converged);
        assert_eq!(min.active, [None, None]);
        // The gradient vanishes: no small move lowers the cost.
        for (da, db) in [(1e-5, 0.0), (-1e-5, 0.0), (0.0, 1e-5), (0.0, -1e-5)] {
            assert!(cost(&[min.theta[0] + da, min.theta[1] + db]) > cost(&min.theta));
        }
        assert!((min.theta[0] - 2.0).abs() < 0.02 && (min.theta[1] + 1.3).abs() < 0.02, "{:?}", min.theta);

        // b ≥ −1: the optimum lies on the bound, and a is the best a there.
        let bounded = minimise(start.clone(), eval(&start).unwrap(), &[-inf, -1.0], &[inf, inf], &options, eval);
        assert_eq!(bounded.theta[1], -1.0);
        assert_eq!(bounded.active, [None, Some(Side::Lower)]);
        // With b fixed, a is linear: a = Σ y e / Σ e².
        let e: Vec<f64> = t.iter().map(|&t| (-t).exp()).collect();
        let a = y.iter().zip(&e).map(|(y, e)| y * e).sum::<f64>() / e.iter().map(|e| e * e).sum::<f64>();
        assert!((bounded.theta[0] - a).abs() < 1e-8, "{} against {a}", bounded.theta[0]);
    }

    #[test]
    fn bounds_keep_excluded_ends_out() {
        let (lo, hi) = bounds(Parameter::Restitution);
        assert!(lo > 0.0 && hi < 1.0 && hi > 0.999);
        let (lo, hi) = bounds(Parameter::Alpha);
        assert!(lo > 0.0 && hi == f64::INFINITY);
        assert_eq!(bounds(Parameter::MaxConcentration).1, 0.7405);
    }

    /// A fit keeps every parameter in the range scene validation allows, the grains' and the
    /// slip velocity's too.
    #[test]
    fn bounds_are_the_ranges_validation_allows() {
        for p in [Parameter::DiameterA, Parameter::DensityB, Parameter::Depth] {
            assert_eq!(bounds(p), (1e-50, 1e50), "{p}");
        }
        assert_eq!(bounds(Parameter::SlipVelocity), (-1e6, 1e6));
        assert_eq!(bounds(Parameter::MeanX), (1e-6 - 0.5, 0.5 - 1e-6));
    }

    #[test]
    fn data_outside_the_scene_is_refused_by_row_and_column() {
        let mut scene = Scene::default();
        scene.time.end = Some(6000.0);
        let point = ProfilePoint { time: 10.0, z: 0.5, c_a: 0.2, c_b: None, sigma: None };
        let set = |points: Vec<ProfilePoint>| DataSet {
            name: "d.csv".into(),
            time_unit: TimeUnit::Tau,
            measurements: Measurements::Profiles(points),
        };
        set(vec![point]).check(&scene).unwrap();
        let e = set(vec![point, ProfilePoint { z: 1.5, ..point }]).check(&scene).unwrap_err();
        assert_eq!((e.row, e.column), (1, "z"));
        assert!(e.to_string().starts_with("d.csv, row 1, column `z`: height 1.5 is outside the domain"), "{e}");
        let e = set(vec![ProfilePoint { time: 1e9, ..point }]).check(&scene).unwrap_err();
        assert!(e.message.contains("after the scene's horizon"), "{e}");
        let e = set(vec![ProfilePoint { c_a: f64::NAN, ..point }]).check(&scene).unwrap_err();
        assert_eq!(e.column, "c_a");
        let e = set(vec![point, ProfilePoint { sigma: Some(0.1), ..point }]).check(&scene).unwrap_err();
        assert_eq!((e.row, e.column), (1, "sigma"));
    }
}
