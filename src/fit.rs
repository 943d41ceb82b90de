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
//! Standard errors are the linearised ones, the square roots of the diagonal of
//! (JᵀWJ)⁻¹ at the estimate, and the 95 % intervals are estimate ± 1.96 standard errors
//! (normal theory). Without a `sigma` column, a data set's noise is estimated from its
//! residuals as √(SS/(n − p·n/N)) (its share of the degrees of freedom) and the fit is
//! repeated with these weights until they settle; the result says so ([`Noise::estimated`]),
//! and χ²_reduced is then 1 by construction.
//!
//! Times are τ. A data file may give them in seconds (`t`) when the scene gives `[grains]`: the
//! reader (`output::read_data`) divides them by the time scale √(r_AB/g).

use crate::model::concentrations;
use crate::scene::{Scene, SceneError};
use crate::sensitivity::{sensitivity, Parameter, Sensitivities};
use crate::{simulate, CellSpacing, Error, ProfileOutput, Solution};
use nalgebra::{DMatrix, DVector};
use num_dual::Dual64;
use serde::Serialize;
use std::fmt;
use std::ops::Bound;

/// One measured point of a concentration profile (a row of `tau,z,c_a[,c_b][,sigma]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ProfilePoint {
    /// τ.
    pub tau: f64,
    /// Height z = y/h, inside the scene's domain.
    pub z: f64,
    /// c_A.
    pub c_a: f64,
    /// c_B, if measured.
    pub c_b: Option<f64>,
    /// Standard deviation of the noise of c_A (and c_B), if known.
    pub sigma: Option<f64>,
}

/// One measured point of a centroid history (a row of `tau,z_a,z_b[,sigma]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CentroidPoint {
    /// τ.
    pub tau: f64,
    /// z_A.
    pub z_a: f64,
    /// z_B.
    pub z_b: f64,
    /// Standard deviation of the noise of z_A and z_B, if known.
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

