//! What a fit finds: each free parameter's estimate, the noise of each data set, how the fit
//! ended and what to know about it, with the fitted scene and model.

use crate::scene::Scene;
use crate::sensitivity::Parameter;
use crate::Solution;
use serde::Serialize;
use std::fmt;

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
    /// How far the data see it, in units of what they can resolve ([`mod@crate::fit`],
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

/// What [`fit`](crate::fit::fit()) found.
#[derive(Debug, Clone)]
pub struct FitResult {
    /// The estimates, in the order of [`FitProblem::free`](crate::fit::FitProblem::free).
    pub params: Vec<Estimate>,
    /// Correlations of the estimates, in the same order; `None` in the rows and columns of a
    /// parameter that is not identifiable (null in fit.json).
    pub correlation: Vec<Vec<Option<f64>>>,
    /// Root mean square of the residuals y − m, in the data's own units.
    pub residual_rms: f64,
    /// χ²/(N − p) with the weights 1/σ² and p the identifiable parameters: about 1 when the
    /// model fits to the noise. Always finite (σ within [`SIGMA_RANGE`](crate::fit::SIGMA_RANGE),
    /// values within their ranges).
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