/// One set of measurements, e.g. one data file.
#[derive(Debug, Clone, PartialEq)]
pub struct DataSet {
    /// Its name in messages and results: the file's path for a file.
    pub name: String,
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
    /// Checks every value against the scene: finite numbers, times in [0, `time.end`],
    /// heights (and centroids) in the domain, positive `sigma`, and an optional column either
    /// in every row or in none. The first problem is returned.
    pub fn check(&self, scene: &Scene) -> Result<(), DataError> {
        let [zb, zt] = scene.domain();
        let horizon = scene.horizon();
        let fail = |row: usize, column: &'static str, message: String| {
            Err(DataError { name: self.name.clone(), row, column, message })
        };
        let finite = |row, column, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                fail(row, column, format!("{v} is not a finite number"))
            }
        };
        let time = |row, v: f64| {
            finite(row, "tau", v)?;
            if v < 0.0 {
                return fail(row, "tau", format!("τ = {v} is negative"));
            }
            if v > horizon {
                return fail(row, "tau", format!("τ = {v} is after the scene's horizon time.end = {horizon}"));
            }
            Ok(())
        };
        let height = |row, column, v: f64| {
            finite(row, column, v)?;
            if !(zb..=zt).contains(&v) {
                return fail(row, column, format!("height {v} is outside the domain [{zb}, {zt}]"));
            }
            Ok(())
        };
        let sigma = |row, v: Option<f64>| match v {
            Some(s) if !(s.is_finite() && s > 0.0) => {
                fail(row, "sigma", format!("{s} is not a positive finite number"))
            }
            _ => Ok(()),
        };
        // An optional column is in every row or none.
        let all_or_none = |present: &[bool], column: &'static str| match present.iter().position(|&p| p != present[0]) {
            Some(row) => fail(row, column, "empty where other rows have a value".into()),
            None => Ok(()),
        };
        match &self.measurements {
            Measurements::Profiles(points) => {
                if points.is_empty() {
                    return fail(0, "tau", "no data rows".into());
                }
                for (row, p) in points.iter().enumerate() {
                    time(row, p.tau)?;
                    height(row, "z", p.z)?;
                    finite(row, "c_a", p.c_a)?;
                    if let Some(c) = p.c_b {
                        finite(row, "c_b", c)?;
                    }
                    sigma(row, p.sigma)?;
                }
                all_or_none(&points.iter().map(|p| p.c_b.is_some()).collect::<Vec<_>>(), "c_b")?;
                all_or_none(&points.iter().map(|p| p.sigma.is_some()).collect::<Vec<_>>(), "sigma")
            }
            Measurements::Centroids(points) => {
                if points.is_empty() {
                    return fail(0, "tau", "no data rows".into());
                }
                for (row, p) in points.iter().enumerate() {
                    time(row, p.tau)?;
                    height(row, "z_a", p.z_a)?;
                    height(row, "z_b", p.z_b)?;
                    sigma(row, p.sigma)?;
                }
                all_or_none(&points.iter().map(|p| p.sigma.is_some()).collect::<Vec<_>>(), "sigma")
            }
        }
    }

    /// Whether the data set gives its noise.
    fn has_sigma(&self) -> bool {
        match &self.measurements {
            Measurements::Profiles(p) => p.first().is_some_and(|p| p.sigma.is_some()),
            Measurements::Centroids(p) => p.first().is_some_and(|p| p.sigma.is_some()),
        }
    }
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
    /// The estimate.
    pub estimate: f64,
    /// Its linearised standard error; `None` when the parameters are not identifiable from
    /// the data (a singular JᵀWJ).
    pub std_error: Option<f64>,
    /// estimate ± 1.96 standard errors.
    pub ci95: Option<[f64; 2]>,
    /// The bound the estimate lies against, with the cost still falling outwards.
    pub on_bound: Option<Side>,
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
    /// JᵀWJ is singular: some combination of the parameters does not change the model at
    /// the data. No standard errors.
    NotIdentifiable,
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
            FitWarning::NotIdentifiable => {
                write!(f, "the parameters are not identifiable from these data (JᵀWJ is singular): no standard errors")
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
    /// Correlations of the estimates, in the same order; `None` without standard errors.
    pub correlation: Option<Vec<Vec<f64>>>,
    /// Root mean square of the residuals y − m, in the data's own units.
    pub residual_rms: f64,
    /// χ²/(N − p) with the weights 1/σ²: about 1 when the model fits to the noise.
    pub chi2_reduced: f64,
    /// Whether the iterations converged.
    pub converged: bool,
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
    tau: f64,
    quantity: Quantity,
    value: f64,
    /// Given σ, or `None` for the data set's estimated noise.
    sigma: Option<f64>,
}

/// The data values of all data sets, in order.
fn observations(data: &[DataSet]) -> Vec<Observation> {
    let mut out = Vec::new();
    for (set, d) in data.iter().enumerate() {
        match &d.measurements {
            Measurements::Profiles(points) => {
                for p in points {
                    let obs = |quantity, value| Observation { set, tau: p.tau, quantity, value, sigma: p.sigma };
                    out.push(obs(Quantity::Ca(p.z), p.c_a));
                    if let Some(c_b) = p.c_b {
                        out.push(obs(Quantity::Cb(p.z), c_b));
                    }
                }
            }
            Measurements::Centroids(points) => {
                for p in points {
                    let obs = |quantity, value| Observation { set, tau: p.tau, quantity, value, sigma: p.sigma };
                    out.push(obs(Quantity::Za, p.z_a));
                    out.push(obs(Quantity::Zb, p.z_b));
                }
            }
        }
    }
    out
}

/// The scene the model runs: the data's times as outputs, no early stop, every profile kept.
fn model_scene(scene: &Scene, obs: &[Observation], extra_outputs: usize) -> Scene {
    let mut s = scene.clone();
    let last = obs.iter().map(|o| o.tau).fold(0.0, f64::max);
    if last > 0.0 {
        s.time.end = Some(last);
    }
    let end = s.horizon();
    let mut times: Vec<f64> = obs.iter().map(|o| o.tau).filter(|&t| t > 0.0 && t < end).collect();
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

/// The model values m_i and ∂m_i/∂θ_j at the observations, from a run with sensitivities.
fn model_at(sens: &Sensitivities, obs: &[Observation]) -> Option<(DVector<f64>, DMatrix<f64>)> {
    let sol = &sens.solution;
    let physics = &sol.scene.physics;
    let m = sens.params.len();
    let z = sol.z.as_slice()?;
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
    let mut values = DVector::zeros(obs.len());
    let mut jac = DMatrix::zeros(obs.len(), m);
    for (i, o) in obs.iter().enumerate() {
        let ks = row_at(sens_times, o.tau)?;
        let k = row_at(sol_times, o.tau)?;
        match o.quantity {
            Quantity::Ca(height) | Quantity::Cb(height) => {
                let (lo, hi, w) = bracket(z, height);
                let a = matches!(o.quantity, Quantity::Ca(_));
                for j in 0..m {
                    let (conc, ratio) = &seeded[j];
                    let cell = |c: usize| {
                        let x = Dual64::new(sol.x[[k, c]], sens.dx[j][[ks, c]]);
                        let (ca, cb) = concentrations(x, conc[c], *ratio);
                        if a {
                            ca
                        } else {
                            cb
                        }
                    };
                    let v = cell(lo) * (1.0 - w) + cell(hi) * w;
                    values[i] = v.re;
                    jac[(i, j)] = v.eps;
                }
            }
            Quantity::Za | Quantity::Zb => {
                let c = sol.centroids.get(k)?;
                let (v, d) = if o.quantity == Quantity::Za { (c.z_a, &sens.dz_a) } else { (c.z_b, &sens.dz_b) };
                values[i] = v;
                for j in 0..m {
                    jac[(i, j)] = d[[ks, j]];
                }
            }
        }
    }
    Some((values, jac))
}

/// One evaluation of the model: unweighted residuals y − m and Jacobian ∂m/∂θ.
struct Evaluation {
    residuals: DVector<f64>,
    jacobian: DMatrix<f64>,
}

impl Evaluation {
    /// The weighted residuals (y − m)/σ and Jacobian (∂m/∂θ)/σ.
    fn weighted(&self, sigma: &[f64]) -> (DVector<f64>, DMatrix<f64>) {
        let mut r = self.residuals.clone();
        let mut j = self.jacobian.clone();
        for (i, &s) in sigma.iter().enumerate() {
            r[i] /= s;
            j.row_mut(i).scale_mut(1.0 / s);
        }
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

/// Fits the free parameters of `problem` to its data; see the [module](self) for the method.
pub fn fit(problem: &FitProblem, options: &FitOptions) -> Result<FitResult, FitError> {
    let free = &problem.free;
    if free.is_empty() {
        return Err(FitError::Free("none given".into()));
    }
    if let Some(p) = free.iter().enumerate().find_map(|(k, p)| free[..k].contains(p).then_some(p)) {
        return Err(FitError::Free(format!("{p} is given twice")));
    }
    // With [grains] the three ratios are derived from the grains on every run, so a fitted
    // ratio would never reach the model.
    let derived = [Parameter::SizeRatio, Parameter::MassRatio, Parameter::DepthRatio];
    if let Some(p) = free.iter().find(|p| problem.scene.physics.grains.is_some() && derived.contains(p)) {
        return Err(FitError::Free(format!(
            "{p} follows from the scene's [grains]: fit it in a scene that gives the ratios instead"
        )));
    }
    if free.contains(&Parameter::SlipVelocity) {
        return Err(FitError::Free(
            "slip_velocity moves the grains, not their sorting: no profile or centroid depends on it".into(),
        ));
    }
    if let Some(p) = free.iter().find(|p| p.of_grains() && problem.scene.physics.grains.is_none()) {
        return Err(FitError::Free(format!("{p} is a field of [grains], which the scene does not give")));
    }
    problem.scene.validate().map_err(Error::Scene)?;
    for d in &problem.data {
        d.check(&problem.scene)?;
    }
    let obs = observations(&problem.data);
    let (n, m) = (obs.len(), free.len());
    if n <= m {
        return Err(FitError::Free(format!("{m} free parameters need more than the {n} data values given")));
    }
    let base = model_scene(&problem.scene, &obs, 0);
    let run = |theta: &[f64]| -> Result<Evaluation, Error> {
        let mut scene = base.clone();
        for (p, &v) in free.iter().zip(theta) {
            p.set(&mut scene.physics, v);
        }
        let sens = sensitivity(&scene, free)?;
        let (values, jacobian) = model_at(&sens, &obs).ok_or_else(|| {
            Error::Scene(SceneError::not_computable(
                "the model at the data's times".into(),
                "time.end and the data's tau",
            ))
        })?;
        let y = DVector::from_iterator(n, obs.iter().map(|o| o.value));
        Ok(Evaluation { residuals: y - values, jacobian })
    };
    let (lo, hi): (Vec<f64>, Vec<f64>) = free.iter().map(|&p| bounds(p)).unzip();
    let start: Vec<f64> = free.iter().map(|p| p.value(&problem.scene.physics)).collect();
    // Each data set without sigma has one unknown σ, estimated between rounds.
    let mut set_sigma = vec![1.0; problem.data.len()];
    let estimated: Vec<bool> = problem.data.iter().map(|d| !d.has_sigma()).collect();
    let sigmas = |set_sigma: &[f64]| -> Vec<f64> { obs.iter().map(|o| o.sigma.unwrap_or(set_sigma[o.set])).collect() };
    let mut theta = start.clone();
    let (mut iterations, mut evaluations, mut converged) = (0, 1, false);
    let mut active = vec![None; m];
    let mut current = run(&theta)?;
    for _round in 0..4 {
        let sigma = sigmas(&set_sigma);
        // The lowest-cost run of this round, which is the estimate's: taken without running
        // it again. (Only an estimate that is not, the start of the round, keeps `current`.)
        let mut best: Option<(f64, Vec<f64>, Evaluation)> = None;
        let min = minimise(theta.clone(), current.weighted(&sigma), &lo, &hi, options, |t| {
            evaluations += 1;
            let e = run(t).ok()?;
            let w = e.weighted(&sigma);
            let cost = w.0.norm_squared();
            if best.as_ref().is_none_or(|b| cost < b.0) {
                best = Some((cost, t.to_vec(), e));
            }
            Some(w)
        });
        iterations += min.iterations;
        converged = min.converged;
        active = min.active;
        if let Some((_, t, e)) = best.filter(|b| b.1 == min.theta) {
            (theta, current) = (t, e);
        } else if min.theta != theta {
            evaluations += 1;
            current = run(&min.theta)?;
            theta = min.theta;
        }
        // The noise of each data set without sigma, from its share of the degrees of freedom.
        let mut changed = false;
        for (s, sigma_s) in set_sigma.iter_mut().enumerate() {
            if !estimated[s] {
                continue;
            }
            let idx: Vec<usize> = (0..n).filter(|&i| obs[i].set == s).collect();
            let ss: f64 = idx.iter().map(|&i| current.residuals[i].powi(2)).sum();
            let dof = idx.len() as f64 * (n - m) as f64 / n as f64;
            let new = (ss / dof).sqrt().max(f64::MIN_POSITIVE);
            changed |= (new / *sigma_s - 1.0).abs() > 1e-3;
            *sigma_s = new;
        }
        // One unknown σ for all the data scales every weight alike and leaves the optimum where it is.
        if !changed || (problem.data.len() == 1 && estimated[0]) {
            break;
        }
    }
    let sigma = sigmas(&set_sigma);
    let (r, jac) = current.weighted(&sigma);
    let covariance = (jac.transpose() * &jac).cholesky().map(|c| c.inverse());
    let mut warnings = Vec::new();
    let std_errors: Vec<Option<f64>> =
        (0..m).map(|j| covariance.as_ref().map(|c| c[(j, j)].sqrt()).filter(|s| s.is_finite())).collect();
    let correlation: Option<Vec<Vec<f64>>> = covariance.as_ref().map(|c| {
        (0..m).map(|a| (0..m).map(|b| c[(a, b)] / (c[(a, a)] * c[(b, b)]).sqrt()).collect::<Vec<f64>>()).collect()
    });
    if covariance.is_none() || std_errors.iter().any(Option::is_none) {
        warnings.push(FitWarning::NotIdentifiable);
    }
    if let Some(c) = &correlation {
        for a in 0..m {
            for b in a + 1..m {
                let r: f64 = c[a][b];
                if r.abs() > 0.99 {
                    warnings.push(FitWarning::Correlated { a: free[a], b: free[b], correlation: r });
                }
            }
        }
    }
    let params = (0..m)
        .map(|j| {
            if let Some(side) = active[j] {
                let bound = if side == Side::Lower { lo[j] } else { hi[j] };
                warnings.push(FitWarning::OnBound { param: free[j], bound, side });
            }
            Estimate {
                param: free[j],
                start: start[j],
                estimate: theta[j],
                std_error: std_errors[j],
                ci95: std_errors[j].map(|s| [theta[j] - 1.96 * s, theta[j] + 1.96 * s]),
                on_bound: active[j],
            }
        })
        .collect();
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
    if !converged {
        warnings.push(FitWarning::NotConverged { iterations });
    }
    if problem.scene.grid.spacing == CellSpacing::Clustered {
        warnings.push(FitWarning::ClusteredGrid);
    }
    let mut scene = problem.scene.clone();
    for (p, &v) in free.iter().zip(&theta) {
        p.set(&mut scene.physics, v);
    }
    let model = simulate(&model_scene(&scene, &obs, 200))?;
    let mut fitted = vec![Vec::new(); problem.data.len()];
    for (i, o) in obs.iter().enumerate() {
        fitted[o.set].push(o.value - current.residuals[i]);
    }
    Ok(FitResult {
        params,
        correlation,
        residual_rms: (current.residuals.norm_squared() / n as f64).sqrt(),
        chi2_reduced: r.norm_squared() / (n - m) as f64,
        converged,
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

    #[test]
    fn data_outside_the_scene_is_refused_by_row_and_column() {
        let mut scene = Scene::default();
        scene.time.end = Some(6000.0);
        let point = ProfilePoint { tau: 10.0, z: 0.5, c_a: 0.2, c_b: None, sigma: None };
        let set =
            |points: Vec<ProfilePoint>| DataSet { name: "d.csv".into(), measurements: Measurements::Profiles(points) };
        set(vec![point]).check(&scene).unwrap();
        let e = set(vec![point, ProfilePoint { z: 1.5, ..point }]).check(&scene).unwrap_err();
        assert_eq!((e.row, e.column), (1, "z"));
        assert!(e.to_string().starts_with("d.csv, row 1, column `z`: height 1.5 is outside the domain"), "{e}");
        let e = set(vec![ProfilePoint { tau: 1e9, ..point }]).check(&scene).unwrap_err();
        assert!(e.message.contains("after the scene's horizon"), "{e}");
        let e = set(vec![ProfilePoint { c_a: f64::NAN, ..point }]).check(&scene).unwrap_err();
        assert_eq!(e.column, "c_a");
        let e = set(vec![point, ProfilePoint { sigma: Some(0.1), ..point }]).check(&scene).unwrap_err();
        assert_eq!((e.row, e.column), (1, "sigma"));
    }
}
